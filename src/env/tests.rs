//! Unit tests of the env layer on the real models (needs `.deps/assets`, see `just setup`).
use rand::SeedableRng;

use super::*;

fn rng(seed: u64) -> EnvRng {
    EnvRng::seed_from_u64(seed)
}

/// Runs `n` steps of seeded random actions; returns every obs, reward and term bit-for-bit.
fn run(env: &mut RobotEnv, n: usize, seed: u64) -> Vec<u64> {
    let mut r = rng(seed);
    let (mut obs, mut a) = (vec![0.0; env.obs_dim()], vec![0.0; env.act_dim()]);
    let mut bits = Vec::new();
    for _ in 0..n {
        env.random_action(&mut r, &mut a);
        let s = env.step(&a, &mut obs);
        bits.extend(
            obs.iter()
                .chain([&s.reward])
                .chain(&s.terms.values)
                .map(|v| v.to_bits()),
        );
        bits.push(u64::from(s.terminated));
    }
    bits
}

#[test]
fn links_mujoco_3_17_0() {
    assert_eq!(mujoco_version(), MUJOCO_VERSION);
}

#[test]
fn half_cheetah_model_is_not_an_ant() {
    let path = assets_dir().join(Robot::HALF_CHEETAH.model_file());
    let err = make_env(Robot::ANT, Some(&path)).unwrap_err();
    assert!(
        matches!(
            err,
            EnvError::Mismatch {
                robot: "Ant-v2",
                ..
            }
        ),
        "{err}"
    );
    assert!(err.to_string().contains("6 actuators, 8 expected"), "{err}");
}

#[test]
fn walker_model_is_not_a_cheetah() {
    // Same actuator count, different joints: caught by the joint names.
    let path = assets_dir().join(Robot::WALKER2D.model_file());
    let err = make_env(Robot::HALF_CHEETAH, Some(&path)).unwrap_err();
    assert!(err.to_string().contains("expected 'bthigh'"), "{err}");
}

#[test]
fn missing_model_is_a_model_error() {
    let err = make_env(
        Robot::ANT,
        Some(std::path::Path::new("/nonexistent/ant.xml")),
    )
    .unwrap_err();
    assert!(matches!(err, EnvError::Model { .. }), "{err}");
    // It names the file and how to get it.
    let msg = err.to_string();
    assert!(
        msg.contains("/nonexistent/ant.xml") && msg.contains("just setup"),
        "{msg}"
    );
}

#[test]
fn every_robot_loads_with_its_dimensions() {
    for robot in Robot::ALL {
        let mut env = make_env(robot, None).unwrap_or_else(|e| panic!("{e}"));
        let mut obs = vec![f64::NAN; robot.obs_dim()];
        env.reset(&mut rng(1), &mut obs);
        assert!(obs.iter().all(|v| v.is_finite()), "{robot}");
        assert_eq!(env.act_dim(), robot.act_dim());
    }
}

#[test]
fn every_robot_is_one_tree_solved_without_island_discovery() {
    for robot in Robot::ALL {
        let env = make_env(robot, None).unwrap_or_else(|e| panic!("{e}"));
        let m = env.sim().model().ffi();
        assert_eq!(m.ntree, 1, "{robot}");
        let island = mujoco_rs::prelude::MjtDisableBit::mjDSBL_ISLAND as i32;
        assert_ne!(m.opt.disableflags & island, 0, "{robot}");
    }
}

#[test]
fn time_limit_truncates_at_exactly_1000_steps() {
    let mut env = make_env(Robot::HALF_CHEETAH, None).unwrap();
    let mut obs = vec![0.0; env.obs_dim()];
    env.reset(&mut rng(2), &mut obs);
    let a = vec![0.0; env.act_dim()];
    for k in 1..=TIME_LIMIT {
        let s = env.step(&a, &mut obs);
        assert!(!s.terminated);
        assert_eq!(s.truncated, k == TIME_LIMIT, "step {k}");
    }
    env.reset(&mut rng(2), &mut obs);
    assert_eq!(env.elapsed_steps(), 0);
    assert!(!env.step(&a, &mut obs).truncated);
}

#[test]
fn restored_state_continues_bit_identically() {
    for robot in Robot::ALL {
        let mut env = make_env(robot, None).unwrap();
        let mut obs = vec![0.0; env.obs_dim()];
        env.reset(&mut rng(3), &mut obs);
        run(&mut env, 25, 4);
        let saved = env.save_state();
        let first = run(&mut env, 40, 5);
        env.restore_state(&saved).unwrap();
        assert_eq!(env.elapsed_steps(), 25);
        assert!(first == run(&mut env, 40, 5), "{robot}: same env");
        // A fresh env, whose derived quantities never saw this trajectory.
        let mut fresh = make_env(robot, None).unwrap();
        fresh.restore_state(&saved).unwrap();
        assert!(first == run(&mut fresh, 40, 5), "{robot}: fresh env");
    }
}

