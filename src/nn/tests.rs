//! Gradient checks and structural tests of the networks.
//!
//! # How the gradient checks work and why their tolerance catches errors
//!
//! The networks are generic over the scalar, so the checks run the *same code* in f64. The loss
//! is `L = Σ c ⊙ output` with fixed random `c`, so `dL/doutput = c`. Analytic gradients from
//! `backward` are compared with central differences `(L(θ+h·e) − L(θ−h·e)) / 2h`, h = 1e-5:
//!
//! * per entry, for up to [`ENTRIES_PER_VAR`] entries of **every** variable (always including the
//!   entry with the largest analytic gradient), passing if
//!   `|g − fd| ≤ RTOL·|fd| + ATOL·scale` with `RTOL = 1e-6`, `ATOL = 1e-7` and `scale` the
//!   largest |fd| over the checked entries;
//! * along a random unit direction with ±1/sqrt(n) entries over all parameters at once (`g·v`
//!   vs the directional difference), relative error ≤ 1e-6.
//!
//! In f64 the difference quotient's own error is ~1e-10 absolute (truncation ~h², rounding
//! ~1e-16·|L|/h), and the observed worst entry is printed by each check; a missing or wrong
//! term in a backward pass changes gradients by a sizeable fraction of their size. Tests below
//! show that adding `1e-4·scale` to a single entry, or scaling a shared controller's gradient
//! by 3/4 (as if one of four limbs were dropped from the sum), fails the check.
//!
//! Parameters are not at their initial values (final layers at U(±3e-3) would make every
//! upstream gradient tiny): kernels, biases and LN γ/β are all drawn at O(1) so every term of
//! every layer contributes. ReLU kinks could spoil a difference quotient only if a
//! pre-activation lies within ~h of 0, which random data makes vanishingly unlikely.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::*;
use crate::arch::{Arch, layout};
use crate::ddpg::DdpgConfig;
use crate::env::Robot;

const H: f64 = 1e-5;
const RTOL: f64 = 1e-6;
const ATOL: f64 = 1e-7;
const ENTRIES_PER_VAR: usize = 6;
const DIR_RTOL: f64 = 1e-6;

fn rng(seed: u64) -> ChaCha8Rng {
    ChaCha8Rng::seed_from_u64(seed)
}

/// O(1) parameters of every kind (see the module doc).
fn busy_params(infos: &[ParamInfo], rng: &mut impl Rng) -> Vec<f64> {
    let n = infos.last().map_or(0, |i| i.offset + i.len);
    let mut p = vec![0.0; n];
    for info in infos {
        for x in &mut p[info.range()] {
            *x = match info.kind {
                ParamKind::Kernel => {
                    let lim = (6.0 / (info.shape[0] + info.shape[1]) as f64).sqrt();
                    rng.random_range(-lim..lim) * if info.output_layer { 2.0 } else { 1.0 }
                }
                ParamKind::Bias => rng.random_range(-0.3..0.3),
                ParamKind::LnGain => rng.random_range(0.5..1.5),
                ParamKind::LnOffset => rng.random_range(-0.3..0.3),
            };
        }
    }
    p
}

fn uniform(n: usize, lim: f64, rng: &mut impl Rng) -> Vec<f64> {
    (0..n).map(|_| rng.random_range(-lim..lim)).collect()
}

/// Outcome of a finite-difference comparison.
#[derive(Debug)]
struct Check {
    worst_excess: f64,
    worst_name: String,
    max_abs_err: f64,
    scale: f64,
    dir_rel_err: f64,
    checked: usize,
    nonzero: usize,
}

impl Check {
    fn passed(&self) -> bool {
        self.worst_excess <= 0.0 && self.dir_rel_err <= DIR_RTOL
    }
}

/// Entries to check: up to `ENTRIES_PER_VAR` per variable, including its largest-|g| entry.
fn pick_entries(infos: &[ParamInfo], g: &[f64], rng: &mut impl Rng) -> Vec<(usize, String)> {
    let mut out = Vec::new();
    for info in infos {
        let r = info.range();
        let argmax = r
            .clone()
            .max_by(|&a, &b| g[a].abs().total_cmp(&g[b].abs()))
            .unwrap();
        let mut idx = vec![argmax];
        if info.len <= ENTRIES_PER_VAR {
            idx = r.collect();
        } else {
            while idx.len() < ENTRIES_PER_VAR {
                idx.push(rng.random_range(r.clone()));
            }
        }
        out.extend(idx.into_iter().map(|i| (i, info.name.clone())));
    }
    out
}

