//! Cost estimates for a plan, so nobody starts a 50-hour grid by accident.
//!
//! Throughput per (robot, architecture, algorithm) comes from the store's own finished and
//! partial runs on this machine (steps over wall seconds, evaluation included); where the store
//! has none, from an epoch timed on this machine (`calibrate.rs`); failing that, from the
//! store's runs with the same algorithm: of other actors on the same robot (actors change the
//! cost by tens of percent, algorithms by up to 20x), else on other robots, scaled by the
//! robots' relative cost in the reference table; failing that, from that table itself,
//! measured on this project's reference machine (2-core Xeon, see `docs/performance.md`) for
//! DDPG.

use std::collections::BTreeMap;

use crate::arch::Arch;
use crate::env::Robot;

/// A rate's subject: robot, architecture and algorithm (`ddpg`, `sac`, `ppo`), whose costs
/// differ by an order of magnitude on the same robot and actor.
pub type RateKey = (Robot, Arch, &'static str);

/// Measured env steps per second of one run, evaluation included.
#[derive(Clone, Debug, Default)]
pub struct Throughput {
    measured: BTreeMap<RateKey, (f64, f64)>,
    calibrated: BTreeMap<RateKey, f64>,
}

/// Where an estimate's rate came from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RateSource {
    /// From runs in this store.
    Measured,
    /// From an epoch timed on this machine.
    Calibrated,
    /// From this store's runs of other actors on the same robot with the same algorithm.
    OtherActors,
    /// From this store's runs of the same algorithm on other robots, scaled by the robots'
    /// relative cost in the reference table.
    OtherRobots,
    /// From the built-in reference table (DDPG's).
    Reference,
    /// DDPG's reference rate standing in for another algorithm's: a guess.
    Guess,
}

impl Throughput {
    /// Adds one run's observation: `steps` env steps in `wall_s` seconds.
    pub fn observe(&mut self, key: RateKey, steps: u64, wall_s: f64) {
        if wall_s > 0.0 && steps > 0 {
            let e = self.measured.entry(key).or_default();
            e.0 += steps as f64;
            e.1 += wall_s;
        }
    }

    /// Sets the rate timed on this machine for `key` (env steps per second).
    pub fn calibrated(&mut self, key: RateKey, steps_per_s: f64) {
        if steps_per_s > 0.0 {
            self.calibrated.insert(key, steps_per_s);
        }
    }

    /// Whether the store has runs of `key` to measure by.
    pub fn is_measured(&self, key: RateKey) -> bool {
        self.measured.contains_key(&key)
    }

