#!/usr/bin/env python3
"""Fetch MuJoCo and the robots' MJCF models from PyPI into .deps/ (idempotent).

What lands where:
  .deps/mujoco/lib/libmujoco.so.3.17.0 (+ libmujoco.so symlink)   from the mujoco==3.17.0 wheel
  .deps/mujoco/include/                                            from the same wheel
  .deps/assets/{ant,half_cheetah,humanoid}.xml                     gym==0.10.5 sdist (2018 models)
  .deps/assets/walker2d.xml                                        gymnasium==1.4.0 wheel
  .deps/assets/gymnasium/humanoid.xml                              gymnasium==1.4.0 (parity test)
  .deps/gym-0.10.5-src/*.py                                        v2 env sources, for reference
  .deps/SOURCES.json                                               which package gave which file
With --venv it also builds .deps/venv (mujoco + gymnasium + scipy) for the parity tests, and
with --sb3 .deps/sb3-venv (Stable-Baselines3, PyTorch, gymnasium's v4 robots) for the
reference runs of issue 20 (`just sb3-compare`; several GB, so never in the default suite).
A second run finds the stamp and returns at once.
"""
import hashlib
import json
import os
import shutil
import subprocess
import sys
import tarfile
import tempfile
import zipfile
from pathlib import Path

MUJOCO = "3.17.0"
GYM = "0.10.5"
GYMNASIUM = "1.4.0"
ROOT = Path(__file__).resolve().parent.parent
DEPS = Path(os.environ.get("WSRL_DEPS", ROOT / ".deps"))
STAMP = DEPS / f".stamp-mujoco{MUJOCO}-gym{GYM}-gymnasium{GYMNASIUM}-v1"
VENV_STAMP = DEPS / f".stamp-venv-mujoco{MUJOCO}-gymnasium{GYMNASIUM}-v5"
# imageio: gymnasium's MuJoCo module imports it at load time (the gymnasium[mujoco] extra).
# pandas < 3: rliable's dependency `arch` 7.2 breaks on pandas 3 at import.
VENV_PACKAGES = [f"mujoco=={MUJOCO}", f"gymnasium=={GYMNASIUM}", "numpy==2.4.6", "scipy==1.17.1",
                 "rliable==1.2.0", "imageio==2.38.2", "pandas==2.3.3",
                 # Reads records.parquet for the analysis scripts (scripts/sigma_vs_return.py).
                 "pyarrow==26.0.1"]

SB3_STAMP = DEPS / ".stamp-sb3-venv-v1"
# The reference implementation and what its scripts read (scripts/sb3_reference.py,
# scripts/sb3_compare.py). PyPI's torch wheel; the runs use one CPU thread.
SB3_PACKAGES = ["stable-baselines3==2.9.2", "torch==2.16.0", f"gymnasium=={GYMNASIUM}",
                f"mujoco=={MUJOCO}", "imageio==2.38.2", "packaging==26.4", "pandas==3.1.2",
                "pyarrow==26.0.1", "scipy==1.17.1", "matplotlib==3.10.9"]


def pip_download(spec, dest, sdist=False):
    cmd = [sys.executable, "-m", "pip", "download", "--no-deps", "--quiet", "-d", str(dest), spec]
    if sdist:
        cmd[4:4] = ["--no-binary", ":all:"]
    subprocess.run(cmd, check=True)
    files = sorted(Path(dest).iterdir())
    if not files:
        sys.exit(f"setup: pip download {spec} produced nothing")
    return files[-1]


def sha256(path):
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def write_atomic(path, data: bytes):
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(path.suffix + ".tmp")
    tmp.write_bytes(data)
    os.replace(tmp, path)