/// Compares `g` (analytic dL/dθ) with central differences of `loss` at `theta`.
fn fd_compare(
    infos: &[ParamInfo],
    theta: &[f64],
    g: &[f64],
    mut loss: impl FnMut(&[f64]) -> f64,
    rng: &mut impl Rng,
) -> Check {
    let entries = pick_entries(infos, g, rng);
    let mut t = theta.to_vec();
    let fd: Vec<f64> = entries
        .iter()
        .map(|&(i, _)| {
            t[i] = theta[i] + H;
            let up = loss(&t);
            t[i] = theta[i] - H;
            let down = loss(&t);
            t[i] = theta[i];
            (up - down) / (2.0 * H)
        })
        .collect();
    let scale = fd.iter().fold(0.0f64, |m, x| m.max(x.abs())).max(1e-300);
    let mut worst_excess = f64::NEG_INFINITY;
    let mut worst_name = String::new();
    let mut max_abs_err = 0.0f64;
    for ((i, name), &n) in entries.iter().zip(&fd) {
        let err = (g[*i] - n).abs();
        max_abs_err = max_abs_err.max(err);
        let excess = err - (RTOL * n.abs() + ATOL * scale);
        if excess > worst_excess {
            worst_excess = excess;
            worst_name = format!("{name}[{}]: analytic {} vs fd {n}", i, g[*i]);
        }
    }
    // directional derivative over all parameters
    let unit = 1.0 / (theta.len() as f64).sqrt();
    let v: Vec<f64> = (0..theta.len())
        .map(|_| if rng.random_bool(0.5) { unit } else { -unit })
        .collect();
    let hd = H;
    let shifted = |s: f64| {
        theta
            .iter()
            .zip(&v)
            .map(|(a, b)| a + s * b)
            .collect::<Vec<_>>()
    };
    let dir_fd = (loss(&shifted(hd)) - loss(&shifted(-hd))) / (2.0 * hd);
    let dir_an: f64 = g.iter().zip(&v).map(|(a, b)| a * b).sum();
    let dir_rel_err = (dir_fd - dir_an).abs() / dir_an.abs().max(dir_fd.abs()).max(1e-300);
    let nonzero = fd.iter().filter(|x| x.abs() > 1e-9 * scale).count();
    Check {
        worst_excess,
        worst_name,
        max_abs_err,
        scale,
        dir_rel_err,
        checked: entries.len(),
        nonzero,
    }
}

struct ActorCase {
    actor: ActorOf<f64>,
    theta: Vec<f64>,
    obs: Vec<f64>,
    c: Vec<f64>,
    batch: usize,
}

impl ActorCase {
    fn new(arch: Arch, robot: Robot, layer_norm: bool, eps: f64, batch: usize, seed: u64) -> Self {
        let l = layout(arch, robot, DdpgConfig::default().actor_width).unwrap();
        ActorCase::of(l, layer_norm, eps, batch, seed)
    }

    fn of(l: ActorLayout, layer_norm: bool, eps: f64, batch: usize, seed: u64) -> Self {
        let actor = ActorOf::<f64>::new(l, layer_norm, eps);
        let mut r = rng(seed);
        let theta = busy_params(actor.params_info(), &mut r);
        let obs = uniform(batch * actor.obs_dim(), 2.0, &mut r);
        let c = uniform(batch * actor.act_dim(), 1.0, &mut r);
        ActorCase {
            actor,
            theta,
            obs,
            c,
            batch,
        }
    }

    fn loss(&self, theta: &[f64], ws: &mut ActorWorkspaceOf<f64>) -> f64 {
        let a = self.actor.forward(theta, &self.obs, self.batch, ws);
        a.iter().zip(&self.c).map(|(a, c)| a * c).sum()
    }

    fn grad(&self) -> Vec<f64> {
        let mut ws = self.actor.workspace(self.batch);
        self.actor
            .forward(&self.theta, &self.obs, self.batch, &mut ws);
        let mut g = vec![f64::NAN; self.actor.num_params()];
        self.actor
            .backward(&self.theta, &self.obs, &mut ws, &self.c, &mut g);
        assert!(
            g.iter().all(|x| x.is_finite()),
            "backward left entries unwritten"
        );
        g
    }

