//! What SAC brings to the shared off-policy loop ([`crate::run::offpolicy`], SB3 2.9's
//! `OffPolicyAlgorithm` with `train_freq=1, gradient_steps=1`): its learner, a draw of the
//! squashed Gaussian policy as the behaviour action (the uniform warm-up actions are the
//! loop's), and the deterministic evaluation (the mean's tanh, scaled) as the study evaluates,
//! which the exported policy replays.

use rand::Rng;
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;

use super::learner::{SacLearner, SacState};
use super::{ENT_COEF, SacConfig};
use crate::env::{Env, EnvRng};
use crate::nn::{Actor, ActorWorkspace, ValueNet, gaussian_means, torch_init_params};
use crate::run::eval::{EvalResult, run_episodes};
use crate::run::memory::Batch;
use crate::run::offpolicy::{
    OffPolicy, OffPolicySnapshot, OffPolicyTrainer, Schedule, UpdateStats,
};
use crate::run::{
    ActionRule, Diagnostic, Diagnostics, ObsNorm, RunSetup, TrainError, TrainedPolicy,
};

/// Everything but the replay memory needed to continue a SAC run bit-identically.
pub type SacSnapshot = OffPolicySnapshot<SacConfig, SacState>;

/// One SAC run's complete mutable state: SB3's off-policy loop around [`Sac`].
pub type SacTrainer = OffPolicyTrainer<Sac>;

/// SAC on the off-policy loop: the learner and the buffers of acting with its actor.
pub struct Sac {
    learner: SacLearner,
    ws: ActorWorkspace,
    obs32: Vec<f32>,
    eval_action: Vec<f64>,
    high: f64,
}

impl Sac {
    fn around(learner: SacLearner, setup: &RunSetup<SacConfig>) -> Self {
        Sac {
            ws: learner.actor.workspace(1),
            obs32: vec![0.0; setup.robot.obs_dim()],
            eval_action: vec![0.0; setup.robot.act_dim()],
            high: setup.robot.action_high(),
            learner,
        }
    }

    /// The action SAC's deterministic evaluation takes at `obs`: the rule a SAC policy file
    /// names ([`ActionRule::TanhMean`]), so a replay of the file computes the same action.
    pub fn eval_action(&mut self, obs: &[f64]) -> &[f64] {
        for (o, &x) in self.obs32.iter_mut().zip(obs) {
            *o = x as f32;
        }
        let l = &self.learner;
        let head = l
            .actor
            .forward(&l.state.actor, &self.obs32, 1, &mut self.ws);
        let (mean, _) = head.split_at(self.eval_action.len());
        ActionRule::TanhMean.apply(mean, self.high, &mut self.eval_action);
        &self.eval_action
    }
}

fn networks(setup: &RunSetup<SacConfig>) -> Result<(Actor, ValueNet), TrainError> {
    let cfg = &setup.cfg;
    let layout = crate::arch::layout(setup.arch, setup.robot, cfg.actor_width)
        .map_err(|e| TrainError::Layout(e.to_string()))?
        .gaussian();
    let eps = cfg.layer_norm_eps as f32;
    let actor = Actor::new(layout, cfg.layer_norm, eps);
    let w = cfg.critic_width;
    let critic = ValueNet::new(
        "qf",
        setup.robot.obs_dim() + setup.robot.act_dim(),
        &[w, w],
        cfg.layer_norm,
        eps,
    );
    Ok((actor, critic))
}

impl OffPolicy for Sac {
    type Config = SacConfig;
    type State = SacState;
    const DIAGNOSTICS: &'static [Diagnostic] = super::DIAGNOSTICS;

    fn schedule(cfg: &SacConfig) -> Schedule {
        Schedule {
            buffer_size: cfg.buffer_size,
            learning_starts: cfg.learning_starts,
            batch_size: cfg.batch_size,
            gradient_steps: cfg.gradient_steps,
            steps_per_epoch: cfg.steps_per_epoch,
            eval_episodes: cfg.eval_episodes,
            timeout_terminal: cfg.timeout_terminal,
        }
    }

    /// Initial weights by PyTorch's initialiser, the critic targets equal to the critics.
    fn init(setup: &RunSetup<SacConfig>, init: &mut ChaCha8Rng) -> Result<Self, TrainError> {
        let (actor, critic) = networks(setup)?;
        let actor_params = torch_init_params(actor.params_info(), init);
        let critics = (0..setup.cfg.n_critics)
            .map(|_| critic.init_params(init))
            .collect();
        let learner = SacLearner::new(actor, critic, actor_params, critics, &setup.cfg);
        Ok(Sac::around(learner, setup))
    }

    fn from_state(setup: &RunSetup<SacConfig>, state: SacState) -> Result<Self, TrainError> {
        let (actor, critic) = networks(setup)?;
        if state.actor.len() != actor.num_params()
            || state.critics.iter().any(|c| c.len() != critic.num_params())
        {
            return Err(TrainError::Snapshot(
                "parameter counts differ from the architecture".into(),
            ));
        }
        let learner = SacLearner::from_state(actor, critic, state, &setup.cfg);
        Ok(Sac::around(learner, setup))
    }

