//! Gives this crate's binaries a RUNPATH to the project-local MuJoCo library and to the
//! libpython pyo3 was built against (the driving task runs Python in-process), and names
//! the code they were built from (`SIMOUN_CODE_VERSION`: the git commit, `-dirty` with
//! uncommitted changes to tracked files, `unknown` outside a git checkout).
use std::path::Path;
use std::process::Command;

fn main() {
    println!("cargo::rerun-if-env-changed=MUJOCO_DYNAMIC_LINK_DIR");
    if let Ok(dir) = std::env::var("MUJOCO_DYNAMIC_LINK_DIR") {
        println!("cargo::rustc-link-arg=-Wl,-rpath,{dir}");
    }
    pyo3_build_config::add_libpython_rpath_link_args();
    println!("cargo::rustc-env=SIMOUN_CODE_VERSION={}", code_version());
}

fn git(args: &[&str]) -> Option<String> {
    let out = Command::new("git")
        .args(args)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .ok()?;
    out.status
        .success()
        .then(|| String::from_utf8_lossy(&out.stdout).trim().to_string())
}

fn code_version() -> String {
    let Some(commit) = git(&["rev-parse", "--short=12", "HEAD"]) else {
        return "unknown".into();
    };
    // Rerun on a new commit, a change of branch, a staged change, or an edit of the
    // workspace's code.
    if let Some(git_dir) = git(&["rev-parse", "--absolute-git-dir"]) {
        let git_dir = Path::new(&git_dir);
        for watched in ["HEAD", "index", "packed-refs"] {
            println!(
                "cargo::rerun-if-changed={}",
                git_dir.join(watched).display()
            );
        }
        if let Some(branch) = git(&["symbolic-ref", "-q", "HEAD"]) {
            println!("cargo::rerun-if-changed={}", git_dir.join(branch).display());
        }
    }
    let workspace = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    for watched in ["crates", "Cargo.lock", "Cargo.toml", "configs"] {
        println!(
            "cargo::rerun-if-changed={}",
            workspace.join(watched).display()
        );
    }
    let dirty =
        git(&["status", "--porcelain", "--untracked-files=no"]).is_some_and(|s| !s.is_empty());
    if dirty {
        format!("{commit}-dirty")
    } else {
        commit
    }
}