    fn check_with(&self, g: &[f64], seed: u64) -> Check {
        let mut ws = self.actor.workspace(self.batch);
        fd_compare(
            self.actor.params_info(),
            &self.theta,
            g,
            |t| self.loss(t, &mut ws),
            &mut rng(seed),
        )
    }
}

fn all_pairs() -> Vec<(Robot, Arch)> {
    let cfg = DdpgConfig::default();
    Robot::ALL
        .into_iter()
        .flat_map(|r| Arch::ALL.into_iter().map(move |a| (r, a)))
        .filter(|&(r, a)| layout(a, r, cfg.actor_width).is_ok())
        .collect()
}

fn run_actor_checks(layer_norm: bool, eps: f64) {
    run_actor_checks_of(layer_norm, eps, |l| l);
}

fn run_actor_checks_of(layer_norm: bool, eps: f64, head: impl Fn(ActorLayout) -> ActorLayout) {
    let mut failures = Vec::new();
    for (k, (robot, arch)) in all_pairs().into_iter().enumerate() {
        let l = head(layout(arch, robot, DdpgConfig::default().actor_width).unwrap());
        let case = ActorCase::of(l, layer_norm, eps, 8, 100 + k as u64);
        let g = case.grad();
        let check = case.check_with(&g, 7 + k as u64);
        eprintln!(
            "{robot} {arch} ln={layer_norm}: {} entries ({} nonzero), max |err| {:.2e} (scale {:.2e}), direction rel err {:.2e}; closest: {}",
            check.checked,
            check.nonzero,
            check.max_abs_err,
            check.scale,
            check.dir_rel_err,
            check.worst_name
        );
        if !check.passed() {
            failures.push(format!("{robot} {arch}: {check:?}"));
        }
    }
    assert!(
        failures.is_empty(),
        "gradient check failures:\n{}",
        failures.join("\n")
    );
}

#[test]
fn actor_gradients_match_finite_differences_every_arch_and_robot() {
    // LN with the original's ε = 1e-12 (includes the 2-unit bottleneck).
    run_actor_checks(true, 1e-12);
}

#[test]
fn gaussian_head_gradients_match_finite_differences_every_arch_and_robot() {
    // The SAC/PPO head: linear mean and log-std outputs, written by the limb's controller.
    run_actor_checks_of(true, 1e-12, |l| l.gaussian());
}

#[test]
fn a_gaussian_head_doubles_only_the_output_layers_and_shares_as_the_actor_does() {
    for (robot, arch) in all_pairs() {
        let l = layout(arch, robot, DdpgConfig::default().actor_width).unwrap();
        let g = l.gaussian();
        assert!(g.validate().is_ok(), "{robot} {arch}");
        let (a, b) = (
            ActorOf::<f64>::new(l.clone(), true, 1e-12),
            ActorOf::<f64>::new(g, true, 1e-12),
        );
        let names = |x: &ActorOf<f64>| -> Vec<String> {
            x.params_info().iter().map(|p| p.name.clone()).collect()
        };
        assert_eq!(names(&a), names(&b), "{robot} {arch}: the same variables");
        for (p, q) in a.params_info().iter().zip(b.params_info()) {
            let output = p.name.contains("/output/");
            assert_eq!(
                q.len,
                if output { p.len * 2 } else { p.len },
                "{robot} {arch} {}",
                p.name
            );
        }
        // Each joint's mean and log-std come from the same limb: coverage is the actor's, twice.
        let c = a.layout().coverage();
        assert_eq!(
            b.layout().coverage(),
            [c.clone(), c].concat(),
            "{robot} {arch}"
        );
    }
}

#[test]
fn actor_gradients_match_finite_differences_without_layer_norm() {
    run_actor_checks(false, 1e-12);
}

#[test]
fn actor_gradients_with_a_large_ln_eps() {
    // ε = 0.5 makes the ε terms of the LN backward pass matter.
    for arch in [
        Arch::COMMANDER2_CONTROLLER2,
        Arch::COMMANDER2_BOTTLENECK2_CONTROLLER2,
        Arch::BASELINE,
    ] {
        let case = ActorCase::new(arch, Robot::ANT, true, 0.5, 4, 11);
        let check = case.check_with(&case.grad(), 12);
        assert!(check.passed(), "{arch}: {check:?}");
    }
}

