//! Headless rendering of a task's camera at dm_control's visual quality.

use super::Physics;
use crate::{EnvError, Pixels};
use mujoco_rs::prelude::*;
use mujoco_rs::renderer::MjRenderer;
use std::mem::ManuallyDrop;
use std::sync::{Mutex, MutexGuard, PoisonError};

/// Serialises every OpenGL call of the process's cameras: contexts made, frames drawn,
/// textures uploaded, contexts freed. GL drivers differ in how independent contexts on
/// several threads are (Mesa's llvmpipe, the headless EGL device of CPU machines, shares
/// one rasteriser among them), and a test process once died of SIGSEGV with renderers
/// of several threads in flight. One render at a time still uses all of llvmpipe's
/// rasteriser threads, and a training process renders from one thread anyway.
static GL: Mutex<()> = Mutex::new(());

/// Holds [`GL`]; a panic in another camera's GL call leaves no state to protect, so a
/// poisoned lock is taken as it is.
fn gl_lock() -> MutexGuard<'static, ()> {
    GL.lock().unwrap_or_else(PoisonError::into_inner)
}

/// How frames are rendered.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum RenderQuality {
    /// The model's own visual settings, as dm_control renders them (shadows, 4x MSAA):
    /// what published scores used.
    #[default]
    Dmc,
    /// Shadows and multisampling off: about 20x cheaper on a software renderer, and
    /// visibly different from dm_control's frames. For quick experiments only.
    Fast,
}

/// An offscreen renderer for one camera, producing `render_size` square images center
/// cropped to `crop_size`, channel-first.
pub struct Camera {
    /// Dropped by hand, under [`GL`].
    renderer: ManuallyDrop<MjRenderer>,
    render_size: usize,
    crop_size: usize,
}

impl Camera {
    /// Creates the GL context and scene for `physics`' model.
    pub fn new(
        physics: &mut Physics,
        camera_id: usize,
        render_size: usize,
        crop_size: usize,
        quality: RenderQuality,
    ) -> Result<Self, EnvError> {
        if crop_size == 0 || crop_size > render_size {
            return Err(EnvError::InvalidOption {
                option: "frame_size",
                reason: format!("must be in 1..={render_size} (the render size), got {crop_size}"),
            });
        }
        let ncam = physics.model().ffi().ncam as usize;
        if camera_id >= ncam {
            return Err(EnvError::InvalidOption {
                option: "camera",
                reason: format!("the model has {ncam} cameras, got id {camera_id}"),
            });
        }
        let model = physics.model_mut();
        let global = &mut model.vis_mut().global;
        global.offwidth = global.offwidth.max(render_size as i32);
        global.offheight = global.offheight.max(render_size as i32);
        if quality == RenderQuality::Fast {
            model.vis_mut().quality.shadowsize = 0;
            model.vis_mut().quality.offsamples = 0;
        }
        let gl = gl_lock();
        let renderer = MjRenderer::builder()
            .width(render_size as u32)
            .height(render_size as u32)
            .camera(MjvCamera::new_fixed(camera_id))
            .build(physics.model())
            .map_err(|e| EnvError::Rendering {
                reason: format!("{e:?}"),
            })?;
        drop(gl);
        Ok(Self {
            renderer: ManuallyDrop::new(renderer),
            render_size,
            crop_size,
        })
    }

    /// Renders the full `render_size` image, HWC, top row first.
    pub fn render_full(&mut self, physics: &mut Physics) -> Result<Vec<u8>, EnvError> {
        let map = |e: mujoco_rs::renderer::RendererError| EnvError::Rendering {
            reason: format!("{e:?}"),
        };
        let _gl = gl_lock();
        self.renderer.sync_data(physics.data_mut()).map_err(map)?;
        self.renderer.render().map_err(map)?;
        Ok(self
            .renderer
            .rgb_flat()
            .ok_or_else(|| EnvError::Rendering {
                reason: "RGB output disabled".into(),
            })?
            .to_vec())
    }

    /// Uploads the textures of `model` (same layout as the task's, other colours) so that
    /// later frames show them.
    pub fn upload_textures(&self, model: &MjModel) -> Result<(), EnvError> {
        let _gl = gl_lock();
        self.renderer
            .update_textures_from(model)
            .map_err(|e| EnvError::Rendering {
                reason: format!("uploading textures: {e:?}"),
            })
    }

    /// Renders and center-crops to one channel-first frame.
    pub fn render(&mut self, physics: &mut Physics) -> Result<Pixels, EnvError> {
        let full = self.render_full(physics)?;
        Ok(crop_to_chw(&full, self.render_size, self.crop_size))
    }
}

/// Frees the GL context under [`GL`], like every other GL call.
impl Drop for Camera {
    fn drop(&mut self) {
        let _gl = gl_lock();
        // SAFETY: `renderer` is dropped once, here, and never used after.
        unsafe { ManuallyDrop::drop(&mut self.renderer) }
    }
}

/// Center-crops a square HWC image (CURL's `center_crop_image`) into a CHW frame.
pub fn crop_to_chw(hwc: &[u8], size: usize, crop: usize) -> Pixels {
    let top = (size - crop) / 2;
    let mut data = vec![0u8; 3 * crop * crop];
    for y in 0..crop {
        let row = &hwc[((top + y) * size + top) * 3..((top + y) * size + top + crop) * 3];
        for (x, px) in row.chunks_exact(3).enumerate() {
            for c in 0..3 {
                data[(c * crop + y) * crop + x] = px[c];
            }
        }
    }
    Pixels {
        frames: 1,
        channels: 3,
        height: crop,
        width: crop,
        data,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn crop_takes_the_center_and_moves_channels_first() {
        let size = 4;
        let hwc: Vec<u8> = (0..size * size * 3).map(|i| i as u8).collect();
        let p = crop_to_chw(&hwc, size, 2);
        // Pixel (y=1, x=1) of the source is the crop's (0, 0).
        let src = |y: usize, x: usize, c: usize| hwc[(y * size + x) * 3 + c];
        assert_eq!(p.data[0], src(1, 1, 0));
        assert_eq!(p.data[4], src(1, 1, 1));
        assert_eq!(p.data[8 + 3], src(2, 2, 2));
    }
}
