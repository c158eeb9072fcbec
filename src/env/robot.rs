//! The four robots as data: ids, model files, dimensions and structural parts.
//!
//! A new robot is a new entry here plus its dynamics file; the architectures read only
//! [`BodyPart`] tables, never robot names.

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

impl Robot {
    /// All robots, in the paper's figure order.
    pub const ALL: [Robot; 4] = [
        Robot::Walker2d,
        Robot::HalfCheetah,
        Robot::Ant,
        Robot::Humanoid,
    ];

    /// The gym id, e.g. `Ant-v2`.
    pub fn id(self) -> &'static str {
        match self {
            Robot::Walker2d => "Walker2d-v2",
            Robot::HalfCheetah => "HalfCheetah-v2",
            Robot::Ant => "Ant-v2",
            Robot::Humanoid => "Humanoid-v2",
        }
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

    /// The MJCF file name inside the assets folder.
    pub fn model_file(self) -> &'static str {
        match self {
            Robot::Walker2d => "walker2d.xml",
            Robot::HalfCheetah => "half_cheetah.xml",
            Robot::Ant => "ant.xml",
            Robot::Humanoid => "humanoid.xml",
        }
    }

    /// Observation dimension of the v2 task.
    pub fn obs_dim(self) -> usize {
        match self {
            Robot::Walker2d | Robot::HalfCheetah => 17,
            Robot::Ant => 111,
            Robot::Humanoid => 376,
        }
    }

    /// Action dimension (number of actuators).
    pub fn act_dim(self) -> usize {
        match self {
            Robot::Walker2d | Robot::HalfCheetah => 6,
            Robot::Ant => 8,
            Robot::Humanoid => 17,
        }
    }

    /// Upper bound of gym's action space (symmetric); the agent's [-1, 1] output is scaled by it.
    pub fn action_high(self) -> f64 {
        match self {
            Robot::Humanoid => 0.4,
            _ => 1.0,
        }
    }

    /// Frame skip: MuJoCo steps per env step.
    pub fn frame_skip(self) -> usize {
        match self {
            Robot::Walker2d => 4,
            _ => 5,
        }
    }

    /// Whether the v2 rules read the contact forces `cfrc_ext` (Ant and Humanoid observe
    /// them; Ant's and Humanoid's rewards charge for them), which MuJoCo >= 2 computes only
    /// on request.
    pub fn reads_contact_forces(self) -> bool {
        matches!(self, Robot::Ant | Robot::Humanoid)
    }

    /// Names of the joints the actuators drive, in MuJoCo actuator order; checked against the
    /// loaded model (Walker2d and Ant actuators have no names of their own).
    pub fn actuator_names(self) -> &'static [&'static str] {
        match self {
            Robot::Walker2d => &[
                "thigh_joint",
                "leg_joint",
                "foot_joint",
                "thigh_left_joint",
                "leg_left_joint",
                "foot_left_joint",
            ],
            Robot::HalfCheetah => &["bthigh", "bshin", "bfoot", "fthigh", "fshin", "ffoot"],
            Robot::Ant => &[
                "hip_4", "ankle_4", "hip_1", "ankle_1", "hip_2", "ankle_2", "hip_3", "ankle_3",
            ],
            Robot::Humanoid => &[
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
        }
    }

    /// The structural parts the commander-controller architectures share weights over.
    pub fn parts(self) -> &'static [BodyPart] {
        match self {
            Robot::Walker2d | Robot::HalfCheetah => &[BodyPart {
                name: "leg",
                groups: &[&[0, 1, 2], &[3, 4, 5]],
                width: 64,
            }],
            Robot::Ant => &[BodyPart {
                name: "leg",
                groups: &[&[0, 1], &[2, 3], &[4, 5], &[6, 7]],
                width: 32,
            }],
            Robot::Humanoid => &[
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
        }
    }

    /// The mirrored body halves of the original's Humanoid-only variants (abdomen in both).
    pub fn mirrored_parts(self) -> Option<&'static [BodyPart]> {
        match self {
            Robot::Humanoid => Some(&[BodyPart {
                name: "body-half",
                groups: &[
                    &[0, 1, 2, 3, 4, 5, 6, 11, 12, 13],
                    &[0, 1, 2, 7, 8, 9, 10, 14, 15, 16],
                ],
                width: 64,
            }]),
            _ => None,
        }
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
