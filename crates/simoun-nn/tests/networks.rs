//! Properties of the networks that would break if their math were wrong.

use burn::tensor::{Device, Distribution, Tensor};
use simoun_nn::{Actor, BetaMode, DualPathConfig, FusionKind, InteractionConfig, InteractionKind};

fn device() -> Device {
    let d = Device::flex();
    d.seed(0);
    d
}

fn to_vec<const D: usize>(t: Tensor<D>) -> Vec<f32> {
    t.into_data().try_to_vec::<f32>().unwrap()
}

fn max_abs_diff(a: &[f32], b: &[f32]) -> f32 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f32::max)
}

/// The standard normal CDF, from a Taylor series of erf in f64.
fn normal_cdf(x: f64) -> f64 {
    0.5 * (1.0 + erf(x / std::f64::consts::SQRT_2))
}

fn erf(x: f64) -> f64 {
    // Converges for all x; beyond |x| = 5, erf is 1 to 1e-11.
    if x.abs() > 5.0 {
        return x.signum();
    }
    let mut sum = x;
    let mut term = x;
    let x2 = x * x;
    for n in 1..200 {
        term *= -x2 / n as f64;
        sum += term / (2 * n + 1) as f64;
    }
    2.0 / std::f64::consts::PI.sqrt() * sum
}

#[test]
fn tanh_gaussian_log_prob_matches_a_numerical_density() {
    let device = device();
    let mean = [[0.3f32, -1.2], [1.5, 0.0]];
    let log_std = [[-0.5f32, 0.2], [-1.0, -2.0]];
    let eps = [[0.7f32, -0.4], [-1.3, 2.0]];
    let sample = Actor::squash(
        Tensor::from_floats(mean, &device),
        Tensor::from_floats(log_std, &device),
        Tensor::from_floats(eps, &device),
    );
    let actions = to_vec(sample.action);
    let log_probs = to_vec(sample.log_prob);
    for row in 0..2 {
        let mut numeric = 0.0f64;
        for j in 0..2 {
            let (mu, sigma) = (f64::from(mean[row][j]), f64::from(log_std[row][j]).exp());
            let a = f64::from(actions[row * 2 + j]);
            // P(a - h < tanh(U) < a + h) / 2h, U ~ N(mu, sigma^2).
            let h = 1e-5 * (1.0 - a * a).max(1e-3);
            let cdf = |x: f64| normal_cdf((x.atanh() - mu) / sigma);
            numeric += ((cdf(a + h) - cdf(a - h)) / (2.0 * h)).ln();
        }
        let ours = f64::from(log_probs[row]);
        assert!(
            (ours - numeric).abs() < 2e-3,
            "row {row}: ours {ours} numeric {numeric}"
        );
    }
}

#[test]
fn actor_log_std_stays_in_bounds_and_actions_in_the_box() {
    let device = device();
    let actor = simoun_nn::ActorConfig::new(8, 3)
        .with_d_hidden(32)
        .init(&device);
    let x = Tensor::<2>::random([64, 8], Distribution::Normal(0.0, 10.0), &device);
    let (_, log_std) = actor.distribution(x.clone());
    for v in to_vec(log_std) {
        assert!((-10.0..=2.0).contains(&v), "log_std {v}");
    }
    for v in to_vec(actor.sample(x).action) {
        assert!((-1.0..=1.0).contains(&v));
    }
}

fn frames(b: usize, k: usize, h: usize, w: usize, device: &Device) -> Tensor<5> {
    Tensor::random([b, k, 3, h, w], Distribution::Uniform(0.0, 1.0), device)
}

#[test]
fn structural_module_is_the_identity_at_init_and_beta_gets_a_gradient() {
    let device = device().autodiff();
    let module =
        InteractionConfig::new(InteractionKind::Structural, BetaMode::Learned).init(&device);
    let motion = Tensor::<4>::random([2, 32, 9, 9], Distribution::Normal(0.0, 1.0), &device);
    let maps: Vec<Tensor<4>> = (0..2)
        .map(|_| Tensor::random([2, 32, 9, 9], Distribution::Normal(0.0, 1.0), &device))
        .collect();
    let (m, a) = module.forward(motion.clone(), &maps);
    assert_eq!(
        max_abs_diff(&to_vec(m.clone()), &to_vec(motion)),
        0.0,
        "motion map unchanged at beta 0"
    );
    assert_eq!(
        max_abs_diff(&to_vec(a.clone()), &to_vec(maps[1].clone())),
        0.0,
        "appearance map unchanged"
    );
    let beta = module.beta().unwrap();
    assert_eq!(to_vec(beta.clone()), vec![0.0]);
    let grads = (m.sum() + a.sum()).backward();
    let g = beta.grad(&grads).expect("beta is a trained parameter");
    let g = g.into_data().try_to_vec::<f32>().unwrap()[0];
    assert!(g.abs() > 1e-6, "beta's gradient is {g}");
}

#[test]
fn fixed_beta_changes_the_maps_and_cross_attention_runs() {
    let device = device();
    let motion = Tensor::<4>::random([2, 32, 12, 12], Distribution::Normal(0.0, 1.0), &device);
    let maps: Vec<Tensor<4>> = (0..2)
        .map(|_| Tensor::random([2, 32, 12, 12], Distribution::Normal(0.0, 1.0), &device))
        .collect();
    for kind in [InteractionKind::Structural, InteractionKind::CrossAttention] {
        let module = InteractionConfig::new(kind, BetaMode::Fixed(0.5)).init(&device);
        let (m, a) = module.forward(motion.clone(), &maps);
        assert_eq!(m.dims(), [2, 32, 12, 12]);
        assert!(
            max_abs_diff(&to_vec(m), &to_vec(motion.clone())) > 1e-4,
            "{kind:?} changes motion"
        );
        assert!(
            max_abs_diff(&to_vec(a), &to_vec(maps[1].clone())) > 1e-4,
            "{kind:?} changes appearance"
        );
    }
}

