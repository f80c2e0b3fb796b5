//! The halo: which owned particles each neighbour holds as ghosts, and the exchange of their
//! states with the two neighbouring slabs (sized once per rebuild: the steady step sends and
//! receives into buffers it does not grow).

use mpi::datatype::Equivalence;
use mpi::request::WaitGuard;
use mpi::topology::{Rank, SimpleCommunicator};
use mpi::traits::*;

use crate::math::Vector3;
use crate::particles::ParticleSet;

/// Reals per particle state: position, velocity, angular velocity, force, torque. The force
/// and torque let a ghost's kick and drift repeat its owner's bit for bit.
pub(super) const STATE: usize = 15;

/// The two neighbours: below (rank − 1) and above (rank + 1), where they exist.
#[derive(Clone, Copy, Debug)]
pub(super) struct Neighbours(pub(super) [Option<Rank>; 2]);

impl Neighbours {
    pub(super) fn of(rank: usize, size: usize) -> Self {
        let below = (rank > 0).then(|| rank as Rank - 1);
        let above = (rank + 1 < size).then(|| rank as Rank + 1);
        Neighbours([below, above])
    }

    /// Sends `send[s]` to neighbour s and receives its message into `receive[s]`, whose
    /// length must be the sent one (both sides know it from the rebuild).
    pub(super) fn exchange<T: Equivalence>(
        &self,
        comm: &SimpleCommunicator,
        send: [&[T]; 2],
        receive: [&mut [T]; 2],
    ) {
        let [below, above] = self.0;
        let [receive_below, receive_above] = receive;
        mpi::request::scope(|scope| {
            let _r0 = below.map(|p| {
                WaitGuard::from(
                    comm.process_at_rank(p)
                        .immediate_receive_into(scope, receive_below),
                )
            });
            let _r1 = above.map(|p| {
                WaitGuard::from(
                    comm.process_at_rank(p)
                        .immediate_receive_into(scope, receive_above),
                )
            });
            let _s0 = below
                .map(|p| WaitGuard::from(comm.process_at_rank(p).immediate_send(scope, send[0])));
            let _s1 = above
                .map(|p| WaitGuard::from(comm.process_at_rank(p).immediate_send(scope, send[1])));
        });
    }

    /// As [`Self::exchange`] for messages of any length (at a rebuild): the lengths first.
    pub(super) fn exchange_vec<T: Equivalence + Default + Clone>(
        &self,
        comm: &SimpleCommunicator,
        send: [&[T]; 2],
        receive: [&mut Vec<T>; 2],
    ) {
        let lengths = [[send[0].len() as u64], [send[1].len() as u64]];
        let mut incoming = [[0u64], [0u64]];
        let [in0, in1] = &mut incoming;
        self.exchange(comm, [&lengths[0], &lengths[1]], [in0, in1]);
        let [receive0, receive1] = receive;
        receive0.clear();
        receive0.resize(incoming[0][0] as usize, T::default());
        receive1.clear();
        receive1.resize(incoming[1][0] as usize, T::default());
        self.exchange(comm, send, [receive0, receive1]);
    }
}

/// Which particles go to and come from each neighbour every step, with the step's buffers.
#[derive(Debug, Default)]
pub(super) struct Halo {
    /// Per side (below, above): owned particles the neighbour holds as ghosts, ascending.
    pub(super) send: [Vec<u32>; 2],
    /// Per side: the ghosts that neighbour sends, in its order.
    pub(super) receive: [Vec<u32>; 2],
    send_buffer: [Vec<f64>; 2],
    receive_buffer: [Vec<f64>; 2],
}

impl Halo {
    /// Sizes the step's buffers for the current lists (at a rebuild).
    pub(super) fn size_buffers(&mut self) {
        for s in 0..2 {
            self.send_buffer[s].resize(STATE * self.send[s].len(), 0.0);
            self.receive_buffer[s].resize(STATE * self.receive[s].len(), 0.0);
        }
    }

    /// Bytes this rank sends each step.
    pub(super) fn bytes_per_step(&self) -> usize {
        (self.send[0].len() + self.send[1].len()) * STATE * std::mem::size_of::<f64>()
    }

    /// The end of a step: every ghost takes its owner's state.
    pub(super) fn exchange_states(
        &mut self,
        comm: &SimpleCommunicator,
        neighbours: &Neighbours,
        particles: &mut ParticleSet,
    ) {
        for s in 0..2 {
            for (chunk, &i) in self.send_buffer[s]
                .chunks_exact_mut(STATE)
                .zip(&self.send[s])
            {
                pack_state(particles, i as usize, chunk);
            }
        }
        let [r0, r1] = &mut self.receive_buffer;
        neighbours.exchange(comm, [&self.send_buffer[0], &self.send_buffer[1]], [r0, r1]);
        for s in 0..2 {
            for (chunk, &i) in self.receive_buffer[s]
                .chunks_exact(STATE)
                .zip(&self.receive[s])
            {
                unpack_state(particles, i as usize, chunk);
            }
        }
    }
}

/// Particle i's state into `out` (STATE reals).
pub(super) fn pack_state(particles: &ParticleSet, i: usize, out: &mut [f64]) {
    let vectors = [
        &particles.position[i],
        &particles.velocity[i],
        &particles.angular_velocity[i],
        &particles.force[i],
        &particles.torque[i],
    ];
    for (slot, v) in out.chunks_exact_mut(3).zip(vectors) {
        slot.copy_from_slice(v.as_slice());
    }
}

/// Particle i's state from `state` (STATE reals).
pub(super) fn unpack_state(particles: &mut ParticleSet, i: usize, state: &[f64]) {
    let v = |k: usize| Vector3::new(state[3 * k], state[3 * k + 1], state[3 * k + 2]);
    particles.position[i] = v(0);
    particles.velocity[i] = v(1);
    particles.angular_velocity[i] = v(2);
    particles.force[i] = v(3);
    particles.torque[i] = v(4);
}
