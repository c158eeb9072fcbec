//! The report and what it rests on: the page's structure on a store written through the store
//! API, a snapshot of report.json for a small real grid (golden/), the statistics against
//! scipy and rliable, and the importer (a tree written here, and the real original CSV when
//! `../shared` is present).

use std::path::{Path, PathBuf};
use std::process::Command;

use wsrl::analysis::{self, Analysis, Source, Verdict, stats};
use wsrl::arch::Arch;
use wsrl::ddpg::{PARAM_NOISE_DISTANCE, PARAM_NOISE_SIGMA};
use wsrl::env::Robot;
use wsrl::report::{self, ExperimentInfo};
use wsrl::run::{Diagnostics, EpochRecord};
use wsrl::spec::{Experiment, resolve_file, resolve_str};

mod common;
use wsrl::store::{ReplayChunk, Store};

fn manifest_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// `../shared/reference/original-runs.csv`, if this checkout sits beside `shared/`.
fn original_csv() -> Option<PathBuf> {
    let p = manifest_dir().join("../shared/reference/original-runs.csv");
    if p.is_file() {
        Some(p)
    } else {
        eprintln!("skipped: {} is absent", p.display());
        None
    }
}

/// The Python of the venv with scipy and rliable (`$WSRL_DEPS/venv`, else `.deps/venv`).
fn venv_python() -> Option<PathBuf> {
    let deps = std::env::var_os("WSRL_DEPS")
        .map(PathBuf::from)
        .unwrap_or_else(|| manifest_dir().join(".deps"));
    let py = deps.join("venv/bin/python");
    if py.is_file() {
        Some(py)
    } else {
        eprintln!(
            "skipped: no Python venv at {} (run `just setup-venv`, or set WSRL_DEPS)",
            py.display()
        );
        None
    }
}

fn infos(exps: &[Experiment]) -> Vec<ExperimentInfo> {
    exps.iter()
        .map(|e| ExperimentInfo {
            name: e.name.clone(),
            file: e
                .file
                .file_name()
                .map(|f| f.to_string_lossy().into_owned())
                .unwrap_or_default(),
            profile: e.profile.clone(),
            description: e.description.clone(),
        })
        .collect()
}

fn analyse(exps: &[Experiment], store: &Store, compare: bool) -> Analysis {
    let data = analysis::load::load(exps, store, compare).expect("load");
    analysis::analyse(data).expect("analyse")
}

// ---------------------------------------------------------------------------------------------
// A store written through the store API: every state a run can be in.

const FAKE_SPEC: &str = r#"
name = "fake"
envs = ["Walker2d-v2", "Ant-v2"]
archs = ["baseline", "commander2-controller2"]
epochs = 300
seeds = "0..4"

[env."Ant-v2"]
archs = ["baseline", "commander2-controller2", "commander2-bottleneck2-controller2"]
"#;

/// A deterministic learning curve: rises to `target`, wiggles by seed.
fn curve(epochs: u32, target: f64, seed: u32, collapse_at: Option<u32>) -> Vec<EpochRecord> {
    (1..=epochs)
        .map(|e| {
            let t = f64::from(e);
            let mut r =
                target * (1.0 - (-t / 60.0).exp()) + 40.0 * (t * 0.7 + f64::from(seed)).sin();
            if let Some(c) = collapse_at
                && e > c
            {
                r = -3000.0 + 10.0 * (t * 0.3).sin();
            }
            EpochRecord {
                epoch: e,
                step: 1000 * u64::from(e),
                eval_return: r,
                eval_returns: vec![r; 5],
                eval_lengths: vec![1000; 5],
                rollout_return: r / 2.0,
                rollout_episodes: e,
                actor_loss: -1.0,
                critic_loss: 0.5,
                q_mean: 1.0,
                diagnostics: Diagnostics::new([
                    (&PARAM_NOISE_SIGMA, 0.2),
                    (&PARAM_NOISE_DISTANCE, 0.19),
                ]),
                wall_s: 10.0 * t,
            }
        })
        .collect()
}

/// Walker2d baseline seed 3 stops at epoch 200 (partial), Walker2d C2-C2 seed 3 diverges at
/// epoch 121, Ant baseline seed 3 is never run, Ant C2-B2-C2 seed 1 collapses to -3000.
fn write_fake_store(store: &Store, exp: &Experiment) {
    for cell in &exp.cells {
        let target = match cell.spec.arch {
            Arch::BASELINE => 1000.0,
            _ => 1400.0,
        };
        for &seed in &cell.seeds {
            let (env, arch) = (cell.spec.env, cell.spec.arch);
            if (env, arch, seed) == (Robot::ANT, Arch::BASELINE, 3) {
                continue;
            }
            let collapse = ((env, arch, seed)
                == (Robot::ANT, Arch::COMMANDER2_BOTTLENECK2_CONTROLLER2, 1))
                .then_some(150);
            let records = curve(cell.epochs, target + 50.0 * f64::from(seed), seed, collapse);
            let mut h = store
                .begin_run(&cell.spec, seed, cell.epochs, "3.17.0")
                .expect("begin");
            match (env, arch, seed) {
                (Robot::WALKER2D, Arch::BASELINE, 3) => {
                    h.save_checkpoint(200, &0u32, ReplayChunk::EMPTY, &records[..200])
                        .expect("checkpoint");
                    h.suspend().expect("suspend");
                }
                (Robot::WALKER2D, Arch::COMMANDER2_CONTROLLER2, 3) => {
                    h.save_checkpoint(120, &0u32, ReplayChunk::EMPTY, &records[..120])
                        .expect("checkpoint");
                    h.fail("actor or critic loss not finite", 121)
                        .expect("fail");
                }
                _ => h.finish(&records).expect("finish"),
            }
        }
    }
}

fn section<'a>(html: &'a str, id: &str) -> &'a str {
    let start = html
        .find(&format!("<section id=\"{id}\""))
        .unwrap_or_else(|| panic!("no section {id}"));
    let end = html[start..]
        .find("</section>")
        .map_or(html.len(), |e| start + e);
    &html[start..end]
}

