//! The SAC core learns, the Simoun update runs end to end, and targets move by momentum.

// burn marks ndarray deprecated; it stays one of our supported CPU backends.
#![allow(deprecated)]

mod common;

use burn::module::{Module, ModuleVisitor, Param};
use burn::tensor::{Device, Tensor};
use common::{params, rng_turn};
use rand::{Rng, SeedableRng, rngs::StdRng};
use simoun_nn::MlpConfig;
use simoun_sac::{Agent, AgentConfig, EncoderSettings, soft_update};

#[test]
fn soft_update_blends_parameters() {
    let _turn = rng_turn();
    for device in [Device::flex(), Device::flex().autodiff(), Device::ndarray()] {
        device.seed(1);
        // A 256 x 256 layer: the host blend splits it into several chunks.
        let net = || MlpConfig::new(3, 2).with_d_hidden(256).init(&device);
        let (online, target) = (net(), net());
        let (o, t) = (params(&online), params(&target));
        let tau = 0.05;
        let blended = soft_update(&online, target.clone(), tau);
        let b = params(&blended);
        for i in 0..o.len() {
            let want = tau * f64::from(o[i]) + (1.0 - tau) * f64::from(t[i]);
            assert!(
                (f64::from(b[i]) - want).abs() < 1e-6,
                "{device:?} element {i}"
            );
        }
        assert!(o.iter().zip(&t).any(|(x, y)| (x - y).abs() > 1e-3));
        let mut autodiff = true;
        struct Flags<'a>(&'a mut bool, bool);
        impl ModuleVisitor for Flags<'_> {
            fn visit_float<const D: usize>(&mut self, p: &Param<Tensor<D>>) {
                *self.0 &= p.val().is_autodiff() == self.1;
            }
        }
        blended.visit(&mut Flags(&mut autodiff, device.is_autodiff()));
        assert!(
            autodiff,
            "{device:?}: the target keeps its autodiff association"
        );
        assert_eq!(params(&soft_update(&online, target, 1.0)), o);
    }
}

#[test]
fn state_sac_finds_the_best_action_of_a_bandit() {
    let _turn = rng_turn();
    // One-step episodes: reward = 1 - |a - 0.5| * 2, terminal. The mean action must go to 0.5.
    let device = Device::flex().autodiff();
    let mut config = AgentConfig::state_sac();
    config.hidden_dim = 64;
    let mut agent = Agent::new(config, 2, 1, &device, 0).unwrap();
    let mut rng = StdRng::seed_from_u64(0);
    let b = 64;
    for step in 0..600 {
        let obs: Vec<f32> = (0..b * 2).map(|_| rng.random_range(-1.0..1.0)).collect();
        let action: Vec<f32> = (0..b).map(|_| rng.random_range(-1.0..1.0)).collect();
        let reward: Vec<f32> = action.iter().map(|a| 1.0 - (a - 0.5).abs() * 2.0).collect();
        let batch = agent.state_batch(&common::states(&obs, &obs, &action, &reward, &vec![0.0; b]));
        let stats = agent.update(&batch, step).expect("finite losses");
        assert!(stats.critic_loss.is_finite());
    }
    let a = agent.act(agent.obs_tensor_state(&[0.2, -0.3]), true)[0];
    assert!((a - 0.5).abs() < 0.15, "mean action {a}, best is 0.5");
}

