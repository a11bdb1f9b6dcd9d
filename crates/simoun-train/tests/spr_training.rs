//! SPR's run (`--agent spr`) on the real ale-py through the bridge: a run stopped at a
//! game's end and resumed is bit-identical to the uninterrupted run; SIGTERM stops the
//! binary with a checkpoint that `--resume` continues to the end; the settings SPR shares
//! with the run must agree; and SAC's readers name an SPR checkpoint instead of failing.

mod common;

use simoun_train::checkpoint::{is_spr, locate};
use simoun_train::spr_checkpoint::load_state;
use simoun_train::{SprTrainer, TrainConfig};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// `--set`s of a small SPR run: 36x36 frames (the encoder's least), 40-step games, 16
/// hidden units, batch 4, learning from step 40, 120 steps, one thread.
const SMALL: [&str; 14] = [
    "atari.screen_size=36",
    "atari.max_episode_steps=40",
    "spr.hidden=16",
    "spr.batch_size=4",
    "batch_size=4",
    "spr.min_steps_learn=40",
    "init_transitions=40",
    "total_env_steps=120",
    "eval_every=60",
    "checkpoint_every=60",
    "eval_episodes=2",
    "deterministic=true",
    "replay_capacity=1000",
    "seed=3",
];

fn config(extra: &[&str]) -> TrainConfig {
    let sets: Vec<String> = SMALL.iter().chain(extra).map(|s| s.to_string()).collect();
    TrainConfig::for_task("atari-breakout")
        .unwrap()
        .with_agent("spr")
        .unwrap()
        .with_overrides(&sets)
        .unwrap()
}

