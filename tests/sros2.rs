//! SROS2 process tests: `silo-dem node` secured with a keystore made by
//! launch_config/security/create_keystore.sh, and examples/sros2_peer as secured, monitoring
//! and credential-less peers. Needs the `security` feature (`bash tests/run.sh --security`).

mod common;

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use common::node_process::{domain, manifest_dir, scratch_dir, Node};
use serde_json::Value;

const ANGLE: &str = "insert.vertex_angle_deg";

/// A keystore with the node's, a full peer's and a monitoring peer's enclaves.
fn keystore(name: &str) -> PathBuf {
    let dir = scratch_dir(&format!("sros2-{name}")).join("keystore");
    let out = Command::new("bash")
        .arg(manifest_dir().join("launch_config/security/create_keystore.sh"))
        .arg(&dir)
        .args([
            "/silo_dem:full",
            "/silo_dem_peer:full",
            "/silo_dem_monitor:monitor",
        ])
        .output()
        .expect("run create_keystore.sh");
    assert!(
        out.status.success(),
        "create_keystore.sh failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    dir
}

fn secure_env(keystore: &Path, strategy: &str) -> Vec<(String, String)> {
    vec![
        ("ROS_SECURITY_ENABLE".into(), "true".into()),
        ("ROS_SECURITY_STRATEGY".into(), strategy.into()),
        (
            "ROS_SECURITY_KEYSTORE".into(),
            keystore.display().to_string(),
        ),
    ]
}

fn peer_exe() -> PathBuf {
    // `cargo test` builds the examples next to the test binary's directory.
    let exe = std::env::current_exe().unwrap();
    exe.parent()
        .unwrap()
        .parent()
        .unwrap()
        .join("examples/sros2_peer")
}

/// Runs the peer once; its JSON line. `env` empty: a peer without credentials.
fn peer(domain: u16, env: &[(String, String)], enclave: Option<&str>, args: &[&str]) -> Value {
    let mut cmd = Command::new(peer_exe());
    cmd.env("ROS_DOMAIN_ID", domain.to_string())
        .env_remove("ROS_SECURITY_ENABLE")
        .env_remove("ROS_SECURITY_KEYSTORE")
        .env_remove("ROS_SECURITY_STRATEGY")
        .env_remove("ROS_SECURITY_ENCLAVE_OVERRIDE")
        .env("RUST_LOG", "off")
        .envs(env.iter().map(|(k, v)| (k, v)));
    if let Some(e) = enclave {
        cmd.args(["--enclave", e]);
    }
    // A peer that outlives every window it was given is hung (a RustDDS deadlock, see
    // examples/sros2_peer.rs): fail the test instead of hanging it.
    let mut child = cmd
        .args(args)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("run sros2_peer");
    let end = Instant::now() + Duration::from_secs(120);
    while child.try_wait().expect("wait for sros2_peer").is_none() {
        if Instant::now() > end {
            let _ = child.kill();
            panic!("sros2_peer {args:?} still running after 120 s");
        }
        std::thread::sleep(Duration::from_millis(100));
    }
    let out = child.wait_with_output().expect("sros2_peer output");
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "sros2_peer {args:?} failed: {stdout}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let line = stdout.lines().last().unwrap_or_default();
    serde_json::from_str(line).unwrap_or_else(|e| panic!("peer output {line:?}: {e}"))
}

/// A fresh keystore and `silo-dem node` under Enforce with the `/silo_dem` enclave, on the
/// test's domain `offset`: the domain, the peers' security environment, the node.
fn secured_node(name: &str, offset: u16) -> (u16, Vec<(String, String)>, Node) {
    let env = secure_env(&keystore(name), "Enforce");
    let d = domain(offset);
    let node = Node::start_env(d, &[], &["--enclave", "/silo_dem"], &env);
    (d, env, node)
}

// Each peer call is a participant of its own: the node authenticates it and exchanges keys
// anew every time. The set reply is not 4-byte aligned: vendor/rustdds/PATCHED.md change 4.
#[test]
fn secured_parameter_services_follow_the_permissions() {
    let (d, env, node) = secured_node("params", 0);

    // A secured peer with full permissions: set, then read back.
    let set = peer(d, &env, Some("/silo_dem_peer"), &["set", ANGLE, "90", "20"]);
    assert_eq!(set["set"], "ok", "{set}");
    let get = peer(d, &env, Some("/silo_dem_peer"), &["get", ANGLE, "20"]);
    assert_eq!(get["get"], 90.0, "{get}");

    // No credentials: no service, nothing changes.
    let set = peer(d, &[], None, &["set", ANGLE, "45", "5"]);
    assert_eq!(set["set"], "timeout", "{set}");
    let get = peer(d, &[], None, &["get", ANGLE, "5"]);
    assert_eq!(get["get"], "timeout", "{get}");

    // Monitoring: reads parameters, but its set client is refused by access control.
    let get = peer(d, &env, Some("/silo_dem_monitor"), &["get", ANGLE, "20"]);
    assert_eq!(get["get"], 90.0, "{get}");
    let set = peer(
        d,
        &env,
        Some("/silo_dem_monitor"),
        &["set", ANGLE, "45", "5"],
    );
    assert_eq!(set["set"], "denied", "{set}");
    assert!(
        set["error"].as_str().unwrap_or("").contains("security"),
        "{set}"
    );

    // Neither the credential-less nor the monitoring set reached the node.
    let get = peer(d, &env, Some("/silo_dem_peer"), &["get", ANGLE, "20"]);
    assert_eq!(get["get"], 90.0, "{get}");
    node.interrupt(Duration::from_secs(30));
}

// /clock was lost in about one secured call in three while the peer's spinner created its
// readers at the same time as the peer's own subscription (docs/security.md, "Known
// issues"); examples/sros2_peer now subscribes first.
#[test]
fn secured_clock_reaches_secured_peers_only() {
    let (d, env, node) = secured_node("clock", 4);
    let clock = peer(d, &env, Some("/silo_dem_peer"), &["clock", "30"]);
    assert!(clock["clock"].as_u64().unwrap_or(0) > 0, "{clock}");
    let clock = peer(d, &[], None, &["clock", "8"]);
    assert_eq!(clock["clock"], 0, "{clock}");
    let clock = peer(d, &env, Some("/silo_dem_monitor"), &["clock", "30"]);
    assert!(clock["clock"].as_u64().unwrap_or(0) > 0, "{clock}");
    node.interrupt(Duration::from_secs(30));
}

#[test]
fn a_tampered_permissions_file_is_refused_at_start() {
    let ks = keystore("tampered");
    let p7s = ks.join("enclaves/silo_dem_monitor/permissions.p7s");
    let text = std::fs::read_to_string(&p7s).unwrap();
    // Widen the monitor's rights without re-signing.
    let forged = text
        .replace("<deny_rule>", "<allow_rule>")
        .replace("</deny_rule>", "</allow_rule>");
    assert_ne!(text, forged);
    std::fs::write(&p7s, forged).unwrap();
    let node = Node::spawn_env(
        domain(1),
        &[],
        &["--enclave", "/silo_dem_monitor"],
        &secure_env(&ks, "Enforce"),
    );
    let (status, log) = node.wait_exit(Duration::from_secs(60));
    assert!(
        !status.success(),
        "a forged permissions.p7s was accepted:\n{log}"
    );
    assert!(log.contains("secured DDS participant"), "{log}");
    assert!(!log.contains("discharging"), "{log}");
}

#[test]
fn enforce_names_the_missing_file_and_permissive_runs_unsecured() {
    let ks = keystore("missing");
    let key = ks.join("enclaves/silo_dem/key.pem");
    std::fs::remove_file(&key).unwrap();
    let node = Node::spawn_env(
        domain(2),
        &[],
        &["--enclave", "/silo_dem"],
        &secure_env(&ks, "Enforce"),
    );
    let (status, log) = node.wait_exit(Duration::from_secs(60));
    assert!(!status.success(), "started without key.pem:\n{log}");
    assert!(log.contains(&key.display().to_string()), "{log}");

    // Permissive: a warning, then an unsecured node a credential-less peer can use.
    let d = domain(3);
    let node = Node::start_env(
        d,
        &[],
        &["--enclave", "/silo_dem"],
        &secure_env(&ks, "Permissive"),
    );
    let warned = node
        .startup
        .iter()
        .any(|l| l.contains("WARN") && l.contains("key.pem is missing") && l.contains("UNSECURED"));
    assert!(
        warned,
        "no Permissive warning:\n{}",
        node.startup.join("\n")
    );
    let clock = peer(d, &[], None, &["clock", "30"]);
    assert!(clock["clock"].as_u64().unwrap_or(0) > 0, "{clock}");
    node.interrupt(Duration::from_secs(30));
}

// One secured participant, endpoints and topics created from two threads at once (a
// ros2-client spinner creating its readers while `main` creates a client). RustDDS took the
// participant and security-plugins locks in opposite orders there and could hang for good:
// vendor/rustdds/PATCHED.md change 6. A hang fails the test after a bound far above a run.
// Each reader/writer pair has a topic of its own: many matched endpoints on one secured topic
// hang RustDDS another way (docs/security.md, known issues), which this test is not about.
#[test]
fn endpoints_and_topics_created_from_two_threads_do_not_deadlock() {
    use ros2_client::dds::rustdds::{
        DomainParticipantBuilder, DomainParticipantSecurityConfigFiles, QosPolicyBuilder, TopicKind,
    };
    use std::sync::atomic::{AtomicBool, Ordering};
    use std::sync::{mpsc, Arc};

    let ks = keystore("two-threads");
    let dp = DomainParticipantBuilder::new(domain(5))
        .builtin_security(
            DomainParticipantSecurityConfigFiles::with_ros_default_names(
                ks.join("enclaves/silo_dem"),
                String::new(),
            ),
        )
        .build()
        .expect("secured DomainParticipant");
    let qos = QosPolicyBuilder::new().build();
    const TYPE: &str = "std_msgs::msg::dds_::String_";
    const ENDPOINT_PAIRS: usize = 40;
    let endpoints_done = Arc::new(AtomicBool::new(false));
    let (done_tx, done_rx) = mpsc::channel::<(&str, usize)>();

    // Thread "topics", until the endpoints are made: create_topic takes the participant lock,
    // then the plugins lock. Re-creating a name only updates its topic cache.
    let (p, q, stop, tx) = (
        dp.clone(),
        qos.clone(),
        endpoints_done.clone(),
        done_tx.clone(),
    );
    std::thread::spawn(move || {
        let mut n = 0;
        while !stop.load(Ordering::Relaxed) {
            let name = format!("rt/two_threads_{}", n % 16);
            p.create_topic(name, TYPE.into(), &q, TopicKind::NoKey)
                .expect("create_topic");
            n += 1;
        }
        let _ = tx.send(("topics", n));
    });

    // Thread "endpoints": creating a reader or writer took the plugins lock and then (before
    // change 6) the participant lock.
    let (p, q, stop, tx) = (dp.clone(), qos.clone(), endpoints_done, done_tx);
    std::thread::spawn(move || {
        // Stops the topics thread even if this one panics.
        struct SetOnDrop(Arc<AtomicBool>);
        impl Drop for SetOnDrop {
            fn drop(&mut self) {
                self.0.store(true, Ordering::Relaxed);
            }
        }
        let _stop = SetOnDrop(stop);
        let subscriber = p.create_subscriber(&q).expect("create_subscriber");
        let publisher = p.create_publisher(&q).expect("create_publisher");
        let mut kept = Vec::new();
        for i in 0..ENDPOINT_PAIRS {
            let topic = p
                .create_topic(
                    format!("rt/two_threads_data_{i}"),
                    TYPE.into(),
                    &q,
                    TopicKind::NoKey,
                )
                .expect("create_topic");
            let reader = subscriber
                .create_datareader_no_key_cdr::<String>(&topic, None)
                .expect("create_datareader");
            let writer = publisher
                .create_datawriter_no_key_cdr::<String>(&topic, None)
                .expect("create_datawriter");
            kept.push((reader, writer));
        }
        let _ = tx.send(("endpoints", kept.len()));
    });

    let bound = Duration::from_secs(180);
    let end = Instant::now() + bound;
    let mut finished = Vec::new();
    while finished.len() < 2 {
        let left = end.saturating_duration_since(Instant::now());
        match done_rx.recv_timeout(left) {
            Ok(done) => finished.push(done),
            Err(mpsc::RecvTimeoutError::Disconnected) => {
                panic!("a thread failed (its panic is above); finished: {finished:?}")
            }
            Err(mpsc::RecvTimeoutError::Timeout) => panic!(
                "endpoint creation on one secured participant hung: after {bound:?} only {finished:?} \
                 of the threads \"topics\" and \"endpoints\" finished (a RustDDS \
                 deadlock; the lock-order one is vendor/rustdds/PATCHED.md change 6)"
            ),
        }
    }
    let count = |name: &str| finished.iter().find(|f| f.0 == name).map(|f| f.1);
    assert_eq!(count("endpoints"), Some(ENDPOINT_PAIRS), "{finished:?}");
    // The topics thread runs until the endpoints are made: the two overlapped.
    assert!(count("topics").unwrap_or(0) > 0, "{finished:?}");
}
