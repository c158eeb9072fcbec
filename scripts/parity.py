#!/usr/bin/env python3
"""Reference rollouts for the env parity test (tests/parity.rs), from gymnasium's v4 envs.

Run with .deps/venv/bin/python (mujoco==3.17.0, gymnasium==1.4.0):

    parity.py --out DIR [--robots Ant,Humanoid] [--cases N]

For each robot and case it builds the v4 env on *our* model file (Ant: `xml_file=`;
HalfCheetah-v4, Walker2d-v4 and Humanoid-v4 hard-code their file name, so the loader's path
resolution is redirected to ours for the duration of `gymnasium.make`; Humanoid uses
gymnasium's own humanoid.xml, which our side then loads with `--model`, since the 2018 file's
left hip differs), resets with the case seed, sets that state again with `set_state` (the
initial state our side receives through `--qpos-qvel`), applies a seeded action sequence and
records every step until termination or the 1000-step limit. Per case DIR/<case>/ holds

    init.json       {"qpos": [...], "qvel": [...]}
    actions.csv     the executed actions, headerless, full precision (repr)
    expected.jsonl  line 0 {"obs"}, then per step: v4's obs, reward, terminated, truncated,
                    info terms, and the v2 (gym 0.10.5) terms, reward and termination
                    recomputed here from the raw MuJoCo data (qpos, xpos, xipos, cfrc_ext, ctrl)

and a manifest (JSON list of cases) goes to stdout.
"""
import argparse
import json
import os
import sys
import warnings
from pathlib import Path

import numpy as np

warnings.filterwarnings("ignore")
try:
    import imageio  # noqa: F401
except ImportError:
    # gymnasium's MuJoCo renderer imports imageio (a gymnasium[mujoco] extra the venv lacks) at
    # module level, only to write videos; nothing here renders, so a placeholder will do.
    import types

    sys.modules["imageio"] = types.ModuleType("imageio")
import gymnasium  # noqa: E402
from gymnasium.envs.mujoco import mujoco_env  # noqa: E402

gymnasium.logger.min_level = gymnasium.logger.ERROR

ROOT = Path(__file__).resolve().parent.parent
DEPS = Path(os.environ.get("WSRL_DEPS", ROOT / ".deps"))
ASSETS = Path(os.environ.get("WSRL_ASSETS", DEPS / "assets"))

# robot -> (v2 id, v4 id, our model file under ASSETS, extra make() kwargs)
ROBOTS = {
    "Walker2d": ("Walker2d-v2", "Walker2d-v4", "walker2d.xml", {}),
    "HalfCheetah": ("HalfCheetah-v2", "HalfCheetah-v4", "half_cheetah.xml", {}),
    "Ant": ("Ant-v2", "Ant-v4", "ant.xml", {"use_contact_forces": True}),
    "Humanoid": ("Humanoid-v2", "Humanoid-v4", "gymnasium/humanoid.xml", {}),
}
# Action scale per case index: full-range random actions, then gentler ones that keep the
# falling robots up longer.
SCALES = [1.0, 1.0, 0.3, 0.05]


def make(robot):
    _, v4, xml, kwargs = ROBOTS[robot]
    path = str(ASSETS / xml)
    kwargs = dict(kwargs)
    if robot == "Ant":
        kwargs["xml_file"] = path
    original = mujoco_env.expand_model_path
    mujoco_env.expand_model_path = lambda _name: path
    try:
        env = gymnasium.make(v4, **kwargs)
    finally:
        mujoco_env.expand_model_path = original
    assert env.unwrapped.fullpath == path, (env.unwrapped.fullpath, path)
    return env, path


def mass_center(model, data):
    """gym 0.10.5 humanoid.py's mass_center."""
    mass = np.expand_dims(model.body_mass, 1)
    return (np.sum(mass * data.xipos, 0) / np.sum(mass))[0]


def v2_x(robot, env):
    """The x position gym v2's forward reward differentiates."""
    u = env.unwrapped
    if robot == "Ant":
        return float(u.data.body("torso").xpos[0])
    if robot == "Humanoid":
        return float(mass_center(u.model, u.data))
    return float(u.data.qpos[0])


