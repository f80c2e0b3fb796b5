//! Reductions to rank 0: the owned particles' states gathered in global id order (rank 0
//! then holds the whole world's state, bit for bit), and sums over ranks.

use mpi::collective::SystemOperation;
use mpi::traits::*;

use crate::particles::ParticleSet;

use super::{Domain, Role};

/// Reals per gathered particle: its id, position, velocity, angular velocity.
const GATHERED: usize = 10;

impl Domain {
    /// Writes every rank's owned particles' positions, velocities and angular velocities
    /// into rank 0's arrays (its remote entries are never read by its own steps: they are
    /// taken anew when a particle becomes a ghost or migrates in). Returns, on rank 0, which
    /// particles some rank owns; None elsewhere. Collective.
    pub fn gather_to_root(&self, particles: &mut ParticleSet) -> Option<Vec<bool>> {
        let mut mine = Vec::new();
        for i in (0..particles.len()).filter(|&i| self.role[i] == Role::Owned) {
            mine.push(i as f64);
            for v in [
                &particles.position[i],
                &particles.velocity[i],
                &particles.angular_velocity[i],
            ] {
                mine.extend_from_slice(v.as_slice());
            }
        }
        let root = self.comm.process_at_rank(0);
        if self.rank != 0 {
            root.send(&mine[..]);
            return None;
        }
        let mut owned = vec![false; particles.len()];
        let mut take = |message: &[f64], particles: &mut ParticleSet| {
            for m in message.chunks_exact(GATHERED) {
                let i = m[0] as usize;
                owned[i] = true;
                let v = |k: usize| crate::math::vec3(m[k], m[k + 1], m[k + 2]);
                particles.position[i] = v(1);
                particles.velocity[i] = v(4);
                particles.angular_velocity[i] = v(7);
            }
        };
        take(&mine, particles);
        for r in 1..self.size {
            let (message, _) = self.comm.process_at_rank(r as i32).receive_vec::<f64>();
            take(&message, particles);
        }
        Some(owned)
    }

    /// The sum of `value` over ranks, on every rank.
    pub fn sum(&self, value: f64) -> f64 {
        let mut total = 0.0;
        self.comm
            .all_reduce_into(&value, &mut total, SystemOperation::sum());
        total
    }

    /// The largest `value` over ranks, on every rank.
    pub fn max(&self, value: f64) -> f64 {
        let mut largest = 0.0;
        self.comm
            .all_reduce_into(&value, &mut largest, SystemOperation::max());
        largest
    }

    /// Waits for every rank.
    pub fn barrier(&self) {
        self.comm.barrier();
    }
}
