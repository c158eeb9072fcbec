//! The architecture catalogue: the study's actor architectures by id, as data.
//!
//! An [`Arch`] plus a robot's [`BodyPart`] table resolves into an
//! [`ActorLayout`] (see [`Arch::layout`]); a new architecture is a new
//! row here, not a new code path in the networks.

use serde::{Deserialize, Serialize};

use crate::ddpg::DdpgConfig;
use crate::env::{BodyPart, Robot};
use crate::nn::{ActorHead, ActorLayout, ControllerLayout, ParamInfo};

/// An actor architecture of the study, by the id used in specs, stores and reports.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Arch {
    /// Plain 2x128 MLP (fork name `none`).
    Baseline,
    /// 1 commander hidden layer + per-limb branch + shared output layer (fork `shallow`).
    Commander2Controller1,
    /// Per-limb branch on the observation + shared hidden + shared output (fork `deep`).
    Commander1Controller2,
    /// 1 commander hidden layer + branch + shared hidden + shared output (fork `balanced`).
    Commander2Controller2,
    /// `commander2-controller2` with an 8-unit branch (command bottleneck; Ant in the paper).
    Commander2Bottleneck8Controller2,
    /// `commander2-controller2` with a 4-unit branch.
    Commander2Bottleneck4Controller2,
    /// `commander2-controller2` with a 2-unit branch.
    Commander2Bottleneck2Controller2,
    /// Humanoid only: one body-half controller for both halves, no hidden layer (`halfmirrored`).
    MirroredShallow,
    /// Humanoid only: body-half controller with a hidden layer, no commander (`fullmirrored`).
    MirroredDeep,
}

/// How many layers of each kind an architecture has; see `ddpg-spec.md` §4.4.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ArchShape {
    /// Commander hidden layers before the branches (0 or 1; baseline: 2 and no controllers).
    pub commander_hidden: usize,
    /// Hidden layers inside each shared controller (0 or 1).
    pub controller_hidden: usize,
    /// Branch width override (bottleneck); `None` = the controller width.
    pub bottleneck: Option<usize>,
    /// Use the robot's mirrored body halves instead of its parts.
    pub mirrored: bool,
}

impl Arch {
    /// Every architecture, in the report's legend order.
    pub const ALL: [Arch; 9] = [
        Arch::Baseline,
        Arch::Commander2Controller1,
        Arch::Commander1Controller2,
        Arch::Commander2Controller2,
        Arch::Commander2Bottleneck8Controller2,
        Arch::Commander2Bottleneck4Controller2,
        Arch::Commander2Bottleneck2Controller2,
        Arch::MirroredShallow,
        Arch::MirroredDeep,
    ];

