"""Vector env steps/s on one thread and on two, for several batch sizes.

    python docs/examples/thread_scaling.py [sizes ...]

Steps the ``DDHLS-v2`` vector entry point (``low-speed/1um_s``, the start's torques held, the error limit
off, as ``ddhls-gym bench``) for N sub-environments (default 8, 64, 256 and 1 024) with ``num_threads=1``
and ``num_threads=2``, three alternating rounds, and prints the median rate of each. The numbers are the
same on any thread count; only the time differs.
"""

import sys
import time
import warnings

import gymnasium as gym
import numpy as np

import ddhls_gym  # noqa: F401
from ddhls_gym.task.observation import PREVIOUS_ACTION


def rate(n: int, threads: int) -> float:
    """Env-steps/s of one timed loop (about 200 000 env-steps after a 20-step warm-up)."""
    venv = gym.make_vec("ddhls_gym/DDHLS-v2", num_envs=n, vectorization_mode="vector_entry_point",
                        num_threads=threads, task="low-speed/1um_s", limits={"max_error_m": 1.0})
    obs, _ = venv.reset(seed=0)
    hold = obs[:, PREVIOUS_ACTION].copy()
    for _ in range(20):
        venv.step(hold)
    steps = max(50, 200_000 // n)
    t0 = time.perf_counter()
    for _ in range(steps):
        venv.step(hold)
    return steps * n / (time.perf_counter() - t0)


def main(sizes: list[int]) -> None:
    """Print the median rates per batch size and thread count."""
    warnings.simplefilter("ignore")
    for n in sizes:
        runs: dict[int, list[float]] = {1: [], 2: []}
        for _ in range(3):
            for threads in runs:
                runs[threads].append(rate(n, threads))
        one, two = np.median(runs[1]), np.median(runs[2])
        print(f"N = {n:5d}: one thread {one:12,.0f}   two threads {two:12,.0f}   ratio {two / one:.2f}")


if __name__ == "__main__":
    main([int(a) for a in sys.argv[1:]] or [8, 64, 256, 1024])
