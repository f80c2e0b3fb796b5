//! Four planar pairs side by side: the paper's law ([`UniformLinearLaw`]) on the 256-bit
//! lanes of AVX, chosen at run time, with the scalar pair loop as the fallback (other CPUs,
//! other laws, 3D, or `SILO_DEM_NO_SIMD=1`).
//!
//! The lanes read each particle from a [`PlanarRecord`], its fields side by side in one cache
//! line, packed after the drift: four records load as eight vectors and transpose into one
//! vector per field. (Gathering the fields from their own arrays took a load and an insert
//! per lane and field, and gave no fewer instructions than the scalar loop: tried first.)
//!
//! Each lane does the scalar law's operations in the scalar law's order: no fused
//! multiply–add, and IEEE division and square root are exactly rounded in both, so the lanes
//! give the scalar numbers to the bit. A group of four listed pairs is evaluated whole when
//! one of them touches (two in three touch in a settled planar bed, so compacting the
//! touching ones first does not pay: tried on 2026-12-16, docs/performance.md); the results
//! are then added to the particles lane by lane in pair order, so every sum is added as
//! before.

use std::sync::OnceLock;

use crate::contact::{Planar, Space, Space3};
use crate::materials::UniformLinearLaw;
use crate::math::{Real, Vector3};

use super::pair_stage::{pair_loop, BlockSums, PairInputs};

/// The spaces' way of running a block's pairs under a [`UniformLinearLaw`] on a CPU with the
/// lanes (`Avx`, the proof).
pub(super) trait PairKernel: Space {
    /// Runs a block's pairs with `law`, the scalar loop unless the space has lanes.
    #[inline(always)]
    fn uniform_pairs(
        _avx: Avx,
        inputs: &PairInputs<'_>,
        law: UniformLinearLaw,
        pairs: (&[u32], &[u32]),
        springs: &mut [Vector3],
        sums: &mut BlockSums<'_, Self>,
        dt: Real,
    ) {
        pair_loop(inputs, law, pairs, springs, sums, dt);
    }
}

/// In 3D few listed pairs touch (0.02 contacts per sphere in the box): the branch of the
/// scalar loop predicts well there and lanes would evaluate groups for nothing.
impl PairKernel for Space3 {}

impl PairKernel for Planar {
    #[inline(always)]
    fn uniform_pairs(
        _avx: Avx,
        inputs: &PairInputs<'_>,
        law: UniformLinearLaw,
        pairs: (&[u32], &[u32]),
        springs: &mut [Vector3],
        sums: &mut BlockSums<'_, Self>,
        dt: Real,
    ) {
        #[cfg(target_arch = "x86_64")]
        // SAFETY: an `Avx` exists only where `Avx::detect` found AVX on this CPU.
        unsafe {
            planar_lanes(inputs, law, pairs, springs, sums, dt)
        };
        #[cfg(not(target_arch = "x86_64"))]
        pair_loop(inputs, law, pairs, springs, sums, dt);
    }
}

/// A particle as the planar lanes read it, in one cache line: x, z, radius and mass (the
/// first half, all the overlap test reads, and the mass), then v_x, v_z, ω_y and a pad.
#[derive(Clone, Copy, Debug, Default)]
#[repr(C, align(64))]
pub(super) struct PlanarRecord([Real; 8]);

/// The particle arrays a record is packed from, cut to the records' particles.
pub(super) struct PackSource<'a> {
    pub(super) position: &'a [Vector3],
    pub(super) velocity: &'a [Vector3],
    pub(super) angular_velocity: &'a [Vector3],
    pub(super) radius: &'a [Real],
    pub(super) mass: &'a [Real],
}

/// Writes the records of `source`'s particles.
pub(super) fn pack_records(records: &mut [PlanarRecord], source: PackSource<'_>) {
    let len = records.len();
    let (position, velocity, angular_velocity, radius, mass) = (
        &source.position[..len],
        &source.velocity[..len],
        &source.angular_velocity[..len],
        &source.radius[..len],
        &source.mass[..len],
    );
    for (k, record) in records.iter_mut().enumerate() {
        let (x, v) = (&position[k], &velocity[k]);
        *record = PlanarRecord([
            x.x,
            x.z,
            radius[k],
            mass[k],
            v.x,
            v.z,
            angular_velocity[k].y,
            0.0,
        ]);
    }
}