    /// The id used in specs, stores and the reference CSV.
    pub fn id(self) -> &'static str {
        match self {
            Arch::Baseline => "baseline",
            Arch::Commander2Controller1 => "commander2-controller1",
            Arch::Commander1Controller2 => "commander1-controller2",
            Arch::Commander2Controller2 => "commander2-controller2",
            Arch::Commander2Bottleneck8Controller2 => "commander2-bottleneck8-controller2",
            Arch::Commander2Bottleneck4Controller2 => "commander2-bottleneck4-controller2",
            Arch::Commander2Bottleneck2Controller2 => "commander2-bottleneck2-controller2",
            Arch::MirroredShallow => "mirrored-shallow",
            Arch::MirroredDeep => "mirrored-deep",
        }
    }

    /// The name used in the paper's figures and this project's legends.
    pub fn paper_name(self) -> &'static str {
        match self {
            Arch::Baseline => "Baseline",
            Arch::Commander2Controller1 => "Commander-2-Controller-1",
            Arch::Commander1Controller2 => "Commander-1-Controller-2",
            Arch::Commander2Controller2 => "Commander-2-Controller-2",
            Arch::Commander2Bottleneck8Controller2 => "Commander-2-Bottleneck-8-Controller-2",
            Arch::Commander2Bottleneck4Controller2 => "Commander-2-Bottleneck-4-Controller-2",
            Arch::Commander2Bottleneck2Controller2 => "Commander-2-Bottleneck-2-Controller-2",
            Arch::MirroredShallow => "Mirrored-Shallow",
            Arch::MirroredDeep => "Mirrored-Deep",
        }
    }

    /// The `sharing_` name of the original fork's run directories.
    pub fn fork_name(self) -> &'static str {
        match self {
            Arch::Baseline => "none",
            Arch::Commander2Controller1 => "shallow",
            Arch::Commander1Controller2 => "deep",
            Arch::Commander2Controller2 => "balanced",
            Arch::Commander2Bottleneck8Controller2 => "balancedbottleneck",
            Arch::Commander2Bottleneck4Controller2 => "balancedbottlebottleneck",
            Arch::Commander2Bottleneck2Controller2 => "balancedbottlebottlebottleneck",
            Arch::MirroredShallow => "halfmirrored",
            Arch::MirroredDeep => "fullmirrored",
        }
    }

    /// Parses an id, a fork name or a paper name (case-insensitive).
    pub fn from_id(s: &str) -> Option<Arch> {
        let s = s.trim();
        Arch::ALL.into_iter().find(|a| {
            a.id().eq_ignore_ascii_case(s)
                || a.fork_name().eq_ignore_ascii_case(s)
                || a.paper_name().eq_ignore_ascii_case(s)
        })
    }

    /// Layer counts; `None` for the baseline, which has no controllers.
    pub fn shape(self) -> Option<ArchShape> {
        let s = |c, k, b, m| {
            Some(ArchShape {
                commander_hidden: c,
                controller_hidden: k,
                bottleneck: b,
                mirrored: m,
            })
        };
        match self {
            Arch::Baseline => None,
            Arch::Commander2Controller1 => s(1, 0, None, false),
            Arch::Commander1Controller2 => s(0, 1, None, false),
            Arch::Commander2Controller2 => s(1, 1, None, false),
            Arch::Commander2Bottleneck8Controller2 => s(1, 1, Some(8), false),
            Arch::Commander2Bottleneck4Controller2 => s(1, 1, Some(4), false),
            Arch::Commander2Bottleneck2Controller2 => s(1, 1, Some(2), false),
            Arch::MirroredShallow => s(1, 0, None, true),
            Arch::MirroredDeep => s(0, 1, None, true),
        }
    }
}

impl std::fmt::Display for Arch {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.id())
    }
}

impl std::str::FromStr for Arch {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Arch::from_id(s).ok_or_else(|| {
            let known: Vec<_> = Arch::ALL.iter().map(|a| a.id()).collect();
            format!("unknown architecture '{s}' (known: {})", known.join(", "))
        })
    }
}

/// An architecture that cannot be built for a robot.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("architecture {arch} does not fit {robot}: {reason}")]
pub struct ArchError {
    /// The architecture asked for.
    pub arch: Arch,
    /// The robot asked for.
    pub robot: Robot,
    /// Why not.
    pub reason: String,
}

impl Arch {
    /// The actor layout of this architecture on `robot`; see [`layout`].
    pub fn layout(self, robot: Robot, cfg: &DdpgConfig) -> Result<ActorLayout, ArchError> {
        layout(self, robot, cfg)
    }
}

/// Resolves an architecture on a robot into an actor layout (`ddpg-spec.md` §4.3-4.7).
///
/// Baseline: obs → `actor_width` → `actor_width` → nA. The others: `commander_hidden` trunk
/// layers of `actor_width`, then per body part a controller with one branch per limb (width =
/// the part's width, or the bottleneck), `controller_hidden` shared hidden layers of the part's
/// width, and a shared output of the limb's length. Mirrored variants use the robot's
/// mirrored body halves and fail on robots that have none; bottlenecks apply to any robot
/// (the paper ran them on Ant only).
pub fn layout(arch: Arch, robot: Robot, cfg: &DdpgConfig) -> Result<ActorLayout, ArchError> {
    let err = |reason: String| ArchError {
        arch,
        robot,
        reason,
    };
    let (obs_dim, act_dim) = (robot.obs_dim(), robot.act_dim());
    let layout = match arch.shape() {
        None => ActorLayout {
            obs_dim,
            act_dim,
            trunk_scope: "actor".into(),
            trunk: vec![cfg.actor_width; 2],
            head: ActorHead::Dense,
        },
        Some(shape) => {
            let parts: &[BodyPart] = if shape.mirrored {
                robot.mirrored_parts().ok_or_else(|| {
                    err(format!(
                        "{} has no mirrored body halves",
                        robot.short_name()
                    ))
                })?
            } else {
                robot.parts()
            };
            let controllers = parts
                .iter()
                .map(|part| ControllerLayout {
                    name: part.name.to_string(),
                    groups: part.groups.iter().map(|g| g.to_vec()).collect(),
                    branch_width: shape.bottleneck.unwrap_or(part.width),
                    hidden: vec![part.width; shape.controller_hidden],
                })
                .collect();
            ActorLayout {
                obs_dim,
                act_dim,
                trunk_scope: "commander".into(),
                trunk: vec![cfg.actor_width; shape.commander_hidden],
                head: ActorHead::Controllers(controllers),
            }
        }
    };
    layout.validate().map_err(err)?;
    Ok(layout)
}

