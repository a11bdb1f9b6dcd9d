//! reacher-easy: move the two-link arm's fingertip onto a randomly placed target.

use super::Physics;
use super::task::{Task, TaskInfo, randomize_limited_and_rotational_joints, uniform};
use super::tolerance::{DEFAULT_VALUE_AT_MARGIN, Sigmoid, tolerance};
use crate::EnvError;
use rand::rngs::StdRng;

/// dm_control's `reacher.easy` (target radius 0.05).
pub struct ReacherEasy {
    target: usize,
    finger: usize,
}

impl ReacherEasy {
    /// Static facts.
    pub const INFO: TaskInfo = TaskInfo {
        name: "reacher-easy",
        xml: "reacher.xml",
        time_limit: 20.0,
        control_timestep: None,
        default_action_repeat: 2,
    };
    const TARGET_SIZE: f64 = 0.05;

    /// Looks up the target and finger geoms.
    pub fn new(physics: &Physics) -> Result<Self, EnvError> {
        Ok(Self {
            target: physics.geom_id("target")?,
            finger: physics.geom_id("finger")?,
        })
    }

    fn finger_to_target(&self, physics: &Physics) -> [f64; 2] {
        let t = physics.geom_xpos()[self.target];
        let f = physics.geom_xpos()[self.finger];
        [t[0] - f[0], t[1] - f[1]]
    }
}

impl Task for ReacherEasy {
    fn info(&self) -> TaskInfo {
        Self::INFO
    }

    fn initialize_episode(
        &mut self,
        physics: &mut Physics,
        rng: &mut StdRng,
    ) -> Result<(), EnvError> {
        physics.model_mut().geom_size_mut()[self.target][0] = Self::TARGET_SIZE;
        randomize_limited_and_rotational_joints(physics, rng)?;
        let angle = uniform(rng, 0.0, 2.0 * std::f64::consts::PI);
        let radius = uniform(rng, 0.05, 0.20);
        let pos = &mut physics.model_mut().geom_pos_mut()[self.target];
        pos[0] = radius * angle.sin();
        pos[1] = radius * angle.cos();
        Ok(())
    }

    fn reward(&self, physics: &Physics) -> f64 {
        let sizes = physics.model().geom_size();
        let radii = sizes[self.target][0] + sizes[self.finger][0];
        let [dx, dy] = self.finger_to_target(physics);
        let dist = (dx * dx + dy * dy).sqrt();
        tolerance(
            dist,
            (0.0, radii),
            0.0,
            Sigmoid::Gaussian,
            DEFAULT_VALUE_AT_MARGIN,
        )
    }

    fn state(&self, physics: &Physics) -> Vec<f64> {
        let mut s = physics.qpos().to_vec();
        s.extend(self.finger_to_target(physics));
        s.extend_from_slice(physics.qvel());
        s
    }
}
