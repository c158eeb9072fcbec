//! Named undoings of documented MuJoCo 1.50 -> 3.x model changes, applied when a robot's model
//! is loaded, so that a cell can test whether a difference from the original runs (MuJoCo
//! 1.50) follows the engine version.
//!
//! Only changes that live in the compiled model can be undone this way; solver, integrator and
//! collision code changes cannot (`../shared/notes/mujoco-versions.md` lists them all). The
//! default is MuJoCo 3.17 as it is: a spec that does not name an option keeps its cell hash.

use std::path::Path;

use mujoco_rs::prelude::{MjModel, MjSpec, MjtGeomBase, SpecElement};
use mujoco_rs::wrappers::mj_editing::{MjsBody, MjsOrientation};
use serde::{Deserialize, Serialize};

/// How the margin of a contact is made from its two geoms' margins.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ContactMargins {
    /// MuJoCo >= 3.5: the two margins are summed (Ant's 0.01 + 0.01 floor contacts start at 2 cm).
    #[default]
    Summed,
    /// MuJoCo 1.50 (and up to 3.4): the larger of the two. Emulated by halving every geom's
    /// margin, which is exact when the two geoms of every colliding pair have the same margin
    /// (true of all four robots; checked at load).
    Max,
}

/// How `inertiafromgeom` turns a capsule into mass and inertia.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum CapsuleInertia {
    /// MuJoCo >= 2.1.1: the exact capsule (cylinder plus two hemispheres).
    #[default]
    Exact,
    /// MuJoCo 1.50 (and up to 2.1.0): a cylinder of the capsule's radius over its middle
    /// section extended by half the radius at each end (MuJoCo's changelog, 2.1.1). The capsule
    /// keeps its collision shape; its mass moves to a non-colliding cylinder of that size.
    Cylinder,
}

/// The model-level physics options of a robot (spec key `physics`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Physics {
    /// Contact margin rule; default MuJoCo 3.17's (summed).
    #[serde(default, skip_serializing_if = "is_default")]
    pub contact_margins: ContactMargins,
    /// Capsule mass and inertia; default MuJoCo 3.17's (exact).
    #[serde(default, skip_serializing_if = "is_default")]
    pub capsule_inertia: CapsuleInertia,
}

fn is_default<T: Default + PartialEq>(t: &T) -> bool {
    *t == T::default()
}

impl Physics {
    /// MuJoCo 3.17 as it is (what every cell used before these options existed).
    pub fn is_default(&self) -> bool {
        *self == Physics::default()
    }

    /// Every model-level undoing of a MuJoCo 1.50 change at once.
    pub const MUJOCO_150: Physics = Physics {
        contact_margins: ContactMargins::Max,
        capsule_inertia: CapsuleInertia::Cylinder,
    };

    /// A short tag for labels: empty for the default, else e.g. `margins=max, capsules=cylinder`.
    pub fn tag(&self) -> String {
        let mut parts = Vec::new();
        if self.contact_margins != ContactMargins::default() {
            parts.push("margins=max");
        }
        if self.capsule_inertia != CapsuleInertia::default() {
            parts.push("capsules=cylinder");
        }
        parts.join(", ")
    }
}

/// Compiles the MJCF at `path` with `physics` applied. The default options load the file as
/// `mj_loadXML` does, untouched; others go through MuJoCo's model-editing API (`mjSpec`).
pub(crate) fn compile(path: &Path, physics: &Physics) -> Result<MjModel, String> {
    if physics.is_default() {
        return MjModel::from_xml(path).map_err(|e| e.to_string());
    }
    let mut spec = MjSpec::from_xml(path).map_err(|e| e.to_string())?;
    if physics.capsule_inertia == CapsuleInertia::Cylinder {
        capsules_as_cylinders(&mut spec)?;
    }
    if physics.contact_margins == ContactMargins::Max {
        halve_margins(&mut spec)?;
    }
    spec.compile().map_err(|e| e.to_string())
}

/// Halves every geom's margin (and gap), after checking that all colliding geoms share one
/// margin and one gap, so that `a/2 + b/2` equals `max(a, b)` for every pair.
fn halve_margins(spec: &mut MjSpec) -> Result<(), String> {
    let colliding: Vec<(f64, f64)> = spec
        .geom_iter()
        .filter(|g| g.contype() != 0 || g.conaffinity() != 0)
        .map(|g| (g.margin(), g.gap()))
        .collect();
    if let Some(&first) = colliding.first()
        && let Some(other) = colliding.iter().find(|&&m| m != first)
    {
        return Err(format!(
            "contact_margins = \"max\" needs one margin and gap on every colliding geom, found \
             margin/gap {first:?} and {other:?}: halving would not give the pairwise maximum"
        ));
    }
    for g in spec.geom_iter_mut() {
        g.set_margin(g.margin() / 2.0);
        g.set_gap(g.gap() / 2.0);
    }
    Ok(())
}

