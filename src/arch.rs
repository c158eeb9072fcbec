//! The architecture catalogue: the study's actor architectures by id, as data.
//!
//! An [`Arch`] plus a robot's [`BodyPart`] table resolves into an
//! [`ActorLayout`] (see [`Arch::layout`]); a new architecture is a new
//! row here, not a new code path in the networks.

use serde::{Deserialize, Serialize};

use crate::env::{BodyPart, Robot};
use crate::nn::{ActorHead, ActorLayout, ControllerLayout};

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

/// Everything the project knows about one architecture: its names, its shape (from which
/// [`layout`] builds the actor on any robot, hence its parameter counts) and its colour in
/// every figure. One row per architecture of [`CATALOGUE`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ArchDef {
    /// The architecture this row describes.
    pub arch: Arch,
    /// The id used in specs, stores and the reference CSV.
    pub id: &'static str,
    /// The name used in the paper's figures and this project's legends.
    pub paper_name: &'static str,
    /// The `sharing_` name of the original fork's run directories.
    pub fork_name: &'static str,
    /// The label of dense notes and tables: "C2-C1", "C2-B2-C2".
    pub short_name: &'static str,
    /// Layer counts; `None` for the baseline, which has no controllers.
    pub shape: Option<ArchShape>,
    /// Its colour in every figure, legend and sparkline (matplotlib's tab10, in catalogue
    /// order).
    pub color: (u8, u8, u8),
}

const fn shape(
    commander_hidden: usize,
    controller_hidden: usize,
    bottleneck: Option<usize>,
    mirrored: bool,
) -> Option<ArchShape> {
    Some(ArchShape {
        commander_hidden,
        controller_hidden,
        bottleneck,
        mirrored,
    })
}

/// The study's architectures, in the report's legend order (`ddpg-spec.md` §4.4).
pub const CATALOGUE: [ArchDef; 9] = [
    ArchDef {
        arch: Arch::Baseline,
        id: "baseline",
        paper_name: "Baseline",
        fork_name: "none",
        short_name: "Baseline",
        shape: None,
        color: (31, 119, 180),
    },
    ArchDef {
        arch: Arch::Commander2Controller1,
        id: "commander2-controller1",
        paper_name: "Commander-2-Controller-1",
        fork_name: "shallow",
        short_name: "C2-C1",
        shape: shape(1, 0, None, false),
        color: (255, 127, 14),
    },
    ArchDef {
        arch: Arch::Commander1Controller2,
        id: "commander1-controller2",
        paper_name: "Commander-1-Controller-2",
        fork_name: "deep",
        short_name: "C1-C2",
        shape: shape(0, 1, None, false),
        color: (44, 160, 44),
    },
    ArchDef {
        arch: Arch::Commander2Controller2,
        id: "commander2-controller2",
        paper_name: "Commander-2-Controller-2",
        fork_name: "balanced",
        short_name: "C2-C2",
        shape: shape(1, 1, None, false),
        color: (214, 39, 40),
    },
    ArchDef {
        arch: Arch::Commander2Bottleneck8Controller2,
        id: "commander2-bottleneck8-controller2",
        paper_name: "Commander-2-Bottleneck-8-Controller-2",
        fork_name: "balancedbottleneck",
        short_name: "C2-B8-C2",
        shape: shape(1, 1, Some(8), false),
        color: (148, 103, 189),
    },
    ArchDef {
        arch: Arch::Commander2Bottleneck4Controller2,
        id: "commander2-bottleneck4-controller2",
        paper_name: "Commander-2-Bottleneck-4-Controller-2",
        fork_name: "balancedbottlebottleneck",
        short_name: "C2-B4-C2",
        shape: shape(1, 1, Some(4), false),
        color: (140, 86, 75),
    },
    ArchDef {
        arch: Arch::Commander2Bottleneck2Controller2,
        id: "commander2-bottleneck2-controller2",
        paper_name: "Commander-2-Bottleneck-2-Controller-2",
        fork_name: "balancedbottlebottlebottleneck",
        short_name: "C2-B2-C2",
        shape: shape(1, 1, Some(2), false),
        color: (227, 119, 194),
    },
    ArchDef {
        arch: Arch::MirroredShallow,
        id: "mirrored-shallow",
        paper_name: "Mirrored-Shallow",
        fork_name: "halfmirrored",
        short_name: "Mirrored-S",
        shape: shape(1, 0, None, true),
        color: (188, 189, 34),
    },
    ArchDef {
        arch: Arch::MirroredDeep,
        id: "mirrored-deep",
        paper_name: "Mirrored-Deep",
        fork_name: "fullmirrored",
        short_name: "Mirrored-D",
        shape: shape(0, 1, None, true),
        color: (23, 190, 207),
    },
];

