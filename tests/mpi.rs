//! The MPI engine under `mpirun` (feature `mpi`): a world decomposed into slabs over 1, 2 and
//! 3 ranks gives bitwise the trajectories of one process (the state digest of every
//! particle's position, velocity and spin at the end), with particles crossing slab
//! boundaries and contacts carrying tangential history across them; `bench` runs the
//! cylinder with its insert over ranks; bad decompositions are refused naming the flag and
//! its range. The bed's ranks are this test binary itself, started by `mpirun`.

mod common;

use std::process::Output;

use common::ranks::{mpirun, silo_dem_command};

use silo_dem::bench;
use silo_dem::domain::Domain;
use silo_dem::particles::ParticleSet;
use silo_dem::walls::WallSet;
use silo_dem::{World, WorldBuilder};

/// `silo-dem ARGS`, as one process (`ranks` None) or under `mpirun -np ranks`.
fn silo_dem(ranks: Option<usize>, args: &[&str]) -> Output {
    silo_dem_command(ranks)
        .args(args)
        .env("RUST_LOG", "warn")
        .output()
        .expect("mpirun (openmpi-bin) and the silo-dem binary")
}

/// What a run that must succeed printed (`what` names it in the failure).
fn stdout_of_success(out: Output, what: &str) -> String {
    let text = String::from_utf8_lossy(&out.stdout).into_owned();
    assert!(
        out.status.success(),
        "{what}: {}\n{text}\n{}",
        out.status,
        String::from_utf8_lossy(&out.stderr)
    );
    text
}

fn stdout_of(ranks: Option<usize>, args: &[&str]) -> String {
    stdout_of_success(silo_dem(ranks, args), &format!("{ranks:?} ranks, {args:?}"))
}

/// The number before `label` on the line of `key` ("… 12 boundary crossings").
fn count_before(text: &str, label: &str) -> u64 {
    let at = text
        .find(label)
        .unwrap_or_else(|| panic!("no {label:?} in\n{text}"));
    text[..at]
        .split_whitespace()
        .last()
        .and_then(|w| w.parse().ok())
        .unwrap_or_else(|| panic!("no count before {label:?} in\n{text}"))
}

fn digest(text: &str) -> String {
    // Anywhere on a line: the test harness prints its own "test … ..." before a rank's.
    let at = text
        .find("state digest: ")
        .unwrap_or_else(|| panic!("no state digest in\n{text}"));
    text[at..]
        .split_whitespace()
        .nth(2)
        .unwrap_or_default()
        .to_string()
}

/// Set in the ranks' environment: the test then runs as one rank of the decomposed bed.
const RANK_CASE: &str = "SILO_DEM_MPI_RANK_CASE";
const BED: &str =
    "a_dense_bed_of_20000_spheres_over_5000_steps_is_bitwise_one_process_on_1_2_and_3_ranks";
const BED_STEPS: u64 = 5000;

/// A world of the paper's materials under 40 m/s² (four times g: more happens in a test's
/// 5000 steps), one thread.
fn under_40_g(particles: ParticleSet, walls: WallSet) -> World {
    WorldBuilder::new(common::settings(5.2711e-6, 40.0))
        .particles(particles)
        .walls(walls)
        .materials(common::paper_materials())
        .threads(1)
        .build()
        .unwrap()
}

/// 20,000 spheres on a loose lattice with random velocities of 0.1 m/s in a box 0.4 m wide
/// (9 layers, 7 cm high), under 40 m/s² so that in 5000 steps (26 ms) the whole bed falls a
/// centimetre through the slab edges and compacts onto the floor into lasting contacts.
fn dense_bed() -> World {
    let (particles, walls) = common::dense_bed_of_width(20_000, 7, false, 0.4);
    under_40_g(particles, walls)
}

#[test]
fn a_dense_bed_of_20000_spheres_over_5000_steps_is_bitwise_one_process_on_1_2_and_3_ranks() {
    if std::env::var_os(RANK_CASE).is_some() {
        return as_rank(dense_bed());
    }
    // Measured: 1192 touching pairs at the end (the bed's lower half compacted).
    let reference = one_process_digest(dense_bed(), 500);
    for ranks in [1, 2, 3] {
        let text = this_test_as_ranks(BED, ranks);
        assert_eq!(digest(&text), reference, "{ranks} ranks:\n{text}");
        assert_eq!(count_before(&text, "springs lost"), 0, "{text}");
        let crossings = count_before(&text, "boundary crossings");
        if ranks > 1 {
            assert!(
                crossings > 100,
                "{ranks} ranks: only {crossings} crossings\n{text}"
            );
        }
    }
}

