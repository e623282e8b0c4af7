"""The compliant plant step for blocks of plants, vectorised across SIMD lanes (docs/physics.md, section 12).

The same model and sub-step scheme as :func:`ddhls_gym.physics.compliant.step_one_compliant`, written so that
LLVM runs ``LANES`` plants side by side in vector registers:

* per plant, the period's coefficients (commands, film coefficients, drive-train propagators) and the
  carried state are copied into stack buffers of constant shape, one column per lane; the LuGre levels
  at their temperature and load factors are then computed side by side (:func:`_lugre_levels`);
* the sub-steps run with the lane loop innermost and no branches (a block of fewer plants runs the same
  loop over fewer lanes): the exact LuGre update evaluates both of its forms (series for small ``x = a h``,
  closed form otherwise) and selects, ``exp`` is an inline polynomial (:func:`_exp_neg`, no libm call),
  the phase rotations use their 13th-order series;
* per plant, the finish writes the state back and runs the thermal, contact-age and sensor code of the
  scalar step.

A plant takes this path when its configuration is the one the lanes implement (:func:`lane_eligible`: dual
drive, bearing friction on both motors, δ = 1 in every LuGre component, no vibration, cogging and ripple at
their own harmonics on both motors); any other plant, and any plant whose phase advance per sub-step reached
0.3 rad in the period, takes the scalar step. Which path a plant takes and every number it gets depend on
that plant alone, never on its neighbours in the batch or on its lane, so single, batched and threaded use
agree bit for bit: the lanes are compiled without reassociation, so the vector body and the scalar
remainder of a lane loop evaluate the same expressions. The two paths are two discretisations of the same
equations; they agree to rounding (within 1e-13 relative after 300 periods, ``tests/physics/test_lanes.py``).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from llvmlite import ir
from numba import njit, types
from numba.core import cgutils
from numba.extending import intrinsic

from ddhls_gym.physics.kernel import (
    _command,
    _contact_age,
    _dwell_static,
    _film_coefficients,
    _lag,
    _lugre_factors,
    _motor_bearings_end,
    _renormalise,
    _thermal_step,
    _write_outputs,
    exp_series,
    table_with_growth,
)
from ddhls_gym.physics.layout import (
    D_GAM,
    D_PHI,
    D_POS_R,
    D_POS_U,
    L_DELTA,
    L_FC,
    L_FS,
    L_INV_LOAD,
    L_INV_VS,
    L_KAPPA,
    L_LAMG,
    L_NPRE,
    L_SIG0,
    L_SIG1,
    L_SIG2,
    L_T0,
    M_COG_A,
    M_COG_K,
    M_LAG_E,
    M_LAG_M,
    M_RIP,
    M_RIP_K,
    P_DT,
    P_DUAL,
    P_DWELL,
    P_H,
    P_LEAD,
    P_LUGRE_BN,
    P_LUGRE_BS,
    P_LUGRE_G,
    P_LUGRE_MN,
    P_LUGRE_MS,
    P_MBF_N,
    P_MBF_S,
    P_MOTOR_N,
    P_MOTOR_S,
    P_NORMAL_LOAD,
    P_VIB_A,
    S_AGE_BN,
    S_AGE_BS,
    S_AGE_G,
    S_COG_N,
    S_COG_S,
    S_COS_N,
    S_COS_S,
    S_DEFL,
    S_DEFL_RATE,
    S_F_BN,
    S_F_BS,
    S_F_G,
    S_F_MN,
    S_F_MS,
    S_OMEGA_N,
    S_OMEGA_R,
    S_PHI,
    S_RCOS_N,
    S_RCOS_S,
    S_RSIN_N,
    S_RSIN_S,
    S_SIN_N,
    S_SIN_S,
    S_STEP,
    S_T_BN,
    S_T_BS,
    S_T_G,
    S_T_HB,
    S_T_MN,
    S_T_MS,
    S_T_NUT,
    S_THETA_N,
    S_TM_N,
    S_TM_S,
    S_Z_BN,
    S_Z_BS,
    S_Z_G,
    S_Z_MN,
    S_Z_MS,
    U_FORCE,
    U_NUT,
    U_SCREW,
)

__all__ = ["LANES", "MAX_ADVANCE", "Buffer", "lane_eligible", "run_block", "stack_buffer"]

#: A float64 buffer on the stack (numba ``CPointer(float64)``; row ``j``, lane ``l`` at ``j * LANES + l``).
Buffer = Any
#: Plants per block: two AVX2 registers of float64.
LANES = 8
#: Largest phase advance per sub-step [rad] the lanes' rotation series covers (truncation < 2e-16).
MAX_ADVANCE = 0.3

# Rows of the period's coefficients (W) and of the carried state and sums (X), one column per lane.
(W_CMDS, W_CMDN, W_FEXT, W_CNUT, W_CHB, W_MUN, W_MUH, W_LES, W_LMS, W_LEN, W_LMN, W_AMPS, W_RIPS, W_KCS, W_KRS,
 W_AMPN, W_RIPN, W_KCN, W_KRN, W_P, W_H) = range(21)
W_LU = 21  # five LuGre components (screw bearings, guide, nut support, screw motor, nut motor) x 6 entries
W_D = W_LU + 30  # the drive train's 44 propagator entries
NW = W_D + 44
(X_THN, X_PHI, X_DEFL, X_WN, X_WR, X_DR, X_ZBS, X_ZG, X_ZBN, X_ZMS, X_ZMN, X_TMS, X_TMN, X_FBS, X_FG, X_FBN, X_FMS,
 X_FMN, X_COGS, X_COGN, X_SS, X_CS, X_SN, X_CN, X_RSS, X_RCS, X_RSN, X_RCN, X_PBS, X_PG, X_PBN, X_PMS, X_PMN, X_FNUT,
 X_FHB, X_DMAX, X_EBS, X_EG, X_EBN, X_EMS, X_EMN, X_ENUT, X_EHB, X_WMOT, X_WEXT, X_STS, X_STN, X_SFNUT, X_SFHB,
 X_SFBS, X_SFG, X_SFBN, X_SFMS, X_SFMN) = range(54)
NX = 54
F_ROWS = 3  # per LuGre component, the arguments of its factors (F): −κ ΔT, −λ ΔT and the load factor
assert (NW * LANES, NX * LANES, 5 * F_ROWS * LANES, LANES) == (760, 432, 120, 8), \
    "literal buffer sizes of run_block, step_range_compliant"
_LUGRE_OFFSETS = (P_LUGRE_BS, P_LUGRE_G, P_LUGRE_BN, P_LUGRE_MS, P_LUGRE_MN)

#: Fast-math flags of the lanes: no reassociation, so every lane (vector body or scalar remainder) evaluates
#: the same expression tree and a plant's numbers do not depend on its block.
_FM_LANES = {"nsz", "arcp", "contract"}
_LN2_HI = 0.6931471803691238
_LN2_LO = 1.9082149292705877e-10
_INV_LN2 = 1.4426950408889634
_SHIFT = 6755399441055744.0  # 1.5 * 2**52: adding it rounds to an integer held in the low mantissa bits


@intrinsic
def _as_int64(typingctx, value):  # pragma: no cover - compiled
    """The bits of a float64 as an int64."""
    def codegen(context, builder, sig, args):
        return builder.bitcast(args[0], ir.IntType(64))
    return types.int64(types.float64), codegen


@intrinsic
def _as_float64(typingctx, value):  # pragma: no cover - compiled
    """An int64's bits as a float64."""
    def codegen(context, builder, sig, args):
        return builder.bitcast(args[0], ir.DoubleType())
    return types.float64(types.int64), codegen


