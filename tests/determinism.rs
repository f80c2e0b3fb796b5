//! Bit-identical results for any thread count, and a bitwise checkpoint round trip.

mod common;

use common::*;
use silo_dem::materials::{MaterialTable, UniformLinearLaw};
use silo_dem::World;
use silo_dem::WorldBuilder;

fn bed(threads: usize) -> World {
    bed_of(600, threads)
}

fn bed_of(count: usize, threads: usize) -> World {
    bed_in(count, threads, false)
}

fn bed_in(count: usize, threads: usize, planar: bool) -> World {
    // A planar bed is one layer deep: in a box 0.3 m wide it is about as high as wide.
    let width = if planar { 0.3 } else { 0.06 };
    let (particles, walls) = dense_bed_of_width(count, 7, planar, width);
    let mut settings = settings(5.2711e-6, 9.81);
    settings.planar = planar;
    WorldBuilder::new(settings)
        .particles(particles)
        .walls(walls)
        .materials(paper_materials())
        .threads(threads)
        .build()
        .unwrap()
}

fn bits(world: &World) -> Vec<u64> {
    world
        .particles
        .position
        .iter()
        .chain(&world.particles.velocity)
        .chain(&world.particles.angular_velocity)
        .flat_map(|v| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>())
        .collect()
}

/// Pairs whose tangential spring is loaded: the history the tests must exercise.
fn contacts_with_history(world: &World) -> usize {
    world
        .contacts
        .spring
        .iter()
        .filter(|s| s.norm() > 0.0)
        .count()
}

#[test]
fn one_two_and_three_threads_give_identical_bits() {
    thread_counts_agree(false);
}

/// The same in planar mode (the paper's silo), whose pair stage runs in the x–z plane.
#[test]
fn one_two_and_three_threads_give_identical_bits_in_planar_mode() {
    thread_counts_agree(true);
}

fn thread_counts_agree(planar: bool) {
    // 2,000 spheres: four force blocks, so pairs that cross blocks (their second half is
    // gathered later) are exercised, split across threads in different ways. With two or
    // more workers most steps run as one team from the drift to the closing half-kick, and
    // those that rebuild the neighbour lists run stage by stage: both kinds must occur.
    let mut worlds: Vec<World> = [1, 2, 3]
        .into_iter()
        .map(|t| bed_in(2000, t, planar))
        .collect();
    assert_eq!(worlds[1].threads(), 2);
    assert_eq!(worlds[2].threads(), 3);
    let rebuilds_before = worlds[1].contacts.rebuilds;
    for _ in 0..20_000 {
        for world in &mut worlds {
            world.step().unwrap();
        }
    }
    let one = &worlds[0];
    let in_contact = contacts_with_history(one);
    let timings = worlds[1].timings();
    println!(
        "{} listed pairs ({} across force blocks), {in_contact} with tangential history; \
         with 2 workers {} of {} steps as a team, {} rebuilds",
        one.contacts.pair_count(),
        one.contacts.deferred_count(),
        timings.team_steps,
        timings.steps,
        worlds[1].contacts.rebuilds - rebuilds_before
    );
    assert!(in_contact > 40, "tangential history in use: {in_contact}");
    assert!(
        one.contacts.deferred_count() > 20,
        "pairs across force blocks: {}",
        one.contacts.deferred_count()
    );
    assert_eq!(
        one.timings().team_steps,
        0,
        "one worker runs stage by stage"
    );
    for world in &worlds[1..] {
        let timings = world.timings();
        assert!(
            timings.team_steps > timings.steps / 2 && timings.team_steps < timings.steps,
            "{} of {} steps as a team",
            timings.team_steps,
            timings.steps
        );
    }
    assert_eq!(bits(one), bits(&worlds[1]));
    assert_eq!(bits(one), bits(&worlds[2]));
    // The wall forces too (each force block sums its own, then the blocks are added in order).
    let wall_bits = |world: &World| -> Vec<u64> {
        world
            .walls
            .walls
            .iter()
            .flat_map(|w| w.accumulated_normal_force.iter().map(|f| f.to_bits()))
            .collect()
    };
    assert!(one
        .walls
        .walls
        .iter()
        .any(|w| w.segment_normal_force[0] > 0.0));
    assert_eq!(wall_bits(one), wall_bits(&worlds[1]));
    assert_eq!(wall_bits(one), wall_bits(&worlds[2]));
}