/// The test `name` of this binary run as `ranks` ranks of its world; their output.
fn this_test_as_ranks(name: &str, ranks: usize) -> String {
    this_test_as_ranks_with(name, ranks, &[])
}

/// As [`this_test_as_ranks`], with `env` set in the ranks' environment.
fn this_test_as_ranks_with(name: &str, ranks: usize, env: &[(&str, &std::ffi::OsStr)]) -> String {
    let out = mpirun(ranks)
        .arg(std::env::current_exe().unwrap())
        .args(["--exact", name, "--nocapture", "--test-threads", "1"])
        .env(RANK_CASE, "1")
        .envs(env.iter().copied())
        .output()
        .expect("mpirun (openmpi-bin)");
    stdout_of_success(out, &format!("{ranks} ranks"))
}

/// Columns of spheres 6 mm across, 15 × 15 of them 40 high (a micrometre apart), with random
/// sideways velocities of 0.02 m/s, on a floor rising at 0.4 m/s under 40 m/s²: the columns
/// are pushed up through the slab edges as loaded, buckling chains, and the moving wall
/// brings the rebuilds forward (its motion counts against the skin on every rank alike).
fn rising_columns() -> World {
    let (_, mut walls) = common::dense_bed_of_width(0, 7, false, 0.11);
    walls.walls[0].velocity = silo_dem::vec3(0.0, 0.0, 0.4);
    let mut particles = ParticleSet::new();
    let mut draw = common::uniform(5);
    let mut next = move || draw() - 0.5;
    let r = common::RADIUS;
    for k in 0..15 * 15 * 40 {
        let (col, row, level) = (k % 15, (k / 15) % 15, k / 225);
        let at = |c: usize| (c as f64 - 7.0) * 2.2 * r;
        let velocity = silo_dem::vec3(next(), next(), 0.0) * 0.04;
        let height = r + 1e-6 + level as f64 * (2.0 * r + 1e-6);
        particles.add(common::sphere(
            silo_dem::vec3(at(col), at(row), height),
            velocity,
        ));
    }
    under_40_g(particles, walls)
}

const COLUMNS: &str =
    "a_rising_floor_pushes_columns_through_the_slab_edges_bitwise_as_one_process_on_2_and_3_ranks";

#[test]
fn a_rising_floor_pushes_columns_through_the_slab_edges_bitwise_as_one_process_on_2_and_3_ranks() {
    if std::env::var_os(RANK_CASE).is_some() {
        return as_rank(rising_columns());
    }
    // Measured: 329 touching pairs at the end; 501 crossings carrying 453 springs and wall
    // slots at 2 ranks, 822 and 471 at 3.
    for text in as_ranks_is_one_process(COLUMNS, rising_columns, 100, &[2, 3]) {
        assert!(count_before(&text, "springs carried") > 0, "{text}");
    }
}

/// The test `name` run as each of `ranks` ranks of `world`: each gives the digest of one
/// process (with more than `touching` pairs carrying history at the end) and loses no spring.
/// Their outputs.
fn as_ranks_is_one_process(
    name: &str,
    world: fn() -> World,
    touching: usize,
    ranks: &[usize],
) -> Vec<String> {
    let reference = one_process_digest(world(), touching);
    let check = |&ranks: &usize| {
        let text = this_test_as_ranks(name, ranks);
        assert_eq!(digest(&text), reference, "{ranks} ranks:\n{text}");
        assert_eq!(count_before(&text, "springs lost"), 0, "{text}");
        text
    };
    ranks.iter().map(check).collect()
}

/// `world` stepped in this process: its digest, once more than `touching` pairs carry
/// tangential history at the end.
fn one_process_digest(mut world: World, touching: usize) -> String {
    for _ in 0..BED_STEPS {
        world.step().unwrap();
    }
    let contacts = &world.contacts;
    let history = contacts.spring.iter().filter(|s| s.norm() > 0.0).count();
    assert!(
        history > touching,
        "only {history} contacts with tangential history"
    );
    bench::state_digest(&world.particles, |i| world.particles.is_active(i))
}

