"""Speed measurements of the plant kernel (``ddhls-gym bench``).

Medians over repeats after a warm-up; the machine is shared and noisy, so quote medians and ratios.
Environment, vector-env and training figures join with their issues.
"""

from __future__ import annotations

import os
import platform
import time

import numpy as np

__all__ = ["run_plant_bench"]


def _cpu_model() -> str:
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as fh:
            for line in fh:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def _median_rate(fn, steps: int, repeats: int) -> float:
    rates = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn(steps)
        rates.append(steps / (time.perf_counter() - t0))
    return float(np.median(rates))


def run_plant_bench(quick: bool = False, n: int = 1024) -> dict[str, float | int | str]:
    """Batched and single plant step rates at default fidelity (dual drive, bias 2π rad/s)."""
    from ddhls_gym.physics import Plant, PlantParams
    from ddhls_gym.physics import layout as L

    params = PlantParams()
    repeats = 3 if quick else 9
    batch = Plant(params, n=n)
    batch.reset(omega_screw=2 * np.pi, omega_nut=2 * np.pi)
    cmd = np.tile(batch.state[0, [L.S_TM_S, L.S_TM_N]] / params.screw_motor.peak_torque_nm, (n, 1))

    def run_batch(steps: int) -> None:
        for _ in range(steps):
            batch.step(cmd)

    single = Plant(params, n=1)
    single.reset(omega_screw=2 * np.pi, omega_nut=2 * np.pi)
    one = cmd[0].copy()

    def run_single(steps: int) -> None:
        for _ in range(steps):
            single.step(one)

    run_batch(5)
    run_single(100)
    batch_rate = _median_rate(run_batch, 20 if quick else 100, repeats) * n
    single_rate = _median_rate(run_single, 2000 if quick else 20000, repeats)
    dt = params.integrator.control_period_s
    return {
        "plant_steps_per_s": batch_rate,
        "plant_batch_size": n,
        "single_plant_step_us": 1e6 / single_rate,
        "plant_speedup_over_real_time_per_plant": batch_rate * dt / n,
        "plant_speedup_over_real_time_batch": batch_rate * dt,
        "substeps": params.integrator.substeps,
        "cpu_model": _cpu_model(),
        "cpu_count": os.cpu_count() or 0,
    }
