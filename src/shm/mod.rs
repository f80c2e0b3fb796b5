//! Zero-copy particle state over iceoryx2 shared memory, for analysis processes on the same
//! machine (issue 5).
//!
//! # Services
//!
//! * `silo_dem/<node name>/particles`: publish-subscribe of a slice of [`ParticleState`] with
//!   the user header [`FrameHeader`] (type names `silo_dem::ParticleState` and
//!   `silo_dem::FrameHeader`). One sample per published frame.
//! * `silo_dem/<node name>/particles_ready`: event service; the publisher notifies once per
//!   frame, after the sample was sent, so consumers block on a listener instead of polling.
//!
//! # Guarantees for the solver
//!
//! * Publishing never blocks: the service has safe overflow (a full subscriber buffer drops
//!   its oldest frame) and the publisher's backpressure strategy is `DiscardData`.
//! * A stalled subscriber only loses frames; a dead one (crashed, `kill -9`) keeps a slot until
//!   the next dead-node cleanup, which the publisher runs at start and then every
//!   [`ParticlePublisher::set_cleanup_interval`] (default 5 s).
//! * Subscribers may come and go at any time; a new one receives the latest frame at once
//!   (history 1).
//! * A crashed previous publisher leaves stale files in /dev/shm: they are removed by the
//!   dead-node cleanup at start, so the next start opens or re-creates the service.
//!
//! # What is published
//!
//! By default only active particles ([`state_flags::IN_SILO`]); discharged particles are
//! never removed from the solver's arrays, so publishing them would grow every frame with
//! zero-velocity particles no analysis wants. [`Selection::All`] publishes the whole set with
//! flags. [`FrameHeader::selection`] tells consumers which one they got.

mod publisher;
mod state;
mod stream;
mod subscriber;

pub use publisher::{FrameInfo, InsertGeometry, ParticlePublisher, PublishStats, Selection};
pub use state::{state_flags, FrameHeader, ParticleState, SELECTION_ACTIVE, SELECTION_ALL};
pub use stream::ParticleStream;
pub use subscriber::{FrameSample, ParticleSubscriber};

/// The frame description of a silo at `step` and `simulation_time`: the insert as it is now
/// (mid-way through a live change, the current shape, not the target).
pub fn silo_frame(
    silo: &crate::scenario::silo::Silo,
    step: u64,
    simulation_time: f64,
) -> FrameInfo {
    let kinematics = &silo.insert_kinematics;
    FrameInfo {
        step,
        simulation_time,
        insert: InsertGeometry {
            enabled: silo.insert.is_some() && kinematics.target_enabled,
            vertex_angle_deg: kinematics.current.vertex_angle_deg,
            height_above_orifice: kinematics.current.height_above_orifice,
            base_radius: kinematics.current.base_radius,
        },
    }
}

/// Service carrying the particle slices of the node `node_name`.
pub fn particles_service_name(node_name: &str) -> String {
    format!("silo_dem/{node_name}/particles")
}

/// The node name in a [`particles_service_name`] (the whole name if it is not one).
pub fn node_of_service(service: &str) -> &str {
    service
        .strip_prefix("silo_dem/")
        .and_then(|s| s.strip_suffix("/particles"))
        .unwrap_or(service)
}

/// Event service that is notified once per frame of `particles_service`.
pub fn ready_service_name(particles_service: &str) -> String {
    format!("{particles_service}_ready")
}

/// Failures of the shared-memory transport. The iceoryx2 error is kept as text because its
/// many error enums are not part of this module's interface.
#[derive(Debug, thiserror::Error)]
pub enum ShmError {
    #[error("invalid iceoryx2 name {name:?}: {detail}")]
    InvalidName { name: String, detail: String },
    #[error("cannot create iceoryx2 node: {0}")]
    Node(String),
    #[error("cannot open or create service {service:?}: {detail}")]
    Service { service: String, detail: String },
    #[error("service {0:?} does not exist (is the publisher running?)")]
    ServiceNotFound(String),
    #[error("cannot create port on {service:?}: {detail}")]
    Port { service: String, detail: String },
    /// iceoryx2's `ExceedsMaxSupportedPublishers`: the service is one node name's.
    #[error("shared-memory service {service:?} already has its publisher: another node named '{node}' publishes particles on this machine (ExceedsMaxSupportedPublishers); give this one another name with --ros-args -r __node:=NAME, or set shm.enabled:=false")]
    ServiceTaken { service: String, node: String },
    #[error("cannot loan a sample of {count} particles: {detail}")]
    Loan { count: usize, detail: String },
    #[error("cannot send sample: {0}")]
    Send(String),
    #[error("cannot receive sample: {0}")]
    Receive(String),
    #[error("waiting for frame event failed: {0}")]
    Wait(String),
    #[error("particle set is inconsistent: {0}")]
    InconsistentParticleSet(String),
    #[error("{0} particles do not fit the u32 count of the frame header")]
    TooManyParticles(usize),
}
