//! Publishing side: used by the solver (node or `simulate`).

use std::time::{Duration, Instant};

use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::{Publisher, PublisherCreateError};
use iceoryx2::prelude::*;

use super::state::{FrameHeader, ParticleState, SELECTION_ACTIVE, SELECTION_ALL};
use super::{ready_service_name, ShmError};
use crate::particles::{flags, ParticleSet};

/// Which particles go into a frame (see the module documentation).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Selection {
    /// Only particles with the `ACTIVE` flag (default).
    #[default]
    Active,
    /// Every particle of the set.
    All,
}

/// Geometry of the inverted-cone insert at the time of the frame.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct InsertGeometry {
    pub enabled: bool,
    pub vertex_angle_deg: f64,
    pub height_above_orifice: f64,
    pub base_radius: f64,
}

/// Per-frame values the solver supplies besides the particles.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct FrameInfo {
    pub step: u64,
    pub simulation_time: f64,
    pub insert: InsertGeometry,
}

/// What one [`ParticlePublisher::publish`] did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PublishStats {
    /// Counter written into this frame's header.
    pub frame_counter: u64,
    pub particles: usize,
    /// Subscribers the sample was delivered to.
    pub subscribers: usize,
    /// Listeners woken by the frame event.
    pub listeners: usize,
    /// Time spent in `publish` (loan, fill, send, notify).
    pub elapsed: Duration,
    /// Part of `elapsed` spent loaning and filling the sample (the rest is send + notify).
    pub fill: Duration,
}

// Service settings. Small buffers: a consumer wants the newest frame, not a backlog, and every
// buffered slot costs one frame of shared memory per subscriber.
const HISTORY_SIZE: usize = 1;
const SUBSCRIBER_MAX_BUFFER_SIZE: usize = 2;
const SUBSCRIBER_MAX_BORROWED_SAMPLES: usize = 2;
const MAX_SUBSCRIBERS: usize = 8;
const MAX_NODES: usize = 16;
const MAX_LISTENERS: usize = 16;
const DEFAULT_CLEANUP_INTERVAL: Duration = Duration::from_secs(5);

/// Publishes the solver's particle set on `silo_dem/<node>/particles`.
///
/// Built on `ipc::Service`, so it is not `Send`: create it in the thread that publishes.
pub struct ParticlePublisher {
    // Field order is drop order: ports go before the node that owns them.
    publisher: Publisher<ipc::Service, [ParticleState], FrameHeader>,
    notifier: Notifier<ipc::Service>,
    node: Node<ipc::Service>,
    service_name: String,
    selection: Selection,
    frame_counter: u64,
    cleanup_interval: Duration,
    last_cleanup: Instant,
}

impl std::fmt::Debug for ParticlePublisher {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ParticlePublisher")
            .field("service_name", &self.service_name)
            .field("selection", &self.selection)
            .field("frame_counter", &self.frame_counter)
            .finish_non_exhaustive()
    }
}

pub(super) fn service_name(name: &str) -> Result<ServiceName, ShmError> {
    ServiceName::new(name).map_err(|e| ShmError::InvalidName {
        name: name.to_string(),
        detail: format!("{e:?}"),
    })
}

/// iceoryx2 node name derived from the service name (shows up in `iox2 node list`).
pub(super) fn node_name(service: &str, role: &str) -> Result<NodeName, ShmError> {
    let name = format!("{}_{role}", service.replace('/', "_"));
    NodeName::new(&name).map_err(|e| ShmError::InvalidName {
        name,
        detail: format!("{e:?}"),
    })
}

/// Removes what crashed processes left in /dev/shm; failures only cost a log line.
pub(super) fn cleanup_dead_nodes(node: &Node<ipc::Service>) {
    let state = node.try_cleanup_dead_nodes();
    if state.cleanups > 0 || state.failed_cleanups > 0 {
        log::info!(
            "iceoryx2: removed stale resources of {} dead node(s), {} failed",
            state.cleanups,
            state.failed_cleanups
        );
    }
}

