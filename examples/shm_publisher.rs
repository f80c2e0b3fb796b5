//! Synthetic publisher for testing shared-memory consumers before the real node runs.
//!
//! Particles fall through a box (|x|,|y| <= half_width, 0 <= z <= height) and funnel to an
//! outlet at z = 0, |x| < outlet/2; near the walls they move slowly, so the consumers see a
//! low-speed zone. A particle reaching the outlet is discharged (flag DISCHARGED, not
//! published) and re-inserted at the top 0.1 s later with RECIRCULATED.
//!
//! cargo run --example shm_publisher -- [--service NAME] [--particles N] [--rate HZ]
//!     [--frames N] [--all]
//! Prints one status line per second on stderr.

use std::time::{Duration, Instant};

use silo_dem::math::vec3;
use silo_dem::particles::{flags, ParticleSet, ParticleSpec};
use silo_dem::shm::{
    particles_service_name, FrameInfo, InsertGeometry, ParticlePublisher, Selection,
};

const HALF_WIDTH: f64 = 0.1;
const HEIGHT: f64 = 0.4;
const OUTLET_HALF_WIDTH: f64 = 0.01;
const RADIUS: f64 = 0.002;
const REINSERT_DELAY: f64 = 0.1;

struct Args {
    service: String,
    particles: usize,
    rate: f64,
    frames: u64,
    all: bool,
}

fn parse_args() -> Result<Args, String> {
    let mut a = Args {
        service: particles_service_name("synthetic"),
        particles: 4000,
        rate: 50.0,
        frames: 0,
        all: false,
    };
    let mut it = std::env::args().skip(1);
    while let Some(flag) = it.next() {
        let mut value = || it.next().ok_or(format!("{flag} needs a value"));
        match flag.as_str() {
            "--service" => a.service = value()?,
            "--particles" => a.particles = value()?.parse().map_err(|e| format!("{e}"))?,
            "--rate" => a.rate = value()?.parse().map_err(|e| format!("{e}"))?,
            "--frames" => a.frames = value()?.parse().map_err(|e| format!("{e}"))?,
            "--all" => a.all = true,
            other => return Err(format!("unknown argument {other}")),
        }
    }
    if a.rate <= 0.0 || !a.rate.is_finite() {
        return Err("--rate must be positive".into());
    }
    Ok(a)
}

/// xorshift64*: deterministic, no extra dependency.
struct Rng(u64);
impl Rng {
    fn uniform(&mut self) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        (self.0.wrapping_mul(0x2545_f491_4f6c_dd1d) >> 11) as f64 / (1u64 << 53) as f64
    }
    fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.uniform()
    }
}

fn main() {
    // iceoryx2 warns on stderr that no config file exists; the defaults are intended.
    iceoryx2::prelude::set_log_level_from_env_or(iceoryx2::prelude::LogLevel::Error);
    if let Err(e) = run() {
        eprintln!("shm_publisher: {e}");
        std::process::exit(1);
    }
}

fn run() -> Result<(), Box<dyn std::error::Error>> {
    let args = parse_args()?;
    let mut rng = Rng(0x9e37_79b9_7f4a_7c15);
    let mut set = ParticleSet::new();
    for i in 0..args.particles {
        set.add(ParticleSpec {
            position: vec3(
                rng.range(-HALF_WIDTH, HALF_WIDTH),
                rng.range(-HALF_WIDTH, HALF_WIDTH),
                rng.range(0.0, HEIGHT),
            ),
            velocity: vec3(0.0, 0.0, 0.0),
            radius: RADIUS * rng.range(0.9, 1.1),
            density: 1033.0,
            material: 0,
            layer: (i % 4) as u8,
        });
    }
    let mut discharged_at = vec![0.0f64; set.len()];

    let mut publisher = ParticlePublisher::new(&args.service, args.particles)?;
    if args.all {
        publisher.set_selection(Selection::All);
    }
    eprintln!(
        "shm_publisher: {} particles on {} at {} Hz",
        args.particles, args.service, args.rate
    );

    let period = Duration::from_secs_f64(1.0 / args.rate);
    let dt = 1.0 / args.rate; // simulated time runs at wall-clock speed
    let insert = InsertGeometry {
        enabled: true,
        vertex_angle_deg: 60.0,
        height_above_orifice: 0.05,
        base_radius: 0.03,
    };
    let start = Instant::now();
    let mut next = start;
    let mut frame: u64 = 0;
    let mut window = (Instant::now(), 0u64, Duration::ZERO);
    let mut time = 0.0;
    loop {
        time += dt;
        step(&mut set, &mut discharged_at, &mut rng, time, dt);
        let info = FrameInfo {
            step: frame * 100,
            simulation_time: time,
            insert,
        };
        match publisher.publish(&set, &info) {
            Ok(stats) => {
                window.1 += 1;
                window.2 += stats.elapsed;
            }
            // The solver would log and carry on; so does this stand-in.
            Err(e) => eprintln!("shm_publisher: publish failed: {e}"),
        }
        frame += 1;
        if window.0.elapsed() >= Duration::from_secs(1) {
            let secs = window.0.elapsed().as_secs_f64();
            eprintln!(
                "shm_publisher: frame {frame} rate {:.1} Hz publish {:.1} us/frame active {}",
                window.1 as f64 / secs,
                window.2.as_secs_f64() * 1e6 / window.1.max(1) as f64,
                set.active_count()
            );
            window = (Instant::now(), 0, Duration::ZERO);
        }
        if args.frames > 0 && frame >= args.frames {
            return Ok(());
        }
        // Absolute schedule: the rate does not drift with the cost of a frame.
        next += period;
        let now = Instant::now();
        if next > now {
            std::thread::sleep(next - now);
        } else {
            next = now;
        }
    }
}

/// Funnel flow: fast on the centre line, slow near the side walls.
fn step(set: &mut ParticleSet, discharged_at: &mut [f64], rng: &mut Rng, time: f64, dt: f64) {
    for (i, discharged) in discharged_at.iter_mut().enumerate() {
        if !set.is_active(i) {
            if time - *discharged >= REINSERT_DELAY {
                set.position[i] = vec3(
                    rng.range(-HALF_WIDTH, HALF_WIDTH),
                    rng.range(-HALF_WIDTH, HALF_WIDTH),
                    HEIGHT,
                );
                set.flags[i] = flags::ACTIVE | flags::RECIRCULATED;
            }
            continue;
        }
        let p = set.position[i];
        let closeness = 1.0 - (p.x.abs() / HALF_WIDTH).min(1.0);
        let speed = 0.02 + 0.8 * closeness.powi(4);
        // Converge on the outlet in x while falling, keep y inside the box.
        let v = vec3(-p.x * 2.0 * speed, -p.y * 0.5 * speed, -speed);
        let mut q = p + v * dt;
        q.x = q.x.clamp(-HALF_WIDTH, HALF_WIDTH);
        q.y = q.y.clamp(-HALF_WIDTH, HALF_WIDTH);
        set.velocity[i] = v;
        set.angular_velocity[i] = vec3(0.0, v.x / RADIUS, 0.0);
        if q.z <= 0.0 {
            if q.x.abs() < OUTLET_HALF_WIDTH * 4.0 {
                set.position[i] = vec3(q.x, q.y, 0.0);
                set.deactivate(i);
                *discharged = time;
            } else {
                // Resting on the floor beside the outlet: stagnant material.
                set.position[i] = vec3(q.x * 0.99, q.y, 0.0);
                set.velocity[i] = vec3(-q.x * 0.01, 0.0, 0.0);
            }
        } else {
            set.position[i] = q;
        }
    }
}