/// One layer of an actor, for display.
#[derive(Clone, Debug, PartialEq, Eq, Serialize)]
pub struct LayerRow {
    /// Scope (`commander/dense_0`, `leg/branch_1`, `leg/hidden_0`, `leg/output`).
    pub name: String,
    /// `dense+ln+relu`, `dense+relu` or `dense` (linear).
    pub op: String,
    /// Input width.
    pub input: usize,
    /// Output width.
    pub output: usize,
    /// How many limbs run through it (more than 1: shared, batched over the limbs).
    pub applied_to: usize,
}

/// A network's variables as the original lists them, and its parameter count.
#[derive(Clone, Debug, PartialEq, Eq, Serialize)]
pub struct NetDescription {
    /// Total parameters.
    pub params: usize,
    /// Variables in creation order.
    pub vars: Vec<ParamInfo>,
}

/// What `wsrl arch show` prints.
#[derive(Clone, Debug, PartialEq, Eq, Serialize)]
pub struct ArchDescription {
    /// Gym id.
    pub env: String,
    /// Architecture id.
    pub arch: String,
    /// Paper name.
    pub paper_name: String,
    /// Fork name (`sharing_...`).
    pub fork_name: String,
    /// Observation dimension.
    pub obs_dim: usize,
    /// Action dimension.
    pub act_dim: usize,
    /// Layer norm in hidden layers.
    pub layer_norm: bool,
    /// Actor layers in forward order.
    pub layers: Vec<LayerRow>,
    /// Actor variables.
    pub actor: NetDescription,
    /// Critic variables.
    pub critic: NetDescription,
}

