"""A one-hour run at 1 kHz under a bounded PID on the observation: finite, bounded bristles, thermal settling.

On the v1 plant (no chiller): its supply warms for hours, which is what the thermal assertions follow.
"""

import numpy as np
import pytest

from ddhls_gym.envs.ddhls_env import DDHLSEnvV1
from ddhls_gym.physics import layout as L


def bounded_pid(obs, state, kp=4.7e-4, ki=4.7e-6, kd=7.9e-4):
    """PID per shaft in observation units (≈ Kp 30 N·m/rad, Ki 300 N·m/(rad·s), Kd 0.5 N·m·s/rad), clipped."""
    state[:2] += obs[:2]
    u = state[2:] + kp * obs[:2] + ki * state[:2] + kd * obs[2:4]
    return np.clip(u, -1.0, 1.0)


def run_hours(hours: float, feed: float = 1e-6):
    env = DDHLSEnvV1(reference={"kind": "constant", "velocity_m_s": feed, "duration_s": 3600 * hours, "ramp_s": 0.5})
    obs, _ = env.reset(seed=0)
    ctrl = np.concatenate([np.zeros(2), obs[21:23]])  # integrators, then feed-forward of the start torques
    plant = env.core.plant
    steps = round(3600 * hours / env.core.dt)
    temps = np.empty((steps // 1000 + 1, 2))
    temps[0] = plant.state[0, L.S_T_NUT], plant.state[0, L.S_T_IN]
    zmax = np.zeros(3)
    for k in range(steps):
        obs, _, term, trunc, _ = env.step(bounded_pid(obs, ctrl))
        assert not term
        if (k + 1) % 1000 == 0:  # once per simulated second
            st = plant.state[0]
            assert np.all(np.isfinite(st))
            temps[(k + 1) // 1000] = st[L.S_T_NUT], st[L.S_T_IN]
            zmax = np.maximum(zmax, np.abs(st[[L.S_Z_BS, L.S_Z_G, L.S_Z_BN]]))
    bounds = plant.bristle_bounds()[0]
    return temps, zmax, bounds, env.core.episode_metrics(0) if trunc else None


@pytest.mark.slow
def test_one_hour_run_is_finite_bounded_and_settles_thermally():
    temps, zmax, bounds, metrics = run_hours(1.0)
    assert metrics is not None and not metrics["terminated"]
    assert np.all(zmax <= bounds * (1 + 1e-9))
    # the component node (τ ≈ 50 s) settles onto the supply temperature within minutes: its excess over the
    # supply stops changing; the supply reservoir itself (C/G ≈ 1.2 h) is still warming, ever more slowly
    windows = lambda x: np.abs(np.diff(x)).reshape(6, -1).mean(axis=1)  # noqa: E731  K/s per 10 min
    excess_rate = windows(temps[:, 0] - temps[:, 1])
    supply_rate = windows(temps[:, 1])
    print("excess-over-supply rate [K/s]:", excess_rate, "supply rate [K/s]:", supply_rate, "T end:", temps[-1])
    assert excess_rate[-1] < 0.05 * excess_rate[0]
    assert np.all(np.diff(supply_rate) < 0)
    assert temps[-1, 0] - temps[0, 0] < 15.0
