//! The catalogue: the paper's claims ([`CLAIMS`]) and the open question asked under other
//! algorithms ([`QUESTIONS`]), as data: which cells each compares, which [`Test`] decides it,
//! and at what horizon the paper states it. Adding a claim is adding an entry here.

use serde::Serialize;

use crate::arch::Arch;
use crate::env::Robot;

/// A seed of the 2-unit bottleneck is failing when its window statistic is below this (the
/// original's failing seeds sit near -3000; the data is bimodal between -2900 and +800).
pub const FAILING_BELOW: f64 = -2500.0;
/// [`FAILING_BELOW`] per step of a full episode: a seed paying less than this a step is a
/// failing seed by behaviour even when its episodes end early and its return reads higher.
/// Shown beside the claim, never part of its rule.
pub const FAILING_PER_STEP_BELOW: f64 = FAILING_BELOW / crate::env::TIME_LIMIT as f64;
/// Confidence of the claims' intervals.
pub const CLAIM_CONFIDENCE: f64 = 0.95;
/// Window of the smoothing for the "never above 0" curve (the paper's figures).
pub const CURVE_SMOOTHING: usize = 50;

/// How a claim is decided.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Test {
    /// Every listed architecture beats the reference: difference > 0 and Holm-adjusted
    /// permutation p < 0.05 for each.
    AllBeat,
    /// No listed architecture beats the reference: none has difference > 0 with Holm p < 0.05.
    NoneBeat,
    /// Some listed architecture beats the reference: difference > 0 and Holm p < 0.05.
    AnyBeat,
    /// No listed architecture differs from the reference: Holm p >= 0.05 for each.
    NoneDiffer,
    /// The first architecture's seeds split into failing (< [`FAILING_BELOW`]) and succeeding
    /// ones, and the succeeding beat the reference (p < 0.05).
    SplitThenBeat,
    /// The reference's across-seed mean curve, smoothed over 50 epochs, never exceeds 0.
    NeverAboveZero,
}

/// One claim of the paper.
#[derive(Clone, Copy, Debug, Serialize)]
pub struct ClaimDef {
    /// Short id (`ant-sharing-beats-baseline`).
    pub id: &'static str,
    /// The claim, as the paper makes it.
    pub statement: &'static str,
    /// The robot.
    pub env: Robot,
    /// The architectures tested.
    pub archs: &'static [Arch],
    /// What they are compared with.
    pub reference: Arch,
    /// How it is decided.
    pub test: Test,
    /// Epochs of the paper's statement (1M steps; Humanoid 3M).
    pub horizon_epochs: u32,
}

/// The paper's claims (`../shared/reference/original-table.md`, "Which qualitative claims").
pub const CLAIMS: &[ClaimDef] = &[
    ClaimDef {
        id: "ant-sharing-beats-baseline",
        statement: "Ant: every shared architecture beats the baseline",
        env: Robot::ANT,
        archs: &[
            Arch::COMMANDER2_CONTROLLER1,
            Arch::COMMANDER1_CONTROLLER2,
            Arch::COMMANDER2_CONTROLLER2,
        ],
        reference: Arch::BASELINE,
        test: Test::AllBeat,
        horizon_epochs: 1000,
    },
    ClaimDef {
        id: "humanoid-c1c2-beats-baseline",
        statement: "Humanoid: commander1-controller2 beats the baseline",
        env: Robot::HUMANOID,
        archs: &[Arch::COMMANDER1_CONTROLLER2],
        reference: Arch::BASELINE,
        test: Test::AllBeat,
        horizon_epochs: 3000,
    },
    ClaimDef {
        id: "walker2d-no-gain",
        statement: "Walker2d: no improvement from sharing",
        env: Robot::WALKER2D,
        archs: &[
            Arch::COMMANDER2_CONTROLLER1,
            Arch::COMMANDER1_CONTROLLER2,
            Arch::COMMANDER2_CONTROLLER2,
        ],
        reference: Arch::BASELINE,
        test: Test::NoneBeat,
        horizon_epochs: 1000,
    },
    ClaimDef {
        id: "halfcheetah-no-gain",
        statement: "HalfCheetah: no improvement from sharing",
        env: Robot::HALF_CHEETAH,
        archs: &[
            Arch::COMMANDER2_CONTROLLER1,
            Arch::COMMANDER1_CONTROLLER2,
            Arch::COMMANDER2_CONTROLLER2,
        ],
        reference: Arch::BASELINE,
        test: Test::NoneBeat,
        horizon_epochs: 1000,
    },
    ClaimDef {
        id: "ant-bottleneck-8-4-no-difference",
        statement: "Ant: command bottlenecks of 8 and 4 make no significant difference",
        env: Robot::ANT,
        archs: &[
            Arch::COMMANDER2_BOTTLENECK8_CONTROLLER2,
            Arch::COMMANDER2_BOTTLENECK4_CONTROLLER2,
        ],
        reference: Arch::COMMANDER2_CONTROLLER2,
        test: Test::NoneDiffer,
        horizon_epochs: 1000,
    },
    ClaimDef {
        id: "ant-bottleneck-2-splits",
        statement: "Ant: with a bottleneck of 2 the seeds split into failing (near -3000) and \
                    succeeding ones, the succeeding better than no bottleneck",
        env: Robot::ANT,
        archs: &[Arch::COMMANDER2_BOTTLENECK2_CONTROLLER2],
        reference: Arch::COMMANDER2_CONTROLLER2,
        test: Test::SplitThenBeat,
        horizon_epochs: 1000,
    },
    ClaimDef {
        id: "ant-baseline-never-above-zero",
        statement: "Ant: the baseline never gets above 0",
        env: Robot::ANT,
        archs: &[],
        reference: Arch::BASELINE,
        test: Test::NeverAboveZero,
        horizon_epochs: 1000,
    },
];

/// Every shared architecture of figure 3, the question's comparisons.
const SHARED: &[Arch] = &[
    Arch::COMMANDER2_CONTROLLER1,
    Arch::COMMANDER1_CONTROLLER2,
    Arch::COMMANDER2_CONTROLLER2,
];

/// The paper's open question (its section 7) per robot, asked of every algorithm but DDPG:
/// does any shared architecture beat the baseline? Its horizon is figure 3's budget.
pub const QUESTIONS: &[ClaimDef] = &[
    ClaimDef {
        id: "walker2d-sharing-helps",
        statement: "Walker2d: weight sharing helps (a shared architecture beats the baseline)",
        env: Robot::WALKER2D,
        archs: SHARED,
        reference: Arch::BASELINE,
        test: Test::AnyBeat,
        horizon_epochs: 1000,
    },
    ClaimDef {
        id: "halfcheetah-sharing-helps",
        statement: "HalfCheetah: weight sharing helps (a shared architecture beats the baseline)",
        env: Robot::HALF_CHEETAH,
        archs: SHARED,
        reference: Arch::BASELINE,
        test: Test::AnyBeat,
        horizon_epochs: 1000,
    },
    ClaimDef {
        id: "ant-sharing-helps",
        statement: "Ant: weight sharing helps (a shared architecture beats the baseline)",
        env: Robot::ANT,
        archs: SHARED,
        reference: Arch::BASELINE,
        test: Test::AnyBeat,
        horizon_epochs: 1000,
    },
    ClaimDef {
        id: "humanoid-sharing-helps",
        statement: "Humanoid: weight sharing helps (a shared architecture beats the baseline)",
        env: Robot::HUMANOID,
        archs: SHARED,
        reference: Arch::BASELINE,
        test: Test::AnyBeat,
        horizon_epochs: 3000,
    },
];