/// The proof that this CPU has the lanes (AVX) and `SILO_DEM_NO_SIMD` does not turn them off:
/// made only by [`Avx::detect`], and what lets the pair stage call the lanes.
#[derive(Clone, Copy, Debug)]
pub(super) struct Avx(());

impl Avx {
    /// Asked once per process.
    pub(super) fn detect() -> Option<Avx> {
        static AVAILABLE: OnceLock<bool> = OnceLock::new();
        let available = *AVAILABLE.get_or_init(|| {
            let off =
                std::env::var_os("SILO_DEM_NO_SIMD").is_some_and(|v| !v.is_empty() && v != "0");
            #[cfg(target_arch = "x86_64")]
            let cpu = std::arch::is_x86_feature_detected!("avx");
            #[cfg(not(target_arch = "x86_64"))]
            let cpu = false;
            if off && cpu {
                log::info!("SILO_DEM_NO_SIMD: the planar pairs run one at a time");
            }
            cpu && !off
        });
        available.then_some(Avx(()))
    }
}

/// The law's tangential constants, one vector each, made once per block.
#[cfg(target_arch = "x86_64")]
struct TangentialLaw {
    stiffness: std::arch::x86_64::__m256d,
    inverse_stiffness: std::arch::x86_64::__m256d,
    /// Whether the stiffness is above zero (else a sliding spring is zero).
    stiff: bool,
    damping_ratio: std::arch::x86_64::__m256d,
    friction: std::arch::x86_64::__m256d,
    dt: std::arch::x86_64::__m256d,
}

#[cfg(target_arch = "x86_64")]
impl TangentialLaw {
    #[target_feature(enable = "avx")]
    fn of(law: &UniformLinearLaw, dt: Real) -> Self {
        use std::arch::x86_64::_mm256_set1_pd;
        Self {
            stiffness: _mm256_set1_pd(law.tangential_stiffness),
            inverse_stiffness: _mm256_set1_pd(1.0 / law.tangential_stiffness),
            stiff: law.tangential_stiffness > 0.0,
            damping_ratio: _mm256_set1_pd(law.tangential_damping_ratio),
            friction: _mm256_set1_pd(law.friction),
            dt: _mm256_set1_pd(dt),
        }
    }
}

/// The law's tangential part on four lanes, as `contact::tangential_force` does it, from the
/// springs of the step before, the tangential speeds, the dashpots and normal forces: the
/// tangential force and the new spring (on the Coulomb cone for the lanes of `touch` that
/// slide).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx")]
#[inline]
fn tangential_lanes(
    law: &TangentialLaw,
    [old_spring, speed, dashpot, normal_force, touch]: [std::arch::x86_64::__m256d; 5],
) -> (std::arch::x86_64::__m256d, std::arch::x86_64::__m256d) {
    use std::arch::x86_64::*;
    let sign = _mm256_set1_pd(-0.0);
    let neg = |v: __m256d| _mm256_xor_pd(v, sign);
    let spring = _mm256_add_pd(old_spring, _mm256_mul_pd(speed, law.dt));
    let damping = _mm256_mul_pd(law.damping_ratio, dashpot);
    let viscous = _mm256_mul_pd(speed, damping);
    let trial = _mm256_sub_pd(neg(_mm256_mul_pd(spring, law.stiffness)), viscous);
    let limit = _mm256_mul_pd(law.friction, normal_force);
    let trial_sq = _mm256_mul_pd(trial, trial);
    let slide = _mm256_and_pd(
        _mm256_cmp_pd::<_CMP_GT_OQ>(trial_sq, _mm256_mul_pd(limit, limit)),
        touch,
    );
    if _mm256_movemask_pd(slide) == 0 {
        return (trial, spring);
    }
    // On the Coulomb cone, the spring what would give that force.
    let on_cone = _mm256_mul_pd(trial, _mm256_div_pd(limit, _mm256_sqrt_pd(trial_sq)));
    let cone_spring = if law.stiff {
        _mm256_mul_pd(neg(_mm256_add_pd(on_cone, viscous)), law.inverse_stiffness)
    } else {
        _mm256_setzero_pd()
    };
    (
        _mm256_blendv_pd(trial, on_cone, slide),
        _mm256_blendv_pd(spring, cone_spring, slide),
    )
}

