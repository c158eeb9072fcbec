//! Gaits (issue 37): `wsrl render` films the first episode of a run's last evaluation with
//! MuJoCo's renderer (the clip's return is the recorded one, bit for bit), the filmstrip is
//! not a blank image, a machine without EGL gets a message naming what to install (render
//! exits 1, the report goes on without clips but with its coordination plots), and the
//! report's Gaits section links files that exist beside the page.

use std::path::Path;
use std::process::Command;

mod common;
use common::grid_cli::{BIN, grid, spec};

const SPEC: &str = "name = \"gaits\"\nenvs = [\"Walker2d-v2\"]\narchs = [\"baseline\"]\nepochs = 2\n\
                    seeds = [0]\n[hyperparameters]\ncycles_per_epoch = 4\neval_episodes = 2\n";

/// Points glvnd at no EGL vendor: the EGL library loads but no driver opens a device, as on a
/// machine without Mesa's EGL.
const NO_EGL: (&str, &str) = (
    "__EGL_VENDOR_LIBRARY_FILENAMES",
    "/nonexistent/no-vendor.json",
);

fn run(args: &[&str], env: Option<(&str, &str)>) -> (i32, String, String) {
    let mut cmd = Command::new(BIN);
    cmd.args(args);
    if let Some((k, v)) = env {
        cmd.env(k, v);
    }
    let out = cmd.output().expect("wsrl runs");
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

fn s(p: &Path) -> &str {
    p.to_str().expect("utf-8 path")
}

#[test]
fn a_clip_films_the_recorded_episode_and_no_egl_is_a_message() {
    let tmp = tempfile::tempdir().expect("tmp");
    let spec = spec(tmp.path(), "gaits", SPEC);
    let runs = tmp.path().join("runs");
    let out = grid(&spec, &runs, &[]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let run_dir = std::fs::read_dir(&runs)
        .expect("store")
        .flatten()
        .map(|e| e.path().join("seed-0"))
        .find(|p| p.join("policy.safetensors").exists())
        .expect("a run with a policy");

    let clip_dir = tmp.path().join("clip");
    let (code, text, err) = run(&["render", s(&run_dir), "--out", s(&clip_dir)], None);
    assert_eq!(code, 0, "{text}\n{err}");
    let gif = std::fs::read(clip_dir.join("gait.gif")).expect("gif");
    assert!(gif.starts_with(b"GIF89a"), "an animated GIF");
    // One palette for the whole clip: the screen's global colour table of 64 entries
    // (packed field: flag 0x80, size 2^(n+1) in the low bits).
    assert_eq!(gif[10] & 0x87, 0x80 | 5, "a global table of 64 colours");
    // The filmstrip: six frames side by side in the clip's palette, not a blank image.
    let mut decoder = png::Decoder::new(std::io::BufReader::new(
        std::fs::File::open(clip_dir.join("gait-strip.png")).expect("strip"),
    ));
    decoder.set_transformations(png::Transformations::EXPAND);
    let mut reader = decoder.read_info().expect("png");
    assert_eq!(reader.info().color_type, png::ColorType::Indexed);
    assert_eq!(
        reader.info().palette.as_ref().map(|p| p.len()),
        Some(64 * 3)
    );
    let mut buf = vec![0; reader.output_buffer_size().expect("size")];
    let info = reader.next_frame(&mut buf).expect("frame");
    assert_eq!((info.width, info.height), (6 * 240, 180));
    let px = &buf[..info.buffer_size()];
    let mean = px.iter().map(|&v| f64::from(v)).sum::<f64>() / px.len() as f64;
    let var = px
        .iter()
        .map(|&v| (f64::from(v) - mean).powi(2))
        .sum::<f64>()
        / px.len() as f64;
    assert!(
        var.sqrt() > 20.0,
        "a rendered scene, not a flat image: sd {}",
        var.sqrt()
    );

    // The filmed episode is the recorded evaluation's first: the same return, bit for bit.
    let caption: serde_json::Value =
        serde_json::from_slice(&std::fs::read(clip_dir.join("gait.json")).expect("caption"))
            .expect("json");
    let (code, played, err) = run(&["play", s(&run_dir), "--json"], None);
    assert_eq!(code, 0, "{err}");
    let played: serde_json::Value = serde_json::from_str(&played).expect("json");
    assert_eq!(
        caption["episode_return"], played["recorded"]["returns"][0],
        "{caption}"
    );

    // A palette GIF cannot hold: bad input, exit 2, naming the flag.
    let (code, _, err) = run(
        &[
            "render",
            s(&run_dir),
            "--out",
            s(&clip_dir),
            "--colours",
            "300",
        ],
        None,
    );
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("--colours 300: must be 64 to 256"), "{err}");

    // Without EGL: a message naming what to install, exit 1, nothing half-written.
    let none = tmp.path().join("none");
    let (code, _, err) = run(&["render", s(&run_dir), "--out", s(&none)], Some(NO_EGL));
    assert_eq!(code, 1, "{err}");
    assert!(err.contains("apt-get install libegl1"), "{err}");
    assert!(!none.join("gait.gif").exists());

    // The report: clips beside the page, and without EGL the same page without clips.
    for (dir, env) in [("with", None), ("without", Some(NO_EGL))] {
        let rep = tmp.path().join(dir);
        let (code, _, err) = run(
            &["report", s(&spec), "--store", s(&runs), "--out", s(&rep)],
            env,
        );
        assert_eq!(code, 0, "{err}");
        let html = std::fs::read_to_string(rep.join("index.html")).expect("page");
        assert!(html.contains("<section id=\"gaits\">"), "a Gaits section");
        assert!(html.contains("angle (rad)"), "the coordination plot");
        if env.is_none() {
            let src = html
                .split("<img class=\"clip\" src=\"")
                .nth(1)
                .and_then(|t| t.split('"').next())
                .expect("a clip");
            assert!(rep.join(src).is_file(), "{src} beside the page");
        } else {
            assert!(html.contains("No clips in this report"), "says why");
            assert!(err.contains("no clips in the report"), "{err}");
            assert!(!html.contains("<img class=\"clip\""));
        }
    }
}
