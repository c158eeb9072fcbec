//! Rates measured on the machine at hand for cells the store has no runs of, so that an
//! estimate holds here and not only on the reference machine (whose fixed table was off by 2x
//! for Ant on a slower host). One epoch of the cell's real schedule (rollouts, gradient steps,
//! noise adaptation, evaluation) is timed per robot and architecture; the rates are cached
//! per host, CPU and code (the committed sources and locked dependencies, so a commit of docs
//! or results keeps them) in `$XDG_CACHE_HOME/wsrl/rates.json` (else `~/.cache/wsrl/`), so a
//! machine pays the seconds once.
//!
//! An epoch-1 rate is a lower bound of the cost of later epochs where evaluation episodes get
//! longer as the robot learns to stay up (Walker2d, Humanoid); the store's own measured rates
//! replace it once runs exist. So the cost of one evaluation step is timed too (env steps of
//! random actions through the evaluation loop: the actor's forward pass, a few percent of a
//! MuJoCo step, is left out), which prices the estimate's upper bound.

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::time::Instant;

use crate::arch::Arch;
use crate::env::{EnvRng, Physics, Robot, make_env_with};
use crate::run::eval::run_episodes;
use crate::run::{Agent, RunSetup, WithAgent};
use crate::spec::Algorithm;
use crate::store::HostInfo;
use rand::{Rng, SeedableRng};

/// The cache file, if a cache directory can be named.
fn cache_path() -> Option<PathBuf> {
    let base = std::env::var_os("XDG_CACHE_HOME")
        .map(PathBuf::from)
        .or_else(|| std::env::var_os("HOME").map(|h| PathBuf::from(h).join(".cache")))?;
    Some(base.join("wsrl").join("rates.json"))
}

/// Evaluation env steps timed for an evaluation step's cost (Humanoid: ~0.6 s).
const EVAL_STEPS_TIMED: u32 = 2000;

/// One cell's timing on this machine.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Calibration {
    /// Env steps per second over the timed epoch, evaluation included.
    pub rate: f64,
    /// Seconds per evaluation env step.
    pub eval_s_per_step: f64,
    /// Evaluation env steps of the timed epoch (the level `rate` holds at).
    pub eval_steps: f64,
}

/// The rates timed on this machine, as cached: read once, written back after each new one.
pub struct Rates {
    /// This host, CPU and code: what a cached rate holds for, besides the cell.
    machine: String,
    cached: BTreeMap<String, f64>,
}

impl Rates {
    /// The cache as it is on disk (empty if absent or unreadable).
    pub fn load() -> Rates {
        let h = HostInfo::current();
        Rates {
            machine: format!(
                "{}|{}|{}",
                h.hostname,
                h.cpu_model.unwrap_or_default(),
                env!("WSRL_BUILD_CODE")
            ),
            cached: cache_path()
                .and_then(|p| std::fs::read(p).ok())
                .and_then(|b| serde_json::from_slice(&b).ok())
                .unwrap_or_default(),
        }
    }

    /// The cell's cost-bearing fields, after the machine's (DDPG's key is as it was before
    /// there were other algorithms, so its cached rates still hold).
    fn key(&self, robot: Robot, arch: Arch, algorithm: &Algorithm) -> String {
        let (r, a) = (robot.id(), arch.id());
        match algorithm {
            Algorithm::Ddpg(c) => format!(
                "{}|{r}|{a}|train_steps={}|eval_episodes={}",
                self.machine, c.train_steps, c.eval_episodes
            ),
            Algorithm::Sac(c) => format!(
                "{}|{r}|{a}|sac|batch={}|width={}x{}|gradient_steps={}|eval_episodes={}",
                self.machine,
                c.batch_size,
                c.actor_width,
                c.critic_width,
                c.gradient_steps,
                c.eval_episodes
            ),
            Algorithm::Ppo(c) => format!(
                "{}|{r}|{a}|ppo|n_steps={}|batch={}|epochs={}|width={}x{}|eval_episodes={}",
                self.machine,
                c.n_steps,
                c.batch_size,
                c.n_epochs,
                c.actor_width,
                c.value_width,
                c.eval_episodes
            ),
            Algorithm::Td3(c) => format!(
                "{}|{r}|{a}|td3|batch={}|width={:?}x{:?}|gradient_steps={}|policy_delay={}|eval_episodes={}",
                self.machine,
                c.batch_size,
                c.actor_widths,
                c.critic_widths,
                c.gradient_steps,
                c.policy_delay,
                c.eval_episodes
            ),
        }
    }