/// Every index of the block's pair lists within the records, checked once for the block (a
/// corrupt list panics, as the scalar loop's indexing would): [`columns`] relies on it.
fn check_indices(records: usize, first: &[u32], second: &[u32]) {
    let top = |list: &[u32]| list.iter().fold(0, |top, &p| top.max(p)) as usize;
    assert!(
        first.is_empty() || (top(first) < records && top(second) < records),
        "a listed pair names a particle beyond the {records} records"
    );
}

/// One half (0 or 1) of the records of four particles side by side, transposed: one vector
/// per field. Every index is below `records.len()` ([`check_indices`]).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx")]
#[inline]
fn columns(
    records: &[PlanarRecord],
    idx: [usize; 4],
    part: usize,
) -> [std::arch::x86_64::__m256d; 4] {
    use std::arch::x86_64::*;
    let load = |l: usize| {
        // SAFETY: every index is below `records.len()` (checked by the caller); a record
        // holds eight f64, 64-byte aligned.
        unsafe { _mm256_load_pd(records.get_unchecked(idx[l]).0.as_ptr().add(4 * part)) }
    };
    let (a, b, c, d) = (load(0), load(1), load(2), load(3));
    let (t0, t1) = (_mm256_unpacklo_pd(a, b), _mm256_unpackhi_pd(a, b));
    let (t2, t3) = (_mm256_unpacklo_pd(c, d), _mm256_unpackhi_pd(c, d));
    [
        _mm256_permute2f128_pd::<0x20>(t0, t2),
        _mm256_permute2f128_pd::<0x20>(t1, t3),
        _mm256_permute2f128_pd::<0x31>(t0, t2),
        _mm256_permute2f128_pd::<0x31>(t1, t3),
    ]
}

/// The four lanes of `v`.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx")]
#[inline]
fn to_array(v: std::arch::x86_64::__m256d) -> [Real; 4] {
    let mut out = [0.0; 4];
    // SAFETY: `out` holds four f64; the store is unaligned.
    unsafe { std::arch::x86_64::_mm256_storeu_pd(out.as_mut_ptr(), v) };
    out
}

