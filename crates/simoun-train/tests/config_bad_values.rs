//! Every config key, walked with values it must refuse: each gives a `ConfigError` that
//! names the key, never a panic, and never a config that validates. The table must name
//! every key the config has, so a new key cannot arrive without bad values of its own.

use simoun_train::TrainConfig;
use std::collections::BTreeSet;

/// `(key, values that must be refused)`. Type-wrong values (a string for a number, a
/// negative or fractional size) are refused while parsing; the others by `validate`.
const BAD: &[(&str, &[&str])] = &[
    ("task", &["\"cartpole-swing\"", "\"\"", "3"]),
    ("seed", &["-1", "1.5", "\"one\""]),
    ("observation", &["\"state\"", "\"rgb\"", "1"]),
    ("render_size", &["0", "83", "-1"]),
    ("frame_size", &["0", "101", "\"84\""]),
    ("render_quality", &["\"best\"", "true"]),
    ("variable_weather", &["\"yes\"", "1"]),
    ("action_repeat", &["0", "-8", "2.5"]),
    ("total_env_steps", &["0", "-1"]),
    ("init_transitions", &["-1", "\"a\""]),
    ("replay_capacity", &["0", "-5"]),
    ("batch_size", &["0", "-1", "1e9"]),
    ("eval_every", &["0", "-10"]),
    ("eval_episodes", &["0", "-1"]),
    ("eval_video", &["\"on\""]),
    ("eval_epsilon", &["-0.1", "1.5", "nan"]),
    ("checkpoint_every", &["0", "-1"]),
    ("backend", &["\"cpu\"", "\"\"", "0"]),
    ("on_nonfinite", &["\"skip\"", "\"ignore\"", "1"]),
    ("deterministic", &["\"yes\"", "1"]),
    ("keep_previous_checkpoint", &["\"no\"", "0"]),
    ("keep_checkpoint_weights", &["\"yes\"", "1"]),
    ("driving.env_id", &["\"\"", "\"  \"", "7"]),
    ("driving.vehicles", &["-1", "\"many\""]),
    ("driving.lanes", &["0", "-2"]),
    ("driving.episode_steps", &["0"]),
    ("driving.policy_frequency", &["0"]),
    ("driving.simulation_frequency", &["1", "-1"]),
    ("driving.height", &["0", "8"]),
    ("driving.width", &["0", "15"]),
    ("driving.scaling", &["0.0", "-3.0", "nan", "inf"]),
    ("driving.collision_weight", &["-1e-4", "nan"]),
    ("driving.steer_weight", &["-1.0", "inf"]),
    ("driving.vehicle_mass", &["0.0", "-1500.0", "nan"]),
    ("drawer.texture", &["\"velvet\"", "1"]),
    ("drawer.camera", &["\"\"", "\" \"", "2"]),
    ("drawer.height", &["0", "8"]),
    ("drawer.width", &["15", "-1"]),
    ("drawer.episode_steps", &["0", "501"]),
    ("drawer.render", &["\"best\"", "true"]),
    ("atari.frame_skip", &["0", "-4"]),
    ("atari.noop_max", &["-1", "\"30\""]),
    ("atari.screen_size", &["0", "8"]),
    ("atari.sticky_actions", &["-0.1", "1.5", "nan"]),
    ("atari.full_action_space", &["\"yes\"", "1"]),
    ("atari.max_episode_steps", &["0", "-1"]),
    ("atari.life_loss_terminal", &["\"no\"", "0"]),
    ("atari.clip_rewards", &["2"]),
    ("weather.seed", &["-1"]),
    ("weather.brightness", &["\"yes\""]),
    ("weather.glare", &["2"]),
    ("weather.clouds", &["\"no\""]),
    ("weather.shadows", &["0.5"]),
    ("weather.rain", &["\"\""]),
    ("agent.discount", &["-0.1", "1.5", "nan"]),
    ("agent.critic_lr", &["0.0", "-1e-3", "nan", "inf"]),
    ("agent.actor_lr", &["0.0", "-1e-3", "nan"]),
    ("agent.alpha_lr", &["0.0", "-1e-4"]),
    ("agent.aux_lr", &["0.0", "-1.0"]),
    ("agent.adam_beta1", &["1.0", "-0.1", "nan"]),
    ("agent.alpha_beta1", &["1.5", "-0.5"]),
    ("agent.init_temperature", &["0.0", "-0.1"]),
    (
        "agent.discrete_target_entropy_ratio",
        &["0.0", "1.5", "nan"],
    ),
    ("agent.actor_update_every", &["0", "-2"]),
    ("agent.target_update_every", &["0", "-2"]),
    ("agent.critic_tau", &["-0.01", "1.01", "nan"]),
    ("agent.encoder_tau", &["-0.05", "2.0"]),
    ("agent.hidden_dim", &["0", "-1024"]),
    ("agent.aux_hidden_dim", &["0", "-512"]),
    ("agent.transition_target", &["\"target\"", "1"]),
    ("agent.transition_reduction", &["\"sum\"", "1"]),
    ("agent.contrastive_similarity", &["\"cosine\""]),
    ("agent.contrastive_pairing", &["\"clean\""]),
    ("agent.actor_state", &["\"after\""]),
    ("agent.actor_head", &["\"shared\"", "1"]),
    ("agent.structure_diagnostics_every", &["-1", "\"often\""]),
    ("agent.gradient_diagnostics_every", &["-1", "1.5"]),
    ("agent.augmentation", &["\"crop-and-conv\"", "0"]),
    ("agent.curiosity", &["\"rnd\""]),
    ("agent.curiosity_scale", &["\"max\""]),
    ("agent.curiosity_c", &["0.0", "-0.2", "nan"]),
    ("agent.curiosity_lambda", &["-2e-5", "nan", "inf"]),
    (
        "agent.curiosity_extrinsic_max_init",
        &["-1.0", "nan", "inf"],
    ),
    ("agent.losses.transition", &["\"on\""]),
    ("agent.losses.contrastive", &["1"]),
    ("agent.losses.reward", &["\"true\""]),
    ("agent.encoder.frames", &["0", "1", "9"]),
    ("agent.encoder.height", &["0", "15", "83"]),
    ("agent.encoder.width", &["0", "85"]),
    ("agent.encoder.later_stride", &["0", "9", "-1"]),
    ("agent.encoder.feature_dim", &["0", "-50"]),
    ("agent.encoder.tanh", &["\"no\""]),
    ("agent.encoder.interaction", &["\"attention\"", "3"]),
    ("agent.encoder.beta", &["\"fixed\"", "\"learnt\""]),
    ("agent.encoder.interaction_key_dim", &["0", "-32"]),
    (
        "agent.encoder.interaction_positions",
        &["\"half\"", "{ pooled = 0 }"],
    ),
    ("agent.encoder.interaction_scale", &["\"sqrt\""]),
    ("agent.encoder.interaction_outer", &["\"max\"", "2"]),
    ("agent.encoder.interaction_axis", &["\"rows\""]),
    ("agent.encoder.fusion", &["\"sum\"", "0"]),
    ("agent.encoder.conv.implementation", &["\"cuda\""]),
    ("agent.encoder.conv.direct_kernels", &["\"auto\""]),
];

