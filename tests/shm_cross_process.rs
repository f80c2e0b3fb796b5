#![cfg(feature = "shm")]
//! Cross-process tests of the shared-memory particle stream.
//!
//! The publisher is the `shm_publisher` example run as a child process. The test first runs
//! `cargo build --examples` itself, with the cargo, profile and target directory of the running
//! test binary (derived from its own path): `cargo test --test shm_cross_process` alone does
//! not build examples, and a binary found lying in target/ could be stale. The rebuild is a
//! no-op when `cargo test` already built them.
//!
//! The Python tests need a Python with `iceoryx2==0.10.0` and `numpy`: set `SILO_DEM_PYTHON`
//! to its interpreter (e.g. a venv's bin/python); without it they fail (a skipped real-reader
//! test must not pass).

mod common;

use std::collections::HashSet;
use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use silo_dem::shm::{FrameHeader, FrameSample, ParticleSubscriber, SELECTION_ACTIVE};

// The synthetic publisher's box (examples/shm_publisher.rs).
const HALF_WIDTH: f64 = 0.1;
const HEIGHT: f64 = 0.4;

/// Kills the child on drop so a failing test leaves no publisher behind.
struct ChildGuard(Child);
impl Drop for ChildGuard {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

fn unique_service(tag: &str) -> String {
    format!("silo_dem/test_{}_{tag}/particles", std::process::id())
}

fn spawn_example(name: &str, args: &[&str]) -> ChildGuard {
    let child = Command::new(common::examples::example(name))
        .args(args)
        .stdout(Stdio::piped())
        .stderr(Stdio::inherit())
        .spawn()
        .unwrap_or_else(|e| panic!("spawn {name}: {e}"));
    ChildGuard(child)
}

fn spawn_publisher(service: &str, rate: &str) -> ChildGuard {
    spawn_example(
        "shm_publisher",
        &["--service", service, "--rate", rate, "--particles", "4000"],
    )
}

/// Checks what every frame must satisfy (slice length = header count, unique ids, every
/// position `inside`) and returns its header.
fn check_frame(s: &FrameSample, inside: impl Fn([f64; 3]) -> bool) -> FrameHeader {
    let h = *s.user_header();
    let p = s.payload();
    assert_eq!(p.len(), h.particle_count as usize, "slice length vs header");
    let mut ids = HashSet::new();
    for q in p {
        assert!(ids.insert(q.id), "duplicate id {}", q.id);
        assert!(
            inside(q.position),
            "particle {} outside: {:?}",
            q.id,
            q.position
        );
    }
    h
}

fn wait_with_timeout(child: &mut Child, timeout: Duration) -> Option<std::process::ExitStatus> {
    let deadline = Instant::now() + timeout;
    while Instant::now() < deadline {
        if let Ok(Some(status)) = child.try_wait() {
            return Some(status);
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    None
}

/// Receives frames for `duration` and returns (frames, frames per second from the counters).
fn measure_rate(sub: &ParticleSubscriber, duration: Duration) -> (u64, f64) {
    let start = Instant::now();
    let mut first: Option<(u64, Instant)> = None;
    let mut last: Option<(u64, Instant)> = None;
    let mut n = 0;
    while start.elapsed() < duration {
        if let Some(s) = sub.next_frame(Duration::from_millis(500)).expect("receive") {
            let c = s.user_header().frame_counter;
            let now = Instant::now();
            first.get_or_insert((c, now));
            last = Some((c, now));
            n += 1;
        }
    }
    match (first, last) {
        (Some((c0, t0)), Some((c1, t1))) if t1 > t0 => {
            (n, (c1 - c0) as f64 / (t1 - t0).as_secs_f64())
        }
        _ => (n, 0.0),
    }
}

#[test]
fn frames_are_consistent_across_processes() {
    let service = unique_service("frames");
    let _publisher = spawn_publisher(&service, "20");
    let sub = ParticleSubscriber::open(&service, Duration::from_secs(30), false).expect("open");

    let mut last_time = f64::NEG_INFINITY;
    let mut last_counter: Option<u64> = None;
    for _ in 0..40 {
        let s = sub
            .next_frame(Duration::from_secs(5))
            .expect("receive")
            .expect("a frame within 5 s");
        let h = check_frame(&s, |[x, y, z]| {
            x.abs() <= HALF_WIDTH && y.abs() <= HALF_WIDTH && (0.0..=HEIGHT).contains(&z)
        });
        assert_eq!(h.selection, SELECTION_ACTIVE);
        assert!(h.particle_count <= h.total_particles);
        assert!(
            s.payload().iter().all(|q| q.is_in_silo()),
            "inactive particle published"
        );
        assert!(
            h.simulation_time > last_time,
            "simulation time not increasing"
        );
        last_time = h.simulation_time;
        if let Some(c) = last_counter {
            assert_eq!(h.frame_counter, c + 1, "gap in frame counter at 20 Hz");
        }
        last_counter = Some(h.frame_counter);
    }
}

#[test]
fn killed_and_stalled_subscribers_cost_the_publisher_nothing() {
    let service = unique_service("kill");
    let _publisher = spawn_publisher(&service, "50");
    let meter = ParticleSubscriber::open(&service, Duration::from_secs(30), false).expect("open");
    // Stalled consumer: attached, never reads.
    let _stalled = ParticleSubscriber::open(&service, Duration::from_secs(5), false).expect("open");

    let mut monitor = spawn_example("flow_monitor", &["--service", &service]);
    let (_, before) = measure_rate(&meter, Duration::from_secs(2));
    assert!(
        before > 45.0,
        "publisher rate before the kill: {before:.1} Hz"
    );

    // SIGKILL mid-stream: the monitor holds samples and never detaches.
    monitor.0.kill().expect("kill -9 flow_monitor");
    let _ = monitor.0.wait();
    let (n, after) = measure_rate(&meter, Duration::from_secs(2));
    assert!(n > 0, "no frames after the kill");
    assert!(after > 45.0, "publisher rate after the kill: {after:.1} Hz");

    // A new subscriber process attaches and receives.
    let mut fresh = spawn_example("flow_monitor", &["--service", &service, "--frames", "10"]);
    let status = wait_with_timeout(&mut fresh.0, Duration::from_secs(30)).expect("monitor exit");
    assert!(status.success(), "new flow_monitor failed: {status}");
}

#[test]
fn publisher_restarts_after_kill9() {
    let service = unique_service("restart");
    let mut first = spawn_publisher(&service, "50");
    // This consumer outlives the crashed publisher, like an analysis process would.
    let sub = ParticleSubscriber::open(&service, Duration::from_secs(30), false).expect("open");
    assert!(sub
        .next_frame(Duration::from_secs(5))
        .expect("receive")
        .is_some());
    first.0.kill().expect("kill -9 publisher");
    let _ = first.0.wait();
    while sub.receive().expect("drain").is_some() {}

    let _second = spawn_publisher(&service, "50");
    // The restarted publisher counts from 0 again.
    let deadline = Instant::now() + Duration::from_secs(30);
    let mut got = None;
    while Instant::now() < deadline {
        if let Some(s) = sub.next_frame(Duration::from_millis(500)).expect("receive") {
            got = Some(s.user_header().frame_counter);
            if s.user_header().frame_counter < 20 {
                break;
            }
        }
    }
    let counter = got.expect("frames from the restarted publisher");
    assert!(
        counter < 20,
        "frame counter {counter} is not from the restarted publisher"
    );

    // A consumer attaching after the restart works too.
    let late = ParticleSubscriber::open(&service, Duration::from_secs(10), false).expect("open");
    assert!(late
        .next_frame(Duration::from_secs(5))
        .expect("receive")
        .is_some());
}

/// The Python consumer's interpreter: a skipped real-reader test must not count as passing.
fn python() -> String {
    common::python::python_importing("iceoryx2, numpy")
}

#[test]
fn python_consumer_reads_frames() {
    let py = python();
    let service = unique_service("python");
    let _publisher = spawn_publisher(&service, "20");
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/particle_monitor.py");
    let mut child = Command::new(py)
        .arg(script)
        .args(["--service", &service, "--frames", "20", "--check"])
        .stdout(Stdio::piped())
        .stderr(Stdio::inherit())
        .spawn()
        .expect("spawn python");
    let status = wait_with_timeout(&mut child, Duration::from_secs(60));
    let Some(status) = status else {
        let _ = child.kill();
        panic!("python consumer did not finish in 60 s");
    };
    let mut out = String::new();
    if let Some(mut stdout) = child.stdout.take() {
        use std::io::Read;
        let _ = stdout.read_to_string(&mut out);
    }
    assert!(status.success(), "python consumer failed: {status}\n{out}");
    assert!(out.contains("frames=20"), "unexpected output:\n{out}");
    assert!(out.contains("mass_in_silo="), "unexpected output:\n{out}");
}

/// The Python consumer started before its publisher waits up to `--timeout`, saying for which
/// service, then exits with a message (not a traceback); its default service is that of a
/// default `silo-dem node`.
#[test]
fn python_consumer_waits_for_its_publisher_and_says_so() {
    let py = python();
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/particle_monitor.py");
    let service = unique_service("absent");
    let out = Command::new(&py)
        .arg(&script)
        .args(["--service", &service, "--timeout", "1"])
        .output()
        .expect("run the Python consumer");
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(
        err.contains(&format!("waiting up to 1 s for {service}")),
        "{err}"
    );
    assert!(
        err.contains(&format!("no publisher on {service} within 1 s"))
            && !err.contains("Traceback"),
        "{err}"
    );
    let help = Command::new(&py)
        .arg(&script)
        .arg("--help")
        .output()
        .expect("run the Python consumer's --help");
    let help = String::from_utf8_lossy(&help.stdout);
    assert!(help.contains("silo_dem/silo_dem/particles"), "{help}");
}

/// `silo-dem simulate --shm` streams the discharge of a real run: frames from the solver's
/// arrays, the insert in the header, simulation time and frame counter increasing.
#[test]
fn simulate_publishes_the_discharge() {
    let manifest = env!("CARGO_MANIFEST_DIR");
    let service = unique_service("simulate");
    let out = format!(
        "{manifest}/target/test-out/simulate-shm-{}",
        std::process::id()
    );
    let child = Command::new(env!("CARGO_BIN_EXE_silo-dem"))
        .current_dir(manifest)
        .args([
            "simulate",
            "--duration",
            "0.6",
            "--out",
            &out,
            "--threads",
            "1",
        ])
        .args(["--shm", "--shm-service", &service])
        .args(["--set", "particles.count=600", "--set", "silo.width_m=0.2"])
        .args(["--set", "shm.publish_every_steps=2000"])
        .args([
            "--set",
            &format!("fill.cache_dir={manifest}/target/silo-dem-fills"),
        ])
        .env("RUST_LOG", "warn")
        .stdout(Stdio::null())
        .stderr(Stdio::inherit())
        .spawn()
        .expect("start silo-dem simulate");
    let _run = ChildGuard(child);
    // The first run fills the silo (cached afterwards): allow for it.
    let sub = ParticleSubscriber::open(&service, Duration::from_secs(180), false).expect("open");
    let mut last_time = f64::NEG_INFINITY;
    let mut last_counter: Option<u64> = None;
    for _ in 0..10 {
        let s = sub
            .next_frame(Duration::from_secs(30))
            .expect("receive")
            .expect("a frame within 30 s");
        let h = check_frame(&s, |[x, y, z]| {
            x.abs() <= 0.1 && y == 0.0 && z > -0.5 && z <= 0.7
        });
        assert_eq!(h.total_particles, 600);
        assert!(h.insert_enabled == 1 && (h.insert_vertex_angle_deg - 60.0).abs() < 1e-9);
        assert!(
            h.simulation_time > last_time,
            "simulation time not increasing"
        );
        last_time = h.simulation_time;
        if let Some(c) = last_counter {
            assert!(h.frame_counter > c, "frame counter not increasing");
        }
        last_counter = Some(h.frame_counter);
    }
    let _ = std::fs::remove_dir_all(&out);
}
