//! The actor's declarative layout: trunk widths, then one output layer or a list of
//! weight-sharing controllers (branches per limb group, shared hidden and output layers).
//! Architectures compile to it ([`crate::arch::layout`]); [`super::ActorOf`] builds the network.

use serde::{Deserialize, Serialize};

use super::params::ParamInfo;

/// A declarative actor: trunk widths, then either one output layer or a list of
/// weight-sharing controllers. Built from an architecture by [`crate::arch::layout`].
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct ActorLayout {
    /// Observation dimension.
    pub obs_dim: usize,
    /// Action dimension.
    pub act_dim: usize,
    /// Name scope of the trunk layers (`actor` for the baseline, `commander` otherwise).
    pub trunk_scope: String,
    /// Widths of the trunk's Dense+LN+ReLU layers (baseline `[128, 128]`; commander `[128]`
    /// or `[]`, in which case the branches read the observation).
    pub trunk: Vec<usize>,
    /// What follows the trunk.
    pub head: ActorHead,
    /// What the outputs go through last: tanh (DDPG's actions) or nothing (the mean and
    /// log-std of a Gaussian policy, see [`ActorLayout::gaussian`]).
    #[serde(default, skip_serializing_if = "ActorOutput::is_tanh")]
    pub output: ActorOutput,
}

/// The last step of an actor's outputs.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ActorOutput {
    /// `tanh`: deterministic actions in [-1, 1] (DDPG).
    #[default]
    Tanh,
    /// The pre-activations as they are (the parameters of a distribution).
    Linear,
}

impl ActorOutput {
    /// Whether this is the default, [`ActorOutput::Tanh`].
    pub fn is_tanh(&self) -> bool {
        *self == ActorOutput::Tanh
    }
}

/// The part of an actor after its trunk.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum ActorHead {
    /// One final Dense(act_dim) layer (`<trunk_scope>/output`), then tanh: the baseline.
    Dense,
    /// Weight-sharing controllers (§4.4), in order.
    Controllers(Vec<ControllerLayout>),
}

/// One shared controller and the limbs (action index groups) it drives.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct ControllerLayout {
    /// Name scope (`leg`, `hip-knee`, `body-half`).
    pub name: String,
    /// Action indices per group; all groups have the same length L (the output width).
    pub groups: Vec<Vec<usize>>,
    /// Width of the unshared per-group branch layer (controller width, or a bottleneck).
    pub branch_width: usize,
    /// Widths of the shared hidden layers (`[]` or `[u]`).
    pub hidden: Vec<usize>,
}

impl ControllerLayout {
    /// Output width L (the group length).
    pub fn out_dim(&self) -> usize {
        self.groups.first().map_or(0, Vec::len)
    }
}

impl ActorLayout {
    /// The same actor as a Gaussian policy's head (SAC, PPO): `2 × act_dim` linear outputs,
    /// the mean of every joint then its log-std, each written by the controller (and limb)
    /// that drives the joint, so limbs that share a controller's weights share both. The
    /// commander and branches are unchanged; only each output layer doubles its width.
    pub fn gaussian(&self) -> ActorLayout {
        let a = self.act_dim;
        let head = match &self.head {
            ActorHead::Dense => ActorHead::Dense,
            ActorHead::Controllers(cs) => ActorHead::Controllers(
                cs.iter()
                    .map(|c| ControllerLayout {
                        groups: c
                            .groups
                            .iter()
                            .map(|g| g.iter().copied().chain(g.iter().map(|&i| i + a)).collect())
                            .collect(),
                        ..c.clone()
                    })
                    .collect(),
            ),
        };
        ActorLayout {
            act_dim: 2 * a,
            head,
            output: ActorOutput::Linear,
            ..self.clone()
        }
    }

    /// The deterministic actor of a Gaussian head's means alone: this layout (the one
    /// [`ActorLayout::gaussian`] doubles) with linear outputs, one per joint. Its parameters
    /// are [`gaussian_means`] of the Gaussian head's: what SAC's evaluation uses of it.
    pub fn means(&self) -> ActorLayout {
        ActorLayout {
            output: ActorOutput::Linear,
            ..self.clone()
        }
    }

