//! What a dm_control task adds to its physics: episode initialisation, reward, state.

use super::Physics;
use crate::EnvError;
use rand::Rng;
use rand::rngs::StdRng;
use rand_distr::StandardNormal;

/// Static facts of a task, as dm_control's suite module declares them.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TaskInfo {
    /// Name in `domain-task` form, e.g. `cartpole-swingup`.
    pub name: &'static str,
    /// The suite XML file.
    pub xml: &'static str,
    /// Seconds per episode.
    pub time_limit: f64,
    /// Seconds per control step; `None` means one physics step.
    pub control_timestep: Option<f64>,
    /// The paper's action repeat for this task (Table A2).
    pub default_action_repeat: usize,
}

/// dm_control's `Task`: initialises an episode, scores a state, and reads the state vector.
pub trait Task: Send {
    /// Static facts.
    fn info(&self) -> TaskInfo;

    /// Sets the start state of an episode (called after `Physics::reset`).
    fn initialize_episode(
        &mut self,
        physics: &mut Physics,
        rng: &mut StdRng,
    ) -> Result<(), EnvError>;

    /// The reward of the current state.
    fn reward(&self, physics: &Physics) -> f64;

    /// The state observation, dm_control's observation dict flattened in order.
    fn state(&self, physics: &Physics) -> Vec<f64>;
}

/// A standard normal draw.
pub(crate) fn randn(rng: &mut StdRng) -> f64 {
    rng.sample(StandardNormal)
}

/// A uniform draw in `[low, high)`.
pub(crate) fn uniform(rng: &mut StdRng, low: f64, high: f64) -> f64 {
    low + (high - low) * rng.random::<f64>()
}

/// dm_control's `randomize_limited_and_rotational_joints`: limited hinges and slides
/// uniformly in range, unlimited hinges in `[-pi, pi]`, unlimited ball joints and free-joint
/// orientations as normalised quaternions.
pub(crate) fn randomize_limited_and_rotational_joints(
    physics: &mut Physics,
    rng: &mut StdRng,
) -> Result<(), EnvError> {
    const FREE: i32 = 0;
    const BALL: i32 = 1;
    const SLIDE: i32 = 2;
    const HINGE: i32 = 3;
    let njnt = physics.model().ffi().njnt as usize;
    for j in 0..njnt {
        let model = physics.model();
        let kind = model.jnt_type()[j] as i32;
        let limited = model.jnt_limited()[j];
        let [lo, hi] = model.jnt_range()[j];
        let adr = model.jnt_qposadr()[j] as usize;
        match (limited, kind) {
            (true, HINGE | SLIDE) => physics.qpos_mut()[adr] = uniform(rng, lo, hi),
            (true, BALL) => {
                return Err(EnvError::Physics {
                    task: "randomize".into(),
                    reason: "limited ball joints are not supported".into(),
                });
            }
            (false, HINGE) => {
                physics.qpos_mut()[adr] = uniform(rng, -std::f64::consts::PI, std::f64::consts::PI)
            }
            (false, BALL) => {
                let q = normalised([randn(rng), randn(rng), randn(rng), randn(rng)]);
                physics.qpos_mut()[adr..adr + 4].copy_from_slice(&q);
            }
            (false, FREE) => {
                let q = normalised([rng.random(), rng.random(), rng.random(), rng.random()]);
                physics.qpos_mut()[adr + 3..adr + 7].copy_from_slice(&q);
            }
            _ => {}
        }
    }
    Ok(())
}

fn normalised(q: [f64; 4]) -> [f64; 4] {
    let n = q.iter().map(|v| v * v).sum::<f64>().sqrt();
    q.map(|v| v / n)
}
