//! Resuming from a snapshot. Alone in its test binary: the device's random generator is
//! process-wide, and this test needs the same noise for two agents.

mod common;

use burn::tensor::Device;
use rand::{Rng, SeedableRng, rngs::StdRng};
use simoun_sac::{Agent, AgentConfig};
#[test]
fn a_restored_snapshot_continues_exactly_like_the_original() {
    let device = Device::flex().autodiff();
    let mut config = AgentConfig::simoun_dmc(3, 32);
    config.hidden_dim = 32;
    config.aux_hidden_dim = 32;
    let mut a = Agent::new(config.clone(), 0, 2, &device, 0).unwrap();
    let mut rng = StdRng::seed_from_u64(5);
    let shape = [4, 3, 3, 32, 32];
    let n = 4 * 3 * 3 * 32 * 32;
    let mut batch = || {
        let obs: Vec<u8> = (0..n).map(|_| rng.random()).collect();
        let action: Vec<f32> = (0..8).map(|_| rng.random_range(-1.0..1.0)).collect();
        (obs, action)
    };
    for step in 0..3 {
        let (obs, action) = batch();
        let b = a.pixel_batch(
            &common::pixels(&obs, &obs, &action, &[0.5; 4], &[1.0; 4], shape),
            [shape[3], shape[4]],
        );
        a.update(&b, step).expect("finite losses");
    }
    let snap = a.snapshot().unwrap();
    let mut b = Agent::new(config.clone(), 0, 2, &device, 99).unwrap();
    b.restore(&snap).unwrap();
    // The same snapshot without its augmentation generator: the control that shows the
    // generator is what makes the next update equal.
    let mut without = snap.clone();
    without.generators.clear();
    let mut c = Agent::new(config, 0, 2, &device, 99).unwrap();
    c.restore(&without).unwrap();
    assert_eq!(b.updates(), 3);
    assert_eq!(a.weights_fingerprint(), b.weights_fingerprint());
    let probe = a.obs_tensor_pixels(&vec![90u8; 3 * 3 * 32 * 32], [1, 3, 3, 32, 32]);
    assert_eq!(
        a.act(probe.clone(), true),
        b.act(probe.clone(), true),
        "same weights"
    );
    // One more update of each on the same batch and noise: equal only if the optimizer
    // moments were restored and matched to the parameters.
    let (obs, action) = batch();
    let ba = a.pixel_batch(
        &common::pixels(&obs, &obs, &action, &[0.5; 4], &[1.0; 4], shape),
        [shape[3], shape[4]],
    );
    let bb = b.pixel_batch(
        &common::pixels(&obs, &obs, &action, &[0.5; 4], &[1.0; 4], shape),
        [shape[3], shape[4]],
    );
    device.seed(7);
    let sa = a.update(&ba, 3).expect("finite losses");
    device.seed(7);
    let sb = b.update(&bb, 3).expect("finite losses");
    assert_eq!(sa, sb, "augmented views, weights and moments all continue");
    // Bit for bit, every module (the auxiliary heads' Adam state included: a fresh agent's
    // lazily made parameters once lost it, issue 44).
    assert_eq!(
        a.weights_fingerprint(),
        b.weights_fingerprint(),
        "every weight after a step"
    );
    let bc = c.pixel_batch(
        &common::pixels(&obs, &obs, &action, &[0.5; 4], &[1.0; 4], shape),
        [shape[3], shape[4]],
    );
    device.seed(7);
    let sc = c.update(&bc, 3).expect("finite losses");
    assert_ne!(
        sa.contrastive_loss, sc.contrastive_loss,
        "a generator restarted from its seed draws other views"
    );
    assert_eq!(
        a.act(probe.clone(), true),
        b.act(probe, true),
        "same weights after a step"
    );
}
