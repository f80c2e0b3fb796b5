//! Consuming side, for Rust analysis processes (examples/flow_monitor.rs, tests).

use std::time::{Duration, Instant};

use iceoryx2::port::listener::Listener;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use iceoryx2::sample::Sample;

use super::publisher::{cleanup_dead_nodes, node_name, service_name};
use super::state::{FrameHeader, ParticleState};
use super::{ready_service_name, ShmError};

/// One received frame. It borrows shared memory until dropped: read it, then drop it (a
/// subscriber may hold at most two at a time).
pub type FrameSample = Sample<ipc::Service, [ParticleState], FrameHeader>;

/// Subscriber to `silo_dem/<node>/particles` plus a listener on its `_ready` event.
pub struct ParticleSubscriber {
    // Ports before the node (drop order).
    subscriber: Subscriber<ipc::Service, [ParticleState], FrameHeader>,
    listener: Listener<ipc::Service>,
    node: Node<ipc::Service>,
}

impl std::fmt::Debug for ParticleSubscriber {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ParticleSubscriber")
            .field("node", self.node.name())
            .finish_non_exhaustive()
    }
}

const RETRY_PERIOD: Duration = Duration::from_millis(50);

impl ParticleSubscriber {
    /// Opens the service, retrying until the publisher created it or `timeout` passed. The
    /// service settings are taken from the publisher (`open`, not `open_or_create`), so a
    /// consumer never fixes them for the solver. With `handle_signals`, SIGINT/SIGTERM only set
    /// a flag read by [`Self::termination_requested`] (for clean exits of monitors).
    pub fn open(
        service_name_str: &str,
        timeout: Duration,
        handle_signals: bool,
    ) -> Result<Self, ShmError> {
        let name = service_name(service_name_str)?;
        let ready_str = ready_service_name(service_name_str);
        let ready = service_name(&ready_str)?;
        let mode = if handle_signals {
            SignalHandlingMode::HandleTerminationRequests
        } else {
            SignalHandlingMode::Disabled
        };
        let node = NodeBuilder::new()
            .name(&node_name(service_name_str, "subscriber")?)
            .signal_handling_mode(mode)
            .create::<ipc::Service>()
            .map_err(|e| ShmError::Node(format!("{e:?}")))?;
        cleanup_dead_nodes(&node);

        let deadline = Instant::now() + timeout;
        let service = loop {
            match node
                .service_builder(&name)
                .publish_subscribe::<[ParticleState]>()
                .user_header::<FrameHeader>()
                .open()
            {
                Ok(s) => break s,
                Err(e) if Instant::now() >= deadline => {
                    return Err(match e {
                        iceoryx2::service::builder::publish_subscribe::PublishSubscribeOpenError::DoesNotExist => {
                            ShmError::ServiceNotFound(service_name_str.to_string())
                        }
                        e => ShmError::Service {
                            service: service_name_str.to_string(),
                            detail: format!("{e:?}"),
                        },
                    });
                }
                Err(_) => std::thread::sleep(RETRY_PERIOD),
            }
        };
        let event = loop {
            match node.service_builder(&ready).event().open() {
                Ok(s) => break s,
                Err(e) if Instant::now() >= deadline => {
                    return Err(ShmError::Service {
                        service: ready_str,
                        detail: format!("{e:?}"),
                    })
                }
                Err(_) => std::thread::sleep(RETRY_PERIOD),
            }
        };
        let subscriber = service
            .subscriber_builder()
            .create()
            .map_err(|e| ShmError::Port {
                service: service_name_str.to_string(),
                detail: format!("{e:?}"),
            })?;
        let listener = event
            .listener_builder()
            .create()
            .map_err(|e| ShmError::Port {
                service: ready_str,
                detail: format!("{e:?}"),
            })?;
        Ok(Self {
            subscriber,
            listener,
            node,
        })
    }

    /// Next buffered frame (oldest first), or `None`.
    pub fn receive(&self) -> Result<Option<FrameSample>, ShmError> {
        self.subscriber
            .receive()
            .map_err(|e| ShmError::Receive(format!("{e:?}")))
    }

    /// Blocks until the publisher signals a frame or `timeout` passes. Returns whether a
    /// signal arrived; frames may be there either way, so always drain [`Self::receive`].
    pub fn wait(&self, timeout: Duration) -> Result<bool, ShmError> {
        self.listener
            .timed_wait(|_| {}, timeout)
            .map(|n| n > 0)
            .map_err(|e| ShmError::Wait(format!("{e:?}")))
    }

    /// Waits (up to `timeout`) and returns the next frame, skipping nothing.
    pub fn next_frame(&self, timeout: Duration) -> Result<Option<FrameSample>, ShmError> {
        let deadline = Instant::now() + timeout;
        loop {
            if let Some(s) = self.receive()? {
                return Ok(Some(s));
            }
            let now = Instant::now();
            if now >= deadline {
                return Ok(None);
            }
            self.wait(deadline - now)?;
        }
    }

    /// True after SIGINT/SIGTERM when opened with `handle_signals`.
    pub fn termination_requested(&self) -> bool {
        self.node.wait(Duration::ZERO).is_err()
    }
}
