//! The MuJoCo machinery every robot shares: loading and checking a model, stepping it the way
//! gym's `MujocoEnv.do_simulation` did, and saving/restoring its physics state.
//!
//! What MuJoCo 3.17 cannot reproduce of gym v2 on MuJoCo 1.5 (2018): the rules (observation,
//! reward, termination, reset noise) are v2's exactly, but the physics is not 1.5's. The
//! constraint solver, contact model and collision code changed across 2.x and 3.x, so
//! trajectories, contact forces (Ant's contact cost, Humanoid's impact cost) and returns differ
//! from 2018 runs; Walker2d's 2018 file used global coordinates, which MuJoCo 3 no longer
//! compiles, so gymnasium's local-coordinate conversion is used. `cfrc_ext` comes from an explicit
//! `mj_rnePostConstraint` after the last substep (as gymnasium does); which RK4 stage MuJoCo 1.5
//! left it at is not reproducible. What is checked is parity with gymnasium's v4 envs on the
//! same MuJoCo and model files (`tests/parity.rs`).
use std::path::{Path, PathBuf};
use std::sync::Once;

use mujoco_rs::prelude::{MjData, MjModel, MjtDisableBit, MjtObjBase, MjtState, MjtTrn};

use super::error::EnvError;
use super::physics::{self, Physics};
use super::robot::RobotDef;

/// The MuJoCo release this crate is written and tested against; any other is refused.
pub const MUJOCO_VERSION: &str = "3.17.0";

/// Episode length limit of the v2 tasks (gym's `TimeLimit`, `max_episode_steps=1000`).
pub const TIME_LIMIT: usize = 1000;

/// The state components saved in checkpoints: everything `mj_step` integrates, including the
/// solver's warm start, so a restored simulation continues bit-identically.
const STATE_SPEC: u32 = MjtState::mjSTATE_INTEGRATION as u32;

/// The version string of the linked MuJoCo library (`mj_versionString`), e.g. `3.17.0`.
pub fn mujoco_version() -> String {
    mujoco_rs::mujoco_version().to_string()
}

/// The folder holding the robot models: `$WSRL_ASSETS` if set, else the one baked in at build
/// time (`.deps/assets` of the checkout that built the binary).
pub fn assets_dir() -> PathBuf {
    std::env::var_os("WSRL_ASSETS")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(env!("WSRL_DEFAULT_ASSETS")))
}

/// Warnings MuJoCo gives about the robot models as gym shipped them, which a user cannot and
/// need not act on, so they are not printed. `settotalmass`: the 2018 half_cheetah.xml sets
/// its total mass with this compiler attribute, deprecated since MuJoCo 3 but applied as
/// before (the masses scaled to 14 kg at compile time; `env/physics.rs` relies on it). The
/// models are used as shipped, so the warning would come with every process that loads it.
const EXPECTED_WARNINGS: [&str; 1] = ["compiler attribute 'settotalmass' is deprecated"];

/// Routes MuJoCo's messages to stderr, each distinct warning once per process, and never to
/// `MUJOCO_LOG.TXT` in the working directory; [`EXPECTED_WARNINGS`] are left out.
fn no_log_file() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        // SAFETY: runs once, at the start of the process's first model load, before any MuJoCo
        // object of this crate exists (every `Sim` comes from `Sim::load`, which waits here),
        // so no other thread of ours can be using MuJoCo or reading its log configuration.
        unsafe { mujoco_rs::logging::set_log_handler(log_once) };
    });
}

fn log_once(message: &mujoco_rs::wrappers::mj_logging::MjLogMessage) {
    use std::collections::BTreeSet;
    use std::sync::Mutex;
    static SEEN: Mutex<BTreeSet<String>> = Mutex::new(BTreeSet::new());
    if (message.level() as i32) < 2 {
        return; // debug and info topics
    }
    let text = message.subject().to_string();
    if EXPECTED_WARNINGS.iter().any(|w| text.contains(w)) {
        return;
    }
    let mut seen = SEEN.lock().unwrap_or_else(|p| p.into_inner());
    if seen.insert(text.clone()) {
        eprintln!("MuJoCo warning: {text}");
    }
}

/// A loaded model and its simulation data, checked against a robot's facts.
#[derive(Debug)]
pub struct Sim {
    data: MjData<Box<MjModel>>,
    robot: &'static RobotDef,
    path: PathBuf,
    dt: f64,
}