/// One rank of `world`: decomposed at step 0, stepped, gathered; rank 0 prints the digest.
fn as_rank(mut world: World) {
    let universe = mpi::initialize().unwrap();
    let mut domain = Domain::new(universe.world(), &mut world).unwrap();
    for _ in 0..BED_STEPS {
        domain.step(&mut world).unwrap();
    }
    let crossings = domain.sum(domain.stats.crossings as f64);
    let lost = domain.sum(domain.stats.lost_springs as f64);
    let carried = domain.sum(domain.stats.springs_taken as f64);
    let (rebalances, kept) = (domain.stats.rebalances, domain.stats.cuts_kept);
    if let Some(owned) = domain.gather_to_root(&mut world.particles) {
        println!(
            "state digest: {}\n{crossings} boundary crossings, {carried} springs carried, {lost} springs lost, {rebalances} rebalances, {kept} cuts kept",
            bench::state_digest(&world.particles, |i| owned[i])
        );
    }
}

#[test]
fn the_cylinder_with_its_insert_is_bitwise_one_process_on_1_and_2_ranks() {
    let args = [
        "bench",
        "--case",
        "cylinder",
        "--cylinder-particles",
        "50000",
        "--steps",
        "400",
    ];
    let reference = digest(&stdout_of(None, &args));
    for ranks in [1, 2] {
        let text = stdout_of(Some(ranks), &args);
        assert_eq!(digest(&text), reference, "{ranks} ranks:\n{text}");
        assert_eq!(count_before(&text, "springs lost"), 0, "{text}");
        // The other rank's blocks are skipped from the first step (the bench's 800 steps
        // of a collapsing lattice have no rebuild to mark them): 50,000 spheres, so that
        // the Z-order numbering puts whole blocks in one slab (4 of 13 idle at 2 ranks; at
        // 20,000 none); one rank has none.
        let idle = count_before(&text, "idle blocks at the start");
        assert_eq!(idle > 0, ranks > 1, "{text}");
    }
}

#[test]
fn threads_with_ranks_and_slabs_thinner_than_the_halo_are_refused() {
    let out = silo_dem(
        Some(2),
        &["bench", "--case", "box", "--threads", "2", "--steps", "1"],
    );
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "{stderr}");
    assert!(
        stderr.contains("--threads = 2 is out of range [1, 1]"),
        "{stderr}"
    );
    // Eight spheres in two layers: three ranks leave a middle slab one layer thick.
    let out = silo_dem(
        Some(3),
        &[
            "bench",
            "--case",
            "box",
            "--box-particles",
            "8",
            "--steps",
            "1",
        ],
    );
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "{stderr}");
    assert!(
        stderr.contains("ranks (mpirun -np) = 3 is out of range [1, about 2]"),
        "{stderr}"
    );
    let out = silo_dem(Some(2), &["bench", "--steps", "1"]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("--case = default is out of range {box, cylinder}"),
        "{stderr}"
    );
}

/// 3174 spheres of the dense bed in a box 0.2 m wide (6 layers), settled for 8000 steps
/// under 1000 m/s², then sinking with their floor at 1 m/s (the floor's frame is inertial,
/// so the settled contacts stay loaded while the whole bed passes down through the slab
/// edge). The strong gravity keeps the contacts in the upper half closed: measured, of the
/// 422 contacts with history whose upper sphere lay beyond the lower rank's halo at the
/// decomposition, 312 were still unbroken when their lower sphere crossed the edge (under
/// 200 m/s², 1 of 176: the contacts above the edge chatter and reset their springs).
fn sinking_bed() -> World {
    sinking_bed_of(3174, 0.2)
}

