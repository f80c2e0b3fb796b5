//! The queues between the solver thread and the node: telemetry and step times to the node
//! (never blocking the solver), commands to the solver.

use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;

use crate::ros::sim_control::SimControl;
use crate::ros::solver_health::SolverHealth;
use crate::snapshot::{Command, Telemetry};

#[derive(Clone)]
pub struct TelemetrySender {
    tx: async_channel::Sender<Telemetry>,
    dropped: Arc<AtomicU64>,
    step_times: async_channel::Sender<f64>,
    health: Arc<SolverHealth>,
}

impl TelemetrySender {
    /// Never blocks: a full queue loses its oldest sample (counted). Returns false once the
    /// node has gone away.
    pub fn send(&self, telemetry: Telemetry) -> bool {
        match self.tx.force_send(telemetry) {
            Ok(None) => true,
            Ok(Some(_old)) => {
                self.dropped.fetch_add(1, Ordering::Relaxed);
                true
            }
            Err(_) => false,
        }
    }

    pub fn dropped(&self) -> u64 {
        self.dropped.load(Ordering::Relaxed)
    }

    /// The simulation time after one step of a StepSimulation / SimulateSteps (published on
    /// /clock, and SimulateSteps feedback). Never blocks; a full queue loses its oldest.
    pub fn step_time(&self, sim_time_s: f64) {
        let _ = self.step_times.force_send(sim_time_s);
    }

    /// The health counters the node publishes on `/diagnostics`.
    pub fn health(&self) -> &SolverHealth {
        &self.health
    }
}

/// Node side of the telemetry queue.
pub struct TelemetryReceiver {
    pub(super) rx: async_channel::Receiver<Telemetry>,
    pub(super) dropped: Arc<AtomicU64>,
    pub(super) step_times: async_channel::Receiver<f64>,
    pub(super) health: Arc<SolverHealth>,
}

/// Node → solver. The solver drains it with `try_recv` (or `recv_blocking` while paused).
pub type CommandSender = async_channel::Sender<Command>;
pub type CommandReceiver = async_channel::Receiver<Command>;

/// Step times queued for /clock: a few milliseconds of the fastest stepping.
const STEP_TIMES_QUEUE: usize = 4096;

pub fn telemetry_channel(capacity: usize) -> (TelemetrySender, TelemetryReceiver) {
    let (tx, rx) = async_channel::bounded(capacity.max(1));
    let (step_tx, step_rx) = async_channel::bounded(STEP_TIMES_QUEUE);
    let dropped = Arc::new(AtomicU64::new(0));
    let health = Arc::new(SolverHealth::default());
    (
        TelemetrySender {
            tx,
            dropped: dropped.clone(),
            step_times: step_tx,
            health: health.clone(),
        },
        TelemetryReceiver {
            rx,
            dropped,
            step_times: step_rx,
            health,
        },
    )
}

pub fn command_channel(capacity: usize) -> (CommandSender, CommandReceiver) {
    async_channel::bounded(capacity.max(SimControl::<()>::MAX_COMMANDS))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn telemetry_queue_drops_the_oldest_and_counts() {
        let (tx, rx) = telemetry_channel(2);
        for step in 0..5 {
            assert!(tx.send(Telemetry {
                step,
                ..Default::default()
            }));
        }
        assert_eq!(tx.dropped(), 3);
        assert_eq!(rx.rx.try_recv().unwrap().step, 3);
        assert_eq!(rx.rx.try_recv().unwrap().step, 4);
        drop(rx);
        assert!(!tx.send(Telemetry::default()));
    }
}
