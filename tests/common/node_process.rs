//! `silo-dem node` as a child process for the tests with the Python DDS peers: the small, fast
//! silo, start-up until the solver discharges, SIGINT, and the peer scripts.
#![allow(dead_code)]

use std::io::{BufRead, BufReader};
use std::path::PathBuf;
use std::process::{Child, Command, Stdio};
use std::sync::mpsc;
use std::time::{Duration, Instant};

pub use super::python::python;

/// The test's own ROS node `name` (no rosout) on `domain`, to reach the node under test.
#[cfg(feature = "ros")]
pub fn test_node(domain: u16, name: &str) -> ros2_client::Node {
    use ros2_client::{Context, ContextOptions, NodeName, NodeOptions};
    let context = Context::with_options(ContextOptions::new().domain_id(domain)).unwrap();
    context
        .new_node(
            NodeName::new("/", name).unwrap(),
            NodeOptions::new().enable_rosout(false),
        )
        .unwrap()
}

/// A parameter client of the node `target` (e.g. "/silo_dem"), waiting up to `timeout` per call.
#[cfg(feature = "ros")]
pub fn param_client(
    own: &mut ros2_client::Node,
    target: &str,
    timeout: Duration,
) -> silo_dem::ros::param_client::ParamClient {
    silo_dem::ros::param_client::ParamClient::new(
        own,
        target,
        ros2_client::ServiceMapping::Enhanced,
        timeout,
    )
    .unwrap()
}

