//! Training throughput: env steps per second of the default algorithm's full schedule (DDPG's:
//! rollouts of the perturbed actor, 25 gradient steps per 50-step cycle, noise adaptation),
//! evaluation left out, on one thread. The core's multiply-add peak is measured just before and after, so the
//! figure can be read against the speed of the core it ran on ([`super::peak`]).

use std::time::{Duration, Instant};

use serde::Serialize;

use crate::arch::Arch;
use crate::env::Robot;
use crate::run::{Agent, EpochRecord, Flow, RunSetup, RunSink, TrainError, WithAgent};
use crate::spec::Algorithm;

/// What `bench train` measured.
#[derive(Clone, Debug, Serialize)]
pub struct TrainBench {
    /// The robot.
    pub env: String,
    /// The architecture.
    pub arch: String,
    /// Env steps timed (after one warm-up epoch).
    pub steps: u64,
    /// Seconds they took.
    pub seconds: f64,
    /// Env steps per second, evaluation excluded.
    pub steps_per_s: f64,
    /// Gradient steps per second over the same time.
    pub updates_per_s: f64,
    /// The core's f32 multiply-add peak just before the timed run, in G/s (`None` without
    /// vector FMA).
    pub core_peak_gmacs_before: Option<f64>,
    /// The same just after it.
    pub core_peak_gmacs_after: Option<f64>,
}

/// How long each peak measurement runs.
const PEAK_TIME: Duration = Duration::from_millis(300);

struct Count;
impl<A> RunSink<A> for Count {
    fn on_epoch(&mut self, _: &A, _: &EpochRecord) -> Flow {
        Flow::Continue
    }
}

/// One untimed warm-up epoch, the core's peak, `epochs` timed epochs, the peak again:
/// (peak before, seconds, peak after), for whichever trainer the algorithm has.
struct Timed {
    robot: Robot,
    arch: Arch,
    epochs: u32,
}

impl WithAgent for Timed {
    type Output = Result<(Option<f64>, f64, Option<f64>), TrainError>;
    fn with<A: Agent>(self, cfg: &A::Config) -> Self::Output {
        let mut t = A::start(RunSetup {
            robot: self.robot,
            arch: self.arch,
            cfg: cfg.clone(),
            seed: 0,
            physics: Default::default(),
        })?;
        t.train_to(1, &mut Count)?;
        let before = super::peak::fma_peak(PEAK_TIME);
        let start = Instant::now();
        t.train_to(1 + self.epochs, &mut Count)?;
        let seconds = start.elapsed().as_secs_f64();
        let after = super::peak::fma_peak(PEAK_TIME);
        Ok((before, seconds, after))
    }
}

/// Trains `robot` x `arch` with the default algorithm (DDPG) for about `steps` env steps
/// with evaluation switched off and reports the rate. One warm-up epoch (memory fill, page
/// faults) is not timed.
pub fn bench_train(robot: Robot, arch: Arch, steps: u64) -> Result<TrainBench, TrainError> {
    let algorithm = Algorithm::default().with_eval_episodes(0);
    let per_epoch = algorithm.steps_per_epoch() as u64;
    let updates_per_epoch =
        (algorithm.updates_per_kilostep() * algorithm.steps_per_epoch() / 1000) as f64;
    let epochs = steps.div_ceil(per_epoch).max(1) as u32;
    let (before, seconds, after) = algorithm.with_agent(Timed {
        robot,
        arch,
        epochs,
    })?;
    let timed = u64::from(epochs) * per_epoch;
    Ok(TrainBench {
        env: robot.id().into(),
        arch: arch.id().into(),
        steps: timed,
        seconds,
        steps_per_s: timed as f64 / seconds,
        updates_per_s: f64::from(epochs) * updates_per_epoch / seconds,
        core_peak_gmacs_before: before.map(|x| x / 1e9),
        core_peak_gmacs_after: after.map(|x| x / 1e9),
    })
}