impl Arch {
    /// Every architecture, in the report's legend order (the catalogue's).
    pub const ALL: [Arch; 9] = {
        let mut all = [Arch::Baseline; 9];
        let mut i = 0;
        while i < all.len() {
            all[i] = CATALOGUE[i].arch;
            i += 1;
        }
        all
    };

    /// Its row of the catalogue.
    pub fn def(self) -> &'static ArchDef {
        // The catalogue lists the variants in declaration order (a test pins it).
        &CATALOGUE[self as usize]
    }

    /// The id used in specs, stores and the reference CSV.
    pub fn id(self) -> &'static str {
        self.def().id
    }

    /// The name used in the paper's figures and this project's legends.
    pub fn paper_name(self) -> &'static str {
        self.def().paper_name
    }

    /// The `sharing_` name of the original fork's run directories.
    pub fn fork_name(self) -> &'static str {
        self.def().fork_name
    }

    /// The label of dense notes and tables: "C2-C1", "C2-B2-C2".
    pub fn short_name(self) -> &'static str {
        self.def().short_name
    }

    /// Layer counts; `None` for the baseline, which has no controllers.
    pub fn shape(self) -> Option<ArchShape> {
        self.def().shape
    }

    /// Whether its controllers read the commander through a bottleneck narrower than their
    /// width (Figure 5's architectures).
    pub fn has_bottleneck(self) -> bool {
        self.shape().is_some_and(|s| s.bottleneck.is_some())
    }

    /// Parses an id, a fork name or a paper name (case-insensitive).
    pub fn from_id(s: &str) -> Option<Arch> {
        let s = s.trim();
        CATALOGUE
            .iter()
            .find(|d| {
                d.id.eq_ignore_ascii_case(s)
                    || d.fork_name.eq_ignore_ascii_case(s)
                    || d.paper_name.eq_ignore_ascii_case(s)
            })
            .map(|d| d.arch)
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
    pub fn layout(self, robot: Robot, actor_width: usize) -> Result<ActorLayout, ArchError> {
        layout(self, robot, actor_width)
    }
}

/// Resolves an architecture on a robot into an actor layout (`ddpg-spec.md` §4.3-4.7).
///
/// Baseline: obs → `actor_width` → `actor_width` → nA (the commander's width is a layout
/// parameter, so the catalogue needs nothing of the algorithm that trains it). The others: `commander_hidden` trunk
/// layers of `actor_width`, then per body part a controller with one branch per limb (width =
/// the part's width, or the bottleneck), `controller_hidden` shared hidden layers of the part's
/// width, and a shared output of the limb's length. Mirrored variants use the robot's
/// mirrored body halves and fail on robots that have none; bottlenecks apply to any robot
/// (the paper ran them on Ant only).
pub fn layout(arch: Arch, robot: Robot, actor_width: usize) -> Result<ActorLayout, ArchError> {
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
            trunk: vec![actor_width; 2],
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
                trunk: vec![actor_width; shape.commander_hidden],
                head: ActorHead::Controllers(controllers),
            }
        }
    };
    layout.validate().map_err(err)?;
    Ok(layout)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_catalogue_lists_every_variant_once_in_declaration_order() {
        for (i, d) in CATALOGUE.iter().enumerate() {
            assert_eq!(d.arch as usize, i, "{}", d.id);
            assert_eq!(Arch::from_id(d.id), Some(d.arch));
            assert_eq!(Arch::from_id(d.fork_name), Some(d.arch));
            assert_eq!(Arch::from_id(d.paper_name), Some(d.arch));
        }
        let ids: std::collections::BTreeSet<&str> = CATALOGUE.iter().map(|d| d.id).collect();
        assert_eq!(ids.len(), CATALOGUE.len());
    }

    #[test]
    fn mirrored_needs_mirrored_halves() {
        let width = 128;
        for robot in [Robot::Walker2d, Robot::HalfCheetah, Robot::Ant] {
            for arch in [Arch::MirroredShallow, Arch::MirroredDeep] {
                let e = layout(arch, robot, width).unwrap_err();
                assert_eq!((e.arch, e.robot), (arch, robot));
            }
        }
        // every other pair builds
        for robot in Robot::ALL {
            for arch in Arch::ALL {
                let mirrored = arch.shape().is_some_and(|s| s.mirrored);
                assert_eq!(
                    layout(arch, robot, width).is_ok(),
                    !mirrored || robot == Robot::Humanoid,
                    "{robot} {arch}"
                );
            }
        }
        let l = layout(Arch::MirroredDeep, Robot::Humanoid, width).unwrap();
        assert_eq!(l.coverage()[..4], [2, 2, 2, 1]);
    }
}