pub fn manifest_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// 600 particles in a 0.2 m silo, fill cached in target/silo-dem-fills, topics at 500 Hz of
/// simulation time.
pub fn fast_silo_args() -> Vec<String> {
    let cache = manifest_dir().join("target/silo-dem-fills");
    [
        "--set",
        "particles.count=600",
        "--set",
        "silo.width_m=0.2",
        "--set",
        &format!("fill.cache_dir={}", cache.display()),
        "--set",
        "publish_rate_hz=500",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect()
}

/// `--set` of an insert that moves fast enough for a test to see it arrive.
pub const FAST_INSERT: [&str; 2] = ["--set", "insert.max_angle_rate_deg_per_s=300"];

/// A domain of its own per test process and test, so parallel runs do not mix.
pub fn domain(offset: u16) -> u16 {
    120 + (std::process::id() % 50) as u16 * 2 + offset
}

pub fn scratch_dir(name: &str) -> PathBuf {
    let dir = manifest_dir()
        .join("target/ros-peer")
        .join(format!("{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// The node process; killed when the test ends, whatever happens.
pub struct Node {
    pub child: Child,
    /// Every stderr line.
    pub log: mpsc::Receiver<String>,
    /// The lines [`Node::start`] read up to "discharging".
    pub startup: Vec<String>,
}

impl Node {
    /// Starts `silo-dem node` with `extra` options and `ros_args` after `--ros-args`.
    pub fn spawn(domain: u16, extra: &[&str], ros_args: &[&str]) -> Node {
        Self::spawn_env(domain, extra, ros_args, &[])
    }

    /// [`Node::spawn`] with extra environment variables.
    pub fn spawn_env(
        domain: u16,
        extra: &[&str],
        ros_args: &[&str],
        env: &[(String, String)],
    ) -> Node {
        let mut cmd = Command::new(env!("CARGO_BIN_EXE_silo-dem"));
        cmd.arg("node")
            .args(fast_silo_args())
            .args(extra)
            .current_dir(manifest_dir())
            .env("ROS_DOMAIN_ID", domain.to_string())
            .env("RUST_LOG", "info,rustdds=warn,ros2_client=warn")
            .env("RUST_BACKTRACE", "0")
            .envs(env.iter().map(|(k, v)| (k, v)))
            .stdout(Stdio::null())
            .stderr(Stdio::piped());
        if !ros_args.is_empty() {
            cmd.arg("--ros-args").args(ros_args);
        }
        Node::spawn_command(cmd)
    }

    /// Starts `cmd` (a node, e.g. under `mpirun`), its stderr read line by line.
    pub fn spawn_command(mut cmd: Command) -> Node {
        let mut child = cmd.spawn().expect("start silo-dem node");
        let stderr = child.stderr.take().expect("stderr");
        let (tx, rx) = mpsc::channel();
        std::thread::spawn(move || {
            for line in BufReader::new(stderr).lines().map_while(Result::ok) {
                if tx.send(line).is_err() {
                    break;
                }
            }
        });
        Node {
            child,
            log: rx,
            startup: Vec::new(),
        }
    }

    /// Starts the node and returns once the solver is discharging.
    pub fn start(domain: u16, extra: &[&str], ros_args: &[&str]) -> Node {
        Self::start_env(domain, extra, ros_args, &[])
    }

    /// [`Node::start`] with extra environment variables.
    pub fn start_env(
        domain: u16,
        extra: &[&str],
        ros_args: &[&str],
        env: &[(String, String)],
    ) -> Node {
        let mut node = Node::spawn_env(domain, extra, ros_args, env);
        node.startup = node.wait_for_line("start discharging", Duration::from_secs(150), |l| {
            l.contains("silo_dem::ros::solver") && l.contains("discharging")
        });
        node
    }

    /// Reads stderr until a line is `ready`; the lines read, that one included. Fails the test
    /// (killing the node) when none is `within` the time, saying the node did not `what`.
    pub fn wait_for_line(
        &mut self,
        what: &str,
        within: Duration,
        ready: impl Fn(&str) -> bool,
    ) -> Vec<String> {
        let end = Instant::now() + within;
        let mut seen = Vec::new();
        loop {
            let left = end.saturating_duration_since(Instant::now());
            match self.log.recv_timeout(left) {
                Ok(line) => {
                    let done = ready(&line);
                    seen.push(line);
                    if done {
                        return seen;
                    }
                }
                Err(_) => {
                    let _ = self.child.kill();
                    panic!(
                        "the node did not {what} within {within:?}:\n{}",
                        seen.join("\n")
                    );
                }
            }
        }
    }

    /// Waits up to `timeout` for the process to end by itself (`None`: it has not).
    pub fn try_wait_exit(&mut self, timeout: Duration) -> Option<std::process::ExitStatus> {
        let end = Instant::now() + timeout;
        loop {
            if let Some(status) = self.child.try_wait().expect("wait for the node") {
                // The reader thread ends with the pipe.
                std::thread::sleep(Duration::from_millis(100));
                return Some(status);
            }
            if Instant::now() >= end {
                return None;
            }
            std::thread::sleep(Duration::from_millis(50));
        }
    }

    /// Waits for the process to end by itself; its exit status and whole stderr.
    pub fn wait_exit(mut self, timeout: Duration) -> (std::process::ExitStatus, String) {
        match self.try_wait_exit(timeout) {
            Some(status) => (status, self.drain_log()),
            None => panic!(
                "the node did not exit within {timeout:?}; log:\n{}",
                self.drain_log()
            ),
        }
    }

    /// SIGINT, then wait for a clean exit.
    pub fn interrupt(self, timeout: Duration) -> std::process::ExitStatus {
        let status = Command::new("kill")
            .args(["-INT", &self.child.id().to_string()])
            .status()
            .expect("run kill");
        assert!(status.success(), "kill -INT failed");
        self.wait_exit(timeout).0
    }

    pub fn drain_log(&self) -> String {
        self.log.try_iter().collect::<Vec<_>>().join("\n")
    }
}

impl Drop for Node {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// Runs a peer script of tests/python to the end and asserts it passed.
pub fn run_peer(script: &str, domain: u16, args: &[&str]) {
    let (passed, text) = peer_output(script, domain, args);
    assert!(passed, "Python peer {script} failed:\n{text}");
}

/// Runs a peer script of tests/python to the end: whether it passed, and its stdout (printed,
/// and its stderr too).
pub fn peer_output(script: &str, domain: u16, args: &[&str]) -> (bool, String) {
    let out = Command::new(python())
        .arg(manifest_dir().join("tests/python").join(script))
        .args(["--domain", &domain.to_string()])
        .args(args)
        .output()
        .expect("run the Python peer");
    let text = String::from_utf8_lossy(&out.stdout).into_owned();
    println!("{text}");
    eprintln!("{}", String::from_utf8_lossy(&out.stderr));
    (out.status.success(), text)
}
