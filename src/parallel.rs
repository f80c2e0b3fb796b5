//! Data-parallel loops that become plain loops without the `parallel` feature. Every loop
//! writes only to its own element, so results do not depend on the thread count.

/// Callers import `rayon::prelude::*` under the feature.
/// `par_iter_mut!(v)`: a rayon parallel iterator over `&mut v[..]`, or a serial one.
#[cfg(feature = "parallel")]
macro_rules! par_iter_mut {
    ($v:expr) => {
        $v.par_iter_mut().with_min_len(256)
    };
}
#[cfg(not(feature = "parallel"))]
macro_rules! par_iter_mut {
    ($v:expr) => {
        $v.iter_mut()
    };
}

/// `par_chunks_mut!(v, n)`: parallel iterator over chunks of `n`.
#[cfg(feature = "parallel")]
macro_rules! par_chunks_mut {
    ($v:expr, $n:expr) => {
        $v.par_chunks_mut($n).with_min_len(256)
    };
}
#[cfg(not(feature = "parallel"))]
macro_rules! par_chunks_mut {
    ($v:expr, $n:expr) => {
        $v.chunks_mut($n)
    };
}

pub(crate) use par_chunks_mut;
pub(crate) use par_iter_mut;

/// Runs `f` on a pool of `threads` workers (0 = all cores), or inline without the feature.
#[derive(Debug, Default)]
pub struct WorkerPool {
    #[cfg(feature = "parallel")]
    pool: Option<rayon::ThreadPool>,
    threads: usize,
}

impl WorkerPool {
    pub fn new(threads: usize) -> Self {
        #[cfg(feature = "parallel")]
        {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .thread_name(|i| format!("silo-dem-solver-{i}"))
                .build()
                .ok();
            let threads = pool.as_ref().map_or(1, |p| p.current_num_threads());
            Self { pool, threads }
        }
        #[cfg(not(feature = "parallel"))]
        {
            let _ = threads;
            Self { threads: 1 }
        }
    }

    pub fn threads(&self) -> usize {
        self.threads.max(1)
    }

    pub fn install<R: Send>(&self, f: impl FnOnce() -> R + Send) -> R {
        #[cfg(feature = "parallel")]
        if let Some(pool) = &self.pool {
            return pool.install(f);
        }
        f()
    }
}