#[test]
fn bottleneck2_branch_is_binary_and_its_gradient_still_checks() {
    // With ε = 1e-12 the 2-unit branch LN passes almost no gradient to its kernel (only ~ε/var^1.5,
    // which is visible only for samples whose two pre-activations nearly coincide), but γ/β
    // and everything downstream get full gradients; the check covers both.
    let case = ActorCase::new(
        Arch::COMMANDER2_BOTTLENECK2_CONTROLLER2,
        Robot::ANT,
        true,
        1e-12,
        5,
        21,
    );
    let g = case.grad();
    let check = case.check_with(&g, 22);
    assert!(check.passed(), "{check:?}");
    let info = |name: &str| {
        case.actor
            .params_info()
            .iter()
            .find(|i| i.name == name)
            .unwrap()
            .clone()
    };
    let kernel = info("leg/branch_0/kernel");
    let gamma = info("leg/branch_0/ln/gamma");
    let kmax = g[kernel.range()].iter().fold(0.0f64, |m, x| m.max(x.abs()));
    let gmax = g[gamma.range()].iter().fold(0.0f64, |m, x| m.max(x.abs()));
    assert!(
        kmax < 1e-3 * gmax,
        "branch kernel grad {kmax} vs gamma grad {gmax}"
    );
}

#[test]
fn the_tolerance_catches_a_wrong_gradient() {
    let case = ActorCase::new(Arch::COMMANDER2_CONTROLLER2, Robot::ANT, true, 1e-12, 3, 31);
    let g = case.grad();
    assert!(case.check_with(&g, 32).passed());
    // (a) one entry off by 1e-4 of the gradient scale: pick the largest |g| entry of a
    // mid-network variable, which the check always samples.
    let scale = g.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    let hidden = case
        .actor
        .params_info()
        .iter()
        .find(|i| i.name == "leg/hidden_0/kernel")
        .unwrap()
        .clone();
    let k = hidden
        .range()
        .max_by(|&a, &b| g[a].abs().total_cmp(&g[b].abs()))
        .unwrap();
    let mut bad = g.clone();
    bad[k] += 1e-4 * scale;
    assert!(
        !case.check_with(&bad, 32).passed(),
        "a 1e-4 error in one entry went unnoticed"
    );
    // (b) the shared controller's gradient summed over 3 of the 4 legs only (approximately).
    let mut bad = g.clone();
    for i in hidden.range() {
        bad[i] *= 0.75;
    }
    assert!(
        !case.check_with(&bad, 32).passed(),
        "a dropped limb went unnoticed"
    );
    // (c) an LN gain gradient with the wrong sign.
    let mut bad = g;
    let gamma = case
        .actor
        .params_info()
        .iter()
        .find(|i| i.name == "commander/dense_0/ln/gamma")
        .unwrap();
    for i in gamma.range() {
        bad[i] = -bad[i];
    }
    assert!(
        !case.check_with(&bad, 32).passed(),
        "a flipped LN gradient went unnoticed"
    );
}

struct CriticCase {
    critic: CriticOf<f64>,
    theta: Vec<f64>,
    obs: Vec<f64>,
    act: Vec<f64>,
    c: Vec<f64>,
    batch: usize,
}

impl CriticCase {
    fn new(robot: Robot, layer_norm: bool, batch: usize, seed: u64) -> Self {
        let critic = CriticOf::<f64>::new(robot.obs_dim(), robot.act_dim(), 64, layer_norm, 1e-12);
        let mut r = rng(seed);
        let theta = busy_params(critic.params_info(), &mut r);
        let obs = uniform(batch * robot.obs_dim(), 2.0, &mut r);
        let act = uniform(batch * robot.act_dim(), 1.0, &mut r);
        let c = uniform(batch, 1.0, &mut r);
        CriticCase {
            critic,
            theta,
            obs,
            act,
            c,
            batch,
        }
    }
    fn loss(&self, theta: &[f64], act: &[f64], ws: &mut CriticWorkspaceOf<f64>) -> f64 {
        let q = self.critic.forward(theta, &self.obs, act, self.batch, ws);
        q.iter().zip(&self.c).map(|(q, c)| q * c).sum()
    }
}

