//! The colours DMControl-GB changes: the skybox, the floor grid and the agent's `self`
//! material, set on a running task without rebuilding its physics.
//!
//! A colour change of a builtin texture needs MuJoCo's texture generator, so the task's
//! spec is kept, edited and compiled, and only the textures of the compiled model are
//! uploaded to the renderer; the `self` colour is a material value of the live model.

use super::{Camera, Physics};
use crate::EnvError;
use mujoco_rs::prelude::*;
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// An RGB colour, each channel in `[0, 1]`.
pub type Rgb = [f64; 3];

/// Colours of one scene setting, named as in DMControl-GB's `setting_kwargs`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Appearance {
    /// The skybox gradient's first colour (`skybox_rgb`).
    pub skybox_rgb: Rgb,
    /// The skybox gradient's second colour (`skybox_rgb2`).
    pub skybox_rgb2: Rgb,
    /// The colour of the skybox's random dots (`skybox_markrgb`).
    pub skybox_markrgb: Rgb,
    /// The floor checker's first colour (`grid_rgb1`).
    pub grid_rgb1: Rgb,
    /// The floor checker's second colour (`grid_rgb2`).
    pub grid_rgb2: Rgb,
    /// The colour of the floor grid's edge lines (`grid_markrgb`).
    pub grid_markrgb: Rgb,
    /// The agent's `self` material (`self_rgb`, opaque).
    pub self_rgb: Rgb,
}

/// The key colour of the green screen, (0.2, 0.8, 0.2) as in DMControl-GB.
pub const GREEN_SCREEN: Rgb = [0.2, 0.8, 0.2];

/// Settings in each colour set (DMControl-GB asks for at least 100).
pub const COLOR_SET_SIZE: usize = 100;

/// Half-width of the per-channel change around dm_control's colours in the easy set.
pub const EASY_COLOR_RANGE: f64 = 0.15;

impl Appearance {
    /// dm_control's own colours (`common/skybox.xml`, `common/materials.xml`).
    pub const DMC: Self = Self {
        skybox_rgb: [0.4, 0.6, 0.8],
        skybox_rgb2: [0.0, 0.0, 0.0],
        skybox_markrgb: [1.0, 1.0, 1.0],
        grid_rgb1: [0.1, 0.2, 0.3],
        grid_rgb2: [0.2, 0.3, 0.4],
        grid_markrgb: [0.2, 0.3, 0.4],
        self_rgb: [0.7, 0.5, 0.3],
    };

    /// The green screen of the video modes: the skybox in the key colour, and the floor
    /// too when `floor` (video-hard).
    pub fn green_screen(floor: bool) -> Self {
        let mut a = Self::DMC;
        a.skybox_rgb = GREEN_SCREEN;
        a.skybox_rgb2 = GREEN_SCREEN;
        a.skybox_markrgb = GREEN_SCREEN;
        if floor {
            a.grid_rgb1 = GREEN_SCREEN;
            a.grid_rgb2 = GREEN_SCREEN;
            a.grid_markrgb = GREEN_SCREEN;
        }
        a
    }

    /// The fixed set of [`COLOR_SET_SIZE`] settings of a colour mode, the same on every
    /// machine: easy moves each channel of each of dm_control's colours uniformly within
    /// ±[`EASY_COLOR_RANGE`] (clipped to `[0, 1]`); hard draws every channel uniformly in
    /// `[0, 1]`. A chosen range, documented in docs/envs.md ([R]).
    pub fn color_set(hard: bool) -> Vec<Self> {
        let mut rng = StdRng::seed_from_u64(if hard { 0x0C01_04A2 } else { 0x0C01_0EA5 });
        (0..COLOR_SET_SIZE)
            .map(|_| {
                let mut draw = |base: Rgb| -> Rgb {
                    base.map(|b| {
                        if hard {
                            rng.random::<f64>()
                        } else {
                            (b + rng.random_range(-EASY_COLOR_RANGE..=EASY_COLOR_RANGE))
                                .clamp(0.0, 1.0)
                        }
                    })
                };
                let d = Self::DMC;
                Self {
                    skybox_rgb: draw(d.skybox_rgb),
                    skybox_rgb2: draw(d.skybox_rgb2),
                    skybox_markrgb: draw(d.skybox_markrgb),
                    grid_rgb1: draw(d.grid_rgb1),
                    grid_rgb2: draw(d.grid_rgb2),
                    grid_markrgb: draw(d.grid_markrgb),
                    self_rgb: draw(d.self_rgb),
                }
            })
            .collect()
    }
}

