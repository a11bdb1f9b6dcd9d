//! The baselines' defining mechanisms against direct computations: DrQ's averaged target
//! and views, SVEA's mixed batch, CURL's crops.

use super::Agent;
use super::heads::{CriticHead, PolicyHead};
use super::latents::NextStates;
use crate::config::{AgentConfig, RlAugmentation, SveaWeights};
use burn::module::Module;
use burn::tensor::{Device, Distribution, Tensor};
use simoun_losses::{Augmentation, CuriosityKind, mse};
use simoun_nn::{EncoderArchitecture, InteractionKind};
use simoun_replay::Batch;

static DEVICE_RNG: std::sync::Mutex<()> = std::sync::Mutex::new(());

/// Holds burn's process-wide device RNG: these tests reseed it and replay its draws.
pub(super) fn rng_turn() -> std::sync::MutexGuard<'static, ()> {
    DEVICE_RNG.lock().unwrap_or_else(|e| e.into_inner())
}

/// A small stacked-frames agent with the RL frames augmented as `rl`.
fn baseline(rl: RlAugmentation, views: usize, size: usize) -> AgentConfig {
    let mut c = AgentConfig::simoun_dmc(3, size);
    c.hidden_dim = 16;
    c.aux_hidden_dim = 16;
    c.losses.transition = false;
    c.losses.contrastive = false;
    c.losses.reward = false;
    c.augmentation = Augmentation::None;
    c.curiosity = CuriosityKind::None;
    c.rl_augmentation = rl;
    c.target_augmentations = views;
    c.q_augmentations = views;
    let e = c.encoder.as_mut().unwrap();
    e.architecture = EncoderArchitecture::Stacked;
    e.interaction = InteractionKind::None;
    c
}

/// A batch of `b` stacks of three `side` x `side` frames, its bytes a hash of `seed`.
pub(super) fn random_batch(b: usize, side: usize, seed: u64) -> Batch<u8> {
    let n = b * 3 * 3 * side * side;
    let byte = |i: usize| ((i as u64 * 2654435761 + seed * 97) % 251) as u8;
    Batch {
        size: b,
        stack: 3,
        frame_len: 3 * side * side,
        obs: (0..n).map(byte).collect(),
        action: (0..b * 2).map(|i| (i as f32 * 0.37).sin()).collect(),
        reward: (0..b).map(|i| i as f32 * 0.1).collect(),
        next_obs: (0..n).map(|i| byte(i + 7)).collect(),
        not_done: (0..b).map(|i| if i == 1 { 0.0 } else { 1.0 }).collect(),
    }
}

fn max_abs_diff<const D: usize>(a: Tensor<D>, b: Tensor<D>) -> f32 {
    (a - b).abs().max().into_scalar::<f32>()
}

/// DrQ's target is the mean over K views of `r + gamma (1 - d) (min Q-bar(s', a') -
/// alpha log pi(a' | s'))`, each `a'` drawn from the policy on that view: the agent's
/// target equals that formula written out with the same draws.
#[test]
fn drq_target_is_the_mean_over_views_of_the_soft_bellman_target() {
    let _turn = rng_turn();
    let device = Device::flex().autodiff();
    let agent = Agent::new(baseline(RlAugmentation::Shift, 2, 24), 0, 2, &device, 3).unwrap();
    let state = |seed: u64| {
        device.seed(seed);
        Tensor::<2>::random([4, 50], Distribution::Uniform(-1.0, 1.0), &device)
    };
    let views = [
        NextStates {
            target: state(1),
            online: state(2),
        },
        NextStates {
            target: state(3),
            online: state(4),
        },
    ];
    let reward = state(5).narrow(1, 0, 1);
    let not_done = Tensor::<2>::from_floats([[1.0], [0.0], [1.0], [1.0]], &device);
    device.seed(9);
    let target = agent.critic_target(&views, &reward, &not_done);
    device.seed(9);
    let alpha = agent.temperature.alpha().into_scalar::<f32>() as f64;
    let direct = views
        .iter()
        .map(|v| {
            let (PolicyHead::Gaussian(actor), CriticHead::Continuous(target_critic)) =
                (&agent.actor, &agent.target_critic)
            else {
                panic!("a continuous agent");
            };
            let pi = actor.clone().no_grad().sample(v.online.clone());
            let (q1, q2) = target_critic.forward(v.target.clone(), pi.action);
            let v_next = q1.min_pair(q2) - pi.log_prob.mul_scalar(alpha);
            reward.clone() + not_done.clone() * v_next.mul_scalar(0.99)
        })
        .reduce(|a, b| a + b)
        .unwrap()
        .div_scalar(2.0);
    assert!(max_abs_diff(target.clone(), direct.clone()) < 1e-5);
    // And it is not one view's target alone.
    device.seed(9);
    let first = agent.critic_target(&views[..1], &reward, &not_done);
    assert!(max_abs_diff(first, direct) > 1e-4);
}

