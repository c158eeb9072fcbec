//! The frames of an episode, from MuJoCo's own renderer (`mjr_render` through mujoco-rs's
//! offscreen `MjRenderer`, an EGL context on the first device that opens one: Mesa's
//! software device on a machine without a GPU). Only this file touches OpenGL.

use super::ClipOptions;
use super::trace::EpisodeTrace;

/// Rendered RGB frames (`width × height × 3` bytes each, top row first) and the env step
/// each shows.
#[derive(Clone, Debug, Default)]
pub struct Frames {
    /// Frame width.
    pub width: u32,
    /// Frame height.
    pub height: u32,
    /// One RGB buffer per frame.
    pub rgb: Vec<Vec<u8>>,
    /// The env step (index into the trace) of each frame.
    pub steps: Vec<usize>,
    /// Env steps between frames.
    pub stride: usize,
}

/// Why no frames were rendered.
#[derive(Debug, thiserror::Error)]
pub enum RenderError {
    /// No OpenGL context could be opened (no EGL library, device or driver).
    #[error(
        "no offscreen OpenGL context ({0}): rendering needs EGL and Mesa's drivers; on Debian \
         or Ubuntu `apt-get install libegl1 libegl-mesa0 libgl1-mesa-dri` (a GPU-less machine \
         renders on Mesa's software device)"
    )]
    NoContext(String),
    /// This binary was built without the `render` feature.
    #[error(
        "this wsrl was built without its renderer (cargo feature `render`, on by default): \
         rebuild with `cargo build --release --features render`"
    )]
    NotBuilt,
    /// The model file would not load.
    #[error("{path}: {reason}")]
    Model {
        /// The MJCF file.
        path: String,
        /// What MuJoCo said.
        reason: String,
    },
    /// Rendering a frame failed.
    #[error("rendering failed: {0}")]
    Frame(String),
}

/// Renders `trace` as `opts` asks: every `stride`-th state of its first `opts.seconds`, the
/// stride the fewest env steps that keep to at most `opts.fps` frames a second (the clip
/// plays in real time at `1 / (stride * dt)` frames a second).
pub fn film(trace: &EpisodeTrace, opts: &ClipOptions) -> Result<Frames, RenderError> {
    let stride = ((1.0 / (opts.fps * trace.dt) - 1e-9).ceil() as usize).max(1);
    let last = ((opts.seconds / trace.dt).round() as usize).min(trace.steps());
    let steps: Vec<usize> = (0..=last).step_by(stride).collect();
    let rgb = gl::render(trace, &steps, opts)?;
    Ok(Frames {
        width: opts.width,
        height: opts.height,
        rgb,
        steps,
        stride,
    })
}

#[cfg(feature = "render")]
mod gl {
    use mujoco_rs::prelude::{MjData, MjModel, MjvCamera};
    use mujoco_rs::renderer::MjRenderer;

    use super::super::camera::camera_for;
    use super::{ClipOptions, EpisodeTrace, RenderError};
    use crate::env::assets_dir;

    pub(super) fn render(
        trace: &EpisodeTrace,
        steps: &[usize],
        opts: &ClipOptions,
    ) -> Result<Vec<Vec<u8>>, RenderError> {
        let path = assets_dir().join(trace.robot.model_file());
        let model = MjModel::from_xml(&path).map_err(|e| RenderError::Model {
            path: path.display().to_string(),
            reason: format!("{e:?}"),
        })?;
        let setup = camera_for(trace.robot);
        let mut camera = MjvCamera::new_tracking(setup.body);
        camera.distance = model.ffi().stat.extent * setup.distance_of_extent;
        camera.elevation = setup.elevation;
        camera.azimuth = setup.azimuth;
        let mut renderer = MjRenderer::builder()
            .width(opts.width)
            .height(opts.height)
            .camera(camera)
            .build(&model)
            .map_err(|e| RenderError::NoContext(e.to_string()))?;
        let mut data = MjData::new(&model);
        let mut frames = Vec::with_capacity(steps.len());
        for &s in steps {
            data.qpos_mut().copy_from_slice(&trace.qpos[s]);
            data.forward();
            renderer
                .sync_data(&mut data)
                .map_err(|e| RenderError::Frame(format!("{e:?}")))?;
            renderer
                .render()
                .map_err(|e| RenderError::Frame(format!("{e:?}")))?;
            let rgb = renderer
                .rgb_flat()
                .ok_or_else(|| RenderError::Frame("no RGB buffer".into()))?;
            frames.push(rgb.to_vec());
        }
        Ok(frames)
    }
}

#[cfg(not(feature = "render"))]
mod gl {
    use super::{ClipOptions, EpisodeTrace, RenderError};

    pub(super) fn render(
        _trace: &EpisodeTrace,
        _steps: &[usize],
        _opts: &ClipOptions,
    ) -> Result<Vec<Vec<u8>>, RenderError> {
        Err(RenderError::NotBuilt)
    }
}