/// The planar pair loop four pairs at a time, the tail one at a time.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx")]
fn planar_lanes(
    inputs: &PairInputs<'_>,
    law: UniformLinearLaw,
    (first, second): (&[u32], &[u32]),
    springs: &mut [Vector3],
    sums: &mut BlockSums<'_, Planar>,
    dt: Real,
) {
    use crate::contact::PlaneVector;
    use std::arch::x86_64::*;

    use super::pair_stage::PairOutput;

    let records = inputs.records;
    let count = springs.len();
    let (first, second) = (&first[..count], &second[..count]);
    let zero = _mm256_setzero_pd();
    let one = _mm256_set1_pd(1.0);
    let sign = _mm256_set1_pd(-0.0);
    let half = _mm256_set1_pd(0.5);
    let normal_stiffness = _mm256_set1_pd(law.normal_stiffness);
    let damping_per_mass = _mm256_set1_pd(law.damping_per_mass);
    let tangential_law = TangentialLaw::of(&law, dt);
    let neg = |v: __m256d| _mm256_xor_pd(v, sign);

    check_indices(records.len(), first, second);
    let groups = count / 4;
    let pair_groups = first
        .chunks_exact(4)
        .zip(second.chunks_exact(4))
        .zip(springs.chunks_exact_mut(4));
    for ((firsts, seconds), group_springs) in pair_groups {
        let i = [0, 1, 2, 3].map(|l| firsts[l] as usize);
        let j = [0, 1, 2, 3].map(|l| seconds[l] as usize);
        let [xi, zi, radius_i, mass_i] = columns(records, i, 0);
        let [xj, zj, radius_j, mass_j] = columns(records, j, 0);
        let offset_x = _mm256_sub_pd(xi, xj);
        let offset_z = _mm256_sub_pd(zi, zj);
        let reach = _mm256_add_pd(radius_i, radius_j);
        let distance_sq = _mm256_add_pd(
            _mm256_mul_pd(offset_x, offset_x),
            _mm256_mul_pd(offset_z, offset_z),
        );
        let touch = _mm256_cmp_pd::<_CMP_LT_OQ>(distance_sq, _mm256_mul_pd(reach, reach));
        let touching = _mm256_movemask_pd(touch);
        if touching == 0 {
            for l in 0..4 {
                group_springs[l] = Vector3::zeros();
                sums.apart(j[l]);
            }
            continue;
        }
        // The contact law, as `PairInputs::contact` and `contact::evaluate` do it.
        let [vxi, vzi, wi, _] = columns(records, i, 1);
        let [vxj, vzj, wj, _] = columns(records, j, 1);
        let apart_centres = _mm256_cmp_pd::<_CMP_GT_OQ>(distance_sq, zero);
        let root = _mm256_sqrt_pd(distance_sq);
        let scale = _mm256_mul_pd(root, _mm256_div_pd(one, distance_sq));
        let distance = _mm256_blendv_pd(zero, root, apart_centres);
        let normal_x = _mm256_blendv_pd(zero, _mm256_mul_pd(offset_x, scale), apart_centres);
        let normal_z = _mm256_blendv_pd(one, _mm256_mul_pd(offset_z, scale), apart_centres);
        let overlap = _mm256_sub_pd(reach, distance);
        let half_overlap = _mm256_mul_pd(half, overlap);
        let lever_i = _mm256_sub_pd(radius_i, half_overlap);
        let lever_j = _mm256_sub_pd(radius_j, half_overlap);
        let spin = _mm256_add_pd(_mm256_mul_pd(wi, lever_i), _mm256_mul_pd(wj, lever_j));
        let relative_x = _mm256_sub_pd(_mm256_sub_pd(vxi, vxj), _mm256_mul_pd(spin, normal_z));
        let relative_z = _mm256_sub_pd(_mm256_sub_pd(vzi, vzj), neg(_mm256_mul_pd(spin, normal_x)));
        let effective_mass =
            _mm256_div_pd(_mm256_mul_pd(mass_i, mass_j), _mm256_add_pd(mass_i, mass_j));
        let normal_speed = _mm256_add_pd(
            _mm256_mul_pd(relative_x, normal_x),
            _mm256_mul_pd(relative_z, normal_z),
        );
        let tangential_speed = _mm256_sub_pd(
            _mm256_mul_pd(relative_x, normal_z),
            _mm256_mul_pd(relative_z, normal_x),
        );
        let elastic = _mm256_mul_pd(normal_stiffness, overlap);
        let dashpot = _mm256_mul_pd(damping_per_mass, effective_mass);
        // max(x, 0) gives its second operand when x is not above it, as `larger` does.
        let normal_force = _mm256_max_pd(
            _mm256_sub_pd(elastic, _mm256_mul_pd(dashpot, normal_speed)),
            zero,
        );
        let old_spring = _mm256_set_pd(
            group_springs[3].x,
            group_springs[2].x,
            group_springs[1].x,
            group_springs[0].x,
        );
        let (tangential, spring) = tangential_lanes(
            &tangential_law,
            [old_spring, tangential_speed, dashpot, normal_force, touch],
        );
        let force_x = _mm256_add_pd(
            _mm256_mul_pd(normal_x, normal_force),
            _mm256_mul_pd(tangential, normal_z),
        );
        let force_z = _mm256_add_pd(
            _mm256_mul_pd(normal_z, normal_force),
            neg(_mm256_mul_pd(tangential, normal_x)),
        );
        // The law's rolling torque is +0 without rolling resistance; added as there.
        let torque_first = _mm256_add_pd(neg(_mm256_mul_pd(tangential, lever_i)), zero);
        let torque_second = _mm256_sub_pd(neg(_mm256_mul_pd(tangential, lever_j)), zero);

        let (force_x, force_z) = (to_array(force_x), to_array(force_z));
        let (torque_first, torque_second) = (to_array(torque_first), to_array(torque_second));
        let (overlap, spring) = (to_array(overlap), to_array(spring));
        for l in 0..4 {
            if touching & (1 << l) == 0 {
                group_springs[l] = Vector3::zeros();
                sums.apart(j[l]);
                continue;
            }
            group_springs[l] = Planar::spring_to_3d(spring[l]);
            let force = PlaneVector {
                x: force_x[l],
                z: force_z[l],
            };
            let (torque_first, torque_second) = (torque_first[l], torque_second[l]);
            let out = PairOutput::<Planar> {
                force,
                torque_first,
                torque_second,
                overlap: overlap[l],
            };
            sums.add(i[l], j[l], out);
        }
    }
    let k = 4 * groups;
    pair_loop(
        inputs,
        law,
        (&first[k..], &second[k..]),
        &mut springs[k..],
        sums,
        dt,
    );
}