/// `n` spheres of the dense bed in a box `width` wide, settled, sinking (see [`sinking_bed`]).
fn sinking_bed_of(n: usize, width: f64) -> World {
    let (mut particles, walls) = common::dense_bed_of_width(n, 11, false, width);
    // 0.5 m/s random velocities (5 × the bed's): a disordered packing, whose contacts slid
    // while settling and carry tangential history (a regular one stacks into columns).
    for u in particles.velocity.iter_mut() {
        *u *= 5.0;
    }
    let mut world = WorldBuilder::new(common::settings(5.2711e-6, 1000.0))
        .particles(particles)
        .walls(walls)
        .materials(common::paper_materials())
        .threads(1)
        .build()
        .unwrap();
    for _ in 0..8000 {
        world.step().unwrap();
    }
    let sinking = silo_dem::vec3(0.0, 0.0, -1.0);
    world.walls.walls[0].velocity = sinking;
    for u in world.particles.velocity.iter_mut() {
        *u += sinking;
    }
    // Lists rebuilt at the start of the sinking, in the one-process run and in the world
    // the ranks decompose alike (`Domain::new` restricts valid lists, it does not rebuild).
    world.refresh_contacts().unwrap();
    world
}

const SINKING: &str =
    "a_bed_sinking_with_its_floor_hands_its_lasting_springs_over_the_slab_edge_bitwise_on_2_ranks";

/// The test of the pair-spring hand-over at migration: without it the receiver keeps the
/// spring it counted from zero since the upper sphere of a pair entered its halo, and the
/// digest differs (tried).
#[test]
fn a_bed_sinking_with_its_floor_hands_its_lasting_springs_over_the_slab_edge_bitwise_on_2_ranks() {
    if std::env::var_os(RANK_CASE).is_some() {
        return as_rank(sinking_bed());
    }
    let reference = one_process_digest(sinking_bed(), 1000);
    let text = this_test_as_ranks(SINKING, 2);
    assert_eq!(digest(&text), reference, "2 ranks:\n{text}");
    assert_eq!(count_before(&text, "springs lost"), 0, "{text}");
    // Measured: all 1587 spheres of the upper slab cross; 7048 springs and wall slots carried.
    assert!(count_before(&text, "boundary crossings") > 1000, "{text}");
    assert!(count_before(&text, "springs carried") > 1000, "{text}");
}

/// 3468 spheres in a box 0.15 m wide (12 layers) settled under 1000 m/s² and sinking with
/// their floor (see [`sinking_bed`]): a bed tall enough for three slabs a halo thick.
fn tall_sinking_bed() -> World {
    sinking_bed_of(3468, 0.15)
}

const RECUT: &str =
    "a_bed_sinking_through_the_slab_edges_is_cut_again_at_equal_counts_bitwise_on_2_and_3_ranks";

/// The load balance: the tall bed sinking with its floor passes down through the slab edges
/// cut at step 0, so the lower ranks fill and the upper ones empty (as in a draining silo);
/// at the rebuilds where the fullest rank owns over 1.05 times the mean, every rank gathers
/// the whole state with its springs and wall slots and the slabs are cut again at equal
/// counts. The digest stays one process's at 2 and 3 ranks. With the gathered pair springs
/// zeroed in the re-cut the digest differs (tried).
#[test]
fn a_bed_sinking_through_the_slab_edges_is_cut_again_at_equal_counts_bitwise_on_2_and_3_ranks() {
    if std::env::var_os(RANK_CASE).is_some() {
        return as_rank(tall_sinking_bed());
    }
    for (ranks, text) in [2, 3].into_iter().zip(as_ranks_is_one_process(
        RECUT,
        tall_sinking_bed,
        1000,
        &[2, 3],
    )) {
        let rebalances = count_before(&text, "rebalances");
        assert!(
            rebalances >= 2,
            "{ranks} ranks: {rebalances} re-cuts\n{text}"
        );
        println!("{ranks} ranks: {rebalances} rebalances");
    }
}

const CHECKPOINT: &str =
    "a_settled_bed_checkpointed_at_2_ranks_is_the_one_process_file_and_continues_bitwise_at_3_ranks";
/// Set in the ranks' environment: the checkpoint test's directory, which phase to run and
/// its steps.
const CHECKPOINT_DIR: &str = "SILO_DEM_MPI_CHECKPOINT_DIR";
const CHECKPOINT_PHASE: &str = "SILO_DEM_MPI_CHECKPOINT_PHASE";
const CHECKPOINT_STEPS: &str = "SILO_DEM_MPI_CHECKPOINT_STEPS";

