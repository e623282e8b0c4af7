"""Paired speed comparison of the batched ``DDHLSResidual-v2`` step at a git revision against the working tree's.

    python experiments/residual_vector_speed.py REV [--rounds 3] [--actions null|random] [--bursts 30]

Each round runs two fresh processes, one on the revision's ``ddhls_gym`` package (``git archive``, with its
``baselines/`` and ``agents/`` at their installed places; or REV is a directory that holds such a ``ddhls_gym``
package, e.g. a copy of an uncommitted tree) and one on the working tree's, in that order. Each
builds 1 024 ``DDHLS-v2`` sub-environments and 1 024 ``DDHLSResidual-v2`` ones (``harmonic_phased``,
``observe_bias_speed``, ``info_level="minimal"``, the ``low-speed/1um_s`` task, one thread), then alternates
bursts of 40 batch steps of each: the plain env holding its start's torques, the residual env on the null action
(or on fixed uniform random actions in [-1, 1]). It prints each process's median per batch step [µs] of both, the
median over the bursts of the plain-to-residual time ratio (the residual env's env-steps/s over the plain one's),
and a digest of the residual env's observations and rewards over 100 more steps from a fresh reset, so the two
builds can be checked to give the same bits. The ratio of a pair of bursts is robust to the slow drifts of a
shared host; run with nothing else heavy on the machine. Each build compiles into its own new numba cache (a
minute or two in the first round); the later rounds reuse it.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import statistics
import subprocess
import sys
import tarfile
import tempfile
from io import BytesIO
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

_TIMING = r"""
import hashlib, json, sys, time
import numpy as np, gymnasium as gym
import ddhls_gym
from ddhls_gym.task.observation import PREVIOUS_ACTION
actions, bursts = sys.argv[1], int(sys.argv[2])
n, kw = 1024, {"task": "low-speed/1um_s", "limits": {"max_error_m": 1.0}}
plain = gym.make_vec("ddhls_gym/DDHLS-v2", num_envs=n, vectorization_mode="vector_entry_point", **kw)
obs, _ = plain.reset(seed=0)
hold = obs[:, PREVIOUS_ACTION].copy()
res_kw = {**kw, "residual_action": "harmonic_phased", "observe_bias_speed": True, "info_level": "minimal"}
resid = gym.make_vec("ddhls_gym/DDHLSResidual-v2", num_envs=n, vectorization_mode="vector_entry_point", **res_kw)
resid.reset(seed=0)
if actions == "null":
    from ddhls_gym.envs.residual.base import null_action
    act = np.tile(null_action("harmonic_phased"), (n, 1))
else:
    act = np.random.default_rng(0).uniform(-1.0, 1.0, (n, 8)).astype(np.float32)
def burst(env, a, k=40):
    t0 = time.perf_counter()
    for _ in range(k):
        env.step(a)
    return (time.perf_counter() - t0) / k
burst(plain, hold, 5)
burst(resid, act, 5)
tp, tr = [], []
for _ in range(bursts):
    tp.append(burst(plain, hold))
    tr.append(burst(resid, act))
h = hashlib.sha256()
obs, _ = resid.reset(seed=1)
h.update(obs.tobytes())
for _ in range(100):
    obs, rew, term, trunc, _ = resid.step(act)
    h.update(obs.tobytes() + rew.tobytes() + term.tobytes() + trunc.tobytes())
print(json.dumps({"plain_us": float(np.median(tp)) * 1e6, "residual_us": float(np.median(tr)) * 1e6,
                  "ratio": float(np.median(np.array(tp) / np.array(tr))), "file": ddhls_gym.__file__,
                  "digest": h.hexdigest()[:16]}))
"""


def _export(rev: str, dest: Path) -> None:
    """The revision's ``ddhls_gym`` package under ``dest``, with its ``baselines`` and ``agents`` inside it."""
    blob = subprocess.run(["git", "archive", "--format=tar", rev, "ddhls_gym", "baselines", "agents"], cwd=ROOT,
                          capture_output=True, check=True).stdout
    with tarfile.open(fileobj=BytesIO(blob)) as tar:
        tar.extractall(dest, filter="data")
    for name in ("baselines", "agents"):  # installed as ddhls_gym.baselines and ddhls_gym.agents
        shutil.move(str(dest / name), str(dest / "ddhls_gym" / name))


def _measure(path: Path, cache: Path, actions: str, bursts: int) -> dict:
    env = {**os.environ, "PYTHONPATH": str(path), "NUMBA_CACHE_DIR": str(cache)}
    out = subprocess.run([sys.executable, "-c", _TIMING, actions, str(bursts)], cwd=path, env=env,
                         capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def main() -> None:
    """Alternate the two builds' processes and print their per-step times, ratios and digests."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("rev")
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--actions", choices=("null", "random"), default="null")
    parser.add_argument("--bursts", type=int, default=30)
    args = parser.parse_args()
    tmp = Path(tempfile.mkdtemp(prefix="residual_vector_speed_"))
    if (Path(args.rev) / "ddhls_gym" / "baselines").is_dir():
        other = Path(args.rev).resolve()
    else:
        other = tmp / "rev"
        _export(args.rev, other)
    builds = {args.rev: other, "working tree": ROOT}
    ratios: dict[str, list[float]] = {label: [] for label in builds}
    for r in range(args.rounds):
        for label, path in builds.items():
            result = _measure(path, tmp / f"numba_{label.replace(' ', '_')}", args.actions, args.bursts)
            assert Path(result["file"]).resolve().is_relative_to(path.resolve()), result["file"]
            ratios[label].append(result["ratio"])
            print(f"round {r + 1}, {label:>12s}: plain {result['plain_us']:7.1f} µs, residual "
                  f"{result['residual_us']:7.1f} µs per batch step, ratio {result['ratio']:.3f}, "
                  f"digest {result['digest']}", flush=True)
    for label, values in ratios.items():
        print(f"{label:>12s}: median ratio over {len(values)} rounds {statistics.median(values):.3f}")


if __name__ == "__main__":
    main()
