//! An architecture's form: its commander's layers and its controllers, the one shape in which
//! the catalogue lists the paper's architectures and a spec declares its own.
//!
//! ```toml
//! [architecture.pairwise-legs]   # in a spec; `archs = [..., "pairwise-legs"]` runs it
//! name = "Pairwise-Legs"         # legend name (default: the id)
//! commander = 1                  # hidden layers of the actor width, or their widths: [256, 64]
//! controller_hidden = 1          # hidden layers inside each controller, as wide as it
//! bottleneck = 8                 # optional: every branch this wide (the command bottleneck)
//! controllers = [                # or "parts" (the robot's), "mirrored" (its halves), "none"
//!   { name = "front", width = 32, limbs = [["hip_1", "ankle_1"], ["hip_2", "ankle_2"]] },
//!   { name = "back", width = 32, limbs = [["hip_3", "ankle_3"], ["hip_4", "ankle_4"]] },
//! ]
//! ```
//!
//! The limbs of one controller share its weights; a controller with one limb shares nothing.

use std::fmt;

use serde::de::{self, Deserializer, SeqAccess, Visitor};
use serde::{Deserialize, Serialize, Serializer};

use crate::env::{BodyPart, Robot};
use crate::nn::{ActorHead, ActorLayout, ActorOutput, ControllerLayout};

/// The layers of an architecture, independent of the robot it runs on: the catalogue's rows
/// and a spec's `[architecture.<id>]` tables are both this.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ArchForm {
    /// The commander's hidden layers (the baseline's two are its whole MLP).
    pub commander: Commander,
    /// Where the controllers come from.
    pub controllers: Controllers,
    /// Hidden layers inside each controller, each as wide as its controller.
    #[serde(default)]
    pub controller_hidden: usize,
    /// The width of every branch (the command bottleneck); `None`: its controller's width.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub bottleneck: Option<usize>,
}

/// The commander's hidden layers: a count of layers as wide as the spec's `actor_width`, or
/// their widths.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Commander {
    /// This many layers of `actor_width` (the paper's: 0, 1, or 2 for the baseline).
    Layers(usize),
    /// Layers of these widths.
    Widths(Vec<usize>),
}

/// Which controllers follow the commander.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Controllers {
    /// None: one dense output layer over the commander (the baseline MLP).
    None,
    /// The robot's structural parts ([`Robot::parts`]): the paper's controllers.
    Parts,
    /// The robot's mirrored body halves ([`Robot::mirrored_parts`]; Humanoid only).
    Mirrored,
    /// Controllers declared by actuator name.
    Declared(Vec<ControllerDecl>),
}

/// One declared controller: the limbs (actuators by name, in output order) that share it.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ControllerDecl {
    /// Its name scope in the actor's variables (`front-legs`).
    pub name: String,
    /// The width of its hidden layers (and of its branches, bar a bottleneck).
    pub width: usize,
    /// One list of actuator names per limb; all limbs equally long.
    pub limbs: Vec<Vec<String>>,
}

