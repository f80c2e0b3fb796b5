//! Cost of one shared-memory frame versus the same frame CDR-serialised for DDS.
//!
//! cargo run --release --example shm_bench
//!
//! * publish: `ParticlePublisher::publish` (loan, fill from the SoA arrays, send, notify) with
//!   one subscriber attached, median and p99 over many frames;
//! * latency: start of `publish` -> subscriber thread (own iceoryx2 node, woken by the event) has the
//!   sample, measured with the wall clock written into the header's `step` field;
//! * CDR: the same frame as a DDS topic would carry it, serialised into a Vec<u8>
//!   (4-byte CDR_LE encapsulation header + header fields + sequence<ParticleState>), by hand
//!   into a reused buffer, by hand into a fresh Vec, and with `cdr-encoding` + serde.
//!   Only serialisation is counted: the DDS send itself would come on top.

use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use byteorder::LittleEndian;
use serde::Serialize;
use silo_dem::math::vec3;
use silo_dem::particles::{ParticleSet, ParticleSpec};
use silo_dem::shm::{FrameInfo, ParticlePublisher, ParticleSubscriber};

fn now_ns() -> u64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map(|d| d.as_nanos() as u64)
        .unwrap_or(0)
}

fn make_set(n: usize) -> ParticleSet {
    let mut set = ParticleSet::new();
    let mut s = 0x1234_5678_u64;
    let mut r = || {
        s = s
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (s >> 11) as f64 / (1u64 << 53) as f64
    };
    for i in 0..n {
        set.add(ParticleSpec {
            position: vec3(r() * 0.2 - 0.1, r() * 0.2 - 0.1, r() * 0.4),
            velocity: vec3(r() - 0.5, r() - 0.5, -r()),
            radius: 0.002,
            density: 1033.0,
            material: 0,
            layer: (i % 4) as u8,
        });
        set.angular_velocity[i] = vec3(r(), r(), r());
    }
    set
}

fn stats(mut v: Vec<f64>) -> (f64, f64) {
    v.sort_by(|a, b| a.total_cmp(b));
    if v.is_empty() {
        return (f64::NAN, f64::NAN);
    }
    let med = v[v.len() / 2];
    let p99 = v[(v.len() * 99 / 100).min(v.len() - 1)];
    (med, p99)
}

#[derive(Serialize)]
struct CdrParticle {
    id: u32,
    position: [f64; 3],
    velocity: [f64; 3],
    angular_velocity: [f64; 3],
    radius: f64,
    layer: u8,
    flags: u8,
}

#[derive(Serialize)]
struct CdrFrame {
    step: u64,
    simulation_time: f64,
    frame_counter: u64,
    particle_count: u32,
    insert_enabled: bool,
    insert_vertex_angle_deg: f64,
    insert_height_above_orifice: f64,
    insert_base_radius: f64,
    particles: Vec<CdrParticle>,
}

/// CDR alignment is relative to the start of the payload after the encapsulation header.
fn align(buf: &mut Vec<u8>, to: usize) {
    let body = buf.len() - 4;
    let pad = (to - body % to) % to;
    buf.resize(buf.len() + pad, 0);
}
fn put_f64(buf: &mut Vec<u8>, v: f64) {
    align(buf, 8);
    buf.extend_from_slice(&v.to_le_bytes());
}
fn put_u64(buf: &mut Vec<u8>, v: u64) {
    align(buf, 8);
    buf.extend_from_slice(&v.to_le_bytes());
}
fn put_u32(buf: &mut Vec<u8>, v: u32) {
    align(buf, 4);
    buf.extend_from_slice(&v.to_le_bytes());
}

