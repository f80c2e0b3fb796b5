//! The partition: slabs along z (the silo axis), one per rank, cut at equal particle counts.

use crate::math::Real;

use super::DomainError;

/// Slab edges along z: rank r owns the particles with edges[r - 1] ≤ z < edges[r] (the first
/// slab reaches down to −∞, the last up to +∞).
#[derive(Clone, Debug, PartialEq)]
pub struct Slabs {
    pub edges: Vec<Real>,
}

impl Slabs {
    /// `ranks` slabs holding equal numbers of the heights `z` (the active particles'), each
    /// inner slab at least `halo_width` thick, so that a rank's ghosts all come from its two
    /// neighbours. Refuses a rank count that leaves a slab thinner.
    pub fn balanced(z: &[Real], ranks: usize, halo_width: Real) -> Result<Slabs, DomainError> {
        let mut sorted = z.to_vec();
        sorted.sort_unstable_by(Real::total_cmp);
        let edges: Vec<Real> = (1..ranks)
            .map(|r| sorted.get(r * sorted.len() / ranks).copied().unwrap_or(0.0))
            .collect();
        let slabs = Slabs { edges };
        slabs.check(ranks, halo_width, &sorted)?;
        Ok(slabs)
    }

    fn check(&self, ranks: usize, halo_width: Real, sorted: &[Real]) -> Result<(), DomainError> {
        let thinnest = self
            .edges
            .windows(2)
            .map(|w| w[1] - w[0])
            .fold(Real::INFINITY, Real::min);
        if thinnest >= halo_width {
            return Ok(());
        }
        // Equal counts over a bed of even density: slabs height / ranks thick (two ranks
        // have no inner slab).
        let height = match (sorted.first(), sorted.last()) {
            (Some(lo), Some(hi)) => hi - lo,
            _ => 0.0,
        };
        let fit = ((height / halo_width).floor() as usize).max(2);
        Err(DomainError::OutOfRange {
            key: "ranks (mpirun -np)".into(),
            value: ranks.to_string(),
            range: format!(
                "[1, about {fit}]: a slab of {thinnest:.4} m is thinner than the halo ({halo_width:.4} m = two largest diameters' reach plus two skins) over a bed {height:.3} m high"
            ),
        })
    }

    /// The rank that owns a particle at height `z`.
    pub fn owner(&self, z: Real) -> usize {
        self.edges.partition_point(|&edge| edge <= z)
    }

    /// Bottom and top of rank r's slab.
    pub fn bounds(&self, rank: usize) -> (Real, Real) {
        let lo = if rank == 0 {
            Real::NEG_INFINITY
        } else {
            self.edges[rank - 1]
        };
        let hi = self.edges.get(rank).copied().unwrap_or(Real::INFINITY);
        (lo, hi)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn equal_counts_per_slab_and_owners_by_height() {
        let z: Vec<Real> = (0..300).map(|k| k as Real * 0.01).collect();
        let slabs = Slabs::balanced(&z, 3, 0.5).unwrap();
        assert_eq!(slabs.edges, vec![1.0, 2.0]);
        let mut counts = [0usize; 3];
        for &h in &z {
            counts[slabs.owner(h)] += 1;
        }
        assert_eq!(counts, [100, 100, 100]);
        assert_eq!(slabs.owner(-5.0), 0);
        assert_eq!(slabs.owner(1.0), 1);
        assert_eq!(slabs.owner(99.0), 2);
        assert_eq!(slabs.bounds(1), (1.0, 2.0));
        assert_eq!(slabs.bounds(0).0, Real::NEG_INFINITY);
    }

    #[test]
    fn a_slab_thinner_than_the_halo_is_refused_with_the_rank_range() {
        let z: Vec<Real> = (0..300).map(|k| k as Real * 0.01).collect();
        let err = Slabs::balanced(&z, 4, 0.9).unwrap_err().to_string();
        assert!(err.contains("ranks (mpirun -np) = 4"), "{err}");
        assert!(err.contains("[1, about 3]"), "{err}");
        assert!(Slabs::balanced(&z, 1, 100.0).is_ok());
    }
}
