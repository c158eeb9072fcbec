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
//!
//! A rate is measured at the evaluation lengths of the epochs behind it, and evaluation
//! episodes lengthen as a robot learns to stay up (Humanoid's are ~50 steps at epoch 1 and
//! several hundred at 3M steps: most of a late epoch's time). So each estimate also has an
//! upper bound, with every remaining evaluation episode at the time limit, priced by the cost
//! of one evaluation step: fitted to the store's epochs (wall seconds against evaluation steps)
//! or timed on this machine.

use std::collections::BTreeMap;

use crate::arch::Arch;
use crate::env::Robot;

/// A rate's subject: robot, architecture and algorithm (`ddpg`, `sac`, `ppo`), whose costs
/// differ by an order of magnitude on the same robot and actor.
pub type RateKey = (Robot, Arch, &'static str);

/// What is left of one run, as the estimate prices it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RunLeft {
    /// Robot, architecture and algorithm.
    pub key: RateKey,
    /// Gradient steps per 50 env steps (scales the reference table's rates).
    pub train_steps: usize,
    /// Env steps left.
    pub steps: u64,
    /// Epochs left (each ends with an evaluation).
    pub epochs: u64,
    /// Evaluation env steps of an epoch whose every episode runs to the time limit.
    pub eval_steps_max: f64,
    /// The epoch the run ends at (its last `epochs` are the ones left).
    pub end_epoch: u64,
}

/// Sums for the least-squares line of an epoch's wall seconds on its evaluation env steps.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
struct EvalFit {
    n: f64,
    x: f64,
    y: f64,
    xx: f64,
    xy: f64,
}

impl EvalFit {
    /// Epochs, and evaluation steps whose spread (standard deviation) is enough to fit by.
    const MIN_EPOCHS: f64 = 20.0;
    const MIN_SPREAD: f64 = 50.0;

    fn add(&mut self, eval_steps: f64, wall_s: f64) {
        self.n += 1.0;
        self.x += eval_steps;
        self.y += wall_s;
        self.xx += eval_steps * eval_steps;
        self.xy += eval_steps * wall_s;
    }

    /// Seconds per evaluation step (the line's slope), if the epochs are enough and their
    /// evaluation lengths varied (Ant's and HalfCheetah's mostly run to the limit: nothing to
    /// fit, nothing to extrapolate) and the slope is positive.
    fn slope(&self) -> Option<f64> {
        if self.n < Self::MIN_EPOCHS {
            return None;
        }
        let var = self.xx / self.n - (self.x / self.n).powi(2);
        if var < Self::MIN_SPREAD * Self::MIN_SPREAD {
            return None;
        }
        let slope = (self.xy / self.n - self.x / self.n * self.y / self.n) / var;
        (slope > 0.0).then_some(slope)
    }
}

/// Measured env steps per second of one run, evaluation included, and what an evaluation
/// step costs.
#[derive(Clone, Debug, Default)]
pub struct Throughput {
    measured: BTreeMap<RateKey, (f64, f64)>,
    calibrated: BTreeMap<RateKey, f64>,
    /// Per key, of the measured epochs: evaluation steps summed, epochs.
    measured_eval: BTreeMap<RateKey, (f64, f64)>,
    fits: BTreeMap<RateKey, EvalFit>,
    /// Per key, timed here: seconds per evaluation step, evaluation steps of the timed epoch.
    calibrated_eval: BTreeMap<RateKey, (f64, f64)>,
    /// Per key, each done run's wall seconds at the end of each epoch (cumulative).
    done_walls: BTreeMap<RateKey, Vec<Vec<f64>>>,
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

    /// Adds one run's epochs beside its [`Throughput::observe`]: each epoch's evaluation env
    /// steps and wall seconds.
    pub fn observe_epochs(&mut self, key: RateKey, epochs: impl IntoIterator<Item = (f64, f64)>) {
        let (level, fit) = (
            self.measured_eval.entry(key).or_default(),
            self.fits.entry(key).or_default(),
        );
        for (eval_steps, wall_s) in epochs {
            level.0 += eval_steps;
            level.1 += 1.0;
            if wall_s > 0.0 {
                fit.add(eval_steps, wall_s);
            }
        }
    }

    /// Adds a done run of `key` beside its [`Throughput::observe`]: its wall seconds at the end
    /// of each epoch (cumulative), by which a run like it is bounded over the same epochs.
    pub fn observe_done(&mut self, key: RateKey, cumulative_walls: Vec<f64>) {
        if !cumulative_walls.is_empty() {
            self.done_walls
                .entry(key)
                .or_default()
                .push(cumulative_walls);
        }
    }

