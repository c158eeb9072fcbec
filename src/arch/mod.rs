//! Actor architectures as data: the paper's catalogue and the ones specs declare.
//!
//! An [`Arch`] is a handle on one row of plain data, an [`ArchDef`]: its names, its colour and
//! its [`ArchForm`] (commander layers, controllers, bottleneck), from which [`layout`] builds
//! the actor on any robot, hence its parameter counts and cost. The paper's nine rows are
//! [`CATALOGUE`]; a spec adds its own with `[architecture.<id>]` (see [`form`]), so that a
//! researcher can run an architecture the paper never had without touching Rust. A declared
//! architecture's cells carry its form, so their hashes name what it is; the catalogue's are
//! named by their ids alone, as they always were.

mod catalogue;
pub mod form;
mod registry;

use serde::{Deserialize, Deserializer, Serialize, Serializer};

use crate::env::Robot;
use crate::nn::ActorLayout;

pub use catalogue::CATALOGUE;
pub use form::{ArchForm, Commander, ControllerDecl, Controllers};
pub use registry::{ArchDecl, DeclareError};

/// An actor architecture: a handle on its row of the catalogue or of the architectures
/// declared in this process. Cheap to copy and compare; ordered as the report's legend (the
/// catalogue's order, then declared ones by id).
#[derive(Clone, Copy, PartialEq, Eq, Hash)]
pub struct Arch(u16);

impl Arch {
    /// Plain 2x128 MLP (fork name `none`).
    pub const BASELINE: Arch = Arch(0);
    /// 1 commander hidden layer + per-limb branch + shared output layer (fork `shallow`).
    pub const COMMANDER2_CONTROLLER1: Arch = Arch(1);
    /// Per-limb branch on the observation + shared hidden + shared output (fork `deep`).
    pub const COMMANDER1_CONTROLLER2: Arch = Arch(2);
    /// 1 commander hidden layer + branch + shared hidden + shared output (fork `balanced`).
    pub const COMMANDER2_CONTROLLER2: Arch = Arch(3);
    /// `commander2-controller2` with an 8-unit branch (command bottleneck; Ant in the paper).
    pub const COMMANDER2_BOTTLENECK8_CONTROLLER2: Arch = Arch(4);
    /// `commander2-controller2` with a 4-unit branch.
    pub const COMMANDER2_BOTTLENECK4_CONTROLLER2: Arch = Arch(5);
    /// `commander2-controller2` with a 2-unit branch.
    pub const COMMANDER2_BOTTLENECK2_CONTROLLER2: Arch = Arch(6);
    /// Humanoid only: one body-half controller for both halves, no hidden layer (`halfmirrored`).
    pub const MIRRORED_SHALLOW: Arch = Arch(7);
    /// Humanoid only: body-half controller with a hidden layer, no commander (`fullmirrored`).
    pub const MIRRORED_DEEP: Arch = Arch(8);

    /// The paper's architectures, in the report's legend order (the catalogue's).
    pub const ALL: [Arch; 9] = {
        let mut all = [Arch(0); 9];
        let mut i = 0;
        while i < all.len() {
            all[i] = Arch(i as u16);
            i += 1;
        }
        all
    };
}

/// Everything the project knows about one architecture: its names, its form (from which
/// [`layout`] builds the actor on any robot) and its colour in every figure.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ArchDef {
    /// The architecture this row describes.
    pub arch: Arch,
    /// The id used in specs, stores and the reference CSV.
    pub id: &'static str,
    /// The name used in the paper's figures and this project's legends.
    pub paper_name: &'static str,
    /// The `sharing_` name of the original fork's run directories (empty for declared ones).
    pub fork_name: &'static str,
    /// The label of dense notes and tables: "C2-C1", "C2-B2-C2".
    pub short_name: &'static str,
    /// Its layers; `None` for an architecture known here only by the id a report or store
    /// names (its declaration was not read in this process).
    pub form: Option<ArchForm>,
    /// Its colour in every figure, legend and sparkline (the catalogue's: matplotlib's tab10,
    /// in catalogue order).
    pub color: (u8, u8, u8),
}

impl Arch {
    /// Its row of data.
    pub fn def(self) -> &'static ArchDef {
        registry::def(self)
    }

    /// Whether it is one of the paper's (a row of [`CATALOGUE`]) rather than declared.
    pub fn is_catalogued(self) -> bool {
        usize::from(self.0) < CATALOGUE.len()
    }

    /// Every architecture known in this process: the catalogue's, then declared ones by id.
    pub fn known() -> Vec<Arch> {
        let mut all: Vec<Arch> = Arch::ALL.to_vec();
        all.extend(registry::declared());
        all.sort();
        all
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

    /// Its colour in every figure, legend and sparkline.
    pub fn color(self) -> (u8, u8, u8) {
        self.def().color
    }

    /// Its layers, if known here.
    pub fn form(self) -> Option<&'static ArchForm> {
        self.def().form.as_ref()
    }

    /// The form a cell of this architecture carries in its identity: a declared one's (so its
    /// hash names its layers), `None` for the catalogue's (their ids say it).
    pub fn declared_form(self) -> Option<ArchForm> {
        if self.is_catalogued() {
            None
        } else {
            self.form().cloned()
        }
    }

    /// Whether it needs the robot's mirrored body halves.
    pub fn is_mirrored(self) -> bool {
        self.form().is_some_and(ArchForm::is_mirrored)
    }

    /// Whether its controllers read the commander through a bottleneck narrower than their
    /// width (Figure 5's architectures).
    pub fn has_bottleneck(self) -> bool {
        self.form().is_some_and(|f| f.bottleneck.is_some())
    }

    /// Parses an id, a fork name or a paper name of the catalogue, or a declared id
    /// (case-insensitive).
    pub fn from_id(s: &str) -> Option<Arch> {
        Arch::from_catalogue(s).or_else(|| registry::find(s.trim()))
    }

    /// Parses an id, a fork name or a paper name of the catalogue (case-insensitive).
    pub fn from_catalogue(s: &str) -> Option<Arch> {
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

    /// Declares an architecture (a spec's `[architecture.<id>]`); the same id and form again
    /// gives the same handle.
    pub fn declare(decl: ArchDecl) -> Result<Arch, DeclareError> {
        registry::declare(decl)
    }

    /// The actor layout of this architecture on `robot`; see [`layout`].
    pub fn layout(self, robot: Robot, actor_width: usize) -> Result<ActorLayout, ArchError> {
        layout(self, robot, actor_width)
    }
}

