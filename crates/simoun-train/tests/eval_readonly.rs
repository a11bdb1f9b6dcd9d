//! `simoun eval RUN_DIR` evaluates the checkpoint's weights without touching the run:
//! every file in the run directory is byte-identical afterwards, and none is added.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;

/// Every file under `dir` with its bytes.
fn snapshot(dir: &Path) -> BTreeMap<PathBuf, Vec<u8>> {
    let mut files = BTreeMap::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for entry in std::fs::read_dir(&d).unwrap() {
            let path = entry.unwrap().path();
            if path.is_dir() {
                stack.push(path);
            } else {
                files.insert(path.clone(), std::fs::read(&path).unwrap());
            }
        }
    }
    files
}

fn simoun(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_simoun"))
        .args(args)
        .output()
        .expect("run simoun")
}

#[test]
fn eval_leaves_the_run_directory_byte_identical() {
    let dir = std::env::temp_dir().join(format!("simoun-eval-ro-{}", std::process::id()));
    let out_file = std::env::temp_dir().join(format!("simoun-eval-ro-{}.csv", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let d = dir.to_str().unwrap();
    let trained = simoun(&[
        "train",
        "--observation",
        "state",
        "--run-dir",
        d,
        "--set",
        "total_env_steps=2000",
        "--set",
        "init_env_steps=1000",
        "--set",
        "eval_episodes=1",
        "--set",
        "agent.hidden_dim=16",
    ]);
    assert!(
        trained.status.success(),
        "{}",
        String::from_utf8_lossy(&trained.stderr)
    );
    let before = snapshot(&dir);
    assert!(before.keys().any(|p| p.ends_with("checkpoint/replay.bin")));

    let eval = simoun(&[
        "eval",
        d,
        "--episodes",
        "2",
        "--out",
        out_file.to_str().unwrap(),
    ]);
    assert!(
        eval.status.success(),
        "{}",
        String::from_utf8_lossy(&eval.stderr)
    );
    let stdout = String::from_utf8_lossy(&eval.stdout);
    assert!(
        stdout.contains("at env step 2000") && stdout.contains("over 2 episodes"),
        "{stdout}"
    );
    let written = std::fs::read_to_string(&out_file).unwrap();
    let lines: Vec<&str> = written.lines().collect();
    assert_eq!(lines[0], "env_step,mean_return,std_return,episodes");
    assert!(
        lines[1].starts_with("2000,") && lines[1].ends_with(",2"),
        "{written}"
    );

    let inside = dir.join("eval.out.csv");
    let refused = simoun(&["eval", d, "--out", inside.to_str().unwrap()]);
    assert!(!refused.status.success());
    assert!(String::from_utf8_lossy(&refused.stderr).contains("inside the run directory"));
    let zero = simoun(&["eval", d, "--episodes", "0"]);
    assert!(!zero.status.success());

    let after = snapshot(&dir);
    assert_eq!(
        before.keys().collect::<Vec<_>>(),
        after.keys().collect::<Vec<_>>(),
        "no file added or removed"
    );
    for (path, bytes) in &before {
        assert!(after[path] == *bytes, "{} changed", path.display());
    }
    let _ = std::fs::remove_dir_all(&dir);
    let _ = std::fs::remove_file(out_file);
}
