//! Helpers shared by the integration tests: where the repository, its venv and the
//! reference scripts are, and scratch directories.

use std::path::{Path, PathBuf};
use std::process::Command;

/// The repository root.
pub fn repo_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("tests/ has a parent")
        .to_path_buf()
}

/// The project venv's python (made by `cargo xtask setup`).
pub fn venv_python() -> PathBuf {
    let python = repo_root().join(".venv/bin/python");
    assert!(
        python.exists(),
        "{} is missing: run `cargo xtask setup` (or `cargo xtask test`) first",
        python.display()
    );
    python
}

/// Runs one of the reference scripts in `tests/python/` with the venv's python,
/// panicking with its stderr when it fails.
pub fn run_python(script: &str, args: &[&str]) {
    let out = Command::new(venv_python())
        .arg(repo_root().join("tests/python").join(script))
        .args(args)
        .env("MUJOCO_GL", "egl")
        .env("PYOPENGL_PLATFORM", "egl")
        .output()
        .expect("start python");
    assert!(
        out.status.success(),
        "{script} {args:?} failed:\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

/// A fresh, empty scratch directory unique to this test process and `name`.
pub fn scratch_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("simoun-test-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("create scratch dir");
    dir
}
