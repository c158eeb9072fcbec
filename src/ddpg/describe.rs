//! The networks a DDPG cell trains, as `wsrl arch show` prints them: the actor's layers and
//! variables (in the original's creation order) and the critic's, with parameter counts.

use serde::Serialize;

use super::DdpgConfig;
use crate::arch::{Arch, ArchError, layout};
use crate::env::Robot;
use crate::nn::{ActorHead, ParamInfo};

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
    let layout = layout(arch, robot, cfg.actor_width)?;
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
        (Robot::WALKER2D, Arch::BASELINE, 20102),
        (Robot::WALKER2D, Arch::COMMANDER2_CONTROLLER1, 19523),
        (Robot::WALKER2D, Arch::COMMANDER1_CONTROLLER2, 7043),
        (Robot::WALKER2D, Arch::COMMANDER2_CONTROLLER2, 23811),
        (Robot::HALF_CHEETAH, Arch::BASELINE, 20102),
        (Robot::HALF_CHEETAH, Arch::COMMANDER2_CONTROLLER1, 19523),
        (Robot::HALF_CHEETAH, Arch::COMMANDER1_CONTROLLER2, 7043),
        (Robot::HALF_CHEETAH, Arch::COMMANDER2_CONTROLLER2, 23811),
        (Robot::ANT, Arch::BASELINE, 32392),
        (Robot::ANT, Arch::COMMANDER2_CONTROLLER1, 31426),
        (Robot::ANT, Arch::COMMANDER1_CONTROLLER2, 15778),
        (Robot::ANT, Arch::COMMANDER2_CONTROLLER2, 32546),
        (Robot::ANT, Arch::COMMANDER2_BOTTLENECK8_CONTROLLER2, 19202),
        (Robot::ANT, Arch::COMMANDER2_BOTTLENECK4_CONTROLLER2, 16978),
        (Robot::ANT, Arch::COMMANDER2_BOTTLENECK2_CONTROLLER2, 15866),
        (Robot::HUMANOID, Arch::BASELINE, 67473),
        (Robot::HUMANOID, Arch::COMMANDER2_CONTROLLER1, 65538),
        (Robot::HUMANOID, Arch::COMMANDER1_CONTROLLER2, 50842),
        (Robot::HUMANOID, Arch::COMMANDER2_CONTROLLER2, 67610),
        (Robot::HUMANOID, Arch::MIRRORED_SHALLOW, 65930),
        (Robot::HUMANOID, Arch::MIRRORED_DEEP, 53450),
    ];

    #[test]
    fn parameter_counts_match_the_original_logs() {
        let cfg = DdpgConfig::default();
        for &(robot, arch, want) in ACTOR_COUNTS {
            let d = describe(arch, robot, &cfg).unwrap();
            assert_eq!(d.actor.params, want, "{robot} {arch}");
            let critic_want = match robot {
                Robot::WALKER2D | Robot::HALF_CHEETAH => 6017,
                Robot::ANT => 12161,
                Robot::HUMANOID => 29697,
                other => panic!("no logged critic count for {other}"),
            };
            assert_eq!(d.critic.params, critic_want, "{robot} critic");
            let sum: usize = d.actor.vars.iter().map(|v| v.len).sum();
            assert_eq!(sum, want);
        }
    }

    #[test]
    fn ant_balanced_shapes_match_the_logged_order() {
        let d = describe(
            Arch::COMMANDER2_CONTROLLER2,
            Robot::ANT,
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
        let d = describe(Arch::BASELINE, Robot::WALKER2D, &DdpgConfig::default()).unwrap();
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
            Arch::COMMANDER2_CONTROLLER2,
            Robot::HUMANOID,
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
        let d = describe(Arch::COMMANDER2_CONTROLLER2, Robot::ANT, &cfg).unwrap();
        // 32546 minus 2·(128 + 4·32 + 32)
        assert_eq!(d.actor.params, 32546 - 2 * (128 + 4 * 32 + 32));
        assert_eq!(d.critic.params, 12161 - 2 * 128);
        assert!(d.actor.vars.iter().all(|v| !v.name.contains("/ln/")));
    }
}