#[test]
fn page_structure_on_a_store_written_through_the_store_api() {
    let dir = tempfile::tempdir().unwrap();
    let exp = resolve_str(FAKE_SPEC, Path::new("fake.toml"), None).unwrap();
    let store = Store::open(dir.path().join("runs")).unwrap();
    write_fake_store(&store, &exp);
    let exps = vec![exp];
    let a = analyse(&exps, &store, false);
    let r = report::render(&a, &infos(&exps), store.root(), "2026-01-01T00:00:00.000Z").unwrap();
    let html = &r.html;

    // Self-contained: no external URL, no request of any kind.
    for bad in [
        "http://", "https://", " src=", "<script", "<link", "url(", "@import",
    ] {
        assert!(!html.contains(bad), "the page contains `{bad}`");
    }
    assert!(html.starts_with("<!DOCTYPE html>"));

    // Figures: Figure 3 draws Walker2d and Ant and says the other two are not in the
    // experiments; Figure 4 draws Walker2d; Figure 5 draws the bottleneck's seeds.
    let f3 = section(html, "figure-3");
    assert_eq!(
        f3.matches("<svg width=\"640\"").count(),
        2,
        "two drawn panels"
    );
    assert!(f3.contains("HalfCheetah-v2 is not in these experiments."));
    assert!(f3.contains("Humanoid-v2 is not in these experiments."));
    for name in ["Baseline", "Commander-2-Controller-2"] {
        assert!(f3.contains(name), "legend names {name}");
    }
    assert!(section(html, "figure-4").contains("<svg width=\"1100\""));
    let f5 = section(html, "figure-5");
    assert!(f5.contains("Commander-2-Bottleneck-2-Controller-2"));
    assert!(f5.contains("failing (collapsed or diverged; thick, with a cross at the end): seed 1"));

    // Tables: one row per cell (5) under 2 robot rows; the audit has every seed (20).
    let fin = section(html, "final");
    assert_eq!(fin.matches("<tr class=\"env\">").count(), 2);
    assert_eq!(
        fin.matches("<tr><td class=\"l\"><span class=\"sw\"")
            .count(),
        5
    );
    let audit = section(html, "audit");
    assert_eq!(
        audit.matches("<svg class=\"spark\"").count(),
        19,
        "sparklines of runs with records"
    );
    assert_eq!(audit.matches("<tr><td class=\"l\">ours</td>").count(), 20);
    assert!(section(html, "vs-baseline").contains("Commander-2-Bottleneck-2-Controller-2"));
    let prov = section(html, "provenance");
    assert!(prov.contains("3.17.0"));
    assert!(prov.contains("5 complete episodes"));

    // The audit classifies every special seed.
    let verdict = |env: Robot, arch: Arch, seed: u32| {
        a.audit
            .iter()
            .find(|s| s.key.env == env && s.key.arch == arch && s.key.seed == seed)
            .map(|s| s.verdict)
            .unwrap()
    };
    assert_eq!(
        verdict(Robot::WALKER2D, Arch::BASELINE, 3),
        Verdict::Incomplete
    );
    assert_eq!(
        verdict(Robot::WALKER2D, Arch::COMMANDER2_CONTROLLER2, 3),
        Verdict::Diverged
    );
    assert_eq!(verdict(Robot::ANT, Arch::BASELINE, 3), Verdict::Incomplete);
    assert_eq!(
        verdict(Robot::ANT, Arch::COMMANDER2_BOTTLENECK2_CONTROLLER2, 1),
        Verdict::Collapsed
    );
    assert_eq!(
        verdict(Robot::ANT, Arch::COMMANDER2_CONTROLLER2, 0),
        Verdict::Ok
    );
    // Only complete seeds enter the statistics.
    let walker_base = a
        .summaries
        .iter()
        .find(|s| s.env == Robot::WALKER2D && s.arch == Arch::BASELINE)
        .unwrap();
    assert_eq!((walker_base.n, walker_base.n_left_out), (3, 1));

    // report.json parses and carries every part.
    let v: serde_json::Value = serde_json::from_str(&r.json).unwrap();
    for key in [
        "cells",
        "runs",
        "figures",
        "curves",
        "seeds",
        "summaries",
        "vs_baseline",
        "audit",
        "provenance",
        "protocol",
    ] {
        assert!(v.get(key).is_some(), "report.json has `{key}`");
    }
    assert_eq!(v["audit"].as_array().unwrap().len(), 20);
    // A DDPG report asks no open question and its report.json has no such key.
    assert!(a.questions.is_empty() && v.get("questions").is_none());
}

/// PPO on two robots: Walker2d with 3 complete seeds per cell, HalfCheetah with 6, where
/// two shared architectures learn to 1400 against the baseline's 1000 and
/// commander1-controller2 only to 600.
const PPO_SPEC: &str = r#"
name = "fake-ppo"
algorithm = "ppo"
envs = ["Walker2d-v2", "HalfCheetah-v2"]
archs = ["baseline", "commander2-controller1", "commander1-controller2", "commander2-controller2"]
epochs = 100
seeds = "0..6"
"#;

#[test]
fn under_ppo_the_report_asks_whether_sharing_helps_and_says_when_seeds_are_too_few() {
    let dir = tempfile::tempdir().unwrap();
    let exp = resolve_str(PPO_SPEC, Path::new("fake-ppo.toml"), None).unwrap();
    let store = Store::open(dir.path().join("runs")).unwrap();
    for cell in &exp.cells {
        let target = match cell.spec.arch {
            Arch::BASELINE => 1000.0,
            Arch::COMMANDER1_CONTROLLER2 => 600.0,
            _ => 1400.0,
        };
        for &seed in &cell.seeds {
            if cell.spec.env == Robot::WALKER2D && seed >= 3 {
                continue;
            }
            let records = curve(cell.epochs, target + 50.0 * f64::from(seed), seed, None);
            let h = store
                .begin_run(&cell.spec, seed, cell.epochs, "3.17.0")
                .expect("begin");
            h.finish(&records).expect("finish");
        }
    }
    let exps = vec![exp];
    let a = analyse(&exps, &store, false);
    // The paper's claims are DDPG's: none is asked of PPO runs.
    assert!(a.claims.is_empty());
    let q = |env: Robot| {
        a.questions
            .iter()
            .find(|q| q.claim.env == env)
            .unwrap_or_else(|| panic!("a question for {env:?}"))
    };
    assert_eq!(a.questions.len(), 2, "one per robot of the report");
    let walker = q(Robot::WALKER2D);
    assert_eq!(walker.algorithm, "ppo");
    assert_eq!(walker.ours.status, analysis::ClaimStatus::TooFewSeeds);
    assert!(
        walker
            .ours
            .detail
            .contains("smallest permutation p is 0.100"),
        "{}",
        walker.ours.detail
    );
    assert_eq!(walker.ours.parts.len(), 3, "the effects are still shown");
    let cheetah = q(Robot::HALF_CHEETAH);
    assert_eq!(cheetah.ours.status, analysis::ClaimStatus::Holds);
    assert!(
        cheetah
            .ours
            .detail
            .starts_with("2 of 3 beat baseline and 1 fall behind it"),
        "{}",
        cheetah.ours.detail
    );
    let headline = cheetah.ours.headline().unwrap();
    assert!(headline.effect.point > 0.0 && headline.p_holm < 0.05);

    let r = report::render(&a, &infos(&exps), store.root(), "2026-01-01T00:00:00.000Z").unwrap();
    let sharing = section(&r.html, "sharing");
    assert!(sharing.contains("Does weight sharing help under PPO?"));
    assert_eq!(sharing.matches("<tr><td class=\"l claim\">").count(), 2);
    let v: serde_json::Value = serde_json::from_str(&r.json).unwrap();
    assert_eq!(v["questions"].as_array().unwrap().len(), 2);
    assert_eq!(v["questions"][0]["algorithm"], "ppo");
    // The protocol says how PPO trains between evaluations, not DDPG's cycles.
    let evaluation = v["protocol"]["evaluation"].as_str().unwrap();
    assert!(evaluation.contains("PPO: an update after every n_steps steps"));
    assert!(!evaluation.contains("20 cycles"));
}