    /// The cached timing of `robot` x `arch` with `algorithm`.
    pub fn get(&self, robot: Robot, arch: Arch, algorithm: &Algorithm) -> Option<Calibration> {
        let key = self.key(robot, arch, algorithm);
        let field = |name: &str| self.cached.get(&format!("{key}|{name}")).copied();
        Some(Calibration {
            rate: *self.cached.get(&key)?,
            eval_s_per_step: field("eval_s_per_step")?,
            eval_steps: field("eval_steps")?,
        })
    }

    /// Times one epoch of `robot` x `arch` with `algorithm` on this thread, and an evaluation
    /// step, and caches them. SAC's and TD3's epochs are timed with training from their first
    /// step (the random-action warm-up would time env steps alone).
    pub fn measure(
        &mut self,
        robot: Robot,
        arch: Arch,
        algorithm: &Algorithm,
        physics: Physics,
    ) -> Result<Calibration, String> {
        /// One epoch of seed 0, timed, for whichever trainer the algorithm has: seconds and
        /// evaluation steps.
        struct TimeEpoch {
            robot: Robot,
            arch: Arch,
            physics: Physics,
        }
        impl WithAgent for TimeEpoch {
            type Output = Result<(f64, f64), String>;
            fn with<A: Agent>(self, cfg: &A::Config) -> Self::Output {
                let mut t = A::start(RunSetup {
                    robot: self.robot,
                    arch: self.arch,
                    cfg: cfg.clone(),
                    seed: 0,
                    physics: self.physics,
                })
                .map_err(|e| e.to_string())?;
                let start = Instant::now();
                let record = t.next_epoch().map_err(|e| e.to_string())?;
                let eval_steps = record.eval_lengths.iter().map(|&l| f64::from(l)).sum();
                Ok((start.elapsed().as_secs_f64().max(1e-6), eval_steps))
            }
        }
        let mut timed = algorithm.clone();
        match &mut timed {
            Algorithm::Sac(c) => c.learning_starts = 0,
            Algorithm::Td3(c) => c.learning_starts = 0,
            Algorithm::Ddpg(_) | Algorithm::Ppo(_) => {}
        }
        let (seconds, eval_steps) = timed.with_agent(TimeEpoch {
            robot,
            arch,
            physics,
        })?;
        let c = Calibration {
            rate: algorithm.steps_per_epoch() as f64 / seconds,
            eval_s_per_step: time_eval_step(robot, &physics)?,
            eval_steps,
        };
        let key = self.key(robot, arch, algorithm);
        self.cached
            .insert(format!("{key}|eval_s_per_step"), c.eval_s_per_step);
        self.cached
            .insert(format!("{key}|eval_steps"), c.eval_steps);
        self.cached.insert(key, c.rate);
        self.save();
        Ok(c)
    }

    fn save(&self) {
        let Some(path) = cache_path() else { return };
        let Some(dir) = path.parent() else { return };
        // A cache: failing to write it only costs the next estimate its seconds again.
        let tmp = path.with_extension(format!("{}.tmp", std::process::id()));
        let ok = std::fs::create_dir_all(dir).is_ok()
            && serde_json::to_vec_pretty(&self.cached)
                .ok()
                .is_some_and(|b| std::fs::write(&tmp, b).is_ok());
        if !ok || std::fs::rename(&tmp, &path).is_err() {
            let _ = std::fs::remove_file(&tmp);
        }
    }
}

/// Seconds per env step of `robot` through the evaluation loop, random actions, episodes
/// from fresh resets until [`EVAL_STEPS_TIMED`] steps.
fn time_eval_step(robot: Robot, physics: &Physics) -> Result<f64, String> {
    let mut env = make_env_with(robot, None, physics).map_err(|e| e.to_string())?;
    let mut rng = EnvRng::seed_from_u64(0);
    let mut draw = EnvRng::seed_from_u64(1);
    let ctrl = env.sim().model().actuator_ctrlrange().to_vec();
    let (mut steps, start) = (0u32, Instant::now());
    while steps < EVAL_STEPS_TIMED {
        let r = run_episodes(&mut env, &mut rng, 1, |_, a| {
            for (a, [lo, hi]) in a.iter_mut().zip(&ctrl) {
                *a = lo + (hi - lo) * draw.random::<f64>();
            }
        });
        steps += r.lengths.iter().sum::<u32>();
    }
    Ok(start.elapsed().as_secs_f64() / f64::from(steps))
}
