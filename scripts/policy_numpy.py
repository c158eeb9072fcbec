#!/usr/bin/env python3
"""A wsrl policy file (policy.safetensors) read and run with numpy alone.

The file is plain safetensors: an 8-byte little-endian header length, a JSON header naming
each tensor's dtype, shape and byte range, then the tensors. wsrl puts everything else an
evaluation needs into the header's metadata under one key, "wsrl" (a JSON object): the
actor's layout, layer norm and its epsilon, the observation rule and its clip, the action
rule and scale, and the run it came from. `safetensors.numpy.load_file` reads the same
tensors; this script needs only numpy, so it runs anywhere.

Both format versions: wsrl-policy/1 (DDPG: normaliser mean/std in float32, clip(tanh) times
the bound) and wsrl-policy/2, whose "obs_norm" names the observation rule ("mean-std" as
version 1, "mean-var": PPO's VecNormalize statistics in float64, "none": SAC's raw
observations) and whose action rules add "tanh-mean" (SAC: tanh of the Gaussian's mean, times
the bound) and "clip-mean" (PPO: the Gaussian's mean clipped to the bounds).

    python scripts/policy_numpy.py RUN/policy.safetensors             # what the file holds
    python scripts/policy_numpy.py RUN/policy.safetensors --obs '[..]'  # the action, as JSON

`wsrl play RUN --json` prints the first observation of the run's last evaluation and our
action on it; tests/policies.rs checks that this script's action is the same.
"""

import argparse
import json
import struct
import sys

import numpy as np

FORMATS = ["wsrl-policy/1", "wsrl-policy/2"]
DTYPES = {"F32": "<f4", "F64": "<f8"}


def load(path):
    """(metadata, {name: float32 array}) of a wsrl policy file."""
    with open(path, "rb") as f:
        raw = f.read()
    (n,) = struct.unpack("<Q", raw[:8])
    header = json.loads(raw[8 : 8 + n])
    meta = json.loads(header.pop("__metadata__")["wsrl"])
    if meta.get("format") not in FORMATS:
        sys.exit(f"{path}: format {meta.get('format')!r}, this script reads {FORMATS}")
    meta.setdefault("obs_norm", "mean-std")  # version 1 has only DDPG's normaliser
    base = 8 + n
    tensors = {}
    for name, t in header.items():
        lo, hi = t["data_offsets"]
        if t["dtype"] not in DTYPES:
            sys.exit(f"{path}: tensor {name} is {t['dtype']}, expected one of {list(DTYPES)}")
        data = raw[base + lo : base + hi]
        tensors[name] = np.frombuffer(data, dtype=DTYPES[t["dtype"]]).reshape(t["shape"])
    return meta, tensors


def hidden(t, scope, x, meta):
    """Dense, then layer norm (population variance, eps inside the root), then ReLU."""
    z = x @ t[scope + "/kernel"] + t[scope + "/bias"]
    if meta["layer_norm"]:
        m = z.mean(-1, keepdims=True)
        v = ((z - m) ** 2).mean(-1, keepdims=True)
        eps = np.float32(meta["ln_eps"])
        z = (z - m) / np.sqrt(v + eps) * t[scope + "/ln/gamma"] + t[scope + "/ln/beta"]
    return np.maximum(z, np.float32(0))


def observe(meta, t, obs):
    """The actor's input for one raw observation (float64 list), as float32."""
    kind = meta["obs_norm"]
    if kind == "mean-var":
        # PPO's VecNormalize, in float64 with the training's running statistics.
        x = np.asarray(obs, dtype=np.float64)
        c = meta["obs_clip"]
        x = np.clip((x - t["obs_norm/mean"]) / np.sqrt(t["obs_norm/var"] + meta["obs_eps"]), -c, c)
        return x.astype(np.float32)
    x = np.asarray(obs, dtype=np.float32)
    if kind == "mean-std" and meta["normalize"]:
        c = np.float32(meta["obs_clip"])
        x = np.clip((x - t["obs_norm/mean"]) / t["obs_norm/std"], -c, c)
    elif kind not in ("mean-std", "none"):
        sys.exit(f"unknown obs_norm {kind!r}")
    return x


def forward(meta, t, x):
    """The actor's outputs: after tanh (DDPG), or linear (a Gaussian's mean: SAC, PPO)."""
    layout = meta["layout"]
    for i in range(len(layout["trunk"])):
        x = hidden(t, f"{layout['trunk_scope']}/dense_{i}", x, meta)
    head = layout["head"]
    if head == "Dense":
        scope = f"{layout['trunk_scope']}/output"
        pre = x @ t[scope + "/kernel"] + t[scope + "/bias"]
    else:
        # Controllers: one unshared branch per limb (group) over the commander's output, the
        # controller's shared layers and output on each, written to the limb's joints; a
        # joint driven by several controllers gets their mean.
        controllers = head["Controllers"]
        count = np.zeros(layout["act_dim"], dtype=np.float32)
        for c in controllers:
            for g in c["groups"]:
                count[g] += 1
        pre = np.zeros(layout["act_dim"], dtype=np.float32)
        for c in controllers:
            for k, g in enumerate(c["groups"]):
                h = hidden(t, f"{c['name']}/branch_{k}", x, meta)
                for i in range(len(c["hidden"])):
                    h = hidden(t, f"{c['name']}/hidden_{i}", h, meta)
                out = h @ t[c["name"] + "/output/kernel"] + t[c["name"] + "/output/bias"]
                pre[g] += (np.float32(1) / count[g]) * out
    return np.tanh(pre) if layout.get("output", "tanh") == "tanh" else pre


def act(meta, t, obs):
    """The env action for one observation: the forward pass and action rule as wsrl runs them."""
    out = forward(meta, t, observe(meta, t, obs))
    high = meta["action_high"]
    rule = meta["action_rule"]
    if rule == "clip-tanh":  # DDPG: out is already tanh'd
        return np.clip(out, -1, 1).astype(np.float64) * high
    if rule == "tanh-mean":  # SAC: tanh of the mean, in float32, then scaled
        return np.tanh(out).astype(np.float64) * high
    if rule == "clip-mean":  # PPO: the mean clipped to the bounds, in float64
        return np.clip(out.astype(np.float64), -high, high)
    sys.exit(f"unknown action rule {rule!r}")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("policy")
    ap.add_argument("--obs", help="an observation as a JSON list: print the action")
    args = ap.parse_args()
    meta, t = load(args.policy)
    if args.obs is None:
        n = sum(v.size for k, v in t.items() if not k.startswith("obs_norm/"))
        k = sum(1 for name in t if not name.startswith("obs_norm/"))
        print(f"{meta['env']} {meta['arch']} ({meta['algorithm']}), epoch {meta['epoch']}, "
              f"last eval return {meta['eval_return']:.3f}: {n} parameters in {k} tensors; "
              f"observations {meta['obs_norm']}, action rule {meta['action_rule']}")
        for k, v in t.items():
            print(f"  {k:32} {list(v.shape)}")
        return
    print(json.dumps({"action": act(meta, t, json.loads(args.obs)).tolist()}))


if __name__ == "__main__":
    main()