impl ParticlePublisher {
    /// Creates (or joins) the particle service `service_name` and its `_ready` event service.
    /// `max_particles` sizes the shared memory up front; larger frames still work (the segment
    /// grows by powers of two) but cost one reallocation.
    pub fn new(service_name_str: &str, max_particles: usize) -> Result<Self, ShmError> {
        let name = service_name(service_name_str)?;
        let ready_str = ready_service_name(service_name_str);
        let ready = service_name(&ready_str)?;

        // Signal handling disabled: the library must not take SIGINT/SIGTERM from the host.
        let node = NodeBuilder::new()
            .name(&node_name(service_name_str, "publisher")?)
            .signal_handling_mode(SignalHandlingMode::Disabled)
            .create::<ipc::Service>()
            .map_err(|e| ShmError::Node(format!("{e:?}")))?;

        // A crashed predecessor's node still "owns" the service; cleaning it first lets
        // open_or_create reuse or recreate the service.
        cleanup_dead_nodes(&node);

        let service = node
            .service_builder(&name)
            .publish_subscribe::<[ParticleState]>()
            .user_header::<FrameHeader>()
            .history_size(HISTORY_SIZE)
            .subscriber_max_buffer_size(SUBSCRIBER_MAX_BUFFER_SIZE)
            .subscriber_max_borrowed_samples(SUBSCRIBER_MAX_BORROWED_SAMPLES)
            .max_subscribers(MAX_SUBSCRIBERS)
            .max_publishers(1)
            .max_nodes(MAX_NODES)
            .enable_safe_overflow(true)
            .open_or_create()
            .map_err(|e| ShmError::Service {
                service: service_name_str.to_string(),
                detail: format!("{e:?}"),
            })?;

        let publisher = service
            .publisher_builder()
            .initial_max_slice_len(max_particles.max(1))
            .allocation_strategy(AllocationStrategy::PowerOfTwo)
            .backpressure_strategy(BackpressureStrategy::DiscardData)
            .max_loaned_samples(1)
            .create()
            .map_err(|e| match e {
                PublisherCreateError::ExceedsMaxSupportedPublishers => ShmError::ServiceTaken {
                    service: service_name_str.to_string(),
                    node: super::node_of_service(service_name_str).to_string(),
                },
                e => ShmError::Port {
                    service: service_name_str.to_string(),
                    detail: format!("{e:?}"),
                },
            })?;

        let event = node
            .service_builder(&ready)
            .event()
            .max_notifiers(1)
            .max_listeners(MAX_LISTENERS)
            .max_nodes(MAX_NODES)
            .open_or_create()
            .map_err(|e| ShmError::Service {
                service: ready_str.clone(),
                detail: format!("{e:?}"),
            })?;
        let notifier = event
            .notifier_builder()
            .create()
            .map_err(|e| ShmError::Port {
                service: ready_str.clone(),
                detail: format!("{e:?}"),
            })?;

        log::info!(
            "shared-memory particle service {service_name_str} ready (max {max_particles} particles, event {ready_str})"
        );
        Ok(Self {
            publisher,
            notifier,
            node,
            service_name: service_name_str.to_string(),
            selection: Selection::Active,
            frame_counter: 0,
            cleanup_interval: DEFAULT_CLEANUP_INTERVAL,
            last_cleanup: Instant::now(),
        })
    }

    pub fn service_name(&self) -> &str {
        &self.service_name
    }

    pub fn selection(&self) -> Selection {
        self.selection
    }

    pub fn set_selection(&mut self, selection: Selection) {
        self.selection = selection;
    }

    /// How often `publish` removes resources of dead nodes (e.g. killed subscribers, whose
    /// slots would otherwise stay taken). `Duration::MAX` disables it.
    pub fn set_cleanup_interval(&mut self, interval: Duration) {
        self.cleanup_interval = interval;
    }

    /// Frames published so far.
    pub fn frames_published(&self) -> u64 {
        self.frame_counter
    }

    /// Writes one frame straight from the particle arrays into shared memory and wakes the
    /// listeners. Never blocks; with no subscriber it still publishes (history for late
    /// joiners). An error leaves the publisher usable for the next frame.
    pub fn publish(
        &mut self,
        particles: &ParticleSet,
        frame: &FrameInfo,
    ) -> Result<PublishStats, ShmError> {
        let start = Instant::now();
        let total = particles.len();
        check_consistent(particles)?;
        let total_u32 = u32::try_from(total).map_err(|_| ShmError::TooManyParticles(total))?;

        let selected = |f: u8| match self.selection {
            Selection::Active => f & flags::ACTIVE != 0,
            Selection::All => true,
        };
        // One cheap pass over the flag bytes: the slice length is fixed at loan time.
        let count = match self.selection {
            Selection::Active => particles.flags.iter().filter(|&&f| selected(f)).count(),
            Selection::All => total,
        };

        let mut sample = self
            .publisher
            .loan_slice_uninit(count)
            .map_err(|e| ShmError::Loan {
                count,
                detail: format!("{e:?}"),
            })?;
        *sample.user_header_mut() = FrameHeader {
            step: frame.step,
            simulation_time: frame.simulation_time,
            frame_counter: self.frame_counter,
            insert_vertex_angle_deg: frame.insert.vertex_angle_deg,
            insert_height_above_orifice: frame.insert.height_above_orifice,
            insert_base_radius: frame.insert.base_radius,
            // count <= total, which fits u32.
            particle_count: count as u32,
            total_particles: total_u32,
            insert_enabled: u8::from(frame.insert.enabled),
            selection: match self.selection {
                Selection::Active => SELECTION_ACTIVE,
                Selection::All => SELECTION_ALL,
            },
            reserved: [0; 6],
        };

        let mut written = 0usize;
        {
            let mut slots = sample.payload_mut().iter_mut();
            let p = particles;
            // Zipped iterators: no bounds checks in the hot loop.
            let rows = p
                .position
                .iter()
                .zip(&p.velocity)
                .zip(&p.angular_velocity)
                .zip(&p.radius)
                .zip(&p.tag)
                .zip(&p.layer)
                .zip(&p.flags);
            for ((((((x, v), w), &r), &id), &layer), &f) in rows {
                if !selected(f) {
                    continue;
                }
                let Some(slot) = slots.next() else { break };
                write_streaming(
                    slot,
                    ParticleState {
                        position: [x.x, x.y, x.z],
                        velocity: [v.x, v.y, v.z],
                        angular_velocity: [w.x, w.y, w.z],
                        radius: r,
                        id,
                        layer,
                        flags: f,
                        reserved: [0; 2],
                    },
                );
                written += 1;
            }
            finish_streaming();
        }
        if written != count {
            // Unreachable with a consistent set (same predicate, same flags); refuse to send
            // uninitialised memory rather than trust it.
            return Err(ShmError::InconsistentParticleSet(format!(
                "wrote {written} of {count} selected particles"
            )));
        }
        let fill = start.elapsed();
        // SAFETY: all `count` elements of the slice were written above.
        let sample = unsafe { sample.assume_init() };
        let subscribers = sample
            .send()
            .map_err(|e| ShmError::Send(format!("{e:?}")))?;
        self.frame_counter += 1;

        // The frame is out; a failed wake-up only delays consumers until their timeout.
        let listeners = self.notifier.notify().unwrap_or_else(|e| {
            log::warn!("particles_ready notification failed: {e:?}");
            0
        });

        if self.last_cleanup.elapsed() >= self.cleanup_interval {
            cleanup_dead_nodes(&self.node);
            self.last_cleanup = Instant::now();
        }

        Ok(PublishStats {
            frame_counter: self.frame_counter - 1,
            particles: count,
            subscribers,
            listeners,
            elapsed: start.elapsed(),
            fill,
        })
    }
}

