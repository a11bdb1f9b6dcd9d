//! Encode a batch of frame stacks with the dual-path encoder and its structural module
//! (the "depend on simoun-nn only" use): `cargo run --release -p simoun-nn --example encode`.

use burn::tensor::{Device, Distribution, Tensor};
use simoun_nn::DualPathConfig;

fn main() {
    let device = Device::flex();
    device.seed(0);
    // k = 3 frames of 84x84, the paper's DMControl encoder.
    let config = DualPathConfig::new(3, 84, 84);
    let encoder = config.init(&device);
    let frames = Tensor::<5>::random([8, 3, 3, 84, 84], Distribution::Uniform(0.0, 1.0), &device);
    let (out, per_frame) = encoder.forward_with_frame_features(frames);
    println!(
        "state {:?} (f^m {:?} + f^a {:?}), {} per-frame appearance features, beta {:?}",
        out.state.dims(),
        out.motion.dims(),
        out.appearance.dims(),
        per_frame.len(),
        encoder.beta()
    );
}
