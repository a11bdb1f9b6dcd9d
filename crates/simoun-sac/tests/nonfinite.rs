//! A NaN in the batch makes `L_Q` NaN: the update is refused before any optimizer steps,
//! so every weight and optimizer moment is what it was, and the update is not counted.

mod common;

use burn::tensor::Device;
use simoun_sac::{Agent, AgentConfig};

#[test]
fn a_nan_reward_is_refused_before_any_step() {
    let device = Device::flex().autodiff();
    let mut config = AgentConfig::state_sac();
    config.hidden_dim = 32;
    let mut agent = Agent::new(config, 5, 2, &device, 0).unwrap();
    let b = 4;
    let obs: Vec<f32> = (0..b * 5).map(|i| (i as f32 * 0.37).sin()).collect();
    let action = vec![0.3f32; b * 2];
    let good = agent.state_batch(&common::states(&obs, &obs, &action, &[1.0; 4], &[1.0; 4]));
    agent.update(&good, 0).expect("finite losses");
    let before = agent.snapshot().unwrap();

    let reward = [1.0, f32::NAN, 0.5, 0.0];
    let bad = agent.state_batch(&common::states(&obs, &obs, &action, &reward, &[1.0; 4]));
    let err = agent.update(&bad, 1).unwrap_err();
    assert_eq!(err.loss, "L_Q");
    assert!(err.value.is_nan() && !err.critic_side_applied);
    assert_eq!(err.update, 1);
    assert!(
        err.to_string().contains("no parameter was changed"),
        "{err}"
    );
    assert_eq!(
        agent.snapshot().unwrap(),
        before,
        "weights and moments unchanged"
    );
    assert_eq!(agent.nonfinite_module(), None);

    // A finite batch afterwards updates as usual.
    agent.update(&good, 2).expect("finite losses");
    assert_eq!(agent.updates(), 2);
}
