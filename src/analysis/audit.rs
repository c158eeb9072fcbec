//! The per-seed audit: every seed of every cell classified, with its reason.
//!
//! - `diverged`: the manifest says the trainer stopped it because a loss, a parameter or an
//!   observation became non-finite;
//! - `incomplete`: it does not have all of the cell's epochs (not run yet, stopped, still
//!   running, failed with another error, unreadable; for the original: its log stops before
//!   the cut);
//! - `collapsed` ([`COLLAPSE_RULE`]): it learned and lost it, or it ended worse than it began;
//! - `ok`: none of these.
//!
//! Only `ok` and `collapsed` seeds enter the tables' statistics: a collapse is a result, not
//! a fault, so it stays in; the audit says which seeds the spread comes from.

use serde::Serialize;

use super::final_perf::{FINAL_WINDOW, ROLL_WINDOW, SeedFinal};
use super::load::{Dataset, RunStatusKind, Source};
use crate::arch::Arch;
use crate::env::Robot;

/// A seed whose final return is more than this below its own best 50-epoch rolling mean (and
/// more than [`COLLAPSE_DROP_FRACTION`] of that best's magnitude) has lost what it learned.
pub const COLLAPSE_DROP: f64 = 1000.0;
/// The relative part of the drop rule: noisy high-return runs (Humanoid swings by 1000 around
/// 3000) are not called collapsed for swinging.
pub const COLLAPSE_DROP_FRACTION: f64 = 0.5;
/// A seed whose final return is more than this below the mean of its first 50 epochs ended
/// worse than it began.
pub const COLLAPSE_BELOW_START: f64 = 500.0;
/// Runs shorter than this are not judged for collapse (the windows would overlap).
pub const COLLAPSE_MIN_EPOCHS: u32 = 2 * FINAL_WINDOW as u32;

/// The collapse rule, in words, for the report.
pub const COLLAPSE_RULE: &str = "a complete seed of at least 200 epochs is collapsed if its \
final return (the mean of its last 100 epochs) is below its own best 50-epoch rolling mean by \
more than 1000 and by more than half of that best's magnitude (it learned, then lost it), or \
more than 500 below the mean of its first 50 epochs (it ended worse than it began). The \
thresholds are in return units. On the original runs they flag all four failing seeds of \
the Ant 2-unit bottleneck, which sink to about -3000, the seven other Ant seeds that end below \
-900, and one Humanoid seed (mirrored-shallow seed 3, from 2104 to 845 at 3M steps); no \
Walker2d or HalfCheetah seed.";

/// The verdict on one seed.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Verdict {
    /// Nothing wrong.
    Ok,
    /// Stopped for non-finite numbers.
    Diverged,
    /// Not every epoch is there.
    Incomplete,
    /// Lost what it learned, or ended worse than it began.
    Collapsed,
}

impl Verdict {
    /// `ok`, `diverged`, `incomplete`, `collapsed`.
    pub fn as_str(self) -> &'static str {
        match self {
            Verdict::Ok => "ok",
            Verdict::Diverged => "diverged",
            Verdict::Incomplete => "incomplete",
            Verdict::Collapsed => "collapsed",
        }
    }
}

/// One seed of the audit.
#[derive(Clone, Debug, Serialize)]
pub struct SeedAudit {
    /// Ours or original.
    pub source: Source,
    /// The cell.
    pub cell: String,
    /// The robot.
    pub env: Robot,
    /// The architecture.
    pub arch: Arch,
    /// Seed index.
    pub seed: u32,
    /// The run's name.
    pub run: String,
    /// Epochs it has / should have.
    pub epochs: u32,
    /// Epochs of the cell.
    pub epochs_planned: u32,
    /// The verdict.
    pub verdict: Verdict,
    /// Why, in words.
    pub reason: String,
    /// Final return (mean of the last 100 epochs), if it has epochs.
    pub final_return: Option<f64>,
    /// Best 50-epoch rolling mean, if it has epochs.
    pub best_roll: Option<f64>,
    /// Mean of its first 50 epochs, if it has epochs.
    pub first_roll: Option<f64>,
}

fn fmt0(v: f64) -> String {
    format!("{v:.0}")
}

/// The audit of every run in `data`, in its order (ours first).
pub fn audit(data: &Dataset, finals: &[SeedFinal]) -> Vec<SeedAudit> {
    data.runs
        .iter()
        .map(|r| {
            let f = finals
                .iter()
                .find(|f| f.source == r.source && f.run == r.run);
            let (verdict, reason) = match r.status {
                RunStatusKind::Diverged => (Verdict::Diverged, r.detail.clone()),
                RunStatusKind::Done if r.complete() => judge(f),
                RunStatusKind::Done => (
                    Verdict::Incomplete,
                    format!("{} of {} epochs", r.epochs_done, r.epochs_planned),
                ),
                RunStatusKind::Missing => {
                    (Verdict::Incomplete, "not run: no run in the store".into())
                }
                RunStatusKind::Failed => (Verdict::Incomplete, format!("failed: {}", r.detail)),
                RunStatusKind::Partial | RunStatusKind::Running | RunStatusKind::Unreadable => {
                    (Verdict::Incomplete, r.detail.clone())
                }
            };
            SeedAudit {
                source: r.source,
                cell: r.cell.clone(),
                env: r.env,
                arch: r.arch,
                seed: r.seed,
                run: r.run.clone(),
                epochs: r.epochs_done,
                epochs_planned: r.epochs_planned,
                verdict,
                reason,
                final_return: f.map(|f| f.final_return),
                best_roll: f.map(|f| f.best_roll),
                first_roll: f.map(|f| f.first_roll),
            }
        })
        .collect()
}

fn judge(f: Option<&SeedFinal>) -> (Verdict, String) {
    let Some(f) = f else {
        return (Verdict::Incomplete, "no records".into());
    };
    if !f.final_return.is_finite() {
        return (Verdict::Diverged, "non-finite eval returns".into());
    }
    if f.epochs < COLLAPSE_MIN_EPOCHS {
        return (
            Verdict::Ok,
            format!(
                "too short to judge collapse ({} epochs < {COLLAPSE_MIN_EPOCHS})",
                f.epochs
            ),
        );
    }
    let drop = f.best_roll - f.final_return;
    if drop > COLLAPSE_DROP.max(COLLAPSE_DROP_FRACTION * f.best_roll.abs()) {
        return (
            Verdict::Collapsed,
            format!(
                "final {} is {} below its best {ROLL_WINDOW}-epoch mean {}",
                fmt0(f.final_return),
                fmt0(drop),
                fmt0(f.best_roll)
            ),
        );
    }
    let below = f.first_roll - f.final_return;
    if below > COLLAPSE_BELOW_START {
        return (
            Verdict::Collapsed,
            format!(
                "final {} is {} below its first {ROLL_WINDOW}-epoch mean {}",
                fmt0(f.final_return),
                fmt0(below),
                fmt0(f.first_roll)
            ),
        );
    }
    (Verdict::Ok, String::new())
}