impl PartialOrd for Arch {
    fn partial_cmp(&self, other: &Self) -> Option<std::cmp::Ordering> {
        Some(self.cmp(other))
    }
}

impl Ord for Arch {
    fn cmp(&self, other: &Self) -> std::cmp::Ordering {
        // The catalogue in its order, then declared ones by id (not by when they were
        // declared, which depends on what a process read first).
        let key = |a: &Arch| {
            let catalogued = a.is_catalogued();
            (!catalogued, if catalogued { a.0 } else { 0 }, a.id())
        };
        key(self).cmp(&key(other))
    }
}

impl std::fmt::Debug for Arch {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "Arch({})", self.id())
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
            let known: Vec<_> = Arch::known().iter().map(|a| a.id()).collect();
            format!(
                "unknown architecture '{s}' (known: {}; a spec may declare others with [architecture.<id>])",
                known.join(", ")
            )
        })
    }
}

/// The binary formats' (checkpoints') variant index of a declared architecture, whose id
/// follows it; the catalogue's keep their declaration-order indices `0..9`.
const DECLARED_VARIANT: u32 = 1000;

/// The catalogue's ids, as serde's enum API wants them.
const VARIANTS: [&str; 9] = {
    let mut ids = [""; 9];
    let mut i = 0;
    while i < ids.len() {
        ids[i] = CATALOGUE[i].id;
        i += 1;
    }
    ids
};

impl Serialize for Arch {
    /// The id in text formats; in binary ones (checkpoints) the catalogue's are the variant
    /// index they had as an enum, so checkpoints written before architectures could be
    /// declared still read, and a declared one is its id.
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        if self.is_catalogued() {
            s.serialize_unit_variant("Arch", u32::from(self.0), self.id())
        } else if s.is_human_readable() {
            s.serialize_str(self.id())
        } else {
            s.serialize_newtype_variant("Arch", DECLARED_VARIANT, "declared", self.id())
        }
    }
}

impl<'de> Deserialize<'de> for Arch {
    /// An id read from a store, a report or a cell: the catalogue's or a declared one, and
    /// otherwise one known by id only until its declaration is read.
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        use serde::de::{self, EnumAccess, VariantAccess};
        if d.is_human_readable() {
            let s = String::deserialize(d)?;
            return registry::named(&s).map_err(de::Error::custom);
        }
        struct V;
        impl<'de> de::Visitor<'de> for V {
            type Value = Arch;
            fn expecting(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
                f.write_str("an architecture")
            }
            fn visit_enum<A: EnumAccess<'de>>(self, data: A) -> Result<Arch, A::Error> {
                let (index, variant): (u32, _) = data.variant()?;
                match usize::try_from(index) {
                    Ok(i) if i < CATALOGUE.len() => {
                        variant.unit_variant()?;
                        Ok(CATALOGUE[i].arch)
                    }
                    _ if index == DECLARED_VARIANT => {
                        let id: String = variant.newtype_variant()?;
                        registry::named(&id).map_err(de::Error::custom)
                    }
                    _ => Err(de::Error::custom(format!(
                        "architecture variant {index}: neither the catalogue's nor a declared one"
                    ))),
                }
            }
        }
        d.deserialize_enum("Arch", &VARIANTS, V)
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

/// Resolves an architecture on a robot into an actor layout (`ddpg-spec.md` §4.3-4.7).
///
/// The catalogue's: baseline obs → `actor_width` → `actor_width` → nA (the commander's width is
/// a layout parameter, so the catalogue needs nothing of the algorithm that trains it); the
/// others `commander_hidden` trunk layers of `actor_width`, then per body part a controller
/// with one branch per limb (width = the part's width, or the bottleneck), `controller_hidden`
/// shared hidden layers of the part's width, and a shared output of the limb's length.
/// Mirrored variants use the robot's mirrored body halves and fail on robots that have none;
/// bottlenecks apply to any robot (the paper ran them on Ant only). Declared ones: their form
/// says the same for their own controllers ([`ArchForm::layout`]).
pub fn layout(arch: Arch, robot: Robot, actor_width: usize) -> Result<ActorLayout, ArchError> {
    let err = |reason: String| ArchError {
        arch,
        robot,
        reason,
    };
    let form = arch.form().ok_or_else(|| {
        err("its declaration was not read here (run it from the spec that declares it)".into())
    })?;
    form.layout(robot, actor_width).map_err(err)
}

#[cfg(test)]
mod tests;