/// DrQ's batch: M views of the observations and K of the next ones, each a shift of the
/// stored frames (pixels move, the values are the frames'), different from each other.
#[test]
fn drq_batch_has_m_and_k_shifted_views() {
    let _turn = rng_turn();
    let device = Device::flex().autodiff();
    let mut agent = Agent::new(baseline(RlAugmentation::Shift, 2, 24), 0, 2, &device, 3).unwrap();
    let batch = random_batch(4, 24, 1);
    let t = agent.pixel_batch(&batch, [24, 24]);
    assert_eq!((t.extra_obs.len(), t.extra_next_obs.len()), (1, 1));
    assert!(t.strong_obs.is_none());
    let clean = agent.obs_tensor_pixels(&batch.obs, [4, 3, 3, 24, 24]);
    let views = [t.obs.clone(), t.extra_obs[0].clone()];
    for v in &views {
        assert_eq!(v.dims(), [4, 3, 3, 24, 24]);
        assert!(max_abs_diff(v.clone(), clean.clone()) > 0.0, "shifted");
    }
    assert!(
        max_abs_diff(views[0].clone(), views[1].clone()) > 0.0,
        "two draws"
    );
}

/// SVEA's loss on the mixed batch (one encoder and critic pass over the shifted frames
/// and their strong copy) equals alpha L_Q(shifted) + beta L_Q(strong), each computed
/// on its own.
#[test]
fn svea_mixed_batch_loss_is_the_weighted_sum_of_both_views() {
    let _turn = rng_turn();
    let device = Device::flex().autodiff();
    let mut config = baseline(RlAugmentation::Shift, 1, 24);
    config.svea = Some(SveaWeights {
        alpha: 0.3,
        beta: 0.7,
    });
    let mut agent = Agent::new(config, 0, 2, &device, 5).unwrap();
    let batch = agent.pixel_batch(&random_batch(4, 24, 2), [24, 24]);
    let strong = batch.strong_obs.clone().expect("SVEA's strong view");
    assert!(max_abs_diff(strong.clone(), batch.obs.clone()) > 1e-3);
    let latents = agent.latents(&batch);
    assert_eq!(latents.q_states.len(), 1, "the strong copy's state");
    let target = Tensor::<2>::from_floats([[0.5], [-0.2], [1.0], [0.1]], &device);
    let mixed = agent.q_loss(
        &[latents.online.state.clone(), latents.q_states[0].clone()],
        &batch.action,
        target.clone(),
    );
    let direct_view = |obs: Tensor<5>| {
        let state = agent.encoders.as_ref().unwrap().online.forward(obs).state;
        let (q1, q2) = agent.critic.taken(state, batch.action.clone());
        mse(q1, target.clone()) + mse(q2, target.clone())
    };
    let direct =
        direct_view(batch.obs.clone()).mul_scalar(0.3) + direct_view(strong).mul_scalar(0.7);
    let (m, d) = (mixed.loss.into_scalar::<f32>(), direct.into_scalar::<f32>());
    assert!((m - d).abs() < 1e-4 * d.abs().max(1.0), "{m} vs {d}");
}

