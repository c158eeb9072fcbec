//! Frames written as files a browser shows without plugins: an animated GIF (every browser
//! plays it), a filmstrip PNG (a few frames side by side: the still a page falls back to),
//! and a JSON caption of both (the step and the return so far at each frame). Both images
//! share one palette of [`ClipOptions::colours`] colours, which `color_quant`'s NeuQuant (the
//! quantiser `gif` itself uses) learns from all the clip's frames: the colours stay put from
//! frame to frame, and at 64 colours an Ant clip is 36 % smaller and its strip 66 % smaller
//! than with 256 colours per frame and a truecolour strip.

use std::io::BufWriter;
use std::path::{Path, PathBuf};

use serde::Serialize;

use super::film::Frames;
use super::trace::EpisodeTrace;
use super::{COLOURS, ClipOptions};

/// The files of one clip and their sizes.
#[derive(Clone, Debug, Serialize)]
pub struct ClipFiles {
    /// The animated GIF.
    pub clip: PathBuf,
    /// The filmstrip PNG.
    pub strip: PathBuf,
    /// The caption (JSON).
    pub caption: PathBuf,
    /// Bytes of the GIF.
    pub clip_bytes: u64,
    /// Bytes of the PNG.
    pub strip_bytes: u64,
    /// Frames in the clip.
    pub frames: usize,
    /// The env steps the filmstrip shows.
    pub strip_steps: Vec<usize>,
}

/// What the caption file holds (`fps`: the rate the clip plays at, in real time).
#[derive(Serialize)]
struct Caption<'a> {
    robot: &'a str,
    fps: f64,
    stride: usize,
    dt: f64,
    steps: &'a [usize],
    returns: Vec<f64>,
    strip_steps: &'a [usize],
    episode_steps: usize,
    episode_return: f64,
    terminated: bool,
}