fn temp_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("simoun-spr-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

/// `train.csv` without its timing column (`updates_per_s`), and `eval.csv`.
fn logs(dir: &Path) -> (Vec<String>, String) {
    let train = std::fs::read_to_string(dir.join("train.csv")).unwrap();
    let header: Vec<&str> = train.lines().next().unwrap().split(',').collect();
    let timing = header.iter().position(|h| *h == "updates_per_s").unwrap();
    let rows = train
        .lines()
        .map(|l| {
            let mut cells: Vec<&str> = l.split(',').collect();
            cells.remove(timing);
            cells.join(",")
        })
        .collect();
    (rows, std::fs::read_to_string(dir.join("eval.csv")).unwrap())
}

#[test]
fn an_spr_run_stopped_at_a_game_end_and_resumed_is_the_uninterrupted_run() {
    let config = config(&[]);
    config.validate().unwrap();
    let straight = temp_dir("straight");
    SprTrainer::new(config.clone(), &straight)
        .unwrap()
        .run()
        .unwrap();
    let split = temp_dir("split");
    let mut first = SprTrainer::new(config, &split).unwrap();
    first.stop_at(80);
    first.run().unwrap();
    assert_eq!(first.env_step(), 80, "games of 40 steps end at 80");
    drop(first);
    let ck = locate(&split).unwrap();
    assert!(is_spr(&ck));
    let state = load_state(&ck).unwrap();
    assert_eq!(state.env_step, 80);
    assert!(state.agent.updates > 0, "learning started at step 40");
    let mut resumed = SprTrainer::resume_on(&split, false, None).unwrap();
    assert_eq!(resumed.env_step(), 80);
    resumed.run().unwrap();
    drop(resumed);

    let (train_a, eval_a) = logs(&straight);
    let (train_b, eval_b) = logs(&split);
    assert_eq!(train_a, train_b, "the same games, losses and priorities");
    assert_eq!(eval_a, eval_b, "the same evaluations");
    let steps: Vec<&str> = eval_a
        .lines()
        .skip(1)
        .map(|l| l.split(',').next().unwrap())
        .collect();
    assert_eq!(steps, ["0", "80", "120"], "{eval_a}");
    // (2 updates per step from step 40: 81 steps of updates by 120.)
    let updates = load_state(&locate(&straight).unwrap())
        .unwrap()
        .agent
        .updates;
    assert_eq!(updates, 2 * 81);
    let losses = train_a.last().unwrap();
    assert!(
        losses.split(',').nth(4).unwrap().parse::<f64>().unwrap() > 0.0,
        "an RL loss is logged: {losses}"
    );
    for dir in [straight, split] {
        std::fs::remove_dir_all(dir).unwrap();
    }
}

fn last_train_step(dir: &Path) -> Option<u64> {
    let text = std::fs::read_to_string(dir.join("train.csv")).ok()?;
    text.lines().skip(1).last()?.split(',').next()?.parse().ok()
}

#[test]
fn sigterm_stops_an_spr_run_with_a_checkpoint_that_resumes_to_the_end() {
    let dir = temp_dir("sigterm");
    let mut sets: Vec<&str> = SMALL.to_vec();
    sets.retain(|s| {
        !["total_env_steps", "eval_every", "replay_capacity"]
            .iter()
            .any(|k| s.starts_with(k))
    });
    sets.extend([
        "total_env_steps=100000",
        "eval_every=100000",
        "replay_capacity=100000",
    ]);
    let mut child = common::pixel_run(&dir, &sets)
        .args(["--task", "atari-breakout", "--agent", "spr"])
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let started = Instant::now();
    while last_train_step(&dir).is_none_or(|s| s < 80) {
        assert!(child.try_wait().unwrap().is_none(), "training ended early");
        assert!(started.elapsed() < Duration::from_secs(300), "no progress");
        std::thread::sleep(Duration::from_millis(20));
    }
    let kill = Command::new("kill")
        .args(["-TERM", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(kill.success());
    let out = child.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    assert!(stderr.contains("stopped by a signal"), "{stderr}");
    let state = load_state(&locate(&dir).unwrap()).unwrap();
    assert!(state.env_step >= 80);
    assert_eq!(Some(state.env_step), last_train_step(&dir), "nothing lost");
    // Resumed to a near end, which evaluates there.
    let out = Command::new(env!("CARGO_BIN_EXE_simoun"))
        .args(["train", "--resume"])
        .arg(&dir)
        .args(["--stop-at", &(state.env_step + 40).to_string()])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let after = load_state(&locate(&dir).unwrap()).unwrap();
    assert!(
        after.env_step > state.env_step,
        "the resumed run trained on"
    );
    assert!(after.agent.updates > state.agent.updates);
    // SAC's readers name the checkpoint's kind.
    let out = Command::new(env!("CARGO_BIN_EXE_simoun"))
        .args(["eval"])
        .arg(&dir)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(stderr.contains("an SPR run's checkpoint"), "{stderr}");
    std::fs::remove_dir_all(dir).unwrap();
}

#[test]
fn spr_settings_are_checked_by_key() {
    let refused = |task: &str, sets: &[&str]| {
        TrainConfig::for_task(task)
            .unwrap()
            .with_agent("spr")
            .unwrap()
            .with_overrides(&sets.iter().map(|s| s.to_string()).collect::<Vec<_>>())
            .and_then(|c| c.validate())
            .unwrap_err()
            .to_string()
    };
    let e = refused("cartpole-swingup", &[]);
    assert!(e.contains("`algorithm`") && e.contains("Atari"), "{e}");
    let e = refused("atari-breakout", &["batch_size=64"]);
    assert!(
        e.contains("`batch_size`") && e.contains("spr.batch_size"),
        "{e}"
    );
    let e = refused("atari-breakout", &["init_transitions=1600"]);
    assert!(e.contains("spr.min_steps_learn"), "{e}");
    let e = refused("atari-breakout", &["spr.atoms=1"]);
    assert!(e.contains("`spr`") && e.contains("atoms"), "{e}");
    let e = refused("atari-breakout", &["replay_capacity=1000"]);
    assert!(e.contains("replay_capacity"), "{e}");
    let e = refused("atari-breakout", &["atari.screen_size=24"]);
    assert!(e.contains("atari.screen_size"), "{e}");
    // The preset itself is valid, and a SAC run refuses an [spr] table.
    let spr = TrainConfig::for_task("atari-hero")
        .unwrap()
        .with_agent("spr")
        .unwrap();
    spr.validate().unwrap();
    assert_eq!(spr.spr_config(), simoun_spr::SprConfig::default());
    let sac = TrainConfig::for_task("atari-hero")
        .unwrap()
        .with_overrides(&["spr.lr=1e-3".to_string()])
        .unwrap();
    let e = sac.validate().unwrap_err().to_string();
    assert!(e.contains("`spr`") && e.contains("algorithm"), "{e}");
}
