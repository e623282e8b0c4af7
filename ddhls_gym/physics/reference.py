"""Continuous-time right-hand side of the plant, written plainly for reference integration.

This is the model the kernel discretises, stated as an ODE ``dy/dt = f(t, y)``
over one control period with the torque commands, the external force and the
temperatures held (the thermal nodes step at the control rate in the kernel,
and their time constants are ≥ 100 periods). A test integrates it with
``scipy.integrate.solve_ivp(method="Radau", rtol=1e-9)`` and compares with the
kernel. It reads the same packed parameter row as the kernel, so both run the
same equations with the same constants.

State ``y``: ``[θ_n, φ, ω_n, ω_r, z_bs, z_g, z_bn, T_m,s, T_m,n]``.
"""

from __future__ import annotations

import math

import numpy as np

from ddhls_gym.physics import layout as L

__all__ = ["COMPLIANT_STATE", "REFERENCE_STATE", "advance_contact_ages", "held_coefficients", "realised_torques",
           "rhs", "rhs_compliant", "with_dwell"]

#: Plant-state indices making up the reference state vector.
REFERENCE_STATE = (L.S_THETA_N, L.S_PHI, L.S_OMEGA_N, L.S_OMEGA_R, L.S_Z_BS, L.S_Z_G, L.S_Z_BN, L.S_TM_S,
                   L.S_TM_N)


def _viscosity(prm: np.ndarray, temp: float) -> float:
    if prm[L.P_LAW] == 0.0:
        return prm[L.P_MU_REF] * math.exp(-prm[L.P_LAMBDA] * (temp - prm[L.P_T_REF]))
    nu = 10.0 ** (10.0 ** (prm[L.P_WA] - prm[L.P_WB] * math.log10(temp + 273.15))) - 0.7
    return prm[L.P_RHO] * nu * 1e-6


def _factors(prm: np.ndarray, off: int, temp: float, load: float) -> tuple[float, float, float]:
    dtemp = temp - prm[off + L.L_T0]
    scale = math.exp(-prm[off + L.L_KAPPA] * dtemp) * (load + prm[off + L.L_NPRE]) / (
        prm[off + L.L_N0] + prm[off + L.L_NPRE])
    return prm[off + L.L_FC] * scale, prm[off + L.L_FS] * scale, prm[off + L.L_SIG2] * math.exp(
        -prm[off + L.L_LAMG] * dtemp)


def held_coefficients(prm: np.ndarray, state: np.ndarray, table_force_n: float) -> dict[str, float]:
    """Coefficients held over a control period: viscous coefficients and Stribeck levels at the current T."""
    c = {
        "c_nut": prm[L.P_G_NUT] * _viscosity(prm, state[L.S_T_NUT]),
        "c_hb": prm[L.P_G_HB] * _viscosity(prm, state[L.S_T_HB]),
    }
    for name, off, temp, load in (("bs", L.P_LUGRE_BS, state[L.S_T_BS], abs(table_force_n)),
                                  ("g", L.P_LUGRE_G, state[L.S_T_G], prm[L.P_NORMAL_LOAD]),
                                  ("bn", L.P_LUGRE_BN, state[L.S_T_BN], 0.0),
                                  ("ms", L.P_LUGRE_MS, state[L.S_T_MS], 0.0),
                                  ("mn", L.P_LUGRE_MN, state[L.S_T_MN], 0.0)):
        c[f"fc_{name}"], c[f"fs_{name}"], c[f"s2_{name}"] = _factors(prm, off, temp, load)
    return c


def realised_torques(prm: np.ndarray, commands: np.ndarray, state: np.ndarray | None = None
                     ) -> tuple[float, float]:
    """Torques [N·m] the current loops track for normalised ``commands``.

    Saturation, resolution, dead zone and, given the plant's ``state`` at the start of the step, the
    current-sensor ripple at the step's mid-point electrical angle (docs/physics.md §13). The drive's
    noises (analog input, current loop) are not modelled here: comparisons run with them off.
    """
    out = []
    angles = (0.0, 0.0, 0.0, 0.0) if state is None else (
        state[L.S_THETA_N] + state[L.S_PHI], state[L.S_OMEGA_N] + state[L.S_OMEGA_R], state[L.S_THETA_N],
        state[L.S_OMEGA_N])
    for off, u, theta, omega in ((L.P_MOTOR_S, commands[0], angles[0], angles[1]),
                                 (L.P_MOTOR_N, commands[1], angles[2], angles[3])):
        c = min(1.0, max(-1.0, float(u))) * prm[off + L.M_TPEAK]
        if prm[off + L.M_TRES] != 0.0:
            c = prm[off + L.M_TRES] * math.floor(c / prm[off + L.M_TRES] + 0.5)
        if prm[off + L.M_DEADB] != 0.0:
            c *= 1.0 - math.exp(-(c / prm[off + L.M_DEADB]) ** 2)
        if prm[off + L.M_CUR] != 0.0 and state is not None:
            theta_e = prm[off + L.M_POLES] * (theta + 0.5 * prm[L.P_DT] * omega)
            c += c * prm[off + L.M_GAIN_A] * math.sin(2.0 * theta_e + prm[off + L.M_GAIN_PH])
            c += prm[off + L.M_OFF_A] * math.sin(theta_e + prm[off + L.M_OFF_PH])
        out.append(c)
    if prm[L.P_DUAL] == 0.0:
        out[1] = 0.0
    return out[0], out[1]