/// Hand-written CDR (XCDR1, little endian) of the frame, straight from the SoA arrays.
fn cdr_by_hand(buf: &mut Vec<u8>, set: &ParticleSet, step: u64, time: f64, frame: u64) {
    buf.clear();
    buf.extend_from_slice(&[0x00, 0x01, 0x00, 0x00]); // CDR_LE encapsulation
    put_u64(buf, step);
    put_f64(buf, time);
    put_u64(buf, frame);
    put_u32(buf, set.len() as u32);
    buf.push(1);
    put_f64(buf, 60.0);
    put_f64(buf, 0.05);
    put_f64(buf, 0.03);
    put_u32(buf, set.len() as u32); // sequence length
    for i in 0..set.len() {
        put_u32(buf, set.tag[i]);
        for v in [&set.position[i], &set.velocity[i], &set.angular_velocity[i]] {
            put_f64(buf, v.x);
            put_f64(buf, v.y);
            put_f64(buf, v.z);
        }
        put_f64(buf, set.radius[i]);
        buf.push(set.layer[i]);
        buf.push(set.flags[i]);
    }
}

fn cdr_by_serde(set: &ParticleSet, step: u64, time: f64, frame: u64) -> Vec<u8> {
    let msg = CdrFrame {
        step,
        simulation_time: time,
        frame_counter: frame,
        particle_count: set.len() as u32,
        insert_enabled: true,
        insert_vertex_angle_deg: 60.0,
        insert_height_above_orifice: 0.05,
        insert_base_radius: 0.03,
        particles: (0..set.len())
            .map(|i| CdrParticle {
                id: set.tag[i],
                position: set.position[i].into(),
                velocity: set.velocity[i].into(),
                angular_velocity: set.angular_velocity[i].into(),
                radius: set.radius[i],
                layer: set.layer[i],
                flags: set.flags[i],
            })
            .collect(),
    };
    let mut out = Vec::with_capacity(4 + set.len() * 96);
    out.extend_from_slice(&[0x00, 0x01, 0x00, 0x00]);
    match cdr_encoding::to_writer::<_, LittleEndian, _>(&mut out, &msg) {
        Ok(()) => out,
        Err(e) => {
            eprintln!("cdr-encoding failed: {e}");
            Vec::new()
        }
    }
}