impl ArchForm {
    /// The actor this form builds on `robot`, with commander layers of `actor_width`; `Err`
    /// says why it does not fit.
    pub fn layout(&self, robot: Robot, actor_width: usize) -> Result<ActorLayout, String> {
        let trunk = match &self.commander {
            Commander::Layers(n) => vec![actor_width; *n],
            Commander::Widths(w) => w.clone(),
        };
        let (obs_dim, act_dim) = (robot.obs_dim(), robot.act_dim());
        let parts = |parts: &[BodyPart]| -> Vec<(String, Vec<Vec<usize>>, usize)> {
            parts
                .iter()
                .map(|p| {
                    let groups = p.groups.iter().map(|g| g.to_vec()).collect();
                    (p.name.to_string(), groups, p.width)
                })
                .collect()
        };
        let controllers = match &self.controllers {
            Controllers::None => {
                if self.controller_hidden > 0 || self.bottleneck.is_some() {
                    return Err(
                        "`controller_hidden` and `bottleneck` need controllers (`controllers = \"none\"`)"
                            .into(),
                    );
                }
                let layout = ActorLayout {
                    obs_dim,
                    act_dim,
                    trunk_scope: "actor".into(),
                    trunk,
                    head: ActorHead::Dense,
                    output: ActorOutput::Tanh,
                };
                layout.validate()?;
                return Ok(layout);
            }
            Controllers::Parts => parts(robot.parts()),
            Controllers::Mirrored => parts(
                robot
                    .mirrored_parts()
                    .ok_or_else(|| format!("{} has no mirrored body halves", robot.short_name()))?,
            ),
            Controllers::Declared(decls) => decls
                .iter()
                .map(|d| Ok((d.name.clone(), d.action_groups(robot)?, d.width)))
                .collect::<Result<_, String>>()?,
        };
        let layout = ActorLayout {
            obs_dim,
            act_dim,
            trunk_scope: "commander".into(),
            trunk,
            head: ActorHead::Controllers(
                controllers
                    .into_iter()
                    .map(|(name, groups, width)| ControllerLayout {
                        name,
                        groups,
                        branch_width: self.bottleneck.unwrap_or(width),
                        hidden: vec![width; self.controller_hidden],
                    })
                    .collect(),
            ),
            output: ActorOutput::Tanh,
        };
        layout.validate()?;
        Ok(layout)
    }

    /// Whether it needs the robot's mirrored body halves.
    pub fn is_mirrored(&self) -> bool {
        self.controllers == Controllers::Mirrored
    }
}

impl ControllerDecl {
    /// Its limbs as action indices of `robot`.
    fn action_groups(&self, robot: Robot) -> Result<Vec<Vec<usize>>, String> {
        let valid_name = !self.name.is_empty()
            && self
                .name
                .chars()
                .all(|c| c.is_ascii_alphanumeric() || c == '-' || c == '_');
        if !valid_name {
            return Err(format!(
                "controller name `{}`: use letters, digits, `-` and `_` (it names variables)",
                self.name
            ));
        }
        let names = robot.actuator_names();
        self.limbs
            .iter()
            .map(|limb| {
                limb.iter()
                    .map(|a| {
                        names.iter().position(|n| n == a).ok_or_else(|| {
                            format!(
                                "controller `{}`: {} has no actuator `{a}` (its actuators: {})",
                                self.name,
                                robot.id(),
                                names.join(", ")
                            )
                        })
                    })
                    .collect()
            })
            .collect()
    }
}

impl Serialize for Commander {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        match self {
            Commander::Layers(n) => s.serialize_u64(*n as u64),
            Commander::Widths(w) => w.serialize(s),
        }
    }
}

impl<'de> Deserialize<'de> for Commander {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl<'de> Visitor<'de> for V {
            type Value = Commander;
            fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                f.write_str("a number of layers of the actor width (0, 1, 2) or a list of widths like [256, 64]")
            }
            fn visit_u64<E: de::Error>(self, n: u64) -> Result<Commander, E> {
                usize::try_from(n)
                    .map(Commander::Layers)
                    .map_err(|_| E::custom("too many layers"))
            }
            fn visit_i64<E: de::Error>(self, n: i64) -> Result<Commander, E> {
                u64::try_from(n)
                    .map_err(|_| E::custom(format!("{n} layers: a count is 0 or more")))
                    .and_then(|n| self.visit_u64(n))
            }
            fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<Commander, A::Error> {
                let mut w = Vec::new();
                while let Some(x) = seq.next_element::<usize>()? {
                    w.push(x);
                }
                Ok(Commander::Widths(w))
            }
        }
        d.deserialize_any(V)
    }
}

const SOURCES: &str = "\"none\", \"parts\", \"mirrored\"";

impl Serialize for Controllers {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        match self {
            Controllers::None => s.serialize_str("none"),
            Controllers::Parts => s.serialize_str("parts"),
            Controllers::Mirrored => s.serialize_str("mirrored"),
            Controllers::Declared(d) => d.serialize(s),
        }
    }
}

