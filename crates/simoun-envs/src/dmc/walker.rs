//! walker-walk: stand up and walk forward at 1 m/s with a planar biped.

use super::Physics;
use super::physics::axis;
use super::task::{Task, TaskInfo, randomize_limited_and_rotational_joints};
use super::tolerance::{DEFAULT_VALUE_AT_MARGIN, Sigmoid, tolerance};
use crate::EnvError;
use rand::rngs::StdRng;

/// dm_control's `walker.walk`.
pub struct WalkerWalk {
    torso: usize,
    speed_sensor: usize,
}

impl WalkerWalk {
    /// Static facts.
    pub const INFO: TaskInfo = TaskInfo {
        name: "walker-walk",
        xml: "walker.xml",
        time_limit: 25.0,
        control_timestep: Some(0.025),
        default_action_repeat: 2,
    };
    const STAND_HEIGHT: f64 = 1.2;
    const WALK_SPEED: f64 = 1.0;

    /// Looks up the torso and its velocity sensor.
    pub fn new(physics: &Physics) -> Result<Self, EnvError> {
        Ok(Self {
            torso: physics.body_id("torso")?,
            speed_sensor: physics.sensor_id("torso_subtreelinvel")?,
        })
    }
}

impl Task for WalkerWalk {
    fn info(&self) -> TaskInfo {
        Self::INFO
    }

    fn initialize_episode(
        &mut self,
        physics: &mut Physics,
        rng: &mut StdRng,
    ) -> Result<(), EnvError> {
        randomize_limited_and_rotational_joints(physics, rng)
    }

    fn reward(&self, physics: &Physics) -> f64 {
        let height = physics.xpos()[self.torso][2];
        let standing = tolerance(
            height,
            (Self::STAND_HEIGHT, f64::INFINITY),
            Self::STAND_HEIGHT / 2.0,
            Sigmoid::Gaussian,
            DEFAULT_VALUE_AT_MARGIN,
        );
        let upright = (1.0 + physics.xmat()[self.torso][axis::ZZ]) / 2.0;
        let stand_reward = (3.0 * standing + upright) / 4.0;
        let speed = physics.sensor(self.speed_sensor)[0];
        let move_reward = tolerance(
            speed,
            (Self::WALK_SPEED, f64::INFINITY),
            Self::WALK_SPEED / 2.0,
            Sigmoid::Linear,
            0.5,
        );
        stand_reward * (5.0 * move_reward + 1.0) / 6.0
    }

    fn state(&self, physics: &Physics) -> Vec<f64> {
        let mut s: Vec<f64> = physics.xmat()[1..]
            .iter()
            .flat_map(|m| [m[axis::XX], m[axis::XZ]])
            .collect();
        s.push(physics.xpos()[self.torso][2]);
        s.extend_from_slice(physics.qvel());
        s
    }
}
