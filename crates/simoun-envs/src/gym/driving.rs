//! The `driving` task: highway-env standing in for the paper's CARLA highway.
//!
//! Continuous `[thrust, steer]` (negative thrust brakes), 20 other vehicles, episodes of
//! 1,000 env steps, and the reward of Eq. 1 computed here from the ego vehicle's state
//! after each step:
//!
//! `r = v . u_highway * dt - w_c * impulse - w_s * |steer|`
//!
//! with `v` the ego velocity, `u_highway` the unit direction of its lane, `dt` the env
//! step (1 / policy frequency) and `impulse` CARLA's collision intensity, which
//! highway-env does not model: **[R]** we use `mass * speed` at the step a crash happens
//! (the momentum lost stopping), so `w_c = 1e-4` weighs it as the paper does in N s.
//!
//! The frame is highway-env's top-down view rendered to a wide 84x252 strip with the ego
//! car at 30% of the width, so it sees about 59 m ahead and 25 m behind across all lanes:
//! the closest highway-env has to CARLA's three roof cameras side by side (300 degrees
//! of view concatenated to 84x252).

use super::adapter::{FrameSource, GymConfig, GymEnv, ImageLayout};
use crate::{Env, EnvError, EnvSpec, Observation, Outcome, Pixels};
use pyo3::prelude::*;
use serde::{Deserialize, Serialize};

/// The task's name.
pub const DRIVING: &str = "driving";

/// The settings of the driving task (defaults follow the paper's CARLA setup).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct DrivingConfig {
    /// highway-env id.
    pub env_id: String,
    /// Other vehicles on the road.
    pub vehicles: usize,
    /// Lanes.
    pub lanes: usize,
    /// Env steps per episode (truncation).
    pub episode_steps: usize,
    /// Env steps per simulated second (`dt = 1 / policy_frequency`).
    pub policy_frequency: usize,
    /// Physics steps per simulated second.
    pub simulation_frequency: usize,
    /// Frame height.
    pub height: usize,
    /// Frame width.
    pub width: usize,
    /// Pixels per metre of the top-down view.
    pub scaling: f64,
    /// `w_c`, the weight of the collision impulse.
    pub collision_weight: f64,
    /// `w_s`, the weight of `|steer|`.
    pub steer_weight: f64,
    /// Mass (kg) that turns the crash speed into an impulse.
    pub vehicle_mass: f64,
}

impl Default for DrivingConfig {
    fn default() -> Self {
        Self {
            env_id: "highway-fast-v0".into(),
            vehicles: 20,
            lanes: 4,
            episode_steps: 1000,
            policy_frequency: 5,
            simulation_frequency: 10,
            height: 84,
            width: 252,
            scaling: 3.0,
            collision_weight: 1e-4,
            steer_weight: 1.0,
            vehicle_mass: 1500.0,
        }
    }
}

impl DrivingConfig {
    /// The env step in seconds.
    pub fn dt(&self) -> f64 {
        1.0 / self.policy_frequency as f64
    }

    /// The gymnasium config of the task (also used by the plain-Python benchmark).
    pub fn gym_config(&self) -> GymConfig {
        // highway-env truncates at `duration` seconds; ours truncates at exactly
        // `episode_steps`, so the env's own limit is set beyond it.
        let duration = (self.episode_steps + 10) as f64 * self.dt();
        GymConfig {
            name: DRIVING.into(),
            id: self.env_id.clone(),
            imports: vec!["highway_env".into()],
            kwargs: serde_json::json!({
                "render_mode": "rgb_array",
                "config": {
                    "action": {"type": "ContinuousAction"},
                    "observation": {"type": "Kinematics"},
                    "vehicles_count": self.vehicles,
                    "lanes_count": self.lanes,
                    "duration": duration,
                    "policy_frequency": self.policy_frequency,
                    "simulation_frequency": self.simulation_frequency,
                    "screen_width": self.width,
                    "screen_height": self.height,
                    "scaling": self.scaling,
                    "centering_position": [0.3, 0.5],
                    "offscreen_rendering": true,
                }
            }),
            frames: FrameSource::Render,
            layout: ImageLayout::Hwc,
            height: self.height,
            width: self.width,
            max_episode_steps: self.episode_steps,
            allow_blank_frames: false,
        }
    }

    /// Eq. 1 for the state after a step and the steering value applied in it.
    pub fn reward(&self, ego: &EgoState, steer: f32) -> f64 {
        self.progress(ego)
            - self.collision_weight * self.impulse(ego)
            - self.steer_weight * f64::from(steer.abs())
    }

    /// Eq. 1's first term: the distance along the road in this step, m.
    pub fn progress(&self, ego: &EgoState) -> f64 {
        (ego.velocity[0] * ego.lane_direction[0] + ego.velocity[1] * ego.lane_direction[1])
            * self.dt()
    }

