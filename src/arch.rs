//! The architecture catalogue: the study's actor architectures by id, as data.
//!
//! An [`Arch`] plus a robot's [`BodyPart`](crate::env::BodyPart) table resolves into an
//! [`ActorLayout`](crate::nn::ActorLayout) (see [`Arch::layout`]); a new architecture is a new
//! row here, not a new code path in the networks.

use serde::{Deserialize, Serialize};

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