/// Writes one particle into the loaned slice with non-temporal stores (x86_64): the frame is
/// read by another process, not by this core, so the stores bypass the cache and spare the
/// read of every line a normal store makes first (and the subscriber's core keeps no stale
/// copies to invalidate). A plain write elsewhere.
#[inline(always)]
fn write_streaming(slot: &mut std::mem::MaybeUninit<ParticleState>, state: ParticleState) {
    #[cfg(target_arch = "x86_64")]
    {
        const WORDS: usize = std::mem::size_of::<ParticleState>() / 8;
        const _: () = assert!(std::mem::size_of::<ParticleState>() == 8 * WORDS);
        const _: () = assert!(std::mem::align_of::<ParticleState>() >= 8);
        let words: [i64; WORDS] = bytemuck_words(state);
        let target = slot.as_mut_ptr().cast::<i64>();
        for (k, word) in words.into_iter().enumerate() {
            // SAFETY: `target` points at a ParticleState slot of the loaned slice, 8-byte
            // aligned and `WORDS` words long (asserted above); movnti (SSE2) is part of
            // every x86_64 CPU.
            unsafe { std::arch::x86_64::_mm_stream_si64(target.add(k), word) };
        }
    }
    #[cfg(not(target_arch = "x86_64"))]
    slot.write(state);
}

/// The words of a particle state, in memory order.
#[cfg(target_arch = "x86_64")]
#[inline(always)]
fn bytemuck_words(state: ParticleState) -> [i64; std::mem::size_of::<ParticleState>() / 8] {
    // SAFETY: ParticleState is #[repr(C)] plain data with no padding (its reserved bytes are
    // explicit), so every byte is initialised and any bit pattern is a valid i64.
    unsafe { std::mem::transmute(state) }
}

/// Orders the non-temporal stores before the send that publishes them.
#[inline(always)]
fn finish_streaming() {
    #[cfg(target_arch = "x86_64")]
    // SAFETY: sfence (SSE) has no preconditions.
    unsafe {
        std::arch::x86_64::_mm_sfence()
    };
}

fn check_consistent(p: &ParticleSet) -> Result<(), ShmError> {
    let n = p.position.len();
    let lens = [
        ("velocity", p.velocity.len()),
        ("angular_velocity", p.angular_velocity.len()),
        ("radius", p.radius.len()),
        ("tag", p.tag.len()),
        ("layer", p.layer.len()),
        ("flags", p.flags.len()),
    ];
    match lens.iter().find(|(_, len)| *len != n) {
        Some((name, len)) => Err(ShmError::InconsistentParticleSet(format!(
            "{name} has {len} entries, position has {n}"
        ))),
        None => Ok(()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_second_publisher_on_a_node_name_names_the_node() {
        let node = format!("dup_test_{}", std::process::id());
        let service = super::super::particles_service_name(&node);
        let _first = ParticlePublisher::new(&service, 8).expect("first publisher");
        let Err(e) = ParticlePublisher::new(&service, 8) else {
            panic!("a second publisher on {service} was allowed");
        };
        let text = e.to_string();
        assert!(
            text.contains(&format!("another node named '{node}'"))
                && text.contains("ExceedsMaxSupportedPublishers")
                && text.contains("-r __node:="),
            "{text}"
        );
    }
}