#[test]
fn critic_with_new_actions_reuses_layer_one_exactly() {
    // The actor-loss pass: forward (s, a), backward, then Q(s, a') from the same workspace
    // equals a fresh forward on (s, a'), bit for bit, with and without layer norm.
    for layer_norm in [true, false] {
        let case = CriticCase::new(Robot::ANT, layer_norm, 5, 9);
        let cr = &case.critic;
        let other: Vec<f64> = case.act.iter().map(|a| 0.5 - a * 0.7).collect();
        let mut ws = cr.workspace(case.batch);
        cr.forward(&case.theta, &case.obs, &case.act, case.batch, &mut ws);
        let mut g = vec![0.0; cr.num_params()];
        cr.backward(&case.theta, &case.obs, &mut ws, &case.c, &mut g, None);
        let reused = cr
            .forward_new_actions(&case.theta, &other, &mut ws)
            .to_vec();
        let mut fresh_ws = cr.workspace(case.batch);
        let fresh = cr.forward(&case.theta, &case.obs, &other, case.batch, &mut fresh_ws);
        assert_eq!(reused, fresh, "layer_norm={layer_norm}");
        assert_ne!(
            reused,
            cr.forward(&case.theta, &case.obs, &case.act, case.batch, &mut fresh_ws)
        );
    }
}

#[test]
fn critic_gradients_match_finite_differences() {
    for (k, robot) in Robot::ALL.into_iter().enumerate() {
        for layer_norm in [true, false] {
            let case = CriticCase::new(robot, layer_norm, 4, 40 + k as u64);
            let cr = &case.critic;
            let mut ws = cr.workspace(case.batch);
            cr.forward(&case.theta, &case.obs, &case.act, case.batch, &mut ws);
            let mut g = vec![f64::NAN; cr.num_params()];
            let mut da = vec![f64::NAN; case.batch * cr.act_dim()];
            cr.backward(
                &case.theta,
                &case.obs,
                &mut ws,
                &case.c,
                &mut g,
                Some(&mut da),
            );
            assert!(g.iter().chain(&da).all(|x| x.is_finite()));
            // backward_actions gives the same action gradient
            let mut da2 = vec![f64::NAN; da.len()];
            cr.forward(&case.theta, &case.obs, &case.act, case.batch, &mut ws);
            cr.backward_actions(&case.theta, &mut ws, &case.c, &mut da2);
            for (a, b) in da.iter().zip(&da2) {
                assert!((a - b).abs() <= 1e-14 * a.abs().max(1.0), "{a} vs {b}");
            }
            // parameters
            let mut ws2 = cr.workspace(case.batch);
            let check = fd_compare(
                cr.params_info(),
                &case.theta,
                &g,
                |t| case.loss(t, &case.act, &mut ws2),
                &mut rng(5),
            );
            eprintln!(
                "critic {robot} ln={layer_norm}: max |err| {:.2e} (scale {:.2e})",
                check.max_abs_err, check.scale
            );
            assert!(check.passed(), "critic {robot} ln={layer_norm}: {check:?}");
            // actions: every entry
            let mut a = case.act.clone();
            let mut worst = 0.0f64;
            let scale = da.iter().fold(0.0f64, |m, x| m.max(x.abs()));
            for i in 0..a.len() {
                a[i] = case.act[i] + H;
                let up = case.loss(&case.theta, &a, &mut ws2);
                a[i] = case.act[i] - H;
                let down = case.loss(&case.theta, &a, &mut ws2);
                a[i] = case.act[i];
                let fd = (up - down) / (2.0 * H);
                worst = worst.max((da[i] - fd).abs() - (RTOL * fd.abs() + ATOL * scale));
            }
            assert!(
                worst <= 0.0,
                "critic {robot} action gradient off by {worst}"
            );
        }
    }
}

/// The same network with every limb given its own copy of its controller: a reference that
/// shares nothing and never stacks groups.
fn unshared(l: &ActorLayout) -> ActorLayout {
    let ActorHead::Controllers(cs) = &l.head else {
        panic!("no controllers")
    };
    let mut out = Vec::new();
    for c in cs {
        for (g, grp) in c.groups.iter().enumerate() {
            out.push(ControllerLayout {
                name: format!("{}#{g}", c.name),
                groups: vec![grp.clone()],
                ..c.clone()
            });
        }
    }
    ActorLayout {
        head: ActorHead::Controllers(out),
        ..l.clone()
    }
}