    /// Seconds the slowest done run of `run`'s key took over the epochs `run` has left, if the
    /// store has one that went as far as `run` ends: the upper bound then, since the time
    /// limit's bound is for extrapolating past what any run of the key has shown (a 3000-epoch
    /// Humanoid run took 1.4 h where that bound said 3.2 h).
    pub fn slowest_done(&self, run: &RunLeft) -> Option<f64> {
        // Indices into the cumulative walls: the last epoch, and the one before the first left.
        let last = usize::try_from(run.end_epoch).ok()?.checked_sub(1)?;
        let before = (last + 1).checked_sub(usize::try_from(run.epochs).ok()?)?;
        self.done_walls
            .get(&run.key)?
            .iter()
            .filter(|w| w.len() > last)
            .map(|w| w[last] - before.checked_sub(1).map_or(0.0, |i| w[i]))
            .reduce(f64::max)
    }

    /// Sets the rate timed on this machine for `key` (env steps per second).
    pub fn calibrated(&mut self, key: RateKey, steps_per_s: f64) {
        if steps_per_s > 0.0 {
            self.calibrated.insert(key, steps_per_s);
        }
    }

    /// Sets what an evaluation step costs on this machine for `key` (seconds), and the
    /// evaluation steps of the epoch the calibrated rate was timed on.
    pub fn calibrated_eval(&mut self, key: RateKey, s_per_step: f64, eval_steps: f64) {
        if s_per_step > 0.0 {
            self.calibrated_eval.insert(key, (s_per_step, eval_steps));
        }
    }

    /// Seconds per evaluation step, and the evaluation steps per epoch the rate of
    /// [`Throughput::rate`] holds at, when its source says (measured or timed here).
    fn eval_cost(&self, key: RateKey, src: RateSource) -> Option<(f64, f64)> {
        let timed = self.calibrated_eval.get(&key);
        match src {
            RateSource::Measured => {
                let (sum, epochs) = self.measured_eval.get(&key).copied()?;
                let per_step = self
                    .fits
                    .get(&key)
                    .and_then(EvalFit::slope)
                    .or(timed.map(|t| t.0))?;
                (epochs > 0.0).then(|| (per_step, sum / epochs))
            }
            RateSource::Calibrated => timed.copied(),
            _ => None,
        }
    }

    /// Seconds `run` is expected to take at the evaluation lengths its rate was measured at,
    /// and at most: as long as the slowest done run like it took over the same epochs
    /// ([`Throughput::slowest_done`]), else with every evaluation episode at the time limit;
    /// and the rate's source.
    pub fn run_seconds(&self, run: &RunLeft) -> (f64, f64, RateSource) {
        let (s, s_max, src, _) = self.run_bounds(run);
        (s, s_max, src)
    }

