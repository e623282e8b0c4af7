"""Speed measurements (``ddhls-gym bench``), side by side with Gymnasium's own environments in one run.

Every figure is the median over repeats after a warm-up, each repeat lasting at least
``MIN_REPEAT_S`` (0.25 s; 0.02 s with ``--quick``); the machine is shared and noisy, so quote
medians and ratios. Both environments of a pair run the same loop (``gym.make`` with its default
wrappers, a constant action, reset on episode end). The DDHLS loops hold the start's steady torques
on ``low-speed/1um_s`` with the tracking-error termination disabled (``limits={"max_error_m": 1}``),
so episodes run their full 3 s and resets cost what they cost in training. The *failing-policy*
regime is the opposite: a zero action on ``task="random"`` with the default limits, so nearly every
episode ends on the tracking-error limit within a few dozen steps and resets dominate (single env and
the N-env vector entry point, beside CartPole-v1 under a random policy, which also fails fast);
``reset_us`` is the median cost of one ``reset`` of the single env on ``task="random"``. The vector figures
are measured twice: on the calling thread alone (the default ``num_threads=1``) and, as ``*_threaded_*``,
with each step shared among ``vector_env_threads`` numba threads (``num_threads=0``). ``cold_start_s`` is a
fresh process importing, making, resetting and stepping once with numba's cache warm;
``cold_start_first_ever_s`` the same with an empty cache (every kernel compiled). The residual env runs
AACA with a zero torque residual in the single-env figure and, batched, with the shipped harmonic action
(``residual_action="harmonic_phased"`` with its noise gate, its null action: every harmonic's gain held at
zero), whose rate over the plain vector env's, the two timed in alternation, is
``residual_vector_vs_vector_env``.
Training figures (PPO on the residual env beside PPO on Pendulum-v1, through the single-env and the
batched path, and SAC) live in
``ddhls_gym.agents.bench_training``, because only ``agents`` may use torch and sb3; the ``bench``
command merges both.
"""

from __future__ import annotations

import math
import os
import platform
import time
from collections.abc import Callable
from typing import Any

import numba
import numpy as np

from ddhls_gym.physics.params import PlantParams

__all__ = ["cpu_model", "numba_target", "run_bench"]



def env_ids(env_version: int = 2) -> tuple[str, str]:
    """The environment and residual-environment IDs of ``env_version`` (``DDHLS-vN``, ``DDHLSResidual-vN``)."""
    return f"ddhls_gym/DDHLS-v{env_version}", f"ddhls_gym/DDHLSResidual-v{env_version}"

BENCH_KWARGS = {"task": "low-speed/1um_s", "limits": {"max_error_m": 1.0}}
#: The residual action of the shipped residual configurations (``agents/configs/ppo.yaml``).
HARMONIC_KWARGS = {"residual_action": "harmonic_phased", "harmonic_gate": True, "observe_bias_speed": True}


def cpu_model() -> str:
    """The ``model name`` line of /proc/cpuinfo, or the platform's processor string."""
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as fh:
            for line in fh:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


#: Shortest repeat [s]: a shared machine steals time in bursts of tens of milliseconds, which a
#: median over a few short repeats does not outvote.
MIN_REPEAT_S = 0.25
MIN_REPEAT_QUICK_S = 0.02


