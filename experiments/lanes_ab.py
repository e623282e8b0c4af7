"""Paired speed comparison of the ``DDHLS-v2`` batch plant step at a git revision against the working tree's.

    python experiments/lanes_ab.py REV [--rounds 2] [--target host|znver3|x86-64-v3|...]

Each round runs two fresh processes, one on the revision's ``ddhls_gym`` package (``git archive``) and one
on the working tree's, in that order; each builds ``bench``'s 1 024 ``DDHLS-v2`` sub-environments (the
start's torques held), then times ``step_range_compliant`` over all of them: seven repeats of 300 batch
steps, from the same copied state. It prints each process's median per batch step [µs] and a digest of the
state and outputs after 50 more steps, so the two builds' numbers can be checked to be the same bits.
``--target`` compiles for another CPU than the host's (``NUMBA_CPU_NAME``, an empty feature list), for
example ``znver3`` for AVX2 code on an AVX-512 machine. Each build compiles into its own new numba cache
(about a minute each in the first round); the later rounds reuse it.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tarfile
import tempfile
from io import BytesIO
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

_TIMING = r"""
import hashlib, json, time
import numpy as np, gymnasium as gym
import ddhls_gym
from ddhls_gym.task.observation import PREVIOUS_ACTION
from ddhls_gym.physics.compliant import step_range_compliant
venv = gym.make_vec("ddhls_gym/DDHLS-v2", num_envs=1024, vectorization_mode="vector_entry_point")
obs, _ = venv.reset(seed=0)
hold = obs[:, PREVIOUS_ACTION].copy()
for _ in range(5):
    venv.step(hold)
p = venv.unwrapped.core.plant
def run(steps):
    st, out = p.state.copy(), p.outputs.copy()
    args = (st, p.packed, p.packed_drivetrain, p.inputs, p.keys, out, 0, p.state.shape[0])
    step_range_compliant(*args)
    t0 = time.perf_counter()
    for _ in range(steps):
        step_range_compliant(*args)
    return (time.perf_counter() - t0) / steps * 1e6, st, out
times = [run(300)[0] for _ in range(7)]
_, st, out = run(50)
print(json.dumps({"us": float(np.median(times)), "file": ddhls_gym.__file__,
                  "digest": hashlib.sha256(st.tobytes() + out.tobytes()).hexdigest()[:16]}))
"""


def _export(rev: str, dest: Path) -> None:
    """The revision's ``ddhls_gym`` package under ``dest``."""
    blob = subprocess.run(["git", "archive", "--format=tar", rev, "ddhls_gym"], cwd=ROOT, capture_output=True,
                          check=True).stdout
    with tarfile.open(fileobj=BytesIO(blob)) as tar:
        tar.extractall(dest, filter="data")


def _measure(path: Path, cache: Path, target: str) -> dict:
    env = {**os.environ, "PYTHONPATH": str(path), "NUMBA_CACHE_DIR": str(cache)}
    env.pop("NUMBA_CPU_NAME", None)
    env.pop("NUMBA_CPU_FEATURES", None)
    if target != "host":
        env.update(NUMBA_CPU_NAME=target, NUMBA_CPU_FEATURES="")
    out = subprocess.run([sys.executable, "-c", _TIMING], cwd=path, env=env, capture_output=True, text=True,
                         check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def main() -> None:
    """Alternate the two builds' processes and print their per-step times and digests."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("rev")
    parser.add_argument("--rounds", type=int, default=2)
    parser.add_argument("--target", default="host")
    args = parser.parse_args()
    tmp = Path(tempfile.mkdtemp(prefix="lanes_ab_"))
    _export(args.rev, tmp / "rev")
    builds = {args.rev: tmp / "rev", "working tree": ROOT}
    for r in range(args.rounds):
        for label, path in builds.items():
            result = _measure(path, tmp / f"numba_{label.replace(' ', '_')}", args.target)
            assert Path(result["file"]).resolve().is_relative_to(path.resolve()), result["file"]
            print(f"round {r + 1}, {label:>12s} ({args.target}): {result['us']:7.1f} µs per batch step, "
                  f"digest {result['digest']}", flush=True)


if __name__ == "__main__":
    main()