#[test]
fn restore_rejects_a_foreign_state() {
    let cheetah = make_env(Robot::HALF_CHEETAH, None).unwrap().save_state();
    let mut ant = make_env(Robot::ANT, None).unwrap();
    assert!(matches!(
        ant.restore_state(&cheetah),
        Err(EnvError::State { .. })
    ));
}

#[test]
fn ant_feels_the_ground() {
    let mut env = make_env(Robot::ANT, None).unwrap();
    let mut obs = vec![0.0; env.obs_dim()];
    env.reset(&mut rng(6), &mut obs);
    let a = vec![0.0; env.act_dim()];
    let mut contact = 0.0;
    for _ in 0..20 {
        contact = env.step(&a, &mut obs).terms.values[2];
    }
    // obs = qpos[2:] (13), qvel (14), clipped cfrc_ext (84): contact forces are not all zero.
    let forces = &obs[27..];
    assert_eq!(forces.len(), 84);
    assert!(
        forces.iter().filter(|f| f.abs() > 1e-6).count() > 6,
        "{forces:?}"
    );
    assert!(contact < 0.0, "contact cost {contact}");
}

#[test]
fn reward_is_the_sum_of_its_terms() {
    for robot in Robot::ALL {
        let mut env = make_env(robot, None).unwrap();
        let mut obs = vec![0.0; env.obs_dim()];
        env.reset(&mut rng(7), &mut obs);
        let (mut r, mut a) = (rng(8), vec![0.0; env.act_dim()]);
        for _ in 0..10 {
            env.random_action(&mut r, &mut a);
            let s = env.step(&a, &mut obs);
            let sum: f64 = s.terms.iter().map(|(_, v)| v).sum();
            assert!(
                (s.reward - sum).abs() <= 1e-12 * sum.abs().max(1.0),
                "{robot}"
            );
            assert_eq!(s.terms.names.len(), s.terms.iter().count());
        }
    }
}

#[test]
fn reset_noise_stays_in_gyms_ranges() {
    let mut env = make_env(Robot::WALKER2D, None).unwrap();
    let mut obs = vec![0.0; env.obs_dim()];
    env.reset(&mut rng(9), &mut obs);
    let q0 = env.sim().model().qpos0().to_vec();
    assert!(
        env.qpos()
            .iter()
            .zip(&q0)
            .all(|(q, q0)| (q - q0).abs() <= 0.005)
    );
    assert!(env.qvel().iter().all(|v| v.abs() <= 0.005));
    let first = env.qpos().to_vec();
    env.reset(&mut rng(9), &mut obs);
    assert_eq!(first, env.qpos(), "same seed, same reset");
}

#[test]
fn humanoid_charges_the_raw_control() {
    // data.ctrl keeps the unclamped action; gym v2's control cost reads it.
    let mut env = make_env(Robot::HUMANOID, None).unwrap();
    let mut obs = vec![0.0; env.obs_dim()];
    env.reset(&mut rng(10), &mut obs);
    let a = vec![1.0; env.act_dim()]; // ctrlrange is +-0.4
    let s = env.step(&a, &mut obs);
    assert_eq!(s.terms.names[1], "ctrl");
    assert!(
        (s.terms.values[1] + 0.1 * 17.0).abs() < 1e-12,
        "{}",
        s.terms.values[1]
    );
}

#[test]
fn the_end_reason_names_exactly_the_states_the_task_terminates_in() {
    // Random actions topple Walker2d and Humanoid. Ant, which random actions keep healthy to
    // the time limit, also starts every other episode dropped from a torso height of 1.1
    // (above the healthy range, where a saturated policy's hops take it).
    for robot in Robot::ALL {
        let mut env = make_env(robot, None).unwrap();
        let (mut obs, mut a) = (vec![0.0; env.obs_dim()], vec![0.0; env.act_dim()]);
        let (mut r, mut ended) = (rng(11), 0);
        for episode in 0..6 {
            env.reset(&mut r, &mut obs);
            if robot == Robot::ANT && episode % 2 == 1 {
                let mut raised = env.sim().model().qpos0().to_vec();
                raised[2] = 1.1;
                let still = vec![0.0; env.qvel().len()];
                env.reset_to(&raised, &still, &mut obs).unwrap();
            }
            loop {
                env.random_action(&mut r, &mut a);
                let s = env.step(&a, &mut obs);
                let reason = env.end_reason();
                assert_eq!(s.terminated, reason.is_some(), "{robot}: {reason:?}");
                if s.terminated {
                    ended += 1;
                    assert!(reason.unwrap().contains("outside"), "{robot}");
                }
                if s.terminated || s.truncated {
                    break;
                }
            }
        }
        if robot == Robot::HALF_CHEETAH {
            assert_eq!(ended, 0, "HalfCheetah never terminates");
        } else {
            assert!(
                ended > 0,
                "{robot}: no episode ended early, nothing was checked"
            );
        }
    }
}