    /// Steps per second for a run of `key` at `train_steps` gradient steps per 50 env steps.
    pub fn rate(&self, key: RateKey, train_steps: usize) -> (f64, RateSource) {
        if let Some((s, w)) = self.measured.get(&key) {
            return (s / w, RateSource::Measured);
        }
        if let Some(r) = self.calibrated.get(&key) {
            return (*r, RateSource::Calibrated);
        }
        let (robot, arch, algorithm) = key;
        let (steps, wall) = self
            .measured
            .iter()
            .filter(|((r, a, alg), _)| *r == robot && *a != arch && *alg == algorithm)
            .fold((0.0, 0.0), |(s, w), (_, (s1, w1))| (s + s1, w + w1));
        if wall > 0.0 {
            return (steps / wall, RateSource::OtherActors);
        }
        // Each robot's measured rate relative to its reference rate, weighted by its steps.
        let (scaled, weight) = self
            .measured
            .iter()
            .filter(|((r, _, alg), _)| *r != robot && *alg == algorithm)
            .fold((0.0, 0.0), |(x, n), ((r, _, _), (s1, w1))| {
                (x + s1 / w1 / r.def().reference_rate * s1, n + s1)
            });
        if weight > 0.0 {
            let rate = scaled / weight * robot.def().reference_rate;
            return (rate, RateSource::OtherRobots);
        }
        // Reference rates of DDPG at 25 train steps per cycle, baseline actor, evaluation
        // included; training dominates, so scaled by the gradient steps per env step.
        let rate = robot.def().reference_rate * 25.0 / train_steps.max(1) as f64;
        let src = if algorithm == "ddpg" {
            RateSource::Reference
        } else {
            RateSource::Guess
        };
        (rate, src)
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
    /// True if any rate came from the reference table rather than this machine.
    pub uses_reference: bool,
    /// True if any rate came from an epoch timed on this machine rather than this store.
    pub uses_calibrated: bool,
    /// True if any rate came from the store's runs of other actors or robots with the same
    /// algorithm.
    pub uses_borrowed: bool,
    /// True if any rate of an algorithm other than DDPG is DDPG's reference rate standing in.
    pub uses_guess: bool,
}

/// Estimates `runs` (rate key, train_steps, remaining steps) on `jobs` workers.
pub fn estimate(tp: &Throughput, runs: &[(RateKey, usize, u64)], jobs: usize) -> Estimate {
    let mut cpu_s = 0.0f64;
    let mut longest = 0.0f64;
    let mut steps = 0;
    let (mut uses_reference, mut uses_calibrated, mut uses_guess) = (false, false, false);
    let mut uses_borrowed = false;
    for &(key, train_steps, remaining) in runs {
        let (rate, src) = tp.rate(key, train_steps);
        uses_reference |= src == RateSource::Reference;
        uses_calibrated |= src == RateSource::Calibrated;
        uses_borrowed |= matches!(src, RateSource::OtherActors | RateSource::OtherRobots);
        uses_guess |= src == RateSource::Guess;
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
        uses_calibrated,
        uses_borrowed,
        uses_guess,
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
        tp.observe((Robot::ANT, Arch::BASELINE, "ddpg"), 10_000, 10.0);
        let (r, src) = tp.rate((Robot::ANT, Arch::BASELINE, "ddpg"), 25);
        assert_eq!((r, src), (1000.0, RateSource::Measured));
        let e = estimate(
            &tp,
            &[((Robot::ANT, Arch::BASELINE, "ddpg"), 25, 3_600_000)],
            8,
        );
        assert!((e.cpu_hours - 1.0).abs() < 1e-12);
        assert!(
            (e.wall_hours - 1.0).abs() < 1e-12,
            "one run cannot be split over workers"
        );
    }

    #[test]
    fn a_rate_timed_here_beats_the_table_and_the_store_beats_both() {
        let mut tp = Throughput::default();
        assert_eq!(
            tp.rate((Robot::ANT, Arch::BASELINE, "ddpg"), 25).1,
            RateSource::Reference
        );
        tp.calibrated((Robot::ANT, Arch::BASELINE, "ddpg"), 450.0);
        assert_eq!(
            tp.rate((Robot::ANT, Arch::BASELINE, "ddpg"), 25),
            (450.0, RateSource::Calibrated)
        );
        let e = estimate(
            &tp,
            &[((Robot::ANT, Arch::BASELINE, "ddpg"), 25, 450 * 3600)],
            1,
        );
        assert!(e.uses_calibrated && !e.uses_reference);
        assert!((e.cpu_hours - 1.0).abs() < 1e-12);
        tp.observe((Robot::ANT, Arch::BASELINE, "ddpg"), 10_000, 10.0);
        assert_eq!(
            tp.rate((Robot::ANT, Arch::BASELINE, "ddpg"), 25).1,
            RateSource::Measured
        );
    }

    #[test]
    fn an_actor_without_runs_takes_the_rate_of_other_actors_of_its_robot_and_algorithm() {
        let mut tp = Throughput::default();
        let sac = |arch| (Robot::HALF_CHEETAH, arch, "sac");
        tp.observe(sac(Arch::BASELINE), 100_000, 2_000.0);
        tp.observe(sac(Arch::COMMANDER2_CONTROLLER1), 100_000, 1_000.0);
        // Another algorithm's or robot's runs say nothing of SAC's cost on HalfCheetah.
        tp.observe((Robot::HALF_CHEETAH, Arch::BASELINE, "ddpg"), 100_000, 10.0);
        tp.observe((Robot::ANT, Arch::BASELINE, "sac"), 100_000, 10.0);
        let (rate, src) = tp.rate(sac(Arch::COMMANDER2_CONTROLLER2), 50);
        assert_eq!(src, RateSource::OtherActors);
        assert!((rate - 200_000.0 / 3_000.0).abs() < 1e-9, "{rate}");
        // A rate timed here for the actor itself is closer than other actors' runs.
        tp.calibrated(sac(Arch::COMMANDER2_CONTROLLER2), 40.0);
        assert_eq!(
            tp.rate(sac(Arch::COMMANDER2_CONTROLLER2), 50),
            (40.0, RateSource::Calibrated)
        );
        let e = estimate(&tp, &[(sac(Arch::COMMANDER1_CONTROLLER2), 50, 100_000)], 1);
        assert!(e.uses_borrowed && !e.uses_guess && !e.uses_reference);
        assert!((e.cpu_hours - 3_000.0 / 2.0 / 3600.0).abs() < 1e-9);
    }

    #[test]
    fn a_robot_without_runs_takes_its_algorithms_rate_elsewhere_scaled_by_the_reference_table() {
        let mut tp = Throughput::default();
        // SAC at 60 steps/s on HalfCheetah, whose reference rate is 1500: 4 % of it.
        tp.observe(
            (Robot::HALF_CHEETAH, Arch::BASELINE, "sac"),
            60_000,
            1_000.0,
        );
        tp.observe((Robot::HUMANOID, Arch::BASELINE, "ppo"), 100_000, 1.0);
        let (rate, src) = tp.rate((Robot::ANT, Arch::COMMANDER2_CONTROLLER2, "sac"), 50);
        assert_eq!(src, RateSource::OtherRobots);
        let expected =
            60.0 / Robot::HALF_CHEETAH.def().reference_rate * Robot::ANT.def().reference_rate;
        assert!((rate - expected).abs() < 1e-9, "{rate} vs {expected}");
        // An algorithm with no runs anywhere is still DDPG's table standing in.
        assert_eq!(
            tp.rate((Robot::ANT, Arch::BASELINE, "ddpg"), 25).1,
            RateSource::Reference
        );
    }
}
