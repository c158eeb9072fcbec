//! What tells apart the cells of a report that share a robot and an architecture (PPO's and
//! SAC's baseline side by side, one layout under two physics, one cell at two budgets), so
//! that figures and tables never draw or list two of them under one name.

use crate::arch::Arch;
use crate::env::Robot;

/// What a cell's variant can be told by.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct VariantKey {
    /// The robot.
    pub env: Robot,
    /// The architecture.
    pub arch: Arch,
    /// `ppo`, `sac`, `ddpg`.
    pub algorithm: &'static str,
    /// The physics tag (empty for MuJoCo 3.17 as it is).
    pub physics: String,
    /// The budget.
    pub epochs: u32,
    /// The cell's short hash.
    pub cell: String,
}

/// Each cell's variant (empty when there is nothing to tell it by) and rank (its line style).
/// What differs between two cells of one robot and architecture (the algorithm, the physics,
/// the budget) names every cell of the report by it, so one algorithm keeps one label and
/// one line style on every robot (`PPO` rank 0, solid; `SAC` rank 1, dotted). Cells still
/// alike in those get their hash. A report with no two such cells (every paper report)
/// labels nothing.
pub fn label_variants(cells: &[VariantKey]) -> Vec<(String, usize)> {
    let mut groups: Vec<Vec<usize>> = Vec::new();
    for (i, c) in cells.iter().enumerate() {
        match groups
            .iter_mut()
            .find(|g| (cells[g[0]].env, cells[g[0]].arch) == (c.env, c.arch))
        {
            Some(g) => g.push(i),
            None => groups.push(vec![i]),
        }
    }
    let differs = |f: &dyn Fn(&VariantKey) -> String| {
        groups
            .iter()
            .any(|g| g.iter().any(|&j| f(&cells[j]) != f(&cells[g[0]])))
    };
    let algorithm = differs(&|c| c.algorithm.to_string());
    let physics = differs(&|c| c.physics.clone());
    let epochs = differs(&|c| c.epochs.to_string());
    let labels: Vec<String> = cells
        .iter()
        .map(|c| {
            let mut parts = Vec::new();
            if algorithm {
                parts.push(c.algorithm.to_ascii_uppercase());
            }
            if physics {
                parts.push(if c.physics.is_empty() {
                    "MuJoCo 3.17 physics".to_string()
                } else {
                    format!("physics {}", c.physics)
                });
            }
            if epochs {
                parts.push(format!("{} epochs", c.epochs));
            }
            parts.join(", ")
        })
        .collect();
    // One rank per label across the report: its place among the sorted labels.
    let mut distinct = labels.clone();
    distinct.sort();
    distinct.dedup();
    let mut out: Vec<(String, usize)> = labels
        .iter()
        .map(|l| (l.clone(), distinct.binary_search(l).unwrap_or(0)))
        .collect();
    for g in &groups {
        let alike = g
            .iter()
            .any(|&i| g.iter().filter(|&&j| labels[j] == labels[i]).count() > 1);
        if !alike {
            continue;
        }
        for (k, &i) in g.iter().enumerate() {
            let cell = format!("cell {}", cells[i].cell);
            let v = &labels[i];
            out[i] = (
                if v.is_empty() {
                    cell
                } else {
                    format!("{v}, {cell}")
                },
                k,
            );
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn key(env: Robot, algorithm: &'static str, cell: &str) -> VariantKey {
        VariantKey {
            env,
            arch: Arch::BASELINE,
            algorithm,
            physics: String::new(),
            epochs: 100,
            cell: cell.into(),
        }
    }

    #[test]
    fn cells_alone_on_their_robot_and_architecture_have_no_variant() {
        let mut c = vec![
            key(Robot::WALKER2D, "ddpg", "a"),
            key(Robot::ANT, "ddpg", "b"),
        ];
        c[1].arch = Arch::COMMANDER2_CONTROLLER2;
        c.push(key(Robot::ANT, "ddpg", "c"));
        assert!(
            label_variants(&c)
                .iter()
                .all(|(v, r)| v.is_empty() && *r == 0)
        );
    }

    #[test]
    fn two_algorithms_name_every_cell_with_one_style_per_algorithm() {
        // SAC's cell first on Walker2d, PPO's first on HalfCheetah; Ant's PPO cell is alone
        // on its robot and still PPO's: the ranks follow the algorithm, not the order.
        let c = [
            key(Robot::WALKER2D, "sac", "a"),
            key(Robot::WALKER2D, "ppo", "b"),
            key(Robot::HALF_CHEETAH, "ppo", "c"),
            key(Robot::HALF_CHEETAH, "sac", "d"),
            key(Robot::ANT, "ppo", "e"),
        ];
        let got = label_variants(&c);
        for (k, (v, r)) in c.iter().zip(&got) {
            let want = match k.algorithm {
                "ppo" => ("PPO", 0),
                _ => ("SAC", 1),
            };
            assert_eq!((v.as_str(), *r), want, "{}", k.cell);
        }
    }

    #[test]
    fn cells_that_differ_in_nothing_named_fall_back_to_their_hash() {
        let c = [
            key(Robot::WALKER2D, "ddpg", "0123456789ab"),
            key(Robot::WALKER2D, "ddpg", "ba9876543210"),
        ];
        let got = label_variants(&c);
        assert_eq!(got[0], ("cell 0123456789ab".to_string(), 0));
        assert_eq!(got[1], ("cell ba9876543210".to_string(), 1));
    }

    #[test]
    fn physics_names_both_sides() {
        let mut c = [key(Robot::ANT, "ddpg", "a"), key(Robot::ANT, "ddpg", "b")];
        c[1].physics = "mujoco150".into();
        let got = label_variants(&c);
        assert_eq!(got[0].0, "MuJoCo 3.17 physics");
        assert_eq!(got[1].0, "physics mujoco150");
        assert_ne!(got[0].1, got[1].1);
    }
}
