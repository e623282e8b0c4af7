"""Verification of the integrator against a tight Radau integration (``ddhls-gym verify``).

A fixed-gain state-feedback controller (zero-order hold at the control period) closes the loop around
two integrations started from the same state: the kernel, and ``scipy.integrate.solve_ivp(Radau)`` of
the continuous-time model in :mod:`ddhls_gym.physics.reference` over each held interval. Thermal nodes
are frozen (enormous heat capacity) so both integrate the same equations. scipy is imported lazily: it
is a test/verification dependency, not a runtime one.
"""

from __future__ import annotations

import numpy as np

from ddhls_gym.physics import Plant, PlantParams
from ddhls_gym.physics import layout as L
from ddhls_gym.physics.drivetrain import spring_and_damper
from ddhls_gym.physics.reference import (
    COMPLIANT_STATE,
    REFERENCE_STATE,
    advance_contact_ages,
    held_coefficients,
    realised_torques,
    rhs,
    rhs_compliant,
    with_dwell,
)

__all__ = ["accuracy_table", "continuous_commands", "controller", "convergence_orders", "frozen_thermal", "run_kernel",
           "run_pair"]

BIAS = 2 * np.pi


def frozen_thermal(params: PlantParams) -> PlantParams:
    """Same plant with thermal nodes of enormous capacity: temperatures stay put over a short run."""
    big = 1e15
    return params.replace(**{
        "thread_film.heat_capacity_j_k": big, "nut_bearings.heat_capacity_j_k": big,
        "supply.reservoir_heat_capacity_j_k": big, "screw_bearings.heat_capacity_j_k": big,
        "guide.heat_capacity_j_k": big, "nut_rolling.heat_capacity_j_k": big,
        "screw_motor_bearings.heat_capacity_j_k": big, "nut_motor_bearings.heat_capacity_j_k": big,
    })


def continuous_commands(params: PlantParams) -> PlantParams:
    """Same plant with the drives' torque resolution and noises off.

    A quantised command is a discontinuous map of the state: a sub-picometre difference between two
    integrations flips a quantum now and then and the trajectories part by nanometres, which says
    nothing about the integrator. The comparisons therefore run with continuous commands and without
    the drive's noises (the dead zone and the current-sensor ripple, both smooth, stay).
    """
    return params.replace(**{"screw_motor.torque_resolution_n_m": 0.0, "nut_motor.torque_resolution_n_m": 0.0,
                             "screw_motor.current_noise_n_m": 0.0, "nut_motor.current_noise_n_m": 0.0,
                             "drive.torque_interface": "ideal"})


def controller(state_row: np.ndarray, t: float, feed: float, params: PlantParams) -> np.ndarray:
    """Fixed-gain PD state feedback on the true state, with constant friction feed-forward."""
    p = params.lead_ratio
    ramp = 0.2
    x_d = feed * (t - ramp / 2) if t > ramp else feed * t * t / (2 * ramp)
    v_d = feed if t > ramp else feed * t / ramp
    e_s = (x_d - (p * state_row[L.S_PHI] - state_row[L.S_DEFL])) / p
    e_n = BIAS * t - state_row[L.S_THETA_N]
    ws = state_row[L.S_OMEGA_N] + state_row[L.S_OMEGA_R]
    tau_s = 30.0 * e_s + 0.5 * (BIAS + v_d / p - ws) + 0.03
    tau_n = 30.0 * e_n + 0.5 * (BIAS - state_row[L.S_OMEGA_N]) + 0.19
    return np.clip(np.array([tau_s / params.screw_motor.peak_torque_n_m,
                             tau_n / params.nut_motor.peak_torque_n_m]), -1, 1)


