//! finger-spin: flick the hinged body so that it spins fast.

use super::Physics;
use super::task::{Task, TaskInfo, randomize_limited_and_rotational_joints};
use crate::EnvError;
use rand::rngs::StdRng;

/// dm_control's `finger.spin` (reward 1 while the hinge turns at <= -15 rad/s).
pub struct FingerSpin {
    sensors: FingerSensors,
    target_site: usize,
    tip_site: usize,
    hinge_dof: usize,
}

struct FingerSensors {
    proximal: usize,
    distal: usize,
    tip: usize,
    spinner: usize,
    proximal_velocity: usize,
    distal_velocity: usize,
    hinge_velocity: usize,
    touchtop: usize,
    touchbottom: usize,
}

impl FingerSpin {
    /// Static facts.
    pub const INFO: TaskInfo = TaskInfo {
        name: "finger-spin",
        xml: "finger.xml",
        time_limit: 20.0,
        control_timestep: Some(0.02),
        default_action_repeat: 2,
    };
    const SPIN_VELOCITY: f64 = 15.0;
    const MAX_ATTEMPTS: usize = 1000;

    /// Looks up the sensors and sites the task uses.
    pub fn new(physics: &Physics) -> Result<Self, EnvError> {
        let s = |n| physics.sensor_id(n);
        Ok(Self {
            sensors: FingerSensors {
                proximal: s("proximal")?,
                distal: s("distal")?,
                tip: s("tip")?,
                spinner: s("spinner")?,
                proximal_velocity: s("proximal_velocity")?,
                distal_velocity: s("distal_velocity")?,
                hinge_velocity: s("hinge_velocity")?,
                touchtop: s("touchtop")?,
                touchbottom: s("touchbottom")?,
            },
            target_site: physics.site_id("target")?,
            tip_site: physics.site_id("tip")?,
            hinge_dof: physics.joint_dof_adr("hinge")?,
        })
    }
}

impl Task for FingerSpin {
    fn info(&self) -> TaskInfo {
        Self::INFO
    }

    /// Hides the target and tip sites, sets the hinge damping, then draws joint angles
    /// until the state is collision-free.
    fn initialize_episode(
        &mut self,
        physics: &mut Physics,
        rng: &mut StdRng,
    ) -> Result<(), EnvError> {
        let model = physics.model_mut();
        model.site_rgba_mut()[self.target_site][3] = 0.0;
        model.site_rgba_mut()[self.tip_site][3] = 0.0;
        model.dof_damping_mut()[self.hinge_dof] = 0.03;
        for _ in 0..Self::MAX_ATTEMPTS {
            randomize_limited_and_rotational_joints(physics, rng)?;
            physics.forward_without_actuation();
            if physics.ncon() == 0 {
                return Ok(());
            }
        }
        Err(EnvError::Physics {
            task: Self::INFO.name.into(),
            reason: format!(
                "no collision-free state after {} attempts",
                Self::MAX_ATTEMPTS
            ),
        })
    }

    fn reward(&self, physics: &Physics) -> f64 {
        let v = physics.sensor(self.sensors.hinge_velocity)[0];
        if v <= -Self::SPIN_VELOCITY { 1.0 } else { 0.0 }
    }

    fn state(&self, physics: &Physics) -> Vec<f64> {
        let s = &self.sensors;
        let tip = physics.sensor(s.tip);
        let spinner = physics.sensor(s.spinner);
        vec![
            physics.sensor(s.proximal)[0],
            physics.sensor(s.distal)[0],
            tip[0] - spinner[0],
            tip[2] - spinner[2],
            physics.sensor(s.proximal_velocity)[0],
            physics.sensor(s.distal_velocity)[0],
            physics.sensor(s.hinge_velocity)[0],
            physics.sensor(s.touchtop)[0].ln_1p(),
            physics.sensor(s.touchbottom)[0].ln_1p(),
        ]
    }
}
