//! Shared memory over MPI ranks (features `mpi`, `shm`): `mpirun -np N silo-dem simulate
//! --shm` publishes, from rank 0, the frames one process publishes. Rank 0 gathers the
//! particles every `shm.publish_every_steps`; a subscriber in this test process (another
//! process than the publisher, as a monitor is) receives them.

mod common;

use std::collections::BTreeMap;
use std::process::{Child, Stdio};
use std::time::{Duration, Instant};

use silo_dem::shm::{FrameHeader, ParticleState, ParticleSubscriber};

/// Kills the run if the test fails before it ends.
struct Run(Child);

impl Drop for Run {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// A frame as received: its header without the publisher's own counter, and its particles.
type Frame = (FrameHeader, Vec<ParticleState>);

/// The small cylindrical silo of tests/mpi.rs discharging for 0.2 s (13,415 steps), a frame
/// every 1,000 steps, as one process (`ranks` None) or under `mpirun -np ranks`: the frames
/// this process received, by step.
fn frames_of(base: &std::path::Path, ranks: Option<usize>) -> BTreeMap<u64, Frame> {
    let service =
        format!("silo_dem/test_{}_{ranks:?}/particles", std::process::id()).replace(['(', ')'], "");
    let mut command = common::ranks::silo_dem_command(ranks);
    let fill_dir = format!("fill.cache_dir={}", base.join("fills").display());
    let out = base.join(format!("{ranks:?}")).display().to_string();
    command
        .args([
            "simulate",
            "--threads",
            "1",
            "--duration",
            "0.2",
            "--out",
            &out,
        ])
        .args(["--shm", "--shm-service", &service])
        .args(["--set", "silo.geometry=cylindrical"])
        .args([
            "--set",
            "particles.size_scale=2",
            "--set",
            "time_step_s=1.4909e-5",
        ])
        .args([
            "--set",
            "silo.width_m=0.3",
            "--set",
            "silo.outlet_width_m=0.1",
        ])
        .args([
            "--set",
            "particles.count=2000",
            "--set",
            "fill.max_settle_time_s=0.4",
        ])
        .args(["--set", "shm.publish_every_steps=1000", "--set", &fill_dir])
        .env("RUST_LOG", "warn")
        .stdout(Stdio::null())
        .stderr(Stdio::inherit());
    let mut run = Run(command
        .spawn()
        .expect("mpirun (openmpi-bin) and the silo-dem binary"));
    // The first run fills the silo (cached for the others).
    let subscriber =
        ParticleSubscriber::open(&service, Duration::from_secs(300), false).expect("open");
    let mut frames = BTreeMap::new();
    let deadline = Instant::now() + Duration::from_secs(600);
    loop {
        assert!(
            Instant::now() < deadline,
            "{ranks:?} ranks: no end in 600 s"
        );
        match subscriber
            .next_frame(Duration::from_millis(200))
            .expect("receive")
        {
            Some(sample) => {
                let mut header = *sample.user_header();
                header.frame_counter = 0;
                frames.insert(header.step, (header, sample.payload().to_vec()));
            }
            None => {
                if let Some(status) = run.0.try_wait().expect("wait") {
                    assert!(status.success(), "{ranks:?} ranks: {status}");
                    // Drain what was published before the end.
                    while let Some(sample) = subscriber.receive().expect("receive") {
                        let mut header = *sample.user_header();
                        header.frame_counter = 0;
                        frames.insert(header.step, (header, sample.payload().to_vec()));
                    }
                    return frames;
                }
            }
        }
    }
}

/// Every frame that both runs delivered is the same, header and particles bit for bit
/// (positions, velocities, spins, radii, ids, flags), over the discharge and at 2 and 3 ranks.
#[test]
fn simulate_over_2_and_3_ranks_publishes_the_frames_of_one_process() {
    let base = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join("mpi_shm");
    let _ = std::fs::remove_dir_all(&base);
    let one = frames_of(&base, None);
    // 13 frames (steps 1,000 to 13,000) if none is lost.
    assert!(one.len() >= 8, "one process: {} frames", one.len());
    let (first, last) = (one.values().next().unwrap(), one.values().last().unwrap());
    assert!(
        last.1.len() < first.1.len(),
        "the silo discharged between the frames ({} then {} particles)",
        first.1.len(),
        last.1.len()
    );
    for ranks in [2, 3] {
        let other = frames_of(&base, Some(ranks));
        let common: Vec<u64> = one
            .keys()
            .filter(|s| other.contains_key(s))
            .copied()
            .collect();
        assert!(
            common.len() >= 8,
            "{ranks} ranks: only {} frames in common with one process ({} received)",
            common.len(),
            other.len()
        );
        for step in common {
            let (a, b) = (&one[&step], &other[&step]);
            assert_eq!(a.0, b.0, "{ranks} ranks, step {step}: header");
            assert_eq!(
                a.1.len(),
                b.1.len(),
                "{ranks} ranks, step {step}: particles"
            );
            if let Some(k) = (0..a.1.len()).find(|&k| a.1[k] != b.1[k]) {
                panic!(
                    "{ranks} ranks, step {step}: particle {k} differs: {:?} against {:?}",
                    b.1[k], a.1[k]
                );
            }
        }
    }
}
