//! Gaits: one episode of a trained policy, recorded state by state ([`trace`]), filmed with
//! MuJoCo's own offscreen renderer on EGL ([`film`]) into a clip a browser plays and a
//! filmstrip still ([`encode`]), and the joint angles of its equal limbs, which the report's
//! coordination plots draw. The episode is the first of the run's last recorded evaluation,
//! so the clip's return is a recorded one.
//!
//! Rendering is apart from simulation: the trace is taken on the evaluation env (the bits
//! of training), and the renderer only poses a second copy of the model at each recorded
//! `qpos`. Without EGL (or in a build without the `render` feature) [`film`] says what is
//! missing and the rest of the report goes on.

pub mod camera;
pub mod encode;
pub mod film;
pub mod gallery;
pub mod trace;

pub use encode::{ClipFiles, write_clip};
pub use film::{Frames, RenderError, film};
pub use trace::{EpisodeTrace, LimbSeries, record};

/// The palette sizes a clip may have: a GIF holds at most 256 colours, and NeuQuant wants 64
/// or more.
pub const COLOURS: std::ops::RangeInclusive<usize> = 64..=256;

/// What a clip is made of: its size, frame rate and length.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ClipOptions {
    /// Frame width in pixels.
    pub width: u32,
    /// Frame height in pixels.
    pub height: u32,
    /// At most this many frames a second (the clip plays in real time: every k-th env step).
    pub fps: f64,
    /// Seconds of the episode filmed, from its start.
    pub seconds: f64,
    /// Frames in the filmstrip still.
    pub strip_frames: usize,
    /// Colours of the palette the clip and its filmstrip share (within [`COLOURS`]).
    pub colours: usize,
}

impl Default for ClipOptions {
    fn default() -> Self {
        ClipOptions {
            width: 240,
            height: 180,
            fps: 12.0,
            seconds: 3.0,
            strip_frames: 6,
            colours: 64,
        }
    }
}