impl Sim {
    /// Loads the MJCF at `path` for `robot`. Fails if the linked MuJoCo is not
    /// [`MUJOCO_VERSION`], if MuJoCo rejects the file, or if the model's actuators (the joints
    /// they drive, in order) or dimensions differ from the robot's table.
    pub fn load(robot: &'static RobotDef, path: &Path) -> Result<Sim, EnvError> {
        Sim::load_with(robot, path, &Physics::default())
    }

    /// [`Sim::load`] with the model-level `physics` options applied.
    pub fn load_with(
        robot: &'static RobotDef,
        path: &Path,
        physics: &Physics,
    ) -> Result<Sim, EnvError> {
        let version = mujoco_version();
        if version != MUJOCO_VERSION {
            return Err(EnvError::Model {
                path: path.to_path_buf(),
                reason: format!(
                    "the linked MuJoCo library is version {version}, this build needs exactly \
                     {MUJOCO_VERSION} (check MUJOCO_DYNAMIC_LINK_DIR / `just setup`)"
                ),
            });
        }
        no_log_file();
        if !path.is_file() {
            return Err(EnvError::Model {
                path: path.to_path_buf(),
                reason: "no such file (`just setup` fetches the robots' models; WSRL_ASSETS names \
                         the folder they are in)"
                    .into(),
            });
        }
        let mut model = physics::compile(path, physics).map_err(|reason| EnvError::Model {
            path: path.to_path_buf(),
            reason,
        })?;
        skip_island_discovery(&mut model);
        check_model(robot, &model).map_err(|reason| EnvError::Mismatch {
            path: path.to_path_buf(),
            robot: robot.id,
            reason,
        })?;
        let dt = model.opt().timestep * robot.frame_skip as f64;
        let mut data = MjData::new(Box::new(model));
        data.forward();
        Ok(Sim {
            data,
            robot,
            path: path.to_path_buf(),
            dt,
        })
    }

    /// The facts of the robot this model was checked against.
    pub fn robot(&self) -> &'static RobotDef {
        self.robot
    }

    /// The model file it was loaded from.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The compiled model.
    pub fn model(&self) -> &MjModel {
        self.data.model()
    }

    /// The simulation data (read-only; mutate through the methods here).
    pub fn data(&self) -> &MjData<Box<MjModel>> {
        &self.data
    }

    /// MuJoCo's integration step (`model.opt.timestep`).
    pub fn timestep(&self) -> f64 {
        self.model().opt().timestep
    }

    /// The env step's duration, gym's `dt = timestep * frame_skip`.
    pub fn dt(&self) -> f64 {
        self.dt
    }

    /// Id of the body called `name`, if any.
    pub fn body_id(&self, name: &str) -> Option<usize> {
        self.model().name_to_id(MjtObjBase::mjOBJ_BODY, name)
    }

    /// Where each actuator's joint angle is in `qpos`, in actuator order (action index i
    /// drives `qpos[addr[i]]`): what the report's limb coordination plots read.
    pub fn actuated_qpos_addr(&self) -> Vec<usize> {
        let m = self.model();
        let qposadr = m.jnt_qposadr();
        m.actuator_trnid()
            .iter()
            .map(|t| qposadr[t[0] as usize] as usize)
            .collect()
    }

    /// Clears the simulation to the model's defaults (`mj_resetData`: time 0, `qpos0`, zero
    /// velocities, controls and warm start), like gym's `sim.reset()`.
    pub fn reset_data(&mut self) {
        self.data.reset();
    }

    /// Sets `qpos` and `qvel` and recomputes everything derived from them (`mj_forward`), like
    /// gym's `set_state`. Lengths must be `nq` and `nv`.
    pub fn set_qpos_qvel(&mut self, qpos: &[f64], qvel: &[f64]) {
        self.data.qpos_mut().copy_from_slice(qpos);
        self.data.qvel_mut().copy_from_slice(qvel);
        self.data.forward();
    }

    /// gym's `do_simulation`: writes `ctrl` to `data.ctrl` unclamped (MuJoCo clamps only the
    /// force it derives from it), runs `frame_skip` `mj_step`s, then `mj_rnePostConstraint`
    /// for the robots whose rules read contact forces.
    ///
    /// MuJoCo 1.5 (gym v2's engine) computed `cacc`, `cfrc_int` and `cfrc_ext` inside every
    /// step; MuJoCo >= 2 only does so when a sensor needs them, which left gym's contact
    /// forces all zero. The explicit call restores them, as gymnasium does. Nothing else
    /// reads them, and the next step does not depend on them, so Walker2d and HalfCheetah
    /// skip the call.
    pub fn do_simulation(&mut self, ctrl: &[f64]) {
        self.data.ctrl_mut().copy_from_slice(ctrl);
        for _ in 0..self.robot.frame_skip {
            self.data.step();
        }
        if self.robot.reads_contact_forces {
            self.data.rne_post_constraint();
        }
    }

    /// Length of [`Sim::save_physics`]' output.
    pub fn physics_len(&self) -> usize {
        self.model().state_size(STATE_SPEC)
    }

    /// Appends the integration state (`mj_getState` with `mjSTATE_INTEGRATION`) to `out`.
    pub fn save_physics(&self, out: &mut Vec<f64>) {
        let start = out.len();
        out.resize(start + self.physics_len(), 0.0);
        self.data.read_state_into(STATE_SPEC, &mut out[start..]);
    }

    /// Restores a state written by [`Sim::save_physics`] (`mj_setState`); `state` must have
    /// exactly [`Sim::physics_len`] entries. Derived quantities (`xpos`, `cfrc_ext`, ...) are
    /// not part of it and keep whatever they held: the robots carry what they need of them.
    pub fn restore_physics(&mut self, state: &[f64]) -> Result<(), EnvError> {
        if state.len() != self.physics_len() {
            return Err(EnvError::State {
                robot: self.robot.id,
                reason: format!(
                    "physics state has {} values, the model needs {}",
                    state.len(),
                    self.physics_len()
                ),
            });
        }
        self.data
            .set_state(state, STATE_SPEC)
            .map_err(|e| EnvError::State {
                robot: self.robot.id,
                reason: e.to_string(),
            })
    }
}

