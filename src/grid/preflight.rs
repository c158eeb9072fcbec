//! Before a grid starts its workers: every robot model the runs left to do need loads, so a
//! machine without the models (or with the wrong MuJoCo) says so once, before anything starts,
//! instead of failing each run in turn.

use super::Plan;
use crate::env::{Physics, Robot, make_env_with};

impl Plan {
    /// Loads the model of each robot (with its cell's physics options) that a run still to do
    /// needs; the first that does not load is the error, naming the robot, the file and why.
    pub fn check_models(&self) -> Result<(), String> {
        let mut checked: Vec<(Robot, Physics)> = Vec::new();
        for r in self.todo() {
            let c = &self.cells[r.cell].spec;
            if checked.iter().any(|(e, p)| *e == c.env && *p == c.physics) {
                continue;
            }
            make_env_with(c.env, None, &c.physics)
                .map_err(|e| format!("{}: {e}; no run was started", c.env))?;
            checked.push((c.env, c.physics));
        }
        Ok(())
    }
}
