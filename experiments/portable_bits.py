"""Host versus portable numba code generation: the plant kernel's bits and speed in each mode.

    python experiments/portable_bits.py [--modes host,generic,x86-64-v3] [--rounds 3] [--full]

numba compiles for the host CPU unless ``NUMBA_CPU_NAME``/``NUMBA_CPU_FEATURES`` say otherwise, and
the physics kernels are compiled with fast-math flags (contraction, reassociation), so the same
source can round differently on different CPU models. This script shows, on the machine it runs on,
what fixing the code-generation target changes. For each mode it runs, in fresh subprocesses that
share only that mode's own ``NUMBA_CACHE_DIR`` (a new directory under /tmp, deleted at the end):

- ``kernel``: the digest of ``experiments/kernel_bits.py`` (plant state and outputs, cold compile);
- ``env``: the sha256 of the stacked float32 observations of ``ddhls_gym/DDHLS-v1`` on
  ``low-speed/1um_s`` after ``reset(seed=0)`` and 2000 steps of seeded random actions in [-0.5, 0.5]
  (tracking-error termination disabled, so the 2000 steps are one episode);
- ``plant_steps_per_s``: ``ddhls_gym.studies.bench.plant_rates``, the figure of that name printed by
  ``ddhls-gym bench --quick`` (``--full``: of ``ddhls-gym bench``), for a batch of 1024 default
  plants. The speed subprocesses alternate between the modes for ``--rounds`` rounds, so machine
  load hits every mode alike; the median rate over rounds and the median over rounds of the ratio
  to the first mode (``host``) are printed.

Modes: ``host`` (numba's default: the host CPU's name and features), ``generic``
(``NUMBA_CPU_NAME=generic``; numba then defaults ``NUMBA_CPU_FEATURES`` to empty, i.e. baseline
x86-64, SSE2 and no FMA), ``x86-64-v3`` (``NUMBA_CPU_NAME=x86-64-v3 NUMBA_CPU_FEATURES=``: AVX2 and
FMA, which current Intel Xeon and AMD EPYC CPUs share; it fails on a CPU without AVX2, and is left
out of the default modes on other architectures) and
``generic-empty`` (``generic`` with ``NUMBA_CPU_FEATURES=`` set explicitly, which should match
``generic``). Equal digests between modes on one machine do not show equal bits on another CPU
model: numpy and libm choose their SIMD code paths at run time on every CPU. Compare the printed
digests between machines for that.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import platform
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
KERNEL_BITS = HERE / "kernel_bits.py"

#: Environment variables of each mode; ``None`` removes the variable from the child's environment.
MODES: dict[str, dict[str, str | None]] = {
    "host": {"NUMBA_CPU_NAME": None, "NUMBA_CPU_FEATURES": None},
    "generic": {"NUMBA_CPU_NAME": "generic", "NUMBA_CPU_FEATURES": None},
    "x86-64-v3": {"NUMBA_CPU_NAME": "x86-64-v3", "NUMBA_CPU_FEATURES": ""},
    "generic-empty": {"NUMBA_CPU_NAME": "generic", "NUMBA_CPU_FEATURES": ""},
}
ENV_ID = "ddhls_gym/DDHLS-v1"
TASK = "low-speed/1um_s"
TIMEOUT_S = 300.0


def env_digest(steps: int = 2000, env_id: str = ENV_ID) -> str:
    """Sha256 of the stacked float32 observations of a seeded rollout.

    Parameters
    ----------
    steps : int
        Number of environment steps after the reset.
    env_id : str
        Gymnasium ID of the environment.

    Returns
    -------
    str
        Hex digest over the reset observation and every step's observation.
    """
    import warnings

    import gymnasium as gym
    import numpy as np

    import ddhls_gym  # noqa: F401  (registers the IDs)

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)  # -v1 is deprecated but is what the tables use
        env = gym.make(env_id, task=TASK, limits={"max_error_m": 1.0})
    rng = np.random.default_rng(0)
    obs, _ = env.reset(seed=0)
    rows = [obs]
    for _ in range(steps):
        action = rng.uniform(-0.5, 0.5, size=env.action_space.shape).astype(env.action_space.dtype)
        obs, _, terminated, truncated, _ = env.step(action)
        rows.append(obs)
        if terminated or truncated:
            obs, _ = env.reset()
            rows.append(obs)
    env.close()
    return hashlib.sha256(np.stack(rows).astype(np.float32).tobytes()).hexdigest()


def _codegen_target() -> dict[str, str]:
    """The CPU name numba compiles for in this process and whether FMA is among its features."""
    import llvmlite.binding as ll
    from numba.core import config

    name = config.CPU_NAME or ll.get_host_cpu_name()
    features = config.CPU_FEATURES if config.CPU_FEATURES is not None else ll.get_host_cpu_features().flatten()
    return {"cpu_name": name, "features": "host" if config.CPU_FEATURES is None else repr(features)}


def _worker(task: str, full: bool) -> None:
    """Print one JSON line: the rollout digest (``task="env"``) or the plant speed (``task="speed"``)."""
    if task == "env":
        start = time.perf_counter()
        out: dict[str, object] = {"env": env_digest(), "env_s": time.perf_counter() - start}
        out.update(_codegen_target())
    else:
        from ddhls_gym.physics.params import PlantParams
        from ddhls_gym.studies.bench import plant_rates

        out = plant_rates(PlantParams(), n=1024, quick=not full)
    print(json.dumps(out))


def _child_env(mode: str, cache: str) -> dict[str, str]:
    """The environment of a child process of ``mode`` with ``cache`` as its numba cache."""
    env = dict(os.environ)
    for key, value in MODES[mode].items():
        if value is None:
            env.pop(key, None)
        else:
            env[key] = value
    env["NUMBA_CACHE_DIR"] = cache
    return env


def _run(args: list[str], env: dict[str, str]) -> tuple[str, float]:
    """Run ``python args`` and return its last stdout line and its wall time [s]."""
    start = time.perf_counter()
    proc = subprocess.run([sys.executable, *args], env=env, capture_output=True, text=True, timeout=TIMEOUT_S,
                          check=False)
    if proc.returncode != 0:
        raise RuntimeError(f"{' '.join(args)} failed ({proc.returncode}):\n{proc.stderr[-2000:]}")
    return proc.stdout.strip().splitlines()[-1], time.perf_counter() - start


def main() -> None:
    """Digests and speed of every requested mode, printed as a table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    x86 = platform.machine().lower() in ("x86_64", "amd64")
    parser.add_argument("--modes", default="host,generic,x86-64-v3" if x86 else "host,generic",
                        help=f"comma-separated, of {', '.join(MODES)}; the first is the speed reference")
    parser.add_argument("--rounds", type=int, default=3, help="speed rounds (each runs every mode once)")
    parser.add_argument("--full", action="store_true", help="the longer repeats of `ddhls-gym bench`")
    parser.add_argument("--keep-cache", action="store_true", help="keep the per-mode cache directories")
    parser.add_argument("--worker", choices=("env", "speed"), help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.worker:
        _worker(args.worker, args.full)
        return
    modes = args.modes.split(",")
    unknown = [m for m in modes if m not in MODES]
    if unknown:
        parser.error(f"unknown mode(s) {unknown}; known: {list(MODES)}")

    import numba
    import numpy

    from ddhls_gym.studies.bench import cpu_model

    print(f"cpu: {cpu_model()}; {os.cpu_count()} CPUs; numba {numba.__version__}, numpy {numpy.__version__}, "
          f"python {sys.version.split()[0]}")
    caches = {m: tempfile.mkdtemp(prefix=f"portable_bits_{m}_", dir="/tmp") for m in modes}
    speed_args = [str(Path(__file__).resolve()), "--worker", "speed"] + (["--full"] if args.full else [])
    try:
        rows: dict[str, dict[str, object]] = {}
        for mode in modes:
            env = _child_env(mode, caches[mode])
            kernel, kernel_s = _run([str(KERNEL_BITS)], env)
            line, _ = _run([str(Path(__file__).resolve()), "--worker", "env"], env)
            rows[mode] = {"kernel": kernel, "kernel_cold_s": kernel_s, **json.loads(line), "rates": []}
            print(f"{mode:>13}: target {rows[mode]['cpu_name']} (features {rows[mode]['features'][:40]}), "
                  f"kernel_bits.py {kernel_s:.1f} s with compilation", flush=True)
        for r in range(args.rounds):
            for mode in modes:
                line, _ = _run(speed_args, _child_env(mode, caches[mode]))
                rows[mode]["rates"].append(json.loads(line)["plant_steps_per_s"])
            print(f"speed round {r + 1}/{args.rounds}: "
                  + ", ".join(f"{m} {rows[m]['rates'][-1]:.3g}" for m in modes), flush=True)
    finally:
        if not args.keep_cache:
            for path in caches.values():
                shutil.rmtree(path, ignore_errors=True)

    ref = modes[0]
    print(f"\n{'mode':>13}  {'kernel_bits.py digest':<64}  {'env rollout digest':<64}  "
          f"{'plant steps/s':>13}  {'vs ' + ref:>9}")
    for mode in modes:
        rate = statistics.median(rows[mode]["rates"])
        # the ratio within each round (adjacent in time) outvotes a burst of load better than a ratio of medians
        ratio = statistics.median(a / b for a, b in zip(rows[mode]["rates"], rows[ref]["rates"], strict=True))
        print(f"{mode:>13}  {rows[mode]['kernel']:<64}  {rows[mode]['env']:<64}  {rate:13.4g}  {ratio:9.3f}")
    for key in ("kernel", "env"):
        groups = {rows[m][key] for m in modes}
        print(f"{key} digests: {'all equal' if len(groups) == 1 else f'{len(groups)} distinct'} across {modes}")


if __name__ == "__main__":
    main()