@intrinsic
def stack_buffer(typingctx, size):  # pragma: no cover - compiled
    """Pointer to ``size`` (a literal) float64 on the calling function's stack (its entry block's alloca).

    A raw pointer rather than an array: no reference counting (so callers may be compiled without NRT), and
    constant offsets into one allocation, which LLVM sees never overlap the plant arrays.
    """
    if not isinstance(size, types.IntegerLiteral):
        return None
    count = size.literal_value

    def codegen(context, builder, sig, args):
        return cgutils.alloca_once(builder, context.get_value_type(types.float64),
                                   size=context.get_constant(types.intp, count))
    return types.CPointer(types.float64)(size), codegen


@njit(cache=True, inline="always", fastmath=_FM_LANES, error_model="numpy")
def _exp_neg(y: float) -> float:  # pragma: no cover - compiled
    """exp(y) for −708 ≤ y ≤ 0 without a libm call or a branch (relative error ≈ 1e-16).

    y = k ln 2 + r with |r| ≤ ln 2 / 2 (Cody–Waite, two-part ln 2), exp(r) by its Taylor series to r¹³
    (truncation < 5e-18), times 2^k built from the exponent bits. The lanes' fast-math flags leave out
    reassociation, which would fold the rounding shift ``(z + S) − S``.
    """
    kd = y * _INV_LN2 + _SHIFT
    ki = _as_int64(kd) - _as_int64(_SHIFT)
    kd = kd - _SHIFT
    r = (y - kd * _LN2_HI) - kd * _LN2_LO
    p = 1.0 + r * (1.0 + r * (0.5 + r * (1.0 / 6.0 + r * (1.0 / 24.0 + r * (1.0 / 120.0 + r * (1.0 / 720.0 + r * (
        1.0 / 5040.0 + r * (1.0 / 40320.0 + r * (1.0 / 362880.0 + r * (1.0 / 3628800.0 + r * (
            1.0 / 39916800.0 + r * (1.0 / 479001600.0 + r * (1.0 / 6227020800.0)))))))))))))
    return p * _as_float64((ki + 1023) << 52)


