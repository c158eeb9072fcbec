//! A trained policy as evaluation runs it, apart from its trainer: the actor's layout and
//! parameters, how an observation becomes the network's input ([`ObsNorm`]), how its outputs
//! become the env's action ([`ActionRule`]), and the run's seed and epoch. It is what a packed
//! run ships as `policy.safetensors` (written and read by `store::policy`) and what `wsrl
//! play` and `wsrl render` replay, so that a published number can be re-made and seen from
//! the published file alone. Every algorithm's deterministic evaluation is one pair of an
//! observation rule and an action rule: DDPG's normaliser and clipped tanh, SAC's raw
//! observations and the tanh of its Gaussian's mean, PPO's `VecNormalize` statistics and its
//! Gaussian's mean clipped to the bounds. SAC's and PPO's evaluations call the same rules.

use crate::arch::Arch;
use crate::env::{Env, EnvError, EnvRng, Physics, Robot, RobotEnv, make_env_with};
use crate::nn::{Actor, ActorLayout, ActorWorkspace};

use super::eval::{EvalResult, run_episodes};
use super::normalizer::{ObsNormalizer, normalize_mean_var};
use super::rng::{self, Purpose};

/// How the actor's outputs become the env's action.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ActionRule {
    /// DDPG: the tanh outputs clipped to [-1, 1], times the robot's action bound.
    ClipTanh,
    /// SAC: the tanh of the Gaussian head's mean (the squashed policy's deterministic
    /// action, `sac::squashed`), in f32, times the robot's action bound.
    TanhMean,
    /// PPO: the Gaussian's mean, clipped to the robot's action bounds (in f64; unscaled, the
    /// network's outputs are in the env's units).
    ClipMean,
}

impl ActionRule {
    /// Every rule, for listing and parsing.
    pub const ALL: [ActionRule; 3] = [
        ActionRule::ClipTanh,
        ActionRule::TanhMean,
        ActionRule::ClipMean,
    ];

    /// Its name in a policy file.
    pub fn name(self) -> &'static str {
        match self {
            ActionRule::ClipTanh => "clip-tanh",
            ActionRule::TanhMean => "tanh-mean",
            ActionRule::ClipMean => "clip-mean",
        }
    }

    /// The rule a policy file names.
    pub fn from_name(s: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|r| r.name() == s)
    }

    /// The env action for the actor's outputs `out` (one row), with the robot's bound
    /// `action_high`: what the trainers' deterministic evaluations do, operation for
    /// operation (SAC's and PPO's call this).
    pub fn apply(self, out: &[f32], action_high: f64, env_action: &mut [f64]) {
        let pairs = env_action.iter_mut().zip(out);
        match self {
            ActionRule::ClipTanh => {
                for (e, &m) in pairs {
                    *e = f64::from(m.clamp(-1.0, 1.0)) * action_high;
                }
            }
            ActionRule::TanhMean => {
                for (e, &m) in pairs {
                    *e = f64::from(m.tanh()) * action_high;
                }
            }
            ActionRule::ClipMean => {
                for (e, &m) in pairs {
                    *e = f64::from(m).clamp(-action_high, action_high);
                }
            }
        }
    }
}

/// How an observation becomes the actor's input.
#[derive(Clone, Debug, PartialEq)]
pub enum ObsNorm {
    /// DDPG's running normaliser as evaluation reads it ([`ObsNormalizer`]): the observation
    /// in f32, `clip((obs - mean) / std, ±clip)` in f32; when `enabled` is false only the
    /// cast (the statistics still ship, as the run kept them).
    MeanStd {
        /// Whether observations are normalised (else only cast to f32).
        enabled: bool,
        /// The mean, as the network sees it (f32).
        mean: Vec<f32>,
        /// The std (f32, floored as training floors it).
        std: Vec<f32>,
        /// Normalised observations are clipped to `[-clip, clip]`.
        clip: f32,
    },
    /// PPO's `VecNormalize` (`ppo::normalize`): `clip((obs - mean) / sqrt(var + eps), ±clip)`
    /// in f64 with the training's running statistics, then cast to f32.
    MeanVar {
        /// The running mean (f64, as training keeps it).
        mean: Vec<f64>,
        /// The running population variance (f64).
        var: Vec<f64>,
        /// Normalised observations are clipped to `[-clip, clip]`.
        clip: f64,
        /// Added to the variance under the root.
        eps: f64,
    },
    /// The observation cast to f32, nothing else (SAC's networks read raw observations; PPO
    /// with `normalize_observations` off).
    Raw,
}