/// Turns off MuJoCo 3's constraint-island discovery for a model with a single kinematic tree
/// (every robot here). Islands group the trees that constraints connect; with one tree there
/// is at most one island, so discovering it only costs time (`mj_island` was ~1 % of an
/// Ant-v2 training step; ~1.5 % in all). MuJoCo 1.5, which the original ran, had no islands.
/// The physics is unchanged: the golden runs' bits and the parity test's zero observation
/// difference against gymnasium (islands on) hold with it.
fn skip_island_discovery(model: &mut MjModel) {
    if model.ffi().ntree == 1 {
        model.opt_mut().disableflags |= MjtDisableBit::mjDSBL_ISLAND as i32;
    }
}

/// Observation length the v2 rules give for this model's sizes.
fn obs_dim_of(robot: &RobotDef, model: &MjModel) -> usize {
    let f = model.ffi();
    (robot.obs_dim_of)(f.nq as usize, f.nv as usize, f.nbody as usize)
}

/// Checks actuators (joint transmissions on the robot's joints, in order) and dimensions.
fn check_model(robot: &RobotDef, model: &MjModel) -> Result<(), String> {
    let expected = robot.actuator_names;
    let nu = model.ffi().nu as usize;
    if nu != expected.len() {
        return Err(format!("{nu} actuators, {} expected", expected.len()));
    }
    let trntype = model.actuator_trntype();
    let trnid = model.actuator_trnid();
    for (i, want) in expected.iter().enumerate() {
        if trntype[i] != MjtTrn::mjTRN_JOINT {
            return Err(format!(
                "actuator {i} does not drive a joint ({:?})",
                trntype[i]
            ));
        }
        let joint = usize::try_from(trnid[i][0]).ok();
        let got = joint.and_then(|j| model.id_to_name(MjtObjBase::mjOBJ_JOINT, j));
        if got != Some(*want) {
            return Err(format!(
                "actuator {i} drives joint {}, expected '{want}'",
                got.map_or("<unnamed>".to_string(), |g| format!("'{g}'"))
            ));
        }
    }
    let obs = obs_dim_of(robot, model);
    if obs != robot.obs_dim {
        return Err(format!(
            "observation would have {obs} entries, {} expected",
            robot.obs_dim
        ));
    }
    Ok(())
}
