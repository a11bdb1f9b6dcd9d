//! ball-in-cup-catch: swing the ball on its string into the cup.

use super::Physics;
use super::task::{Task, TaskInfo, uniform};
use crate::EnvError;
use rand::rngs::StdRng;

/// dm_control's `ball_in_cup.catch` (reward 1 while the ball is inside the cup).
pub struct BallInCupCatch {
    ball_x: usize,
    ball_z: usize,
    ball_body: usize,
    ball_geom: usize,
    target_site: usize,
}

impl BallInCupCatch {
    /// Static facts.
    pub const INFO: TaskInfo = TaskInfo {
        name: "ball-in-cup-catch",
        xml: "ball_in_cup.xml",
        time_limit: 20.0,
        control_timestep: Some(0.02),
        default_action_repeat: 2,
    };
    const MAX_ATTEMPTS: usize = 100_000;

    /// Looks up the ball's joints, body and geom, and the target site.
    pub fn new(physics: &Physics) -> Result<Self, EnvError> {
        Ok(Self {
            ball_x: physics.joint_qpos_adr("ball_x")?,
            ball_z: physics.joint_qpos_adr("ball_z")?,
            ball_body: physics.body_id("ball")?,
            ball_geom: physics.geom_id("ball")?,
            target_site: physics.site_id("target")?,
        })
    }
}

impl Task for BallInCupCatch {
    fn info(&self) -> TaskInfo {
        Self::INFO
    }

    /// Places the ball uniformly in a box above the cup until it penetrates nothing.
    fn initialize_episode(
        &mut self,
        physics: &mut Physics,
        rng: &mut StdRng,
    ) -> Result<(), EnvError> {
        for _ in 0..Self::MAX_ATTEMPTS {
            physics.qpos_mut()[self.ball_x] = uniform(rng, -0.2, 0.2);
            physics.qpos_mut()[self.ball_z] = uniform(rng, 0.2, 0.5);
            physics.forward_without_actuation();
            if physics.ncon() == 0 {
                return Ok(());
            }
        }
        Err(EnvError::Physics {
            task: Self::INFO.name.into(),
            reason: "no penetration-free ball position found".into(),
        })
    }

    fn reward(&self, physics: &Physics) -> f64 {
        let target = physics.site_xpos()[self.target_site];
        let ball = physics.xpos()[self.ball_body];
        let size = physics.model().site_size()[self.target_site];
        let ball_size = physics.model().geom_size()[self.ball_geom][0];
        let inside = (target[0] - ball[0]).abs() < size[0] - ball_size
            && (target[2] - ball[2]).abs() < size[2] - ball_size;
        if inside { 1.0 } else { 0.0 }
    }

    fn state(&self, physics: &Physics) -> Vec<f64> {
        let mut s = physics.qpos().to_vec();
        s.extend_from_slice(physics.qvel());
        s
    }
}