/// The paper's one linear law runs through [`UniformLinearLaw`] (the law known when the
/// pair stage starts; in planar mode, on a CPU with AVX, on the four-pair lanes); a table of
/// two identical materials takes each pair's law from the table, one pair at a time. The two
/// give the same bits, in planar mode and in 3D, with sticking and sliding contacts and pairs
/// across force blocks.
#[test]
fn the_uniform_law_gives_the_bits_of_the_material_table() {
    for planar in [true, false] {
        let uniform = bed_in(2000, 1, planar);
        let paper = paper_materials();
        let (pp, pw) = (paper.particle_particle[0], paper.particle_wall[0]);
        let table = MaterialTable {
            particle_materials: 2,
            wall_materials: 1,
            particle_particle: vec![pp; 4],
            particle_wall: vec![pw; 2],
        };
        let mut worlds = [uniform, bed_in(2000, 1, planar)];
        worlds[1].materials = table;
        println!("planar {planar}: pairs {}", worlds[0].pair_kernel());
        assert!(UniformLinearLaw::of(&worlds[0].materials).is_some());
        assert!(UniformLinearLaw::of(&worlds[1].materials).is_none());
        for _ in 0..20_000 {
            for world in &mut worlds {
                world.step().unwrap();
            }
        }
        let in_contact = contacts_with_history(&worlds[0]);
        println!("planar {planar}: {in_contact} pairs with tangential history");
        assert!(in_contact > 40, "tangential history in use: {in_contact}");
        assert_eq!(bits(&worlds[0]), bits(&worlds[1]), "planar {planar}");
    }
}

#[test]
fn checkpoint_round_trip_is_bitwise() {
    let dir = std::env::temp_dir().join(format!("silo-dem-ckpt-{}", std::process::id()));
    let path = dir.join("bed.ckpt");
    let mut straight = bed(2);
    for _ in 0..1500 {
        straight.step().unwrap();
    }
    straight.save_checkpoint(&path).unwrap();
    let mut resumed = World::load_checkpoint(&path, 1).unwrap();
    assert_eq!(bits(&straight), bits(&resumed));
    for _ in 0..1500 {
        straight.step().unwrap();
        resumed.step().unwrap();
    }
    assert_eq!(straight.time.to_bits(), resumed.time.to_bits());
    assert_eq!(bits(&straight), bits(&resumed));
    std::fs::remove_dir_all(&dir).ok();
    // A file that is not a checkpoint is refused with the path named.
    std::fs::create_dir_all(&dir).unwrap();
    let junk = dir.join("junk.ckpt");
    std::fs::write(&junk, b"not a checkpoint").unwrap();
    let err = World::load_checkpoint(&junk, 1).unwrap_err().to_string();
    assert!(err.contains("junk.ckpt"), "{err}");
    // A checkpoint of the older format (six wall slots per particle) is refused by name.
    let old = dir.join("old.ckpt");
    std::fs::write(
        &old,
        b"SILODEM1 and then a world laid out for six wall slots",
    )
    .unwrap();
    let err = World::load_checkpoint(&old, 1).unwrap_err().to_string();
    assert!(err.contains("format 1"), "{err}");
    assert!(err.contains("reads format 5"), "{err}");
    // And so is one of format 2 (pairs listed by their second particle).
    std::fs::write(&old, b"SILODEM2 and then pairs by second particle").unwrap();
    let err = World::load_checkpoint(&old, 1).unwrap_err().to_string();
    assert!(err.contains("format 2"), "{err}");
    // And one of format 3 (a planar pair's spring kept as a vector).
    std::fs::write(&old, b"SILODEM3 and then planar springs as vectors").unwrap();
    let err = World::load_checkpoint(&old, 1).unwrap_err().to_string();
    assert!(err.contains("format 3"), "{err}");
    // And one of format 4 (four wall slots per particle).
    std::fs::write(&old, b"SILODEM4 and then four wall slots per particle").unwrap();
    let err = World::load_checkpoint(&old, 1).unwrap_err().to_string();
    assert!(err.contains("format 4"), "{err}");
    std::fs::remove_dir_all(&dir).ok();
}

