//! Step a DMControl task on pixels with action repeat and a frame stack (the "depend on
//! simoun-envs only" use; needs the MuJoCo library that `cargo xtask setup` provides):
//! `cargo run --release -p simoun-envs --example step_task -- [task]`.

use simoun_envs::Env;
use simoun_envs::dmc::{DmcConfig, DmcEnv};
use simoun_envs::wrappers::{ActionRepeat, FrameStack};

fn main() -> Result<(), simoun_envs::EnvError> {
    let task = std::env::args().nth(1).unwrap_or("cartpole-swingup".into());
    let env = DmcEnv::new(&DmcConfig::pixels(&task))?;
    let mut env = FrameStack::new(ActionRepeat::new(env, 8)?, 3)?;
    let dim = env.spec().action.dim;
    let mut obs = env.reset(Some(1))?;
    let mut total = 0.0;
    for t in 0..50 {
        // A slow sweep over the action range.
        let a = ((t as f32) * 0.3).sin();
        let step = env.step(&vec![a; dim])?;
        total += step.reward;
        obs = step.observation;
        if step.terminated || step.truncated {
            break;
        }
    }
    let pixels = obs.pixels().expect("pixel observations");
    println!(
        "{task}: 50 agent steps, return {total:.2}; observation {} frames of {}x{}",
        pixels.frames, pixels.height, pixels.width
    );
    Ok(())
}