/// CURL: training frames are random crops of the larger stored frames (each one window of
/// its stack), acting sees the center crop.
#[test]
fn curl_crops_for_training_and_centers_for_acting() {
    let _turn = rng_turn();
    let device = Device::flex().autodiff();
    let mut config = baseline(RlAugmentation::Crop, 1, 20);
    config.augmentation = Augmentation::Crop;
    config.losses.contrastive = true;
    // CURL's pairing: a query crop and a key crop (the preset's).
    config.contrastive_pairing = simoun_losses::ContrastivePairing::AugmentedViews;
    let mut agent = Agent::new(config, 0, 2, &device, 5).unwrap();
    let batch = random_batch(6, 24, 3);
    let t = agent.pixel_batch(&batch, [24, 24]);
    let stored = agent
        .obs_tensor_pixels(&batch.obs, [6, 3, 3, 24, 24])
        .dims();
    assert_eq!(stored, [6, 3, 3, 20, 20], "acting input is center-cropped");
    let full = Tensor::<5>::from_data(
        burn::tensor::TensorData::new(
            batch
                .obs
                .iter()
                .map(|&x| f32::from(x) / 255.0)
                .collect::<Vec<_>>(),
            [6, 3, 3, 24, 24],
        ),
        &device,
    );
    let window = |top: usize, left: usize| full.clone().narrow(3, top, 20).narrow(4, left, 20);
    assert!(
        max_abs_diff(
            agent.obs_tensor_pixels(&batch.obs, [6, 3, 3, 24, 24]),
            window(2, 2)
        ) < 1e-7
    );
    for view in [t.obs.clone(), t.obs_query.clone(), t.obs_key.clone()] {
        assert_eq!(view.dims(), [6, 3, 3, 20, 20]);
        for s in 0..6 {
            let sample = view.clone().narrow(0, s, 1);
            let found = (0..=4)
                .flat_map(|y| (0..=4).map(move |x| (y, x)))
                .filter(|&(y, x)| max_abs_diff(sample.clone(), window(y, x).narrow(0, s, 1)) == 0.0)
                .count();
            assert_eq!(found, 1, "sample {s} is one window of its stored stack");
        }
    }
    assert!(
        max_abs_diff(t.obs_query, t.obs_key) > 0.0,
        "query and key crops differ"
    );
}

/// The parameters of a module, flattened in visiting order.
fn flat_params<M: Module>(m: &M) -> Vec<f32> {
    struct Collect(Vec<f32>);
    impl burn::module::ModuleVisitor for Collect {
        fn visit_float<const D: usize>(&mut self, p: &burn::module::Param<Tensor<D>>) {
            self.0.extend(super::device_reads::read_floats(p.val()));
        }
    }
    let mut c = Collect(Vec::new());
    m.visit(&mut c);
    c.0
}

/// DrQ's actor (`actor_head = "own"`): a head of its own on the critic encoder's conv map,
/// which the actor's loss trains and the critic's step leaves alone, while the actor's
/// loss leaves the critic's encoder alone; the actor acts on that head, not on the
/// critic's state; and a snapshot carries the head and its optimizer.
#[test]
fn drq_actor_reads_a_head_of_its_own_on_the_critics_conv_map() {
    let _turn = rng_turn();
    let device = Device::flex().autodiff();
    let mut config = baseline(RlAugmentation::Shift, 2, 24);
    config.actor_head = crate::config::ActorHead::Own;
    config.actor_update_every = 2;
    let mut agent = Agent::new(config.clone(), 0, 2, &device, 3).unwrap();
    let batch = random_batch(4, 24, 4);
    let obs = agent.obs_tensor_pixels(&batch.obs, [4, 3, 3, 24, 24]);
    let own = |a: &Agent| flat_params(a.actor_features.as_ref().expect("an own head"));
    let encoder = |a: &Agent| flat_params(a.encoder().expect("a pixel encoder"));
    // Its input is the own head on the conv map, not the critic's state.
    let critic_state = agent
        .encode(obs.clone(), super::latents::Encoder::OnlineUntracked)
        .state;
    let actor_state = agent.actor_input(obs.clone());
    assert!(max_abs_diff(critic_state, actor_state.clone()) > 1e-3);
    let e = agent.encoder().unwrap();
    let head = agent.actor_features.as_ref().unwrap();
    let direct = head.forward(e.head_input(obs.clone()).unwrap());
    assert!(max_abs_diff(actor_state, direct.clone()) < 1e-6);
    // The actor's loss samples at the own head and scores at the critic's state (DrQ's
    // `self.critic(obs, action, detach_encoder=True)`), not at the actor's features.
    let states = agent.policy_states(obs.clone());
    let critic_state = agent
        .encode(obs.clone(), super::latents::Encoder::OnlineUntracked)
        .state;
    assert!(max_abs_diff(states.critic.clone(), critic_state.clone()) < 1e-6);
    assert!(max_abs_diff(states.actor.clone(), direct.clone()) < 1e-6);
    let alpha = agent.temperature.alpha().detach().reshape([1, 1]);
    device.seed(21);
    let loss = agent.policy_objective(states, alpha.clone()).loss;
    device.seed(21);
    let (PolicyHead::Gaussian(actor), CriticHead::Continuous(critic)) =
        (&agent.actor, &agent.critic)
    else {
        panic!("a continuous agent");
    };
    let pi = actor.sample(direct.clone());
    let (q1, q2) = critic.forward(critic_state, pi.action);
    let want = (pi.log_prob * alpha - q1.min_pair(q2)).mean();
    assert!(
        max_abs_diff(loss, want) < 1e-5,
        "L_pi scores at the critic's state"
    );
    // Update 0 steps the critic side and the actor; update 1 the critic side alone.
    let (own_0, encoder_0) = (own(&agent), encoder(&agent));
    let t = agent.pixel_batch(&batch, [24, 24]);
    agent.update(&t, 0).expect("finite losses");
    let own_1 = own(&agent);
    assert!(own_1 != own_0, "the actor's loss trains its head");
    let t = agent.pixel_batch(&batch, [24, 24]);
    agent.update(&t, 1).unwrap();
    assert_eq!(
        own(&agent),
        own_1,
        "the critic's step leaves the actor's head alone"
    );
    assert!(encoder(&agent) != encoder_0);
    // The actor's step leaves the critic's encoder as the critic side alone leaves it.
    let mut critic_only = config.clone();
    critic_only.actor_update_every = 1000;
    let mut twin = Agent::new(config.clone(), 0, 2, &device, 3).unwrap();
    let mut lone = Agent::new(critic_only, 0, 2, &device, 3).unwrap();
    for a in [&mut twin, &mut lone] {
        device.seed(7);
        let t = a.pixel_batch(&batch, [24, 24]);
        a.update(&t, 0).unwrap();
    }
    assert_eq!(
        encoder(&twin),
        encoder(&lone),
        "L_pi reached the critic's encoder"
    );
    // A snapshot restores the head and its Adam moments: both agents then update alike.
    let snapshot = agent.snapshot().unwrap();
    assert!(snapshot.modules.iter().any(|(n, _)| n == "actor_features"));
    let mut restored = Agent::new(config, 0, 2, &device, 11).unwrap();
    restored.restore(&snapshot).unwrap();
    assert_eq!(restored.weights_fingerprint(), agent.weights_fingerprint());
    for a in [&mut agent, &mut restored] {
        device.seed(5);
        let t = a.pixel_batch(&batch, [24, 24]);
        a.update(&t, 2).unwrap();
    }
    assert_eq!(own(&restored), own(&agent));
}