@njit(cache=True, inline="always", fastmath=_FM_LANES, error_model="numpy")
def _lugre_lane(z0: float, v0: float, v: float, sig0: float, sig1: float, sig2: float, fc: float, fs: float,
                inv_vs: float, h: float) -> tuple[float, float]:  # pragma: no cover - compiled
    """:func:`ddhls_gym.physics.kernel.lugre_substep` with δ = 1, branch-free: ``(z⁺, mean friction over h)``."""
    s = abs(v) * inv_vs
    bump = _exp_neg(-min(s, 40.0))
    g = fc + (fs - fc) * (0.0 if s > 40.0 else bump)  # exp(−40) < 5e-18: the Stribeck bump has vanished
    v1 = 2.0 * v - v0
    abs_v = (v0 * v0 + v1 * v1) / (2.0 * abs(v0 - v1)) if v0 * v1 < 0.0 else abs(v)  # sign change inside h
    rate_h = sig0 * h * abs_v
    x = rate_h / g
    hv = h * v
    c1z = (sig1 / h) * z0
    k1 = (sig0 * z0 + sig1 * v) - x * c1z
    x2 = x * x
    x4 = x2 * x2
    phi2_series = (((0.5 - x * (1.0 / 6.0)) + x2 * ((1.0 / 24.0) - x * (1.0 / 120.0)))
                   + x4 * (((1.0 / 720.0) - x * (1.0 / 5040.0)) + x2 * ((1.0 / 40320.0) - x * (1.0 / 362880.0)))
                   + (x4 * x4) * ((1.0 / 3628800.0) - x * (1.0 / 39916800.0)))
    phi1_series = 1.0 - x * phi2_series
    e_series = 1.0 - x * phi1_series
    e = _exp_neg(-min(x, 700.0))
    inv_x = g / rate_h
    phi1 = (1.0 - e) * inv_x
    phi2 = ((x - 1.0) + e) * (inv_x * inv_x)
    small = x < 0.125
    e = e_series if small else e
    phi1 = phi1_series if small else phi1
    phi2 = phi2_series if small else phi2
    return e * z0 + phi1 * hv, (sig2 * v + phi2 * (sig0 * hv)) + phi1 * k1


@njit(cache=True, inline="always", fastmath=_FM_LANES, error_model="numpy")
def _advance_lane(s: float, c: float, d: float) -> tuple[float, float, float]:  # pragma: no cover - compiled
    """Rotate (sin ψ, cos ψ) by ``d`` (|d| < 0.3, series to d¹³) and return the mid-angle sine too."""
    d2 = d * d
    sd = d * (1.0 - d2 / 6.0 * (1.0 - d2 / 20.0 * (1.0 - d2 / 42.0 * (1.0 - d2 / 72.0 * (1.0 - d2 / 110.0)))))
    cd = 1.0 - d2 / 2.0 * (1.0 - d2 / 12.0 * (1.0 - d2 / 30.0 * (1.0 - d2 / 56.0 * (1.0 - d2 / 90.0 * (
        1.0 - d2 / 132.0)))))
    half_sec = 1.0 / math.sqrt(2.0 + 2.0 * cd)
    s1 = s * cd + c * sd
    return s1, c * cd - s * sd, (s + s1) * half_sec


@njit(cache=True, inline="always", fastmath=_FM_LANES, error_model="numpy")
def _lin(wb: Buffer, lane: int, r0: float, r1: float, r2: float, r3: float, u0: float, u1: float, u2: float,
         row_r: int, row_u: int) -> float:  # pragma: no cover - compiled
    """One row of the linear sub-step ``P_r r + P_u u`` (or ``Φ r + Γ u``) from a lane's propagators."""
    b = (W_D + row_r) * LANES + lane
    c = (W_D + row_u) * LANES + lane
    return ((wb[b] * r0 + wb[b + LANES] * r1) + (wb[b + 2 * LANES] * r2 + wb[b + 3 * LANES] * r3)) + (
        wb[c] * u0 + wb[c + LANES] * u1 + wb[c + 2 * LANES] * u2)


@njit(cache=True, inline="always", error_model="numpy")
def lane_eligible(prm: np.ndarray) -> bool:  # pragma: no cover - compiled
    """Whether a compliant plant's packed parameters are the configuration the lanes implement."""
    if prm[P_DUAL] == 0.0 or prm[P_MBF_S] == 0.0 or prm[P_MBF_N] == 0.0 or prm[P_VIB_A] != 0.0:
        return False
    for off in _LUGRE_OFFSETS:
        if prm[off + L_DELTA] != 1.0:
            return False
    for m in (P_MOTOR_S, P_MOTOR_N):
        if prm[m + M_RIP_K] == 0.0 or (prm[m + M_COG_A] == 0.0 and prm[m + M_RIP] == 0.0):
            return False
    return True


