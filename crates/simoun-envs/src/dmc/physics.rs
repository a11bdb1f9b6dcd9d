//! A MuJoCo model and its data, with the named look-ups and the step semantics of
//! dm_control's `mujoco.Physics`.

use crate::EnvError;
use mujoco_rs::mujoco_c::{mjtDisableBit, mjtIntegrator, mjtState};
use mujoco_rs::prelude::*;
use std::path::Path;

/// Rows of a row-major 3x3 rotation matrix, as dm_control names them (`xx`, `xz`, `zz`).
pub(crate) mod axis {
    /// `xmat[.., 'xx']`.
    pub const XX: usize = 0;
    /// `xmat[.., 'xz']`.
    pub const XZ: usize = 2;
    /// `xmat[.., 'zz']`.
    pub const ZZ: usize = 8;
}

/// The simulation of one task: model (owned, mutable for task randomisation) and data.
pub struct Physics {
    data: MjData<Box<MjModel>>,
}

impl Physics {
    /// Loads an MJCF file (its includes resolve relative to the file).
    pub fn from_xml(path: &Path) -> Result<Self, EnvError> {
        let model = MjModel::from_xml(path).map_err(|e| EnvError::Model {
            path: path.to_path_buf(),
            reason: e.to_string(),
        })?;
        Ok(Self {
            data: MjData::new(Box::new(model)),
        })
    }

    /// The model.
    pub fn model(&self) -> &MjModel {
        self.data.model()
    }

    /// The model, for changes of values (never of sizes) such as a target's position.
    pub fn model_mut(&mut self) -> &mut MjModel {
        // SAFETY: callers only change parameter values (positions, sizes, colours,
        // damping); no array is resized, so `data` stays consistent with the model.
        unsafe { self.data.model_mut() }
    }

    /// The data (state and derived quantities).
    pub fn data(&self) -> &MjData<Box<MjModel>> {
        &self.data
    }

    /// The data, mutably (for renderers, which sync from it).
    pub fn data_mut(&mut self) -> &mut MjData<Box<MjModel>> {
        &mut self.data
    }

    /// Physics timestep in seconds.
    pub fn timestep(&self) -> f64 {
        self.model().opt().timestep
    }

    /// Simulation time in seconds.
    pub fn time(&self) -> f64 {
        self.data.ffi().time
    }

    /// Sets the simulation time (dm_control's cheetah zeroes it after settling).
    pub fn set_time(&mut self, t: f64) {
        // SAFETY: writing a plain f64 field of mjData.
        unsafe { self.data.ffi_mut().time = t }
    }

    /// Number of active contacts.
    pub fn ncon(&self) -> usize {
        self.data.ffi().ncon as usize
    }

    /// Generalised positions.
    pub fn qpos(&self) -> &[f64] {
        self.data.qpos()
    }

    /// Generalised positions, mutably.
    pub fn qpos_mut(&mut self) -> &mut [f64] {
        self.data.qpos_mut()
    }

    /// Generalised velocities.
    pub fn qvel(&self) -> &[f64] {
        self.data.qvel()
    }

    /// Generalised velocities, mutably.
    pub fn qvel_mut(&mut self) -> &mut [f64] {
        self.data.qvel_mut()
    }

    /// Actuator controls.
    pub fn ctrl(&self) -> &[f64] {
        self.data.ctrl()
    }

    /// Sets the actuator controls (dm_control's `set_control`).
    pub fn set_control(&mut self, action: &[f32]) {
        for (c, &a) in self.data.ctrl_mut().iter_mut().zip(action) {
            *c = f64::from(a);
        }
    }

    /// Body rotation matrices, row-major.
    pub fn xmat(&self) -> &[[f64; 9]] {
        self.data.xmat()
    }

    /// Body positions.
    pub fn xpos(&self) -> &[[f64; 3]] {
        self.data.xpos()
    }

    /// Geom positions.
    pub fn geom_xpos(&self) -> &[[f64; 3]] {
        self.data.geom_xpos()
    }

    /// Site positions.
    pub fn site_xpos(&self) -> &[[f64; 3]] {
        self.data.site_xpos()
    }