/// Ours' side of the first claim `pick` finds in the report of a store holding, for every cell
/// and seed of the spec `body`, the records `records_of(cell, seed)`.
fn ours_claim_side(
    body: &str,
    records_of: impl Fn(&wsrl::spec::Cell, u32) -> Vec<EpochRecord>,
    pick: impl Fn(&analysis::ClaimResult) -> bool,
) -> analysis::ClaimSide {
    let dir = tempfile::tempdir().unwrap();
    let exp = resolve_str(body, Path::new("fake-claim.toml"), None).unwrap();
    let store = Store::open(dir.path().join("runs")).unwrap();
    for cell in &exp.cells {
        for &seed in &cell.seeds {
            let h = store
                .begin_run(&cell.spec, seed, cell.epochs, "3.17.0")
                .expect("begin");
            h.finish(&records_of(cell, seed)).expect("finish");
        }
    }
    let a = analyse(&[exp], &store, false);
    a.claims
        .iter()
        .find(|c| pick(c))
        .expect("the claim")
        .ours
        .clone()
}

/// Walker2d under DDPG, every actor learning the same curve: "no improvement from sharing".
fn walker_claim_side(seeds: u32) -> analysis::ClaimSide {
    let spec = format!(
        "name = \"fake-walker\"\nenvs = [\"Walker2d-v2\"]\nepochs = 100\nseeds = \"0..{seeds}\"\n\
         archs = [\"baseline\", \"commander2-controller1\", \"commander1-controller2\", \"commander2-controller2\"]\n"
    );
    // The same five window means whatever the seed count: only n changes.
    ours_claim_side(
        &spec,
        |cell, seed| {
            curve(
                cell.epochs,
                1000.0 + 50.0 * f64::from(seed % 5),
                seed % 5,
                None,
            )
        },
        |c| c.claim.env == Robot::WALKER2D,
    )
}

#[test]
fn an_absence_claim_says_how_large_a_difference_its_seeds_could_find() {
    let (five, ten) = (walker_claim_side(5), walker_claim_side(10));
    for side in [&five, &ten] {
        assert_eq!(side.status, analysis::ClaimStatus::Holds, "{}", side.detail);
        let d = side.detectable.expect("a detectable difference");
        // The seeds' window means spread by 50 a seed: the detectable difference is a few of
        // those standard errors, not zero and not the whole curve.
        assert!(d > 50.0 && d < 1000.0, "{d}");
        assert!(
            side.detail
                .contains(&format!("a difference of {d:.0} or more"))
        );
    }
    assert!(
        five.detectable.unwrap() > ten.detectable.unwrap(),
        "fewer seeds find only larger differences: {:?} vs {:?}",
        five.detectable,
        ten.detectable
    );
}

/// Humanoid's claim (commander1-controller2 beats the baseline at 2901-3000), four seeds a
/// side spread by 50 a seed, commander1-controller2 ahead by `lead`.
fn humanoid_claim_side(lead: f64) -> analysis::ClaimSide {
    let spec = "name = \"fake-humanoid\"\nenvs = [\"Humanoid-v2\"]\nepochs = 3000\n\
                seeds = \"0..4\"\narchs = [\"baseline\", \"commander1-controller2\"]\n";
    ours_claim_side(
        spec,
        |cell, seed| {
            let ahead = if cell.spec.arch == Arch::BASELINE {
                0.0
            } else {
                lead
            };
            curve(
                cell.epochs,
                1000.0 + ahead + 50.0 * f64::from(seed),
                seed,
                None,
            )
        },
        |c| c.claim.env == Robot::HUMANOID,
    )
}

#[test]
fn a_positive_claim_that_does_not_hold_says_whether_its_effect_was_within_reach() {
    let none = humanoid_claim_side(0.0);
    assert_eq!(
        none.status,
        analysis::ClaimStatus::DoesNotHold,
        "{}",
        none.detail
    );
    let d = none.detectable.expect("a detectable difference");
    // Four seeds spread by 50 (SD ~65): a few standard errors of the difference.
    assert!(d > 50.0 && d < 1000.0, "{d}");
    assert!(
        none.detail
            .contains(&format!("a difference of {d:.0} or more")),
        "{}",
        none.detail
    );
    let clear = humanoid_claim_side(1000.0);
    assert_eq!(
        clear.status,
        analysis::ClaimStatus::Holds,
        "{}",
        clear.detail
    );
    assert_eq!(
        clear.detectable, None,
        "a claim that holds needs no power figure"
    );
}

/// Ant's figure-5 claim on bottleneck 2, three seeds, every one learning (`collapse` None) or
/// seed 0 collapsing to -3000 at epoch 200, or (`short`) seed 0 paying -3 a step over
/// episodes of 333 steps: ours' side of the split claim.
fn split_claim_side(collapse: Option<u32>, short: bool) -> analysis::ClaimSide {
    let spec = "name = \"fake-split\"\nenvs = [\"Ant-v2\"]\nepochs = 1000\nseeds = \"0..3\"\n\
                archs = [\"commander2-controller2\", \"commander2-bottleneck2-controller2\"]\n";
    let records_of = |cell: &wsrl::spec::Cell, seed: u32| {
        let seed0 = cell.spec.arch == Arch::COMMANDER2_BOTTLENECK2_CONTROLLER2 && seed == 0;
        let fails = if seed0 { collapse } else { None };
        let mut records = curve(cell.epochs, 1500.0 + 100.0 * f64::from(seed), seed, fails);
        if seed0 && short {
            for r in &mut records {
                r.eval_return = -999.0;
                r.eval_returns = vec![-999.0; 5];
                r.eval_lengths = vec![333; 5];
            }
        }
        records
    };
    ours_claim_side(spec, records_of, |c| {
        c.claim.archs == [Arch::COMMANDER2_BOTTLENECK2_CONTROLLER2]
    })
}

#[test]
fn a_split_claim_without_a_failing_seed_says_how_rare_a_failure_it_could_miss() {
    let none_failed = split_claim_side(None, false);
    assert_eq!(
        none_failed.status,
        analysis::ClaimStatus::DoesNotHold,
        "{}",
        none_failed.detail
    );
    let q = none_failed
        .detectable_failing_share
        .expect("a share for no failing seed");
    assert_eq!(q, stats::detectable_share(3, stats::DETECTION_POWER));
    assert!(
        none_failed.detail.starts_with("0 failing seeds")
            && none_failed.detail.contains(&format!(
                "3 seeds include a failing one with {:.0}% power only if {:.0}% or more",
                100.0 * stats::DETECTION_POWER,
                100.0 * q
            )),
        "{}",
        none_failed.detail
    );
    // With a failing seed the split is seen: nothing is unseen to size.
    let one_failed = split_claim_side(Some(200), false);
    assert!(
        one_failed.detail.starts_with("1 failing seeds"),
        "{}",
        one_failed.detail
    );
    assert_eq!(one_failed.detectable_failing_share, None);
    assert!(
        !one_failed.detail.contains("also failing"),
        "{}",
        one_failed.detail
    );
}

