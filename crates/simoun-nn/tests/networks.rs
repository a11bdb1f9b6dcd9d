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
    for kind in [
        InteractionKind::Structural,
        InteractionKind::GatedR1,
        InteractionKind::CrossAttention,
    ] {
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
        let out = encoder.forward(x);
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
    assert_eq!(encoder.forward(x).state.dims(), [2, 50]);
}

#[test]
fn an_augmented_view_reaches_only_the_appearance_feature() {
    let device = device();
    let raw = frames(2, 3, 48, 48, &device);
    let view = frames(2, 3, 48, 48, &device);
    // beta != 0: the module's masks reach both paths.
    let encoder = DualPathConfig::new(3, 48, 48)
        .with_beta(BetaMode::Fixed(0.5))
        .init(&device);
    // The paper's X^a is made of appearance maps alone: the view's feature does not
    // depend on the clean frames at all, and differs from the clean frames' feature.
    let a = encoder.appearance(raw.clone(), view.clone());
    let b = encoder.appearance(frames(2, 3, 48, 48, &device), view.clone());
    assert_eq!(max_abs_diff(&to_vec(a.clone()), &to_vec(b)), 0.0);
    let clean = encoder.forward(raw.clone());
    assert!(max_abs_diff(&to_vec(a), &to_vec(clean.appearance)) > 1e-4);
    // The gated module reads the motion map: from the clean frames, never the view.
    let gated = DualPathConfig::new(3, 48, 48)
        .with_interaction(InteractionKind::GatedR1)
        .with_beta(BetaMode::Fixed(0.5))
        .init(&device);
    let a = gated.appearance(raw.clone(), view.clone());
    let b = gated.appearance(frames(2, 3, 48, 48, &device), view);
    assert!(max_abs_diff(&to_vec(a), &to_vec(b)) > 1e-5);
}

/// A dual path on flow (late fusion): the motion feature reads the flow planes only, the
/// appearance feature the RGB planes only.
#[test]
fn a_flow_motion_path_reads_the_flow_and_the_appearance_path_the_colours() {
    let device = device();
    let encoder = DualPathConfig::new(3, 24, 24)
        .with_interaction(InteractionKind::None)
        .with_motion_input(simoun_nn::MotionInput::OpticalFlow)
        .init(&device);
    let base = Tensor::<5>::random([2, 3, 5, 24, 24], Distribution::Uniform(0.0, 1.0), &device);
    let recoloured = Tensor::cat(
        vec![frames(2, 3, 24, 24, &device), base.clone().narrow(2, 3, 2)],
        2,
    );
    let reflowed = Tensor::cat(
        vec![
            base.clone().narrow(2, 0, 3),
            Tensor::random([2, 3, 2, 24, 24], Distribution::Uniform(0.0, 1.0), &device),
        ],
        2,
    );
    let (a, b, c) = (
        encoder.forward(base),
        encoder.forward(recoloured),
        encoder.forward(reflowed),
    );
    assert_eq!(
        max_abs_diff(&to_vec(a.motion.clone()), &to_vec(b.motion)),
        0.0
    );
    assert!(max_abs_diff(&to_vec(a.appearance.clone()), &to_vec(b.appearance)) > 1e-4);
    assert_eq!(
        max_abs_diff(&to_vec(a.appearance), &to_vec(c.appearance)),
        0.0
    );
    assert!(max_abs_diff(&to_vec(a.motion), &to_vec(c.motion)) > 1e-4);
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
    let a = encoder.forward(still);
    let b = encoder.forward(other);
    assert!(max_abs_diff(&to_vec(a.motion), &to_vec(b.motion)) < 1e-6);
}

#[test]
fn appearance_alone_equals_the_full_encoders_appearance() {
    let device = device();
    let obs = frames(2, 3, 48, 48, &device);
    for kind in [
        InteractionKind::Structural,
        InteractionKind::GatedR1,
        InteractionKind::CrossAttention,
        InteractionKind::None,
    ] {
        // beta != 0, so the module changes the appearance map.
        let encoder = DualPathConfig::new(3, 48, 48)
            .with_interaction(kind)
            .with_beta(BetaMode::Fixed(0.5))
            .init(&device);
        let full = encoder.forward(obs.clone()).appearance;
        let alone = encoder.appearance(obs.clone(), obs.clone());
        assert_eq!(alone.dims(), [2, 50]);
        let diff = max_abs_diff(&to_vec(full), &to_vec(alone));
        assert!(diff < 1e-6, "{kind:?}: {diff}");
    }
}

/// Every float parameter of a module in visiting order (field order: weight, then bias).
fn parameters<M: burn::module::Module>(module: &M) -> Vec<Vec<f32>> {
    use burn::module::{ModuleVisitor, Param};
    struct Grab(Vec<Vec<f32>>);
    impl ModuleVisitor for Grab {
        fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
            self.0
                .push(param.val().into_data().try_to_vec::<f32>().unwrap());
        }
    }
    let mut grab = Grab(Vec::new());
    module.visit(&mut grab);
    grab.0
}

