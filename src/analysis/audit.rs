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

use super::final_perf::SeedFinal;
use super::load::{Dataset, RunStatusKind, SeedKey};

/// A seed whose final return is more than this below its own best 50-epoch rolling mean (and
/// more than [`COLLAPSE_DROP_FRACTION`] of that best's magnitude) has lost what it learned.
pub const COLLAPSE_DROP: f64 = 1000.0;
/// The relative part of the drop rule: noisy high-return runs (Humanoid swings by 1000 around
/// 3000) are not called collapsed for swinging.
pub const COLLAPSE_DROP_FRACTION: f64 = 0.5;
/// A seed whose final return is more than this below the mean of its first 50 epochs ended
/// worse than it began.
pub const COLLAPSE_BELOW_START: f64 = 500.0;
/// Runs shorter than this are not judged for collapse (windows under 10 epochs are noise).
pub const COLLAPSE_MIN_EPOCHS: u32 = 40;

/// The collapse rule, in words, for the report.
pub const COLLAPSE_RULE: &str = "a complete seed of at least 40 epochs is collapsed if its \
final return (the mean of its last half, at most its last 100 epochs) is below its own best \
rolling mean (windows of a quarter of the run, at most 50 epochs) by more than 1000 and by more \
than half of that best's magnitude (it learned, then lost it), or more than 500 below the mean \
of its first such window (it ended worse than it began). The thresholds are in return units; \
runs of 200 epochs or more are judged on the 100-epoch final return and 50-epoch windows of \
the tables. At full length, on the original runs, the rule flags all four failing seeds of \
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
    /// Which seed.
    #[serde(flatten)]
    pub key: SeedKey,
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
                .find(|f| f.key.source == r.key.source && f.key.run == r.key.run);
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
                key: r.key.clone(),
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
    let c = &f.collapse;
    let w = c.roll_window;
    let drop = c.best_roll - c.final_return;
    if drop > COLLAPSE_DROP.max(COLLAPSE_DROP_FRACTION * c.best_roll.abs()) {
        return (
            Verdict::Collapsed,
            format!(
                "final {} (last {}) is {} below its best {w}-epoch mean {}",
                fmt0(c.final_return),
                c.final_window,
                fmt0(drop),
                fmt0(c.best_roll)
            ),
        );
    }
    let below = c.first_roll - c.final_return;
    if below > COLLAPSE_BELOW_START {
        return (
            Verdict::Collapsed,
            format!(
                "final {} (last {}) is {} below its first {w}-epoch mean {}",
                fmt0(c.final_return),
                c.final_window,
                fmt0(below),
                fmt0(c.first_roll)
            ),
        );
    }
    (Verdict::Ok, String::new())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::analysis::final_perf::CollapseWindows;
    use crate::analysis::load::Source;
    use crate::arch::Arch;
    use crate::env::Robot;

    fn seed(returns: &[f64]) -> SeedFinal {
        let c = CollapseWindows::of(returns);
        SeedFinal {
            key: SeedKey {
                source: Source::Ours,
                cell: "c".into(),
                env: Robot::ANT,
                arch: Arch::COMMANDER2_BOTTLENECK2_CONTROLLER2,
                seed: 1,
                run: "r".into(),
            },
            epochs: returns.len() as u32,
            complete: true,
            final_return: c.final_return,
            final_window: c.final_window,
            best_roll: c.best_roll,
            first_roll: c.first_roll,
            roll_window: c.roll_window,
            collapse: c,
        }
    }

    #[test]
    fn a_quick_run_that_sinks_is_collapsed_and_one_that_learns_is_not() {
        // the quick profile's failing bottleneck seed: -1500 sinking to -2900 in 100 epochs
        let sinking: Vec<f64> = (0..100).map(|e| -1500.0 - 14.0 * f64::from(e)).collect();
        let (v, why) = judge(Some(&seed(&sinking)));
        assert_eq!(v, Verdict::Collapsed, "{why}");
        assert!(why.contains("first 25-epoch mean"), "{why}");
        let learning: Vec<f64> = (0..100).map(|e| -1500.0 + 20.0 * f64::from(e)).collect();
        assert_eq!(judge(Some(&seed(&learning))).0, Verdict::Ok);
        // learned to 500, then lost it
        let lost: Vec<f64> = (0..100)
            .map(|e| if e < 40 { 500.0 } else { -1500.0 })
            .collect();
        let (v, why) = judge(Some(&seed(&lost)));
        assert_eq!(v, Verdict::Collapsed);
        assert!(why.contains("best 25-epoch mean"), "{why}");
        // too short to judge
        let (v, why) = judge(Some(&seed(&sinking[..30])));
        assert_eq!(v, Verdict::Ok);
        assert!(why.contains("too short"), "{why}");
    }
}