#[test]
fn simoun_update_runs_and_trains_beta_alpha_and_every_loss() {
    let _turn = rng_turn();
    let device = Device::flex().autodiff();
    let mut config = AgentConfig::simoun_dmc(3, 32);
    config.hidden_dim = 32;
    config.aux_hidden_dim = 32;
    assert!(config.encoder == Some(EncoderSettings::dmc(3, 32)));
    let mut agent = Agent::new(config, 0, 2, &device, 0).unwrap();
    let mut rng = StdRng::seed_from_u64(0);
    let (b, k) = (4, 3);
    let shape = [b, k, 3, 32, 32];
    let n = b * k * 3 * 32 * 32;
    let mut all = Vec::new();
    for step in 0..4 {
        let obs: Vec<u8> = (0..n).map(|_| rng.random()).collect();
        let next: Vec<u8> = (0..n).map(|_| rng.random()).collect();
        let action: Vec<f32> = (0..b * 2).map(|_| rng.random_range(-1.0..1.0)).collect();
        let batch = agent.pixel_batch(
            &common::pixels(&obs, &next, &action, &[1.0; 4], &[1.0; 4], shape),
            [shape[3], shape[4]],
        );
        let (stats, logged) =
            common::update_logged(&mut agent, &batch, step).expect("finite losses");
        assert!(stats.critic_loss.is_finite());
        assert!(
            stats.transition_loss.is_some()
                && stats.contrastive_loss.is_some()
                && stats.reward_loss.is_some()
        );
        assert!(logged.intrinsic_reward.is_some());
        assert_eq!(
            stats.actor_loss.is_some(),
            step % 2 == 0,
            "actor every second update"
        );
        all.push(logged);
    }
    assert!(
        all[3].beta.unwrap().abs() > 0.0,
        "beta moved from its initial 0"
    );
    assert_ne!(
        all[0].alpha, all[2].alpha,
        "alpha is learned (updated at steps 0 and 2)"
    );
    assert_eq!(
        all[2].alpha, all[3].alpha,
        "alpha is not updated on odd steps"
    );
    let obs = agent.obs_tensor_pixels(&vec![128u8; k * 3 * 32 * 32], [1, k, 3, 32, 32]);
    let a = agent.act(obs, true);
    assert_eq!(a.len(), 2);
    assert!(a.iter().all(|v| (-1.0..=1.0).contains(v)));
}

#[test]
fn bad_configs_name_the_field() {
    let _turn = rng_turn();
    let device = Device::flex().autodiff();
    let mut config = AgentConfig::state_sac();
    config.actor_update_every = 0;
    let err = Agent::new(config, 2, 1, &device, 0)
        .err()
        .unwrap()
        .to_string();
    assert!(err.contains("actor_update_every"), "{err}");
    let mut config = AgentConfig::simoun_dmc(1, 84);
    config.discount = 0.99;
    let err = Agent::new(config, 0, 1, &device, 0)
        .err()
        .unwrap()
        .to_string();
    assert!(err.contains("encoder.frames"), "{err}");
}

#[test]
fn every_curiosity_kind_adds_a_bonus_and_none_adds_nothing() {
    let _turn = rng_turn();
    use simoun_losses::CuriosityKind;
    let device = Device::flex().autodiff();
    let mut rng = StdRng::seed_from_u64(3);
    let shape = [2, 3, 3, 32, 32];
    let n = 2 * 3 * 3 * 32 * 32;
    for kind in [
        CuriosityKind::Simoun,
        CuriosityKind::Icm,
        CuriosityKind::Ficm,
        CuriosityKind::None,
    ] {
        let mut config = AgentConfig::simoun_dmc(3, 32);
        config.hidden_dim = 16;
        config.aux_hidden_dim = 16;
        config.curiosity = kind;
        let mut agent = Agent::new(config, 0, 1, &device, 0).unwrap();
        let obs: Vec<u8> = (0..n).map(|_| rng.random()).collect();
        let next: Vec<u8> = (0..n).map(|_| rng.random()).collect();
        let batch = agent.pixel_batch(
            &common::pixels(&obs, &next, &[0.1, -0.2], &[1.0; 2], &[1.0; 2], shape),
            [shape[3], shape[4]],
        );
        agent.update(&batch, 0).expect("finite losses");
        assert_eq!(
            agent.take_logged_means().intrinsic_reward.is_some(),
            kind != CuriosityKind::None,
            "{kind:?}"
        );
    }
}