    /// The values of a named sensor.
    pub fn sensor(&self, id: usize) -> &[f64] {
        let adr = self.model().sensor_adr()[id] as usize;
        let dim = self.model().sensor_dim()[id] as usize;
        &self.data.sensordata()[adr..adr + dim]
    }

    /// Id of a named object, or a clear error naming the model element that is missing.
    pub fn id(&self, kind: MjtObjBase, name: &str) -> Result<usize, EnvError> {
        self.model()
            .name_to_id(kind, name)
            .ok_or_else(|| EnvError::Physics {
                task: "model".into(),
                reason: format!("no {kind:?} named `{name}` in the model"),
            })
    }

    /// Id of a named body.
    pub fn body_id(&self, name: &str) -> Result<usize, EnvError> {
        self.id(MjtObjBase::mjOBJ_BODY, name)
    }

    /// Id of a named geom.
    pub fn geom_id(&self, name: &str) -> Result<usize, EnvError> {
        self.id(MjtObjBase::mjOBJ_GEOM, name)
    }

    /// Id of a named site.
    pub fn site_id(&self, name: &str) -> Result<usize, EnvError> {
        self.id(MjtObjBase::mjOBJ_SITE, name)
    }

    /// Id of a named sensor.
    pub fn sensor_id(&self, name: &str) -> Result<usize, EnvError> {
        self.id(MjtObjBase::mjOBJ_SENSOR, name)
    }

    /// Address in `qpos` of a named joint.
    pub fn joint_qpos_adr(&self, name: &str) -> Result<usize, EnvError> {
        let id = self.id(MjtObjBase::mjOBJ_JOINT, name)?;
        Ok(self.model().jnt_qposadr()[id] as usize)
    }

    /// Address in `qvel` of a named joint.
    pub fn joint_dof_adr(&self, name: &str) -> Result<usize, EnvError> {
        let id = self.id(MjtObjBase::mjOBJ_JOINT, name)?;
        Ok(self.model().jnt_dofadr()[id] as usize)
    }

    /// `mj_resetData` followed by a forward pass without actuation (dm_control's `reset`).
    pub fn reset(&mut self) {
        self.data.reset();
        self.forward_without_actuation();
    }

    /// `mj_forward` with actuation disabled (dm_control's `after_reset`).
    pub fn forward_without_actuation(&mut self) {
        let bit = mjtDisableBit::mjDSBL_ACTUATION as i32;
        let saved = self.data.model_opt_mut().disableflags;
        self.data.model_opt_mut().disableflags = saved | bit;
        self.data.forward();
        self.data.model_opt_mut().disableflags = saved;
    }

    /// Advances `n` physics steps with dm_control's legacy semantics: finish the pending
    /// step with `mj_step2`, take `n - 1` full steps, then `mj_step1` so that positions and
    /// velocities are current (RK4 takes `n` full steps first).
    pub fn step(&mut self, n: usize) {
        if self.model().opt().integrator == mjtIntegrator::mjINT_RK4 as i32 {
            for _ in 0..n {
                self.data.step();
            }
        } else {
            self.data.step2();
            for _ in 1..n {
                self.data.step();
            }
        }
        self.data.step1();
    }

    /// The full integration state (`mj_getState` with `mjSTATE_INTEGRATION`).
    pub fn state(&self) -> Vec<f64> {
        self.data
            .state(mjtState::mjSTATE_INTEGRATION as u32)
            .into_vec()
    }

    /// Restores a state from [`Physics::state`] and recomputes derived quantities.
    pub fn set_state(&mut self, state: &[f64]) -> Result<(), EnvError> {
        self.data
            .set_state(state, mjtState::mjSTATE_INTEGRATION as u32)
            .map_err(|e| EnvError::Physics {
                task: "model".into(),
                reason: format!("set_state: {e}"),
            })?;
        self.forward_without_actuation();
        Ok(())
    }

    /// True when any position or velocity is NaN or infinite.
    pub fn diverged(&self) -> bool {
        self.qpos()
            .iter()
            .chain(self.qvel())
            .any(|v| !v.is_finite())
    }
}