def with_dwell(prm: np.ndarray, coeffs: dict[str, float], state: np.ndarray) -> dict[str, float]:
    """``coeffs`` with each rolling component's static level raised by its contact age (rising static friction)."""
    if prm[L.P_DWELL] == 0.0:
        return coeffs
    out = dict(coeffs)
    for name, off, slot in (("bs", L.P_LUGRE_BS, L.S_AGE_BS), ("g", L.P_LUGRE_G, L.S_AGE_G),
                            ("bn", L.P_LUGRE_BN, L.S_AGE_BN)):
        r1, age = prm[off + L.L_DW_R1], state[slot]
        if r1 != 0.0:
            out[f"fs_{name}"] *= 1.0 + r1 * age / (age + prm[off + L.L_DW_GAMMA])
    return out


def advance_contact_ages(prm: np.ndarray, state: np.ndarray, displacements: tuple[float, float, float],
                         dt: float) -> None:
    """Contact ages after a period with the given displacements (screw, table, nut), in place (docs §7)."""
    if prm[L.P_DWELL] == 0.0:
        return
    for off, slot, disp in zip((L.P_LUGRE_BS, L.P_LUGRE_G, L.P_LUGRE_BN), (L.S_AGE_BS, L.S_AGE_G, L.S_AGE_BN),
                               displacements, strict=True):
        if prm[off + L.L_DW_R1] == 0.0:
            continue
        slip = abs(disp)
        if slip / prm[off + L.L_VS] < dt:
            state[slot] += dt
        else:
            x = slip * prm[off + L.L_INV_DC]
            state[slot] = state[slot] * math.exp(-x) + dt * (-math.expm1(-x) / x)


def _lugre(prm: np.ndarray, off: int, z: float, v: float, fc: float, fs: float, s2: float) -> tuple[float, float]:
    r = abs(v) / prm[off + L.L_VS]
    g = fc + (fs - fc) * math.exp(-(r ** prm[off + L.L_DELTA]))
    zdot = v - prm[off + L.L_SIG0] * abs(v) * z / g
    return zdot, prm[off + L.L_SIG0] * z + prm[off + L.L_SIG1] * zdot + s2 * v


def _torque(prm: np.ndarray, off: int, tm: float, theta: float) -> float:
    s = math.sin(prm[off + L.M_COG_K] * theta + prm[off + L.M_COG_PH])
    rip = s if prm[off + L.M_RIP_K] == 0.0 else math.sin(prm[off + L.M_RIP_K] * theta + prm[off + L.M_RIP_PH])
    return tm * (1.0 + prm[off + L.M_RIP] * rip) + prm[off + L.M_COG_A] * s


def rhs(t: float, y: np.ndarray, prm: np.ndarray, commands: tuple[float, float], table_force_n: float,
        coeffs: dict[str, float]) -> np.ndarray:
    """dy/dt at time ``t`` [s] for saturated torque ``commands`` [N·m] held over the period."""
    th_n, phi, w_n, w_r, z_bs, z_g, z_bn, tm_s, tm_n = y
    p = prm[L.P_LEAD]
    dual = prm[L.P_DUAL] != 0.0
    f_table = table_force_n - prm[L.P_MASS] * prm[L.P_VIB_A] * math.sin(prm[L.P_VIB_W] * t)
    w_s = w_n + w_r
    dz_bs, f_bs = _lugre(prm, L.P_LUGRE_BS, z_bs, w_s, coeffs["fc_bs"], coeffs["fs_bs"], coeffs["s2_bs"])
    dz_g, f_g = _lugre(prm, L.P_LUGRE_G, z_g, p * w_r, coeffs["fc_g"], coeffs["fs_g"], coeffs["s2_g"])
    tau_lag = [-prm[L.P_H] / math.log(prm[off + L.M_LAG_E]) for off in (L.P_MOTOR_S, L.P_MOTOR_N)]
    tau_s = _torque(prm, L.P_MOTOR_S, tm_s, th_n + phi)
    f_nut = coeffs["c_nut"] * w_r
    q_s = tau_s - f_bs - f_nut - p * (f_g - f_table)
    dtm_s = (commands[0] - tm_s) / tau_lag[0]
    if dual:
        dz_bn, f_bn = _lugre(prm, L.P_LUGRE_BN, z_bn, w_n, coeffs["fc_bn"], coeffs["fs_bn"], coeffs["s2_bn"])
        tau_n = _torque(prm, L.P_MOTOR_N, tm_n, th_n)
        q_n = tau_n - coeffs["c_hb"] * w_n - f_bn + f_nut + p * (f_g - f_table)
        a_n = prm[L.P_A_NS] * q_s + prm[L.P_A_NN] * q_n
        a_r = prm[L.P_A_RS] * q_s + prm[L.P_A_RN] * q_n
        dtm_n = (commands[1] - tm_n) / tau_lag[1]
    else:
        dz_bn, a_n, dtm_n = 0.0, 0.0, 0.0
        a_r = prm[L.P_SINGLE_INV] * q_s
    return np.array([w_n, w_r, a_n, a_r, dz_bs, dz_g, dz_bn, dtm_s, dtm_n])