    /// Checks the layout: positive widths, equal-length non-empty groups, indices in range,
    /// and every action index written by at least one group (as the original asserts).
    pub fn validate(&self) -> Result<(), String> {
        if self.obs_dim == 0 || self.act_dim == 0 {
            return Err("obs_dim and act_dim must be positive".into());
        }
        if self.trunk.contains(&0) {
            return Err("trunk widths must be positive".into());
        }
        match &self.head {
            ActorHead::Dense => {
                if self.trunk.is_empty() {
                    return Err("a dense head needs at least one trunk layer".into());
                }
            }
            ActorHead::Controllers(cs) => {
                if cs.is_empty() {
                    return Err("no controllers".into());
                }
                for c in cs {
                    if c.groups.is_empty() || c.out_dim() == 0 {
                        return Err(format!("controller '{}' has no (or empty) groups", c.name));
                    }
                    if c.groups.iter().any(|g| g.len() != c.out_dim()) {
                        return Err(format!("controller '{}': groups differ in length", c.name));
                    }
                    if c.branch_width == 0 || c.hidden.contains(&0) {
                        return Err(format!("controller '{}': zero width", c.name));
                    }
                    if let Some(&i) = c.groups.iter().flatten().find(|&&i| i >= self.act_dim) {
                        return Err(format!(
                            "controller '{}': action index {i} >= {}",
                            c.name, self.act_dim
                        ));
                    }
                }
                let counts = self.coverage();
                if let Some(i) = counts.iter().position(|&k| k == 0) {
                    return Err(format!("action index {i} is written by no group"));
                }
            }
        }
        Ok(())
    }

    /// How many groups write each action index (all 1 for the baseline).
    pub fn coverage(&self) -> Vec<usize> {
        let mut counts = vec![0usize; self.act_dim];
        match &self.head {
            ActorHead::Dense => counts.fill(1),
            ActorHead::Controllers(cs) => {
                for &i in cs.iter().flat_map(|c| c.groups.iter().flatten()) {
                    if i < counts.len() {
                        counts[i] += 1;
                    }
                }
            }
        }
        counts
    }
}

/// The parameters of an actor of [`ActorLayout::means`] (variables `means`) taken from
/// `params`, those of the actor of [`ActorLayout::gaussian`] (variables `gaussian`) of the
/// same layout: every variable as it is, but the output layers' kernels and biases, whose
/// first half of columns (the means; the second half is the log-stds) it keeps. Each output
/// is its own column of its layer and is scattered into the joints in the same order, so the
/// means' actor computes the Gaussian head's means bit for bit.
pub fn gaussian_means(
    gaussian: &[ParamInfo],
    means: &[ParamInfo],
    params: &[f32],
) -> Result<Vec<f32>, String> {
    let mut out = Vec::with_capacity(means.iter().map(|m| m.len).sum());
    for m in means {
        let g = gaussian
            .iter()
            .find(|g| g.name == m.name)
            .ok_or_else(|| format!("the Gaussian head has no variable '{}'", m.name))?;
        let src = params
            .get(g.range())
            .ok_or_else(|| format!("'{}' lies past the parameters' end", g.name))?;
        let (mut gs, mut ms) = (g.shape.clone(), m.shape.clone());
        let (gw, mw) = (gs.pop().unwrap_or(1), ms.pop().unwrap_or(1));
        if gs != ms || (gw != mw && gw != 2 * mw) {
            return Err(format!(
                "'{}' is {:?} in the Gaussian head and {:?} in its means",
                m.name, g.shape, m.shape
            ));
        }
        // Row-major: each row's first `mw` of `gw` columns.
        for row in src.chunks_exact(gw) {
            out.extend_from_slice(&row[..mw]);
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::arch::{Arch, layout};
    use crate::env::Robot;
    use crate::nn::Actor;

    #[test]
    fn the_means_actor_computes_the_gaussian_heads_means_bit_for_bit() {
        for arch in [Arch::BASELINE, Arch::COMMANDER2_CONTROLLER2] {
            let base = layout(arch, Robot::ANT, 16).unwrap();
            let gaussian = Actor::new(base.gaussian(), true, 1e-5);
            let means = Actor::new(base.means(), true, 1e-5);
            let params: Vec<f32> = (0..gaussian.num_params())
                .map(|i| (i as f32 * 0.618).sin() * 0.3)
                .collect();
            let mine =
                gaussian_means(gaussian.params_info(), means.params_info(), &params).expect("fits");
            assert_eq!(mine.len(), means.num_params());
            let obs: Vec<f32> = (0..base.obs_dim).map(|i| (i as f32 * 0.37).cos()).collect();
            let a = base.act_dim;
            let head = gaussian.forward(&params, &obs, 1, &mut gaussian.workspace(1))[..a].to_vec();
            let out = means
                .forward(&mine, &obs, 1, &mut means.workspace(1))
                .to_vec();
            let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(&out), bits(&head), "{arch:?}");
        }
        // Another architecture's variables do not fit: an error naming the variable.
        let g = Actor::new(
            layout(Arch::BASELINE, Robot::ANT, 16).unwrap().gaussian(),
            false,
            1e-5,
        );
        let m = Actor::new(
            layout(Arch::BASELINE, Robot::ANT, 32).unwrap().means(),
            false,
            1e-5,
        );
        let err = gaussian_means(g.params_info(), m.params_info(), &vec![0.0; g.num_params()])
            .unwrap_err();
        assert!(err.contains("actor/dense_0/kernel"), "{err}");
    }
}