/// `actor_head = "own"` needs a single-path encoder: Simoun's dual path is refused, naming
/// the key.
#[test]
fn an_own_actor_head_on_the_dual_path_is_refused() {
    let mut config = AgentConfig::simoun_dmc(3, 24);
    config.actor_head = crate::config::ActorHead::Own;
    let err = config.validate().unwrap_err();
    assert_eq!(err.field, "actor_head");
}

/// Every parameter of the online encoder is trained by the critic side's losses: the
/// heads' LayerNorm gains and biases had none (burn's lazy parameters shared their
/// pending state with the momentum copy that `clone().no_grad()` made, issue 41), for
/// the stacked-frames encoder and Simoun's dual path alike.
#[test]
fn every_online_encoder_parameter_gets_a_gradient() {
    let _turn = rng_turn();
    let device = Device::flex().autodiff();
    let mut simoun = AgentConfig::simoun_dmc(3, 24);
    simoun.hidden_dim = 16;
    simoun.aux_hidden_dim = 16;
    for config in [baseline(RlAugmentation::Shift, 2, 24), simoun] {
        let mut agent = Agent::new(config, 0, 2, &device, 3).unwrap();
        let t = agent.pixel_batch(&random_batch(4, 24, 4), [24, 24]);
        let l = agent.latents(&t);
        let r = agent.rewards(&t, &l, 0);
        let mut grads = agent.critic_side_losses(&t, &l, r).total().backward();
        let e = agent.encoders.as_ref().unwrap();
        let g = burn::optim::GradientsParams::from_module(&mut grads, &e.online);
        struct Missing<'a>(&'a burn::optim::GradientsParams, Vec<Vec<usize>>, usize);
        impl burn::module::ModuleVisitor for Missing<'_> {
            fn visit_float<const D: usize>(&mut self, p: &burn::module::Param<Tensor<D>>) {
                self.2 += 1;
                if self.0.get::<D>(p.id).is_none() {
                    self.1.push(p.val().dims().to_vec());
                }
            }
        }
        let mut missing = Missing(&g, Vec::new(), 0);
        e.online.visit(&mut missing);
        assert!(missing.2 > 10);
        assert!(missing.1.is_empty(), "no gradient for {:?}", missing.1);
    }
}