impl ObsNorm {
    /// Its name in a policy file (`wsrl-policy/2`'s `obs_norm`).
    pub fn name(&self) -> &'static str {
        match self {
            ObsNorm::MeanStd { .. } => "mean-std",
            ObsNorm::MeanVar { .. } => "mean-var",
            ObsNorm::Raw => "none",
        }
    }

    /// Checks that its statistics have `obs_dim` values each (a file's tensors could not
    /// fit the layout otherwise).
    pub fn check(&self, obs_dim: usize) -> Result<(), String> {
        let lens = match self {
            ObsNorm::MeanStd { mean, std, .. } => [("mean", mean.len()), ("std", std.len())],
            ObsNorm::MeanVar { mean, var, .. } => [("mean", mean.len()), ("var", var.len())],
            ObsNorm::Raw => return Ok(()),
        };
        match lens.into_iter().find(|&(_, n)| n != obs_dim) {
            Some((name, n)) => Err(format!(
                "the observation {name} has {n} values, the layout {obs_dim} dimensions"
            )),
            None => Ok(()),
        }
    }
}

/// A trained actor and everything its evaluation needs.
#[derive(Clone, Debug, PartialEq)]
pub struct TrainedPolicy {
    /// The algorithm that trained it (`ddpg`, `sac`, `ppo`).
    pub algorithm: String,
    /// The robot.
    pub robot: Robot,
    /// The architecture.
    pub arch: Arch,
    /// The actor's layout (what its parameters mean): for SAC and PPO the architecture's
    /// layout with linear outputs, one per joint (the mean of its Gaussian).
    pub layout: ActorLayout,
    /// Whether hidden layers have layer norm, and its epsilon.
    pub layer_norm: bool,
    /// Layer norm's epsilon.
    pub ln_eps: f32,
    /// The online actor's parameters, flat in the order of [`Actor::params_info`].
    pub params: Vec<f32>,
    /// How observations become the actor's input.
    pub obs_norm: ObsNorm,
    /// How the actor's outputs become the env's action.
    pub action_rule: ActionRule,
    /// The robot's action bound the rule scales or clips by.
    pub action_high: f64,
    /// The run seed (its evaluation env's reset noise derives from it).
    pub seed: u64,
    /// Epochs trained: the policy is the one the epoch's evaluation ran.
    pub epoch: u32,
    /// Evaluation episodes per epoch in training.
    pub eval_episodes: usize,
}

/// One observation -> action step of a [`TrainedPolicy`], with its buffers.
pub(super) struct Acting<'p> {
    policy: &'p TrainedPolicy,
    actor: Actor,
    ws: ActorWorkspace,
    normalizer: Option<ObsNormalizer>,
    obs32: Vec<f32>,
    input: Vec<f32>,
    env_action: Vec<f64>,
}

impl<'p> Acting<'p> {
    pub(super) fn new(policy: &'p TrainedPolicy) -> Result<Self, String> {
        let actor = policy.actor()?;
        let d = actor.obs_dim();
        let normalizer = match &policy.obs_norm {
            ObsNorm::MeanStd {
                enabled,
                mean,
                std,
                clip,
            } => Some(ObsNormalizer::from_mean_std(
                mean.clone(),
                std.clone(),
                *clip,
                *enabled,
            )),
            ObsNorm::MeanVar { .. } | ObsNorm::Raw => None,
        };
        Ok(Acting {
            ws: actor.workspace(1),
            obs32: vec![0.0; d],
            input: vec![0.0; d],
            env_action: vec![0.0; actor.act_dim()],
            normalizer,
            actor,
            policy,
        })
    }