#[test]
fn a_seed_that_pays_the_failing_rate_over_short_episodes_is_named_beside_the_split_claim() {
    // -999 is above the rule's -2500, but over 333-step episodes it is -3.00 a step: the
    // rule still counts it as succeeding, and the detail says what it is.
    let side = split_claim_side(None, true);
    assert!(
        side.detail.starts_with("0 failing seeds"),
        "{}",
        side.detail
    );
    assert!(
        side.detail
            .contains("also failing: seed 0 (-999 over 333-step episodes, -3.00 a step)"),
        "{}",
        side.detail
    );
    assert_eq!(side.status, analysis::ClaimStatus::DoesNotHold);
}

#[test]
fn two_algorithms_in_one_report_are_told_apart_in_figures_and_tables() {
    // PPO's and SAC's baseline on Walker2d, PPO's alone on HalfCheetah: every cell is named
    // by its algorithm, and SAC's line is dotted on every panel.
    let dir = tempfile::tempdir().unwrap();
    let spec = |algo: &str, envs: &str| {
        format!(
            "name = \"{algo}\"\nalgorithm = \"{algo}\"\nenvs = {envs}\narchs = [\"baseline\"]\nepochs = 20\nseeds = \"0..2\"\n"
        )
    };
    let exps = vec![
        resolve_str(
            &spec("ppo", r#"["Walker2d-v2", "HalfCheetah-v2"]"#),
            Path::new("ppo.toml"),
            None,
        )
        .unwrap(),
        resolve_str(
            &spec("sac", r#"["Walker2d-v2"]"#),
            Path::new("sac.toml"),
            None,
        )
        .unwrap(),
    ];
    let store = Store::open(dir.path().join("runs")).unwrap();
    for exp in &exps {
        for cell in &exp.cells {
            for &seed in &cell.seeds {
                let h = store
                    .begin_run(&cell.spec, seed, cell.epochs, "3.17.0")
                    .expect("begin");
                h.finish(&curve(cell.epochs, 500.0, seed, None))
                    .expect("finish");
            }
        }
    }
    let a = analyse(&exps, &store, false);
    let mut names: Vec<String> = a.data.cells.iter().map(|c| c.display_name()).collect();
    names.sort();
    assert_eq!(
        names,
        ["Baseline (PPO)", "Baseline (PPO)", "Baseline (SAC)"]
    );

    let r = report::render(&a, &infos(&exps), store.root(), "2026-01-01T00:00:00.000Z").unwrap();
    let v: serde_json::Value = serde_json::from_str(&r.json).unwrap();
    let fig3 = v["figures"]
        .as_array()
        .unwrap()
        .iter()
        .find(|f| f["id"] == "figure-3")
        .unwrap();
    let legend: Vec<(String, String)> = fig3["legend"]
        .as_array()
        .unwrap()
        .iter()
        .map(|l| {
            (
                l["label"].as_str().unwrap().to_string(),
                l["dash"].as_str().unwrap_or("").to_string(),
            )
        })
        .collect();
    assert_eq!(
        legend,
        [
            ("Baseline (PPO)".to_string(), String::new()),
            ("Baseline (SAC)".to_string(), "2 3".to_string())
        ]
    );
    let walker: Vec<&str> = fig3["panels"][0]["series"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| s["label"].as_str().unwrap())
        .collect();
    assert_eq!(walker.len(), 2);
    assert!(walker.contains(&"Baseline (PPO)") && walker.contains(&"Baseline (SAC)"));
    // The final-performance table names each row's algorithm.
    let fin = section(&r.html, "final");
    assert_eq!(
        fin.matches("<span class=\"muted\">PPO</span>").count(),
        2,
        "{fin}"
    );
    assert_eq!(
        fin.matches("<span class=\"muted\">SAC</span>").count(),
        1,
        "{fin}"
    );
}

#[test]
fn curves_are_the_notebooks_mean_and_percentiles_then_smoothed() {
    let dir = tempfile::tempdir().unwrap();
    let exp = resolve_str(FAKE_SPEC, Path::new("fake.toml"), None).unwrap();
    let store = Store::open(dir.path().join("runs")).unwrap();
    write_fake_store(&store, &exp);
    let exps = vec![exp];
    let a = analyse(&exps, &store, false);
    let cell = a
        .data
        .cells
        .iter()
        .find(|c| c.env == Robot::ANT && c.arch == Arch::COMMANDER2_CONTROLLER2)
        .unwrap();
    let cv = a.curve(Source::Ours, &cell.cell).unwrap();
    // Recompute from the records directly.
    let runs: Vec<Vec<f64>> = (0..4)
        .map(|s| {
            curve(300, 1400.0 + 50.0 * f64::from(s), s, None)
                .iter()
                .map(|r| r.eval_return)
                .collect()
        })
        .collect();
    let mean: Vec<f64> = (0..300)
        .map(|i| stats::mean(&runs.iter().map(|r| r[i]).collect::<Vec<_>>()))
        .collect();
    let p25: Vec<f64> = (0..300)
        .map(|i| stats::percentile(&runs.iter().map(|r| r[i]).collect::<Vec<_>>(), 25.0))
        .collect();
    let (sm, sp) = (
        stats::rolling_mean(&mean, 50),
        stats::rolling_mean(&p25, 50),
    );
    assert_eq!(cv.step.len(), 300);
    for i in [0, 1, 49, 50, 150, 299] {
        assert!((cv.mean[i] - mean[i]).abs() < 1e-9);
        assert!(
            (cv.mean_smooth[i] - sm[i]).abs() < 1e-9,
            "{i}: {} vs {}",
            cv.mean_smooth[i],
            sm[i]
        );
        assert!((cv.p25_smooth[i] - sp[i]).abs() < 1e-9);
    }
    // The per-seed final return is the mean of the last 100 epochs.
    let f = a
        .finals
        .iter()
        .find(|f| f.key.cell == cell.cell && f.key.seed == 2)
        .unwrap();
    let want = stats::mean(&runs[2][200..]);
    assert!((f.final_return - want).abs() < 1e-9);
    assert_eq!(f.final_window, 100);
}

// ---------------------------------------------------------------------------------------------
// A small real grid, snapshotted.

/// Rounds every float to 6 significant digits, so the snapshot pins the numbers without
/// pinning the last bits of a float sum's order.
fn round_floats(v: &mut serde_json::Value) {
    match v {
        serde_json::Value::Number(n) if n.is_f64() => {
            let x = n.as_f64().unwrap_or(0.0);
            let r: f64 = format!("{x:.5e}").parse().unwrap_or(x);
            *v = serde_json::json!(r);
        }
        serde_json::Value::Array(a) => a.iter_mut().for_each(round_floats),
        serde_json::Value::Object(o) => o.values_mut().for_each(round_floats),
        _ => {}
    }
}

#[test]
fn report_json_of_the_smoke_grid_matches_the_golden_snapshot() {
    let assets = std::env::var_os("WSRL_ASSETS")
        .map(PathBuf::from)
        .unwrap_or_else(|| manifest_dir().join(".deps/assets"));
    if !assets.is_dir() {
        eprintln!(
            "skipped: no MuJoCo assets at {} (run `just setup`)",
            assets.display()
        );
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    // The shipped smoke grid, as `just demo` runs it: 16 cells x 2 seeds x 2 epochs.
    let exp = resolve_file(&manifest_dir().join("experiments/smoke.toml"), None).unwrap();
    let store = Store::open(dir.path().join("runs")).unwrap();
    let exps = vec![exp];
    let plan = wsrl::grid::plan(&exps, &[], &store).unwrap();
    let progress = wsrl::grid::GridProgress::new(0, 0, false);
    let summary = wsrl::grid::run_plan(
        &plan,
        &store,
        &wsrl::grid::GridOptions::with_jobs(2),
        &wsrl::grid::Interrupt::manual(),
        &progress,
    )
    .expect("grid runs");
    assert_eq!(summary.completed, 32, "{summary:?}");

    let a = analyse(&exps, &store, false);
    assert!(a.audit.iter().all(|s| s.verdict == Verdict::Ok));
    let r = report::render(
        &a,
        &infos(&exps),
        Path::new("runs"),
        "2026-01-01T00:00:00.000Z",
    )
    .unwrap();
    let mut v: serde_json::Value = serde_json::from_str(&r.json).unwrap();
    round_floats(&mut v);
    // The numbers come from real training: they only hold on the recorded platform.
    if !common::golden_applies() {
        return;
    }
    // Redacted by hand rather than with insta's `redactions` feature: that feature pulls in
    // pest, whose features on memchr and syn would make `cargo test --release` rebuild
    // polars and every proc macro instead of reusing `cargo build --release`'s artifacts.
    v["generated"] = "[time]".into();
    v["provenance"]["report_code"] = "[code version]".into();
    for (list, placeholder) in [("code", "[code version]"), ("machines", "[machine]")] {
        if let Some(items) = v["provenance"][list].as_array_mut() {
            for item in items {
                item["value"] = placeholder.into();
            }
        }
    }
    insta::with_settings!({snapshot_path => "../golden", prepend_module_to_snapshot => false}, {
        insta::assert_json_snapshot!("report_json_smoke", v);
    });
}

// ---------------------------------------------------------------------------------------------
// Statistics against scipy and rliable.

const STATS_PY: &str = r#"
# The reference statistics, one sample or pair per task over the cores: the bootstraps
# (rliable's, 10,000 resamples each) and the exact permutation tests are independent and
# each seeds its own random stream, so the numbers do not depend on how they are spread.
# rliable 1.2.0's StratifiedBootstrap draws its indices from numpy's global stream
# (`np.random.choice` in `_get_indices`) whatever `random_state` says, so each of its calls
# is preceded by `np.random.seed(0)`: without it the reference bounds moved by a few % of
# the width from one run to the next.
import itertools, json, os, sys
from multiprocessing import Pool
import numpy as np
import scipy.stats as st
try:
    from rliable import library as rly, metrics
    RLIABLE, RLIABLE_ERROR = True, None
except Exception as e:  # fall back to the definitions rliable uses
    RLIABLE, RLIABLE_ERROR = False, str(e)

def sample_stats(x):
    x = np.array(x)
    r = {"p25": np.percentile(x, 25), "p50": np.percentile(x, 50), "p75": np.percentile(x, 75),
         "iqm": st.trim_mean(x, 0.25)}
    if RLIABLE:
        np.random.seed(0)
        _, ci = rly.get_interval_estimates({"a": x[:, None]}, lambda s: np.array([metrics.aggregate_iqm(s)]),
                                           reps=10000, random_state=np.random.RandomState(0))
        r["iqm_lo"], r["iqm_hi"] = float(ci["a"][0][0]), float(ci["a"][1][0])
    else:
        rs = np.random.RandomState(0)
        b = [st.trim_mean(x[rs.randint(0, len(x), len(x))], 0.25) for _ in range(10000)]
        r["iqm_lo"], r["iqm_hi"] = np.percentile(b, 2.5), np.percentile(b, 97.5)
    return r

def pair_stats(pair):
    x, y = np.array(pair[0]), np.array(pair[1])
    w = st.ttest_ind(x, y, equal_var=False)
    r = {"t": float(w.statistic), "p": float(w.pvalue)}
    if len(x) == len(y):
        pt = st.permutation_test((x, y), lambda a, b: np.mean(a) - np.mean(b), permutation_type="independent",
                                 alternative="two-sided", n_resamples=np.inf)
        r["perm_p"] = float(pt.pvalue)
    else:
        pooled, k = np.concatenate([x, y]), len(x)
        obs = abs(x.mean() - y.mean())
        hits = n = 0
        for idx in itertools.combinations(range(len(pooled)), k):
            m = np.zeros(len(pooled), bool); m[list(idx)] = True
            hits += abs(pooled[m].mean() - pooled[~m].mean()) >= obs * (1 - 1e-9); n += 1
        r["perm_p"] = hits / n
    if RLIABLE:
        r["poi"] = float(metrics.probability_of_improvement(x[:, None], y[:, None]))
        np.random.seed(0)
        _, ci = rly.get_interval_estimates({"p": [x[:, None], y[:, None]]},
                                           lambda a, b: np.array([metrics.probability_of_improvement(a, b)]),
                                           reps=10000, random_state=np.random.RandomState(0))
        r["poi_lo"], r["poi_hi"] = float(ci["p"][0][0]), float(ci["p"][1][0])
    else:
        # rliable's definition: Mann-Whitney U / (n_x n_y), 95% percentile interval of
        # independent resamples of each sample (StratifiedIndependentBootstrap).
        poi = lambda a, b: float(st.mannwhitneyu(a, b, alternative="greater").statistic / (len(a) * len(b)))
        r["poi"] = poi(x, y)
        rs = np.random.RandomState(0)
        b = [poi(x[rs.randint(0, len(x), len(x))], y[rs.randint(0, len(y), len(y))]) for _ in range(10000)]
        r["poi_lo"], r["poi_hi"] = np.percentile(b, 2.5), np.percentile(b, 97.5)
    return r

if __name__ == "__main__":
    d = json.load(open(sys.argv[1]))
    out = {"rliable": RLIABLE}
    if not RLIABLE:
        out["rliable_error"] = RLIABLE_ERROR
    with Pool(min(len(os.sched_getaffinity(0)), 4)) as pool:
        samples = pool.map_async(sample_stats, d["samples"], chunksize=1)
        pairs = pool.map_async(pair_stats, d["pairs"], chunksize=1)
        out["samples"], out["pairs"] = samples.get(), pairs.get()
    print(json.dumps(out))
"#;

#[test]
fn statistics_agree_with_scipy_and_rliable() {
    let Some(py) = venv_python() else { return };
    // Fixed data: the original Ant per-seed last-100 means (original-table.md), Humanoid's
    // unequal samples, and a sample with ties.
    let ant_base = [
        85., 275., -2172., -305., -1897., 565., -358., -76., -945., -123.,
    ];
    let ant_c2c2 = [701., 704., 762., 560., 629., 588., 664., -1118., 692., 383.];
    let ant_b2 = [
        971., -2968., 980., 975., -3002., -3006., -3002., 967., 970., 866.,
    ];
    let hum_base = [1198., 868., 938., 1354., 1062.];
    let hum_c1c2 = [1443., 3474., 1167., 2056., 1768., 2196.];
    let ties = [1., 2., 2., 3., 3., 3., 7.];
    let samples: Vec<Vec<f64>> = vec![
        ant_base.to_vec(),
        ant_c2c2.to_vec(),
        ant_b2.to_vec(),
        hum_base.to_vec(),
        hum_c1c2.to_vec(),
        ties.to_vec(),
    ];
    let pairs: Vec<(Vec<f64>, Vec<f64>)> = vec![
        (ant_c2c2.to_vec(), ant_base.to_vec()),
        (ant_b2.to_vec(), ant_base.to_vec()),
        (hum_c1c2.to_vec(), hum_base.to_vec()),
        (ties.to_vec(), hum_base.to_vec()),
    ];
    let dir = tempfile::tempdir().unwrap();
    let input = dir.path().join("data.json");
    std::fs::write(
        &input,
        serde_json::to_string(&serde_json::json!({"samples": samples, "pairs": pairs})).unwrap(),
    )
    .unwrap();
    let script = dir.path().join("check.py");
    std::fs::write(&script, STATS_PY).unwrap();
    let out = Command::new(&py).arg(&script).arg(&input).output().unwrap();
    assert!(
        out.status.success(),
        "python failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let rliable = v["rliable"].as_bool().unwrap_or(false);
    if !rliable {
        eprintln!(
            "rliable did not import ({}): compared with scipy and numpy definitions instead",
            v["rliable_error"]
        );
    }
    let f = |x: &serde_json::Value| x.as_f64().unwrap();
    let mut max_exact = 0.0f64;
    let mut max_boot_rel = 0.0f64;
    let mut exact = |what: &str, ours: f64, theirs: f64| {
        let d = (ours - theirs).abs();
        max_exact = max_exact.max(d);
        assert!(d < 1e-6, "{what}: ours {ours}, reference {theirs}");
    };
    let mut boot = |what: &str, ours: f64, theirs: f64, width: f64| {
        // Same definition, different random streams: within Monte-Carlo error, taken as 10%
        // of the interval's width (the 2.5% quantile of 10,000 resamples moves by a few % of
        // it between streams).
        let rel = (ours - theirs).abs() / width.max(1e-9);
        max_boot_rel = max_boot_rel.max(rel);
        assert!(
            rel < 0.1,
            "{what}: ours {ours}, reference {theirs}, width {width}"
        );
    };
    for (i, x) in samples.iter().enumerate() {
        let r = &v["samples"][i];
        exact(
            &format!("p25 {i}"),
            stats::percentile(x, 25.0),
            f(&r["p25"]),
        );
        exact(
            &format!("median {i}"),
            stats::percentile(x, 50.0),
            f(&r["p50"]),
        );
        exact(
            &format!("p75 {i}"),
            stats::percentile(x, 75.0),
            f(&r["p75"]),
        );
        // The analysis' own (polars) quantiles against NumPy's, as well as the oracle's.
        for (q, key) in [(0.25, "p25"), (0.5, "p50"), (0.75, "p75")] {
            exact(
                &format!("polars {key} {i}"),
                analysis::band::quantile(x, q),
                f(&r[key]),
            );
        }
        exact(&format!("iqm {i}"), stats::iqm(x), f(&r["iqm"]));
        let ci = stats::iqm_ci(x);
        let width = f(&r["iqm_hi"]) - f(&r["iqm_lo"]);
        boot(&format!("iqm lo {i}"), ci.lo, f(&r["iqm_lo"]), width);
        boot(&format!("iqm hi {i}"), ci.hi, f(&r["iqm_hi"]), width);
    }
    for (i, (x, y)) in pairs.iter().enumerate() {
        let r = &v["pairs"][i];
        let w = stats::welch(x, y);
        exact(&format!("welch t {i}"), w.statistic, f(&r["t"]));
        exact(&format!("welch p {i}"), w.p, f(&r["p"]));
        exact(
            &format!("permutation p {i}"),
            stats::permutation_test(x, y).p,
            f(&r["perm_p"]),
        );
        exact(
            &format!("poi {i}"),
            stats::probability_of_improvement(x, y),
            f(&r["poi"]),
        );
        let ci = stats::probability_of_improvement_ci(x, y);
        let width = f(&r["poi_hi"]) - f(&r["poi_lo"]);
        boot(&format!("poi lo {i}"), ci.lo, f(&r["poi_lo"]), width);
        boot(&format!("poi hi {i}"), ci.hi, f(&r["poi_hi"]), width);
    }
    eprintln!(
        "statistics vs {}: max abs diff of exact quantities {max_exact:.3e}; bootstrap bounds within {:.1}% of the interval width",
        if rliable {
            "scipy + rliable"
        } else {
            "scipy + numpy"
        },
        100.0 * max_boot_rel
    );
}

// ---------------------------------------------------------------------------------------------
// The importer.

fn progress_csv(rows: &[(u32, f64)]) -> String {
    // Columns in the order baselines' logger wrote them (alphabetical), plus ones we skip.
    let mut s = String::from(
        "eval/Q,eval/return,param_noise_stddev,rollout/return,total/duration,total/epochs,total/steps,train/loss_actor\n",
    );
    for (e, r) in rows {
        s.push_str(&format!(
            "1.5,{r},0.19,{},{},{e},{},-0.3\n",
            r / 2.0,
            16.5 * f64::from(*e),
            1000 * e
        ));
    }
    s
}

#[test]
fn the_importer_reads_a_tree_of_progress_csv_files() {
    let dir = tempfile::tempdir().unwrap();
    let results = dir.path().join("results");
    let sig =
        "Ant-v2__timesteps_1000000__simsteps_50__trainsteps_25__noise_adaptive-param_0.2__sharing_";
    for (name, rows) in [
        ("none__seed_0", vec![(1, -100.0), (2, -50.0), (3, 10.0)]),
        ("none__seed_1", vec![(1, -80.0), (2, -40.0), (3, 30.0)]),
        ("balanced__seed_0", vec![(1, 5.0), (2, 25.0), (3, 45.0)]),
    ] {
        let d = results.join(format!("{sig}{name}"));
        std::fs::create_dir_all(&d).unwrap();
        std::fs::write(d.join("progress.csv"), progress_csv(&rows)).unwrap();
        std::fs::write(d.join("log.txt"), "seed 72314\n").unwrap();
    }
    // An empty run directory, as 12 of the original's are.
    let empty = results.join(format!("{sig}balanced__seed_1"));
    std::fs::create_dir_all(&empty).unwrap();
    std::fs::write(empty.join("progress.csv"), "").unwrap();

    let imported = analysis::import::import_path(&results).unwrap();
    assert_eq!(imported.runs.len(), 3);
    assert_eq!(imported.skipped.len(), 1, "{:?}", imported.skipped);
    let base0 = &imported.runs[0];
    assert_eq!(
        (base0.env, base0.arch, base0.seed_index),
        (Robot::ANT, Arch::BASELINE, 0)
    );
    assert_eq!(imported.runs[2].arch, Arch::COMMANDER2_CONTROLLER2);
    assert_eq!(base0.epochs[2].eval_return, 10.0);
    assert_eq!(base0.epochs[2].step, 3000);
    assert_eq!(base0.epochs[1].wall_s, 33.0);
    assert_eq!(base0.epochs[0].param_noise_sigma, 0.19);

    let store = Store::open(dir.path().join("runs")).unwrap();
    store
        .write_external(&imported.source(&results), &imported.runs)
        .unwrap();
    let (meta, back) = store.read_external("original").unwrap().unwrap();
    assert_eq!(meta.runs, 3);
    assert_eq!(meta.epochs, 9);
    assert_eq!(back, imported.runs);
    assert!(
        store.list().unwrap().is_empty(),
        "external runs are not cells"
    );

    // Compared with a 2-epoch cell, the original runs are cut at epoch 2.
    let exp = resolve_str(
        "envs = [\"Ant-v2\"]\narchs = [\"baseline\", \"commander2-controller2\"]\nepochs = 2\nseeds = [0]\n",
        Path::new("t.toml"),
        None,
    )
    .unwrap();
    let a = analyse(&[exp], &store, true);
    let base = a
        .summaries
        .iter()
        .find(|s| s.source == Source::Original && s.arch == Arch::BASELINE)
        .unwrap();
    assert_eq!(base.n, 2);
    assert_eq!(base.values, vec![-75.0, -60.0]);
    assert_eq!(base.final_window, 2);
    // Ours are absent: incomplete, and the page says so.
    assert!(
        a.audit
            .iter()
            .filter(|s| s.key.source == Source::Ours)
            .all(|s| s.verdict == Verdict::Incomplete)
    );
    let r = report::render(&a, &[], store.root(), "now").unwrap();
    assert!(
        r.html
            .contains("None of our 2 runs of these cells are in the store yet")
    );
}

#[test]
fn the_importer_reads_the_original_csv_and_reproduces_its_table() {
    let Some(csv) = original_csv() else { return };
    let dir = tempfile::tempdir().unwrap();
    let imported = analysis::import::import_path(&csv).unwrap();
    assert_eq!(imported.runs.len(), 272);
    assert_eq!(
        imported.runs.iter().map(|r| r.epochs.len()).sum::<usize>(),
        433_816
    );
    let store = Store::open(dir.path().join("runs")).unwrap();
    store
        .write_external(&imported.source(&csv), &imported.runs)
        .unwrap();
    let exps: Vec<Experiment> = [
        "experiments/paper/figure3.toml",
        "experiments/paper/figure5.toml",
        "experiments/paper/humanoid-mirrored.toml",
    ]
    .iter()
    .map(|f| resolve_file(&manifest_dir().join(f), None).unwrap())
    .collect();
    let a = analyse(&exps, &store, true);
    let orig = |env: Robot, arch: Arch| {
        a.summaries
            .iter()
            .find(|s| s.source == Source::Original && s.env == env && s.arch == arch)
            .unwrap_or_else(|| panic!("{env:?} {arch:?}"))
    };
    // original-table.md: the Ant baseline's last-100 mean over 10 seeds is -495.
    let ant = orig(Robot::ANT, Arch::BASELINE);
    eprintln!(
        "imported Ant baseline last-100 mean over {} seeds: {:.2}",
        ant.n, ant.mean
    );
    assert_eq!(ant.n, 10);
    assert!((ant.mean - -495.0).abs() < 0.5, "{}", ant.mean);
    assert!((ant.median - -214.0).abs() < 0.5);
    assert!((ant.best_roll_mean - 210.0).abs() < 0.5);
    let b2 = orig(Robot::ANT, Arch::COMMANDER2_BOTTLENECK2_CONTROLLER2);
    assert!((b2.mean - -625.0).abs() < 0.5 && (b2.median - 917.0).abs() < 0.5);
    assert_eq!(
        orig(Robot::ANT, Arch::COMMANDER2_BOTTLENECK4_CONTROLLER2).n,
        9
    );
    let walker = orig(Robot::WALKER2D, Arch::BASELINE);
    assert!((walker.mean - 1628.0).abs() < 0.5 && (walker.p25 - 1327.0).abs() < 0.5);
    assert!((orig(Robot::HALF_CHEETAH, Arch::COMMANDER1_CONTROLLER2).mean - 1971.0).abs() < 0.5);
    // Humanoid at 3M: the 3M runs and the 8M runs cut at 3M that got there.
    assert_eq!(orig(Robot::HUMANOID, Arch::BASELINE).n, 10);
    assert_eq!(orig(Robot::HUMANOID, Arch::COMMANDER2_CONTROLLER1).n, 9);
    // Permutation tests of original-table.md.
    let vs = |env: Robot, arch: Arch| {
        a.vs_baseline
            .iter()
            .find(|c| c.x_source == Source::Original && c.env == env && c.x_arch == arch)
            .unwrap()
    };
    let w = vs(Robot::WALKER2D, Arch::COMMANDER2_CONTROLLER1);
    assert!((w.welch.diff - -346.0).abs() < 0.5 && (w.permutation.p - 0.028).abs() < 0.0015);
    assert!((vs(Robot::ANT, Arch::COMMANDER1_CONTROLLER2).permutation.p - 0.001).abs() < 0.0015);
    // The audit: the bottleneck's four failing seeds collapse, and seven other Ant seeds and one
    // Humanoid seed; no Walker2d or HalfCheetah seed does (the claim of the collapse rule's text).
    let collapsed: Vec<(Robot, Arch, u32)> = a
        .audit
        .iter()
        .filter(|s| s.key.source == Source::Original && s.verdict == Verdict::Collapsed)
        .map(|s| (s.key.env, s.key.arch, s.key.seed))
        .collect();
    let b2_failing: Vec<u32> = collapsed
        .iter()
        .filter(|c| c.1 == Arch::COMMANDER2_BOTTLENECK2_CONTROLLER2)
        .map(|c| c.2)
        .collect();
    assert_eq!(b2_failing, vec![1, 4, 5, 6]);
    let ant = collapsed.iter().filter(|c| c.0 == Robot::ANT).count();
    assert_eq!(ant, 11, "{collapsed:?}");
    assert_eq!(
        collapsed
            .iter()
            .filter(|c| c.0 != Robot::ANT)
            .collect::<Vec<_>>(),
        [&(Robot::HUMANOID, Arch::MIRRORED_SHALLOW, 3)]
    );
    // The page draws Figure 3 from their data and says ours are absent.
    let r = report::render(&a, &infos(&exps), store.root(), "now").unwrap();
    let f3 = section(&r.html, "figure-3");
    assert_eq!(f3.matches("<svg width=\"640\"").count(), 4);
    assert!(r.html.contains("None of our"));
}

// ---------------------------------------------------------------------------------------------
// The reproduction verdict's statistics against scipy, and its rule re-implemented in Python.

const VERDICT_PY: &str = r#"
# One pair per task over the cores (the exact permutation tests are most of the time); each
# bootstrap seeds its own generator, so the numbers do not depend on how they are spread.
import itertools, json, os, sys
from multiprocessing import Pool
import numpy as np
import scipy.stats as st

def pair_stats(pair):
    x, y = np.array(pair[0]), np.array(pair[1])
    r = {}
    for conf in (0.90, 0.95):
        b = st.bootstrap((x, y), lambda a, b, axis=-1: np.mean(a, axis=axis) - np.mean(b, axis=axis),
                         method="percentile", confidence_level=conf, n_resamples=10000,
                         random_state=np.random.default_rng(0), vectorized=True)
        r[f"lo{int(conf*100)}"] = float(b.confidence_interval.low)
        r[f"hi{int(conf*100)}"] = float(b.confidence_interval.high)
    if len(x) == len(y):
        pt = st.permutation_test((x, y), lambda a, b: np.mean(a) - np.mean(b), permutation_type="independent",
                                 alternative="two-sided", n_resamples=np.inf)
        r["p"] = float(pt.pvalue)
    else:
        # scipy's two-sided p doubles the smaller tail, which is not P(|T| >= |t|) when the
        # null is asymmetric (unequal sizes): enumerate the splits instead.
        pooled, k = np.concatenate([x, y]), len(x)
        obs, hits, n = abs(x.mean() - y.mean()), 0, 0
        for idx in itertools.combinations(range(len(pooled)), k):
            m = np.zeros(len(pooled), bool); m[list(idx)] = True
            hits += abs(pooled[m].mean() - pooled[~m].mean()) >= obs * (1 - 1e-9); n += 1
        r["p"] = hits / n
    r["sd_y"] = float(np.std(y, ddof=1))
    return r

if __name__ == "__main__":
    d = json.load(open(sys.argv[1]))
    with Pool(min(len(os.sched_getaffinity(0)), 4)) as pool:
        rows = pool.map(pair_stats, d["pairs"], chunksize=1)
    ps = [r["p"] for r in rows]
    # Holm step-down, written out independently of the Rust.
    m, order = len(ps), sorted(range(len(ps)), key=lambda i: ps[i])
    adj, running = [0.0] * m, 0.0
    for k, i in enumerate(order):
        running = max(running, min(1.0, (m - k) * ps[i])); adj[i] = running
    for r, a, (x, y) in zip(rows, adj, d["pairs"]):
        r["p_holm"] = a
        margin = r["sd_y"]
        if r["lo90"] > -margin and r["hi90"] < margin and min(len(x), len(y)) >= 5:
            r["label"] = "consistent"
        elif a < 0.05:
            r["label"] = "differs"
        else:
            r["label"] = f"inconclusive at n = {len(x)}"
    print(json.dumps(rows))
"#;

#[test]
fn verdict_statistics_agree_with_scipy() {
    use wsrl::analysis::verdict;
    let Some(py) = venv_python() else { return };
    // The original Ant per-seed last-100 means (original-table.md) and cells built from them:
    // the same sample, shifted by 0.2, 0.8 and 3 SDs, a bimodal one, and a 3-seed one.
    let base = vec![
        85., 275., -2172., -305., -1897., 565., -358., -76., -945., -123.,
    ];
    let c2c2 = vec![701., 704., 762., 560., 629., 588., 664., -1118., 692., 383.];
    let b2 = vec![
        971., -2968., 980., 975., -3002., -3006., -3002., 967., 970., 866.,
    ];
    let sd = stats::sd(&base);
    let shift = |k: f64| base.iter().map(|v| v + k * sd).collect::<Vec<_>>();
    let pairs: Vec<(Vec<f64>, Vec<f64>)> = vec![
        (base.clone(), base.clone()),
        (shift(0.2), base.clone()),
        (shift(0.8), base.clone()),
        (shift(3.0), base.clone()),
        (c2c2.clone(), base.clone()),
        (b2.clone(), c2c2.clone()),
        (vec![600., 650., 700.], c2c2.clone()),
    ];
    let dir = tempfile::tempdir().unwrap();
    let input = dir.path().join("pairs.json");
    std::fs::write(
        &input,
        serde_json::to_string(&serde_json::json!({ "pairs": pairs })).unwrap(),
    )
    .unwrap();
    let script = dir.path().join("verdict.py");
    std::fs::write(&script, VERDICT_PY).unwrap();
    let out = Command::new(&py).arg(&script).arg(&input).output().unwrap();
    assert!(
        out.status.success(),
        "python failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let reference: Vec<serde_json::Value> = serde_json::from_slice(&out.stdout).unwrap();
    let f = |v: &serde_json::Value| v.as_f64().unwrap();
    let decisions = verdict::decide(&pairs);
    let mut worst_boot = 0.0f64;
    for (i, ((x, y), (d, r))) in pairs
        .iter()
        .zip(decisions.iter().zip(&reference))
        .enumerate()
    {
        for (conf, key) in [(0.90, "90"), (0.95, "95")] {
            let ours = stats::difference_of_means_ci(x, y, conf);
            let (lo, hi) = (f(&r[format!("lo{key}")]), f(&r[format!("hi{key}")]));
            // Same definition, different random streams: within 5% of the interval's width.
            let rel = ((ours.lo - lo).abs()).max((ours.hi - hi).abs()) / (hi - lo);
            worst_boot = worst_boot.max(rel);
            assert!(
                rel < 0.05,
                "pair {i} {key}%: ours [{}, {}], scipy [{lo}, {hi}]",
                ours.lo,
                ours.hi
            );
        }
        assert!(
            (d.p - f(&r["p"])).abs() < 1e-9,
            "pair {i}: p {} vs {}",
            d.p,
            r["p"]
        );
        assert!(
            (d.p_holm - f(&r["p_holm"])).abs() < 1e-9,
            "pair {i}: Holm {} vs {}",
            d.p_holm,
            r["p_holm"]
        );
        assert!((d.margin - f(&r["sd_y"])).abs() < 1e-9);
        assert_eq!(
            d.label,
            r["label"].as_str().unwrap(),
            "pair {i}: {}",
            d.reason
        );
    }
    // The constructed cells land where the rule says they must.
    let labels: Vec<&str> = decisions.iter().map(|d| d.label.as_str()).collect();
    assert_eq!(labels[0], "consistent");
    assert_eq!(labels[3], "differs");
    assert_eq!(labels[6], "inconclusive at n = 3");
    eprintln!(
        "verdict vs scipy: p and Holm to 1e-9, bootstrap bounds within {:.1}% of the width; labels {labels:?}",
        100.0 * worst_boot
    );
}