    /// The collision impulse of this step (0 unless crashed).
    pub fn impulse(&self, ego: &EgoState) -> f64 {
        if ego.crashed {
            self.vehicle_mass * ego.speed.abs()
        } else {
            0.0
        }
    }
}

/// The ego vehicle after a step, as Eq. 1 reads it.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct EgoState {
    /// Velocity (m/s) in world coordinates.
    pub velocity: [f64; 2],
    /// Unit direction of the ego's lane at its position.
    pub lane_direction: [f64; 2],
    /// Whether it has crashed.
    pub crashed: bool,
    /// Speed (m/s).
    pub speed: f64,
    /// Position (m).
    pub position: [f64; 2],
}

/// Table 2's measures of one episode, summed over its env steps.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct DrivingMeasures {
    /// Distance travelled along the road, m: the sum of `v . u_highway * dt`.
    pub distance_m: f64,
    /// Crash intensity: the sum of the collision impulse (`mass * speed` at each crashed
    /// step, kg m/s), the term Eq. 1 weights by `collision_weight`.
    pub crash_intensity: f64,
    /// Sum of `|steer|` (steer in [-1, 1]).
    pub steer: f64,
    /// Sum of the brake (`max(0, -thrust)`, thrust in [-1, 1]).
    pub brake: f64,
    /// Env steps.
    pub steps: u64,
}

impl DrivingMeasures {
    /// As `eval.csv` logs them: distance (m), crash intensity, and the average steer and
    /// brake in % of their range's magnitude.
    pub fn named(&self) -> Vec<(&'static str, f64)> {
        let per_step = |sum: f64| 100.0 * sum / self.steps.max(1) as f64;
        vec![
            ("distance_m", self.distance_m),
            ("crash_intensity", self.crash_intensity),
            ("steer_pct", per_step(self.steer)),
            ("brake_pct", per_step(self.brake)),
        ]
    }
}

/// highway-env with the paper's action, episode length and reward.
#[derive(Debug)]
pub struct DrivingEnv {
    gym: GymEnv,
    config: DrivingConfig,
    ego: EgoState,
    measures: DrivingMeasures,
}

impl DrivingEnv {
    /// Makes the task.
    pub fn new(config: DrivingConfig) -> Result<Self, EnvError> {
        if config.policy_frequency == 0 || config.simulation_frequency < config.policy_frequency {
            return Err(EnvError::Gym {
                task: DRIVING.into(),
                reason: format!(
                    "policy_frequency must be >= 1 and <= simulation_frequency, got {} and {}",
                    config.policy_frequency, config.simulation_frequency
                ),
            });
        }
        let gym = GymEnv::new(config.gym_config())?;
        Ok(Self {
            gym,
            config,
            ego: EgoState::default(),
            measures: DrivingMeasures::default(),
        })
    }

    /// The settings.
    pub fn config(&self) -> &DrivingConfig {
        &self.config
    }

    /// The measures of the episode so far.
    pub fn measures(&self) -> DrivingMeasures {
        self.measures
    }

    /// The ego state after the last step (or reset), as the reward read it.
    pub fn ego(&self) -> EgoState {
        self.ego
    }

    /// Reads the ego state from the simulator now.
    pub fn read_ego(&self) -> Result<EgoState, EnvError> {
        let v: Vec<f64> = self.gym.with_python("reading the ego state", |env, b| {
            b.call_method1("driving_state", (env,))?.extract()
        })?;
        Ok(EgoState {
            velocity: [v[0], v[1]],
            lane_direction: [v[2], v[3]],
            crashed: v[4] != 0.0,
            speed: v[5],
            position: [v[6], v[7]],
        })
    }
}

impl Env for DrivingEnv {
    fn spec(&self) -> &EnvSpec {
        self.gym.spec()
    }

    fn reset(&mut self, seed: Option<u64>) -> Result<Observation, EnvError> {
        let obs = self.gym.reset(seed)?;
        self.ego = self.read_ego()?;
        self.measures = DrivingMeasures::default();
        Ok(obs)
    }

    fn act(&mut self, action: &[f32]) -> Result<Outcome, EnvError> {
        let outcome = self.gym.act(action)?;
        self.ego = self.read_ego()?;
        let m = &mut self.measures;
        m.distance_m += self.config.progress(&self.ego);
        m.crash_intensity += self.config.impulse(&self.ego);
        m.steer += f64::from(action[1].clamp(-1.0, 1.0).abs());
        m.brake += f64::from((-action[0]).clamp(0.0, 1.0));
        m.steps += 1;
        Ok(Outcome {
            reward: self.config.reward(&self.ego, action[1]),
            ..outcome
        })
    }

    fn observe(&mut self) -> Result<Observation, EnvError> {
        self.gym.observe()
    }

    fn render(&mut self) -> Result<Pixels, EnvError> {
        self.gym.render()
    }

    fn episode_measures(&self) -> Vec<(&'static str, f64)> {
        self.measures.named()
    }
}
