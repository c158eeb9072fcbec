//! The four robots as data, one row of [`ROBOTS`] each: ids, model files, dimensions,
//! actuators, structural parts, the observation's length formula and the reference rate.
//!
//! A new robot is a new row here, its task file and one arm in `robot_env::make_env_with`;
//! the architectures read only [`BodyPart`] tables, never robot names.

use serde::{Deserialize, Serialize};

/// One of the study's MuJoCo robots, with gym v2 semantics.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
pub enum Robot {
    /// `Walker2d-v2`: planar biped, 6 actuators.
    #[serde(rename = "Walker2d-v2")]
    Walker2d,
    /// `HalfCheetah-v2`: planar quadruped-like runner, 6 actuators.
    #[serde(rename = "HalfCheetah-v2")]
    HalfCheetah,
    /// `Ant-v2`: four-legged robot, 8 actuators.
    #[serde(rename = "Ant-v2")]
    Ant,
    /// `Humanoid-v2`: 3D humanoid, 17 actuators.
    #[serde(rename = "Humanoid-v2")]
    Humanoid,
}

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

/// Everything the project knows about one robot besides the rules of its task (which are its
/// file of `env/`): one row of [`ROBOTS`].
#[derive(Clone, Copy, Debug)]
pub struct RobotDef {
    /// The robot this row describes.
    pub robot: Robot,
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

fn planar_obs(nq: usize, nv: usize, _nbody: usize) -> usize {
    nq - 1 + nv
}

fn ant_obs(nq: usize, nv: usize, nbody: usize) -> usize {
    nq - 2 + nv + 6 * nbody
}

fn humanoid_obs(nq: usize, nv: usize, nbody: usize) -> usize {
    nq - 2 + nv + 10 * nbody + 6 * nbody + nv + 6 * nbody
}

const PLANAR_LEGS: &[BodyPart] = &[BodyPart {
    name: "leg",
    groups: &[&[0, 1, 2], &[3, 4, 5]],
    width: 64,
}];

/// The robots, in the paper's figure order.
pub const ROBOTS: [RobotDef; 4] = [
    RobotDef {
        robot: Robot::Walker2d,
        id: "Walker2d-v2",
        model_file: "walker2d.xml",
        obs_dim: 17,
        act_dim: 6,
        action_high: 1.0,
        frame_skip: 4,
        reads_contact_forces: false,
        actuator_names: &[
            "thigh_joint",
            "leg_joint",
            "foot_joint",
            "thigh_left_joint",
            "leg_left_joint",
            "foot_left_joint",
        ],
        parts: PLANAR_LEGS,
        mirrored_parts: None,
        obs_dim_of: planar_obs,
        reference_rate: 1500.0,
    },
    RobotDef {
        robot: Robot::HalfCheetah,
        id: "HalfCheetah-v2",
        model_file: "half_cheetah.xml",
        obs_dim: 17,
        act_dim: 6,
        action_high: 1.0,
        frame_skip: 5,
        reads_contact_forces: false,
        actuator_names: &["bthigh", "bshin", "bfoot", "fthigh", "fshin", "ffoot"],
        parts: PLANAR_LEGS,
        mirrored_parts: None,
        obs_dim_of: planar_obs,
        reference_rate: 1500.0,
    },
    RobotDef {
        robot: Robot::Ant,
        id: "Ant-v2",
        model_file: "ant.xml",
        obs_dim: 111,
        act_dim: 8,
        action_high: 1.0,
        frame_skip: 5,
        reads_contact_forces: true,
        actuator_names: &[
            "hip_4", "ankle_4", "hip_1", "ankle_1", "hip_2", "ankle_2", "hip_3", "ankle_3",
        ],
        parts: &[BodyPart {
            name: "leg",
            groups: &[&[0, 1], &[2, 3], &[4, 5], &[6, 7]],
            width: 32,
        }],
        mirrored_parts: None,
        obs_dim_of: ant_obs,
        reference_rate: 900.0,
    },
    RobotDef {
        robot: Robot::Humanoid,
        id: "Humanoid-v2",
        model_file: "humanoid.xml",
        obs_dim: 376,
        act_dim: 17,
        action_high: 0.4,
        frame_skip: 5,
        reads_contact_forces: true,
        actuator_names: &[
            "abdomen_y",
            "abdomen_z",
            "abdomen_x",
            "right_hip_x",
            "right_hip_z",
            "right_hip_y",
            "right_knee",
            "left_hip_x",
            "left_hip_z",
            "left_hip_y",
            "left_knee",
            "right_shoulder1",
            "right_shoulder2",
            "right_elbow",
            "left_shoulder1",
            "left_shoulder2",
            "left_elbow",
        ],
        parts: &[
            BodyPart {
                name: "abdomen",
                groups: &[&[0, 1, 2]],
                width: 16,
            },
            BodyPart {
                name: "hip-knee",
                groups: &[&[3, 4, 5, 6], &[7, 8, 9, 10]],
                width: 32,
            },
            BodyPart {
                name: "arm",
                groups: &[&[11, 12, 13], &[14, 15, 16]],
                width: 24,
            },
        ],
        // The abdomen drives both halves.
        mirrored_parts: Some(&[BodyPart {
            name: "body-half",
            groups: &[
                &[0, 1, 2, 3, 4, 5, 6, 11, 12, 13],
                &[0, 1, 2, 7, 8, 9, 10, 14, 15, 16],
            ],
            width: 64,
        }]),
        obs_dim_of: humanoid_obs,
        reference_rate: 450.0,
    },
];

impl Robot {
    /// All robots, in the paper's figure order (the table's).
    pub const ALL: [Robot; 4] = {
        let mut all = [Robot::Walker2d; 4];
        let mut i = 0;
        while i < all.len() {
            all[i] = ROBOTS[i].robot;
            i += 1;
        }
        all
    };

