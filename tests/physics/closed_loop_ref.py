"""Shared helpers: a fixed-gain state-feedback controller and the Radau reference of a closed-loop run."""

from __future__ import annotations

import numpy as np
from scipy.integrate import solve_ivp

from ddhls_gym.physics import Plant, PlantParams
from ddhls_gym.physics import layout as L
from ddhls_gym.physics.reference import REFERENCE_STATE, held_coefficients, rhs

BIAS = 2 * np.pi


def frozen_thermal(params: PlantParams) -> PlantParams:
    """Same plant with thermal nodes of enormous capacity: temperatures stay put over a short run."""
    big = 1e15
    return params.replace(**{
        "thread_film.heat_capacity_j_k": big, "nut_bearings.heat_capacity_j_k": big,
        "supply.reservoir_heat_capacity_j_k": big, "screw_bearings.heat_capacity_j_k": big,
        "guide.heat_capacity_j_k": big, "nut_rolling.heat_capacity_j_k": big,
    })


def controller(state_row: np.ndarray, t: float, feed: float, params: PlantParams) -> np.ndarray:
    """Fixed-gain PD+I-free state feedback on the true state (zero-order hold at the control period)."""
    p = params.lead_ratio
    ramp = 0.2
    x_d = feed * (t - ramp / 2) if t > ramp else feed * t * t / (2 * ramp)
    v_d = feed if t > ramp else feed * t / ramp
    e_s = (x_d - p * state_row[L.S_PHI]) / p
    e_n = BIAS * t - state_row[L.S_THETA_N]
    ws = state_row[L.S_OMEGA_N] + state_row[L.S_OMEGA_R]
    tau_s = 30.0 * e_s + 0.5 * (BIAS + v_d / p - ws) + 0.03
    tau_n = 30.0 * e_n + 0.5 * (BIAS - state_row[L.S_OMEGA_N]) + 0.19
    return np.clip(np.array([tau_s / params.screw_motor.peak_torque_nm,
                             tau_n / params.nut_motor.peak_torque_nm]), -1, 1)


def run_pair(params: PlantParams, feed: float, duration: float, rtol: float = 1e-10):
    """Kernel and Radau closed loops from the same initial state; returns both table positions."""
    plant = Plant(params)
    plant.reset(omega_screw=BIAS, omega_nut=BIAS)
    ref_state = plant.state[0].copy()
    y = ref_state[list(REFERENCE_STATE)].copy()
    prm = plant.packed[0]
    dt = plant.dt
    steps = round(duration / dt)
    x_k = np.empty(steps)
    x_r = np.empty(steps)
    atol = np.array([1e-12, 1e-13, 1e-11, 1e-11, 1e-14, 1e-16, 1e-14, 1e-12, 1e-12])
    peak = np.array([params.screw_motor.peak_torque_nm, params.nut_motor.peak_torque_nm])
    for k in range(steps):
        t = k * dt
        u = controller(plant.state[0], t, feed, params)
        plant.step(u)
        x_k[k] = plant.table_position_m[0]
        ref_state[list(REFERENCE_STATE)] = y
        u_r = controller(ref_state, t, feed, params)
        coeffs = held_coefficients(prm, ref_state, 0.0)
        sol = solve_ivp(rhs, (t, t + dt), y, method="Radau", rtol=rtol, atol=atol,
                        args=(prm, tuple(u_r * peak), 0.0, coeffs))
        y = sol.y[:, -1]
        x_r[k] = prm[L.P_LEAD] * y[1]
    return x_k, x_r