/// Name of the unshared copy's variable that a shared variable feeds, per group.
fn unshared_names(shared: &str, groups: usize) -> Vec<String> {
    let (ctrl, rest) = shared.split_once('/').unwrap();
    if ctrl == "commander" {
        return vec![shared.to_string()];
    }
    if let Some(tail) = rest.strip_prefix("branch_") {
        let (g, var) = tail.split_once('/').unwrap();
        return vec![format!("{ctrl}#{g}/branch_0/{var}")];
    }
    (0..groups).map(|g| format!("{ctrl}#{g}/{rest}")).collect()
}

#[test]
fn shared_controller_gradient_is_the_sum_of_per_limb_gradients() {
    for (robot, arch) in [
        (Robot::ANT, Arch::COMMANDER2_CONTROLLER2),
        (Robot::WALKER2D, Arch::COMMANDER1_CONTROLLER2),
        (Robot::HUMANOID, Arch::COMMANDER2_CONTROLLER1),
        (Robot::HUMANOID, Arch::MIRRORED_DEEP),
    ] {
        let case = ActorCase::new(arch, robot, true, 1e-12, 4, 55);
        let ref_actor = ActorOf::<f64>::new(unshared(case.actor.layout()), true, 1e-12);
        let ActorHead::Controllers(cs) = &case.actor.layout().head else {
            unreachable!()
        };
        let groups_of = |name: &str| {
            cs.iter()
                .find(|c| name.starts_with(&format!("{}/", c.name)))
                .map_or(1, |c| c.groups.len())
        };
        let find =
            |infos: &[ParamInfo], n: &str| infos.iter().find(|i| i.name == n).unwrap().clone();
        // copy parameters into the unshared reference
        let mut ref_theta = vec![f64::NAN; ref_actor.num_params()];
        for info in case.actor.params_info() {
            for rn in unshared_names(&info.name, groups_of(&info.name)) {
                let ri = find(ref_actor.params_info(), &rn);
                ref_theta[ri.range()].copy_from_slice(&case.theta[info.range()]);
            }
        }
        assert!(ref_theta.iter().all(|x| x.is_finite()));
        // same actions
        let mut ws = case.actor.workspace(case.batch);
        let a1 = case
            .actor
            .forward(&case.theta, &case.obs, case.batch, &mut ws)
            .to_vec();
        let mut rws = ref_actor.workspace(case.batch);
        let a2 = ref_actor
            .forward(&ref_theta, &case.obs, case.batch, &mut rws)
            .to_vec();
        for (x, y) in a1.iter().zip(&a2) {
            assert!((x - y).abs() < 1e-12, "{robot} {arch}: {x} vs {y}");
        }
        // shared gradient = Σ over the copies
        let g = case.grad();
        let mut rg = vec![0.0; ref_actor.num_params()];
        ref_actor.backward(&ref_theta, &case.obs, &mut rws, &case.c, &mut rg);
        let mut n_shared = 0;
        for info in case.actor.params_info() {
            let names = unshared_names(&info.name, groups_of(&info.name));
            if names.len() > 1 {
                n_shared += 1;
            }
            for (k, i) in info.range().enumerate() {
                let sum: f64 = names
                    .iter()
                    .map(|rn| rg[find(ref_actor.params_info(), rn).offset + k])
                    .sum();
                assert!(
                    (g[i] - sum).abs() <= 1e-12 * (1.0 + sum.abs()),
                    "{robot} {arch} {}: {} vs {sum}",
                    info.name,
                    g[i]
                );
            }
        }
        assert!(n_shared > 0);
    }
}

#[test]
fn f32_networks_agree_with_f64() {
    for (robot, arch) in [
        (Robot::ANT, Arch::BASELINE),
        (Robot::HUMANOID, Arch::MIRRORED_SHALLOW),
        (Robot::ANT, Arch::COMMANDER2_BOTTLENECK4_CONTROLLER2),
    ] {
        let case = ActorCase::new(arch, robot, true, 1e-12, 6, 66);
        let g64 = case.grad();
        let a32 = Actor::new(case.actor.layout().clone(), true, 1e-12);
        let theta: Vec<f32> = case.theta.iter().map(|&x| x as f32).collect();
        let obs: Vec<f32> = case.obs.iter().map(|&x| x as f32).collect();
        let c: Vec<f32> = case.c.iter().map(|&x| x as f32).collect();
        let mut ws = a32.workspace(6);
        let act32 = a32.forward(&theta, &obs, 6, &mut ws).to_vec();
        let mut ws64 = case.actor.workspace(6);
        let act64 = case.actor.forward(&case.theta, &case.obs, 6, &mut ws64);
        for (x, y) in act32.iter().zip(act64) {
            assert!((*x as f64 - y).abs() < 1e-4);
        }
        let mut g32 = vec![0.0f32; a32.num_params()];
        a32.backward(&theta, &obs, &mut ws, &c, &mut g32);
        let scale = g64.iter().fold(0.0f64, |m, x| m.max(x.abs()));
        for (x, y) in g32.iter().zip(&g64) {
            assert!(
                (*x as f64 - y).abs() < 1e-4 * scale,
                "{robot} {arch}: {x} vs {y}"
            );
        }
    }
}

