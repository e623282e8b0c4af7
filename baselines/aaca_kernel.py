"""AACA's per-step law compiled with numba (the same arithmetic as ``AACAController.act_reference``).

The residual environment runs AACA every step, so its cost adds to every training step; in plain
Python it is about 10 µs, compiled about 1 µs. The kernel transcribes the reference law expression
by expression (same operations, same order, no fast-math), and
``tests/baselines/test_aaca.py::test_compiled_law_equals_the_python_reference_bit_for_bit`` checks
that both give the same commands and states bit for bit.

State ``s`` (float64): ``S_CHI`` (2), ``S_C`` (2), ``S_J`` (2), ``S_D`` (2), ``S_FIRST``, then per
rolling component (bearings, guide, nut rolling) ``σ̂0, σ̂1, σ̂2, ẑ0, ẑ1`` from ``S_EST + 5k``.
Constants ``c``: see :func:`pack_constants`.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

__all__ = ["N_CONST", "N_STATE", "S_C", "S_CHI", "S_D", "S_EST", "S_FIRST", "S_J", "aaca_step"]

S_CHI, S_C, S_J, S_D, S_FIRST, S_EST = 0, 2, 4, 6, 8, 9
N_STATE = S_EST + 15
# constants
(C_P, C_DT, C_BIAS, C_LAM, C_TREF, C_C1, C_KI, C_BOUND, C_LEAK, C_GD, C_DUAL) = range(11)
C_PEAK, C_WC, C_C2, C_GC, C_CNOM, C_CLOW, C_CHIGH, C_GJ, C_JNOM, C_JLOW, C_JHIGH = range(11, 33, 2)
C_EST = 33
# per estimator, from C_EST + 19 k
E_S0, E_FC, E_FS, E_VS, E_DELTA, E_G, E_NOM, E_LOW, E_HIGH, E_K0, E_K1 = 0, 1, 2, 3, 4, 5, 8, 11, 14, 17, 18
N_EST_CONST = 19
N_CONST = C_EST + 3 * N_EST_CONST
_E, _V, _A = 100e-9, 10e-6, 1e-4  # observation scales (ddhls_gym.envs.core)


@njit(cache=True)
def _rate(c, b, v):  # pragma: no cover - compiled
    s = (abs(v) / c[b + E_VS]) ** c[b + E_DELTA]
    g = c[b + E_FC] + (c[b + E_FS] - c[b + E_FC]) * math.exp(-s) if s < 700.0 else c[b + E_FC]
    return c[b + E_S0] * abs(v) / g


@njit(cache=True)
def _start(s, c, k, v):  # pragma: no cover - compiled
    a = _rate(c, C_EST + N_EST_CONST * k, v)
    z = v / a if a > 0 else 0.0
    s[S_EST + 5 * k + 3] = z
    s[S_EST + 5 * k + 4] = z


@njit(cache=True)
def _force(s, k, v, a):  # pragma: no cover - compiled
    i = S_EST + 5 * k
    return s[i] * s[i + 3] + s[i + 1] * (v - a * s[i + 4]) + s[i + 2] * v


@njit(cache=True)
def _update(s, c, k, v, e2, a):  # pragma: no cover - compiled
    i, b = S_EST + 5 * k, C_EST + N_EST_CONST * k
    dt, leak = c[C_DT], c[C_LEAK]
    th0, th1, th2, z0, z1 = s[i], s[i + 1], s[i + 2], s[i + 3], s[i + 4]
    g, n, lo, hi = b + E_G, b + E_NOM, b + E_LOW, b + E_HIGH
    s[i] = min(c[hi], max(c[lo], th0 - (c[g] * z0 * e2 + leak * (th0 - c[n])) * dt))
    s[i + 1] = min(c[hi + 1], max(c[lo + 1], th1 - (c[g + 1] * (v - a * z1) * e2 + leak * (th1 - c[n + 1])) * dt))
    s[i + 2] = min(c[hi + 2], max(c[lo + 2], th2 - (c[g + 2] * v * e2 + leak * (th2 - c[n + 2])) * dt))
    x = a * dt
    phi = dt if x < 1e-12 else -math.expm1(-x) / a
    e = math.exp(-x)
    s[i + 3] = e * z0 + phi * (v - c[b + E_K0] * e2)
    s[i + 4] = e * z1 + phi * (v + c[b + E_K1] * a * e2)


@njit(cache=True)
def aaca_step(o, s, c, out):  # pragma: no cover - compiled
    """One control period of AACA: normalised commands into ``out`` (float32, 2); state ``s`` updated."""
    p, dt = c[C_P], c[C_DT]
    v_d, a_d = o[4] * _V, o[5] * _A
    e1_0, e1_1 = -o[0] * _E / p, -o[1] * _E / p
    de1_0, de1_1 = -o[2] * _V / p, -o[3] * _V / p
    w_s = c[C_BIAS] + v_d / p + de1_0
    w_n = c[C_BIAS] + de1_1
    w_r = w_s - w_n
    v = p * w_r
    f_nut = math.exp(-c[C_LAM] * (o[19] * 10.0 + 20.0 - c[C_TREF]))
    f_hb = math.exp(-c[C_LAM] * (o[20] * 10.0 + 20.0 - c[C_TREF]))
    first = s[S_FIRST] != 0.0
    if first:
        _start(s, c, 0, w_s)
        _start(s, c, 1, v)
        _start(s, c, 2, w_n)
    c1, ki = c[C_C1], c[C_KI]
    s[S_CHI] += dt * e1_0
    s[S_CHI + 1] += dt * e1_1
    e2_0 = de1_0 + c1 * e1_0 + ki * s[S_CHI]
    e2_1 = de1_1 + c1 * e1_1 + ki * s[S_CHI + 1]
    da_0 = a_d / p - c1 * de1_0 - ki * e1_0
    da_1 = 0.0 - c1 * de1_1 - ki * e1_1
    a_bs = _rate(c, C_EST, w_s)
    a_g = _rate(c, C_EST + N_EST_CONST, v)
    a_bn = _rate(c, C_EST + 2 * N_EST_CONST, w_n)
    f_g = _force(s, 1, v, a_g)
    film = s[S_C] * f_nut * w_r
    fr_0 = _force(s, 0, w_s, a_bs) + p * f_g + film
    fr_1 = _force(s, 2, w_n, a_bn) + s[S_C + 1] * f_hb * w_n - film - p * f_g
    bound = c[C_BOUND]
    if first:
        s[S_D] = min(bound, max(-bound, o[21] * c[C_PEAK] - fr_0))
        s[S_D + 1] = min(bound, max(-bound, o[22] * c[C_PEAK + 1] - fr_1))
        s[S_FIRST] = 0.0
    tau_0 = s[S_J] * da_0 + fr_0 + s[S_D] - c[C_WC] * e1_0 - c[C_C2] * e2_0
    tau_1 = s[S_J + 1] * da_1 + fr_1 + s[S_D + 1] - c[C_WC + 1] * e1_1 - c[C_C2 + 1] * e2_1
    _update(s, c, 0, w_s, e2_0, a_bs)
    _update(s, c, 1, v, p * (e2_0 - e2_1), a_g)
    _update(s, c, 2, w_n, e2_1, a_bn)
    leak = c[C_LEAK]
    yc_0 = f_nut * w_r * (e2_0 - e2_1)
    yc_1 = f_hb * w_n * e2_1
    for k in range(2):
        e2k = e2_0 if k == 0 else e2_1
        dak = da_0 if k == 0 else da_1
        yck = yc_0 if k == 0 else yc_1
        ch = s[S_C + k]
        step_c = (c[C_GC + k] * yck + leak * (ch - c[C_CNOM + k])) * dt
        s[S_C + k] = min(c[C_CHIGH + k], max(c[C_CLOW + k], ch - step_c))
        jh = s[S_J + k]
        step_j = (c[C_GJ + k] * dak * e2k + leak * (jh - c[C_JNOM + k])) * dt
        s[S_J + k] = min(c[C_JHIGH + k], max(c[C_JLOW + k], jh - step_j))
        s[S_D + k] = min(bound, max(-bound, s[S_D + k] - c[C_GD] * e2k * dt))
    if c[C_DUAL] == 0.0:
        tau_1 = 0.0
    out[0] = min(1.0, max(-1.0, tau_0 / c[C_PEAK]))
    out[1] = min(1.0, max(-1.0, tau_1 / c[C_PEAK + 1]))


def pack_constants(ctrl) -> np.ndarray:
    """The constants of an ``AACAController`` in the kernel's layout."""
    c = np.zeros(N_CONST)
    c[[C_P, C_DT, C_BIAS, C_LAM, C_TREF, C_C1, C_KI, C_BOUND, C_LEAK, C_GD, C_DUAL]] = [
        ctrl.p, ctrl.dt, ctrl.bias, ctrl.lam, ctrl.t_ref, ctrl.c1, ctrl.ki, ctrl.gains.disturbance_bound_nm,
        ctrl.gains.leakage_per_s, ctrl.gamma_d, 1.0 if ctrl.dual else 0.0]
    for off, pair in ((C_PEAK, ctrl._peak), (C_WC, ctrl._wc), (C_C2, ctrl._c2), (C_GC, ctrl._gamma_c),
                      (C_CNOM, ctrl._c_nom), (C_CLOW, ctrl._c_low), (C_CHIGH, ctrl._c_high), (C_GJ, ctrl._gamma_j),
                      (C_JNOM, ctrl._j_nom), (C_JLOW, ctrl._j_low), (C_JHIGH, ctrl._j_high)):
        c[off:off + 2] = pair
    for k, est in enumerate((ctrl.bearings, ctrl.guide, ctrl.nut_rolling)):
        b = C_EST + N_EST_CONST * k
        c[b + E_S0], c[b + E_FC], c[b + E_FS], c[b + E_VS], c[b + E_DELTA] = (
            est.sigma0_nom, est._fc, est._fs, est._vs, est._delta)
        c[b + E_G:b + E_G + 3] = est.gamma
        c[b + E_NOM:b + E_NOM + 3] = est._nom
        c[b + E_LOW:b + E_LOW + 3] = est.low
        c[b + E_HIGH:b + E_HIGH + 3] = est.high
        c[b + E_K0], c[b + E_K1] = est.k0, est.k1
        if est.leak != ctrl.gains.leakage_per_s or est.dt != ctrl.dt:  # pragma: no cover - by construction
            raise ValueError("estimator leakage/period differ from the controller's")
    return c
