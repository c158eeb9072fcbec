//! The paper's nine architectures (`ddpg-spec.md` §4.4), one row of plain data each, in the
//! report's legend order. Their forms are what a spec would declare for them.

use super::form::{ArchForm, Commander, Controllers};
use super::{Arch, ArchDef};

const fn form(
    commander: usize,
    controllers: Controllers,
    controller_hidden: usize,
    bottleneck: Option<usize>,
) -> Option<ArchForm> {
    Some(ArchForm {
        commander: Commander::Layers(commander),
        controllers,
        controller_hidden,
        bottleneck,
    })
}

/// The study's architectures, in the report's legend order; row `i` is `Arch::ALL[i]`.
pub static CATALOGUE: [ArchDef; 9] = [
    ArchDef {
        arch: Arch::BASELINE,
        id: "baseline",
        paper_name: "Baseline",
        fork_name: "none",
        short_name: "Baseline",
        form: form(2, Controllers::None, 0, None),
        color: (31, 119, 180),
    },
    ArchDef {
        arch: Arch::COMMANDER2_CONTROLLER1,
        id: "commander2-controller1",
        paper_name: "Commander-2-Controller-1",
        fork_name: "shallow",
        short_name: "C2-C1",
        form: form(1, Controllers::Parts, 0, None),
        color: (255, 127, 14),
    },
    ArchDef {
        arch: Arch::COMMANDER1_CONTROLLER2,
        id: "commander1-controller2",
        paper_name: "Commander-1-Controller-2",
        fork_name: "deep",
        short_name: "C1-C2",
        form: form(0, Controllers::Parts, 1, None),
        color: (44, 160, 44),
    },
    ArchDef {
        arch: Arch::COMMANDER2_CONTROLLER2,
        id: "commander2-controller2",
        paper_name: "Commander-2-Controller-2",
        fork_name: "balanced",
        short_name: "C2-C2",
        form: form(1, Controllers::Parts, 1, None),
        color: (214, 39, 40),
    },
    ArchDef {
        arch: Arch::COMMANDER2_BOTTLENECK8_CONTROLLER2,
        id: "commander2-bottleneck8-controller2",
        paper_name: "Commander-2-Bottleneck-8-Controller-2",
        fork_name: "balancedbottleneck",
        short_name: "C2-B8-C2",
        form: form(1, Controllers::Parts, 1, Some(8)),
        color: (148, 103, 189),
    },
    ArchDef {
        arch: Arch::COMMANDER2_BOTTLENECK4_CONTROLLER2,
        id: "commander2-bottleneck4-controller2",
        paper_name: "Commander-2-Bottleneck-4-Controller-2",
        fork_name: "balancedbottlebottleneck",
        short_name: "C2-B4-C2",
        form: form(1, Controllers::Parts, 1, Some(4)),
        color: (140, 86, 75),
    },
    ArchDef {
        arch: Arch::COMMANDER2_BOTTLENECK2_CONTROLLER2,
        id: "commander2-bottleneck2-controller2",
        paper_name: "Commander-2-Bottleneck-2-Controller-2",
        fork_name: "balancedbottlebottlebottleneck",
        short_name: "C2-B2-C2",
        form: form(1, Controllers::Parts, 1, Some(2)),
        color: (227, 119, 194),
    },
    ArchDef {
        arch: Arch::MIRRORED_SHALLOW,
        id: "mirrored-shallow",
        paper_name: "Mirrored-Shallow",
        fork_name: "halfmirrored",
        short_name: "Mirrored-S",
        form: form(1, Controllers::Mirrored, 0, None),
        color: (188, 189, 34),
    },
    ArchDef {
        arch: Arch::MIRRORED_DEEP,
        id: "mirrored-deep",
        paper_name: "Mirrored-Deep",
        fork_name: "fullmirrored",
        short_name: "Mirrored-D",
        form: form(0, Controllers::Mirrored, 1, None),
        color: (23, 190, 207),
    },
];

/// Colours of declared architectures (matplotlib's tab20, the shades tab10 leaves out), picked
/// by id so that an architecture keeps its colour from report to report.
pub(super) const DECLARED_COLORS: [(u8, u8, u8); 10] = [
    (174, 199, 232),
    (255, 187, 120),
    (152, 223, 138),
    (255, 152, 150),
    (197, 176, 213),
    (196, 156, 148),
    (247, 182, 210),
    (199, 199, 199),
    (219, 219, 141),
    (158, 218, 229),
];