/// A 1x1 conv `[C_out, C_in]` plus bias on one item's map `[C_in, N]`, in f64.
fn conv1x1(w: &[f32], bias: &[f32], map: &[f32], c_in: usize, n: usize) -> Vec<f64> {
    let c_out = bias.len();
    let mut out = vec![0.0; c_out * n];
    for o in 0..c_out {
        for p in 0..n {
            let mut acc = f64::from(bias[o]);
            for i in 0..c_in {
                acc += f64::from(w[o * c_in + i]) * f64::from(map[i * n + p]);
            }
            out[o * n + p] = acc;
        }
    }
    out
}

/// Softmax of each row of an `rows x len` matrix, in f64.
fn softmax_rows(x: &mut [f64], len: usize) {
    for row in x.chunks_mut(len) {
        let max = row.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        let sum: f64 = row.iter().map(|v| (v - max).exp()).sum();
        row.iter_mut().for_each(|v| *v = (*v - max).exp() / sum);
    }
}

#[test]
fn structural_module_equals_eq_4_to_6_evaluated_directly() {
    let device = device();
    let (b, c, h, w, beta) = (2, 4, 3, 5, 0.7f32);
    let n = h * w;
    let module = InteractionConfig::new(InteractionKind::Structural, BetaMode::Fixed(beta))
        .with_channels(c)
        .init(&device);
    let normal = || Tensor::<4>::random([b, c, h, w], Distribution::Normal(0.0, 1.0), &device);
    let motion = normal();
    let maps = [normal(), normal(), normal()];
    let (got_m, got_a) = module.forward(motion.clone(), &maps);
    let (got_m, got_a) = (to_vec(got_m), to_vec(got_a));
    // Parameters in field order: query, key, motion value, appearance value (weight, bias).
    let p = parameters(&module);
    let motion = to_vec(motion);
    let maps: Vec<Vec<f32>> = maps.iter().map(|m| to_vec(m.clone())).collect();
    let item = |v: &[f32], i: usize| v[i * c * n..(i + 1) * c * n].to_vec();
    for i in 0..b {
        let (f_m, f_a) = (item(&motion, i), [0, 1, 2].map(|t| item(&maps[t], i)));
        // ^: the 1x1 convolutions. Query from frame t-1, keys from t-2 and t.
        let q = conv1x1(&p[0], &p[1], &f_a[1], c, n);
        let keys = [
            conv1x1(&p[2], &p[3], &f_a[0], c, n),
            conv1x1(&p[2], &p[3], &f_a[2], c, n),
        ];
        let v_m = conv1x1(&p[4], &p[5], &f_m, c, n);
        let v_a = conv1x1(&p[6], &p[7], &f_a[2], c, n);
        // Eq. 4: X = softmax(softmax(F_{t-2}^T F_{t-1}) + softmax(F_t^T F_{t-1})), one row
        // per query position of t-1, over the key positions.
        let mut x = vec![0.0f64; n * n];
        for k in &keys {
            let mut s = vec![0.0f64; n * n];
            for qi in 0..n {
                for kj in 0..n {
                    s[qi * n + kj] = (0..c).map(|d| q[d * n + qi] * k[d * n + kj]).sum();
                }
            }
            softmax_rows(&mut s, n);
            x.iter_mut().zip(&s).for_each(|(x, s)| *x += s);
        }
        softmax_rows(&mut x, n);
        // Eq. 5-6: X^m = X . F^m^, X^a = X . F^a_t^; F <- F + beta X.
        for ch in 0..c {
            for qi in 0..n {
                let x_m: f64 = (0..n).map(|kj| x[qi * n + kj] * v_m[ch * n + kj]).sum();
                let x_a: f64 = (0..n).map(|kj| x[qi * n + kj] * v_a[ch * n + kj]).sum();
                let at = i * c * n + ch * n + qi;
                let want_m = f64::from(f_m[ch * n + qi]) + f64::from(beta) * x_m;
                let want_a = f64::from(f_a[2][ch * n + qi]) + f64::from(beta) * x_a;
                assert!((f64::from(got_m[at]) - want_m).abs() < 1e-4, "F^m[{at}]");
                assert!((f64::from(got_a[at]) - want_a).abs() < 1e-4, "F^a[{at}]");
            }
        }
    }
}

/// Fig. 6 right's premise at the driving frames (84x252, later stride 2): a stacked
/// encoder with twice the channels has about twice the stacked encoder's parameters,
/// about as many as the dual path (no module).
#[test]
fn doubled_channels_match_the_dual_paths_capacity() {
    use burn::module::Module;
    use simoun_nn::{SinglePathConfig, SinglePathInput};
    let device = burn::tensor::Device::flex();
    let stacked = |channels| {
        SinglePathConfig::new(SinglePathInput::Stacked, 3, 84, 252)
            .with_later_stride(2)
            .with_channels(channels)
            .with_tanh(false)
            .init(&device)
            .num_params() as f64
    };
    let dual = DualPathConfig::new(3, 84, 252)
        .with_later_stride(2)
        .with_tanh(false)
        .with_interaction(InteractionKind::None)
        .init(&device)
        .num_params() as f64;
    let (s32, s64) = (stacked(32), stacked(64));
    eprintln!("stacked 32: {s32}, stacked 64: {s64}, dual path: {dual}");
    assert!((1.7..2.7).contains(&(s64 / s32)), "{s64} / {s32}");
    assert!((0.8..1.4).contains(&(s64 / dual)), "{s64} / {dual}");
}