#[test]
fn workspaces_grow_and_shrink_without_changing_results() {
    let case = ActorCase::new(
        Arch::COMMANDER2_CONTROLLER2,
        Robot::HUMANOID,
        true,
        1e-12,
        5,
        77,
    );
    let mut big = case.actor.workspace(5);
    let want = case
        .actor
        .forward(&case.theta, &case.obs, 5, &mut big)
        .to_vec();
    let mut small = case.actor.workspace(1);
    let got = case
        .actor
        .forward(&case.theta, &case.obs, 5, &mut small)
        .to_vec();
    assert_eq!(small.capacity(), 5);
    assert_eq!(got, want);
    // a smaller batch in a bigger workspace: rows are independent
    let d = case.actor.obs_dim();
    let a = case.actor.act_dim();
    let first2 = case
        .actor
        .forward(&case.theta, &case.obs[..2 * d], 2, &mut big)
        .to_vec();
    assert_eq!(first2, want[..2 * a]);
    // and gradients of a sub-batch match a fresh workspace
    let mut g1 = vec![0.0; case.actor.num_params()];
    case.actor.backward(
        &case.theta,
        &case.obs[..2 * d],
        &mut big,
        &case.c[..2 * a],
        &mut g1,
    );
    let mut fresh = case.actor.workspace(2);
    case.actor
        .forward(&case.theta, &case.obs[..2 * d], 2, &mut fresh);
    let mut g2 = vec![0.0; case.actor.num_params()];
    case.actor.backward(
        &case.theta,
        &case.obs[..2 * d],
        &mut fresh,
        &case.c[..2 * a],
        &mut g2,
    );
    assert_eq!(g1, g2);
}

#[test]
fn init_params_of_real_networks() {
    let l = layout(
        Arch::COMMANDER2_CONTROLLER2,
        Robot::ANT,
        DdpgConfig::default().actor_width,
    )
    .unwrap();
    let actor = Actor::new(l, true, 1e-12);
    let p = actor.init_params(&mut rng(3));
    for info in actor.params_info() {
        let v = &p[info.range()];
        match (info.kind, info.output_layer) {
            (ParamKind::Kernel, true) => assert!(v.iter().all(|x| x.abs() <= 3e-3)),
            (ParamKind::Kernel, false) => {
                let lim = (6.0 / (info.shape[0] + info.shape[1]) as f32).sqrt();
                let max = v.iter().fold(0.0f32, |m, x| m.max(x.abs()));
                assert!(
                    max <= lim && max > 0.9 * lim,
                    "{}: {max} vs {lim}",
                    info.name
                );
            }
            (ParamKind::LnGain, _) => assert!(v.iter().all(|&x| x == 1.0)),
            _ => assert!(v.iter().all(|&x| x == 0.0)),
        }
    }
    // at init the actor's outputs are small (final layer U(±3e-3))
    let mut ws = actor.workspace(2);
    let obs = vec![0.5f32; 2 * 111];
    assert!(
        actor
            .forward(&p, &obs, 2, &mut ws)
            .iter()
            .all(|a| a.abs() < 0.1)
    );
}

/// The backward passes read the forward pass's observations again instead of a copy, so
/// handing them other observations must fail loudly rather than give wrong gradients.
#[test]
#[should_panic(expected = "observations of the forward pass")]
fn actor_backward_refuses_other_observations() {
    let case = ActorCase::new(Arch::BASELINE, Robot::HALF_CHEETAH, true, 1e-12, 3, 1);
    let mut ws = case.actor.workspace(case.batch);
    case.actor
        .forward(&case.theta, &case.obs, case.batch, &mut ws);
    let copy = case.obs.clone();
    let mut g = vec![0.0; case.actor.num_params()];
    case.actor
        .backward(&case.theta, &copy, &mut ws, &case.c, &mut g);
}

