//! The report's gaits: for each cell of ours, the final policy of its median seed (by final
//! return), and every seed the audit calls collapsed or diverged, traced (the joint angles
//! of the equal limbs) and, where a renderer opens, filmed into `<report>/gaits/`.

use std::path::{Path, PathBuf};
use std::time::Instant;

use serde::Serialize;

use super::ClipOptions;
use super::encode::{ClipFiles, write_clip};
use super::film::film;
use super::trace::{LimbSeries, record};
use crate::analysis::{Analysis, Source, Verdict};
use crate::arch::Arch;
use crate::env::{Robot, TIME_LIMIT};
use crate::store::{POLICY_FILE, Store, policy};

/// Seconds of limb angles the coordination plots draw.
pub const COORDINATION_SECONDS: f64 = 3.0;

/// Why a seed is in the gallery.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum GaitRole {
    /// The cell's median seed by final return (the lower of the middle two).
    Median,
    /// A seed the audit calls collapsed or diverged.
    Failing,
}

/// One seed's gait.
#[derive(Clone, Debug, Serialize)]
pub struct Gait {
    /// The cell (12-character hash prefix).
    pub cell: String,
    /// The robot.
    pub env: Robot,
    /// The architecture.
    pub arch: Arch,
    /// Seed index.
    pub seed: u32,
    /// `<cell>/seed-<i>`.
    pub run: String,
    /// Why it is shown.
    pub role: GaitRole,
    /// Its final return (the report's final window).
    pub final_return: f64,
    /// Epoch of the policy.
    pub epoch: u32,
    /// The filmed episode's return and length (the first episode of the last evaluation).
    pub episode_return: f64,
    /// Steps of that episode.
    pub episode_steps: usize,
    /// Whether it ended in a fall.
    pub terminated: bool,
    /// Seconds per env step.
    pub dt: f64,
    /// The clip's files, relative to the report folder, if it was filmed.
    pub clip: Option<ClipFiles>,
    /// The first joint of each limb over the first [`COORDINATION_SECONDS`].
    pub limbs: Vec<LimbSeries>,
}

/// Everything the Gaits section shows.
#[derive(Clone, Debug, Default, Serialize)]
pub struct Gallery {
    /// The gaits, cell by cell in the report's order.
    pub gaits: Vec<Gait>,
    /// Runs the gallery wanted that have no policy file (packed before runs kept one).
    pub without_policy: Vec<String>,
    /// Why nothing was filmed (no EGL, a build without the renderer), if so.
    pub render_error: Option<String>,
    /// Wall seconds the gallery took (tracing and rendering).
    pub seconds: f64,
    /// Bytes of the files written.
    pub bytes: u64,
}

/// Traces and films the gallery's seeds of `a` from `store` into `<out>/gaits/`.
/// `film_clips` false: traces only (the coordination plots), no renderer opened.
pub fn gallery(
    a: &Analysis,
    store: &Store,
    out: &Path,
    opts: &ClipOptions,
    film_clips: bool,
) -> Gallery {
    let started = Instant::now();
    let mut g = Gallery::default();
    if !film_clips {
        g.render_error = Some("clips not asked for (--no-clips)".into());
    }
    let dir = out.join("gaits");
    let mut written = Vec::new();
    for cell in a.data.cells.iter() {
        let mut seeds: Vec<_> = a
            .finals
            .iter()
            .filter(|f| f.key.source == Source::Ours && f.key.cell == cell.cell && f.complete)
            .collect();
        if seeds.is_empty() {
            continue;
        }
        seeds.sort_by(|x, y| x.final_return.total_cmp(&y.final_return));
        let median = seeds[(seeds.len() - 1) / 2];
        let mut picks = vec![(median, GaitRole::Median)];
        for f in &seeds {
            let failing = a.audit.iter().any(|s| {
                s.key == f.key && matches!(s.verdict, Verdict::Collapsed | Verdict::Diverged)
            });
            if failing && f.key != median.key {
                picks.push((f, GaitRole::Failing));
            }
        }
        for (f, role) in picks {
            let run_dir = store.root().join(&f.key.run);
            let path = run_dir.join(POLICY_FILE);
            let Ok((p, _)) = policy::read(&path) else {
                g.without_policy.push(f.key.run.clone());
                continue;
            };
            let physics = store
                .read_manifest(&cell.hash, f.key.seed)
                .ok()
                .flatten()
                .map(|m| m.cell.physics)
                .unwrap_or_default();
            let Ok(trace) = record(&p, &physics, TIME_LIMIT) else {
                g.without_policy.push(f.key.run.clone());
                continue;
            };
            let stem = f.key.run.replace('/', "-");
            let clip = if g.render_error.is_none() {
                match film(&trace, opts)
                    .map_err(|e| e.to_string())
                    .and_then(|frames| write_clip(&dir, &stem, &frames, &trace, opts))
                {
                    Ok(files) => {
                        g.bytes += files.clip_bytes + files.strip_bytes;
                        written
                            .extend([&files.clip, &files.strip, &files.caption].map(|p| p.clone()));
                        Some(relative(files, out))
                    }
                    Err(e) => {
                        g.render_error = Some(e);
                        None
                    }
                }
            } else {
                None
            };
            g.gaits.push(Gait {
                cell: cell.cell.clone(),
                env: f.key.env,
                arch: f.key.arch,
                seed: f.key.seed,
                run: f.key.run.clone(),
                role,
                final_return: f.final_return,
                epoch: p.epoch,
                episode_return: trace.returns.last().copied().unwrap_or(0.0),
                episode_steps: trace.steps(),
                terminated: trace.terminated,
                dt: trace.dt,
                clip,
                limbs: trace.limb_angles(COORDINATION_SECONDS),
            });
        }
    }
    remove_stale(&dir, &written);
    g.seconds = started.elapsed().as_secs_f64();
    g
}

