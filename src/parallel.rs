//! Data-parallel loops that become plain loops without the `parallel` feature. Every loop
//! writes only to its own element, so results do not depend on the thread count.

/// Callers import `rayon::prelude::*` under the feature.
/// `par_chunks_mut!(v, n)`: a parallel iterator over chunks of `n` elements, or a serial one.
#[cfg(feature = "parallel")]
macro_rules! par_chunks_mut {
    ($v:expr, $n:expr) => {
        $v.par_chunks_mut($n)
    };
}
#[cfg(not(feature = "parallel"))]
macro_rules! par_chunks_mut {
    ($v:expr, $n:expr) => {
        $v.chunks_mut($n)
    };
}

pub(crate) use par_chunks_mut;

/// Elements per piece when a loop is split across threads.
const PARALLEL_CHUNK: usize = 256;

/// Runs the step on a pool of `threads` workers (0 = all cores), or inline on the calling
/// thread for one worker (then loops are never split, so the pool is not involved at all and
/// no thread hand-off is paid per step).
#[derive(Clone, Debug, Default)]
pub struct WorkerPool {
    #[cfg(feature = "parallel")]
    pool: Option<std::sync::Arc<rayon::ThreadPool>>,
    threads: usize,
}

impl WorkerPool {
    pub fn new(threads: usize) -> Self {
        #[cfg(feature = "parallel")]
        {
            let threads = if threads == 0 {
                std::thread::available_parallelism().map_or(1, |n| n.get())
            } else {
                threads
            };
            if threads <= 1 {
                return Self {
                    pool: None,
                    threads: 1,
                };
            }
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .thread_name(|i| format!("silo-dem-solver-{i}"))
                .build()
                .ok()
                .map(std::sync::Arc::new);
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

    /// Elements per piece of the chunked loops over `len` elements: one piece (never split)
    /// with one worker, else pieces of [`PARALLEL_CHUNK`]. Many small pieces rather than one
    /// per worker: a worker that is late to wake (as after the serial work between steps)
    /// then finds pieces left to take, instead of one half that the first worker ends up
    /// doing alone (measured: `simulate` on two threads, 38.6 against 47.5 ns per
    /// particle-step).
    pub fn chunk(&self, len: usize) -> usize {
        if self.threads() <= 1 {
            usize::MAX
        } else {
            PARALLEL_CHUNK.min(len.max(1))
        }
    }

    /// Runs `f` inside the pool (inline with one worker, or when already on one of its
    /// threads, as inside [`WorkerPool::install`] around a batch of steps).
    pub fn install<R: Send>(&self, f: impl FnOnce() -> R + Send) -> R {
        #[cfg(feature = "parallel")]
        if let Some(pool) = &self.pool {
            if pool.current_thread_index().is_none() {
                return pool.install(f);
            }
        }
        f()
    }
}

/// Work that splits into numbered blocks: `split_at(b)` cuts it into blocks before `b` and
/// from `b` on (each part keeps its own absolute block numbers).
pub(crate) trait Blocks: Sized + Send {
    fn split_at(self, block: usize) -> (Self, Self);
}

/// Runs `work` on each block of `blocks`, split in halves across the pool's threads when
/// `parallel` (by `rayon::join`, which needs no allocation), or one after the other.
pub(crate) fn for_each_block<T: Blocks>(
    parallel: bool,
    blocks: std::ops::Range<usize>,
    items: T,
    work: &(impl Fn(usize, T) + Sync),
) {
    if blocks.is_empty() {
        return;
    }
    #[cfg(feature = "parallel")]
    if parallel && blocks.len() > 1 {
        let middle = blocks.start + blocks.len() / 2;
        let (left, right) = items.split_at(middle);
        rayon::join(
            || for_each_block(true, blocks.start..middle, left, work),
            || for_each_block(true, middle..blocks.end, right, work),
        );
        return;
    }
    let _ = parallel;
    let mut rest = items;
    for b in blocks.start..blocks.end - 1 {
        let (head, tail) = rest.split_at(b + 1);
        work(b, head);
        rest = tail;
    }
    work(blocks.end - 1, rest);
}