/// A pixel batch built directly: clean frames `obs`/`next`, and L_con's two views.
fn batch_with_views(
    device: &Device,
    shape: [usize; 5],
    [obs, next, query, key]: [&[f32]; 4],
    action: &[f32],
) -> simoun_sac::BatchTensors {
    use burn::tensor::TensorData;
    let t = |v: &[f32]| Tensor::<5>::from_data(TensorData::new(v.to_vec(), shape), device);
    let b = shape[0];
    let col = |v: f32| Tensor::<2>::from_data(TensorData::new(vec![v; b], [b, 1]), device);
    simoun_sac::BatchTensors {
        obs: t(obs),
        next_obs: t(next),
        extra_obs: vec![],
        extra_next_obs: vec![],
        strong_obs: None,
        obs_query: t(query),
        obs_key: t(key),
        action: Tensor::from_data(
            TensorData::new(action.to_vec(), [b, action.len() / b]),
            device,
        ),
        reward: col(0.5),
        reward_abs_max: 0.5,
        not_done: col(1.0),
    }
}

fn unit_values(rng: &mut StdRng, n: usize) -> Vec<f32> {
    (0..n).map(|_| rng.random_range(0.0..1.0)).collect()
}

#[test]
fn augmented_views_reach_only_l_con_at_a_nonzero_beta() {
    let _turn = rng_turn();
    let device = Device::flex().autodiff();
    let mut rng = StdRng::seed_from_u64(5);
    let shape = [3, 3, 3, 32, 32];
    let n = shape.iter().product();
    let (obs, next) = (unit_values(&mut rng, n), unit_values(&mut rng, n));
    let views: Vec<Vec<f32>> = (0..4).map(|_| unit_values(&mut rng, n)).collect();
    let action: Vec<f32> = (0..6).map(|_| rng.random_range(-1.0..1.0)).collect();
    let run = |query: &[f32], key: &[f32], pairing, actor_state| {
        let mut config = AgentConfig::simoun_dmc(3, 32);
        config.hidden_dim = 32;
        config.aux_hidden_dim = 32;
        config.contrastive_pairing = pairing;
        config.actor_state = actor_state;
        if let Some(e) = &mut config.encoder {
            e.beta = simoun_nn::BetaMode::Fixed(0.5);
        }
        let mut agent = Agent::new(config, 0, 2, &device, 0).unwrap();
        let batch = batch_with_views(&device, shape, [&obs, &next, query, key], &action);
        common::update_logged(&mut agent, &batch, 0).expect("finite losses")
    };
    use simoun_losses::ContrastivePairing::{AugmentedViews, CleanAnchor};
    use simoun_sac::ActorState::{BeforeCriticStep, ReEncoded};
    for pairing in [CleanAnchor, AugmentedViews] {
        let (a, a_logged) = run(&views[0], &views[1], pairing, BeforeCriticStep);
        let (b, b_logged) = run(&views[2], &views[3], pairing, BeforeCriticStep);
        // L_Q reads the critic's state, L_tran the motion feature, L_re the state, the
        // curiosity the clean next stack, the actor (here) the state before the critic's
        // step: none of them sees the views.
        assert_eq!(a.critic_loss, b.critic_loss);
        assert_eq!(a.transition_loss, b.transition_loss);
        assert_eq!(a.reward_loss, b.reward_loss);
        assert_eq!(a_logged.intrinsic_reward, b_logged.intrinsic_reward);
        assert_eq!(a.actor_loss, b.actor_loss);
        assert_ne!(
            a.contrastive_loss, b.contrastive_loss,
            "{pairing:?}: L_con reads the views"
        );
    }
    // Re-encoded after the critic's step, the actor's state comes from the encoder that
    // L_con (and so the views) moved.
    let (a, _) = run(&views[0], &views[1], CleanAnchor, ReEncoded);
    let (b, _) = run(&views[2], &views[3], CleanAnchor, ReEncoded);
    assert_eq!(a.critic_loss, b.critic_loss);
    assert_ne!(
        a.actor_loss, b.actor_loss,
        "the actor reads the updated encoder"
    );
}

