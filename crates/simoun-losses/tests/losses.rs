//! Properties of the auxiliary losses, augmentations and intrinsic rewards.

use burn::module::Module;
use burn::optim::{AdamConfig, GradientsParams};
use burn::tensor::{Device, Distribution, Tensor};
use rand::{SeedableRng, rngs::StdRng};
use simoun_losses::curiosity::CuriosityInputs;
use simoun_losses::{
    Contrastive, ContrastiveConfig, CuriosityConfig, CuriosityKind, IntrinsicScale,
    TransitionModel, random_conv, random_shift,
};

fn device() -> Device {
    let d = Device::flex();
    d.seed(3);
    d
}

fn scalar(t: Tensor<1>) -> f32 {
    t.into_scalar::<f32>()
}

#[test]
fn contrastive_loss_is_log_b_when_keys_carry_no_information() {
    let device = device();
    let b = 16;
    let head = ContrastiveConfig::new(8).init(&device);
    let queries = Tensor::<2>::random([b, 8], Distribution::Normal(0.0, 1.0), &device);
    // Every key the same: no key tells its query apart from the others.
    let keys =
        Tensor::<2>::random([1, 8], Distribution::Normal(0.0, 1.0), &device).repeat_dim(0, b);
    let loss = scalar(head.loss(queries.clone(), keys));
    assert!((loss - (b as f32).ln()).abs() < 1e-5, "{loss} vs ln {b}");
    // W = 0: every logit equal.
    let zero = Contrastive::from_weight(Tensor::zeros([8, 8], &device));
    let loss = scalar(zero.loss(queries.clone(), queries));
    assert!((loss - (b as f32).ln()).abs() < 1e-5);
}

#[test]
fn contrastive_loss_falls_when_trained_on_separable_data() {
    let device = device().autodiff();
    let b = 32;
    let mut head = Contrastive::from_weight(Tensor::zeros([b, b], &device));
    let mut optim = AdamConfig::new().init();
    // Queries and keys: noisy views of b distinct one-hot codes.
    let codes = Tensor::<2>::eye(b, &device);
    let view = |scale: f64| {
        codes.clone() + Tensor::random([b, b], Distribution::Normal(0.0, scale), &device)
    };
    let first = scalar(head.loss(view(0.1), view(0.1)));
    for _ in 0..100 {
        let loss = head.loss(view(0.1), view(0.1));
        let grads = GradientsParams::from_grads(loss.backward(), &head);
        head = optim.step(1e-1, head, grads);
    }
    let last = scalar(head.loss(view(0.1), view(0.1)));
    assert!(
        (first - (b as f32).ln()).abs() < 1e-4,
        "starts at ln B with W = 0: {first}"
    );
    assert!(last < 0.25 * first, "loss fell from {first} to only {last}");
}

#[test]
fn the_transition_target_gets_no_gradient() {
    let device = device().autodiff();
    let model = TransitionModel::new(6, 2, 16, &device);
    let latent =
        Tensor::<2>::random([4, 6], Distribution::Normal(0.0, 1.0), &device).require_grad();
    let action = Tensor::<2>::random([4, 2], Distribution::Normal(0.0, 1.0), &device);
    let target =
        Tensor::<2>::random([4, 6], Distribution::Normal(0.0, 1.0), &device).require_grad();
    let grads = model
        .loss(latent.clone(), action, target.clone())
        .backward();
    assert!(target.grad(&grads).is_none(), "the target must be detached");
    let g = latent.grad(&grads).expect("the online latent is trained");
    assert!(g.abs().sum().into_scalar::<f32>() > 0.0);
}