/// One capsule's placement and size, copied to its inertial stand-in.
struct CapsuleCopy {
    pos: [f64; 3],
    quat: [f64; 4],
    alt: MjsOrientation,
    fromto: [f64; 6],
    size: [f64; 3],
    density: f64,
}

/// `mjsOrientation` is not `Copy`; its fields are plain values.
fn copy_orientation(o: &MjsOrientation) -> MjsOrientation {
    MjsOrientation {
        type_: o.type_,
        axisangle: o.axisangle,
        xyaxes: o.xyaxes,
        zaxis: o.zaxis,
        euler: o.euler,
    }
}

/// Gives every capsule's mass and inertia to a non-colliding, invisible cylinder of the same
/// radius whose length is the capsule's middle section plus one radius, in the same body and
/// frame; the capsule itself gets density 0 (it still collides as before).
fn capsules_as_cylinders(spec: &mut MjSpec) -> Result<(), String> {
    for body in spec.world_body_mut().body_iter_mut() {
        capsules_of_subtree(body)?;
    }
    Ok(())
}

/// [`capsules_as_cylinders`] on `body` and its descendants (bodies may be unnamed, so the
/// tree is walked rather than looked up).
fn capsules_of_subtree(body: &mut MjsBody) -> Result<(), String> {
    let mut copies = Vec::new();
    for g in body.geom_iter(false) {
        if g.type_() != MjtGeomBase::mjGEOM_CAPSULE {
            continue;
        }
        if g.mass().is_finite() && g.mass() >= 0.0 {
            return Err(format!(
                "body `{}`: a capsule with an explicit mass; capsule_inertia = \"cylinder\" \
                 only applies to density-derived masses",
                body.name()
            ));
        }
        let r = g.size()[0];
        let mut fromto = *g.fromto();
        let mut size = *g.size();
        if fromto.iter().all(|v| v.is_finite()) {
            // Extend the segment by r/2 at each end.
            let d: Vec<f64> = (0..3).map(|i| fromto[i + 3] - fromto[i]).collect();
            let len = d.iter().map(|v| v * v).sum::<f64>().sqrt();
            if len > 0.0 {
                for i in 0..3 {
                    let u = d[i] / len * r / 2.0;
                    fromto[i] -= u;
                    fromto[i + 3] += u;
                }
            }
        } else {
            size[1] += r / 2.0;
        }
        copies.push(CapsuleCopy {
            pos: *g.pos(),
            quat: *g.quat(),
            alt: copy_orientation(g.alt()),
            fromto,
            size,
            density: g.density(),
        });
    }
    if !copies.is_empty() {
        for g in body.geom_iter_mut(false) {
            if g.type_() == MjtGeomBase::mjGEOM_CAPSULE {
                g.set_density(0.0);
            }
        }
    }
    for c in copies {
        let proxy = body.add_geom();
        proxy.set_type(MjtGeomBase::mjGEOM_CYLINDER);
        *proxy.pos_mut() = c.pos;
        *proxy.quat_mut() = c.quat;
        *proxy.alt_mut() = c.alt;
        *proxy.fromto_mut() = c.fromto;
        *proxy.size_mut() = c.size;
        proxy.set_density(c.density);
        proxy.set_contype(0);
        proxy.set_conaffinity(0);
        proxy.set_group(5);
        *proxy.rgba_mut() = [0.0; 4];
    }
    for child in body.body_iter_mut() {
        capsules_of_subtree(child)?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use std::f64::consts::PI;

    use super::*;
    use crate::env::{Robot, assets_dir};

    const CAPSULE_BODY: &str = r#"<mujoco><worldbody>
      <body name="a" pos="0 0 1"><freejoint/>
        <geom type="capsule" size="0.05 0.2" density="1000" margin="0.01"/></body>
      <body name="b" pos="1 0 1"><freejoint/>
        <geom type="capsule" fromto="0 0 0 0.4 0 0" size="0.05" density="1000" margin="0.01"/></body>
      <geom type="plane" size="5 5 0.1" margin="0.01"/>
    </worldbody></mujoco>"#;

    fn model_of(xml: &str, physics: &Physics) -> Result<MjModel, String> {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("m.xml");
        std::fs::write(&path, xml).unwrap();
        compile(&path, physics)
    }

    fn close(a: f64, b: f64) -> bool {
        (a - b).abs() <= 1e-12 * a.abs().max(b.abs())
    }

    #[test]
    fn a_cylinder_capsule_has_mujoco_150s_mass_and_inertia() {
        let (r, h, rho) = (0.05_f64, 0.2_f64, 1000.0);
        let exact = model_of(CAPSULE_BODY, &Physics::default()).unwrap();
        let old = model_of(
            CAPSULE_BODY,
            &Physics {
                capsule_inertia: CapsuleInertia::Cylinder,
                ..Physics::default()
            },
        )
        .unwrap();
        let exact_mass = rho * PI * r * r * (2.0 * h + 4.0 * r / 3.0);
        let old_mass = rho * PI * r * r * (2.0 * h + r);
        let len = 2.0 * h + r;
        let mut want = [
            old_mass * (3.0 * r * r + len * len) / 12.0,
            old_mass * (3.0 * r * r + len * len) / 12.0,
            old_mass * r * r / 2.0,
        ];
        want.sort_by(f64::total_cmp);
        // Body a: capsule along its z axis; body b: the same capsule along x, by fromto.
        for body in [1, 2] {
            assert!(close(exact.body_mass()[body], exact_mass), "{body}");
            assert!(close(old.body_mass()[body], old_mass), "{body}");
            let mut got = old.body_inertia()[body];
            got.sort_by(f64::total_cmp);
            for (g, w) in got.iter().zip(want) {
                assert!(close(*g, w), "body {body}: inertia {got:?}, want {want:?}");
            }
        }
        // The capsule still collides; its stand-in does not.
        let types = old.geom_type();
        let (contype, conaffinity) = (old.geom_contype(), old.geom_conaffinity());
        for g in 0..types.len() {
            let collides = contype[g] != 0 || conaffinity[g] != 0;
            assert_eq!(
                collides,
                types[g] != MjtGeomBase::mjGEOM_CYLINDER,
                "geom {g}"
            );
        }
    }

    #[test]
    fn max_margins_halve_every_margin_and_refuse_unequal_ones() {
        let physics = Physics {
            contact_margins: ContactMargins::Max,
            ..Physics::default()
        };
        let m = model_of(CAPSULE_BODY, &physics).unwrap();
        assert!(
            m.geom_margin().iter().all(|&v| v == 0.005),
            "{:?}",
            m.geom_margin()
        );
        let unequal = CAPSULE_BODY.replacen("margin=\"0.01\"", "margin=\"0.02\"", 1);
        let e = model_of(&unequal, &physics).unwrap_err();
        assert!(e.contains("contact_margins"), "{e}");
    }

    #[test]
    fn every_robot_loads_with_mujoco_150_physics() {
        for robot in Robot::ALL {
            let path = assets_dir().join(robot.model_file());
            let now = compile(&path, &Physics::default()).unwrap();
            let old = compile(&path, &Physics::MUJOCO_150).unwrap();
            crate::env::make_env_with(robot, None, &Physics::MUJOCO_150)
                .unwrap_or_else(|e| panic!("{robot}: {e}"));
            let total = |m: &MjModel| m.body_mass().iter().sum::<f64>();
            // The capsules' hemispheres (4/3 r) weigh more than 1.50's r/2 extensions (r).
            let lost: f64 = (0..now.geom_type().len())
                .filter(|&g| now.geom_type()[g] == MjtGeomBase::mjGEOM_CAPSULE)
                .map(|g| {
                    let r = now.geom_size()[g][0];
                    PI * r * r * r / 3.0
                })
                .sum();
            match robot {
                // settotalmass = 14 rescales either way.
                Robot::HALF_CHEETAH => assert!(close(total(&now), total(&old)), "{robot}"),
                // Every capsule at the default density (Ant 5, Walker2d and Humanoid 1000).
                _ => {
                    let rho = if robot == Robot::ANT { 5.0 } else { 1000.0 };
                    let d = total(&now) - total(&old);
                    assert!((d - rho * lost).abs() < 1e-9 * total(&now), "{robot}: {d}");
                }
            }
            if robot == Robot::ANT {
                assert!(old.geom_margin().iter().all(|&v| v == 0.005));
            }
        }
    }
}
