"""AACA's per-step law compiled with numba (the same arithmetic as ``AACAController.act_reference``).

The residual environment runs AACA every step, so its cost adds to every training step; in plain
Python it is about 10 µs, compiled about 1 µs. The kernel transcribes the reference law expression
by expression (same operations, same order, no fast-math; one shortcut: a Stribeck exponent of 1 skips
``pow``, since ``x ** 1.0`` is ``x`` itself in a libm whose ``pow`` is accurate to about half an ulp, as
glibc's is, at most 0.52 ulp), and
``tests/baselines/test_aaca.py::test_compiled_law_equals_the_python_reference_bit_for_bit`` checks
that both give the same commands and states bit for bit.

State ``s`` (float64): ``S_CHI`` (2), ``S_C`` (2), ``S_J`` (2), ``S_D`` (2), ``S_FIRST``, then per
rolling component (bearings, guide, nut rolling) ``σ̂0, σ̂1, σ̂2, ẑ0, ẑ1`` from ``S_EST + 5k``, then
the screw-shaft identifier (:func:`identify`) from ``S_ID``: its steps, informative samples,
filter states (``N_ID_SIG`` signals × 2 stages), estimates (``N_ID``) and covariance (``N_ID²``);
then the optional cogging compensation's four coefficients from ``S_CC`` and its noise gate from ``S_CCG`` (the
shafts' accumulated angles, then ``GATE_BANDS`` numbers per shaft), then scratch space.
Constants ``c``: see :func:`pack_constants`.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ddhls_gym.physics.bias_schedule import SCHEDULE_SIZE, bias_at, bias_rate_at, pack_schedule
from ddhls_gym.task.noise_gate import GATE_BANDS, gate_weight
from ddhls_gym.task.observation import (
    ACCEL_SCALE_M_S2,
    ERROR_SCALE_M,
    SPEED_SCALE_M_S,
    TEMPERATURE_OFFSET_C,
    TEMPERATURE_SCALE_K,
    Obs,
)

__all__ = ["N_CONST", "N_ID", "N_STATE", "S_C", "S_CHI", "S_D", "S_EST", "S_FIRST", "S_ID_COUNT", "S_ID_THETA", "S_J",
           "aaca_step", "aaca_step_rows", "aaca_step_rows_shared", "identify"]

S_CHI, S_C, S_J, S_D, S_FIRST, S_EST = 0, 2, 4, 6, 8, 9
# identifier: estimates (J_s, c_film, guide scale, offset, cogging sin, cogging cos) of the screw-shaft balance
N_ID = 6
N_ID_SIG = 6  # filtered signals: torque − bearing model, ω_s, f·ω_r, p·F̂_g, sin ψ_s, cos ψ_s
S_ID = S_EST + 15
S_ID_STEPS, S_ID_COUNT, S_ID_FILT = S_ID, S_ID + 1, S_ID + 2
S_ID_THETA = S_ID_FILT + 2 * N_ID_SIG
S_ID_P = S_ID_THETA + N_ID
# cogging compensation (optional): (sin, cos) coefficients of the screw's and the nut's cogging estimate
S_CC = S_ID_P + N_ID * N_ID
# its noise gate (``ddhls_gym.task.noise_gate``): the accumulated screw and nut angles, then each shaft's bands
S_CCG = S_CC + 4
S_CCG_BANDS = S_CCG + 2
S_SCRATCH = S_CCG_BANDS + 2 * GATE_BANDS  # the identifier's regressor and P·φ (work space, no allocation per step)
S_K = S_SCRATCH + 2 * N_ID  # control periods since reset (the time of a bias schedule)
N_STATE = S_K + 1
# constants
(C_P, C_DT, C_BIAS, C_LAM, C_TREF, C_C1, C_KI, C_BOUND, C_LEAK, C_GD, C_DUAL) = range(11)
C_PEAK, C_WC, C_C2, C_GC, C_CNOM, C_CLOW, C_CHIGH, C_GJ, C_JNOM, C_JLOW, C_JHIGH = range(11, 33, 2)
C_EST = 33
# per estimator, from C_EST + 19 k
E_S0, E_FC, E_FS, E_VS, E_DELTA, E_G, E_NOM, E_LOW, E_HIGH, E_K0, E_K1 = 0, 1, 2, 3, 4, 5, 8, 11, 14, 17, 18
N_EST_CONST = 19
C_ID = C_EST + 3 * N_EST_CONST
# identifier constants: on/off, filter pole e^{−λdt}, λ, gate [N·m], samples before use, settling steps,
# noise variance [N·m²], forgetting factor, bearing Coulomb [N·m], bearing σ2; then scales, lows, highs
(I_ON, I_A, I_LAMBDA, I_GATE, I_MIN, I_SETTLE, I_R0, I_FORGET, I_FC_BS, I_S2_BS) = range(10)
I_SCALE, I_LOW, I_HIGH = 10, 10 + N_ID, 10 + 2 * N_ID
N_ID_CONST = 10 + 3 * N_ID
C_CC_ON = C_ID + N_ID_CONST  # cogging compensation on/off, then its gain per shaft
C_CC_GAIN = C_CC_ON + 1
C_CC_LEAD = C_CC_GAIN + 2  # rotation of the feedforward's regressor per rad/s of shaft speed, per shaft
C_CC_N = C_CC_LEAD + 2  # cogging periods per revolution, per shaft
C_CC_TAU = C_CC_N + 2  # the loop's lag [s] in the update's phase (< 0: no phase)
C_CC_WMAX = C_CC_TAU + 1  # the cogging law adapts only below this cogging frequency [rad/s]
C_CC_GATE = C_CC_WMAX + 1  # the noise gate's low-pass coefficient 1 − e^{−dt/τ} (0: no gate), then its margin
C_CC_MARGIN = C_CC_GATE + 1
C_CC_OFFSET = C_CC_MARGIN + 1  # the noise band's order above the cogging's
C_CC_WSEP = C_CC_OFFSET + 1  # the slowest shaft speed [rad/s] at which the gate's two bands separate
C_SCHED = C_CC_WSEP + 1  # the packed bias schedule (``ddhls_gym.physics.bias_schedule``; 0 knots: constant bias)
N_CONST = C_SCHED + SCHEDULE_SIZE


@njit(cache=True, _nrt=False)
def _loop_phase(w, j, c1, ki, c2, wc, tau):  # pragma: no cover - compiled
    if w == 0.0:
        return 1.0, 0.0
    nr, ni = c1, w - ki / w
    cr, sr = math.cos(w * tau), -math.sin(w * tau)
    fr, fi = c2 * nr + wc, c2 * ni
    dr = -j * w * w + (cr * fr - sr * fi)
    di = cr * fi + sr * fr
    qr, qi = nr * dr + ni * di, ni * dr - nr * di
    m = math.sqrt(qr * qr + qi * qi)
    return qr / m, qi / m


# The helpers below are inlined into the step: called with literal indices, each would otherwise compile once per
# index.
@njit(cache=True, _nrt=False, inline="always")
def _ahead(s, c, phi):  # pragma: no cover - compiled
    if phi == 0.0:
        return s, c
    cp, sp = math.cos(phi), math.sin(phi)
    return s * cp + c * sp, c * cp - s * sp


@njit(cache=True, _nrt=False, inline="always")
def _rate(c, b, v):  # pragma: no cover - compiled
    s, delta = abs(v) / c[b + E_VS], c[b + E_DELTA]
    if delta != 1.0:  # the usual Stribeck exponent 1 skips the call: pow(x, 1) is x, the representable exact value
        s = s ** delta
    g = c[b + E_FC] + (c[b + E_FS] - c[b + E_FC]) * math.exp(-s) if s < 700.0 else c[b + E_FC]
    return c[b + E_S0] * abs(v) / g


@njit(cache=True, _nrt=False, inline="always")
def _start(s, c, k, v):  # pragma: no cover - compiled
    a = _rate(c, C_EST + N_EST_CONST * k, v)
    z = v / a if a > 0 else 0.0
    s[S_EST + 5 * k + 3] = z
    s[S_EST + 5 * k + 4] = z


@njit(cache=True, _nrt=False, inline="always")
def _force(s, k, v, a):  # pragma: no cover - compiled
    i = S_EST + 5 * k
    return s[i] * s[i + 3] + s[i + 1] * (v - a * s[i + 4]) + s[i + 2] * v


@njit(cache=True, _nrt=False, inline="always")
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


@njit(cache=True, _nrt=False, inline="always")
def _lowpass(s, i, u, a, lam, first):  # pragma: no cover - compiled
    """Two first-order stages (pole ``a`` = e^{−λdt}) of signal ``i``: returns (output, its derivative)."""
    j = S_ID_FILT + 2 * i
    if first:
        s[j] = u
        s[j + 1] = u
    y1 = a * s[j] + (1.0 - a) * u
    y2 = a * s[j + 1] + (1.0 - a) * y1
    s[j] = y1
    s[j + 1] = y2
    return y2, lam * (y1 - y2)


@njit(cache=True, _nrt=False)
def identify(s, c, first, tau, w_s, yc, gf, sin_s, cos_s):  # pragma: no cover - compiled
    """One step of the screw-shaft identifier; returns True once its estimates are in use.

    Filtered torque balance (second-order low-pass H at ``λ``, the same on both sides):
    ``H[τ − F_bs⁰(ω_s)] = J_s H[ω̇_s] + c_film H[f ω_r] + k_g H[p F̂_g] + b + a_s H[sin ψ] + a_c H[cos ψ]``,
    with the bearings' steady friction ``F_bs⁰`` of the starting parameters. Recursive least squares
    with bounded-trace forgetting, updated only on samples whose modelled inertia and film torques
    exceed the gate (the informative ones), and projected into the bounds.
    """
    b = C_ID
    a, lam = c[b + I_A], c[b + I_LAMBDA]
    known = c[b + I_FC_BS] * (1.0 if w_s >= 0.0 else -1.0) + c[b + I_S2_BS] * w_s
    phi = s[S_SCRATCH:S_SCRATCH + N_ID]
    y, _ = _lowpass(s, 0, tau - known, a, lam, first)
    _, phi[0] = _lowpass(s, 1, w_s, a, lam, first)
    phi[1], _ = _lowpass(s, 2, yc, a, lam, first)
    phi[2], _ = _lowpass(s, 3, gf, a, lam, first)
    phi[3] = 1.0
    phi[4], _ = _lowpass(s, 4, sin_s, a, lam, first)
    phi[5], _ = _lowpass(s, 5, cos_s, a, lam, first)
    s[S_ID_STEPS] += 1.0
    th, pm = S_ID_THETA, S_ID_P
    informative = abs(c[b + I_SCALE] * phi[0]) + abs(c[b + I_SCALE + 1] * phi[1]) > c[b + I_GATE]
    if s[S_ID_STEPS] > c[b + I_SETTLE] and informative:
        e = y
        for i in range(N_ID):
            e -= phi[i] * s[th + i]
        pphi = s[S_SCRATCH + N_ID:S_SCRATCH + 2 * N_ID]
        den = c[b + I_R0]
        for i in range(N_ID):
            acc = 0.0
            for j in range(N_ID):
                acc += s[pm + N_ID * i + j] * phi[j]
            pphi[i] = acc
            den += phi[i] * acc
        trace = 0.0
        for i in range(N_ID):
            s[th + i] = min(c[b + I_HIGH + i], max(c[b + I_LOW + i], s[th + i] + pphi[i] * e / den))
            for j in range(N_ID):
                s[pm + N_ID * i + j] -= pphi[i] * pphi[j] / den
            trace += s[pm + N_ID * i + i] / (c[b + I_SCALE + i] * c[b + I_SCALE + i])
        if trace < N_ID:
            for i in range(N_ID * N_ID):
                s[pm + i] /= c[b + I_FORGET]
        s[S_ID_COUNT] += 1.0
    return s[S_ID_COUNT] >= c[b + I_MIN]


@njit(cache=True, _nrt=False)
def aaca_step(o, s, c, out):  # pragma: no cover - compiled
    """One control period of AACA: normalised commands into ``out`` (float32, 2); state ``s`` updated."""
    p, dt = c[C_P], c[C_DT]
    v_d, a_d = o[Obs.REFERENCE_VELOCITY] * SPEED_SCALE_M_S, o[Obs.REFERENCE_ACCELERATION] * ACCEL_SCALE_M_S2
    e1_0, e1_1 = -o[Obs.TABLE_ERROR] * ERROR_SCALE_M / p, -o[Obs.NUT_ERROR] * ERROR_SCALE_M / p
    de1_0, de1_1 = -o[Obs.SCREW_SPEED_ERROR] * SPEED_SCALE_M_S / p, -o[Obs.NUT_SPEED_ERROR] * SPEED_SCALE_M_S / p
    scheduled = c[C_SCHED] > 0.0 and c[C_DUAL] != 0.0
    if scheduled:  # the bias speed and its rate at this period's time
        t = s[S_K] * dt
        w0 = bias_at(c[C_SCHED:C_SCHED + SCHEDULE_SIZE], t)
        alpha0 = bias_rate_at(c[C_SCHED:C_SCHED + SCHEDULE_SIZE], t)
    else:
        w0, alpha0 = c[C_BIAS], 0.0
    s[S_K] += 1.0
    w_s = w0 + v_d / p + de1_0
    w_n = w0 + de1_1
    w_r = w_s - w_n
    v = p * w_r
    f_nut = math.exp(-c[C_LAM] * (o[Obs.OIL_TEMP_THREAD_FILM] * TEMPERATURE_SCALE_K + TEMPERATURE_OFFSET_C - c[C_TREF]))
    f_hb = math.exp(-c[C_LAM] * (o[Obs.OIL_TEMP_NUT_BEARINGS] * TEMPERATURE_SCALE_K + TEMPERATURE_OFFSET_C - c[C_TREF]))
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
    if scheduled:  # both shafts' desired accelerations carry the bias speed's
        da_0 = (a_d / p + alpha0) - c1 * de1_0 - ki * e1_0
        da_1 = alpha0 - c1 * de1_1 - ki * e1_1
    else:
        da_0 = a_d / p - c1 * de1_0 - ki * e1_0
        da_1 = 0.0 - c1 * de1_1 - ki * e1_1
    a_bs = _rate(c, C_EST, w_s)
    a_g = _rate(c, C_EST + N_EST_CONST, v)
    a_bn = _rate(c, C_EST + 2 * N_EST_CONST, w_n)
    f_g = _force(s, 1, v, a_g)
    film = s[S_C] * f_nut * w_r
    fr_0 = _force(s, 0, w_s, a_bs) + p * f_g + film
    fr_1 = _force(s, 2, w_n, a_bn) + s[S_C + 1] * f_hb * w_n - film - p * f_g
    cogging = c[C_CC_ON] != 0.0
    if cogging:  # cogging as a negative friction linear in its (sin, cos) coefficients, at the angle ahead
        rs, rc = _ahead(o[Obs.SIN_SCREW_COGGING], o[Obs.COS_SCREW_COGGING], c[C_CC_LEAD] * (w0 + v_d / p))
        fr_0 += s[S_CC] * rs + s[S_CC + 1] * rc
        if c[C_DUAL] != 0.0:
            rs, rc = _ahead(o[Obs.SIN_NUT_COGGING], o[Obs.COS_NUT_COGGING], c[C_CC_LEAD + 1] * w0)
            fr_1 += s[S_CC + 2] * rs + s[S_CC + 3] * rc
    bound = c[C_BOUND]
    if first:
        s[S_D] = min(bound, max(-bound, o[Obs.PREVIOUS_ACTION_SCREW] * c[C_PEAK] - fr_0))
        s[S_D + 1] = min(bound, max(-bound, o[Obs.PREVIOUS_ACTION_NUT] * c[C_PEAK + 1] - fr_1))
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
        g_c = c[C_GC + k]
        if scheduled:  # the rate is normalised by the bias speed (the regressor grows with it): at this period's
            g_c = g_c * (max(c[C_BIAS], 1.0) / max(w0, 1.0))
        step_c = (g_c * yck + leak * (ch - c[C_CNOM + k])) * dt
        s[S_C + k] = min(c[C_CHIGH + k], max(c[C_CLOW + k], ch - step_c))
        jh = s[S_J + k]
        step_j = (c[C_GJ + k] * dak * e2k + leak * (jh - c[C_JNOM + k])) * dt
        s[S_J + k] = min(c[C_JHIGH + k], max(c[C_JLOW + k], jh - step_j))
        s[S_D + k] = min(bound, max(-bound, s[S_D + k] - c[C_GD] * e2k * dt))
    if cogging:
        g0, g1 = c[C_CC_GAIN] * e2_0 * dt, c[C_CC_GAIN + 1] * e2_1 * dt
        tau = c[C_CC_TAU]
        wc0, wc1 = c[C_CC_N] * (w0 + v_d / p), c[C_CC_N + 1] * w0
        if abs(wc0) > c[C_CC_WMAX]:
            g0 = 0.0
        if abs(wc1) > c[C_CC_WMAX]:
            g1 = 0.0
        us, uc = o[Obs.SIN_SCREW_COGGING], o[Obs.COS_SCREW_COGGING]
        # the noise gate: each shaft's law adapts only where its e2 holds the cogging order; on a shaft too slow for
        # the bands to separate (the single drive's screw) the gate stands aside and the law adapts ungated
        if c[C_CC_GATE] > 0.0 and abs(w0 + v_d / p) >= c[C_CC_WSEP]:
            s[S_CCG] += w_s * dt
            g0 *= gate_weight(e2_0, us, uc, (c[C_CC_N] + c[C_CC_OFFSET]) * s[S_CCG], c[C_CC_GATE], c[C_CC_MARGIN],
                              s, S_CCG_BANDS)
        if c[C_CC_GATE] > 0.0 and c[C_DUAL] != 0.0 and abs(w0) >= c[C_CC_WSEP]:
            s[S_CCG + 1] += w_n * dt
            g1 *= gate_weight(e2_1, o[Obs.SIN_NUT_COGGING], o[Obs.COS_NUT_COGGING],
                              (c[C_CC_N + 1] + c[C_CC_OFFSET]) * s[S_CCG + 1], c[C_CC_GATE], c[C_CC_MARGIN], s,
                              S_CCG_BANDS + GATE_BANDS)
        if tau >= 0.0:  # the regressor advanced by the loop's phase at the cogging frequency
            cp, sp = _loop_phase(wc0, c[C_JNOM], c1, ki, c[C_C2], c[C_WC], tau)
            us, uc = us * cp + uc * sp, uc * cp - us * sp
        s[S_CC] = min(bound, max(-bound, s[S_CC] - g0 * us))
        s[S_CC + 1] = min(bound, max(-bound, s[S_CC + 1] - g0 * uc))
        if c[C_DUAL] != 0.0:
            us, uc = o[Obs.SIN_NUT_COGGING], o[Obs.COS_NUT_COGGING]
            if tau >= 0.0:
                cp, sp = _loop_phase(wc1, c[C_JNOM + 1], c1, ki, c[C_C2 + 1], c[C_WC + 1], tau)
                us, uc = us * cp + uc * sp, uc * cp - us * sp
            s[S_CC + 2] = min(bound, max(-bound, s[S_CC + 2] - g1 * us))
            s[S_CC + 3] = min(bound, max(-bound, s[S_CC + 3] - g1 * uc))
    if c[C_ID + I_ON] != 0.0 and identify(s, c, first, o[Obs.PREVIOUS_ACTION_SCREW] * c[C_PEAK], w_s, f_nut * w_r,
                                          p * f_g, o[Obs.SIN_SCREW_COGGING], o[Obs.COS_SCREW_COGGING]):
        s[S_J] = s[S_ID_THETA]  # the identified values take over from the gradient law
        s[S_C] = s[S_ID_THETA + 1]
    if c[C_DUAL] == 0.0:
        tau_1 = 0.0
    out[0] = min(1.0, max(-1.0, tau_0 / c[C_PEAK]))
    out[1] = min(1.0, max(-1.0, tau_1 / c[C_PEAK + 1]))


def pack_constants(ctrl) -> np.ndarray:
    """The constants of an ``AACAController`` in the kernel's layout."""
    c = np.zeros(N_CONST)
    c[[C_P, C_DT, C_BIAS, C_LAM, C_TREF, C_C1, C_KI, C_BOUND, C_LEAK, C_GD, C_DUAL]] = [
        ctrl.p, ctrl.dt, ctrl.bias, ctrl.lam, ctrl.t_ref, ctrl.c1, ctrl.ki, ctrl.gains.disturbance_bound_n_m,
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
    idf = ctrl.identifier
    b = C_ID
    c[[b + I_ON, b + I_A, b + I_LAMBDA, b + I_GATE, b + I_MIN, b + I_SETTLE, b + I_R0, b + I_FORGET, b + I_FC_BS,
       b + I_S2_BS]] = [1.0 if idf.on else 0.0, idf.a, idf.lam, idf.gate, idf.min_samples, idf.settle, idf.r0,
                        idf.forget, idf.fc_bs, idf.s2_bs]
    c[b + I_SCALE:b + I_SCALE + N_ID] = idf.scale
    c[b + I_LOW:b + I_LOW + N_ID] = idf.low
    c[b + I_HIGH:b + I_HIGH + N_ID] = idf.high
    c[C_CC_ON] = 1.0 if ctrl.gains.cogging_compensation else 0.0
    c[C_CC_GAIN:C_CC_GAIN + 2] = ctrl._gamma_cog
    c[C_CC_LEAD:C_CC_LEAD + 2] = ctrl._cog_lead
    c[C_CC_N:C_CC_N + 2] = ctrl._cog_n
    c[C_CC_TAU] = ctrl._cog_tau
    c[C_CC_WMAX] = ctrl._cog_wmax
    c[C_CC_GATE] = ctrl._cog_gate_beta
    c[C_CC_MARGIN] = ctrl.gains.cogging_gate_margin
    c[C_CC_OFFSET] = ctrl.gains.cogging_gate_offset_orders
    c[C_CC_WSEP] = ctrl._cog_gate_wsep
    if ctrl.dual and ctrl.bias_schedule is not None:
        c[C_SCHED:C_SCHED + SCHEDULE_SIZE] = pack_schedule(ctrl.bias_schedule)
    return c


@njit(cache=True, _nrt=False)
def aaca_step_rows(obs, states, consts, rows, out):  # pragma: no cover - compiled
    """:func:`aaca_step` of controller i for each row index i in ``rows``.

    ``obs`` (n, ≥N_OBS) float64 or float32 (each float32 entry enters only float64 arithmetic, so it is converted
    exactly: the same bits as its float64 copy), ``states`` and ``consts`` (n, ·) float64, ``out`` (n, 2) float32.
    """
    for k in range(rows.shape[0]):
        i = rows[k]
        aaca_step(obs[i], states[i], consts[i], out[i])


@njit(cache=True, _nrt=False)
def aaca_step_rows_shared(obs, states, consts, const_rows, rows, out):  # pragma: no cover - compiled
    """:func:`aaca_step_rows` with controller i's constants in row ``const_rows[i]`` of ``consts`` (m, ·).

    Controllers with the same constants (the same plant, gains and bias) can share one row, so a step of many
    controllers reads a few rows of constants instead of one per controller: the constants are most of what a
    step reads. The same bits as :func:`aaca_step_rows` on each controller's own copy.
    """
    for k in range(rows.shape[0]):
        i = rows[k]
        aaca_step(obs[i], states[i], consts[const_rows[i]], out[i])