def v2_step(robot, env, a, x_before, x_after):
    """gym 0.10.5's reward terms, reward and done, from the raw data after the step."""
    u = env.unwrapped
    m, d = u.model, u.data
    dt = m.opt.timestep * u.frame_skip
    qpos = d.qpos
    if robot == "HalfCheetah":
        t = {"forward": (x_after - x_before) / dt, "ctrl": -0.1 * np.square(a).sum()}
        return t, t["ctrl"] + t["forward"], False
    if robot == "Walker2d":
        t = {"forward": (x_after - x_before) / dt, "survive": 1.0, "ctrl": -1e-3 * np.square(a).sum()}
        height, ang = qpos[1:3]
        done = not (height > 0.8 and height < 2.0 and ang > -1.0 and ang < 1.0)
        return t, t["forward"] + t["survive"] + t["ctrl"], done
    if robot == "Ant":
        forward = (x_after - x_before) / dt
        ctrl = 0.5 * np.square(a).sum()
        contact = 0.5 * 1e-3 * np.sum(np.square(np.clip(d.cfrc_ext, -1, 1)))
        t = {"forward": forward, "ctrl": -ctrl, "contact": -contact, "survive": 1.0}
        state = np.concatenate([qpos.flat, d.qvel.flat])
        done = not (np.isfinite(state).all() and state[2] >= 0.2 and state[2] <= 1.0)
        return t, forward - ctrl - contact + 1.0, done
    lin_vel = 0.25 * (x_after - x_before) / m.opt.timestep
    quad_ctrl = 0.1 * np.square(d.ctrl).sum()
    impact = min(0.5e-6 * np.square(d.cfrc_ext).sum(), 10)
    t = {"forward": lin_vel, "ctrl": -quad_ctrl, "impact": -impact, "survive": 5.0}
    return t, lin_vel - quad_ctrl - impact + 5.0, bool(qpos[2] < 1.0 or qpos[2] > 2.0)


def floats(x):
    return [float(v) for v in np.asarray(x).ravel()]


def run_case(robot, index, out_dir):
    env, model = make(robot)
    u = env.unwrapped
    seed = 1000 + index
    env.reset(seed=seed)
    qpos, qvel = u.data.qpos.copy(), u.data.qvel.copy()
    u.set_state(qpos, qvel)
    obs0 = u._get_obs()
    lo, hi = u.model.actuator_ctrlrange.T
    rng = np.random.default_rng(seed)
    actions = rng.uniform(lo, hi, size=(1000, u.model.nu)) * SCALES[index % len(SCALES)]
    case = f"{robot}-{index}"
    d = out_dir / case
    d.mkdir(parents=True, exist_ok=True)
    (d / "init.json").write_text(json.dumps({"qpos": floats(qpos), "qvel": floats(qvel)}))
    lines = [json.dumps({"obs": floats(obs0)})]
    rows = []
    for k in range(1000):
        a = actions[k]
        x_before = v2_x(robot, env)
        obs, reward, terminated, truncated, info = env.step(a)
        x_after = v2_x(robot, env)
        terms, v2_reward, v2_done = v2_step(robot, env, a, x_before, x_after)
        v4_terms = {k: float(v) for k, v in info.items() if k.startswith("reward_")}
        lines.append(json.dumps({
            "obs": floats(obs), "reward_v4": float(reward), "terminated_v4": bool(terminated),
            "truncated_v4": bool(truncated), "v4_terms": v4_terms,
            "v2_terms": {k: float(v) for k, v in terms.items()}, "v2_reward": float(v2_reward),
            "v2_terminated": bool(v2_done),
        }))
        rows.append(",".join(repr(float(x)) for x in a))
        if terminated or truncated:
            break
    (d / "actions.csv").write_text("\n".join(rows) + "\n")
    (d / "expected.jsonl").write_text("\n".join(lines) + "\n")
    env.close()
    return {"robot": ROBOTS[robot][0], "v4": ROBOTS[robot][1], "case": case, "dir": str(d),
            "model": model, "steps": len(rows)}


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--out", required=True, type=Path)
    p.add_argument("--robots", default=",".join(ROBOTS))
    p.add_argument("--cases", type=int, default=len(SCALES))
    args = p.parse_args()
    manifest = []
    for robot in args.robots.split(","):
        if robot not in ROBOTS:
            sys.exit(f"parity.py: unknown robot {robot!r} (known: {', '.join(ROBOTS)})")
        for i in range(args.cases):
            manifest.append(run_case(robot, i, args.out))
    json.dump(manifest, sys.stdout)
    print()


if __name__ == "__main__":
    main()