#: Plant-state indices of the compliant model's reference state vector.
COMPLIANT_STATE = (L.S_THETA_N, L.S_PHI, L.S_DEFL, L.S_OMEGA_N, L.S_OMEGA_R, L.S_DEFL_RATE, L.S_Z_BS, L.S_Z_G,
                   L.S_Z_BN, L.S_TM_S, L.S_TM_N, L.S_Z_MS, L.S_Z_MN)


def rhs_compliant(t: float, y: np.ndarray, prm: np.ndarray, masses: tuple[float, float, float, float, float],
                  commands: tuple[float, float], table_force_n: float, coeffs: dict[str, float]) -> np.ndarray:
    """dy/dt of the compliant drive train, written from Newton's laws in ``q = (θ_s, θ_n, x)``.

    ``y = [θ_n, φ, δ, ω_n, ω_r, δ̇, z_bs, z_g, z_bn, T_m,s, T_m,n]``; ``masses = (J_s, J_n, m, k, c)``.
    The spring force ``F = k δ + c δ̇`` (``δ = p φ − x``) pushes the table and loads the shafts with
    ``∓ p F``; the guide slides at the table speed ``p ω_r − δ̇``. Independent of the kernel's
    matrices (:mod:`ddhls_gym.physics.drivetrain`), which discretise the same equations.
    """
    th_n, phi, defl, w_n, w_r, defl_rate, z_bs, z_g, z_bn, tm_s, tm_n, z_ms, z_mn = y
    js, jn, m, k, c = masses
    p = prm[L.P_LEAD]
    dual = prm[L.P_DUAL] != 0.0
    f_table = table_force_n - prm[L.P_MASS] * prm[L.P_VIB_A] * math.sin(prm[L.P_VIB_W] * t)
    w_s = w_n + w_r
    v = p * w_r - defl_rate
    dz_bs, f_bs = _lugre(prm, L.P_LUGRE_BS, z_bs, w_s, coeffs["fc_bs"], coeffs["fs_bs"], coeffs["s2_bs"])
    dz_g, f_g = _lugre(prm, L.P_LUGRE_G, z_g, v, coeffs["fc_g"], coeffs["fs_g"], coeffs["s2_g"])
    tau_lag = [-prm[L.P_H] / math.log(prm[off + L.M_LAG_E]) for off in (L.P_MOTOR_S, L.P_MOTOR_N)]
    spring = k * defl + c * defl_rate
    f_nut = coeffs["c_nut"] * w_r
    dz_ms = dz_mn = f_ms = f_mn = 0.0
    if prm[L.P_MBF_S] != 0.0:  # the screw motor's own bearings and seal
        dz_ms, f_ms = _lugre(prm, L.P_LUGRE_MS, z_ms, w_s, coeffs["fc_ms"], coeffs["fs_ms"], coeffs["s2_ms"])
    if prm[L.P_MBF_N] != 0.0:
        dz_mn, f_mn = _lugre(prm, L.P_LUGRE_MN, z_mn, w_n, coeffs["fc_mn"], coeffs["fs_mn"], coeffs["s2_mn"])
    acc_s = (_torque(prm, L.P_MOTOR_S, tm_s, th_n + phi) - f_bs - f_ms - f_nut - p * spring) / js
    acc_x = (f_table - f_g + spring) / m
    dtm_s = (commands[0] - tm_s) / tau_lag[0]
    if dual:
        dz_bn, f_bn = _lugre(prm, L.P_LUGRE_BN, z_bn, w_n, coeffs["fc_bn"], coeffs["fs_bn"], coeffs["s2_bn"])
        acc_n = (_torque(prm, L.P_MOTOR_N, tm_n, th_n) - coeffs["c_hb"] * w_n - f_bn - f_mn + f_nut
                 + p * spring) / jn
        dtm_n = (commands[1] - tm_n) / tau_lag[1]
    else:
        dz_bn, acc_n, dtm_n = 0.0, 0.0, 0.0
    acc_r = acc_s - acc_n
    return np.array([w_n, w_r, defl_rate, acc_n, acc_r, p * acc_r - acc_x, dz_bs, dz_g, dz_bn, dtm_s, dtm_n, dz_ms,
                     dz_mn])