    /// The env action for `obs`, as the training's evaluation computed it.
    pub(super) fn act(&mut self, obs: &[f64]) -> &[f64] {
        let p = self.policy;
        match (&self.normalizer, &p.obs_norm) {
            // DDPG's: the cast, then its f32 normaliser (`Some` exactly for `MeanStd`).
            (Some(n), _) => {
                for (o, &x) in self.obs32.iter_mut().zip(obs) {
                    *o = x as f32;
                }
                n.normalize(&self.obs32, &mut self.input);
            }
            (
                None,
                ObsNorm::MeanVar {
                    mean,
                    var,
                    clip,
                    eps,
                },
            ) => normalize_mean_var(obs, mean, var, *clip, *eps, &mut self.input),
            (None, _) => {
                for (o, &x) in self.input.iter_mut().zip(obs) {
                    *o = x as f32;
                }
            }
        }
        let out = self.actor.forward(&p.params, &self.input, 1, &mut self.ws);
        p.action_rule
            .apply(out, p.action_high, &mut self.env_action);
        &self.env_action
    }
}

impl TrainedPolicy {
    /// The actor network (checked against the parameters and the observation statistics).
    pub fn actor(&self) -> Result<Actor, String> {
        self.layout.validate()?;
        let actor = Actor::new(self.layout.clone(), self.layer_norm, self.ln_eps);
        if actor.num_params() != self.params.len() {
            return Err(format!(
                "the layout has {} parameters, the file {}",
                actor.num_params(),
                self.params.len()
            ));
        }
        self.obs_norm.check(self.layout.obs_dim)?;
        Ok(actor)
    }

    /// The env action for one observation.
    pub fn act(&self, obs: &[f64]) -> Result<Vec<f64>, String> {
        Ok(Acting::new(self)?.act(obs).to_vec())
    }

    /// A fresh evaluation env with `physics` and its random stream where they stood when
    /// epoch `epoch`'s evaluation began in training (`epoch` 0: this policy's own epoch).
    /// The evaluation env's stream is used by its resets only (every algorithm's), so
    /// replaying the resets of the evaluations before (each epoch's `eval_episodes`) puts it
    /// there; with the training's policy at that epoch, its episodes are the recorded ones
    /// bit for bit.
    pub fn eval_env_at(
        &self,
        epoch: u32,
        physics: &Physics,
    ) -> Result<(RobotEnv, EnvRng), PlayError> {
        let epoch = if epoch == 0 { self.epoch } else { epoch };
        let mut env = make_env_with(self.robot, None, physics)?;
        let mut rng = rng::stream(self.seed, Purpose::EvalEnv);
        let mut scratch = vec![0.0; env.obs_dim()];
        let before = u64::from(epoch.saturating_sub(1)) * self.eval_episodes as u64;
        for _ in 0..before {
            env.reset(&mut rng, &mut scratch);
        }
        Ok((env, rng))
    }

    /// `episodes` noise-free episodes from [`TrainedPolicy::eval_env_at`]`(epoch)`.
    pub fn evaluate(
        &self,
        epoch: u32,
        episodes: usize,
        physics: &Physics,
    ) -> Result<EvalResult, PlayError> {
        let mut acting = Acting::new(self).map_err(PlayError::Policy)?;
        let (mut env, mut rng) = self.eval_env_at(epoch, physics)?;
        Ok(run_episodes(&mut env, &mut rng, episodes, |obs, action| {
            action.copy_from_slice(acting.act(obs));
        }))
    }