def fetch():
    sources = {}
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        (tmp / "mj").mkdir()
        wheel = pip_download(f"mujoco=={MUJOCO}", tmp / "mj")
        lib = DEPS / "mujoco" / "lib"
        inc = DEPS / "mujoco" / "include"
        if inc.exists():
            shutil.rmtree(inc)
        with zipfile.ZipFile(wheel) as z:
            name = f"mujoco/libmujoco.so.{MUJOCO}"
            write_atomic(lib / f"libmujoco.so.{MUJOCO}", z.read(name))
            for member in z.namelist():
                if member.startswith("mujoco/include/") and not member.endswith("/"):
                    write_atomic(inc / member[len("mujoco/include/"):], z.read(member))
        link = lib / "libmujoco.so"
        if link.is_symlink() or link.exists():
            link.unlink()
        link.symlink_to(f"libmujoco.so.{MUJOCO}")
        sources["libmujoco"] = {"package": f"mujoco=={MUJOCO}", "file": wheel.name}

        (tmp / "gym").mkdir()
        sdist = pip_download(f"gym=={GYM}", tmp / "gym", sdist=True)
        assets = DEPS / "assets"
        with tarfile.open(sdist) as t:
            for robot in ["ant", "half_cheetah", "humanoid"]:
                member = f"gym-{GYM}/gym/envs/mujoco/assets/{robot}.xml"
                data = t.extractfile(member).read()
                write_atomic(assets / f"{robot}.xml", data)
                sources[f"{robot}.xml"] = {"package": f"gym=={GYM} (sdist)", "path": member,
                                           "sha256": hashlib.sha256(data).hexdigest()}
            for robot in ["ant", "half_cheetah", "humanoid", "walker2d", "mujoco_env"]:
                member = f"gym-{GYM}/gym/envs/mujoco/{robot}.py"
                write_atomic(DEPS / f"gym-{GYM}-src" / f"{robot}.py", t.extractfile(member).read())

        (tmp / "gymnasium").mkdir()
        whl = pip_download(f"gymnasium=={GYMNASIUM}", tmp / "gymnasium")
        with zipfile.ZipFile(whl) as z:
            for robot, dest in [("walker2d", assets / "walker2d.xml"),
                                ("humanoid", assets / "gymnasium" / "humanoid.xml")]:
                member = f"gymnasium/envs/mujoco/assets/{robot}.xml"
                data = z.read(member)
                write_atomic(dest, data)
                key = "walker2d.xml" if robot == "walker2d" else "gymnasium/humanoid.xml"
                sources[key] = {"package": f"gymnasium=={GYMNASIUM} (wheel)", "path": member,
                                "sha256": hashlib.sha256(data).hexdigest()}
    write_atomic(DEPS / "SOURCES.json", json.dumps(sources, indent=2).encode())
    STAMP.write_text("ok\n")


def venv():
    py = DEPS / "venv" / "bin" / "python"
    if not py.exists():
        subprocess.run([sys.executable, "-m", "venv", str(DEPS / "venv")], check=True)
    subprocess.run([str(py), "-m", "pip", "install", "--quiet", "--disable-pip-version-check",
                    *VENV_PACKAGES], check=True)
    VENV_STAMP.write_text(" ".join(VENV_PACKAGES) + "\n")


def sb3_venv():
    py = DEPS / "sb3-venv" / "bin" / "python"
    if not py.exists():
        subprocess.run([sys.executable, "-m", "venv", str(DEPS / "sb3-venv")], check=True)
    subprocess.run([str(py), "-m", "pip", "install", "--quiet", "--disable-pip-version-check",
                    *SB3_PACKAGES], check=True)
    SB3_STAMP.write_text(" ".join(SB3_PACKAGES) + "\n")


def main():
    DEPS.mkdir(parents=True, exist_ok=True)
    if not STAMP.exists():
        print(f"setup: fetching MuJoCo {MUJOCO} and the robot models into {DEPS}", file=sys.stderr)
        fetch()
    # The stamp names the packages installed: a changed list installs again.
    current = VENV_STAMP.exists() and VENV_STAMP.read_text().split() == VENV_PACKAGES
    if "--venv" in sys.argv and not current:
        print("setup: building the parity venv (mujoco, gymnasium, scipy, rliable)", file=sys.stderr)
        venv()
    sb3_current = SB3_STAMP.exists() and SB3_STAMP.read_text().split() == SB3_PACKAGES
    if "--sb3" in sys.argv and not sb3_current:
        print("setup: building the Stable-Baselines3 venv (torch, SB3; a few minutes)",
              file=sys.stderr)
        sb3_venv()


if __name__ == "__main__":
    main()