/// Removes the clips an earlier report left in `dir` that this one did not write (seeds the
/// gallery no longer picks), so that a regenerated report ships only what its page shows.
fn remove_stale(dir: &Path, written: &[PathBuf]) {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    for e in entries.flatten() {
        let path = e.path();
        if is_clip_file(&e.file_name().to_string_lossy()) && !written.contains(&path) {
            // A file left behind only costs space; the page does not show it.
            let _ = std::fs::remove_file(&path);
        }
    }
}

/// Whether `name` is one of [`write_clip`]'s files: `<cell>-seed-<n>` (the run, its `/` a
/// `-`) then `.gif`, `-strip.png` or `.json`.
fn is_clip_file(name: &str) -> bool {
    let stem = [".gif", "-strip.png", ".json"]
        .iter()
        .find_map(|ext| name.strip_suffix(ext));
    stem.and_then(|s| s.split_once("-seed-"))
        .is_some_and(|(cell, seed)| {
            cell.len() == 12
                && cell.chars().all(|c| c.is_ascii_hexdigit())
                && !seed.is_empty()
                && seed.chars().all(|c| c.is_ascii_digit())
        })
}

fn relative(mut f: ClipFiles, out: &Path) -> ClipFiles {
    let rel = |p: &PathBuf| {
        p.strip_prefix(out)
            .map_or_else(|_| p.clone(), Path::to_path_buf)
    };
    f.clip = rel(&f.clip);
    f.strip = rel(&f.strip);
    f.caption = rel(&f.caption);
    f
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_regenerated_gallery_removes_the_clips_it_no_longer_shows_and_nothing_else() {
        let dir = tempfile::tempdir().unwrap();
        let names = [
            "2c93167bf548-seed-1.gif",
            "2c93167bf548-seed-1-strip.png",
            "2c93167bf548-seed-1.json",
            "2c93167bf548-seed-7.gif",
            "2c93167bf548-seed-7-strip.png",
            "2c93167bf548-seed-7.json",
            "notes.txt",
            "my-seed-1.gif",
        ];
        for n in names {
            std::fs::write(dir.path().join(n), b"x").unwrap();
        }
        let written: Vec<_> = names[3..6].iter().map(|n| dir.path().join(n)).collect();
        remove_stale(dir.path(), &written);
        let mut left: Vec<_> = std::fs::read_dir(dir.path())
            .unwrap()
            .map(|e| e.unwrap().file_name().into_string().unwrap())
            .collect();
        left.sort();
        assert_eq!(
            left,
            [
                "2c93167bf548-seed-7-strip.png",
                "2c93167bf548-seed-7.gif",
                "2c93167bf548-seed-7.json",
                "my-seed-1.gif",
                "notes.txt"
            ]
        );
    }
}
