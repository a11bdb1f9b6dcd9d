//! A short pixel run trained in DMControl-GB's video-hard setting and evaluated in three
//! settings (`eval_modes`), stopped after its first checkpoint and resumed: one eval.csv
//! row per evaluation and mode, in order, none twice; the envs of each mode see what the
//! mode shows.

mod common;

use simoun_envs::{DistractionMode, Env};
use simoun_train::trainer::{make_env, make_env_in};
use simoun_train::{TrainConfig, Trainer};

fn config() -> TrainConfig {
    TrainConfig::dmc("cartpole-swingup")
        .unwrap()
        .with_overrides(
            &common::TINY_PIXELS
                .into_iter()
                .chain([
                    "eval_every=400",
                    "checkpoint_every=400",
                    "distraction.mode=video-hard",
                    r#"eval_modes=["train", "color-hard", "video-easy"]"#,
                ])
                .map(String::from)
                .collect::<Vec<_>>(),
        )
        .unwrap()
}

#[test]
fn a_video_hard_run_evaluates_every_mode_and_resumes() {
    let dir = std::env::temp_dir().join(format!("simoun-distraction-run-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let config = config();
    config.validate().unwrap();
    let text = config.to_toml();
    assert!(
        text.contains("[distraction]") && text.contains("video-hard"),
        "{text}"
    );

    let mut first = Trainer::new(config.clone(), &dir).unwrap();
    first.stop_at(400);
    first.run().unwrap();
    drop(first);
    let mut resumed = Trainer::resume(&dir).unwrap();
    resumed.run().unwrap();
    drop(resumed);

    let eval = std::fs::read_to_string(dir.join("eval.csv")).unwrap();
    let header: Vec<&str> = eval.lines().next().unwrap().split(',').collect();
    let mode_col = header.iter().position(|&c| c == "mode");
    let mode_col = mode_col.unwrap_or_else(|| panic!("no mode column: {eval}"));
    let rows: Vec<(u64, String)> = eval
        .lines()
        .skip(1)
        .map(|l| {
            let cells: Vec<&str> = l.split(',').collect();
            (cells[0].parse().unwrap(), cells[mode_col].to_string())
        })
        .collect();
    let modes = ["train", "color-hard", "video-easy"];
    let steps: Vec<u64> = rows.iter().map(|r| r.0).step_by(3).collect();
    assert!(
        steps.len() >= 2,
        "evaluations before and after the resume: {eval}"
    );
    for (i, &step) in steps.iter().enumerate() {
        for (j, mode) in modes.iter().enumerate() {
            assert_eq!(rows[3 * i + j], (step, mode.to_string()), "{eval}");
        }
    }
    assert_eq!(rows.len(), 3 * steps.len(), "{eval}");
    assert!(dir.join("checkpoint").join("state.bin").exists());

    // What each mode's env shows, from the same reset seed: the training env (video-hard)
    // and the video-easy one differ from dm_control's scene; colour-hard does too.
    let first_frame =
        |mut e: Box<dyn Env>| e.reset(Some(7)).unwrap().pixels().unwrap().data.clone();
    let plain = first_frame(make_env_in(&config, DistractionMode::Train).unwrap());
    assert_ne!(first_frame(make_env(&config).unwrap()), plain);
    for mode in [DistractionMode::ColorHard, DistractionMode::VideoEasy] {
        assert_ne!(
            first_frame(make_env_in(&config, mode).unwrap()),
            plain,
            "{mode}"
        );
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn distraction_keys_are_checked() {
    let bad = |sets: &[&str]| {
        TrainConfig::dmc("cartpole-swingup")
            .unwrap()
            .with_overrides(&sets.iter().map(|s| s.to_string()).collect::<Vec<_>>())
            .and_then(|c| c.validate())
            .unwrap_err()
            .to_string()
    };
    let unknown = bad(&["distraction.mode=video-medium"]);
    assert!(
        unknown.contains("unknown variant") && unknown.contains("video-hard"),
        "{unknown}"
    );
    assert!(bad(&[r#"eval_modes=["train", "train"]"#]).contains("twice"));
    let state = TrainConfig::dmc_state("cartpole-swingup")
        .unwrap()
        .with_overrides(&["eval_modes=[\"video-hard\"]".to_string()])
        .unwrap()
        .validate()
        .unwrap_err()
        .to_string();
    assert!(
        state.contains("eval_modes") && state.contains("pixel"),
        "{state}"
    );
}
