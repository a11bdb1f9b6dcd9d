//! cartpole-swingup: swing the pole up from hanging down and balance it.

use super::Physics;
use super::physics::axis;
use super::task::{Task, TaskInfo, randn};
use super::tolerance::{DEFAULT_VALUE_AT_MARGIN, Sigmoid, tolerance};
use crate::EnvError;
use rand::rngs::StdRng;

/// dm_control's `cartpole.swingup` (smooth reward).
pub struct CartpoleSwingup {
    slider: usize,
    hinge: usize,
    pole_body: usize,
}

impl CartpoleSwingup {
    /// Static facts.
    pub const INFO: TaskInfo = TaskInfo {
        name: "cartpole-swingup",
        xml: "cartpole.xml",
        time_limit: 10.0,
        control_timestep: None,
        default_action_repeat: 8,
    };

    /// Looks up the joints and bodies the task uses.
    pub fn new(physics: &Physics) -> Result<Self, EnvError> {
        Ok(Self {
            slider: physics.joint_qpos_adr("slider")?,
            hinge: physics.joint_qpos_adr("hinge_1")?,
            pole_body: physics.body_id("pole_1")?,
        })
    }

    fn pole_cos(&self, physics: &Physics) -> f64 {
        physics.xmat()[self.pole_body][axis::ZZ]
    }
}

impl Task for CartpoleSwingup {
    fn info(&self) -> TaskInfo {
        Self::INFO
    }

    fn initialize_episode(
        &mut self,
        physics: &mut Physics,
        rng: &mut StdRng,
    ) -> Result<(), EnvError> {
        physics.qpos_mut()[self.slider] = 0.01 * randn(rng);
        physics.qpos_mut()[self.hinge] = std::f64::consts::PI + 0.01 * randn(rng);
        for v in physics.qvel_mut() {
            *v = 0.01 * randn(rng);
        }
        Ok(())
    }

    fn reward(&self, physics: &Physics) -> f64 {
        let upright = (self.pole_cos(physics) + 1.0) / 2.0;
        let cart = physics.qpos()[self.slider];
        let centered =
            (1.0 + tolerance(
                cart,
                (0.0, 0.0),
                2.0,
                Sigmoid::Gaussian,
                DEFAULT_VALUE_AT_MARGIN,
            )) / 2.0;
        let control = physics.ctrl()[0];
        let small_control =
            (4.0 + tolerance(control, (0.0, 0.0), 1.0, Sigmoid::Quadratic, 0.0)) / 5.0;
        let angular_vel = physics.qvel()[1];
        let small_velocity =
            (1.0 + tolerance(
                angular_vel,
                (0.0, 0.0),
                5.0,
                Sigmoid::Gaussian,
                DEFAULT_VALUE_AT_MARGIN,
            )) / 2.0;
        upright * small_control * small_velocity * centered
    }

    fn state(&self, physics: &Physics) -> Vec<f64> {
        let m = physics.xmat()[self.pole_body];
        let mut s = vec![physics.qpos()[self.slider], m[axis::ZZ], m[axis::XZ]];
        s.extend_from_slice(physics.qvel());
        s
    }
}