#[test]
fn bilinear_fusion_is_f_m_w_f_a_plus_b() {
    let device = device();
    let fusion = simoun_nn::Fusion::new(FusionKind::Bilinear, 3, &device);
    let m = Tensor::<2>::from_floats([[1.0, 2.0, -1.0]], &device);
    let a = Tensor::<2>::from_floats([[0.5, -1.0, 3.0]], &device);
    let out = to_vec(fusion.forward(m, a));
    // Recompute with the module's own weights.
    let w = fusion_weight(&fusion);
    let (mv, av) = ([1.0f32, 2.0, -1.0], [0.5f32, -1.0, 3.0]);
    for k in 0..3 {
        let mut want = 0.0;
        for i in 0..3 {
            for j in 0..3 {
                want += mv[i] * w[(k * 3 + i) * 3 + j] * av[j];
            }
        }
        assert!((out[k] - want).abs() < 1e-5, "k={k}: {} vs {want}", out[k]);
    }
}

fn fusion_weight(fusion: &simoun_nn::Fusion) -> Vec<f32> {
    use burn::module::{Module, ModuleVisitor, Param};
    struct Grab(Vec<Vec<f32>>);
    impl ModuleVisitor for Grab {
        fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
            if D == 3 {
                self.0
                    .push(param.val().into_data().try_to_vec::<f32>().unwrap());
            }
        }
    }
    let mut grab = Grab(Vec::new());
    fusion.visit(&mut grab);
    grab.0.remove(0)
}

#[test]
fn encoder_shapes_for_every_stack_size_and_the_driving_input() {
    let device = device();
    for k in [2, 3, 4] {
        let config = DualPathConfig::new(k, 64, 64);
        let encoder = config.init(&device);
        let x = frames(2, k, 64, 64, &device);
        let out = encoder.forward(x.clone(), x);
        assert_eq!(out.state.dims(), [2, config.state_dim()]);
        assert_eq!(out.motion.dims(), [2, 50]);
        for v in to_vec(out.state) {
            assert!((-1.0..=1.0).contains(&v), "tanh output");
        }
    }
    let driving = DualPathConfig::new(3, 84, 252)
        .with_later_stride(2)
        .with_tanh(false)
        .with_fusion(FusionKind::Bilinear);
    let encoder = driving.init(&device);
    let x = frames(2, 3, 84, 252, &device);
    assert_eq!(encoder.forward(x.clone(), x).state.dims(), [2, 50]);
}

#[test]
fn augmentation_never_reaches_the_motion_path() {
    let device = device();
    let encoder = DualPathConfig::new(3, 48, 48).init(&device);
    let raw = frames(2, 3, 48, 48, &device);
    let augmented = frames(2, 3, 48, 48, &device);
    let a = encoder.forward(raw.clone(), raw.clone());
    let b = encoder.forward(raw, augmented);
    // beta = 0 at init: the motion feature depends on the raw residuals alone.
    assert_eq!(max_abs_diff(&to_vec(a.motion), &to_vec(b.motion)), 0.0);
    assert!(max_abs_diff(&to_vec(a.appearance), &to_vec(b.appearance)) > 1e-4);
}

#[test]
fn static_frames_give_zero_residuals() {
    let device = device();
    let encoder = DualPathConfig::new(3, 48, 48)
        .with_interaction(InteractionKind::None)
        .init(&device);
    let one = Tensor::<5>::random([1, 1, 3, 48, 48], Distribution::Uniform(0.0, 1.0), &device);
    let still = one.clone().repeat_dim(1, 3);
    let other = Tensor::<5>::random([1, 1, 3, 48, 48], Distribution::Uniform(0.0, 1.0), &device)
        .repeat_dim(1, 3);
    // Two different static scenes: identical motion features (all residuals are zero).
    let a = encoder.forward(still.clone(), still);
    let b = encoder.forward(other.clone(), other);
    assert!(max_abs_diff(&to_vec(a.motion), &to_vec(b.motion)) < 1e-6);
}

#[test]
fn appearance_alone_equals_the_full_encoders_appearance() {
    let device = device();
    let raw = frames(2, 3, 48, 48, &device);
    let augmented = frames(2, 3, 48, 48, &device);
    for kind in [
        InteractionKind::Structural,
        InteractionKind::CrossAttention,
        InteractionKind::None,
    ] {
        // beta != 0, so the motion path's gate reaches the appearance map.
        let encoder = DualPathConfig::new(3, 48, 48)
            .with_interaction(kind)
            .with_beta(BetaMode::Fixed(0.5))
            .init(&device);
        let full = encoder.forward(raw.clone(), augmented.clone()).appearance;
        let alone = encoder.appearance(raw.clone(), augmented.clone());
        assert_eq!(alone.dims(), [2, 50]);
        let diff = max_abs_diff(&to_vec(full), &to_vec(alone));
        assert!(diff < 1e-6, "{kind:?}: {diff}");
    }
    // Without the interaction the motion input would not matter; with it, it does.
    let encoder = DualPathConfig::new(3, 48, 48)
        .with_beta(BetaMode::Fixed(0.5))
        .init(&device);
    let moved = frames(2, 3, 48, 48, &device);
    let a = encoder.appearance(raw, augmented.clone());
    let b = encoder.appearance(moved, augmented);
    assert!(max_abs_diff(&to_vec(a), &to_vec(b)) > 1e-5);
}
