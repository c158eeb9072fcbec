//! `grid run --finish-within DURATION`: start a run only if it is expected to end in the time
//! left, so that a session that may not get its machine back (a 3-hour slot, a preemptible
//! node) leaves no half-done run whose checkpoints it cannot carry away. Runs already
//! started go on to their end; the ones not started are listed for the next session.

use std::time::{Duration, Instant};

use super::{Plan, PlannedRun, Throughput, format_hours};

/// The wall time a grid has, and the rates it judges each run's length by.
#[derive(Clone, Debug)]
pub struct StartBudget {
    until: Instant,
    rates: Throughput,
    margin: f64,
}

impl StartBudget {
    /// `within` from now, judged by `rates` (the ones the plan's estimate used), each run's
    /// expected time multiplied by `margin` (>= 1: the rates are averages of other runs).
    pub fn new(within: Duration, rates: Throughput, margin: f64) -> Self {
        StartBudget {
            until: Instant::now() + within,
            rates,
            margin: margin.max(1.0),
        }
    }

    /// Seconds the run `r` of `plan` is expected to take at most (with the margin): as long
    /// as the slowest done run like it, else with every evaluation episode at the time limit,
    /// since a run that learns to stay up pays for it in evaluation time (the Humanoid's later
    /// epochs cost several times its first).
    pub fn expected_s(&self, plan: &Plan, r: &PlannedRun) -> f64 {
        let (_, at_most, _) = self.rates.run_seconds(&plan.remaining(r));
        at_most * self.margin
    }

    /// `Err(why)` if `r` would not end before the budget does, started now.
    pub fn may_start(&self, plan: &Plan, r: &PlannedRun) -> Result<(), String> {
        let left = self
            .until
            .saturating_duration_since(Instant::now())
            .as_secs_f64();
        let needs = self.expected_s(plan, r);
        if needs <= left {
            Ok(())
        } else {
            Err(format!(
                "expected to take {}, {} left of --finish-within",
                format_hours(needs / 3600.0),
                format_hours(left / 3600.0)
            ))
        }
    }
}

/// `2h30m`, `90min`, `45s` (humantime's grammar).
pub fn parse_duration(s: &str) -> Result<Duration, String> {
    humantime::parse_duration(s.trim())
        .map_err(|e| format!("'{s}' is not a duration (e.g. 2h30m, 90m, 45s): {e}"))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::arch::Arch;
    use crate::env::Robot;

    #[test]
    fn durations_read_as_people_write_them() {
        assert_eq!(parse_duration("2h30m").unwrap().as_secs(), 9000);
        assert_eq!(parse_duration("90m").unwrap().as_secs(), 5400);
        assert_eq!(parse_duration("45s").unwrap().as_secs(), 45);
        assert_eq!(parse_duration("1h").unwrap().as_secs(), 3600);
        for bad in ["", "2x", "h", "-5m"] {
            assert!(parse_duration(bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn a_run_starts_only_if_it_ends_in_the_time_left() {
        let exp = crate::spec::resolve_str(
            "envs = [\"Ant-v2\"]\narchs = [\"baseline\"]\nepochs = 100\nseeds = \"0..2\"\n",
            std::path::Path::new("t.toml"),
            None,
        )
        .unwrap();
        let dir = tempfile::tempdir().unwrap();
        let store = crate::store::Store::open(dir.path()).unwrap();
        let plan = super::super::plan(&[exp], &[], &store).unwrap();
        let mut tp = Throughput::default();
        // 1000 env steps a second: a 100-epoch (100k-step) run takes 100 s, 150 s with margin.
        tp.observe((Robot::ANT, Arch::BASELINE, "ddpg"), 1_000_000, 1000.0);
        let r = &plan.runs[0];
        let roomy = StartBudget::new(Duration::from_secs(200), tp.clone(), 1.5);
        assert!((roomy.expected_s(&plan, r) - 150.0).abs() < 1e-9);
        assert!(roomy.may_start(&plan, r).is_ok());
        let tight = StartBudget::new(Duration::from_secs(120), tp, 1.5);
        let why = tight.may_start(&plan, r).unwrap_err();
        assert!(why.contains("expected to take"), "{why}");
        // The same rate timed here at 1000 evaluation steps an epoch, 1 ms each: at the limit
        // (5000) each of the 100 epochs costs 4 s more, so the run needs (100 + 400) x 1.5 s.
        let mut tp = Throughput::default();
        tp.calibrated((Robot::ANT, Arch::BASELINE, "ddpg"), 1000.0);
        tp.calibrated_eval((Robot::ANT, Arch::BASELINE, "ddpg"), 0.001, 1000.0);
        let ends_at_rate = StartBudget::new(Duration::from_secs(200), tp, 1.5);
        assert!((ends_at_rate.expected_s(&plan, r) - 750.0).abs() < 1e-9);
        assert!(ends_at_rate.may_start(&plan, r).is_err());
    }
}