#[cfg(all(test, target_arch = "x86_64"))]
mod tests {
    use super::*;
    use crate::world::pair_stage::DeferredHalf;

    /// Uniform numbers in [lo, hi) from a splitmix64 stream.
    struct Stream(u64);

    impl Stream {
        fn uniform(&mut self, lo: Real, hi: Real) -> Real {
            self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
            let mut z = self.0;
            z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
            z ^= z >> 31;
            lo + (hi - lo) * (z >> 11) as Real / (1u64 << 53) as Real
        }
    }

    /// A small planar bed and its neighbour list, with every kind of pair the loop meets:
    /// touching and apart, the second particle in the block and past it, sticking and
    /// sliding, two coinciding centres; springs from earlier steps of either sign.
    struct Bed {
        position: Vec<Vector3>,
        velocity: Vec<Vector3>,
        angular_velocity: Vec<Vector3>,
        radius: Vec<Real>,
        mass: Vec<Real>,
        material: Vec<u16>,
        first: Vec<u32>,
        second: Vec<u32>,
        springs: Vec<Vector3>,
    }

    impl Bed {
        fn new(seed: u64) -> Self {
            let mut rng = Stream(seed);
            let n = 120;
            let mut bed = Bed {
                position: Vec::new(),
                velocity: Vec::new(),
                angular_velocity: Vec::new(),
                radius: Vec::new(),
                mass: Vec::new(),
                material: vec![0; n],
                first: Vec::new(),
                second: Vec::new(),
                springs: Vec::new(),
            };
            for a in 0..n {
                let r = if rng.uniform(0.0, 1.0) < 0.5 {
                    0.003
                } else {
                    0.00375
                };
                // A lattice of 6 mm jittered by up to 0.8 mm: neighbours overlap by up to a
                // few tenths of a millimetre or stand apart.
                let x = 0.006 * (a % 20) as Real + rng.uniform(-8e-4, 8e-4);
                let z = 0.006 * (a / 20) as Real + rng.uniform(-8e-4, 8e-4);
                bed.position.push(Vector3::new(x, 0.0, z));
                let (u, w) = (rng.uniform(-0.3, 0.3), rng.uniform(-0.3, 0.3));
                bed.velocity.push(Vector3::new(u, 0.0, w));
                let spin = rng.uniform(-80.0, 80.0);
                bed.angular_velocity.push(Vector3::new(0.0, spin, 0.0));
                bed.radius.push(r);
                bed.mass
                    .push(2500.0 * 4.0 / 3.0 * std::f64::consts::PI * r * r * r);
            }
            bed.position[7] = bed.position[6];
            for a in 0..n {
                for b in a + 1..n {
                    if (bed.position[a] - bed.position[b]).norm() < 0.012 {
                        bed.first.push(a as u32);
                        bed.second.push(b as u32);
                        let s = rng.uniform(-4e-4, 4e-4);
                        bed.springs.push(Vector3::new(s, 0.0, 0.0));
                    }
                }
            }
            bed
        }
    }

    type Outcome = (
        Vec<Vector3>,
        Vec<Vector3>,
        Vec<Vector3>,
        Vec<Real>,
        Vec<DeferredHalf<Planar>>,
    );

