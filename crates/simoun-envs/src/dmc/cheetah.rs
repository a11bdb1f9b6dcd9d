//! cheetah-run: run forward as fast as possible (full reward from 10 m/s).

use super::Physics;
use super::task::{Task, TaskInfo, uniform};
use super::tolerance::{Sigmoid, tolerance};
use crate::EnvError;
use rand::rngs::StdRng;

/// dm_control's `cheetah.run`.
pub struct CheetahRun {
    speed_sensor: usize,
}

impl CheetahRun {
    /// Static facts.
    pub const INFO: TaskInfo = TaskInfo {
        name: "cheetah-run",
        xml: "cheetah.xml",
        time_limit: 10.0,
        control_timestep: None,
        default_action_repeat: 2,
    };
    const RUN_SPEED: f64 = 10.0;
    const SETTLE_STEPS: usize = 200;

    /// Looks up the torso velocity sensor.
    pub fn new(physics: &Physics) -> Result<Self, EnvError> {
        Ok(Self {
            speed_sensor: physics.sensor_id("torso_subtreelinvel")?,
        })
    }
}

impl Task for CheetahRun {
    fn info(&self) -> TaskInfo {
        Self::INFO
    }

    /// Limited joints uniformly in range, then 200 steps to settle, then time reset to 0.
    fn initialize_episode(
        &mut self,
        physics: &mut Physics,
        rng: &mut StdRng,
    ) -> Result<(), EnvError> {
        let njnt = physics.model().ffi().njnt as usize;
        for j in 0..njnt {
            if physics.model().jnt_limited()[j] {
                let [lo, hi] = physics.model().jnt_range()[j];
                let adr = physics.model().jnt_qposadr()[j] as usize;
                physics.qpos_mut()[adr] = uniform(rng, lo, hi);
            }
        }
        physics.step(Self::SETTLE_STEPS);
        physics.set_time(0.0);
        Ok(())
    }

    fn reward(&self, physics: &Physics) -> f64 {
        let speed = physics.sensor(self.speed_sensor)[0];
        tolerance(
            speed,
            (Self::RUN_SPEED, f64::INFINITY),
            Self::RUN_SPEED,
            Sigmoid::Linear,
            0.0,
        )
    }

    fn state(&self, physics: &Physics) -> Vec<f64> {
        let mut s = physics.qpos()[1..].to_vec();
        s.extend_from_slice(physics.qvel());
        s
    }
}
