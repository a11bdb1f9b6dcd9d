//! A run whose losses overflow (a learning rate of 1e30) stops at the update that meets
//! the first non-finite loss, naming it, and keeps a checkpoint with finite weights; with
//! `on_nonfinite = "skip-update"` it drops those updates, counts them, and finishes.

use simoun_train::Trainer;
use simoun_train::checkpoint::locate;
use std::path::Path;
use std::process::Command;

fn run(dir: &Path, policy: &str) -> std::process::Output {
    let _ = std::fs::remove_dir_all(dir);
    Command::new(env!("CARGO_BIN_EXE_simoun"))
        .args(["train", "--observation", "state", "--run-dir"])
        .arg(dir)
        .args([
            "--set",
            "total_env_steps=4000",
            "--set",
            "init_transitions=250",
            "--set",
            "batch_size=16",
            "--set",
            "eval_episodes=1",
            "--set",
            "checkpoint_every=1000",
            "--set",
            "agent.hidden_dim=16",
            "--set",
            "agent.critic_lr=1e30",
            "--set",
            "agent.actor_lr=1e30",
            "--set",
        ])
        .arg(format!("on_nonfinite={policy}"))
        .output()
        .expect("run simoun")
}

#[test]
fn a_nonfinite_loss_stops_the_run_and_the_checkpoint_stays_finite() {
    let dir = std::env::temp_dir().join(format!("simoun-nan-stop-{}", std::process::id()));
    let out = run(&dir, "stop");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "the run must stop: {stderr}");
    assert!(
        stderr.contains("not a finite number") || stderr.contains("NaN or infinity"),
        "{stderr}"
    );
    assert!(
        ["L_Q", "L_pi", "alpha loss", "critic", "actor"]
            .iter()
            .any(|name| stderr.contains(name)),
        "the message names the loss or module: {stderr}"
    );
    assert!(
        stderr.contains("--resume") || stderr.contains("no checkpoint"),
        "{stderr}"
    );
    if locate(&dir).is_some() {
        let trainer = Trainer::resume(&dir).expect("the kept checkpoint loads");
        assert_eq!(
            trainer.agent().nonfinite_module(),
            None,
            "no poisoned checkpoint is written"
        );
    }
    let _ = std::fs::remove_dir_all(dir);
}

#[test]
fn skip_update_drops_nonfinite_updates_and_finishes() {
    let dir = std::env::temp_dir().join(format!("simoun-nan-skip-{}", std::process::id()));
    let out = run(&dir, "skip-update");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "the run finishes: {stderr}");
    let train = std::fs::read_to_string(dir.join("train.csv")).unwrap_or_default();
    let header: Vec<&str> = train
        .lines()
        .next()
        .unwrap_or_default()
        .split(',')
        .collect();
    let at = header.iter().position(|h| *h == "skipped_updates").unwrap();
    let skipped: u64 = train
        .lines()
        .skip(1)
        .map(|l| l.split(',').nth(at).unwrap().parse::<u64>().unwrap())
        .sum();
    assert!(
        skipped > 0,
        "updates were skipped and counted: {train}\n{stderr}"
    );
    assert!(stderr.contains("skipping updates"), "{stderr}");
    let _ = std::fs::remove_dir_all(dir);
}