/// As [`actor_backward_refuses_other_observations`], for the critic.
#[test]
#[should_panic(expected = "observations of the forward pass")]
fn critic_backward_refuses_other_observations() {
    let case = CriticCase::new(Robot::HALF_CHEETAH, true, 3, 2);
    let mut ws = case.critic.workspace(case.batch);
    case.critic
        .forward(&case.theta, &case.obs, &case.act, case.batch, &mut ws);
    let copy = case.obs.clone();
    let mut g = vec![0.0; case.critic.num_params()];
    case.critic
        .backward(&case.theta, &copy, &mut ws, &case.c, &mut g, None);
}

#[test]
fn value_net_gradients_match_finite_differences() {
    // SAC's Q(s, a) over [obs | action] (two hidden layers) and PPO's V(s) (one and two), with
    // and without layer norm; parameters and every input entry.
    for (k, (in_dim, widths)) in [
        (23usize, vec![16usize, 12]),
        (17, vec![9]),
        (8, vec![7, 6, 5]),
    ]
    .into_iter()
    .enumerate()
    {
        for layer_norm in [false, true] {
            let net = ValueNetOf::<f64>::new("qf0", in_dim, &widths, layer_norm, 1e-12);
            let mut r = rng(70 + k as u64);
            let theta = busy_params(net.params_info(), &mut r);
            let batch = 5;
            let x = uniform(batch * in_dim, 2.0, &mut r);
            let c = uniform(batch, 1.0, &mut r);
            let loss = |t: &[f64], x: &[f64], ws: &mut ValueWorkspaceOf<f64>| -> f64 {
                let v = net.forward(t, x, batch, ws);
                v.iter().zip(&c).map(|(v, c)| v * c).sum()
            };
            let mut ws = net.workspace(batch);
            net.forward(&theta, &x, batch, &mut ws);
            let mut g = vec![f64::NAN; net.num_params()];
            let dx = net
                .backward(&theta, &mut ws, &c, Some(&mut g), Some(0))
                .expect("input gradient")
                .to_vec();
            // Only the input's gradient, the kernels' skipped: the same numbers.
            net.forward(&theta, &x, batch, &mut ws);
            let only = net
                .backward(&theta, &mut ws, &c, None, Some(0))
                .expect("input");
            assert_eq!(only, &dx[..]);
            // Only its last columns (SAC's action columns): the same bits as the full one's.
            let from = in_dim / 2 + 1;
            let mut g2 = g.clone();
            for grads in [None, Some(&mut g2[..])] {
                net.forward(&theta, &x, batch, &mut ws);
                let tail = net
                    .backward(&theta, &mut ws, &c, grads, Some(from))
                    .expect("input columns")
                    .to_vec();
                let full_tail: Vec<f64> = dx
                    .chunks_exact(in_dim)
                    .flat_map(|row| row[from..].iter().copied())
                    .collect();
                let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
                assert_eq!(
                    bits(&tail),
                    bits(&full_tail),
                    "columns {from}.. of {in_dim}"
                );
            }
            assert!(g.iter().chain(&dx).all(|v| v.is_finite()));
            let mut ws2 = net.workspace(batch);
            let check = fd_compare(
                net.params_info(),
                &theta,
                &g,
                |t| loss(t, &x, &mut ws2),
                &mut rng(6),
            );
            assert!(
                check.passed(),
                "value net {in_dim} {widths:?} ln={layer_norm}: {check:?}"
            );
            let scale = dx.iter().fold(0.0f64, |m, v| m.max(v.abs()));
            let mut xs = x.clone();
            for i in 0..xs.len() {
                xs[i] = x[i] + H;
                let up = loss(&theta, &xs, &mut ws2);
                xs[i] = x[i] - H;
                let down = loss(&theta, &xs, &mut ws2);
                xs[i] = x[i];
                let fd = (up - down) / (2.0 * H);
                assert!(
                    (dx[i] - fd).abs() <= RTOL * fd.abs() + ATOL * scale,
                    "input {i}: analytic {} vs fd {fd}",
                    dx[i]
                );
            }
        }
    }
}
