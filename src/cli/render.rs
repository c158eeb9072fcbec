//! `wsrl render RUN`: one episode of a run's policy as a clip (animated GIF), a filmstrip
//! (PNG) and its caption (JSON), from MuJoCo's own renderer. The episode is the first of the
//! run's last recorded evaluation, so its return is the recorded one.

use std::path::PathBuf;

use clap::Args;

use super::CliError;
use crate::render::{self, ClipOptions};

/// Arguments of `wsrl render`.
#[derive(Debug, Args)]
pub struct RenderArgs {
    /// The run's folder: `<store or packed folder>/<cell>/seed-<i>`.
    pub run: PathBuf,
    /// Where the files go (`gait.gif`, `gait-strip.png`, `gait.json`).
    #[arg(long, default_value = "gait")]
    pub out: PathBuf,
    /// Seconds of the episode filmed, from its start.
    #[arg(long, default_value_t = ClipOptions::default().seconds)]
    pub seconds: f64,
    /// Frames per second.
    #[arg(long, default_value_t = ClipOptions::default().fps)]
    pub fps: f64,
    /// Frame width (pixels).
    #[arg(long, default_value_t = ClipOptions::default().width)]
    pub width: u32,
    /// Frame height (pixels).
    #[arg(long, default_value_t = ClipOptions::default().height)]
    pub height: u32,
    /// Colours of the clip's palette (64 to 256; more is larger and finer).
    #[arg(long, default_value_t = ClipOptions::default().colours)]
    pub colours: usize,
}

/// Runs `wsrl render`.
pub fn run(args: RenderArgs) -> Result<i32, CliError> {
    for (name, v) in [("--seconds", args.seconds), ("--fps", args.fps)] {
        if !(v.is_finite() && v > 0.0) {
            return Err(CliError::bad_input(format!("{name} {v}: must be positive")));
        }
    }
    if args.width == 0 || args.height == 0 || args.width > 1920 || args.height > 1080 {
        return Err(CliError::bad_input(format!(
            "--width {} --height {}: each must be 1 to 1920 x 1080 (MuJoCo's offscreen buffer)",
            args.width, args.height
        )));
    }
    if !render::COLOURS.contains(&args.colours) {
        return Err(CliError::bad_input(format!(
            "--colours {}: must be {} to {} (a GIF palette, NeuQuant's range)",
            args.colours,
            render::COLOURS.start(),
            render::COLOURS.end()
        )));
    }
    let super::play::OpenedRun {
        manifest: m,
        policy: p,
        ..
    } = super::play::open_run(&args.run, "to render")?;
    let opts = ClipOptions {
        width: args.width,
        height: args.height,
        fps: args.fps,
        seconds: args.seconds,
        colours: args.colours,
        ..ClipOptions::default()
    };
    let started = std::time::Instant::now();
    let trace =
        render::record(&p, &m.cell.physics, crate::env::TIME_LIMIT).map_err(CliError::other)?;
    let frames = render::film(&trace, &opts).map_err(CliError::other)?;
    let files =
        render::write_clip(&args.out, "gait", &frames, &trace, &opts).map_err(CliError::other)?;
    println!(
        "{} {} seed index {} at epoch {}: episode of {} steps, return {:.1}{}",
        p.robot.id(),
        p.arch.id(),
        m.seed_index,
        p.epoch,
        trace.steps(),
        trace.returns.last().copied().unwrap_or(0.0),
        if trace.terminated {
            " (ended by the task's termination rule)"
        } else {
            ""
        }
    );
    println!(
        "clip: {} ({} frames, {}x{} at {:.1} fps, real time, {})",
        files.clip.display(),
        files.frames,
        opts.width,
        opts.height,
        1.0 / (frames.stride as f64 * trace.dt),
        super::store::human_bytes(files.clip_bytes)
    );
    println!(
        "filmstrip: {} (steps {:?}, {})",
        files.strip.display(),
        files.strip_steps,
        super::store::human_bytes(files.strip_bytes)
    );
    println!(
        "caption: {}; {:.1} s",
        files.caption.display(),
        started.elapsed().as_secs_f64()
    );
    Ok(0)
}