    fn state(&self) -> &SacState {
        &self.learner.state
    }

    /// A squashed draw of the policy at `obs`.
    fn act(&mut self, _obs: &[f64], obs32: &[f32], rng: &mut ChaCha8Rng, action: &mut [f32]) {
        let a = action.len();
        let l = &self.learner;
        let head = l.actor.forward(&l.state.actor, obs32, 1, &mut self.ws);
        let (mean, log_std) = head.split_at(a);
        let noise: Vec<f64> = (0..a).map(|_| rng.sample(StandardNormal)).collect();
        let head64: Vec<f64> = mean.iter().chain(log_std).map(|&x| x.into()).collect();
        let d = super::squashed::draw(&head64, &noise, a);
        for (o, &x) in action.iter_mut().zip(&d.actions) {
            *o = x as f32;
        }
    }

    fn update(&mut self, batch: &Batch, rng: &mut ChaCha8Rng) -> UpdateStats {
        let s = self.learner.update(batch, rng);
        UpdateStats {
            actor_loss: Some(s.actor_loss),
            critic_loss: s.critic_loss,
            q_mean: s.q_mean,
        }
    }

    fn params_finite(&self) -> bool {
        let st = &self.learner.state;
        st.actor
            .iter()
            .chain(st.critics.iter().flatten())
            .all(|p| p.is_finite())
            && st.log_ent_coef.is_finite()
    }

    /// Deterministic episodes (the mean's tanh) of the current actor.
    fn evaluate(&mut self, env: &mut dyn Env, rng: &mut EnvRng, episodes: usize) -> EvalResult {
        run_episodes(env, rng, episodes, |obs, action| {
            action.copy_from_slice(self.eval_action(obs));
        })
    }

    fn diagnostics(&self) -> Diagnostics {
        Diagnostics::new([(&ENT_COEF, self.learner.ent_coef())])
    }

    /// The Gaussian head's means (the log-std outputs are left out: evaluation does not use
    /// them), read raw, through tanh and scaled: the policy of SAC's deterministic evaluation.
    fn trained_policy(snap: &SacSnapshot) -> Option<TrainedPolicy> {
        let s = &snap.setup;
        let (gaussian, _) = networks(s).ok()?;
        let layout = crate::arch::layout(s.arch, s.robot, s.cfg.actor_width)
            .ok()?
            .means();
        let eps = s.cfg.layer_norm_eps as f32;
        let means = Actor::new(layout.clone(), s.cfg.layer_norm, eps);
        let params = gaussian_means(
            gaussian.params_info(),
            means.params_info(),
            &snap.learner.actor,
        )
        .ok()?;
        Some(TrainedPolicy {
            algorithm: "sac".into(),
            robot: s.robot,
            arch: s.arch,
            layout,
            layer_norm: s.cfg.layer_norm,
            ln_eps: eps,
            params,
            obs_norm: ObsNorm::Raw,
            action_rule: ActionRule::TanhMean,
            action_high: s.robot.action_high(),
            seed: s.seed,
            epoch: snap.progress.epoch,
            eval_episodes: s.cfg.eval_episodes,
        })
    }

    fn named_params(&self) -> Vec<(String, &[f32])> {
        let st = &self.learner.state;
        let mut v = vec![("actor".to_string(), st.actor.as_slice())];
        for (i, (c, t)) in st.critics.iter().zip(&st.critic_targets).enumerate() {
            v.push((format!("critic_{i}"), c.as_slice()));
            v.push((format!("critic_{i}_target"), t.as_slice()));
        }
        v
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::arch::Arch;
    use crate::env::{Physics, Robot};

    #[test]
    fn a_snapshots_policy_replays_the_last_evaluation_bit_for_bit() {
        let cfg = SacConfig {
            learning_starts: 150,
            batch_size: 32,
            actor_width: 32,
            critic_width: 32,
            steps_per_epoch: 200,
            eval_episodes: 1,
            ..Default::default()
        };
        for arch in [Arch::BASELINE, Arch::COMMANDER2_CONTROLLER2] {
            let setup = RunSetup {
                robot: Robot::HALF_CHEETAH,
                arch,
                cfg: cfg.clone(),
                seed: 7,
                physics: Physics::default(),
            };
            let (mut t, p, _) = crate::run::export_check::train_export_and_replay::<SacTrainer>(
                setup,
                2,
                &format!("{arch:?}"),
            );
            // The means only: the output layers lose their log-std half.
            assert!(p.params.len() < t.state().actor.len());
            let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            // On any observation, the file's action is the trainer's evaluation's.
            let obs: Vec<f64> = (0..Robot::HALF_CHEETAH.obs_dim())
                .map(|i| (i as f64 * 0.37).sin() * 3.0)
                .collect();
            let ours = p.act(&obs).unwrap();
            assert_eq!(bits(&ours), bits(t.learner_mut().eval_action(&obs)));
            assert!(ours.iter().any(|a| a.abs() > 1e-3), "a trivial action");
        }
    }
}
