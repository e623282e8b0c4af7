"""Where the time of a ``DDHLS-v2`` vector step goes, over whole episodes of 1 024 sub-environments.

    python docs/examples/vector_step_costs.py [steps] [threads] [--failing]

Steps the vector entry point (N = 1 024, ``ddhls-gym bench``'s settings: the default task, the start's
torques held) for ``steps`` vector steps (default 4 000: two episodes, so episode ends, resets and every
extension of the reference pages are included), on ``threads`` numba threads (``num_threads``, default 1),
and prints, per vector step, the wall time and its parts. With ``--failing`` it steps ``bench``'s failing
policy instead (a zero action on ``task="random"``: episodes end on the error limit within a few dozen
steps) and also prints the resets' and metrics' cost per ended episode. The parts:

- the compiled step (plant, reward, observation and info rows: ``ddhls_gym.envs.core.env_step``, or
  ``env_step_threaded`` on more than one thread);
- the extension of the reference pages (``TaskBatch._refill``);
- the resets of the sub-environments that ended (``DDHLSVectorEnv._reset_rows``);
- the episode metrics of those that ended (``TaskBatch.episode_metrics_rows``: one compiled call per step);
- the ``info`` arrays (``DDHLSVectorEnv._infos``);

the rest is the Python of ``step``. Then one ``tracking_metrics`` call on 2 000 samples. The parts are
timed by wrapping those functions, which costs a little. Medians on a shared machine move by several
per cent between runs.
"""

import sys
import time

import gymnasium as gym
import numpy as np

import ddhls_gym  # noqa: F401
import ddhls_gym.envs.core as core_module
from ddhls_gym.task.metrics import tracking_metrics
from ddhls_gym.task.observation import PREVIOUS_ACTION


def timed(spent: dict[str, float], key: str, fn):
    """``fn`` with its wall time added to ``spent[key]``."""
    def wrapper(*args, **kwargs):
        t0 = time.perf_counter()
        try:
            return fn(*args, **kwargs)
        finally:
            spent[key] += time.perf_counter() - t0
    return wrapper


def main(steps: int, threads: int = 1, failing: bool = False) -> None:
    """Print the per-step costs."""
    spent = dict.fromkeys(("compiled step", "reference extension", "resets", "episode metrics", "info arrays"), 0.0)
    core_module.env_step = timed(spent, "compiled step", core_module.env_step)
    core_module.env_step_threaded = timed(spent, "compiled step", core_module.env_step_threaded)
    kwargs = {"task": "random"} if failing else {}
    venv = gym.make_vec("ddhls_gym/DDHLS-v2", num_envs=1024, vectorization_mode="vector_entry_point",
                        num_threads=threads, **kwargs)
    env = venv.unwrapped
    obs, _ = venv.reset(seed=0)
    core = env.core
    core._refill = timed(spent, "reference extension", core._refill)
    core.episode_metrics_rows = timed(spent, "episode metrics", core.episode_metrics_rows)
    env._reset_rows = timed(spent, "resets", env._reset_rows)
    env._infos = timed(spent, "info arrays", env._infos)
    hold = np.zeros((1024, 2)) if failing else obs[:, PREVIOUS_ACTION].copy()
    for _ in range(60 if failing else 10):  # compile and warm up (failing: past the first episode ends)
        venv.step(hold)
    for key in spent:
        spent[key] = 0.0
    ended = 0
    t0 = time.perf_counter()
    for _ in range(steps):
        _, _, terminated, truncated, _ = venv.step(hold)
        ended += int(np.count_nonzero(terminated | truncated))
    total = time.perf_counter() - t0
    print(f"{steps} vector steps of 1024 sub-envs, {threads} thread(s): {total / steps * 1e6:.1f} µs per step "
          f"({steps * 1024 / total:,.0f} env-steps/s)")
    for key, value in spent.items():
        print(f"  {key:22s} {value / steps * 1e6:8.1f} µs per step")
    print(f"  {'the rest':22s} {(total - sum(spent.values())) / steps * 1e6:8.1f} µs per step")
    if failing and ended:
        per_episode = {key: spent[key] / ended * 1e6 for key in ("resets", "episode metrics")}
        print(f"{ended / steps:.1f} episodes ended per step; per ended episode: resets {per_episode['resets']:.1f} µs, "
              f"episode metrics {per_episode['episode metrics']:.2f} µs")
    errors = np.random.default_rng(0).normal(0.0, 1e-8, 2000)
    tracking_metrics(errors)
    runs = []
    for _ in range(7):
        t0 = time.perf_counter()
        for _ in range(2000):
            tracking_metrics(errors)
        runs.append((time.perf_counter() - t0) / 2000)
    print(f"tracking_metrics on 2000 samples: {np.median(runs) * 1e6:.1f} µs per call (median of 7)")


if __name__ == "__main__":
    args = [a for a in sys.argv[1:] if a != "--failing"]
    main(int(args[0]) if args else 4000, int(args[1]) if len(args) > 1 else 1, "--failing" in sys.argv[1:])
