//! rayon's global pool for a run: how many threads, and whether the process's main thread
//! is one of them.
//!
//! By default rayon starts one worker per core beside the main thread. The main thread then
//! runs the serial parts of each update (autodiff bookkeeping, small ops) while the workers
//! that just finished a parallel op spin before they sleep: three runnable threads on two
//! cores, and the serial parts slow down. So when the pool is built on the process's main
//! thread, that thread becomes worker 0 and one fewer worker is started (a state-SAC update
//! 0.91x the time, median of 8 paired runs; docs/performance.md). Elsewhere (test threads,
//! which end while the pool lives on) the pool is rayon's default.

use anyhow::{Result, bail};

/// Builds the global pool before any parallel work (later it is too late to choose): one
/// thread in deterministic mode, so that every parallel sum is added in one order, else
/// one per core (or `RAYON_NUM_THREADS`).
pub fn configure(deterministic: bool) -> Result<()> {
    let mut builder = rayon::ThreadPoolBuilder::new();
    if deterministic {
        builder = builder.num_threads(1);
    }
    if std::thread::current().name() == Some("main") {
        builder = builder.use_current_thread();
    }
    let built = builder.build_global();
    if deterministic && built.is_err() && rayon::current_num_threads() != 1 {
        bail!(
            "deterministic = true needs a one-thread pool, but this process already runs {} \
             threads (start the run in a process of its own)",
            rayon::current_num_threads()
        );
    }
    Ok(())
}
