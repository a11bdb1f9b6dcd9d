//! Appends each frame's optical flow from the frame before it, as two byte planes, so that
//! the flow is computed once per frame when the frame is made, and is stored, stacked and
//! replayed with it.

use crate::optical_flow::{FarnebackParams, FlowField, GreyImage, farneback, flow_planes};
use crate::{Env, EnvError, EnvSpec, Observation, ObservationKind, Outcome, Pixels};

/// Turns single RGB frames `[3, H, W]` into `[5, H, W]`: the RGB planes, then the
/// Farnebäck flow's `dx` and `dy` from the previous frame of the episode
/// ([`crate::optical_flow::planes`]' bytes). An episode's first frame has zero flow. Put it
/// below [`crate::wrappers::FrameStack`] and above everything that changes the frames
/// (action repeat, backgrounds, weather), so that the flow is that of what the agent sees
/// between two of its steps.
pub struct OpticalFlowPlanes<E: Env> {
    inner: E,
    params: FarnebackParams,
    spec: EnvSpec,
    previous: Option<GreyImage>,
    current: Option<Pixels>,
}

impl<E: Env> OpticalFlowPlanes<E> {
    /// Wraps an environment of single RGB frames.
    pub fn new(inner: E, params: FarnebackParams) -> Result<Self, EnvError> {
        let ObservationKind::Pixels {
            frames: 1,
            channels: 3,
            height,
            width,
        } = inner.spec().observation
        else {
            return Err(EnvError::InvalidOption {
                option: "optical_flow",
                reason: "the wrapped environment must produce single RGB frames".into(),
            });
        };
        let mut spec = inner.spec().clone();
        spec.observation = ObservationKind::Pixels {
            frames: 1,
            channels: 5,
            height,
            width,
        };
        Ok(Self {
            inner,
            params,
            spec,
            previous: None,
            current: None,
        })
    }

    /// The frame with its flow planes appended, remembering its grey image for the next.
    fn with_flow(&mut self, obs: Observation, first: bool) -> Pixels {
        let Observation::Pixels(rgb) = obs else {
            unreachable!("checked pixel observations at construction")
        };
        let (w, h) = (rgb.width, rgb.height);
        let grey = GreyImage::from_bytes(&GreyImage::grey_bytes_of_rgb(&rgb.data, w, h), w, h);
        let flow = match (&self.previous, first) {
            (Some(previous), false) => farneback(previous, &grey, &self.params),
            _ => FlowField::zeros(w, h),
        };
        self.previous = Some(grey);
        let mut data = rgb.data;
        data.extend_from_slice(&flow_planes(&flow));
        Pixels {
            frames: 1,
            channels: 5,
            height: h,
            width: w,
            data,
        }
    }

    fn current(&self) -> Result<Observation, EnvError> {
        self.current
            .clone()
            .map(Observation::Pixels)
            .ok_or_else(|| EnvError::NeedsReset {
                task: self.spec.name.clone(),
            })
    }
}

impl<E: Env> Env for OpticalFlowPlanes<E> {
    fn spec(&self) -> &EnvSpec {
        &self.spec
    }

    fn reset(&mut self, seed: Option<u64>) -> Result<Observation, EnvError> {
        let obs = self.inner.reset(seed)?;
        self.current = Some(self.with_flow(obs, true));
        self.current()
    }

    /// Steps and computes the new frame's flow at once, whether or not the caller
    /// observes: the next frame's flow needs this one.
    fn act(&mut self, action: &[f32]) -> Result<Outcome, EnvError> {
        let outcome = self.inner.act(action)?;
        let obs = self.inner.observe()?;
        self.current = Some(self.with_flow(obs, false));
        Ok(outcome)
    }

    fn observe(&mut self) -> Result<Observation, EnvError> {
        self.current()
    }

    fn render(&mut self) -> Result<Pixels, EnvError> {
        self.inner.render()
    }

    fn episode_measures(&self) -> Vec<(&'static str, f64)> {
        self.inner.episode_measures()
    }
}
