//! What a robot is, as data: its dimensions, actuators, structural parts, the observation's
//! length formula and the reference rate ([`RobotDef`]), and the parts the commander-controller
//! architectures share weights over ([`BodyPart`]). Each robot's file holds its row; the
//! catalogue (`catalogue.rs`) lists them.

/// A structural part (leg, arm): a controller's name, the action index groups it drives (one
/// group per limb, all the same length) and the controller width of the original code.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct BodyPart {
    /// Controller name, as the original code and the report use it ("leg", "hip-knee").
    pub name: &'static str,
    /// Action indices per limb; limbs of one part share the controller's weights.
    pub groups: &'static [&'static [usize]],
    /// Width of the controller's hidden layer (and of the branch layer, bar bottlenecks).
    pub width: usize,
}

/// Everything the project knows about one robot besides the rules of its task: the data half
/// of its line in the robot catalogue (`catalogue.rs`), written in its own file.
#[derive(Clone, Copy, Debug)]
pub struct RobotDef {
    /// The gym id, e.g. `Ant-v2`.
    pub id: &'static str,
    /// The MJCF file name in the assets folder.
    pub model_file: &'static str,
    /// Observation dimension.
    pub obs_dim: usize,
    /// Action dimension.
    pub act_dim: usize,
    /// The actuators' symmetric control bound: the actor's tanh output in [-1, 1] is scaled
    /// by it (the original's `action_space.high`; 0.4 for Humanoid).
    pub action_high: f64,
    /// MuJoCo steps per env step.
    pub frame_skip: usize,
    /// Whether the observation or reward reads `cfrc_ext` (so each step computes it).
    pub reads_contact_forces: bool,
    /// The joints the actuators drive, in actuator order (checked against the model).
    pub actuator_names: &'static [&'static str],
    /// The structural parts: one controller each.
    pub parts: &'static [BodyPart],
    /// The mirrored body halves of the Humanoid-only variants; `None` elsewhere.
    pub mirrored_parts: Option<&'static [BodyPart]>,
    /// The observation's length for a model's sizes `(nq, nv, nbody)`, checked at load.
    pub obs_dim_of: fn(usize, usize, usize) -> usize,
    /// Env steps per second of a baseline cell at 25 train steps per cycle, evaluation
    /// included, on the reference machine: the estimate before any run of it is timed.
    pub reference_rate: f64,
}

/// The planar robots' observation length: `qpos[1:]` and `qvel`.
pub(super) fn planar_obs(nq: usize, nv: usize, _nbody: usize) -> usize {
    nq - 1 + nv
}

/// The planar robots' legs (Walker2d's and HalfCheetah's): one controller over both.
pub(super) const PLANAR_LEGS: &[BodyPart] = &[BodyPart {
    name: "leg",
    groups: &[&[0, 1, 2], &[3, 4, 5]],
    width: 64,
}];
