//! A short pixel run trained in DMControl-GB's video-hard setting and evaluated in three
//! settings (`eval_modes`), stopped after its first checkpoint and resumed: one eval.csv
//! row per evaluation and mode, in order, none twice; the envs of each mode see what the
//! mode shows.

mod common;

use simoun_envs::{DistractionMode, Env};
use simoun_train::TrainConfig;
use simoun_train::trainer::{make_env, make_env_in};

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
    let config = config();
    let text = config.to_toml();
    assert!(
        text.contains("[distraction]") && text.contains("video-hard"),
        "{text}"
    );
    let (dir, log) = common::stop_and_resume(&config, "simoun-distraction-run", 400);
    let eval = &log.text;
    let mode_col = log.column("mode");
    let rows: Vec<(u64, String)> = log
        .rows
        .iter()
        .map(|r| (r[0].parse().unwrap(), r[mode_col].clone()))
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