fn bench_size(n: usize, frames: usize, rate_hz: f64) -> Result<(), Box<dyn std::error::Error>> {
    let set = make_set(n);
    let service = format!("silo_dem/bench_{}_{n}/particles", std::process::id());
    let mut publisher = ParticlePublisher::new(&service, n)?;

    // Publishing cost with nobody listening.
    let mut alone = Vec::new();
    for f in 0..frames.min(500) {
        let s = publisher.publish(
            &set,
            &FrameInfo {
                step: f as u64,
                ..Default::default()
            },
        )?;
        alone.push(s.elapsed.as_secs_f64() * 1e6);
    }

    // Subscriber in its own thread with its own node, blocking on the event.
    let (ready_tx, ready_rx) = std::sync::mpsc::channel();
    let sub_service = service.clone();
    let expected = frames;
    let handle = std::thread::spawn(move || -> Result<Vec<f64>, String> {
        let sub = ParticleSubscriber::open(&sub_service, Duration::from_secs(5), false)
            .map_err(|e| e.to_string())?;
        let _ = ready_tx.send(());
        let mut lat = Vec::with_capacity(expected);
        let deadline = Instant::now() + Duration::from_secs(120);
        let mut last = Instant::now();
        // Frames lost to overflow never arrive: stop once the stream went quiet.
        while lat.len() < expected
            && Instant::now() < deadline
            && (lat.is_empty() || last.elapsed() < Duration::from_secs(1))
        {
            if let Some(sample) = sub
                .next_frame(Duration::from_millis(200))
                .map_err(|e| e.to_string())?
            {
                last = Instant::now();
                let sent = sample.user_header().step;
                if sent > 1_000_000_000 {
                    lat.push(now_ns().saturating_sub(sent) as f64 / 1e3);
                }
            }
        }
        Ok(lat)
    });
    ready_rx.recv_timeout(Duration::from_secs(10))?;
    // Let the subscriber reach its wait; the history sample it gets on connect carries no
    // timestamp and is skipped.
    std::thread::sleep(Duration::from_millis(100));

    let period = Duration::from_secs_f64(1.0 / rate_hz);
    let mut cost = Vec::with_capacity(frames);
    let mut fill = Vec::with_capacity(frames);
    let mut next = Instant::now();
    for f in 0..frames {
        let s = publisher.publish(
            &set,
            &FrameInfo {
                step: now_ns(),
                simulation_time: f as f64 * 1e-3,
                ..Default::default()
            },
        )?;
        cost.push(s.elapsed.as_secs_f64() * 1e6);
        fill.push(s.fill.as_secs_f64() * 1e6);
        next += period;
        let now = Instant::now();
        if next > now {
            std::thread::sleep(next - now);
        }
    }
    let lat = handle.join().map_err(|_| "subscriber thread panicked")??;

    // CDR paths.
    let mut buf = Vec::new();
    let mut hand_reused = Vec::new();
    let mut hand_fresh = Vec::new();
    let mut serde_path = Vec::new();
    let mut bytes = 0;
    for f in 0..frames.min(300) {
        let t = Instant::now();
        cdr_by_hand(&mut buf, &set, f as u64, 0.0, f as u64);
        hand_reused.push(t.elapsed().as_secs_f64() * 1e6);
        std::hint::black_box(&buf);

        let t = Instant::now();
        let mut fresh = Vec::new();
        cdr_by_hand(&mut fresh, &set, f as u64, 0.0, f as u64);
        std::hint::black_box(&fresh);
        hand_fresh.push(t.elapsed().as_secs_f64() * 1e6);

        let t = Instant::now();
        let v = cdr_by_serde(&set, f as u64, 0.0, f as u64);
        serde_path.push(t.elapsed().as_secs_f64() * 1e6);
        bytes = v.len();
        std::hint::black_box(v);
    }

    let (a_med, a_p99) = stats(alone);
    let (c_med, c_p99) = stats(cost);
    let (f_med, f_p99) = stats(fill);
    let (l_med, l_p99) = stats(lat.clone());
    let (h_med, _) = stats(hand_reused);
    let (hf_med, _) = stats(hand_fresh);
    let (s_med, _) = stats(serde_path);
    println!(
        "== {n} particles ({} kB shm frame, {} kB CDR) ==",
        n * 88 / 1000,
        bytes / 1000
    );
    println!("  shm publish, no subscriber : median {a_med:8.1} us   p99 {a_p99:8.1} us");
    println!("  shm publish, 1 subscriber  : median {c_med:8.1} us   p99 {c_p99:8.1} us   ({frames} frames at {rate_hz} Hz)");
    println!("    of which loan + fill     : median {f_med:8.1} us   p99 {f_p99:8.1} us");
    println!(
        "  end-to-end latency (thread): median {l_med:8.1} us   p99 {l_p99:8.1} us   ({} samples)",
        lat.len()
    );
    println!(
        "  CDR by hand, reused buffer : median {h_med:8.1} us   ({:.1}x shm)",
        h_med / c_med
    );
    println!(
        "  CDR by hand, fresh Vec     : median {hf_med:8.1} us   ({:.1}x shm)",
        hf_med / c_med
    );
    println!(
        "  CDR cdr-encoding + serde   : median {s_med:8.1} us   ({:.1}x shm)",
        s_med / c_med
    );
    Ok(())
}

fn main() {
    // iceoryx2 warns on stderr that no config file exists; the defaults are intended.
    iceoryx2::prelude::set_log_level_from_env_or(iceoryx2::prelude::LogLevel::Error);
    let runs = [(4_000usize, 3000usize, 500.0), (100_000, 500, 100.0)];
    for (n, frames, rate) in runs {
        if let Err(e) = bench_size(n, frames, rate) {
            eprintln!("shm_bench: {n} particles failed: {e}");
            std::process::exit(1);
        }
    }
}
