//! `simoun bench`: measurements printed side by side with their references.

mod env_steps;
mod replay;
mod state_update;
mod update;

pub use env_steps::{EnvBenchArgs, bench_env};
pub use replay::{ReplayBenchArgs, bench_replay};
pub use state_update::{StateUpdateBenchArgs, bench_state_update};
pub use update::{UpdateBenchArgs, bench_update};

/// Median of a non-empty list.
pub fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        (v[n / 2 - 1] + v[n / 2]) / 2.0
    }
}
