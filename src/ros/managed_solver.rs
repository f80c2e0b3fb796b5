//! The solver's life in a managed (lifecycle) node: started at configure (fill or cached
//! fill on its own thread), stopped at cleanup, started again at the next configure.

use std::sync::{Arc, Mutex, MutexGuard};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use crate::config::Config;
use crate::ros::node::{CommandReceiver, TelemetrySender};
use crate::ros::solver::{self, SolverError, SolverOptions, SolverReport};

/// What a managed node asks of whoever runs its solver.
pub trait SolverHost: Send {
    /// Starts a solver with this configuration; it fills on its own thread and sends one
    /// telemetry sample when it is ready (paused, at t = 0).
    fn start(&mut self, config: Config) -> Result<(), String>;
    /// No solver thread is running (none was started, or it has ended).
    fn stopped(&mut self) -> bool;
}

/// How a solver thread ended: `Err` if it panicked.
pub type SolverEnd = std::thread::Result<Result<SolverReport, SolverError>>;

struct Inner {
    options: SolverOptions,
    tx: TelemetrySender,
    rx: CommandReceiver,
    running: Option<JoinHandle<Result<SolverReport, SolverError>>>,
    /// The last solver that ended.
    ended: Option<SolverEnd>,
}

/// Shared by the node (start, stop) and `silo-dem node` (errors, the final report). The
/// channels stay open across solvers: it keeps one end of each.
#[derive(Clone)]
pub struct ManagedSolver(Arc<Mutex<Inner>>);

impl ManagedSolver {
    pub fn new(options: SolverOptions, tx: TelemetrySender, rx: CommandReceiver) -> Self {
        ManagedSolver(Arc::new(Mutex::new(Inner {
            options,
            tx,
            rx,
            running: None,
            ended: None,
        })))
    }

    fn lock(&self) -> MutexGuard<'_, Inner> {
        // A panic while holding the lock leaves plain data: still usable.
        let mut inner = self.0.lock().unwrap_or_else(|e| e.into_inner());
        if inner.running.as_ref().is_some_and(|h| h.is_finished()) {
            let handle = inner.running.take().expect("checked");
            inner.ended = Some(handle.join());
        }
        inner
    }

    /// The last solver ended with an error (or panicked).
    pub fn failed(&self) -> bool {
        matches!(self.lock().ended, Some(Err(_)) | Some(Ok(Err(_))))
    }

    /// No solver thread is running (none was started, or it has ended).
    pub fn idle(&self) -> bool {
        self.lock().running.is_none()
    }

    /// Waits up to `timeout` for a running solver to end (the caller has sent `Stop`) and
    /// returns how the last one ended; `None` if none ran, or it is still running (filling).
    pub fn finish(&self, timeout: Duration) -> Option<SolverEnd> {
        let deadline = Instant::now() + timeout;
        while self.lock().running.is_some() && Instant::now() < deadline {
            std::thread::sleep(Duration::from_millis(20));
        }
        let mut inner = self.lock();
        if inner.running.is_some() {
            return None;
        }
        inner.ended.take()
    }
}

impl SolverHost for ManagedSolver {
    fn start(&mut self, config: Config) -> Result<(), String> {
        let mut inner = self.lock();
        if inner.running.is_some() {
            return Err("the previous solver is still running".into());
        }
        // Commands sent while no solver ran are already in `config`.
        while inner.rx.try_recv().is_ok() {}
        let handle = solver::spawn(
            config,
            inner.options.clone(),
            inner.tx.clone(),
            inner.rx.clone(),
        )
        .map_err(|e| format!("cannot start the solver thread: {e}"))?;
        inner.running = Some(handle);
        inner.ended = None;
        Ok(())
    }

    fn stopped(&mut self) -> bool {
        self.idle()
    }
}