@njit(cache=True, inline="always", fastmath=_FM_LANES, error_model="numpy")
def _lugre_levels(state: np.ndarray, params: np.ndarray, index: Buffer, wb: Buffer, fb: Buffer, count: int) -> None:
    # pragma: no cover - compiled
    """The five LuGre components' Fc, Fs and σ2 at their temperature and load factors, lanes side by side.

    :func:`ddhls_gym.physics.kernel._lugre_factors` term by term: a lane whose exponent lies beyond the
    inline exponential's range (|x| > 8) takes that function itself; the contact ages' rise of Fs follows.
    """
    for c in range(5):
        b = (W_LU + 6 * c) * LANES
        f = (F_ROWS * c) * LANES
        for ln in range(count):
            scale = exp_series(fb[f + ln]) * fb[f + 2 * LANES + ln]
            wb[b + ln] = wb[b + ln] * scale
            wb[b + LANES + ln] = wb[b + LANES + ln] * scale
            wb[b + 2 * LANES + ln] = wb[b + 2 * LANES + ln] * exp_series(fb[f + LANES + ln])
    for ln in range(count):
        i = int(index[ln])
        st = state[i]
        prm = params[i]
        for c in range(5):
            f = (F_ROWS * c) * LANES + ln
            if abs(fb[f]) > 8.0 or abs(fb[f + LANES]) > 8.0:
                temps = (st[S_T_BS], st[S_T_G], st[S_T_BN], st[S_T_MS], st[S_T_MN])
                load = abs(wb[W_FEXT * LANES + ln]) if c == 0 else (prm[P_NORMAL_LOAD] if c == 1 else 0.0)
                b = (W_LU + 6 * c) * LANES + ln
                wb[b], wb[b + LANES], wb[b + 2 * LANES] = _lugre_factors(prm, _LUGRE_OFFSETS[c], temps[c], load)
        if prm[P_DWELL] != 0.0:
            ages = (st[S_AGE_BS], st[S_AGE_G], st[S_AGE_BN])
            for c in range(3):
                b = (W_LU + 6 * c) * LANES + ln
                wb[b + LANES] = _dwell_static(prm, _LUGRE_OFFSETS[c], wb[b + LANES], ages[c])


@njit(cache=True, inline="always", fastmath=_FM_LANES, error_model="numpy")
def _fill_lane(state: np.ndarray, params: np.ndarray, dtr: np.ndarray, inputs: np.ndarray, key: np.uint64, i: int,
               wb: Buffer, xb: Buffer, fb: Buffer, lane: int) -> None:  # pragma: no cover - compiled
    """Copy plant ``i``'s period coefficients and carried state into column ``lane`` of the block buffers."""
    st = state[i]
    prm = params[i]
    u = inputs[i]
    f_ext = u[U_FORCE]
    wb[W_CMDS * LANES + lane] = _command(u[U_SCREW], prm, P_MOTOR_S, st[S_THETA_N] + st[S_PHI],
                                         st[S_OMEGA_N] + st[S_OMEGA_R], key, st[S_STEP])
    wb[W_CMDN * LANES + lane] = _command(u[U_NUT], prm, P_MOTOR_N, st[S_THETA_N], st[S_OMEGA_N], key, st[S_STEP])
    wb[W_FEXT * LANES + lane] = f_ext
    mu_nut, mu_hb, c_nut, c_hb = _film_coefficients(prm, st[S_T_NUT], st[S_T_HB])
    wb[W_CNUT * LANES + lane] = c_nut
    wb[W_CHB * LANES + lane] = c_hb
    wb[W_MUN * LANES + lane] = mu_nut
    wb[W_MUH * LANES + lane] = mu_hb
    temps = (st[S_T_BS], st[S_T_G], st[S_T_BN], st[S_T_MS], st[S_T_MN])
    loads = (abs(f_ext), prm[P_NORMAL_LOAD], 0.0, 0.0, 0.0)
    for c in range(5):  # the factors' arguments, for _lugre_levels (the lanes compute them side by side)
        off = _LUGRE_OFFSETS[c]
        dtemp = temps[c] - prm[off + L_T0]
        f = (F_ROWS * c) * LANES + lane
        fb[f] = -prm[off + L_KAPPA] * dtemp
        fb[f + LANES] = -prm[off + L_LAMG] * dtemp
        fb[f + 2 * LANES] = (loads[c] + prm[off + L_NPRE]) * prm[off + L_INV_LOAD]
        b = (W_LU + 6 * c) * LANES + lane
        wb[b], wb[b + LANES], wb[b + 2 * LANES] = prm[off + L_FC], prm[off + L_FS], prm[off + L_SIG2]
        wb[b + 3 * LANES] = prm[off + L_SIG0]
        wb[b + 4 * LANES] = prm[off + L_SIG1]
        wb[b + 5 * LANES] = prm[off + L_INV_VS]
    wb[W_LES * LANES + lane], wb[W_LMS * LANES + lane] = prm[P_MOTOR_S + M_LAG_E], prm[P_MOTOR_S + M_LAG_M]
    wb[W_LEN * LANES + lane], wb[W_LMN * LANES + lane] = prm[P_MOTOR_N + M_LAG_E], prm[P_MOTOR_N + M_LAG_M]
    wb[W_AMPS * LANES + lane], wb[W_RIPS * LANES + lane] = prm[P_MOTOR_S + M_COG_A], prm[P_MOTOR_S + M_RIP]
    wb[W_KCS * LANES + lane], wb[W_KRS * LANES + lane] = prm[P_MOTOR_S + M_COG_K], prm[P_MOTOR_S + M_RIP_K]
    wb[W_AMPN * LANES + lane], wb[W_RIPN * LANES + lane] = prm[P_MOTOR_N + M_COG_A], prm[P_MOTOR_N + M_RIP]
    wb[W_KCN * LANES + lane], wb[W_KRN * LANES + lane] = prm[P_MOTOR_N + M_COG_K], prm[P_MOTOR_N + M_RIP_K]
    wb[W_P * LANES + lane], wb[W_H * LANES + lane] = prm[P_LEAD], prm[P_H]
    for j in range(44):
        wb[(W_D + j) * LANES + lane] = dtr[i, j]
    xb[X_THN * LANES + lane], xb[X_PHI * LANES + lane], xb[X_DEFL * LANES + lane] = st[S_THETA_N], st[S_PHI], st[S_DEFL]
    xb[X_WN * LANES + lane] = st[S_OMEGA_N]
    xb[X_WR * LANES + lane] = st[S_OMEGA_R]
    xb[X_DR * LANES + lane] = st[S_DEFL_RATE]
    xb[X_ZBS * LANES + lane], xb[X_ZG * LANES + lane], xb[X_ZBN * LANES + lane] = st[S_Z_BS], st[S_Z_G], st[S_Z_BN]
    xb[X_ZMS * LANES + lane], xb[X_ZMN * LANES + lane] = st[S_Z_MS], st[S_Z_MN]
    xb[X_TMS * LANES + lane], xb[X_TMN * LANES + lane] = st[S_TM_S], st[S_TM_N]
    xb[X_FBS * LANES + lane], xb[X_FG * LANES + lane], xb[X_FBN * LANES + lane] = st[S_F_BS], st[S_F_G], st[S_F_BN]
    xb[X_FMS * LANES + lane], xb[X_FMN * LANES + lane] = st[S_F_MS], st[S_F_MN]
    # the previous sub-step's friction, for the predictor's extrapolation (none before the first)
    xb[X_PBS * LANES + lane], xb[X_PG * LANES + lane], xb[X_PBN * LANES + lane] = st[S_F_BS], st[S_F_G], st[S_F_BN]
    xb[X_PMS * LANES + lane], xb[X_PMN * LANES + lane] = st[S_F_MS], st[S_F_MN]
    xb[X_COGS * LANES + lane], xb[X_COGN * LANES + lane] = st[S_COG_S], st[S_COG_N]
    xb[X_SS * LANES + lane] = st[S_SIN_S]
    xb[X_CS * LANES + lane] = st[S_COS_S]
    xb[X_SN * LANES + lane] = st[S_SIN_N]
    xb[X_CN * LANES + lane] = st[S_COS_N]
    xb[X_RSS * LANES + lane], xb[X_RCS * LANES + lane] = st[S_RSIN_S], st[S_RCOS_S]
    xb[X_RSN * LANES + lane], xb[X_RCN * LANES + lane] = st[S_RSIN_N], st[S_RCOS_N]
    # the oil-film torques of the first predictor: at the current speeds
    xb[X_FNUT * LANES + lane], xb[X_FHB * LANES + lane] = c_nut * st[S_OMEGA_R], c_hb * st[S_OMEGA_N]
    for j in range(X_DMAX, NX):
        xb[j * LANES + lane] = 0.0