/// A settled bed sinking with its floor (its contacts last across the checkpoint), written by
/// one process, stepped at 2 ranks from that file and checkpointed, then continued at 3 ranks
/// from the 2-rank file: the 2-rank file is byte for byte the file one process writes at that
/// step, and the 3-rank run ends with the digest of one process that never stopped. With the
/// pair springs or the wall-slot springs zeroed in the gather, the digest differs; with the
/// loaded lists rebuilt instead of restricted, the file does (its rebuild count) (tried).
#[test]
fn a_settled_bed_checkpointed_at_2_ranks_is_the_one_process_file_and_continues_bitwise_at_3_ranks()
{
    if std::env::var_os(CHECKPOINT_DIR).is_some() {
        return checkpoint_phase_as_rank();
    }
    // Measured: 6954 pairs with tangential history at the checkpoint (the settled bed);
    // 1081 crossings at 2 ranks, 2579 at 3.
    written_at_2_ranks_and_continued_at_3(CHECKPOINT, tall_sinking_bed(), [2500, 2500], 1000, 100);
}

const CYLINDER_CHECKPOINT: &str =
    "the_cylinder_with_its_insert_checkpointed_at_2_ranks_is_the_one_process_file_and_continues_bitwise_at_3_ranks";

/// The cylindrical silo with its cone insert (curved walls, four pressure sectors: walls of
/// several segments), its lattice fill collapsing onto the hopper and the insert: the same
/// test as the settled bed's.
#[test]
fn the_cylinder_with_its_insert_checkpointed_at_2_ranks_is_the_one_process_file_and_continues_bitwise_at_3_ranks(
) {
    if std::env::var_os(CHECKPOINT_DIR).is_some() {
        return checkpoint_phase_as_rank();
    }
    // Measured: 3203 pairs with tangential history at the checkpoint; 32 crossings at 2
    // ranks, 27 at 3. With the pair springs zeroed in the gather the digest differs; with the
    // last step's wall-segment sums left as rank 0's, the file (tried).
    let mut world = bench::cylinder_silo(CYLINDER_PARTICLES, 1).unwrap().world;
    // The lattice falls onto the hopper and the insert first, in this process only.
    for _ in 0..15000 {
        world.step().unwrap();
    }
    written_at_2_ranks_and_continued_at_3(CYLINDER_CHECKPOINT, world, [4000, 4000], 1000, 10);
}

const CYLINDER_PARTICLES: usize = 4000;

