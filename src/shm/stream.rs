//! A run's particle stream: the publisher `simulate --shm` and the node's solver open, and
//! the steps it publishes on.

use log::{info, warn};

use super::{FrameInfo, ParticlePublisher, PublishStats, ShmError};
use crate::config::ShmConfig;
use crate::particles::ParticleSet;

/// The particle publisher of a run and its period in steps.
pub struct ParticleStream {
    publisher: ParticlePublisher,
    every: u64,
}

impl ParticleStream {
    /// The stream on `service` for `particle_count` particles, or `None` when there is no
    /// service, `shm.enabled` is false, or it cannot be opened (logged: the run goes on
    /// without it).
    pub fn open(service: Option<&str>, shm: &ShmConfig, particle_count: usize) -> Option<Self> {
        let service = service.filter(|_| shm.enabled)?;
        let every = shm.publish_every_steps.max(1);
        match ParticlePublisher::new(service, particle_count) {
            Ok(publisher) => {
                info!("shared memory: particle state on '{service}' every {every} steps");
                Some(ParticleStream { publisher, every })
            }
            Err(e) => {
                warn!("shared memory: cannot publish the particle state on '{service}': {e}; the run goes on without it");
                None
            }
        }
    }

    /// A frame is due at `step`.
    pub fn is_due(&self, step: u64) -> bool {
        step.is_multiple_of(self.every)
    }

    /// Publishes one frame (see [`ParticlePublisher::publish`]).
    pub fn publish(
        &mut self,
        particles: &ParticleSet,
        frame: &FrameInfo,
    ) -> Result<PublishStats, ShmError> {
        self.publisher.publish(particles, frame)
    }
}