@njit(cache=True, inline="always", fastmath=_FM_LANES, error_model="numpy")
def _substeps(wb: Buffer, xb: Buffer, nsub: int, count: int) -> None:  # pragma: no cover - compiled
    """Run ``nsub`` sub-steps of every lane of a block (the lane loop innermost, so it vectorises)."""
    for _ in range(nsub):
        for ln in range(count):
            p, h = wb[W_P * LANES + ln], wb[W_H * LANES + ln]
            inv_h = 1.0 / h
            defl, w_n = xb[X_DEFL * LANES + ln], xb[X_WN * LANES + ln]
            w_r, dr = xb[X_WR * LANES + ln], xb[X_DR * LANES + ln]
            tm_s, tm_n = xb[X_TMS * LANES + ln], xb[X_TMN * LANES + ln]
            cmd_s, cmd_n = wb[W_CMDS * LANES + ln], wb[W_CMDN * LANES + ln]
            f_table = wb[W_FEXT * LANES + ln]
            tmean_s = _lag(cmd_s, tm_s, wb[W_LMS * LANES + ln])
            tmean_n = _lag(cmd_n, tm_n, wb[W_LMN * LANES + ln])
            f_bs = xb[X_FBS * LANES + ln]
            f_g = xb[X_FG * LANES + ln]
            f_bn = xb[X_FBN * LANES + ln]
            f_ms = xb[X_FMS * LANES + ln]
            f_mn = xb[X_FMN * LANES + ln]
            cog_s = xb[X_COGS * LANES + ln]
            cog_n = xb[X_COGN * LANES + ln]
            f_nut = xb[X_FNUT * LANES + ln]
            f_hb = xb[X_FHB * LANES + ln]
            # 1. predictor with the previous sub-step's forces, friction extrapolated from the last two
            q_s = (tmean_s + cog_s) - ((f_bs + f_ms) + f_nut)
            q_n = (tmean_n + cog_n) - ((f_bn + f_mn) + f_hb) + f_nut
            q_x = f_table - f_g
            q_s -= (f_bs - xb[X_PBS * LANES + ln]) + (f_ms - xb[X_PMS * LANES + ln])
            q_x -= (f_g - xb[X_PG * LANES + ln])
            q_n -= (f_bn - xb[X_PBN * LANES + ln]) + (f_mn - xb[X_PMN * LANES + ln])
            xb[X_PBS * LANES + ln] = f_bs
            xb[X_PG * LANES + ln] = f_g
            xb[X_PBN * LANES + ln] = f_bn
            xb[X_PMS * LANES + ln] = f_ms
            xb[X_PMN * LANES + ln] = f_mn
            d_p = _lin(wb, ln, defl, w_n, w_r, dr, q_s, q_n, q_x, D_PHI, D_GAM)
            dth_p = _lin(wb, ln, defl, w_n, w_r, dr, q_s, q_n, q_x, D_POS_R, D_POS_U)
            dphi_p = _lin(wb, ln, defl, w_n, w_r, dr, q_s, q_n, q_x, D_POS_R + 4, D_POS_U + 3)
            wn_bar = dth_p * inv_h
            wr_bar = dphi_p * inv_h
            ws_bar = wn_bar + wr_bar
            v_bar = p * wr_bar - (d_p - defl) * inv_h
            # 2. bristles, exact at the frozen mean velocities
            b = W_LU * LANES + ln
            z, f_bs = _lugre_lane(xb[X_ZBS * LANES + ln], w_n + w_r, ws_bar,
                                  wb[b + 3 * LANES], wb[b + 4 * LANES], wb[b + 2 * LANES], wb[b], wb[b + LANES],
                                  wb[b + 5 * LANES], h)
            xb[X_ZBS * LANES + ln] = z
            b += 6 * LANES
            z, f_g = _lugre_lane(xb[X_ZG * LANES + ln], p * w_r - dr, v_bar,
                                 wb[b + 3 * LANES], wb[b + 4 * LANES], wb[b + 2 * LANES], wb[b], wb[b + LANES],
                                 wb[b + 5 * LANES], h)
            xb[X_ZG * LANES + ln] = z
            b += 6 * LANES
            z, f_bn = _lugre_lane(xb[X_ZBN * LANES + ln], w_n, wn_bar,
                                  wb[b + 3 * LANES], wb[b + 4 * LANES], wb[b + 2 * LANES], wb[b], wb[b + LANES],
                                  wb[b + 5 * LANES], h)
            xb[X_ZBN * LANES + ln] = z
            b += 6 * LANES
            z, f_ms = _lugre_lane(xb[X_ZMS * LANES + ln], w_n + w_r, ws_bar,
                                  wb[b + 3 * LANES], wb[b + 4 * LANES], wb[b + 2 * LANES], wb[b], wb[b + LANES],
                                  wb[b + 5 * LANES], h)
            xb[X_ZMS * LANES + ln] = z
            b += 6 * LANES
            z, f_mn = _lugre_lane(xb[X_ZMN * LANES + ln], w_n, wn_bar,
                                  wb[b + 3 * LANES], wb[b + 4 * LANES], wb[b + 2 * LANES], wb[b], wb[b + LANES],
                                  wb[b + 5 * LANES], h)
            xb[X_ZMN * LANES + ln] = z
            # 3. motors: current lag, cogging and ripple at their mid-angles
            tm_s = _lag(cmd_s, tm_s, wb[W_LES * LANES + ln])
            tm_n = _lag(cmd_n, tm_n, wb[W_LEN * LANES + ln])
            a_cs, a_rs = h * wb[W_KCS * LANES + ln] * ws_bar, h * wb[W_KRS * LANES + ln] * ws_bar
            a_cn, a_rn = h * wb[W_KCN * LANES + ln] * wn_bar, h * wb[W_KRN * LANES + ln] * wn_bar
            advance = max(max(abs(a_cs), abs(a_rs)), max(abs(a_cn), abs(a_rn)))
            xb[X_DMAX * LANES + ln] = max(xb[X_DMAX * LANES + ln], advance)
            ss, cs, s_mid = _advance_lane(xb[X_SS * LANES + ln], xb[X_CS * LANES + ln], a_cs)
            rs, rc, r_mid = _advance_lane(xb[X_RSS * LANES + ln], xb[X_RCS * LANES + ln], a_rs)
            xb[X_SS * LANES + ln] = ss
            xb[X_CS * LANES + ln] = cs
            xb[X_RSS * LANES + ln] = rs
            xb[X_RCS * LANES + ln] = rc
            cog_s = tmean_s * wb[W_RIPS * LANES + ln] * r_mid + wb[W_AMPS * LANES + ln] * s_mid
            ss, cs, s_mid = _advance_lane(xb[X_SN * LANES + ln], xb[X_CN * LANES + ln], a_cn)
            rs, rc, r_mid = _advance_lane(xb[X_RSN * LANES + ln], xb[X_RCN * LANES + ln], a_rn)
            xb[X_SN * LANES + ln] = ss
            xb[X_CN * LANES + ln] = cs
            xb[X_RSN * LANES + ln] = rs
            xb[X_RCN * LANES + ln] = rc
            cog_n = tmean_n * wb[W_RIPN * LANES + ln] * r_mid + wb[W_AMPN * LANES + ln] * s_mid
            tau_s = tmean_s + cog_s
            tau_n = tmean_n + cog_n
            f_nut = wb[W_CNUT * LANES + ln] * wr_bar
            f_hb = wb[W_CHB * LANES + ln] * wn_bar
            # 4. mechanics: the exact linear step with the held forces
            q_n = (tau_n - ((f_bn + f_mn) + f_hb)) + f_nut
            q_s = tau_s - ((f_bs + f_ms) + f_nut)
            q_x = f_table - f_g
            d1 = _lin(wb, ln, defl, w_n, w_r, dr, q_s, q_n, q_x, D_PHI, D_GAM)
            wn1 = _lin(wb, ln, defl, w_n, w_r, dr, q_s, q_n, q_x, D_PHI + 4, D_GAM + 3)
            wr1 = _lin(wb, ln, defl, w_n, w_r, dr, q_s, q_n, q_x, D_PHI + 8, D_GAM + 6)
            dr1 = _lin(wb, ln, defl, w_n, w_r, dr, q_s, q_n, q_x, D_PHI + 12, D_GAM + 9)
            dth = _lin(wb, ln, defl, w_n, w_r, dr, q_s, q_n, q_x, D_POS_R, D_POS_U)
            dphi = _lin(wb, ln, defl, w_n, w_r, dr, q_s, q_n, q_x, D_POS_R + 4, D_POS_U + 3)
            dths = dth + dphi
            dx = p * dphi - (d1 - defl)
            xb[X_THN * LANES + ln] += dth
            xb[X_PHI * LANES + ln] += dphi
            xb[X_DEFL * LANES + ln] = d1
            xb[X_WN * LANES + ln] = wn1
            xb[X_WR * LANES + ln] = wr1
            xb[X_DR * LANES + ln] = dr1
            xb[X_TMS * LANES + ln], xb[X_TMN * LANES + ln] = tm_s, tm_n
            xb[X_FBS * LANES + ln] = f_bs
            xb[X_FG * LANES + ln] = f_g
            xb[X_FBN * LANES + ln] = f_bn
            xb[X_FMS * LANES + ln] = f_ms
            xb[X_FMN * LANES + ln] = f_mn
            xb[X_COGS * LANES + ln] = cog_s
            xb[X_COGN * LANES + ln] = cog_n
            xb[X_FNUT * LANES + ln] = f_nut
            xb[X_FHB * LANES + ln] = f_hb
            # energy ledger (each held force times its exact displacement) and the period's sums
            xb[X_EBS * LANES + ln] += f_bs * dths
            xb[X_EG * LANES + ln] += f_g * dx
            xb[X_EBN * LANES + ln] += f_bn * dth
            xb[X_EMS * LANES + ln] += f_ms * dths
            xb[X_EMN * LANES + ln] += f_mn * dth
            xb[X_ENUT * LANES + ln] += f_nut * dphi
            xb[X_EHB * LANES + ln] += f_hb * dth
            xb[X_WMOT * LANES + ln] += tau_s * dths + tau_n * dth
            xb[X_WEXT * LANES + ln] += f_table * dx
            xb[X_STS * LANES + ln] += tau_s
            xb[X_STN * LANES + ln] += tau_n
            xb[X_SFNUT * LANES + ln] += f_nut
            xb[X_SFHB * LANES + ln] += f_hb
            xb[X_SFBS * LANES + ln] += f_bs
            xb[X_SFG * LANES + ln] += f_g
            xb[X_SFBN * LANES + ln] += f_bn
            xb[X_SFMS * LANES + ln] += f_ms
            xb[X_SFMN * LANES + ln] += f_mn