    /// [`Throughput::run_seconds`], and whether the upper bound is a done run's time.
    fn run_bounds(&self, run: &RunLeft) -> (f64, f64, RateSource, bool) {
        let (rate, src) = self.rate(run.key, run.train_steps);
        let at_rate = run.steps as f64 / rate;
        if let Some(slowest) = self.slowest_done(run) {
            return (at_rate, slowest.max(at_rate), src, true);
        }
        let extra = self
            .eval_cost(run.key, src)
            .map_or(0.0, |(per_step, level)| {
                per_step * (run.eval_steps_max - level).max(0.0)
            });
        (at_rate, at_rate + extra * run.epochs as f64, src, false)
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
    /// CPU-hours (one run per core), at the evaluation lengths the rates were measured at.
    pub cpu_hours: f64,
    /// Wall hours with `jobs` workers (longest-run bound included), the same way.
    pub wall_hours: f64,
    /// CPU-hours if every remaining evaluation episode ran to the time limit (the upper
    /// bound; equal to `cpu_hours` where the cost of an evaluation step is not known).
    pub cpu_hours_max: f64,
    /// Wall hours the same way.
    pub wall_hours_max: f64,
    /// True if any rate came from the reference table rather than this machine.
    pub uses_reference: bool,
    /// True if any rate came from an epoch timed on this machine rather than this store.
    pub uses_calibrated: bool,
    /// True if any rate came from the store's runs of other actors or robots with the same
    /// algorithm.
    pub uses_borrowed: bool,
    /// True if any rate of an algorithm other than DDPG is DDPG's reference rate standing in.
    pub uses_guess: bool,
    /// Runs whose upper bound is a done run's time over the same epochs, not the time limit's.
    pub bounded_by_done: usize,
    /// Runs priced.
    pub runs: usize,
}

/// Estimates `runs` on `jobs` workers.
pub fn estimate(tp: &Throughput, runs: &[RunLeft], jobs: usize) -> Estimate {
    let (mut cpu_s, mut cpu_max_s) = (0.0f64, 0.0f64);
    let (mut longest, mut longest_max) = (0.0f64, 0.0f64);
    let mut steps = 0;
    let (mut uses_reference, mut uses_calibrated, mut uses_guess) = (false, false, false);
    let mut uses_borrowed = false;
    let mut bounded_by_done = 0;
    for run in runs {
        let (s, s_max, src, by_done) = tp.run_bounds(run);
        bounded_by_done += usize::from(by_done);
        uses_reference |= src == RateSource::Reference;
        uses_calibrated |= src == RateSource::Calibrated;
        uses_borrowed |= matches!(src, RateSource::OtherActors | RateSource::OtherRobots);
        uses_guess |= src == RateSource::Guess;
        cpu_s += s;
        cpu_max_s += s_max;
        longest = longest.max(s);
        longest_max = longest_max.max(s_max);
        steps += run.steps;
    }
    let jobs = jobs.max(1) as f64;
    Estimate {
        steps,
        cpu_hours: cpu_s / 3600.0,
        wall_hours: (cpu_s / jobs).max(longest) / 3600.0,
        cpu_hours_max: cpu_max_s / 3600.0,
        wall_hours_max: (cpu_max_s / jobs).max(longest_max) / 3600.0,
        uses_reference,
        uses_calibrated,
        uses_borrowed,
        uses_guess,
        bounded_by_done,
        runs: runs.len(),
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

    /// A run of `key` with `steps` left in epochs of 1000 steps, 5 evaluation episodes each.
    fn left(key: RateKey, train_steps: usize, steps: u64) -> RunLeft {
        RunLeft {
            key,
            train_steps,
            steps,
            epochs: steps / 1000,
            eval_steps_max: 5000.0,
            end_epoch: steps / 1000,
        }
    }

    #[test]
    fn measured_rates_override_the_reference_and_wall_is_bounded_by_the_longest_run() {
        let mut tp = Throughput::default();
        tp.observe((Robot::ANT, Arch::BASELINE, "ddpg"), 10_000, 10.0);
        let (r, src) = tp.rate((Robot::ANT, Arch::BASELINE, "ddpg"), 25);
        assert_eq!((r, src), (1000.0, RateSource::Measured));
        let e = estimate(
            &tp,
            &[left((Robot::ANT, Arch::BASELINE, "ddpg"), 25, 3_600_000)],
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
            &[left((Robot::ANT, Arch::BASELINE, "ddpg"), 25, 450 * 3600)],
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
        let e = estimate(
            &tp,
            &[left(sac(Arch::COMMANDER1_CONTROLLER2), 50, 100_000)],
            1,
        );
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

    #[test]
    fn the_upper_bound_prices_every_remaining_evaluation_at_the_time_limit() {
        let key = (Robot::HUMANOID, Arch::BASELINE, "ddpg");
        let mut tp = Throughput::default();
        // 40 epochs of 1000 steps: 1 s of training each plus 0.5 ms per evaluation step, at
        // evaluation lengths alternating 200 and 400 steps (300 on average).
        let epochs: Vec<(f64, f64)> = (0..40)
            .map(|i| {
                let eval = if i % 2 == 0 { 200.0 } else { 400.0 };
                (eval, 1.0 + 0.0005 * eval)
            })
            .collect();
        let wall: f64 = epochs.iter().map(|e| e.1).sum();
        tp.observe(key, 40_000, wall);
        tp.observe_epochs(key, epochs);
        let run = left(key, 25, 100_000);
        let (s, s_max, src) = tp.run_seconds(&run);
        assert_eq!(src, RateSource::Measured);
        // At the measured lengths: 100 epochs of 1.15 s; at the limit, 4700 steps more each.
        assert!((s - 115.0).abs() < 1e-9, "{s}");
        assert!(
            (s_max - (115.0 + 100.0 * 4700.0 * 0.0005)).abs() < 1e-6,
            "{s_max}"
        );
        let e = estimate(&tp, &[run, run], 2);
        assert!((e.wall_hours_max * 3600.0 - s_max).abs() < 1e-6);
        assert!((e.cpu_hours_max - 2.0 * e.wall_hours_max).abs() < 1e-12);
    }

    #[test]
    fn without_a_spread_of_evaluation_lengths_there_is_no_slope_to_extrapolate_by() {
        let key = (Robot::ANT, Arch::BASELINE, "ddpg");
        let mut tp = Throughput::default();
        // Every evaluation at 4990-5000 steps: the slope is noise, and nothing is left to add.
        let epochs: Vec<(f64, f64)> = (0..50)
            .map(|i| (4990.0 + (i % 3) as f64 * 5.0, 1.2 + (i % 7) as f64 * 0.01))
            .collect();
        tp.observe(key, 50_000, epochs.iter().map(|e| e.1).sum());
        tp.observe_epochs(key, epochs);
        let (s, s_max, _) = tp.run_seconds(&left(key, 25, 100_000));
        assert_eq!(s, s_max);
        // Timed here, an evaluation step's cost still prices the few steps below the limit.
        tp.calibrated_eval(key, 0.001, 100.0);
        let (s, s_max, _) = tp.run_seconds(&left(key, 25, 100_000));
        assert!(s_max > s && s_max - s < 100.0 * 10.0 * 0.001 + 1e-9);
    }

    #[test]
    fn a_done_run_as_long_bounds_a_run_like_it_by_its_own_time() {
        let key = (Robot::HUMANOID, Arch::BASELINE, "ddpg");
        let mut tp = Throughput::default();
        // One done run of 100 epochs whose epochs slow from 1 s to 2 s as its evaluation
        // episodes lengthen from 100 to 300 steps.
        let epochs: Vec<(f64, f64)> = (0..100)
            .map(|i| (100.0 + 2.0 * i as f64, 1.0 + 0.01 * i as f64))
            .collect();
        let walls: Vec<f64> = epochs
            .iter()
            .scan(0.0, |t, e| {
                *t += e.1;
                Some(*t)
            })
            .collect();
        tp.observe(key, 100_000, walls[99]);
        tp.observe_epochs(key, epochs);
        tp.observe_done(key, walls.clone());
        // A fresh run of the same 100 epochs: at most what that run took, not the time
        // limit's bound; a run resumed at epoch 60 at most what its last 40 epochs took.
        let fresh = left(key, 25, 100_000);
        let (s, s_max, _) = tp.run_seconds(&fresh);
        assert!((s_max - walls[99]).abs() < 1e-9, "{s_max}");
        assert!(
            (s - walls[99]).abs() < 1e-9,
            "the mean rate is this run's: {s}"
        );
        let resumed = RunLeft {
            steps: 40_000,
            epochs: 40,
            ..fresh
        };
        let (s, s_max, _) = tp.run_seconds(&resumed);
        assert!((s_max - (walls[99] - walls[59])).abs() < 1e-9, "{s_max}");
        assert!(s < s_max, "its later epochs are the slow ones");
        let e = estimate(&tp, &[fresh, resumed], 2);
        assert_eq!((e.bounded_by_done, e.runs), (2, 2));
        // A longer run than any done one goes past what was seen: the time limit's bound.
        let longer = RunLeft {
            steps: 200_000,
            epochs: 200,
            end_epoch: 200,
            ..fresh
        };
        assert!(tp.slowest_done(&longer).is_none());
        let (s, s_max, _) = tp.run_seconds(&longer);
        assert!(s_max > s + 200.0 * 4000.0 * 0.005, "{s} {s_max}");
        assert_eq!(estimate(&tp, &[longer], 1).bounded_by_done, 0);
    }

    #[test]
    fn an_epoch_timed_here_bounds_by_its_own_evaluation_length() {
        let key = (Robot::HUMANOID, Arch::COMMANDER1_CONTROLLER2, "ddpg");
        let mut tp = Throughput::default();
        tp.calibrated(key, 1000.0);
        tp.calibrated_eval(key, 0.0003, 250.0);
        let (s, s_max, src) = tp.run_seconds(&left(key, 25, 3_000_000));
        assert_eq!(src, RateSource::Calibrated);
        assert!((s - 3000.0).abs() < 1e-9);
        assert!(
            (s_max - (3000.0 + 3000.0 * 4750.0 * 0.0003)).abs() < 1e-6,
            "{s_max}"
        );
        // A rate borrowed from other actors says nothing of this cell's evaluation lengths.
        let other = (Robot::HUMANOID, Arch::BASELINE, "ddpg");
        let (s, s_max, src) = tp.run_seconds(&left(other, 25, 3_000_000));
        assert_eq!((src, s), (RateSource::Reference, s_max));
    }
}
