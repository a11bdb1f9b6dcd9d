//! Every agent preset (`configs/agents/*.toml`, `simoun train --agent NAME`) builds and
//! trains: a short pixel run on the real renderer per preset, whose logs show the losses
//! that agent has and only those, and whose config is the preset's.

mod common;

use simoun_train::TrainConfig;
use simoun_train::presets::agent_names;

/// (agent, the train.csv loss columns it fills: transition, contrastive, reward).
const LOSSES: [(&str, [bool; 3]); 9] = [
    ("simoun", [true, true, true]),
    ("sac-pixel", [false, false, false]),
    ("curl", [false, true, false]),
    ("drq", [false, false, false]),
    ("svea", [false, false, false]),
    ("flare", [false, false, false]),
    ("deepmdp", [true, false, true]),
    ("late-fusion", [true, true, true]),
    ("early-fusion", [true, true, true]),
];

#[test]
fn every_agent_preset_trains_a_few_updates() {
    // SPR (Atari only, its own loop) has its own tests: tests/spr_training.rs.
    let sac_agents: Vec<&str> = agent_names().into_iter().filter(|a| *a != "spr").collect();
    assert_eq!(
        sac_agents,
        LOSSES.map(|(a, _)| a).to_vec(),
        "every shipped preset is covered"
    );
    let root = std::env::temp_dir().join(format!("simoun-agents-{}", std::process::id()));
    for (agent, filled) in LOSSES {
        let dir = root.join(agent);
        // 24x24 encoder input; CURL crops it from 28x28 frames.
        let frame = if agent == "curl" { 28 } else { 24 };
        let sets = [
            format!("frame_size={frame}"),
            "render_size=32".into(),
            "render_quality=fast".into(),
            "agent.encoder.height=24".into(),
            "agent.encoder.width=24".into(),
            "agent.hidden_dim=16".into(),
            "agent.aux_hidden_dim=16".into(),
            "batch_size=4".into(),
            "init_transitions=25".into(),
            "total_env_steps=400".into(),
            "eval_every=400".into(),
            "eval_episodes=1".into(),
            "checkpoint_every=400".into(),
            "eval_video=false".into(),
            "agent.structure_diagnostics_every=5".into(),
            "agent.gradient_diagnostics_every=10".into(),
        ];
        let sets_str: Vec<&str> = sets.iter().map(String::as_str).collect();
        let out = common::pixel_run(&dir, &sets_str)
            .args(["--task", "cartpole-swingup", "--agent", agent])
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "{agent}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        // The written config is the preset's, with the test's overrides.
        let written = TrainConfig::from_file(&dir.join("config.toml")).unwrap();
        let expected = TrainConfig::for_task("cartpole-swingup")
            .unwrap()
            .with_agent(agent)
            .unwrap()
            .with_overrides(&sets)
            .unwrap();
        assert_eq!(written, expected, "{agent}");
        // 25 random transitions (200 env steps at repeat 8), then an update at each of the
        // 26 agent steps from the 25th transition on.
        let train = std::fs::read_to_string(dir.join("train.csv")).unwrap();
        let header: Vec<&str> = train.lines().next().unwrap().split(',').collect();
        let last: Vec<&str> = train.lines().last().unwrap().split(',').collect();
        let column = |name: &str| last[header.iter().position(|h| *h == name).unwrap()];
        assert!(
            column("critic_loss").parse::<f32>().unwrap().is_finite(),
            "{agent}"
        );
        for (name, on) in ["transition_loss", "contrastive_loss", "reward_loss"]
            .iter()
            .zip(filled)
        {
            assert_eq!(!column(name).is_empty(), on, "{agent}: {name}");
        }
        assert_eq!(
            !column("intrinsic_reward").is_empty(),
            agent == "simoun" || agent == "late-fusion",
            "{agent}: only the dual paths have Simoun's curiosity"
        );
        // The diagnostics (issue 41): each column filled where its mechanism exists, in
        // some row (the structure map every 5 updates, the gradients every 10).
        let filled_somewhere = |name: &str| {
            let at = header.iter().position(|h| *h == name).unwrap();
            train.lines().skip(1).any(|l| {
                let cell = l.split(',').nth(at).unwrap();
                !cell.is_empty() && cell.parse::<f32>().unwrap().is_finite()
            })
        };
        let curious = agent == "simoun" || agent == "late-fusion";
        for (name, on) in [
            ("policy_entropy", true),
            ("intrinsic_std", curious),
            ("intrinsic_td_corr", curious),
            ("structure_entropy", agent == "simoun"),
            ("structure_peak", agent == "simoun"),
            ("grad_norm_q", true),
            ("grad_norm_tran", filled[0]),
            ("grad_norm_con", filled[1]),
            ("grad_norm_re", filled[2]),
        ] {
            assert_eq!(filled_somewhere(name), on, "{agent}: {name}");
        }
        let eval = std::fs::read_to_string(dir.join("eval.csv")).unwrap();
        assert!(
            eval.lines().any(|l| l.starts_with("400,")),
            "{agent}: {eval}"
        );
    }
    std::fs::remove_dir_all(&root).ok();
}

/// The flow-fed presets' environments give frames of five planes (RGB and the flow's
/// two), which the replay stores; the others give RGB.
#[test]
fn flow_presets_store_the_flow_beside_each_frame() {
    for (agent, planes) in [("simoun", 3), ("late-fusion", 5), ("early-fusion", 5)] {
        let config = TrainConfig::for_task("cartpole-swingup")
            .unwrap()
            .with_agent(agent)
            .unwrap()
            .with_overrides(&["render_quality=fast".to_string()])
            .unwrap();
        let env = simoun_train::trainer::make_env(&config).unwrap();
        let simoun_envs::ObservationKind::Pixels {
            channels, frames, ..
        } = env.spec().observation
        else {
            panic!("{agent}: pixels")
        };
        assert_eq!((channels, frames), (planes, 3), "{agent}");
    }
}
