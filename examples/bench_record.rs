//! Recording benchmark: bytes per simulated second for the default topic set at 20 Hz, and the
//! cost per recorded message on the sending (solver) side.
//!
//! usage: bench_record [OUT.mcap] [simulated_seconds] [particles_per_cloud]
//! With particles_per_cloud > 0 a 1 Hz particle cloud is added (reported separately).

#[path = "../tests/common/synthetic.rs"]
mod synthetic;

use std::time::{Duration, Instant};

use silo_dem::msg::{encode_cdr, Clock, DischargeRate, InsertState, Time, WallPressure};
use silo_dem::record::{RecordOptions, Recorder};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let out = args
        .get(1)
        .cloned()
        .unwrap_or_else(|| "/tmp/bench_record.mcap".into());
    let sim_seconds: u64 = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(600);
    let particles: usize = args.get(3).and_then(|s| s.parse().ok()).unwrap_or(0);
    let rate_hz = 20u64;
    let node = "/silo_dem";
    let mut options = RecordOptions::for_node(node);
    if particles > 0 {
        options = options.with_particles(node);
    }
    // Large enough that nothing is dropped: the file size must cover every message.
    options.queue_capacity = 1 << 16;
    let recorder = Recorder::start(&out, options)?;
    let sender = recorder.sender();
    let base_ns = 1_700_000_000_000_000_000u64;
    let intervals = sim_seconds * rate_hz;
    let mut send_time = Duration::ZERO;
    let mut worst = Duration::ZERO;
    let mut sent = 0u64;
    let mut cloud_time = Duration::ZERO;
    let mut clouds = 0u64;
    let dt = 1.0 / rate_hz as f64;
    for i in 0..intervals {
        let t = synthetic::telemetry(i, dt);
        // Log time runs 1:1 with simulated time, so chunks close on the 1 s bound as in a
        // real-time run.
        let log = base_ns + i * (1_000_000_000 / rate_hz);
        let start = Instant::now();
        let mut n = sender.send_telemetry(&t, log) as u64;
        n += sender.send_clock(t.sim_time_s, log) as u64;
        if i % (60 * rate_hz) == 0 {
            n += sender.send_parameter_event(synthetic::angle_change_event(node, t.sim_time_s), log)
                as u64;
        }
        let took = start.elapsed();
        send_time += took;
        worst = worst.max(took);
        sent += n;
        if particles > 0 && i % rate_hz == 0 {
            let (p, v, l) = synthetic::particles(i, particles);
            let start = Instant::now();
            sender.send_particles(t.sim_time_s, &p, &v, &l, log)?;
            cloud_time += start.elapsed();
            clouds += 1;
        }
        // Let the writer keep up roughly as it would at real time (not timed).
        if i % 200 == 0 {
            std::thread::sleep(Duration::from_millis(1));
        }
    }
    let summary = recorder.finish()?;
    let per_msg_us = send_time.as_secs_f64() * 1e6 / sent.max(1) as f64;
    println!("recorded {sim_seconds} s simulated at {rate_hz} Hz into {out}");
    println!(
        "messages sent {sent}, dropped {}, chunks {}",
        summary.dropped, summary.chunks
    );
    for (topic, n) in &summary.messages {
        println!("  {topic}: {n}");
    }
    println!(
        "file size {} bytes = {:.0} bytes per simulated second",
        summary.bytes,
        summary.bytes as f64 / sim_seconds as f64
    );
    println!(
        "sending side: {per_msg_us:.2} µs per message (mean), {:.2} µs per {rate_hz} Hz interval, worst interval {:.1} µs",
        send_time.as_secs_f64() * 1e6 / intervals as f64,
        worst.as_secs_f64() * 1e6
    );
    // Uncompressed: CDR payloads of one interval plus the 31-byte MCAP message record each,
    // the size a noisy real run tends towards when zstd finds little to share.
    let t = synthetic::telemetry(1, dt);
    let clock = Clock {
        clock: Time::from_secs_f64(t.sim_time_s),
    };
    let payload = encode_cdr(&WallPressure::from(&t))?.len()
        + encode_cdr(&DischargeRate::from(&t))?.len()
        + encode_cdr(&InsertState::from(&t))?.len()
        + encode_cdr(&clock)?.len();
    println!(
        "uncompressed: {payload} payload bytes per interval, {} bytes per simulated second",
        (payload + 4 * 31) as u64 * rate_hz
    );
    if clouds > 0 {
        println!(
            "particle cloud ({particles} points): {:.1} µs per cloud on the sending side",
            cloud_time.as_secs_f64() * 1e6 / clouds as f64
        );
    }
    Ok(())
}