impl<'de> Deserialize<'de> for Controllers {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl<'de> Visitor<'de> for V {
            type Value = Controllers;
            fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                write!(
                    f,
                    "one of {SOURCES}, or a list of controllers like [{{ name = \"leg\", width = 32, limbs = [[\"hip_1\", \"ankle_1\"]] }}]"
                )
            }
            fn visit_str<E: de::Error>(self, s: &str) -> Result<Controllers, E> {
                match s {
                    "none" => Ok(Controllers::None),
                    "parts" => Ok(Controllers::Parts),
                    "mirrored" => Ok(Controllers::Mirrored),
                    _ => Err(E::custom(format!(
                        "unknown controllers `{s}`: expected {SOURCES} or a list of controllers"
                    ))),
                }
            }
            fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<Controllers, A::Error> {
                let mut out = Vec::new();
                while let Some(c) = seq.next_element::<ControllerDecl>()? {
                    out.push(c);
                }
                Ok(Controllers::Declared(out))
            }
        }
        d.deserialize_any(V)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn form(toml_text: &str) -> Result<ArchForm, String> {
        toml::from_str(toml_text).map_err(|e| e.to_string())
    }

    #[test]
    fn declared_controllers_name_actuators_and_share_within_a_controller() {
        let f = form(
            r#"
            commander = [64]
            controller_hidden = 1
            controllers = [
              { name = "front", width = 16, limbs = [["hip_1", "ankle_1"], ["hip_2", "ankle_2"]] },
              { name = "back", width = 8, limbs = [["hip_3", "ankle_3"], ["hip_4", "ankle_4"]] },
            ]
            "#,
        )
        .unwrap();
        let l = f.layout(Robot::ANT, 128).unwrap();
        assert_eq!(l.trunk, vec![64]);
        let ActorHead::Controllers(cs) = &l.head else {
            panic!("controllers")
        };
        // Ant's actuators are hip_4, ankle_4, hip_1, ankle_1, hip_2, ankle_2, hip_3, ankle_3.
        assert_eq!(cs[0].groups, vec![vec![2, 3], vec![4, 5]]);
        assert_eq!(cs[1].groups, vec![vec![6, 7], vec![0, 1]]);
        assert_eq!((cs[0].branch_width, cs[0].hidden.clone()), (16, vec![16]));
        assert_eq!((cs[1].branch_width, cs[1].hidden.clone()), (8, vec![8]));
    }

    #[test]
    fn a_form_that_does_not_fit_says_why() {
        let f = form(
            r#"commander = 1
controllers = [{ name = "leg", width = 8, limbs = [["hip_1"]] }]"#,
        )
        .unwrap();
        let e = f.layout(Robot::WALKER2D, 128).unwrap_err();
        assert!(e.contains("Walker2d-v2 has no actuator `hip_1`"), "{e}");
        let e = f.layout(Robot::ANT, 128).unwrap_err();
        assert!(e.contains("written by no group"), "{e}");
        let e = form("commander = 1\ncontrollers = \"limbs\"").unwrap_err();
        assert!(e.contains("unknown controllers `limbs`"), "{e}");
        let e = form("commander = -1\ncontrollers = \"parts\"").unwrap_err();
        assert!(e.contains("a count is 0 or more"), "{e}");
        let f = form("commander = 2\ncontrollers = \"none\"\nbottleneck = 4").unwrap();
        assert!(
            f.layout(Robot::ANT, 128)
                .unwrap_err()
                .contains("need controllers")
        );
    }

    #[test]
    fn forms_round_trip_through_json() {
        for text in [
            "commander = 2\ncontrollers = \"none\"",
            "commander = [32, 16]\ncontrollers = \"mirrored\"\ncontroller_hidden = 1",
            "commander = 1\ncontrollers = [{ name = \"x\", width = 4, limbs = [[\"hip_1\"]] }]\nbottleneck = 2",
        ] {
            let f = form(text).unwrap();
            let json = serde_json::to_string(&f).unwrap();
            assert_eq!(
                serde_json::from_str::<ArchForm>(&json).unwrap(),
                f,
                "{json}"
            );
        }
    }
}
