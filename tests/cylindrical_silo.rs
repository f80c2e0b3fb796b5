//! The cylindrical silo: geometry, Janssen saturation of the bin-wall ring pressure in 3D, and
//! the rotational symmetry of the hopper ring-sector pressures in a centred fill.

mod common;

use common::janssen_fit;

use silo_dem::config::{Config, SiloGeometry};
use silo_dem::measure;
use silo_dem::scenario::silo::Silo;

/// The paper's material in a cylindrical silo, diameters × `scale` (the time step scales with
/// the collision time, ∝ scale^1.5 at fixed stiffness), one solver thread.
fn cylindrical(scale: f64) -> Config {
    let mut config = Config::paper();
    config.silo.geometry = SiloGeometry::Cylindrical;
    config.particles.size_scale = scale;
    config.time_step_s *= scale.powf(1.5);
    config.solver.threads = 1;
    config.fill.cache_dir = "target/silo-dem-fills".into();
    config.fill.max_settle_time_s = 0.6;
    config
}

#[test]
fn cylindrical_geometry_is_checked_in_the_meridian_plane() {
    let mut config = cylindrical(2.0);
    config.silo.width_m = 0.3;
    config.silo.outlet_width_m = 0.1;
    config.validate().unwrap();
    // An insert wider than the bin is refused as in the planar silo (ρ plays the role of x).
    config.insert.base_radius_m = 0.14;
    let error = config.validate().unwrap_err().to_string();
    assert!(error.contains("insert"), "{error}");
    // Built: one cone hopper, one cylinder bin, a plug and the revolved insert; the fill does
    // not overlap (the world builder would refuse it) and is 3D.
    config.insert.base_radius_m = 0.04;
    config.particles.count = 500;
    let silo = Silo::build_unsettled(&config).unwrap();
    assert_eq!(silo.left_hopper, silo.right_hopper);
    assert_eq!(silo.world.walls.len(), 4);
    assert!(!silo.world.settings.planar);
    let p = &silo.world.particles;
    let spread_y = p.position.iter().map(|x| x.y.abs()).fold(0.0, f64::max);
    assert!(spread_y > 0.1, "the fill is not 3D: max |y| {spread_y}");
    for x in &p.position {
        let rho = (x.x * x.x + x.y * x.y).sqrt();
        assert!(
            silo.layout.side_clearance(rho, x.z) > 0.0,
            "particle outside at {x:?}"
        );
        // Not inside the cone insert: the cone of base radius r at 0.06 m, apex up.
        let shape = silo.insert_kinematics.current;
        let (h, c) = (shape.height_above_orifice, shape.cone_height());
        let inside = x.z > h && x.z < h + c && rho < shape.base_radius * (1.0 - (x.z - h) / c);
        assert!(!inside, "particle inside the insert at {x:?}");
    }
}

#[test]
fn cylindrical_bin_wall_pressure_saturates_with_depth() {
    let mut config = cylindrical(2.0);
    // Janssen length D/(4 μ_w K) ≈ 0.2 m for D = 0.12 m: a 0.6 m column saturates.
    config.silo.width_m = 0.12;
    config.silo.height_m = 1.1;
    config.silo.outlet_width_m = 0.1;
    config.insert.enabled = false;
    config.particles.count = 3000;
    config.pressure.bin_segments = 14;
    // The loose lattice in a narrow tube is ~1 m tall: let it collapse fully.
    config.fill.max_settle_time_s = 1.0;
    let mut silo = Silo::filled(&config, |_, _| {}).unwrap();
    // Mobilise the wall friction (as in tests/janssen.rs): lower the plug, then hold. The
    // spheres here are twice the paper's (8× the weight on the same stiffness), so the column
    // bears harder on the plug: lower it by 5 mm (0.025 m/s for 0.2 s; the gap under the outlet
    // rim stays well below the smallest diameter, 12 mm, so nothing leaks past the plug). The
    // outlet spans 69 % of the bin's cross-section, so most of the column rests on the plug
    // and slides along the bin wall when the plug goes down (over a wide conical hopper the
    // column would stay put and carry no wall friction).
    let (centres, left, right) = janssen_fit::mobilised_bin_pressure(&mut silo, 0.025, 0.1, 0.15);
    assert_eq!(
        left, right,
        "one bin wall: left and right are the ring values"
    );
    let top = silo.fill_top;
    let layout = silo.layout.clone();
    let (r, o, h) = (
        0.5 * layout.width,
        0.5 * layout.outlet_width,
        layout.hopper_height,
    );
    let volume = std::f64::consts::PI * (h / 3.0 * (r * r + r * o + o * o) + r * r * (top - h));
    let bulk = silo.initial_mass / volume;
    let profile: Vec<(f64, f64)> = centres
        .iter()
        .zip(&left)
        .filter(|(z, _)| **z < top - 0.04)
        .map(|(z, p)| (top - z, *p))
        .collect();
    let deepest = janssen_fit::report(&profile, bulk);
    let janssen_fit::JanssenFit {
        length: lambda,
        saturation_pressure: p_sat,
        rms,
    } = janssen_fit::fit(&profile);
    let mu_wall = config.contact.particle_wall.friction;
    // 3D Janssen: λ = D / (4 μ_w K).
    println!(
        "fill {top:.3} m, bulk density {bulk:.0} kg/m³: λ = {lambda:.3} m, p_sat = {p_sat:.0} Pa, rms {rms:.0} Pa; K = D/(4 μ_w λ) = {:.2}",
        layout.width / (4.0 * mu_wall * lambda)
    );
    assert!(profile.len() >= 6, "too few rings under the surface");
    assert!(
        lambda < 0.5 * deepest.0,
        "no saturation: λ = {lambda} for a {} m column",
        deepest.0
    );
    // A static 3D fill scatters more than the planar slab (force chains on rings of a few
    // dozen wall contacts): 25 % rms.
    assert!(rms < 0.25 * p_sat, "Janssen fit rms {rms} vs p_sat {p_sat}");
    assert!(
        deepest.1 < 0.5 * bulk * 9.81 * deepest.0,
        "deepest pressure {} is not below half hydrostatic",
        deepest.1
    );
    let k = layout.width / (4.0 * mu_wall * lambda);
    assert!((0.2..=1.5).contains(&k), "Janssen K = {k}");
}