#[test]
fn random_shift_moves_each_sample_as_a_whole_with_replicated_borders() {
    let (b, k, h, w) = (3, 3, 10, 12);
    // Pixel value encodes its column, identical in every plane.
    let mut frames = vec![0u8; b * k * 3 * h * w];
    for (i, v) in frames.iter_mut().enumerate() {
        *v = ((i % w) + 16 * ((i / w) % h)) as u8;
    }
    let mut rng = StdRng::seed_from_u64(0);
    let unshifted = random_shift(&frames, b, h, w, 0, &mut rng);
    assert_eq!(unshifted, frames, "pad 0 is the identity");
    let out = random_shift(&frames, b, h, w, 4, &mut rng);
    let plane = h * w;
    for s in 0..b {
        let first = &out[s * k * 3 * plane..s * k * 3 * plane + plane];
        for p in 1..k * 3 {
            let other = &out[(s * k * 3 + p) * plane..(s * k * 3 + p + 1) * plane];
            assert_eq!(first, other, "sample {s}: every plane shares the offset");
        }
        // The plane is the source moved by one offset in [-4, 4]^2, borders replicated.
        let src = &frames[s * k * 3 * plane..s * k * 3 * plane + plane];
        let matches = |dy: isize, dx: isize| {
            (0..h).all(|y| {
                (0..w).all(|x| {
                    let sy = (y as isize + dy).clamp(0, h as isize - 1) as usize;
                    let sx = (x as isize + dx).clamp(0, w as isize - 1) as usize;
                    first[y * w + x] == src[sy * w + sx]
                })
            })
        };
        let found = (-4..=4)
            .flat_map(|dy| (-4..=4).map(move |dx| (dy, dx)))
            .filter(|&(dy, dx)| matches(dy, dx))
            .count();
        assert_eq!(
            found, 1,
            "sample {s}: exactly one offset explains the output"
        );
    }
}

#[test]
fn random_conv_applies_one_filter_to_every_frame() {
    let device = device();
    let frame = Tensor::<5>::random([2, 1, 3, 8, 8], Distribution::Uniform(0.0, 1.0), &device);
    let stack = frame.repeat_dim(1, 3);
    let mut rng = StdRng::seed_from_u64(1);
    let out = random_conv(stack.clone(), &mut rng);
    assert_eq!(out.dims(), [2, 3, 3, 8, 8]);
    let a = out.clone().narrow(1, 0, 1);
    let c = out.narrow(1, 2, 1);
    assert!(
        (a - c).abs().max().into_scalar::<f32>() < 1e-6,
        "same filter for all frames"
    );
    let again = random_conv(stack.clone(), &mut rng);
    assert!(
        (again - random_conv(stack, &mut rng))
            .abs()
            .max()
            .into_scalar::<f32>()
            > 1e-4,
        "new filter per call"
    );
}

#[test]
fn intrinsic_bonus_is_normalised_and_decays() {
    let mut scale = IntrinsicScale::new(0.2, 2e-5);
    let bonus = scale.bonus(&[3.0, 3.0, 3.0], 0);
    for b in bonus {
        assert!((b - 0.2).abs() < 1e-6, "constant errors give C: {b}");
    }
    let later = scale.bonus(&[3.0], 100_000)[0];
    assert!((later - 0.2 * (-2.0f32).exp()).abs() < 1e-6, "{later}");
}

#[test]
fn every_curiosity_kind_gives_per_transition_errors_and_a_trainable_loss() {
    let device = device().autodiff();
    let b = 5;
    let r = |d: usize| Tensor::<2>::random([b, d], Distribution::Normal(0.0, 1.0), &device);
    let inputs = CuriosityInputs {
        state: r(100),
        next_state: r(100),
        appearance: r(50),
        next_appearance: r(50),
        next_motion: r(50),
        action: r(2),
        frame_change: Some(r(256)),
    };
    for kind in [
        CuriosityKind::Simoun,
        CuriosityKind::Icm,
        CuriosityKind::Ficm,
    ] {
        let module = CuriosityConfig::new(kind, 50, 100, 2)
            .with_d_hidden(32)
            .init(&device);
        let (errors, loss) = module.errors(&inputs).expect("a curiosity module");
        assert_eq!(errors.dims(), [b]);
        let grads = GradientsParams::from_grads(loss.backward(), &module);
        assert!(!grads.is_empty(), "{kind:?} trains its own models");
        assert!(module.num_params() > 0);
    }
    let none = CuriosityConfig::new(CuriosityKind::None, 50, 100, 2).init(&device);
    assert!(none.errors(&inputs).is_none());
}