/// Describes the actor and critic of `arch` on `robot`.
pub fn describe(arch: Arch, robot: Robot, cfg: &DdpgConfig) -> Result<ArchDescription, ArchError> {
    let layout = layout(arch, robot, cfg)?;
    let eps = cfg.layer_norm_eps as f32;
    let actor = crate::nn::Actor::new(layout.clone(), cfg.layer_norm, eps);
    let critic = crate::nn::Critic::new(
        robot.obs_dim(),
        robot.act_dim(),
        cfg.critic_width,
        cfg.layer_norm,
        eps,
    );
    let hidden_op = if cfg.layer_norm {
        "dense+ln+relu"
    } else {
        "dense+relu"
    };
    let row = |name: String, op: &str, input, output, applied_to| LayerRow {
        name,
        op: op.into(),
        input,
        output,
        applied_to,
    };
    let mut layers = Vec::new();
    let mut width = layout.obs_dim;
    for (i, &w) in layout.trunk.iter().enumerate() {
        layers.push(row(
            format!("{}/dense_{i}", layout.trunk_scope),
            hidden_op,
            width,
            w,
            1,
        ));
        width = w;
    }
    match &layout.head {
        ActorHead::Dense => layers.push(row(
            format!("{}/output", layout.trunk_scope),
            "dense",
            width,
            layout.act_dim,
            1,
        )),
        ActorHead::Controllers(cs) => {
            for c in cs {
                for g in 0..c.groups.len() {
                    layers.push(row(
                        format!("{}/branch_{g}", c.name),
                        hidden_op,
                        width,
                        c.branch_width,
                        1,
                    ));
                }
                let mut w = c.branch_width;
                for (i, &u) in c.hidden.iter().enumerate() {
                    layers.push(row(
                        format!("{}/hidden_{i}", c.name),
                        hidden_op,
                        w,
                        u,
                        c.groups.len(),
                    ));
                    w = u;
                }
                layers.push(row(
                    format!("{}/output", c.name),
                    "dense",
                    w,
                    c.out_dim(),
                    c.groups.len(),
                ));
            }
        }
    }
    Ok(ArchDescription {
        env: robot.id().into(),
        arch: arch.id().into(),
        paper_name: arch.paper_name().into(),
        fork_name: arch.fork_name().into(),
        obs_dim: robot.obs_dim(),
        act_dim: robot.act_dim(),
        layer_norm: cfg.layer_norm,
        layers,
        actor: NetDescription {
            params: actor.num_params(),
            vars: actor.params_info().to_vec(),
        },
        critic: NetDescription {
            params: critic.num_params(),
            vars: critic.params_info().to_vec(),
        },
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every (robot, arch) pair of `ddpg-spec.md` §4.5 with the logged actor parameter count.
    const ACTOR_COUNTS: &[(Robot, Arch, usize)] = &[
        (Robot::Walker2d, Arch::Baseline, 20102),
        (Robot::Walker2d, Arch::Commander2Controller1, 19523),
        (Robot::Walker2d, Arch::Commander1Controller2, 7043),
        (Robot::Walker2d, Arch::Commander2Controller2, 23811),
        (Robot::HalfCheetah, Arch::Baseline, 20102),
        (Robot::HalfCheetah, Arch::Commander2Controller1, 19523),
        (Robot::HalfCheetah, Arch::Commander1Controller2, 7043),
        (Robot::HalfCheetah, Arch::Commander2Controller2, 23811),
        (Robot::Ant, Arch::Baseline, 32392),
        (Robot::Ant, Arch::Commander2Controller1, 31426),
        (Robot::Ant, Arch::Commander1Controller2, 15778),
        (Robot::Ant, Arch::Commander2Controller2, 32546),
        (Robot::Ant, Arch::Commander2Bottleneck8Controller2, 19202),
        (Robot::Ant, Arch::Commander2Bottleneck4Controller2, 16978),
        (Robot::Ant, Arch::Commander2Bottleneck2Controller2, 15866),
        (Robot::Humanoid, Arch::Baseline, 67473),
        (Robot::Humanoid, Arch::Commander2Controller1, 65538),
        (Robot::Humanoid, Arch::Commander1Controller2, 50842),
        (Robot::Humanoid, Arch::Commander2Controller2, 67610),
        (Robot::Humanoid, Arch::MirroredShallow, 65930),
        (Robot::Humanoid, Arch::MirroredDeep, 53450),
    ];

    #[test]
    fn parameter_counts_match_the_original_logs() {
        let cfg = DdpgConfig::default();
        for &(robot, arch, want) in ACTOR_COUNTS {
            let d = describe(arch, robot, &cfg).unwrap();
            assert_eq!(d.actor.params, want, "{robot} {arch}");
            let critic_want = match robot {
                Robot::Walker2d | Robot::HalfCheetah => 6017,
                Robot::Ant => 12161,
                Robot::Humanoid => 29697,
            };
            assert_eq!(d.critic.params, critic_want, "{robot} critic");
            let sum: usize = d.actor.vars.iter().map(|v| v.len).sum();
            assert_eq!(sum, want);
        }
    }

    #[test]
    fn ant_balanced_shapes_match_the_logged_order() {
        let d = describe(
            Arch::Commander2Controller2,
            Robot::Ant,
            &DdpgConfig::default(),
        )
        .unwrap();
        let shapes: Vec<Vec<usize>> = d.actor.vars.iter().map(|v| v.shape.clone()).collect();
        let mut want: Vec<Vec<usize>> = vec![
            vec![111, 128],
            vec![128],
            vec![128],
            vec![128],
            vec![128, 32],
            vec![32],
            vec![32],
            vec![32],
            vec![32, 32],
            vec![32],
            vec![32],
            vec![32],
            vec![32, 2],
            vec![2],
        ];
        for _ in 0..3 {
            want.extend([vec![128, 32], vec![32], vec![32], vec![32]]);
        }
        assert_eq!(shapes, want);
        let names: Vec<&str> = d.actor.vars.iter().map(|v| v.name.as_str()).collect();
        assert_eq!(
            &names[..6],
            [
                "commander/dense_0/kernel",
                "commander/dense_0/bias",
                "commander/dense_0/ln/beta",
                "commander/dense_0/ln/gamma",
                "leg/branch_0/kernel",
                "leg/branch_0/bias",
            ]
        );
        assert_eq!(names[8], "leg/hidden_0/kernel");
        assert_eq!(names[11], "leg/hidden_0/ln/gamma");
        assert_eq!(names[12], "leg/output/kernel");
        assert_eq!(names[14], "leg/branch_1/kernel");
        assert_eq!(names.len(), 26);
        assert!(
            d.actor
                .vars
                .iter()
                .filter(|v| v.output_layer)
                .all(|v| v.name.starts_with("leg/output"))
        );
    }

    #[test]
    fn critic_and_baseline_variables() {
        let d = describe(Arch::Baseline, Robot::Walker2d, &DdpgConfig::default()).unwrap();
        let critic: Vec<(&str, Vec<usize>)> = d
            .critic
            .vars
            .iter()
            .map(|v| (v.name.as_str(), v.shape.clone()))
            .collect();
        assert_eq!(
            critic,
            [
                ("critic/dense_0/kernel", vec![17, 64]),
                ("critic/dense_0/bias", vec![64]),
                ("critic/dense_0/ln/beta", vec![64]),
                ("critic/dense_0/ln/gamma", vec![64]),
                ("critic/dense_1/kernel", vec![70, 64]),
                ("critic/dense_1/bias", vec![64]),
                ("critic/dense_1/ln/beta", vec![64]),
                ("critic/dense_1/ln/gamma", vec![64]),
                ("critic/output/kernel", vec![64, 1]),
                ("critic/output/bias", vec![1]),
            ]
        );
        let names: Vec<&str> = d.actor.vars.iter().map(|v| v.name.as_str()).collect();
        assert_eq!(names[0], "actor/dense_0/kernel");
        assert_eq!(names[4], "actor/dense_1/kernel");
        assert_eq!(names[8..], ["actor/output/kernel", "actor/output/bias"]);
    }

    #[test]
    fn humanoid_controllers_in_creation_order() {
        let d = describe(
            Arch::Commander2Controller2,
            Robot::Humanoid,
            &DdpgConfig::default(),
        )
        .unwrap();
        let kernels: Vec<&str> = d
            .actor
            .vars
            .iter()
            .filter(|v| v.name.ends_with("kernel"))
            .map(|v| v.name.as_str())
            .collect();
        assert_eq!(
            kernels,
            [
                "commander/dense_0/kernel",
                "abdomen/branch_0/kernel",
                "abdomen/hidden_0/kernel",
                "abdomen/output/kernel",
                "hip-knee/branch_0/kernel",
                "hip-knee/hidden_0/kernel",
                "hip-knee/output/kernel",
                "hip-knee/branch_1/kernel",
                "arm/branch_0/kernel",
                "arm/hidden_0/kernel",
                "arm/output/kernel",
                "arm/branch_1/kernel",
            ]
        );
    }

    #[test]
    fn layer_norm_off_drops_the_ln_variables() {
        let cfg = DdpgConfig {
            layer_norm: false,
            ..DdpgConfig::default()
        };
        let d = describe(Arch::Commander2Controller2, Robot::Ant, &cfg).unwrap();
        // 32546 minus 2·(128 + 4·32 + 32)
        assert_eq!(d.actor.params, 32546 - 2 * (128 + 4 * 32 + 32));
        assert_eq!(d.critic.params, 12161 - 2 * 128);
        assert!(d.actor.vars.iter().all(|v| !v.name.contains("/ln/")));
    }

    #[test]
    fn mirrored_needs_mirrored_halves() {
        let cfg = DdpgConfig::default();
        for robot in [Robot::Walker2d, Robot::HalfCheetah, Robot::Ant] {
            for arch in [Arch::MirroredShallow, Arch::MirroredDeep] {
                let e = layout(arch, robot, &cfg).unwrap_err();
                assert_eq!((e.arch, e.robot), (arch, robot));
            }
        }
        // every other pair builds
        for robot in Robot::ALL {
            for arch in Arch::ALL {
                let mirrored = arch.shape().is_some_and(|s| s.mirrored);
                assert_eq!(
                    layout(arch, robot, &cfg).is_ok(),
                    !mirrored || robot == Robot::Humanoid,
                    "{robot} {arch}"
                );
            }
        }
        let l = layout(Arch::MirroredDeep, Robot::Humanoid, &cfg).unwrap();
        assert_eq!(l.coverage()[..4], [2, 2, 2, 1]);
    }
}