@njit(cache=True, inline="always", fastmath=_FM_LANES, error_model="numpy")
def _finish_lane(state: np.ndarray, params: np.ndarray, keys: np.ndarray, out: np.ndarray, i: int, wb: Buffer,
                 xb: Buffer, lane: int) -> None:  # pragma: no cover - compiled
    """Write column ``lane`` back to plant ``i``: thermal nodes, contact ages, state, sensors and diagnostics."""
    st = state[i]
    prm = params[i]
    o = out[i]
    p = prm[P_LEAD]
    dt = prm[P_DT]
    t0 = st[S_STEP] * dt
    e_bs = xb[X_EBS * LANES + lane]
    e_g = xb[X_EG * LANES + lane]
    e_bn = xb[X_EBN * LANES + lane]
    e_nut = xb[X_ENUT * LANES + lane]
    e_hb = xb[X_EHB * LANES + lane]
    t_amb = _thermal_step(st, prm, t0, e_bs, e_g, e_bn, e_nut, e_hb)
    _motor_bearings_end(st, prm, o, True, True, xb[X_ZMS * LANES + lane], xb[X_ZMN * LANES + lane],
                        xb[X_FMS * LANES + lane], xb[X_FMN * LANES + lane], xb[X_EMS * LANES + lane],
                        xb[X_EMN * LANES + lane], xb[X_SFMS * LANES + lane], xb[X_SFMN * LANES + lane], t_amb)
    th_n, phi, defl = xb[X_THN * LANES + lane], xb[X_PHI * LANES + lane], xb[X_DEFL * LANES + lane]
    if prm[P_DWELL] != 0.0:  # contact ages, from each component's displacement over the period
        d_th, d_phi = th_n - st[S_THETA_N], phi - st[S_PHI]
        d_x = p * d_phi - (defl - st[S_DEFL])
        st[S_AGE_BS] = _contact_age(prm, P_LUGRE_BS, st[S_AGE_BS], d_th + d_phi, dt)
        st[S_AGE_G] = _contact_age(prm, P_LUGRE_G, st[S_AGE_G], d_x, dt)
        st[S_AGE_BN] = _contact_age(prm, P_LUGRE_BN, st[S_AGE_BN], d_th, dt)
    st[S_THETA_N], st[S_PHI], st[S_OMEGA_N], st[S_OMEGA_R] = th_n, phi, xb[X_WN * LANES + lane], xb[X_WR * LANES + lane]
    st[S_DEFL], st[S_DEFL_RATE] = defl, xb[X_DR * LANES + lane]
    st[S_Z_BS], st[S_Z_G], st[S_Z_BN] = xb[X_ZBS * LANES + lane], xb[X_ZG * LANES + lane], xb[X_ZBN * LANES + lane]
    st[S_TM_S], st[S_TM_N] = xb[X_TMS * LANES + lane], xb[X_TMN * LANES + lane]
    st[S_F_BS], st[S_F_G], st[S_F_BN] = xb[X_FBS * LANES + lane], xb[X_FG * LANES + lane], xb[X_FBN * LANES + lane]
    st[S_COG_S], st[S_COG_N] = xb[X_COGS * LANES + lane], xb[X_COGN * LANES + lane]
    st[S_SIN_S], st[S_COS_S] = _renormalise(xb[X_SS * LANES + lane], xb[X_CS * LANES + lane])
    st[S_SIN_N], st[S_COS_N] = _renormalise(xb[X_SN * LANES + lane], xb[X_CN * LANES + lane])
    st[S_RSIN_S], st[S_RCOS_S] = _renormalise(xb[X_RSS * LANES + lane], xb[X_RCS * LANES + lane])
    st[S_RSIN_N], st[S_RCOS_N] = _renormalise(xb[X_RSN * LANES + lane], xb[X_RCN * LANES + lane])
    st[S_STEP] = st[S_STEP] + 1.0
    x_table = table_with_growth(prm, p * phi - defl, st[S_T_NUT])
    x = X_TMS * LANES + lane  # (the sums and torques, in the order of the state rows)
    tm_s, tm_n = xb[x], xb[x + (X_TMN - X_TMS) * LANES]
    sum_tau_s, sum_tau_n = xb[X_STS * LANES + lane], xb[X_STN * LANES + lane]
    sum_f_bs, sum_f_g, sum_f_bn = xb[X_SFBS * LANES + lane], xb[X_SFG * LANES + lane], xb[X_SFBN * LANES + lane]
    sum_f_nut, sum_f_hb = xb[X_SFNUT * LANES + lane], xb[X_SFHB * LANES + lane]
    _write_outputs(st, prm, keys[i], o, th_n, phi, x_table, tm_s, tm_n, sum_tau_s, sum_tau_n, sum_f_bs, sum_f_g,
                   sum_f_bn, sum_f_nut, sum_f_hb, e_bs, e_g, e_bn, e_nut, e_hb, wb[W_MUN * LANES + lane],
                   wb[W_MUH * LANES + lane], xb[X_WMOT * LANES + lane], xb[X_WEXT * LANES + lane], t_amb)