/// Planar mode runs the contact law in the x–z plane (2D vectors, rotation as one number, the
/// tangential spring as its signed length σ along the tangent t = ŷ × n). On in-plane motion
/// the full 3D law computes the same physics: its spring, projected into each new tangent
/// plane and rescaled, is σ t to rounding. So a settled planar bed, continued once in planar
/// mode and once in 3D mode (springs converted to σ t), must agree to rounding, grown only by
/// the bed's sensitivity. Measured: the largest difference in spin is 2e-16 rad/s after one
/// step, 3e-14 after 100, then it grows about tenfold every 100 steps (a dense bed is
/// chaotic: 3e-8 after 1,000), so the comparison runs 100 steps. A wrong sign or factor in
/// either law differs at once, by orders more. (The contact module's tests compare the two
/// laws on one contact over thousands of steps, where nothing is chaotic.)
#[test]
fn planar_kernel_matches_3d_kernel_on_in_plane_motion() {
    let (particles, walls) = dense_bed(300, 11, true);
    let mut settings = settings(5.2711e-6, 9.81);
    settings.planar = true;
    let mut settled = WorldBuilder::new(settings)
        .particles(particles)
        .walls(walls)
        .materials(paper_materials())
        .threads(1)
        .build()
        .unwrap();
    for _ in 0..40_000 {
        settled.step().unwrap();
    }
    let dir = std::env::temp_dir().join(format!("silo-dem-planar-3d-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("settled.ckpt");
    settled.save_checkpoint(&path).unwrap();
    let mut planar = World::load_checkpoint(&path, 1).unwrap();
    let mut full = World::load_checkpoint(&path, 1).unwrap();
    std::fs::remove_dir_all(&dir).ok();
    full.settings.planar = false;
    let contacts = &mut full.contacts;
    for k in 0..contacts.spring.len() {
        let (i, j) = (contacts.first[k] as usize, contacts.second[k] as usize);
        let n = (full.particles.position[i] - full.particles.position[j]).normalize();
        let tangent = silo_dem::math::Vector3::new(n.z, 0.0, -n.x);
        contacts.spring[k] = tangent * contacts.spring[k].x;
    }
    let in_contact = contacts_with_history(&planar);
    assert!(in_contact > 100, "tangential history in use: {in_contact}");
    for _ in 0..100 {
        planar.step().unwrap();
        full.step().unwrap();
    }
    let mut worst: f64 = 0.0;
    for i in 0..planar.particles.len() {
        let (p, q) = (&planar.particles, &full.particles);
        for (a, b) in [
            (p.position[i].x, q.position[i].x),
            (p.position[i].z, q.position[i].z),
            (p.velocity[i].x, q.velocity[i].x),
            (p.velocity[i].z, q.velocity[i].z),
            (p.angular_velocity[i].y, q.angular_velocity[i].y),
        ] {
            worst = worst.max((a - b).abs());
        }
        // The 3D run stays in the plane by itself: no force along y, no spin about x or z.
        assert_eq!(q.position[i].y, 0.0);
        assert_eq!(q.angular_velocity[i].x, 0.0);
        assert_eq!(q.angular_velocity[i].z, 0.0);
    }
    println!("{in_contact} contacts with history; largest planar/3D difference {worst:e}");
    assert!(worst < 1e-11, "planar and 3D kernels differ by {worst:e}");
}