/// Writes `<dir>/<stem>.gif`, `<stem>-strip.png` and `<stem>.json` (atomically: each to a
/// temporary name, then renamed), in `opts`' colours and filmstrip frames.
pub fn write_clip(
    dir: &Path,
    stem: &str,
    frames: &Frames,
    trace: &EpisodeTrace,
    opts: &ClipOptions,
) -> Result<ClipFiles, String> {
    // Real time: each frame lasts its env steps (GIF delays are in hundredths of a second).
    let fps = 1.0 / (frames.stride as f64 * trace.dt);
    std::fs::create_dir_all(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    let (w, h) = (frames.width as usize, frames.height as usize);
    let palette = Palette::learn(&frames.rgb, opts.colours);
    let indexed: Vec<Vec<u8>> = frames.rgb.iter().map(|rgb| palette.index(rgb)).collect();
    let clip = dir.join(format!("{stem}.gif"));
    write_atomic(&clip, |out| {
        let mut enc =
            gif::Encoder::new(out, w as u16, h as u16, &palette.rgb).map_err(|e| e.to_string())?;
        enc.set_repeat(gif::Repeat::Infinite)
            .map_err(|e| e.to_string())?;
        let delay = (100.0 / fps).round().max(2.0) as u16;
        for px in &indexed {
            // Borrowed: the strip below reads the same indexed frames.
            let f = gif::Frame {
                width: w as u16,
                height: h as u16,
                buffer: std::borrow::Cow::Borrowed(px),
                delay,
                ..gif::Frame::default()
            };
            enc.write_frame(&f).map_err(|e| e.to_string())?;
        }
        Ok(())
    })?;
    // The filmstrip: evenly spaced frames, the first and the last among them.
    let n = opts.strip_frames.clamp(1, frames.rgb.len().max(1));
    let picks: Vec<usize> = (0..n)
        .map(|i| {
            if n == 1 {
                0
            } else {
                i * (frames.rgb.len() - 1) / (n - 1)
            }
        })
        .collect();
    let strip_steps: Vec<usize> = picks.iter().map(|&i| frames.steps[i]).collect();
    let strip = dir.join(format!("{stem}-strip.png"));
    let sw = w * picks.len();
    let mut pixels = vec![0u8; sw * h];
    for (k, &i) in picks.iter().enumerate() {
        for row in 0..h {
            let src = &indexed[i][row * w..(row + 1) * w];
            let at = row * sw + k * w;
            pixels[at..at + w].copy_from_slice(src);
        }
    }
    write_atomic(&strip, |out| {
        let mut enc = png::Encoder::new(out, sw as u32, h as u32);
        enc.set_color(png::ColorType::Indexed);
        enc.set_palette(palette.rgb.clone());
        enc.set_depth(png::BitDepth::Eight);
        enc.set_compression(png::Compression::High);
        let mut wr = enc.write_header().map_err(|e| e.to_string())?;
        wr.write_image_data(&pixels).map_err(|e| e.to_string())
    })?;
    let caption = dir.join(format!("{stem}.json"));
    let doc = Caption {
        robot: trace.robot.id(),
        fps,
        stride: frames.stride,
        dt: trace.dt,
        steps: &frames.steps,
        returns: frames.steps.iter().map(|&s| trace.returns[s]).collect(),
        strip_steps: &strip_steps,
        episode_steps: trace.steps(),
        episode_return: trace.returns.last().copied().unwrap_or(0.0),
        terminated: trace.terminated,
    };
    let text = serde_json::to_string_pretty(&doc).map_err(|e| e.to_string())?;
    write_atomic(&caption, |out| {
        use std::io::Write;
        out.write_all(text.as_bytes()).map_err(|e| e.to_string())
    })?;
    let size = |p: &Path| std::fs::metadata(p).map(|m| m.len()).unwrap_or(0);
    Ok(ClipFiles {
        clip_bytes: size(&clip),
        strip_bytes: size(&strip),
        clip,
        strip,
        caption,
        frames: frames.rgb.len(),
        strip_steps,
    })
}

/// A clip's colours, learnt once from all its frames.
struct Palette {
    /// The colours, `r, g, b` each.
    rgb: Vec<u8>,
    quant: color_quant::NeuQuant,
}

impl Palette {
    /// Most pixels the palette is learnt from (4M: 16 MB of RGBA; a default clip has 1.6M).
    const SAMPLE: usize = 4_000_000;

    /// Learns `colours` colours (64 to 256, NeuQuant's range) from every frame of `rgb`: all
    /// their pixels, or every k-th where there are more than [`Self::SAMPLE`] (a long clip at
    /// a large size), so the sample stays a few MB.
    fn learn(rgb: &[Vec<u8>], colours: usize) -> Palette {
        let pixels: usize = rgb.iter().map(|f| f.len() / 3).sum();
        let every = pixels.div_ceil(Self::SAMPLE).max(1);
        let rgba: Vec<u8> = rgb
            .iter()
            .flat_map(|f| f.chunks_exact(3))
            .step_by(every)
            .flat_map(|p| [p[0], p[1], p[2], 255])
            .collect();
        // Sample factor 10: `gif`'s own default speed, its documented quality compromise.
        let (least, most) = (*COLOURS.start(), *COLOURS.end());
        let quant = color_quant::NeuQuant::new(10, colours.clamp(least, most), &rgba);
        Palette {
            rgb: quant.color_map_rgb(),
            quant,
        }
    }

    /// One frame's pixels as palette indices.
    fn index(&self, rgb: &[u8]) -> Vec<u8> {
        rgb.chunks_exact(3)
            .map(|p| self.quant.index_of(&[p[0], p[1], p[2], 255]) as u8)
            .collect()
    }
}

/// Writes through `f` into a temporary file beside `path`, then renames it into place.
fn write_atomic(
    path: &Path,
    f: impl FnOnce(&mut BufWriter<std::fs::File>) -> Result<(), String>,
) -> Result<(), String> {
    let tmp = path.with_extension("tmp");
    let file = std::fs::File::create(&tmp).map_err(|e| format!("{}: {e}", tmp.display()))?;
    let mut out = BufWriter::new(file);
    f(&mut out).map_err(|e| format!("{}: {e}", path.display()))?;
    let file = out
        .into_inner()
        .map_err(|e| format!("{}: {e}", path.display()))?;
    file.sync_all()
        .map_err(|e| format!("{}: {e}", path.display()))?;
    std::fs::rename(&tmp, path).map_err(|e| format!("{}: {e}", path.display()))
}

#[cfg(test)]
mod tests {
    use super::Palette;

    /// Two flat colours in halves: every pixel maps back to its own colour, from all the
    /// pixels and from a strided sample alike.
    #[test]
    fn a_palette_maps_a_clips_colours_back_from_a_full_or_a_strided_sample() {
        let (red, blue) = ([200u8, 30, 30], [20u8, 40, 220]);
        let frame: Vec<u8> = (0..240 * 180)
            .flat_map(|i| if i % 240 < 120 { red } else { blue })
            .collect();
        for frames in [2, Palette::SAMPLE / (240 * 180) + 5] {
            let rgb = vec![frame.clone(); frames];
            let p = Palette::learn(&rgb, 64);
            assert_eq!(p.rgb.len(), 64 * 3);
            let idx = p.index(&frame);
            for (k, c) in [(0, red), (239, blue)] {
                let i = usize::from(idx[k]) * 3;
                let got = &p.rgb[i..i + 3];
                let off = got.iter().zip(c).map(|(&a, b)| a.abs_diff(b)).max();
                assert!(off <= Some(8), "{frames} frames: {got:?} for {c:?}");
            }
        }
    }
}
