//! Which code trained a run: the commit this binary was built from, logged in
//! `RUN_DIR/versions.csv` (`env_step,code_version`) at every start and resume, so that a
//! run continued by newer builds says which parts each trained (`cargo xtask report`
//! lists them).

use std::io::Write;
use std::path::Path;

/// This build's code: a git commit, `-dirty` with uncommitted changes, or `unknown`.
pub const CODE_VERSION: &str = env!("SIMOUN_CODE_VERSION");

/// Appends `env_step,CODE_VERSION` to `run_dir/versions.csv` (with its header when new).
pub fn record(run_dir: &Path, env_step: u64) -> std::io::Result<()> {
    let path = run_dir.join("versions.csv");
    let new = !path.exists();
    let mut file = std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(&path)?;
    let mut line = String::new();
    if new {
        line.push_str("env_step,code_version\n");
    }
    line.push_str(&format!("{env_step},{CODE_VERSION}\n"));
    file.write_all(line.as_bytes())?;
    file.sync_all()
}
