//! A trained policy as evaluation runs it, apart from its trainer: the actor's layout and
//! parameters, the observation normaliser's mean and std, the action scale, and the run's
//! seed and epoch. It is what a packed run ships as `policy.safetensors` (written and read
//! by `store::policy`) and what `wsrl play` and `wsrl render` replay, so that a published
//! number can be re-made and seen from the published file alone.

use crate::arch::Arch;
use crate::env::{Env, EnvError, EnvRng, Physics, Robot, RobotEnv, make_env_with};
use crate::nn::{Actor, ActorLayout};

use super::eval::{EvalResult, evaluate};
use super::normalizer::ObsNormalizer;
use super::policy::Policy;
use super::rng::{self, Purpose};

/// How the actor's outputs become the env's action.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ActionRule {
    /// DDPG: the tanh outputs clipped to [-1, 1], times the robot's action bound.
    ClipTanh,
}

impl ActionRule {
    /// Its name in a policy file.
    pub fn name(self) -> &'static str {
        match self {
            ActionRule::ClipTanh => "clip-tanh",
        }
    }
    /// The rule a policy file names.
    pub fn from_name(s: &str) -> Option<Self> {
        (s == "clip-tanh").then_some(ActionRule::ClipTanh)
    }
}

/// A trained actor and everything its evaluation needs.
#[derive(Clone, Debug, PartialEq)]
pub struct TrainedPolicy {
    /// The algorithm that trained it (`ddpg`).
    pub algorithm: String,
    /// The robot.
    pub robot: Robot,
    /// The architecture.
    pub arch: Arch,
    /// The actor's layout (what its parameters mean).
    pub layout: ActorLayout,
    /// Whether hidden layers have layer norm, and its epsilon.
    pub layer_norm: bool,
    /// Layer norm's epsilon.
    pub ln_eps: f32,
    /// The online actor's parameters, flat in the order of [`Actor::params_info`].
    pub params: Vec<f32>,
    /// Whether observations are normalised (else only cast to f32).
    pub normalize: bool,
    /// The normaliser's mean, as the network sees it (f32).
    pub obs_mean: Vec<f32>,
    /// The normaliser's std (f32, floored as training floors it).
    pub obs_std: Vec<f32>,
    /// Normalised observations are clipped to `[-obs_clip, obs_clip]`.
    pub obs_clip: f32,
    /// The action rule.
    pub action_rule: ActionRule,
    /// The robot's action bound the rule scales by.
    pub action_high: f64,
    /// The run seed (its evaluation env's reset noise derives from it).
    pub seed: u64,
    /// Epochs trained: the policy is the one the epoch's evaluation ran.
    pub epoch: u32,
    /// Evaluation episodes per epoch in training.
    pub eval_episodes: usize,
}

impl TrainedPolicy {
    /// The actor network (checked against the parameters).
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
        Ok(actor)
    }

    /// The normaliser as evaluation uses it.
    pub fn normalizer(&self) -> ObsNormalizer {
        ObsNormalizer::from_mean_std(
            self.obs_mean.clone(),
            self.obs_std.clone(),
            self.obs_clip,
            self.normalize,
        )
    }

    /// The env action for one observation.
    pub fn act(&self, obs: &[f64]) -> Result<Vec<f64>, String> {
        let actor = self.actor()?;
        let mut policy = Policy::new(&actor, self.action_high);
        policy.act(&actor, &self.params, &self.normalizer(), obs);
        Ok(policy.env_action().to_vec())
    }

    /// A fresh evaluation env with `physics` and its random stream where they stood when
    /// epoch `epoch`'s evaluation began in training (`epoch` 0: this policy's own epoch).
    /// The evaluation env's stream is used by its resets only, so replaying the resets of
    /// the evaluations before (each epoch's `eval_episodes`) puts it there; with the
    /// training's policy at that epoch, its episodes are the recorded ones bit for bit.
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
        let actor = self.actor().map_err(PlayError::Policy)?;
        let (mut env, mut rng) = self.eval_env_at(epoch, physics)?;
        let mut policy = Policy::new(&actor, self.action_high);
        Ok(evaluate(
            &mut env,
            &mut rng,
            &actor,
            &self.params,
            &self.normalizer(),
            episodes,
            &mut policy,
        ))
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
        let actor = self.actor().map_err(PlayError::Policy)?;
        let (mut env, mut rng) = self.eval_env_at(epoch, physics)?;
        let mut policy = Policy::new(&actor, self.action_high);
        let normalizer = self.normalizer();
        let mut obs = vec![0.0; env.obs_dim()];
        env.reset(&mut rng, &mut obs);
        on_step(&env, &vec![0.0; env.act_dim()], 0.0);
        for _ in 0..max_steps {
            policy.act(&actor, &self.params, &normalizer, &obs);
            let action = policy.env_action().to_vec();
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