@njit(cache=True, fastmath=_FM_LANES, error_model="numpy", _nrt=False)
def run_block(state: np.ndarray, params: np.ndarray, dtr: np.ndarray, inputs: np.ndarray, keys: np.ndarray,
              out: np.ndarray, index: Buffer, count: int, nsub: int) -> int:  # pragma: no cover - compiled
    """Step the ``count`` ≤ ``LANES`` plants ``index[:count]`` (same sub-step count) one period on the lanes.

    A plant whose phase advance reached
    :data:`MAX_ADVANCE` is not written back: its index stays in ``index`` (the others become −1) and the
    number of such plants is returned, for the caller's scalar step. The buffers live on this function's
    stack (constant offsets in one allocation, so LLVM sees that no row overlaps another and vectorises).
    """
    # the sizes are literals (an alloca's size is fixed at compile time); checked against the layout at import
    wb = stack_buffer(760)
    xb = stack_buffer(432)
    fb = stack_buffer(120)
    for ln in range(count):
        _fill_lane(state, params, dtr, inputs, keys[int(index[ln])], int(index[ln]), wb, xb, fb, ln)
    _lugre_levels(state, params, index, wb, fb, count)
    _substeps(wb, xb, nsub, count)
    redo = 0
    for ln in range(count):
        if xb[X_DMAX * LANES + ln] < MAX_ADVANCE:
            _finish_lane(state, params, keys, out, int(index[ln]), wb, xb, ln)
            index[ln] = -1.0
        else:
            redo += 1
    return redo