    /// Particles 0..80 as one block (pairs into 80..120 are deferred), its pairs by the
    /// lanes or the scalar loop: springs, forces, torques, worst overlaps, deferred halves.
    fn run_block(bed: &Bed, law: UniformLinearLaw, lanes: bool) -> Outcome {
        let block = 80;
        let mut records = vec![PlanarRecord::default(); bed.position.len()];
        pack_records(
            &mut records,
            PackSource {
                position: &bed.position,
                velocity: &bed.velocity,
                angular_velocity: &bed.angular_velocity,
                radius: &bed.radius,
                mass: &bed.mass,
            },
        );
        let inputs = PairInputs {
            position: &bed.position,
            velocity: &bed.velocity,
            angular_velocity: &bed.angular_velocity,
            radius: &bed.radius,
            mass: &bed.mass,
            material: &bed.material,
            records: &records,
        };
        let pairs: Vec<usize> = (0..bed.first.len())
            .filter(|&k| (bed.first[k] as usize) < block)
            .collect();
        let first: Vec<u32> = pairs.iter().map(|&k| bed.first[k]).collect();
        let second: Vec<u32> = pairs.iter().map(|&k| bed.second[k]).collect();
        let past = second.iter().filter(|&&b| b as usize >= block).count();
        let mut springs: Vec<Vector3> = pairs.iter().map(|&k| bed.springs[k]).collect();
        let mut force = vec![Vector3::new(0.0, 0.0, -1e-3); block];
        let mut torque = vec![Vector3::zeros(); block];
        let mut worst = vec![0.0; block];
        let mut deferred = vec![DeferredHalf::<Planar>::default(); past];
        let mut sums = BlockSums {
            first_particle: 0,
            force: &mut force,
            torque: &mut torque,
            worst_overlap: &mut worst,
            deferred: &mut deferred,
            slot: 0,
        };
        let pair_lists = (&first[..], &second[..]);
        if lanes {
            // SAFETY: the caller found AVX (`Avx::detect`).
            unsafe { planar_lanes(&inputs, law, pair_lists, &mut springs, &mut sums, 1e-5) };
        } else {
            pair_loop(&inputs, law, pair_lists, &mut springs, &mut sums, 1e-5);
        }
        assert_eq!(sums.slot, past);
        (springs, force, torque, worst, deferred)
    }

    fn vector_bits(v: &[Vector3]) -> Vec<[u64; 3]> {
        v.iter()
            .map(|v| [v.x.to_bits(), v.y.to_bits(), v.z.to_bits()])
            .collect()
    }

    /// The lanes and the scalar loop on the same block give the same springs, sums and
    /// deferred halves, bit for bit, on beds where some contacts slide and some stick.
    #[test]
    fn the_lanes_give_the_scalar_loop_bit_for_bit() {
        if Avx::detect().is_none() {
            eprintln!("no AVX (or SILO_DEM_NO_SIMD): nothing to compare");
            return;
        }
        let law = UniformLinearLaw {
            normal_stiffness: 2.0e5,
            tangential_stiffness: 2.0e5 * 2.0 / 7.0,
            damping_per_mass: 900.0,
            tangential_damping_ratio: 0.5,
            friction: 0.3,
        };
        let sticking = UniformLinearLaw {
            friction: 1e12,
            ..law
        };
        let (mut touched, mut slid, mut deferred_in_contact) = (0, 0, 0);
        for seed in 0..8 {
            let bed = Bed::new(seed);
            let (scalar, lanes) = (run_block(&bed, law, false), run_block(&bed, law, true));
            assert_eq!(
                vector_bits(&scalar.0),
                vector_bits(&lanes.0),
                "springs, seed {seed}"
            );
            assert_eq!(
                vector_bits(&scalar.1),
                vector_bits(&lanes.1),
                "forces, seed {seed}"
            );
            assert_eq!(
                vector_bits(&scalar.2),
                vector_bits(&lanes.2),
                "torques, seed {seed}"
            );
            let bits = |w: &[Real]| w.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(&scalar.3), bits(&lanes.3), "overlaps, seed {seed}");
            let halves = |d: &[DeferredHalf<Planar>]| -> Vec<[u64; 4]> {
                d.iter()
                    .map(|h| {
                        let (f, t) = (h.force, h.torque);
                        [f.x, f.z, t, h.overlap].map(Real::to_bits)
                    })
                    .collect()
            };
            assert_eq!(halves(&scalar.4), halves(&lanes.4), "deferred, seed {seed}");
            // What was compared: a pair touched when its spring moved, slid when it moved
            // otherwise than under a friction that never slides.
            let never_slides = run_block(&bed, sticking, false);
            for (s, stuck) in scalar.0.iter().zip(&never_slides.0) {
                touched += usize::from(s.x != 0.0);
                slid += usize::from(s.x != stuck.x);
            }
            deferred_in_contact += scalar.4.iter().filter(|h| h.overlap > 0.0).count();
        }
        println!("{touched} touching pairs, {slid} sliding, {deferred_in_contact} deferred");
        assert!(touched > 300, "{touched} touching pairs");
        assert!(slid > 30 && slid < touched - 30, "{slid} of {touched} slid");
        assert!(
            deferred_in_contact > 20,
            "{deferred_in_contact} deferred halves in contact"
        );
    }
}