def run_pair(params: PlantParams, feed: float, duration: float, rtol: float = 1e-9
             ) -> tuple[np.ndarray, np.ndarray]:
    """Kernel and Radau closed loops from the same initial state; returns both table positions [m].

    The rigid drive train is integrated as :func:`~ddhls_gym.physics.reference.rhs`, the compliant
    one as :func:`~ddhls_gym.physics.reference.rhs_compliant` (Newton's laws, not the kernel's matrices).
    """
    from scipy.integrate import solve_ivp

    plant = Plant(params)
    plant.reset(omega_screw=BIAS, omega_nut=BIAS)
    ref_state = plant.state[0].copy()
    compliant = plant.compliant
    slots = list(COMPLIANT_STATE if compliant else REFERENCE_STATE)
    y = ref_state[slots].copy()
    prm = plant.packed[0]
    dt = plant.dt
    steps = round(duration / dt)
    x_k = np.empty(steps)
    x_r = np.empty(steps)
    if compliant:
        tr = params.transmission
        masses = (tr.screw_inertia_kg_m2, tr.nut_inertia_kg_m2, tr.table_mass_kg, *spring_and_damper(params))
        atol = np.array([1e-12, 1e-13, 1e-16, 1e-11, 1e-11, 1e-13, 1e-14, 1e-16, 1e-14, 1e-12, 1e-12, 1e-14, 1e-14])
        fun, extra = rhs_compliant, (masses,)
    else:
        atol = np.array([1e-12, 1e-13, 1e-11, 1e-11, 1e-14, 1e-16, 1e-14, 1e-12, 1e-12])
        fun, extra = rhs, ()
    queue = [row.copy() for row in plant.command_queue[0]]  # the commands in flight (computation delay)
    for k in range(steps):
        t = k * dt
        u = controller(plant.state[0], t, feed, params)
        plant.step(u)
        x_k[k] = plant.table_position_m[0]
        ref_state[slots] = y
        u_r = controller(ref_state, t, feed, params)
        if queue:
            queue.append(u_r)
            u_r = queue.pop(0)
        coeffs = with_dwell(prm, held_coefficients(prm, ref_state, 0.0), ref_state)
        sol = solve_ivp(fun, (t, t + dt), y, method="Radau", rtol=rtol, atol=atol,
                        args=(prm, *extra, realised_torques(prm, u_r, ref_state), 0.0, coeffs))
        y1 = sol.y[:, -1]
        d_th, d_phi = y1[0] - y[0], y1[1] - y[1]
        d_x = prm[L.P_LEAD] * d_phi - ((y1[2] - y[2]) if compliant else 0.0)
        advance_contact_ages(prm, ref_state, (d_th + d_phi, d_x, d_th), dt)
        y = y1
        growth = prm[L.P_GROWTH] * (ref_state[L.S_T_NUT] - prm[L.P_GROWTH_T0])
        x_r[k] = prm[L.P_LEAD] * y[1] - (y[2] if compliant else 0.0) + growth
    return x_k, x_r


def run_kernel(params: PlantParams, feed: float, duration: float) -> np.ndarray:
    """Table positions [m] of the kernel's closed loop alone."""
    plant = Plant(params)
    plant.reset(omega_screw=BIAS, omega_nut=BIAS)
    xs = np.empty(round(duration / plant.dt))
    for k in range(len(xs)):
        plant.step(controller(plant.state[0], k * plant.dt, feed, params))
        xs[k] = plant.table_position_m[0]
    return xs


def accuracy_table(feeds: tuple[float, ...] = (100e-9, 1e-6, 10e-6), duration: float = 2.0,
                   substeps: tuple[int, ...] = (8,), rtol: float = 1e-9,
                   params: PlantParams | None = None) -> list[dict[str, float]]:
    """RMS and max kernel-vs-Radau table-position difference [nm] per feed and sub-step count.

    ``params`` (default: the default plant) with its thermal nodes frozen and continuous commands.
    """
    base = continuous_commands(frozen_thermal(params or PlantParams()))
    rows = []
    for n in substeps:
        prm = base.replace(**{"integrator.substeps": n})
        for feed in feeds:
            x_k, x_r = run_pair(prm, feed, duration, rtol=rtol)
            diff = x_k - x_r
            rows.append({"substeps": n, "feed_m_s": feed, "rms_diff_nm": float(np.sqrt(np.mean(diff**2)) * 1e9),
                         "max_diff_nm": float(np.max(np.abs(diff)) * 1e9)})
    return rows


def convergence_orders(feed: float = 1e-6, duration: float = 0.5, substeps: tuple[int, ...] = (2, 4, 8),
                       reference_substeps: int = 128, params: PlantParams | None = None
                       ) -> tuple[list[float], list[float]]:
    """Self-convergence: RMS errors [m] against ``reference_substeps`` and the observed orders."""
    base = continuous_commands(frozen_thermal(params or PlantParams()))
    ref = run_kernel(base.replace(**{"integrator.substeps": reference_substeps}), feed, duration)
    errors = [float(np.sqrt(np.mean((run_kernel(base.replace(**{"integrator.substeps": n}), feed, duration)
                                     - ref) ** 2))) for n in substeps]
    orders = [float(np.log2(a / b) * np.log(2) / np.log(n2 / n1))
              for a, b, n1, n2 in zip(errors[:-1], errors[1:], substeps[:-1], substeps[1:], strict=True)]
    return errors, orders