    /// Its row of [`ROBOTS`].
    pub fn def(self) -> &'static RobotDef {
        // The table lists the variants in declaration order (a test pins it).
        &ROBOTS[self as usize]
    }

    /// The gym id, e.g. `Ant-v2`.
    pub fn id(self) -> &'static str {
        self.def().id
    }

    /// The short name used in the original logs and the reference CSV (`Ant`).
    pub fn short_name(self) -> &'static str {
        self.id().trim_end_matches("-v2")
    }

    /// Parses `Ant-v2` or `Ant` (case-insensitive).
    pub fn from_id(s: &str) -> Option<Robot> {
        let s = s.trim();
        Robot::ALL
            .into_iter()
            .find(|r| r.id().eq_ignore_ascii_case(s) || r.short_name().eq_ignore_ascii_case(s))
    }

    /// The MJCF file name in the assets folder.
    pub fn model_file(self) -> &'static str {
        self.def().model_file
    }

    /// Observation dimension.
    pub fn obs_dim(self) -> usize {
        self.def().obs_dim
    }

    /// Action dimension.
    pub fn act_dim(self) -> usize {
        self.def().act_dim
    }

    /// The actuators' symmetric control bound (see [`RobotDef::action_high`]).
    pub fn action_high(self) -> f64 {
        self.def().action_high
    }

    /// MuJoCo steps per env step.
    pub fn frame_skip(self) -> usize {
        self.def().frame_skip
    }

    /// Whether the v2 rules read the contact forces `cfrc_ext` (Ant and Humanoid observe
    /// them; Ant's and Humanoid's rewards charge for them), which MuJoCo >= 2 computes only
    /// on request.
    pub fn reads_contact_forces(self) -> bool {
        self.def().reads_contact_forces
    }

    /// Names of the joints the actuators drive, in MuJoCo actuator order; checked against the
    /// loaded model (Walker2d and Ant actuators have no names of their own).
    pub fn actuator_names(self) -> &'static [&'static str] {
        self.def().actuator_names
    }

    /// The structural parts the commander-controller architectures share weights over.
    pub fn parts(self) -> &'static [BodyPart] {
        self.def().parts
    }

    /// The mirrored body halves of the original's Humanoid-only variants (abdomen in both).
    pub fn mirrored_parts(self) -> Option<&'static [BodyPart]> {
        self.def().mirrored_parts
    }
}

impl std::fmt::Display for Robot {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.id())
    }
}

impl std::str::FromStr for Robot {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Robot::from_id(s).ok_or_else(|| {
            let known: Vec<_> = Robot::ALL.iter().map(|r| r.id()).collect();
            format!("unknown env '{s}' (known: {})", known.join(", "))
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_table_lists_every_variant_once_in_declaration_order() {
        for (i, d) in ROBOTS.iter().enumerate() {
            assert_eq!(d.robot as usize, i, "{}", d.id);
            assert_eq!(Robot::from_id(d.id), Some(d.robot));
            assert_eq!(d.actuator_names.len(), d.act_dim, "{}", d.id);
            let driven: usize = d.parts.iter().map(|p| p.groups.concat().len()).sum();
            assert_eq!(driven, d.act_dim, "{}: every actuator in one part", d.id);
        }
    }
}