def _calibrated(fn: Callable[[int], None], steps: int, min_seconds: float) -> int:
    """Warm ``fn`` up; with ``min_seconds``, the step count (at least ``steps``) whose run lasts that long."""
    fn(max(1, steps // 10))  # warm-up (JIT, caches)
    if min_seconds > 0.0:
        t0 = time.perf_counter()
        fn(steps)
        elapsed = time.perf_counter() - t0
        if elapsed < min_seconds:
            steps = math.ceil(steps * min_seconds / max(elapsed, 1e-9))
    return steps


def _median_rate(fn: Callable[[int], None], steps: int, repeats: int, min_seconds: float = 0.0) -> float:
    """Median rate [calls of ``fn``'s unit per s] over ``repeats`` timed runs of ``steps`` units.

    A warm-up run comes first; when ``min_seconds`` is given, the warm-up (of ``steps`` units) also
    calibrates ``steps`` upwards so that each repeat lasts at least ``min_seconds``.
    """
    steps = _calibrated(fn, steps, min_seconds)
    rates = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn(steps)
        rates.append(steps / (time.perf_counter() - t0))
    return float(np.median(rates))


def _paired_rates(fn_a: Callable[[int], None], fn_b: Callable[[int], None], steps: int, repeats: int,
                  min_seconds: float = 0.0) -> tuple[float, float, float]:
    """Median rates of ``fn_a`` and ``fn_b`` timed in alternation, and the median of their ratios b / a.

    Each is warmed up and calibrated as in :func:`_median_rate`; then every repeat times ``fn_a`` and
    at once ``fn_b``, so a load burst on a shared machine hits both of a pair.
    """
    counts = [_calibrated(fn, steps, min_seconds) for fn in (fn_a, fn_b)]
    pairs = []
    for _ in range(repeats):
        rates = []
        for fn, n in zip((fn_a, fn_b), counts, strict=True):
            t0 = time.perf_counter()
            fn(n)
            rates.append(n / (time.perf_counter() - t0))
        pairs.append(rates)
    return (float(np.median([a for a, _ in pairs])), float(np.median([b for _, b in pairs])),
            float(np.median([b / a for a, b in pairs])))


def _env_loop(env, action: np.ndarray) -> Callable[[int], None]:
    env.reset(seed=0)

    def run(steps: int) -> None:
        for _ in range(steps):
            _, _, term, trunc, _ = env.step(action)
            if term or trunc:
                env.reset()

    return run


def _vector_loop(venv, actions: np.ndarray) -> Callable[[int], None]:
    venv.reset(seed=0)

    def run(steps: int) -> None:
        for _ in range(steps):
            venv.step(actions)

    return run


_COLD = """
import time
t0 = time.perf_counter()
import numpy as np, gymnasium as gym, ddhls_gym
from ddhls_gym.task.observation import PREVIOUS_ACTION
env = gym.make("{env_id}", task="low-speed/1um_s")
obs, _ = env.reset(seed=0)
env.step(obs[PREVIOUS_ACTION])
print(time.perf_counter() - t0)
"""

_MEMORY = """
import resource, numpy as np, gymnasium as gym, ddhls_gym
from ddhls_gym.task.observation import PREVIOUS_ACTION
venv = gym.make_vec("{env_id}", num_envs=1024, vectorization_mode="vector_entry_point")
obs, _ = venv.reset(seed=0)
for _ in range(50):
    venv.step(obs[:, PREVIOUS_ACTION])
try:  # this process's own peak; ru_maxrss would include the forked parent's pages on Linux
    with open("/proc/self/status", encoding="utf-8") as fh:
        print(next(int(line.split()[1]) for line in fh if line.startswith("VmHWM:")) / 1024.0)
except OSError:
    print(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0)
"""


def _subprocess_float(code: str, env: dict | None = None) -> float:
    import subprocess
    import sys

    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, env=env)
    return float(out.stdout.strip().splitlines()[-1])


def cold_start(first_ever: bool, env_id: str = "ddhls_gym/DDHLS-v2") -> float:
    """Seconds for a fresh process to import, make, reset and step once (first ever: empty JIT cache)."""
    import tempfile

    code = _COLD.format(env_id=env_id)
    if not first_ever:
        _subprocess_float(code)  # make sure the cache is warm
        return _subprocess_float(code)
    with tempfile.TemporaryDirectory() as cache:
        return _subprocess_float(code, env={**os.environ, "NUMBA_CACHE_DIR": cache})


def _run_facts(n: int, params: PlantParams) -> dict[str, int | str]:
    """What a bench figure depends on besides the code: batch size, fidelity, machine, date."""
    return {"num_envs": n, "substeps": params.integrator.substeps, "cpu_model": cpu_model(),
            "cpu_count": os.cpu_count() or 0, "numba_target": numba_target(), "date": time.strftime("%Y-%m-%d")}


def numba_target() -> str:
    """The CPU numba compiles for: ``"host"`` (its default) or the ``NUMBA_CPU_NAME`` set, with any features."""
    name = numba.config.CPU_NAME or "host"
    features = numba.config.CPU_FEATURES
    return name if features is None else f"{name} (features {features!r})"


def plant_rates(params: PlantParams, n: int = 1024, quick: bool = False) -> dict[str, float]:
    """``plant_steps_per_s`` (a batch of ``n`` plants, steady torques) and ``single_plant_step_us`` of ``params``."""
    from ddhls_gym.physics import Plant
    from ddhls_gym.physics import layout as L

    repeats = 3 if quick else 7
    min_s = MIN_REPEAT_QUICK_S if quick else MIN_REPEAT_S
    batch = Plant(params, n=n)
    batch.reset(omega_screw=2 * np.pi, omega_nut=2 * np.pi)
    cmd = np.tile(batch.state[0, [L.S_TM_S, L.S_TM_N]] / params.screw_motor.peak_torque_n_m, (n, 1))

    def plant_batch(steps: int) -> None:
        for _ in range(steps):
            batch.step(cmd)

    single = Plant(params, n=1)
    single.reset(omega_screw=2 * np.pi, omega_nut=2 * np.pi)
    one = cmd[0].copy()

    def plant_single(steps: int) -> None:
        for _ in range(steps):
            single.step(one)

    return {"plant_steps_per_s": _median_rate(plant_batch, 10 if quick else 60, repeats, min_s) * n,
            "single_plant_step_us": 1e6 / _median_rate(plant_single, 2000 if quick else 20000, repeats, min_s)}


def run_plant_bench(params: PlantParams, quick: bool = False, n: int = 1024) -> dict[str, float | int | str]:
    """The plant figures of ``params`` beside the default plant's, measured alternately in one run.

    Keys: ``plant_steps_per_s``, ``single_plant_step_us`` (``params``), ``default_plant_steps_per_s``,
    ``default_single_plant_step_us`` and their ratio ``plant_vs_default``; medians of three
    alternating rounds each, so machine load hits both alike.
    """
    rounds = [(plant_rates(params, n, quick), plant_rates(PlantParams(), n, quick)) for _ in range(3)]
    result: dict[str, float | int | str] = {"drivetrain_model": params.drivetrain.model}
    for key in ("plant_steps_per_s", "single_plant_step_us"):
        result[key] = float(np.median([r[0][key] for r in rounds]))
        result[f"default_{key}"] = float(np.median([r[1][key] for r in rounds]))
    result["plant_vs_default"] = result["plant_steps_per_s"] / result["default_plant_steps_per_s"]
    result.update(_run_facts(n, params))
    return result


def _v3_rates(gym: Any, n: int, kwargs: dict, steps: int, vsteps: int, repeats: int, min_s: float, v2_venv: Any,
              v2_obs: np.ndarray, v2_residual: Any, null: np.ndarray) -> dict[str, float]:
    """``DDHLS-v3``'s figures timed in alternation with ``DDHLS-v2``'s (or Pendulum-v1's) in the same run.

    A v3 base-env step is one servo period (250 µs), a v2 step one control period (1 ms); a residual env's
    step is one control period in both. ``*_simulated_s_per_s`` is the plant time simulated per wall second.
    """
    from ddhls_gym.physics.presets import plant_preset
    from ddhls_gym.task.observation import PREVIOUS_ACTION

    v3_id, v3_residual_id = env_ids(3)
    out: dict[str, float] = {}
    env = gym.make(v3_id, **kwargs)
    hold = env.reset(seed=0)[0][PREVIOUS_ACTION].copy()
    pend = gym.make("Pendulum-v1")
    _, rate, ratio = _paired_rates(_env_loop(pend, np.zeros(1, np.float32)), _env_loop(env, hold), steps, repeats,
                                   min_s)
    out["single_env_v3_steps_per_s"], out["single_env_v3_vs_pendulum"] = rate, ratio
    venv = gym.make_vec(v3_id, num_envs=n, vectorization_mode="vector_entry_point", **kwargs)
    obs, _ = venv.reset(seed=0)
    v2_rate, rate, ratio = _paired_rates(_vector_loop(v2_venv, v2_obs[:, PREVIOUS_ACTION].copy()),
                                         _vector_loop(venv, obs[:, PREVIOUS_ACTION].copy()), vsteps, repeats, min_s)
    out["vector_env_v3_steps_per_s"], out["vector_env_v3_vs_v2"] = rate * n, ratio
    out["vector_env_v3_simulated_s_per_s"] = rate * n * plant_preset("v3").plant_period_s
    out["vector_env_v2_simulated_s_per_s"] = v2_rate * n * plant_preset("v2").plant_period_s
    rvenv = gym.make_vec(v3_residual_id, num_envs=n, vectorization_mode="vector_entry_point", **kwargs,
                         **HARMONIC_KWARGS)
    _, rate, ratio = _paired_rates(_vector_loop(v2_residual, null), _vector_loop(rvenv, null), max(2, vsteps // 4),
                                   repeats, min_s)
    out["residual_vector_env_v3_steps_per_s"], out["residual_vector_env_v3_vs_v2"] = rate * n, ratio
    return out


def run_bench(quick: bool = False, n: int = 1024, substeps: int | None = None,
              env_version: int = 2) -> dict[str, float | int | str]:
    """Plant, single-env and vector-env rates, with Pendulum-v1 and CartPole-v1 measured alongside.

    ``substeps`` overrides the plant's default fidelity (8 per control period) everywhere;
    ``env_version`` selects ``DDHLS-v2`` (default) or the deprecated ``-v1`` for every environment figure.
    """
    import gymnasium as gym

    import ddhls_gym  # noqa: F401  (registers the IDs)
    from ddhls_gym.envs.residual.base import null_action
    from ddhls_gym.task.observation import PREVIOUS_ACTION

    repeats = 3 if quick else 7
    min_s = MIN_REPEAT_QUICK_S if quick else MIN_REPEAT_S
    params = PlantParams()
    kwargs: dict = dict(BENCH_KWARGS)
    if substeps is not None:
        params = params.replace(**{"integrator.substeps": substeps})
        kwargs["plant"] = {"integrator": {"substeps": substeps}}
    result: dict[str, float | int | str] = {}
    env_id, residual_id = env_ids(env_version)

    # the batched plant alone, and a single plant
    result.update(plant_rates(params, n=n, quick=quick))

    # single environments: DDHLS against Pendulum-v1, same loop and wrappers
    env = gym.make(env_id, **kwargs)
    obs, _ = env.reset(seed=0)
    hold = obs[PREVIOUS_ACTION].copy()
    steps = 2000 if quick else 20000
    result["single_env_steps_per_s"] = _median_rate(_env_loop(env, hold), steps, repeats, min_s)
    pend = gym.make("Pendulum-v1")
    result["pendulum_steps_per_s"] = _median_rate(_env_loop(pend, np.zeros(1, np.float32)), steps, repeats, min_s)

    # vector environments at the same N: the DDHLS batched entry point against CartPole-v1's
    venv = gym.make_vec(env_id, num_envs=n, vectorization_mode="vector_entry_point", **kwargs)
    obs, _ = venv.reset(seed=0)
    vsteps = 10 if quick else 60
    result["vector_env_steps_per_s"] = _median_rate(_vector_loop(venv, obs[:, PREVIOUS_ACTION].copy()), vsteps, repeats,
                                                    min_s) * n
    cart = gym.make_vec("CartPole-v1", num_envs=n, vectorization_mode="vector_entry_point")
    result["cartpole_vector_steps_per_s"] = _median_rate(
        _vector_loop(cart, np.zeros(n, dtype=np.int64)), vsteps, repeats, min_s) * n

    # the failing-policy regime: zero action on the training distribution, episodes end on the error limit
    fenv = gym.make(env_id, task="random")
    fenv.reset(seed=0)

    def resets(count: int) -> None:
        for _ in range(count):
            fenv.reset()

    result["reset_us"] = 1e6 / _median_rate(resets, 200 if quick else 2000, repeats, min_s)
    zero = np.zeros(2, np.float32)
    result["failing_policy_env_steps_per_s"] = _median_rate(_env_loop(fenv, zero), steps, repeats, min_s)
    fvenv = gym.make_vec(env_id, num_envs=n, vectorization_mode="vector_entry_point", task="random")
    result["failing_policy_vector_env_steps_per_s"] = _median_rate(
        _vector_loop(fvenv, np.zeros((n, 2), np.float32)), max(2, vsteps // 6), repeats, min_s) * n
    cart_one = gym.make("CartPole-v1")
    cart_one.action_space.seed(0)
    random_actions = [int(a) for a in np.random.default_rng(0).integers(0, 2, 4096)]
    cart_one.reset(seed=0)

    def cartpole_random(count: int) -> None:
        for k in range(count):
            _, _, term, trunc, _ = cart_one.step(random_actions[k % 4096])
            if term or trunc:
                cart_one.reset()

    result["cartpole_random_steps_per_s"] = _median_rate(cartpole_random, steps, repeats, min_s)

    # the AACA baseline's control law alone (one observation per call)
    from ddhls_gym.baselines.aaca import AACAController

    aaca = AACAController()
    obs_one = env.reset(seed=0)[0]

    def aaca_loop(steps: int) -> None:
        for _ in range(steps):
            aaca.act(obs_one)

    result["aaca_steps_per_s"] = _median_rate(aaca_loop, 500 if quick else 5000, repeats, min_s)

    # the residual env (AACA inside, zero residual) single and batched
    renv = gym.make(residual_id, **kwargs)
    renv.reset(seed=0)
    result["residual_env_steps_per_s"] = _median_rate(_env_loop(renv, np.zeros(2, np.float32)), steps // 4, repeats,
                                                      min_s)
    # batched: the shipped harmonic action (the loop-phased harmonic law, its null action: AACA's commands)
    # timed in alternation with the plain vector env: their ratio is residual_vector_vs_vector_env
    rvenv = gym.make_vec(residual_id, num_envs=n, vectorization_mode="vector_entry_point", **kwargs,
                         **HARMONIC_KWARGS)
    null = np.tile(null_action(HARMONIC_KWARGS["residual_action"]), (n, 1))
    pvenv = gym.make_vec(env_id, num_envs=n, vectorization_mode="vector_entry_point", **kwargs)
    obs, _ = pvenv.reset(seed=0)
    _, residual_rate, residual_ratio = _paired_rates(_vector_loop(pvenv, obs[:, PREVIOUS_ACTION].copy()),
                                                     _vector_loop(rvenv, null), vsteps, repeats, min_s)
    result["residual_vector_env_steps_per_s"] = residual_rate * n
    result["residual_vector_vs_vector_env"] = residual_ratio

    if env_version == 2:
        result.update(_v3_rates(gym, n, kwargs, steps, vsteps, repeats, min_s, pvenv, obs, rvenv, null))

    # the vector envs again with each step shared among every numba thread (bit for bit the same numbers)
    result["vector_env_threads"] = numba.config.NUMBA_NUM_THREADS
    tvenv = gym.make_vec(env_id, num_envs=n, vectorization_mode="vector_entry_point", num_threads=0, **kwargs)
    obs, _ = tvenv.reset(seed=0)
    result["vector_env_threaded_steps_per_s"] = _median_rate(
        _vector_loop(tvenv, obs[:, PREVIOUS_ACTION].copy()), vsteps, repeats, min_s) * n
    trvenv = gym.make_vec(residual_id, num_envs=n, vectorization_mode="vector_entry_point", num_threads=0, **kwargs,
                          **HARMONIC_KWARGS)
    result["residual_vector_env_threaded_steps_per_s"] = _median_rate(_vector_loop(trvenv, null), max(2, vsteps // 6),
                                                                      repeats, min_s) * n
    tfvenv = gym.make_vec(env_id, num_envs=n, vectorization_mode="vector_entry_point", num_threads=0, task="random")
    result["failing_policy_vector_env_threaded_steps_per_s"] = _median_rate(
        _vector_loop(tfvenv, np.zeros((n, 2), np.float32)), max(2, vsteps // 6), repeats, min_s) * n

    result["cold_start_s"] = cold_start(first_ever=False, env_id=env_id)
    result["cold_start_first_ever_s"] = cold_start(first_ever=True, env_id=env_id)
    result["vector_env_1024_peak_rss_mb"] = _subprocess_float(_MEMORY.format(env_id=env_id))

    dt = params.plant_period_s  # one plant step: the servo period, or the control period without one
    result["plant_speedup_over_real_time_batch"] = result["plant_steps_per_s"] * dt
    result["single_env_vs_pendulum"] = result["single_env_steps_per_s"] / result["pendulum_steps_per_s"]
    result["vector_env_vs_cartpole"] = result["vector_env_steps_per_s"] / result["cartpole_vector_steps_per_s"]
    result["failing_policy_env_vs_pendulum"] = result["failing_policy_env_steps_per_s"] / result["pendulum_steps_per_s"]
    result["failing_policy_env_vs_cartpole_random"] = (result["failing_policy_env_steps_per_s"]
                                                       / result["cartpole_random_steps_per_s"])
    result.update(_run_facts(n, params))
    result["env_id"] = env_id
    return result
