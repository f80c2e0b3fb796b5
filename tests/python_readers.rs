#![cfg(feature = "record")]
//! Records synthetic telemetry on every topic, then lets the real Python readers (`mcap` +
//! `mcap-ros2-support`, `rosbags`) decode it and compare with what was published.
//!
//! `SILO_DEM_PYTHON` must name an interpreter with those packages (tests/run.sh makes the venv
//! from tests/python/requirements.txt); without it the tests fail rather than skip.

mod common;

use common::scratch::scratch;
use common::{python, synthetic};

use std::collections::BTreeMap;
use std::path::Path;
use std::process::Command;
use std::time::Duration;

use python::{python, run_python};

use serde_json::{json, Value};
use silo_dem::msg::{
    Clock, DischargeRate, Header, InsertState, ParameterEvent, PointCloud2, RosMessage, Time,
    WallPressure, FRAME_ID,
};
use silo_dem::record::{sim_time_ns, RecordOptions, RecordSender, Recorder, Topic};

#[derive(Default)]
struct Expected(BTreeMap<String, (String, Vec<Value>)>);

impl Expected {
    fn push<T: RosMessage>(&mut self, topic: &str, msg: &T) {
        let entry = self
            .0
            .entry(topic.to_string())
            .or_insert_with(|| (T::type_name().to_string(), Vec::new()));
        entry.1.push(serde_json::to_value(msg).unwrap());
    }
    fn count(&self, topic: &str) -> u64 {
        self.0.get(topic).map_or(0, |e| e.1.len() as u64)
    }
    fn write(&self, path: &Path) {
        let topics: serde_json::Map<String, Value> = self
            .0
            .iter()
            .map(|(k, (ty, msgs))| (k.clone(), json!({"type": ty, "messages": msgs})))
            .collect();
        std::fs::write(
            path,
            serde_json::to_string_pretty(&json!({ "topics": topics })).unwrap(),
        )
        .unwrap();
    }
}

#[test]
fn recording_is_read_back_by_the_python_readers() {
    let dir = scratch("python_readers");
    let node = "/plant1/silo_a";
    let options = RecordOptions::for_node(node).with_particles(node);
    let name = |topic: Topic| {
        options
            .topics
            .iter()
            .find(|t| t.topic == topic)
            .unwrap()
            .name
            .clone()
    };
    let file = dir.join("run.mcap");
    let bag_dir = dir.join("run_bag");
    let file_rec = Recorder::start(&file, options.clone()).unwrap();
    let bag_rec = Recorder::start_bag(&bag_dir, options.clone()).unwrap();
    let senders: [RecordSender; 2] = [file_rec.sender(), bag_rec.sender()];

    let mut expected = Expected::default();
    let base_ns = 1_700_000_000_000_000_000u64;
    let dt = 0.05;
    for i in 0..120u64 {
        let t = synthetic::telemetry(i, dt);
        // Synthetic wall times 40 ms apart: 4.8 s of log time, so chunks close on the 1 s bound.
        let log = base_ns + i * 40_000_000;
        for s in &senders {
            assert_eq!(s.send_telemetry(&t, log), 3);
            assert!(s.send_clock(t.sim_time_s, log));
        }
        expected.push(&name(Topic::WallPressure), &WallPressure::from(&t));
        expected.push(&name(Topic::DischargeRate), &DischargeRate::from(&t));
        expected.push(&name(Topic::Insert), &InsertState::from(&t));
        expected.push(
            &name(Topic::Clock),
            &Clock {
                clock: Time::from_secs_f64(t.sim_time_s),
            },
        );
        if i == 0 || i == 40 {
            let event = if i == 0 {
                ParameterEvent {
                    stamp: Time::from_secs_f64(0.0),
                    node: node.into(),
                    ..Default::default()
                }
            } else {
                synthetic::angle_change_event(node, t.sim_time_s)
            };
            for s in &senders {
                assert!(s.send_parameter_event(event.clone(), log));
            }
            expected.push(&name(Topic::ParameterEvents), &event);
        }
        if i % 20 == 0 {
            let (p, v, l) = synthetic::particles(i, 300);
            for s in &senders {
                assert!(s.send_particles(t.sim_time_s, &p, &v, &l, log).unwrap());
            }
            let header = Header {
                stamp: Time::from_secs_f64(t.sim_time_s),
                frame_id: FRAME_ID.into(),
            };
            expected.push(
                &name(Topic::Particles),
                &PointCloud2::from_particles(header, &p, &v, &l).unwrap(),
            );
        }
    }
    let file_summary = file_rec.finish().unwrap();
    let bag_summary = bag_rec.finish().unwrap();
    for summary in [&file_summary, &bag_summary] {
        assert_eq!(summary.dropped, 0);
        assert_eq!(summary.invalid, 0);
        for (topic, n) in &summary.messages {
            assert_eq!(*n, expected.count(topic), "{topic}");
        }
        // 4.8 s of log time with ≤ 1 s per chunk: at least 5 message chunks + the schema chunk.
        assert!(summary.chunks >= 6, "{summary:?}");
    }
    let total: u64 = file_summary.messages.iter().map(|m| m.1).sum();
    assert!(total >= 400, "{total} messages");
    let stem = bag_dir.file_name().unwrap().to_string_lossy().into_owned();
    let bag_file = bag_dir.join(format!("{stem}_0.mcap"));
    assert!(bag_file.exists() && bag_dir.join("metadata.yaml").exists());
    let expected_path = dir.join("expected.json");
    expected.write(&expected_path);

    let py = python();
    run_python(&py, "check_mcap.py", &[&file, &expected_path], &[]);
    run_python(&py, "check_mcap.py", &[&bag_file, &expected_path], &[]);
    run_python(
        &py,
        "check_rosbags.py",
        &[&file, &bag_dir, &expected_path],
        &[],
    );
}

#[test]
fn kill_9_keeps_every_complete_chunk() {
    let example = common::examples::example("record_forever");
    let dir = scratch("kill9");
    let file = dir.join("killed.mcap");
    let sent = dir.join("sent.jsonl");
    let mut child = Command::new(&example)
        .arg(&file)
        .arg(&sent)
        .arg("10")
        .spawn()
        .unwrap();
    std::thread::sleep(Duration::from_millis(2200));
    child.kill().unwrap(); // SIGKILL
    child.wait().unwrap();
    let bytes = std::fs::read(&file).unwrap();
    assert!(bytes.len() > 8, "nothing written");
    // Really cut off: no footer and end magic.
    assert_ne!(
        &bytes[bytes.len() - 8..],
        b"\x89MCAP0\r\n",
        "the file was finished, not killed"
    );
    assert!(sim_time_ns(1.0) == 1_000_000_000);
    let py = python();
    run_python(&py, "check_mcap.py", &[&file, &sent], &["--truncated"]);
}
