//! Who else steps the discharge: nobody ([`Alone`], one process) or the other MPI ranks
//! (`domain::simulate`); the discharge loop ([`super::simulate_among`]) asks them at fixed
//! points of every step.

use std::path::Path;

use crate::config::Config;
use crate::scenario::silo::FillCache;
use crate::snapshot::Telemetry;

use super::{Run, SimulateError};

/// The other processes of a discharge: none (one process, [`Alone`]), or the other MPI ranks
/// (feature `mpi`, `domain::simulate`), which step the same silo and must agree on when it
/// stops. Every method is called on every process at the same step.
pub trait Partners {
    /// Whether this process writes the outputs, shows the progress and hands out the
    /// telemetry (rank 0).
    fn writes_outputs(&self) -> bool {
        true
    }

    /// How the fill may use `fill.cache_dir` here.
    fn fill_cache(&mut self, _config: &Config) -> FillCache {
        FillCache::READ_WRITE
    }

    /// After the fill, before the first discharge step.
    fn start(&mut self, _run: &mut Run) -> Result<(), SimulateError> {
        Ok(())
    }

    /// Runs `f` (the discharge loop): one process runs it inside the solver's worker pool.
    fn enter<R: Send>(&mut self, f: impl FnOnce(&mut Self) -> R + Send) -> R {
        f(self)
    }

    /// One discharge step; `needs_state(step)`: the outputs after that step read the
    /// particles (VTK, shared memory). Returns the telemetry when an output interval closed.
    fn step(
        &mut self,
        run: &mut Run,
        needs_state: &dyn Fn(u64) -> bool,
    ) -> Result<Option<Telemetry>, SimulateError> {
        let _ = needs_state;
        Ok(run.step()?)
    }

    /// After the step's outputs.
    fn after_outputs(&mut self, _run: &mut Run) {}

    /// Writes the silo's checkpoint to `path`, as one process has it (the MPI ranks gather
    /// it to rank 0, which writes); after [`Partners::after_outputs`].
    fn save_checkpoint(&mut self, run: &mut Run, path: &Path) -> Result<(), SimulateError> {
        run.save_checkpoint(path)
    }

    /// After the discharge, before the summary (which reads the particles).
    fn finish(&mut self, _run: &mut Run) {}

    /// Whether every process goes on (`go_on`: this one's view; one stop stops all).
    fn all_go_on(&mut self, go_on: bool) -> bool {
        go_on
    }

    /// The writer's (empty or clogged, clogged) verdict, on every process.
    fn writers_verdict(&mut self, verdict: (bool, bool)) -> (bool, bool) {
        verdict
    }
}

/// One process: the discharge loop in the worker pool, nothing to agree on.
#[derive(Default)]
pub struct Alone {
    pool: Option<crate::parallel::WorkerPool>,
}

impl Partners for Alone {
    fn start(&mut self, run: &mut Run) -> Result<(), SimulateError> {
        self.pool = Some(run.silo.world.pool());
        Ok(())
    }

    fn enter<R: Send>(&mut self, f: impl FnOnce(&mut Self) -> R + Send) -> R {
        // With two or more workers that saves a thread hand-off on every step.
        match self.pool.clone() {
            Some(pool) => pool.install(|| f(self)),
            None => f(self),
        }
    }
}