    /// The first episode of epoch `epoch`'s evaluation, step by step: `on_step(env, action,
    /// reward)` after each env step, for up to `max_steps` steps. The same episode (so the
    /// same return, at the full length) as the recorded evaluation's first: what `wsrl
    /// render` films and the report's coordination plots draw.
    pub fn episode(
        &self,
        epoch: u32,
        physics: &Physics,
        max_steps: usize,
        mut on_step: impl FnMut(&RobotEnv, &[f64], f64),
    ) -> Result<(), PlayError> {
        let mut acting = Acting::new(self).map_err(PlayError::Policy)?;
        let (mut env, mut rng) = self.eval_env_at(epoch, physics)?;
        let mut obs = vec![0.0; env.obs_dim()];
        env.reset(&mut rng, &mut obs);
        on_step(&env, &vec![0.0; env.act_dim()], 0.0);
        for _ in 0..max_steps {
            let action = acting.act(&obs).to_vec();
            let step = env.step(&action, &mut obs);
            on_step(&env, &action, step.reward);
            if step.terminated || step.truncated {
                break;
            }
        }
        Ok(())
    }

    /// The first observation of epoch `epoch`'s evaluation and the action the policy takes
    /// on it: what another implementation of the forward pass (the docs' numpy one) checks
    /// itself against.
    pub fn first_step(
        &self,
        epoch: u32,
        physics: &Physics,
    ) -> Result<(Vec<f64>, Vec<f64>), PlayError> {
        let (mut env, mut rng) = self.eval_env_at(epoch, physics)?;
        let mut obs = vec![0.0; env.obs_dim()];
        env.reset(&mut rng, &mut obs);
        let action = self.act(&obs).map_err(PlayError::Policy)?;
        Ok((obs, action))
    }
}

/// Why a policy could not be replayed.
#[derive(Debug, thiserror::Error)]
pub enum PlayError {
    /// The env could not be built.
    #[error(transparent)]
    Env(#[from] EnvError),
    /// The policy does not fit its layout.
    #[error("policy: {0}")]
    Policy(String),
}

/// Test support for the trainers' export tests: `policy`'s evaluation (as many episodes as
/// the record has) gives the recorded one (a record's `eval_returns` and `eval_lengths`) bit
/// for bit, and the episode `wsrl render` films and the report's Gaits draw gives its first.
#[cfg(test)]
pub(crate) fn assert_replays_record(
    policy: &TrainedPolicy,
    returns: &[f64],
    lengths: &[u32],
    what: &str,
) {
    use crate::env::TIME_LIMIT;
    let r = policy
        .evaluate(0, lengths.len(), &Physics::default())
        .unwrap();
    let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    assert_eq!(bits(&r.returns), bits(returns), "{what}");
    assert_eq!(r.lengths, lengths, "{what}");
    let (mut total, mut steps) = (0.0, 0u32);
    policy
        .episode(0, &Physics::default(), TIME_LIMIT, |_, _, reward| {
            total += reward;
            steps += 1;
        })
        .unwrap();
    assert_eq!(total.to_bits(), returns[0].to_bits(), "{what}");
    assert_eq!(steps - 1, lengths[0], "{what}");
    // `wsrl play --explain` tells the same episodes: same returns and lengths, terms that add
    // up to the return, and an early end named by the task's health check.
    let stories = policy
        .explain(0, lengths.len(), &Physics::default())
        .unwrap();
    for (s, (&ret, &len)) in stories.iter().zip(returns.iter().zip(lengths)) {
        assert_eq!((s.ret.to_bits(), s.length), (ret.to_bits(), len), "{what}");
        let per_step: f64 = s.per_step.iter().map(|(_, v)| v).sum();
        let mean = ret / f64::from(len);
        assert!(
            (per_step - mean).abs() <= 1e-9 * mean.abs().max(1.0),
            "{what}: {s:?}"
        );
        assert!((0.0..=1.0).contains(&s.at_bound), "{what}: {s:?}");
        let by_limit = s.ended == "the time limit";
        assert_eq!(by_limit, len as usize == TIME_LIMIT, "{what}: {s:?}");
        assert!(by_limit || s.ended.contains("outside"), "{what}: {s:?}");
    }
    assert_eq!(stories.len(), lengths.len(), "{what}");
}