/// Eq. 3's anchor is the clean frame's feature: under the default pairing the query view
/// plays no part (only the key view, the positive, does); under CURL's pairing it is the
/// anchor.
#[test]
fn the_default_contrastive_anchor_is_the_clean_frame() {
    let _turn = rng_turn();
    let device = Device::flex().autodiff();
    let mut rng = StdRng::seed_from_u64(9);
    let shape = [3, 3, 3, 32, 32];
    let n = shape.iter().product();
    let (obs, next) = (unit_values(&mut rng, n), unit_values(&mut rng, n));
    let views: Vec<Vec<f32>> = (0..3).map(|_| unit_values(&mut rng, n)).collect();
    let action: Vec<f32> = (0..6).map(|_| rng.random_range(-1.0..1.0)).collect();
    let l_con = |query: &[f32], key: &[f32], pairing| {
        let mut config = AgentConfig::simoun_dmc(3, 32);
        assert_eq!(
            config.contrastive_pairing,
            simoun_losses::ContrastivePairing::CleanAnchor,
            "Eq. 3's pairing is the default"
        );
        config.hidden_dim = 32;
        config.aux_hidden_dim = 32;
        config.contrastive_pairing = pairing;
        let mut agent = Agent::new(config, 0, 2, &device, 0).unwrap();
        let batch = batch_with_views(&device, shape, [&obs, &next, query, key], &action);
        agent
            .update(&batch, 0)
            .expect("finite losses")
            .contrastive_loss
            .unwrap()
    };
    use simoun_losses::ContrastivePairing::{AugmentedViews, CleanAnchor};
    let (q1, q2, key) = (&views[0], &views[1], &views[2]);
    assert_eq!(l_con(q1, key, CleanAnchor), l_con(q2, key, CleanAnchor));
    assert_ne!(
        l_con(q1, key, AugmentedViews),
        l_con(q2, key, AugmentedViews)
    );
}

/// Sec. 3.3: the running maxima start from an initial value, so curiosity gives a bonus
/// from the first update, before any extrinsic reward (a sparse task's early
/// exploration).
#[test]
fn curiosity_is_on_from_the_first_update_before_any_reward() {
    let _turn = rng_turn();
    let device = Device::flex().autodiff();
    let mut rng = StdRng::seed_from_u64(4);
    let shape = [4, 3, 3, 32, 32];
    let n: usize = shape.iter().product();
    let mut config = AgentConfig::simoun_dmc(3, 32);
    config.hidden_dim = 16;
    config.aux_hidden_dim = 16;
    let mut agent = Agent::new(config.clone(), 0, 1, &device, 0).unwrap();
    let obs: Vec<u8> = (0..n).map(|_| rng.random()).collect();
    let next: Vec<u8> = (0..n).map(|_| rng.random()).collect();
    let host = common::pixels(
        &obs,
        &next,
        &[0.1, -0.2, 0.3, 0.0],
        &[0.0; 4],
        &[1.0; 4],
        shape,
    );
    let batch = agent.pixel_batch(&host, [32, 32]);
    let (_, logged) = common::update_logged(&mut agent, &batch, 0).unwrap();
    let bonus = logged.intrinsic_reward.unwrap();
    assert!(bonus > 0.0, "rewards all 0 and no bonus: {bonus}");
    // At most C r^e_max: the raw values are scaled by their own running maximum.
    assert!(bonus <= (config.curiosity_c * config.curiosity_extrinsic_max_init) as f32);
    // Starting r^e_max at 0 (the old behaviour) gives none until a reward is seen.
    config.curiosity_extrinsic_max_init = 0.0;
    let mut agent = Agent::new(config, 0, 1, &device, 0).unwrap();
    let batch = agent.pixel_batch(&host, [32, 32]);
    let (_, logged) = common::update_logged(&mut agent, &batch, 0).unwrap();
    assert_eq!(logged.intrinsic_reward, Some(0.0));
}

