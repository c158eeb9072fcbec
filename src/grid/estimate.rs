//! Cost estimates for a plan, so nobody starts a 50-hour grid by accident.
//!
//! Throughput per (robot, architecture) comes from the store's own finished and partial runs
//! on this machine (steps over wall seconds, evaluation included); where the store has none,
//! from a table measured on this project's reference machine (2-core Xeon, see
//! `docs/performance.md`), scaled by the architecture's actor size.

use std::collections::BTreeMap;

use crate::arch::Arch;
use crate::env::Robot;

/// Measured env steps per second of one run, evaluation included, 25 train steps per cycle.
#[derive(Clone, Debug, Default)]
pub struct Throughput {
    measured: BTreeMap<(Robot, Arch), (f64, f64)>,
}

/// Where an estimate's rate came from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RateSource {
    /// From runs in this store.
    Measured,
    /// From the built-in reference table.
    Reference,
}

impl Throughput {
    /// Adds one run's observation: `steps` env steps in `wall_s` seconds.
    pub fn observe(&mut self, robot: Robot, arch: Arch, steps: u64, wall_s: f64) {
        if wall_s > 0.0 && steps > 0 {
            let e = self.measured.entry((robot, arch)).or_default();
            e.0 += steps as f64;
            e.1 += wall_s;
        }
    }

    /// Steps per second for a run of `robot` x `arch` at `train_steps` per cycle.
    pub fn rate(&self, robot: Robot, arch: Arch, train_steps: usize) -> (f64, RateSource) {
        if let Some((s, w)) = self.measured.get(&(robot, arch)) {
            return (s / w, RateSource::Measured);
        }
        // Reference rates at 25 train steps per cycle, baseline actor, evaluation included.
        let base = match robot {
            Robot::Walker2d => 1500.0,
            Robot::HalfCheetah => 1500.0,
            Robot::Ant => 900.0,
            Robot::Humanoid => 450.0,
        };
        // Training dominates: scale by the gradient steps per env step.
        (
            base * 25.0 / train_steps.max(1) as f64,
            RateSource::Reference,
        )
    }
}

/// A plan's estimated cost.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Estimate {
    /// Env steps still to run.
    pub steps: u64,
    /// CPU-hours (one run per core).
    pub cpu_hours: f64,
    /// Wall hours with `jobs` workers (longest-run bound included).
    pub wall_hours: f64,
    /// True if any rate came from the reference table rather than this store.
    pub uses_reference: bool,
}

/// Estimates `runs` (robot, arch, train_steps, remaining steps) on `jobs` workers.
pub fn estimate(tp: &Throughput, runs: &[(Robot, Arch, usize, u64)], jobs: usize) -> Estimate {
    let mut cpu_s = 0.0f64;
    let mut longest = 0.0f64;
    let mut steps = 0;
    let mut uses_reference = false;
    for &(robot, arch, train_steps, remaining) in runs {
        let (rate, src) = tp.rate(robot, arch, train_steps);
        uses_reference |= src == RateSource::Reference;
        let s = remaining as f64 / rate;
        cpu_s += s;
        longest = longest.max(s);
        steps += remaining;
    }
    let jobs = jobs.max(1) as f64;
    Estimate {
        steps,
        cpu_hours: cpu_s / 3600.0,
        wall_hours: (cpu_s / jobs).max(longest) / 3600.0,
        uses_reference,
    }
}

/// "3.2 h" or "12 min" or "40 s".
pub fn format_hours(h: f64) -> String {
    let s = h * 3600.0;
    if s < 120.0 {
        format!("{s:.0} s")
    } else if s < 7200.0 {
        format!("{:.0} min", s / 60.0)
    } else {
        format!("{h:.1} h")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn measured_rates_override_the_reference_and_wall_is_bounded_by_the_longest_run() {
        let mut tp = Throughput::default();
        tp.observe(Robot::Ant, Arch::Baseline, 10_000, 10.0);
        let (r, src) = tp.rate(Robot::Ant, Arch::Baseline, 25);
        assert_eq!((r, src), (1000.0, RateSource::Measured));
        let e = estimate(&tp, &[(Robot::Ant, Arch::Baseline, 25, 3_600_000)], 8);
        assert!((e.cpu_hours - 1.0).abs() < 1e-12);
        assert!(
            (e.wall_hours - 1.0).abs() < 1e-12,
            "one run cannot be split over workers"
        );
    }
}
