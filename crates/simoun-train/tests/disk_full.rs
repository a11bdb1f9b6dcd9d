//! A checkpoint write that fails as on a full disk (a test hook fails the second write
//! after its state.bin, before its replay) stops the run with an error naming the file,
//! and leaves the previous checkpoint loadable; the run resumes from it.

use simoun_train::Trainer;
use simoun_train::checkpoint::{load_state, locate};
use std::process::Command;

#[test]
fn a_failed_checkpoint_write_keeps_the_previous_checkpoint() {
    let dir = std::env::temp_dir().join(format!("simoun-diskfull-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let out = Command::new(env!("CARGO_BIN_EXE_simoun"))
        .env("SIMOUN_CHECKPOINT_FAIL_AT", "2")
        .args(["train", "--observation", "state", "--run-dir"])
        .arg(&dir)
        .args([
            "--set",
            "total_env_steps=5000",
            "--set",
            "init_env_steps=1000",
            "--set",
            "eval_episodes=1",
            "--set",
            "checkpoint_every=1000",
            "--set",
            "agent.hidden_dim=16",
        ])
        .output()
        .expect("run simoun");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "the run stops: {stderr}");
    assert!(
        stderr.contains("writing the checkpoint at env step 2000 failed")
            && stderr.contains("checkpoint.new/replay.bin")
            && stderr.contains("No space left on device")
            && stderr.contains("the last checkpoint (env step 1000)"),
        "{stderr}"
    );
    let ck = locate(&dir).expect("the previous checkpoint survives");
    assert!(ck.ends_with("checkpoint"));
    assert_eq!(load_state(&ck).unwrap().env_step, 1000);
    let mut resumed = Trainer::resume(&dir).unwrap();
    assert_eq!(resumed.env_step(), 1000);
    resumed.run().unwrap();
    assert_eq!(resumed.env_step(), 5000);
    let _ = std::fs::remove_dir_all(dir);
}