#[test]
fn hopper_ring_sector_pressures_are_rotationally_symmetric() {
    let mut config = cylindrical(2.0);
    // A wide, shallow hopper (slant 0.16 m, ~600 d² of wall) so that each sector carries
    // enough contacts for a meaningful tolerance; the cone insert sits on the axis.
    config.silo.width_m = 0.36;
    config.silo.height_m = 0.4;
    config.silo.outlet_width_m = 0.08;
    config.particles.count = 3000;
    config.pressure.segments = 2;
    config.pressure.sectors = 4;
    let mut silo = Silo::filled(&config, |_, _| {}).unwrap();
    let _ = measure::hopper_ring_pressure(&mut silo, 0.0);
    for _ in 0..(0.05 / config.time_step_s) as usize {
        silo.step().unwrap();
    }
    let (rings, sectors) = measure::hopper_ring_pressure(&mut silo, 0.05);
    // Contacts per ring sector now, and the spread of their normal forces.
    let hopper = silo.left_hopper;
    let contacts = &silo.world.contacts;
    let mut per_segment = vec![Vec::new(); 8];
    for i in 0..silo.world.particles.len() {
        for c in contacts.wall_candidates(i) {
            if c.wall == hopper && c.in_contact {
                per_segment[c.segment as usize].push(c.normal_force);
            }
        }
    }
    // The rings, then the whole hopper (each sector summed over the rings; equal areas per
    // ring, so the sum of pressures × ring area over the total area).
    let ring_area: Vec<f64> = (0..2)
        .map(|r| {
            (0..4)
                .map(|k| {
                    silo.world
                        .walls
                        .get(hopper)
                        .geometry
                        .segment_area(r * 4 + k)
                })
                .sum()
        })
        .collect();
    let whole: Vec<f64> = (0..4)
        .map(|k| {
            (0..2).map(|r| sectors[r][k] * ring_area[r]).sum::<f64>()
                / ring_area.iter().sum::<f64>()
        })
        .collect();
    let mut rows: Vec<(String, Vec<f64>, Vec<usize>)> = sectors
        .iter()
        .enumerate()
        .map(|(r, row)| (format!("ring s{}", r + 1), row.clone(), vec![r]))
        .collect();
    rows.push(("whole hopper".to_string(), whole, vec![0, 1]));
    let mut worst: f64 = 0.0;
    for (label, row, ring_list) in &rows {
        let mean = row.iter().sum::<f64>() / row.len() as f64;
        let forces: Vec<f64> = ring_list
            .iter()
            .flat_map(|r| {
                (0..4)
                    .flat_map(|k| per_segment[r * 4 + k].clone())
                    .collect::<Vec<_>>()
            })
            .collect();
        let n_min = (0..4)
            .map(|k| {
                ring_list
                    .iter()
                    .map(|r| per_segment[r * 4 + k].len())
                    .sum::<usize>()
            })
            .min()
            .unwrap();
        let f_mean = forces.iter().sum::<f64>() / forces.len().max(1) as f64;
        let cv = (forces.iter().map(|f| (f - f_mean).powi(2)).sum::<f64>()
            / forces.len().max(1) as f64)
            .sqrt()
            / f_mean;
        // Tolerance. If a sector's load were the sum of n independent contact forces of
        // relative spread cv, its relative standard error would be cv/√n (printed as the
        // "shot-noise bound"): ≈ 15 % per ring sector here, a pessimistic bound, since the
        // settled fill is close-packed and neighbouring contact forces are strongly
        // correlated; the spread observed in this fill is a few %. 15 % per ring and 10 %
        // over the whole hopper keep a margin of ~3× over the observed scatter while failing
        // for any real asymmetry: a sector that loses or gains a sixth of its load (mis-indexed
        // sectors, a wrong sector area, an off-centre fill or wall) fails.
        let bound = cv / (n_min as f64).sqrt();
        let tolerance = if ring_list.len() == 1 { 0.15 } else { 0.10 };
        let spread = row
            .iter()
            .map(|p| (p - mean).abs() / mean)
            .fold(0.0, f64::max);
        println!(
            "{label}: {mean:.0} Pa, sectors {:?} Pa, ≥ {n_min} contacts per sector, force cv {cv:.2}, shot-noise bound {:.1} %: spread {:.1} % (tolerance {:.0} %)",
            row.iter().map(|p| p.round()).collect::<Vec<_>>(),
            100.0 * bound,
            100.0 * spread,
            100.0 * tolerance
        );
        assert!(
            n_min >= 30,
            "{label} has too few contacts per sector ({n_min}) to judge"
        );
        assert!(
            spread < tolerance,
            "{label}: sector spread {spread} above {tolerance}"
        );
        if let [r] = ring_list[..] {
            // The ring pressure is the mean of its (equal-area) sectors.
            assert!((rings.left_pressure_pa[r] - mean).abs() < 1e-9 * mean.abs().max(1.0));
        }
        worst = worst.max(spread);
    }
    println!("worst sector spread {:.1} %", 100.0 * worst);
}
