//! `simoun bench`: measurements printed side by side with their references.

use std::path::Path;
use std::process::Command;

mod attention_memory;
mod env_steps;
mod limit;
mod replay;
mod state_update;
mod update;

pub use attention_memory::{AttentionBenchArgs, bench_attention};
pub use env_steps::{EnvBenchArgs, bench_env};
pub use replay::{ReplayBenchArgs, bench_replay};
pub use state_update::{StateUpdateBenchArgs, bench_state_update};
pub use update::{UpdateBenchArgs, bench_update};

/// Runs a PyTorch reference (`command`: the venv's Python on `script` with its arguments)
/// and parses the JSON line it prints last, or says why it could not run (how to install
/// torch when it is missing).
pub(crate) fn reference_json(
    command: &mut Command,
    python: &Path,
    script: &Path,
) -> Result<serde_json::Value, String> {
    let out = command
        .output()
        .map_err(|e| format!("cannot run {}: {e}", python.display()))?;
    if !out.status.success() {
        let err = String::from_utf8_lossy(&out.stderr);
        if err.contains("No module named 'torch'") {
            return Err(
                "torch is not installed: .venv/bin/pip install -r requirements/bench.txt".into(),
            );
        }
        return Err(format!("{} failed:\n{err}", script.display()));
    }
    let text = String::from_utf8_lossy(&out.stdout);
    let line = text.lines().last().unwrap_or_default();
    serde_json::from_str(line).map_err(|e| format!("unreadable reference output `{line}`: {e}"))
}

/// The median over rounds of ours / the reference's, with its range when there are
/// several rounds; `-` when a round lacks the reference.
pub(crate) fn ratio_over_rounds(pairs: &[(f64, Option<f64>)]) -> String {
    let ratios: Vec<f64> = pairs
        .iter()
        .filter_map(|&(ms, t)| t.map(|t| ms / t))
        .collect();
    if ratios.len() < pairs.len() || ratios.is_empty() {
        return "-".to_string();
    }
    let (lo, hi) = ratios
        .iter()
        .fold((f64::MAX, f64::MIN), |(lo, hi), &r| (lo.min(r), hi.max(r)));
    let mid = median(ratios.clone());
    if ratios.len() == 1 {
        format!("{mid:.2}")
    } else {
        format!("{mid:.2} ({lo:.2}-{hi:.2})")
    }
}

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