#[test]
fn l_pi_leaves_the_encoder_alone_and_each_auxiliary_loss_moves_it() {
    let _turn = rng_turn();
    let device = Device::flex().autodiff();
    let mut rng = StdRng::seed_from_u64(6);
    let shape = [4, 3, 3, 32, 32];
    let n = shape.iter().product();
    let batches: Vec<[Vec<f32>; 4]> = (0..2)
        .map(|_| std::array::from_fn(|_| unit_values(&mut rng, n)))
        .collect();
    let action: Vec<f32> = (0..8).map(|_| rng.random_range(-1.0..1.0)).collect();
    // The encoder's parameters after two updates with the given losses and actor period.
    let encoder_after = |[tran, con, re]: [bool; 3], actor_every: u64| {
        let mut config = AgentConfig::simoun_dmc(3, 32);
        config.hidden_dim = 32;
        config.aux_hidden_dim = 32;
        config.curiosity = simoun_losses::CuriosityKind::None;
        config.losses = simoun_sac::LossSwitches {
            transition: tran,
            contrastive: con,
            reward: re,
        };
        config.actor_update_every = actor_every;
        let mut agent = Agent::new(config, 0, 2, &device, 0).unwrap();
        for (step, [o, x, q, k]) in batches.iter().enumerate() {
            let batch = batch_with_views(&device, shape, [o, x, q, k], &action);
            agent.update(&batch, step as u64).expect("finite losses");
        }
        params(agent.encoder().expect("a pixel encoder"))
    };
    let q_only = encoder_after([false; 3], 2);
    // The actor also steps at the second update with a period of 1: the encoder is the same.
    let other = encoder_after([false; 3], 1);
    let d = q_only
        .iter()
        .zip(&other)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0f32, f32::max);
    assert!(d == 0.0, "L_pi changed the encoder: {d}");
    for (losses, name) in [
        ([true, false, false], "L_tran"),
        ([false, true, false], "L_con"),
        ([false, false, true], "L_re"),
    ] {
        let with = encoder_after(losses, 2);
        let moved = with.iter().zip(&q_only).filter(|(a, b)| a != b).count();
        assert!(moved > 0, "{name} does not reach the encoder");
    }
}

/// `interaction_attention = "composed"` (burn's composition of the structure attention)
/// and `"one-map"` (burn's ops with our backward) each give one agent the same auxiliary
/// losses as the default (the host op here) on the same weights and batch (with a nonzero
/// beta, so the masks reach the features): the switch changes how the attention is
/// computed, not what.
#[test]
fn the_composed_and_one_map_attentions_give_the_host_ops_losses() {
    let _turn = rng_turn();
    let device = Device::flex().autodiff();
    let mut config = AgentConfig::simoun_dmc(3, 32);
    config.hidden_dim = 32;
    config.aux_hidden_dim = 32;
    if let Some(e) = &mut config.encoder {
        // A nonzero beta, so that the masks reach the features.
        e.beta = simoun_nn::BetaMode::Fixed(0.5);
    }
    let mut auto = Agent::new(config.clone(), 0, 2, &device, 0).unwrap();
    let snapshot = auto.snapshot().unwrap();
    let mut rng = StdRng::seed_from_u64(4);
    let (b, k) = (4, 3);
    let shape = [b, k, 3, 32, 32];
    let n = b * k * 3 * 32 * 32;
    let obs: Vec<u8> = (0..n).map(|_| rng.random()).collect();
    let next: Vec<u8> = (0..n).map(|_| rng.random()).collect();
    let action: Vec<f32> = (0..b * 2).map(|_| rng.random_range(-1.0..1.0)).collect();
    let replay = common::pixels(&obs, &next, &action, &[1.0; 4], &[1.0; 4], shape);
    let losses = |agent: &mut Agent| {
        let batch = agent.pixel_batch(&replay, [32, 32]);
        let stats = agent.update(&batch, 0).expect("finite losses");
        [
            stats.transition_loss,
            stats.contrastive_loss,
            stats.reward_loss,
        ]
        .map(Option::unwrap)
    };
    let a = losses(&mut auto);
    for path in [
        simoun_nn::AttentionPath::Composed,
        simoun_nn::AttentionPath::OneMap,
    ] {
        let mut other_config = config.clone();
        if let Some(e) = &mut other_config.encoder {
            e.interaction_attention = path;
        }
        let mut other = Agent::new(other_config, 0, 2, &device, 0).unwrap();
        other.restore(&snapshot).unwrap();
        let c = losses(&mut other);
        for (what, (x, y)) in ["L_tran", "L_con", "L_re"].iter().zip(a.iter().zip(&c)) {
            assert!(
                (x - y).abs() <= 1e-4 * x.abs().max(1.0),
                "{what}: host op {x} vs {path:?} {y}"
            );
        }
    }
}
