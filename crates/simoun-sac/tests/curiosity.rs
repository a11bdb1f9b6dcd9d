//! Eq. 13's consistency reward on the encoder's own features: a stack where nothing moves
//! gets less than a stack with motion, the encoder fixed.

use burn::tensor::{Device, Distribution, Tensor};
use simoun_losses::consistency_distance;
use simoun_nn::{BetaMode, DualPathConfig};

fn reward(encoder: &simoun_nn::DualPathEncoder, stack: Tensor<5>) -> Vec<f32> {
    let (out, frames) = encoder.forward_with_frame_features(stack);
    consistency_distance(out.motion, &frames)
        .into_data()
        .try_to_vec::<f32>()
        .unwrap()
}

#[test]
fn a_still_stack_earns_less_than_a_moving_one() {
    let device = Device::flex();
    device.seed(8);
    for beta in [BetaMode::Learned, BetaMode::Fixed(0.5)] {
        let encoder = DualPathConfig::new(3, 40, 40).with_beta(beta).init(&device);
        let frame =
            || Tensor::<5>::random([4, 1, 3, 40, 40], Distribution::Uniform(0.0, 1.0), &device);
        // The same frame three times, and three different frames.
        let still = frame().repeat_dim(1, 3);
        let moving = Tensor::cat(vec![frame(), frame(), frame()], 1);
        let (r_still, r_moving) = (reward(&encoder, still), reward(&encoder, moving));
        for (s, m) in r_still.iter().zip(&r_moving) {
            assert!(s < m, "{beta:?}: still {s} >= moving {m}");
        }
    }
}