/// Which colours a task's scene has, per episode.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum SceneColors {
    /// dm_control's own colours.
    #[default]
    Dmc,
    /// The green screen of the video modes (the floor too when `floor`).
    GreenScreen {
        /// Key the floor as well (video-hard).
        floor: bool,
    },
    /// A setting of [`Appearance::color_set`] drawn anew each episode from `seed` and the
    /// episode's reset seed (its index when reset without one).
    Random {
        /// The hard set rather than the easy one.
        hard: bool,
        /// The stream's seed (the run seed), so training and evaluation episodes with the
        /// same reset seeds see the same colours.
        seed: u64,
    },
}

/// The index into a colour set of the episode with key `episode_key`
/// ([`crate::episode_key`]).
pub(super) fn color_index(episode_key: u64) -> usize {
    (StdRng::seed_from_u64(episode_key).random::<u64>() % COLOR_SET_SIZE as u64) as usize
}

/// Applies [`Appearance`]s to one task: its spec, kept to regenerate the textures.
pub(super) struct Recolorer {
    spec: MjSpec,
    self_material: Option<usize>,
    current: Appearance,
    path: std::path::PathBuf,
}

impl Recolorer {
    /// Parses the task's XML again (the live model cannot regenerate builtin textures).
    pub(super) fn new(xml: &Path, physics: &Physics) -> Result<Self, EnvError> {
        let spec = MjSpec::from_xml(xml).map_err(|e| EnvError::Model {
            path: xml.to_path_buf(),
            reason: e.to_string(),
        })?;
        for name in ["skybox", "grid"] {
            if spec.texture(name).is_none() {
                return Err(EnvError::Model {
                    path: xml.to_path_buf(),
                    reason: format!(
                        "no `{name}` texture: the colour and video modes need dm_control's common/skybox.xml and common/materials.xml"
                    ),
                });
            }
        }
        let self_material = physics
            .model()
            .name_to_id(MjtObjBase::mjOBJ_MATERIAL, "self");
        Ok(Self {
            spec,
            self_material,
            current: Appearance::DMC,
            path: xml.to_path_buf(),
        })
    }

    /// Sets `appearance` on the live model and the renderer (nothing when already set).
    pub(super) fn apply(
        &mut self,
        appearance: &Appearance,
        physics: &mut Physics,
        camera: &mut Camera,
    ) -> Result<(), EnvError> {
        if *appearance == self.current {
            return Ok(());
        }
        let textures = [
            (
                "skybox",
                [
                    appearance.skybox_rgb,
                    appearance.skybox_rgb2,
                    appearance.skybox_markrgb,
                ],
            ),
            (
                "grid",
                [
                    appearance.grid_rgb1,
                    appearance.grid_rgb2,
                    appearance.grid_markrgb,
                ],
            ),
        ];
        for (name, [rgb1, rgb2, mark]) in textures {
            let texture = self
                .spec
                .texture_mut(name)
                .expect("checked when the recolorer was made");
            *texture.rgb1_mut() = rgb1;
            *texture.rgb2_mut() = rgb2;
            *texture.markrgb_mut() = mark;
        }
        let compiled = self.spec.compile().map_err(|e| EnvError::Model {
            path: self.path.clone(),
            reason: format!("recompiling with new colours: {e}"),
        })?;
        camera.upload_textures(&compiled)?;
        if let Some(m) = self.self_material {
            let [r, g, b] = appearance.self_rgb.map(|c| c as f32);
            physics.model_mut().mat_rgba_mut()[m] = [r, g, b, 1.0];
        }
        self.current = *appearance;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn colour_sets_are_fixed_in_range_and_easy_stays_near_the_defaults() {
        let easy = Appearance::color_set(false);
        let hard = Appearance::color_set(true);
        assert_eq!(easy.len(), COLOR_SET_SIZE);
        assert_eq!(easy, Appearance::color_set(false));
        assert_ne!(easy, hard);
        for a in &easy {
            for (c, d) in a.grid_rgb1.iter().zip(Appearance::DMC.grid_rgb1) {
                assert!((c - d).abs() <= EASY_COLOR_RANGE + 1e-12);
            }
        }
        let far = hard
            .iter()
            .filter(|a| (a.self_rgb[0] - Appearance::DMC.self_rgb[0]).abs() > EASY_COLOR_RANGE)
            .count();
        assert!(
            far > 50,
            "hard colours should range widely, {far} of 100 did"
        );
        assert!(
            hard.iter()
                .all(|a| a.skybox_rgb.iter().all(|c| (0.0..=1.0).contains(c)))
        );
    }
}