/// `world` written by one process, loaded at 2 ranks, stepped `steps[0]` times and
/// checkpointed there, loaded at 3 ranks from that file and stepped `steps[1]` times: the
/// 2-rank file must be one process's at that step, the end one process's digest; more than
/// `touching` pairs carry tangential history at the checkpoint, and each run has more than
/// `crossings` boundary crossings. `name`: the calling test.
fn written_at_2_ranks_and_continued_at_3(
    name: &str,
    mut world: World,
    steps: [u64; 2],
    touching: usize,
    crossings: u64,
) {
    let dir = std::env::temp_dir().join(format!("silo-dem-{name}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    world.save_checkpoint(&dir.join("start.ckpt")).unwrap();
    for _ in 0..steps[0] {
        world.step().unwrap();
    }
    take_wall_averages(&mut world);
    world
        .save_checkpoint(&dir.join("one-process.ckpt"))
        .unwrap();
    let history = world
        .contacts
        .spring
        .iter()
        .filter(|s| s.norm() > 0.0)
        .count();
    assert!(
        history > touching,
        "only {history} contacts with tangential history"
    );
    for _ in 0..steps[1] {
        world.step().unwrap();
    }
    let reference = bench::state_digest(&world.particles, |i| world.particles.is_active(i));

    let run = |ranks: usize, phase: &str, steps: u64| {
        let steps = steps.to_string();
        let env = [
            (CHECKPOINT_DIR, dir.as_os_str()),
            (CHECKPOINT_PHASE, phase.as_ref()),
            (CHECKPOINT_STEPS, steps.as_ref()),
        ];
        this_test_as_ranks_with(name, ranks, &env)
    };
    let written = run(2, "write", steps[0]);
    let continued = run(3, "continue", steps[1]);
    assert_eq!(digest(&continued), reference, "3 ranks:\n{continued}");
    let one = std::fs::read(dir.join("one-process.ckpt")).unwrap();
    let two = std::fs::read(dir.join("two-ranks.ckpt")).unwrap();
    let first_difference = one.iter().zip(&two).position(|(a, b)| a != b);
    assert!(
        one == two,
        "the 2-rank checkpoint ({} bytes) differs from one process's ({} bytes), first at byte {first_difference:?}",
        two.len(),
        one.len()
    );
    for text in [&written, &continued] {
        assert_eq!(count_before(text, "springs lost"), 0, "{text}");
        assert!(
            count_before(text, "boundary crossings") > crossings,
            "{text}"
        );
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

/// The sums since the last sample taken, as an output sample does. Over ranks they are rank
/// 0's own until the tallies are reduced every step; taken here, the checkpoints compare the
/// rest of the walls' state (the last step's sums are gathered).
fn take_wall_averages(world: &mut World) {
    for wall in &mut world.walls.walls {
        wall.take_average();
    }
}

/// One rank of a checkpoint test: "write" loads the one-process file, steps and writes the
/// gathered checkpoint; "continue" loads that and steps on; rank 0 prints the digest.
fn checkpoint_phase_as_rank() {
    let dir = std::path::PathBuf::from(std::env::var_os(CHECKPOINT_DIR).unwrap());
    let phase = std::env::var(CHECKPOINT_PHASE).unwrap();
    let steps: u64 = std::env::var(CHECKPOINT_STEPS).unwrap().parse().unwrap();
    let universe = mpi::initialize().unwrap();
    let from = if phase == "write" {
        "start.ckpt"
    } else {
        "two-ranks.ckpt"
    };
    let mut world = World::load_checkpoint(&dir.join(from), 1).unwrap();
    let mut domain = Domain::new(universe.world(), &mut world).unwrap();
    for _ in 0..steps {
        domain.step(&mut world).unwrap();
    }
    let crossings = domain.sum(domain.stats.crossings as f64);
    let lost = domain.sum(domain.stats.lost_springs as f64);
    if phase == "write" {
        take_wall_averages(&mut world);
        domain
            .save_checkpoint(&mut world, &dir.join("two-ranks.ckpt"))
            .unwrap();
    }
    if let Some(owned) = domain.gather_to_root(&mut world.particles) {
        println!(
            "state digest: {}\n{crossings} boundary crossings, {lost} springs lost",
            bench::state_digest(&world.particles, |i| owned[i])
        );
    }
}

/// The wall-clock fields of `summary.json`: the only ones that may differ between runs.
const WALL_TIME_FIELDS: [&str; 5] = [
    "wall_seconds",
    "fill_wall_seconds",
    "ns_per_particle_step",
    "real_time_factor",
    "stage_seconds",
];

/// `summary.json` of `dir` without its wall-clock fields.
fn summary_without_wall_times(dir: &std::path::Path) -> serde_json::Value {
    let text = std::fs::read_to_string(dir.join("summary.json")).expect("summary.json");
    let mut summary: serde_json::Value = serde_json::from_str(&text).expect("JSON");
    for field in WALL_TIME_FIELDS {
        summary
            .as_object_mut()
            .expect("an object")
            .remove(field)
            .unwrap_or_else(|| panic!("no {field} in the summary"));
    }
    summary
}

/// `simulate` of the small cylindrical silo with its insert (2,000 spheres of twice the
/// paper's diameters, the time step scaled with the collision time, a 0.4 s settle, outputs
/// every 0.02 s) with an outlet `outlet` wide for `duration`, `extra` arguments after, in
/// `base`/`ranks`, as one process (`ranks` None) or under `mpirun`; the fill is cached in
/// `base`/fills (the one process fills; the ranks load it). Returns the output directory and
/// what it printed, with the checks every run passes.
fn simulate_small_silo(
    base: &std::path::Path,
    ranks: Option<usize>,
    outlet: &str,
    duration: &str,
    extra: &[&str],
) -> (std::path::PathBuf, String) {
    let out = base.join(format!("{ranks:?}"));
    simulate_small_silo_into(base, out, ranks, outlet, duration, extra)
}

/// As [`simulate_small_silo`], into `out`.
fn simulate_small_silo_into(
    base: &std::path::Path,
    out: std::path::PathBuf,
    ranks: Option<usize>,
    outlet: &str,
    duration: &str,
    extra: &[&str],
) -> (std::path::PathBuf, String) {
    let owned = common::small_silo::simulate_args(&base.join("fills"), outlet, duration, &out);
    let mut args: Vec<&str> = owned.iter().map(String::as_str).collect();
    args.extend_from_slice(extra);
    let text = stdout_of(ranks, &args);
    // Rank 0 alone prints, and says it ran over ranks (a build without MPI under mpirun
    // would run N one-process copies and print N summaries).
    assert_eq!(text.matches("discharged ").count(), 1, "{text}");
    if let Some(np) = ranks {
        assert!(text.contains(&format!("over {np} MPI ranks")), "{text}");
        assert_eq!(count_before(&text, "springs lost"), 0, "{text}");
    }
    (out, text)
}

/// `dir`'s `timeseries.csv` is `csv` byte for byte and its `summary.json` is `summary` apart
/// from its wall-clock fields.
fn assert_writes_one_process(
    dir: &std::path::Path,
    csv: &str,
    summary: &serde_json::Value,
    ranks: usize,
) {
    let other = std::fs::read_to_string(dir.join("timeseries.csv")).expect("timeseries.csv");
    assert_eq!(other, csv, "{ranks} ranks: timeseries.csv");
    assert_eq!(
        &summary_without_wall_times(dir),
        summary,
        "{ranks} ranks: summary.json"
    );
}

/// The small silo discharging for 0.2 s, the insert raised by `--set-at` at 0.06 s (it then
/// rises at its bounded speed): one process, `-np 2` and `-np 3` write the same
/// `timeseries.csv` (discharge counts, ring pressures, insert force and height) and the same
/// `summary.json` apart from its wall-clock fields.
#[test]
fn simulate_on_the_cylindrical_silo_with_a_live_insert_move_is_one_process_on_2_and_3_ranks() {
    let base = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join("mpi_simulate");
    let _ = std::fs::remove_dir_all(&base);
    let run = |ranks: Option<usize>| {
        let raise = ["--set-at", "0.06:insert.height_above_orifice_m=0.08"];
        simulate_small_silo(&base, ranks, "0.1", "0.2", &raise).0
    };
    let one = run(None);
    let csv = std::fs::read_to_string(one.join("timeseries.csv")).expect("timeseries.csv");
    let rows: Vec<Vec<&str>> = csv.lines().map(|l| l.split(',').collect()).collect();
    let column = |name: &str| rows[0].iter().position(|c| *c == name).expect(name);
    let (height, discharged) = (column("insert_height_m"), column("discharged_particles"));
    let last = rows.last().expect("rows");
    // The move and the discharge happened inside the compared run.
    assert!(last[height].parse::<f64>().unwrap() > 0.0601, "{csv}");
    assert!(last[discharged].parse::<u64>().unwrap() > 0, "{csv}");
    let summary = summary_without_wall_times(&one);
    for ranks in [2, 3] {
        let dir = run(Some(ranks));
        assert_writes_one_process(&dir, &csv, &summary, ranks);
    }
}

/// The load balance in `simulate`: the small silo with an outlet 0.2 m wide drains 1,414 of
/// its 2,000 spheres in 0.3 s (measured), the bed's top falling through the slab edges; the
/// slabs are cut again as the counts drift apart (at 3 ranks, once the bed is short, some
/// re-cuts would leave a slab thinner than the halo and keep the old cut), and the outputs
/// stay one process's.
#[test]
fn simulate_of_a_draining_silo_cuts_the_slabs_again_and_is_one_process_on_2_and_3_ranks() {
    let base = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join("mpi_simulate_draining");
    let _ = std::fs::remove_dir_all(&base);
    let run = |ranks| simulate_small_silo(&base, ranks, "0.2", "0.3", &[]);
    let (one, _) = run(None);
    let csv = std::fs::read_to_string(one.join("timeseries.csv")).expect("timeseries.csv");
    let summary = summary_without_wall_times(&one);
    for ranks in [2, 3] {
        let (dir, text) = run(Some(ranks));
        assert_writes_one_process(&dir, &csv, &summary, ranks);
        let rebalances = count_before(&text, "rebalances");
        assert!(
            rebalances >= 2,
            "{ranks} ranks: {rebalances} re-cuts\n{text}"
        );
    }
}

/// Recirculation over the ranks: the small silo with an outlet 0.2 m wide for 0.2 s, each
/// discharged sphere put back above the fill (rank 0 picks the spots from the ranks'
/// particles near the band and broadcasts them): one process's `timeseries.csv` and
/// `summary.json` at 2 and 3 ranks, with spheres put back inside the compared run (more in
/// and out of the silo than it started with).
#[test]
fn simulate_of_a_recirculating_silo_is_one_process_on_2_and_3_ranks() {
    let base = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join("mpi_simulate_recirculating");
    let _ = std::fs::remove_dir_all(&base);
    let recirculate = ["--set", "discharge.recirculate=true"];
    let run = |ranks| simulate_small_silo(&base, ranks, "0.2", "0.2", &recirculate);
    let (one, _) = run(None);
    let csv = std::fs::read_to_string(one.join("timeseries.csv")).expect("timeseries.csv");
    let summary = summary_without_wall_times(&one);
    let count = |key: &str| summary[key].as_u64().unwrap_or_else(|| panic!("{key}"));
    let accounted = count("particles_remaining")
        + count("particles_in_transit")
        + count("discharged_particles");
    assert!(
        accounted > count("initial_particles"),
        "no sphere put back: {summary}"
    );
    for ranks in [2, 3] {
        let (dir, text) = run(Some(ranks));
        assert_writes_one_process(&dir, &csv, &summary, ranks);
        let searches = count_before(&text, "reinsertion searches");
        assert!(
            searches >= 1,
            "{ranks} ranks: no search over the ranks\n{text}"
        );
    }
}

/// Checkpoints of `simulate` over ranks (issue #21): the small silo discharging for 0.1 s
/// with checkpoints every 0.05 s; `-np 2` writes the files one process writes, byte for byte;
/// its 0.05 s checkpoint resumed at `-np 3` and at one process writes, at 0.1 s, the file of
/// the uninterrupted one-process run, and the same time-series rows after 0.05 s.
#[test]
fn simulate_checkpoints_at_2_ranks_are_one_process_files_and_resume_at_3_ranks_and_one_process() {
    use common::small_silo::{assert_same_bytes, checkpoints, time_series_after};
    let base = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join("mpi_simulate_checkpoints");
    let _ = std::fs::remove_dir_all(&base);
    let every = ["--checkpoint-every", "0.05"];
    let (one, _) = simulate_small_silo(&base, None, "0.2", "0.1", &every);
    let written = checkpoints(&one);
    assert_eq!(written.len(), 2, "{written:?}");
    let (two, _) = simulate_small_silo(&base, Some(2), "0.2", "0.1", &every);
    let at_2 = checkpoints(&two);
    assert_eq!(
        at_2.iter().map(|c| c.0).collect::<Vec<_>>(),
        written.iter().map(|c| c.0).collect::<Vec<_>>()
    );
    for ((_, a), (_, b)) in written.iter().zip(&at_2) {
        assert_same_bytes(a, b);
    }
    let half = at_2[0].1.display().to_string();
    let (end_step, end) = &written[1];
    let resume = ["--resume", half.as_str(), every[0], every[1]];
    for ranks in [Some(3), None] {
        // The same configuration (its fill.cache_dir too: the file holds it).
        let out = base.join(format!("resumed-{ranks:?}"));
        let (dir, _) = simulate_small_silo_into(&base, out, ranks, "0.2", "0.1", &resume);
        let again = checkpoints(&dir);
        assert_eq!(again.len(), 1, "{ranks:?} ranks: {again:?}");
        assert_eq!(again[0].0, *end_step, "{ranks:?} ranks");
        assert_same_bytes(end, &again[0].1);
        assert_eq!(
            time_series_after(&dir, 0.0),
            time_series_after(&one, 0.05),
            "{ranks:?} ranks: timeseries.csv"
        );
    }
}

#[test]
fn simulate_under_mpirun_refuses_the_planar_silo_and_threads() {
    let refusal = |args: &[&str]| {
        let out = silo_dem(Some(2), args);
        let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
        assert!(!out.status.success(), "{stderr}");
        stderr
    };
    let stderr = refusal(&["simulate", "--duration", "0.01"]);
    assert!(
        stderr.contains("silo.geometry = planar is out of range {cylindrical} under mpirun"),
        "{stderr}"
    );
    let stderr = refusal(&[
        "simulate",
        "--set",
        "silo.geometry=cylindrical",
        "--threads",
        "2",
    ]);
    assert!(
        stderr.contains("--threads = 2 is out of range [1, 1] under mpirun"),
        "{stderr}"
    );
}
