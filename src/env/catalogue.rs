//! The robots of the study, one line each: a new robot is its own file (its [`RobotDef`] row
//! and its [`Task`], joined in a [`RobotEntry`]) and one line in [`ENTRIES`] (plus the `mod`
//! line Rust needs). Everything else reads the table: the architectures read only
//! [`BodyPart`] tables, never robot names.

use serde::{Deserialize, Deserializer, Serialize, Serializer};

use super::mujoco::Sim;
use super::robot::{BodyPart, RobotDef};
use super::task::{RobotEntry, Task};
use super::{ant, half_cheetah, humanoid, walker2d};

/// The robots, in the paper's figure order: a [`Robot`] is an index into this table.
const ENTRIES: [RobotEntry; 4] = [
    walker2d::ROBOT,
    half_cheetah::ROBOT,
    ant::ROBOT,
    humanoid::ROBOT,
];

/// One of the study's MuJoCo robots, with gym v2 semantics: a handle on its line of the
/// catalogue. Ordered as the paper's figures.
#[derive(Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct Robot(u8);

impl Robot {
    /// `Walker2d-v2`: planar biped, 6 actuators.
    pub const WALKER2D: Robot = Robot::of("Walker2d-v2");
    /// `HalfCheetah-v2`: planar quadruped-like runner, 6 actuators.
    pub const HALF_CHEETAH: Robot = Robot::of("HalfCheetah-v2");
    /// `Ant-v2`: four-legged robot, 8 actuators.
    pub const ANT: Robot = Robot::of("Ant-v2");
    /// `Humanoid-v2`: 3D humanoid, 17 actuators.
    pub const HUMANOID: Robot = Robot::of("Humanoid-v2");

    /// All robots, in the paper's figure order (the table's).
    pub const ALL: [Robot; ENTRIES.len()] = {
        let mut all = [Robot(0); ENTRIES.len()];
        let mut i = 0;
        while i < all.len() {
            all[i] = Robot(i as u8);
            i += 1;
        }
        all
    };

    /// The robot with gym id `id`, at compile time (a missing id fails the build).
    const fn of(id: &str) -> Robot {
        let mut i = 0;
        while i < ENTRIES.len() {
            if eq(ENTRIES[i].def.id.as_bytes(), id.as_bytes()) {
                return Robot(i as u8);
            }
            i += 1;
        }
        panic!("no robot with this id in the catalogue")
    }

    fn entry(self) -> &'static RobotEntry {
        &ENTRIES[usize::from(self.0)]
    }

    /// Its facts.
    pub fn def(self) -> &'static RobotDef {
        &self.entry().def
    }

    /// Its task's rules on a loaded model of it (`Err`: the model does not fit them).
    pub(super) fn task(self, sim: &Sim) -> Result<Box<dyn Task>, String> {
        (self.entry().task)(sim)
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

const fn eq(a: &[u8], b: &[u8]) -> bool {
    if a.len() != b.len() {
        return false;
    }
    let mut i = 0;
    while i < a.len() {
        if a[i] != b[i] {
            return false;
        }
        i += 1;
    }
    true
}

impl std::fmt::Debug for Robot {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "Robot({})", self.id())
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

/// The robots' ids, as serde's enum API wants them.
const VARIANTS: [&str; ENTRIES.len()] = {
    let mut ids = [""; ENTRIES.len()];
    let mut i = 0;
    while i < ids.len() {
        ids[i] = ENTRIES[i].def.id;
        i += 1;
    }
    ids
};

impl Serialize for Robot {
    /// As the enum it was: its gym id in text formats, its index in binary ones (checkpoints).
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_unit_variant("Robot", u32::from(self.0), self.id())
    }
}

impl<'de> Deserialize<'de> for Robot {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        use serde::de::{self, EnumAccess, VariantAccess};
        if d.is_human_readable() {
            let s = String::deserialize(d)?;
            return s.parse().map_err(de::Error::custom);
        }
        struct V;
        impl<'de> de::Visitor<'de> for V {
            type Value = Robot;
            fn expecting(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
                f.write_str("a robot")
            }
            fn visit_enum<A: EnumAccess<'de>>(self, data: A) -> Result<Robot, A::Error> {
                let (index, variant): (u32, _) = data.variant()?;
                variant.unit_variant()?;
                Robot::ALL
                    .get(index as usize)
                    .copied()
                    .ok_or_else(|| de::Error::custom(format!("robot variant {index}")))
            }
        }
        d.deserialize_enum("Robot", &VARIANTS, V)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_table_lists_every_robot_once_and_every_actuator_in_one_part() {
        for r in Robot::ALL {
            let d = r.def();
            assert_eq!(Robot::from_id(d.id), Some(r), "{}", d.id);
            assert_eq!(d.actuator_names.len(), d.act_dim, "{}", d.id);
            let driven: usize = d.parts.iter().map(|p| p.groups.concat().len()).sum();
            assert_eq!(driven, d.act_dim, "{}: every actuator in one part", d.id);
        }
        assert_eq!(
            Robot::ALL,
            [
                Robot::WALKER2D,
                Robot::HALF_CHEETAH,
                Robot::ANT,
                Robot::HUMANOID
            ]
        );
    }

    #[test]
    fn robots_encode_as_the_enum_did() {
        let cfg = bincode::config::standard();
        for (i, r) in Robot::ALL.into_iter().enumerate() {
            let b = bincode::serde::encode_to_vec(r, cfg).unwrap();
            assert_eq!(b, vec![i as u8], "{r}");
            let (back, _): (Robot, usize) = bincode::serde::decode_from_slice(&b, cfg).unwrap();
            assert_eq!(back, r);
            let json = serde_json::to_string(&r).unwrap();
            assert_eq!(json, format!("\"{}\"", r.id()));
            assert_eq!(serde_json::from_str::<Robot>(&json).unwrap(), r);
        }
    }
}