/// Every leaf key of a config with each optional key set.
fn every_key() -> BTreeSet<String> {
    fn walk(prefix: &str, value: &toml::Value, out: &mut BTreeSet<String>) {
        match value {
            toml::Value::Table(t) => {
                for (k, v) in t {
                    let key = if prefix.is_empty() {
                        k.clone()
                    } else {
                        format!("{prefix}.{k}")
                    };
                    walk(&key, v, out);
                }
            }
            _ => {
                out.insert(prefix.to_string());
            }
        }
    }
    let config = TrainConfig::for_task("cartpole-swingup")
        .unwrap()
        .with_overrides(&[
            "agent.encoder.interaction_key_dim=32".into(),
            "agent.encoder.interaction_positions=\"full\"".into(),
            "agent.encoder.interaction_scale=\"none\"".into(),
            "agent.encoder.interaction_outer=\"mean\"".into(),
            "agent.encoder.interaction_axis=\"queries\"".into(),
            "eval_epsilon=0.05".into(),
            "agent.actor_head=\"own\"".into(),
            "agent.structure_diagnostics_every=7".into(),
            "agent.gradient_diagnostics_every=7".into(),
        ])
        .unwrap();
    let mut keys = BTreeSet::new();
    walk("", &toml::Value::try_from(&config).unwrap(), &mut keys);
    keys
}

#[test]
fn the_table_covers_every_key() {
    let listed: BTreeSet<String> = BAD.iter().map(|(k, _)| k.to_string()).collect();
    let keys = every_key();
    let missing: Vec<_> = keys.difference(&listed).collect();
    let stale: Vec<_> = listed.difference(&keys).collect();
    assert!(missing.is_empty(), "keys without bad values: {missing:?}");
    assert!(stale.is_empty(), "listed keys the config lacks: {stale:?}");
}

#[test]
fn every_bad_value_is_refused_naming_its_key() {
    let mut refused = 0;
    let mut failures = Vec::new();
    for (key, values) in BAD {
        for value in *values {
            let assignment = format!("{key}={value}");
            let outcome = std::panic::catch_unwind(|| {
                TrainConfig::for_task("cartpole-swingup")
                    .and_then(|c| c.with_overrides(std::slice::from_ref(&assignment)))
                    .and_then(|c| c.validate().map(|_| c))
            });
            let err = match outcome {
                Err(_) => {
                    failures.push(format!("{assignment}: panicked"));
                    continue;
                }
                Ok(Ok(_)) => {
                    failures.push(format!("{assignment}: accepted"));
                    continue;
                }
                Ok(Err(e)) => e.to_string(),
            };
            // The error names the key: in full, or (for a check over a pair such as
            // height/width) its last part.
            let last = key.rsplit('.').next().unwrap();
            if !(err.contains(key) || err.contains(last)) {
                failures.push(format!(
                    "{assignment}: the error does not name the key: {err}"
                ));
                continue;
            }
            refused += 1;
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
    eprintln!("{refused} bad values refused over {} keys", BAD.len());
    assert!(refused >= 150, "{refused}");
}

#[test]
fn a_stride_the_frames_cannot_take_is_refused_before_any_network_is_built() {
    // 24 px at later stride 2: 24 -> 11 -> 5 -> 2, and the last 3x3 layer has no room.
    let err = TrainConfig::for_task("cartpole-swingup")
        .unwrap()
        .with_overrides(
            &[
                "render_size=24",
                "frame_size=24",
                "agent.encoder.height=24",
                "agent.encoder.width=24",
                "agent.encoder.later_stride=2",
            ]
            .map(String::from),
        )
        .unwrap()
        .validate()
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("later_stride") && err.contains("24x24"),
        "{err}"
    );
}
