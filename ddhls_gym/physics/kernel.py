"""The batched plant step: one numba kernel advancing N independent plants one control period.

Scheme (per sub-step of length h = dt / substeps, torque commands held):

1. *Predictor*: accelerations from the mean friction and cogging torque of the
   previous sub-step (first-order accurate, enough for a second-order step),
   giving mid-point velocities ``ω_mid = ω + h/2·α₀``.
2. *Bristles*: with the velocity frozen at ``v_mid``, ``dz/dt = v − a z``
   (``a = σ0|v|/g(v)``) is solved exactly: ``z⁺ = e^{−ah} z + h φ₁(ah) v``. The
   update is a convex combination of ``z`` and the steady offset ``g/σ0``, so
   the bristle bound holds for any step. The friction over the sub-step is the
   exact mean ``σ0 z̄ + σ1 (z⁺ − z)/h + σ2 v``.
3. *Motors*: the first-order current loop is integrated exactly (mean torque over
   the sub-step); cogging and ripple at the sub-step's mid-point shaft angle
   (reached with the mid-point velocity), whose sine and cosine are carried
   through the sub-steps, and from step to step in the state, by exact rotation
   (renormalised each period; set from the angles at reset).
4. *Mechanics*: velocities advance with the mean generalised forces; angles
   (and the cogging phase, by rotation) advance with the mid-point
   velocities, consistently with the bristles. Steps 1–4 are second-order
   accurate (tested against Radau and by self-convergence).
5. *Thermal nodes* (time constants ≥ 100 control periods, enforced by the
   parameters) take one explicit step per control period, driven by the energy
   each component dissipated over the period.

All inputs of all plants are checked for finiteness before any state changes:
a non-finite input returns the (1-based) index of the offending plant and the
wrapper raises. Noise is counter-based (SplitMix64 of key, step and channel),
so it is a pure function of the plant's key and time: no RNG state, identical
in single and batched use.

Readable reference: ``ddhls_gym/physics/reference.py`` states the same model as plain
equations (``rhs``), integrated by scipy's Radau in ``ddhls-gym verify``; this kernel is
its discretisation, arranged for speed.

Speed (``ddhls-gym bench``; the rearrangement is derived in ``docs/physics.md``, section
11 "The integrator (``kernel.py``)", item "Arrangement for speed" under "Why each
choice"): the kernel allocates nothing and runs without numba's reference
counting (``_nrt=False``: each per-plant array view otherwise costs two atomic
operations). A sub-step is bound by the latency of its dependency chain (mid-point velocity → bristles →
friction → next mid-point velocity), so the arithmetic is arranged to keep that
chain short: the velocity updates and the next predictor are linear in the
bearing and guide forces, whose coefficients are formed once per period, so the
forces enter last; the mean friction's coefficients are formed before the φ's;
the Stribeck plateau and small bristle relaxations use short series instead of
libm calls (whose calls would also spill every live register). One rotation per
sub-step gives both the cogging phase and its mid-point sine; the temperature
factors use an inline exponential; reciprocals are packed with the parameters.
Each coefficient block of ``_step_one`` is a small named helper compiled inline
(``inline="always"``), so the arrangement reads in named steps at no cost. Every plant
of a batch runs the same machine code, so single and batched use agree bit for bit.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ddhls_gym.physics.layout import (
    L_COND,
    L_DELTA,
    L_DT_CAP,
    L_DW_GAMMA,
    L_DW_R1,
    L_FC,
    L_FS,
    L_INV_CAP,
    L_INV_DC,
    L_INV_LOAD,
    L_INV_VS,
    L_KAPPA,
    L_LAMG,
    L_NPRE,
    L_SIG0,
    L_SIG1,
    L_SIG2,
    L_T0,
    M_ANOISE,
    M_CHANNEL,
    M_CNOISE,
    M_COG_A,
    M_COG_K,
    M_CUR,
    M_DEADB,
    M_GAIN_A,
    M_GAIN_PH,
    M_INV_DEADB,
    M_INV_TRES,
    M_LAG_E,
    M_LAG_M,
    M_OFF_A,
    M_OFF_PH,
    M_POLES,
    M_RIP,
    M_RIP_K,
    M_TPEAK,
    M_TRES,
    N_INPUT,
    O_ENC_N,
    O_ENC_S,
    O_F_BN,
    O_F_BS,
    O_F_G,
    O_F_HB,
    O_F_MN,
    O_F_MS,
    O_F_NUT,
    O_GRATING,
    O_MU_HB,
    O_MU_NUT,
    O_P_BN,
    O_P_BS,
    O_P_G,
    O_P_HB,
    O_P_MN,
    O_P_MS,
    O_P_NUT,
    O_T_AMB,
    O_TAU_N,
    O_TAU_S,
    O_TEMP_HB,
    O_TEMP_NUT,
    O_TORQUE_N,
    O_TORQUE_S,
    O_W_EXT,
    O_W_MOTOR,
    P_A_NN,
    P_A_NS,
    P_A_RN,
    P_A_RS,
    P_CAPILLARY,
    P_CHILL,
    P_CHILL_CAP,
    P_CHILL_RATE,
    P_CHILL_SET,
    P_COND_HB,
    P_COND_NUT,
    P_COND_RES,
    P_CP,
    P_DT,
    P_DT_CAP_HB,
    P_DT_CAP_NUT,
    P_DT_CAP_RES,
    P_DUAL,
    P_DWELL,
    P_ENC_NOISE,
    P_ENC_Q,
    P_ETA_HB,
    P_ETA_NUT,
    P_G_HB,
    P_G_NUT,
    P_GRAT_NOISE,
    P_GRAT_Q,
    P_GROWTH,
    P_GROWTH_T0,
    P_H,
    P_INV_CAP_HB,
    P_INV_CAP_NUT,
    P_INV_DT,
    P_INV_ENC_Q,
    P_INV_GRAT_Q,
    P_INV_NSUB,
    P_INV_TEMP_Q,
    P_LAMBDA,
    P_LAW,
    P_LEAD,
    P_LUGRE_BN,
    P_LUGRE_BS,
    P_LUGRE_G,
    P_LUGRE_MN,
    P_LUGRE_MS,
    P_MASS,
    P_MOTOR_N,
    P_MOTOR_S,
    P_MU_FLOW_REF,
    P_MU_REF,
    P_NORMAL_LOAD,
    P_NSUB,
    P_PS,
    P_PUMP,
    P_Q_HB,
    P_Q_NUT,
    P_RHO,
    P_SINGLE_INV,
    P_T_REF,
    P_TAMB0,
    P_TAMB_DRIFT,
    P_TEMP_NOISE,
    P_TEMP_Q,
    P_TORQUE_NOISE,
    P_VIB_A,
    P_VIB_W,
    P_WA,
    P_WB,
    S_AGE_BN,
    S_AGE_BS,
    S_AGE_G,
    S_COG_N,
    S_COG_S,
    S_COS_N,
    S_COS_S,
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
    S_T_IN,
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

_GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_CHANNEL = np.uint64(0xD1B54A32D192ED03)
_KEY_SALT = np.uint64(0x5851F42D4C957F2D)
_M1 = np.uint64(0xBF58476D1CE4E5B9)
_M2 = np.uint64(0x94D049BB133111EB)
_S30 = np.uint64(30)
_S27 = np.uint64(27)
_S31 = np.uint64(31)
_S11 = np.uint64(11)
_TWO_PI = 2.0 * math.pi
#: LLVM fast-math flags: contraction and reassociation, but never "no NaN/inf" (the input check relies on it).
_FM = {"nsz", "arcp", "contract", "reassoc"}


@njit(cache=True, inline="always", error_model="numpy", fastmath=_FM)
def _mix64(x: np.uint64) -> np.uint64:  # pragma: no cover - compiled
    x = (x ^ (x >> _S30)) * _M1
    x = (x ^ (x >> _S27)) * _M2
    return x ^ (x >> _S31)


# Acklam's rational approximation of the inverse normal CDF (relative error < 1.2e-9)
_A = (-3.969683028665376e01, 2.209460984245205e02, -2.759285104469687e02, 1.383577518672690e02,
      -3.066479806614716e01, 2.506628277459239e00)
_B = (-5.447609879822406e01, 1.615858368580409e02, -1.556989798598866e02, 6.680131188771972e01,
      -1.328068155288572e01)
_C = (-7.784894002430293e-03, -3.223964580411365e-01, -2.400758277161838e00, -2.549732539343734e00,
      4.374664141464968e00, 2.938163982698783e00)
_D = (7.784695709041462e-03, 3.224671290700398e-01, 2.445134137142996e00, 3.754408661907416e00)
_P_LOW = 0.02425


@njit(cache=True, inline="always", error_model="numpy", fastmath=_FM)
def _inverse_normal_cdf(u: float) -> float:  # pragma: no cover - compiled
    if _P_LOW <= u <= 1.0 - _P_LOW:
        q = u - 0.5
        r = q * q
        num = (((((_A[0] * r + _A[1]) * r + _A[2]) * r + _A[3]) * r + _A[4]) * r + _A[5]) * q
        return num / (((((_B[0] * r + _B[1]) * r + _B[2]) * r + _B[3]) * r + _B[4]) * r + 1.0)
    tail = u if u < 0.5 else 1.0 - u
    q = math.sqrt(-2.0 * math.log(tail))
    x = (((((_C[0] * q + _C[1]) * q + _C[2]) * q + _C[3]) * q + _C[4]) * q + _C[5]) / (
        (((_D[0] * q + _D[1]) * q + _D[2]) * q + _D[3]) * q + 1.0)
    return x if u < 0.5 else -x


@njit(cache=True, inline="always", error_model="numpy", fastmath=_FM)
def _normal_at(base: np.uint64) -> float:  # pragma: no cover - compiled
    """Normal sample of a combined counter: SplitMix64 finaliser, uniform in (0, 1), inverse CDF."""
    return _inverse_normal_cdf((float(_mix64(base) >> _S11) + 0.5) * (1.0 / 9007199254740992.0))


@njit(cache=True, error_model="numpy", fastmath=_FM, _nrt=False)
def counter_normal(key: np.uint64, counter: np.uint64, channel: np.uint64) -> float:  # pragma: no cover
    """Standard normal sample as a pure function of (key, counter, channel).

    The key is hashed first (so nearby keys give unrelated streams); a SplitMix64
    finaliser of the combined counter gives a uniform in (0, 1), mapped to a normal
    by Acklam's inverse-CDF approximation (relative error < 1.2e-9; no rejection,
    no trigonometric calls).
    """
    return _normal_at(_mix64(key ^ _KEY_SALT) + counter * _GOLDEN + channel * _CHANNEL)


@njit(cache=True, error_model="numpy", fastmath=_FM, _nrt=False)
def _sensor_normals(key: np.uint64, counter: np.uint64) -> tuple[float, float, float, float, float]:
    # pragma: no cover - compiled
    """``counter_normal`` of channels 0–4 in one call (the key hashed once): the noise of every step."""
    base = _mix64(key ^ _KEY_SALT) + counter * _GOLDEN
    return (_normal_at(base), _normal_at(base + _CHANNEL), _normal_at(base + np.uint64(2) * _CHANNEL),
            _normal_at(base + np.uint64(3) * _CHANNEL), _normal_at(base + np.uint64(4) * _CHANNEL))


@njit(cache=True, inline="always", error_model="numpy", fastmath=_FM)
def _exp_moderate(x: float) -> float:  # pragma: no cover - compiled
    """exp(x) inline (no libm call) for |x| ≤ 8: Taylor series of exp(x/16), squared four times.

    Relative error below 3e-14 (tested against ``math.exp``); libm beyond |x| = 8.
    Used for the temperature factors, whose arguments are a few tenths at most.
    """
    if abs(x) > 8.0:
        return math.exp(x)
    return exp_series(x)


@njit(cache=True, inline="always", error_model="numpy", fastmath=_FM)
def exp_series(x: float) -> float:  # pragma: no cover - compiled
    """:func:`_exp_moderate`'s series without its branch, for |x| ≤ 8 (callers check; SIMD lanes use it)."""
    y = x * 0.0625
    e = 1.0 + y * (1.0 + y * (1.0 / 2.0 + y * (1.0 / 6.0 + y * (1.0 / 24.0 + y * (1.0 / 120.0 + y * (
        1.0 / 720.0 + y * (1.0 / 5040.0 + y * (1.0 / 40320.0 + y * (1.0 / 362880.0 + y * (
            1.0 / 3628800.0 + y * (1.0 / 39916800.0 + y * (1.0 / 479001600.0 + y * (1.0 / 6227020800.0)))))))))))))
    e = e * e
    e = e * e
    e = e * e
    return e * e


@njit(cache=True, inline="always", error_model="numpy", fastmath=_FM)
def stribeck_g(v: float, fc: float, fs: float, inv_vs: float, delta: float) -> float:  # pragma: no cover
    """Stribeck level g(v) = Fc + (Fs − Fc) exp(−(|v|/vs)^δ) (factors already applied; ``inv_vs`` = 1/vs)."""
    r = abs(v) * inv_vs
    if delta == 1.0:
        s = r
    elif delta == 2.0:
        s = r * r
    else:
        s = r**delta
    if s > 40.0:  # exp(-40) < 5e-18: the Stribeck bump has vanished (fast sliding)
        return fc
    if s < 0.0625:  # in the Stribeck plateau: Taylor series to s^8 (Estrin), relative error < s^9/9! < 5e-17
        s2 = s * s
        s4 = s2 * s2
        return fc + (fs - fc) * (((1.0 - s) + s2 * (0.5 - s * (1.0 / 6.0))) + s4 * (
            ((1.0 / 24.0) - s * (1.0 / 120.0)) + s2 * ((1.0 / 720.0) - s * (1.0 / 5040.0)) + s4 * (1.0 / 40320.0)))
    return fc + (fs - fc) * math.exp(-s)


@njit(cache=True, inline="always", error_model="numpy", fastmath=_FM)
def lugre_substep(z0: float, v0: float, v: float, sig0: float, sig1: float, sig2: float, fc: float, fs: float,
                  inv_vs: float, delta: float, h: float, x_prev: float, e_prev: float
                  ) -> tuple[float, float, float, float]:  # pragma: no cover
    """Exact bristle update over h at frozen mid-point velocity ``v``.

    Returns ``(z⁺, mean friction over h, x, e)`` with ``x = a h`` and ``e = exp(−x)``.
    ``v0`` is the velocity at the start of the sub-step. When the velocity changes
    sign inside the sub-step (``v0`` and the extrapolated end ``2v − v0`` differ in
    sign), the relaxation rate uses the exact mean of |v| over the linear velocity
    ramp instead of |v_mid|, which keeps the step second-order across reversals.
    ``(x_prev, e_prev)`` of the previous sub-step (``x_prev < 0``: none) let
    ``exp(−x)`` be updated by a short series when x barely changed (steady sliding).

    With ``φ₁ = (1 − e)/x`` and ``φ₂ = (x − 1 + e)/x²``: ``z⁺ = e z + φ₁ h v``, the
    mean bristle state is ``z̄ = φ₁ z + φ₂ h v`` and the mean friction
    ``σ0 z̄ + σ1 (z⁺ − z)/h + σ2 v`` is evaluated as
    ``σ2 v + φ₁ (σ0 z + σ1 v − x σ1 z/h) + φ₂ σ0 h v``: the same number, but its
    coefficients are ready before the φ's, which keeps the sub-step's dependency
    chain (and so the integrator's cost) short.
    """
    g = stribeck_g(v, fc, fs, inv_vs, delta)
    v1 = 2.0 * v - v0
    if v0 * v1 < 0.0:
        abs_v = (v0 * v0 + v1 * v1) / (2.0 * abs(v0 - v1))
    else:
        abs_v = abs(v)
    rate_h = sig0 * h * abs_v
    x = rate_h / g
    hv = h * v
    c1z = (sig1 / h) * z0
    k1 = (sig0 * z0 + sig1 * v) - x * c1z  # φ₁'s coefficient in the mean friction
    if x < 0.125:  # φ₂(x) = Σ (−x)^k/(k+2)! to x^9 (Estrin), relative error < x^10/12! < 2e-18
        x2 = x * x
        x4 = x2 * x2
        phi2 = (((0.5 - x * (1.0 / 6.0)) + x2 * ((1.0 / 24.0) - x * (1.0 / 120.0)))
                + x4 * (((1.0 / 720.0) - x * (1.0 / 5040.0)) + x2 * ((1.0 / 40320.0) - x * (1.0 / 362880.0)))
                + (x4 * x4) * ((1.0 / 3628800.0) - x * (1.0 / 39916800.0)))
        phi1 = 1.0 - x * phi2
        e = 1.0 - x * phi1
    else:
        dx = x - x_prev
        if x_prev >= 1e-3 and (abs(dx) < 1e-3 or (abs(dx) < 1e-2 and e_prev < 1e-4)):
            # exp(−x) = e_prev exp(−dx): series error per sub-step < dx^5/120 relative, i.e. < 1e-17 (|dx| < 1e-3),
            # or < 1e-16 absolute where exp(−x) < 1e-4 (fast sliding, |dx| < 1e-2); the chain restarts each period
            dx2 = dx * dx  # Estrin's scheme: a shorter dependency chain than Horner's
            e = e_prev * ((1.0 - dx) + dx2 * ((0.5 - dx * (1.0 / 6.0)) + dx2 * (1.0 / 24.0)))
        else:
            e = math.exp(-x)
        inv_x = g / rate_h  # not 1/x: side by side with x, off the dependency chain
        phi1 = (1.0 - e) * inv_x
        phi2 = ((x - 1.0) + e) * (inv_x * inv_x)
    z1 = e * z0 + phi1 * hv
    return z1, (sig2 * v + phi2 * (sig0 * hv)) + phi1 * k1, x, e


@njit(cache=True, inline="always", error_model="numpy", fastmath=_FM)
def _viscosity(law: float, mu_ref: float, t_ref: float, lam: float, wa: float, wb: float, rho: float,
               temp: float) -> float:  # pragma: no cover
    if law == 0.0:
        return mu_ref * _exp_moderate(-lam * (temp - t_ref))
    nu_cst = 10.0 ** (10.0 ** (wa - wb * math.log10(temp + 273.15))) - 0.7
    return rho * nu_cst * 1e-6


@njit(cache=True, inline="always", error_model="numpy", fastmath=_FM)
def _advance(s: float, c: float, d: float) -> tuple[float, float, float]:  # pragma: no cover - compiled
    """Rotate (sin ψ, cos ψ) by ``d``; also return the sine at the mid-angle, sin(ψ + d/2).

    The mid-angle sine is (sin ψ + sin(ψ + d)) / (2 cos(d/2)), so one rotation per
    sub-step gives both. Taylor series for |d| < 0.3 (truncation errors < 5e-15),
    libm beyond (a cogging harmonic advancing 0.3 rad per sub-step).
    """
    ad = abs(d)
    d2 = d * d
    if ad < 0.03:  # truncation errors < d^7/5040 < 5e-15
        sd = d * (1.0 - d2 / 6.0 * (1.0 - d2 / 20.0))
        cd = 1.0 - d2 / 2.0 * (1.0 - d2 / 12.0 * (1.0 - d2 / 30.0))
        half_sec = 0.5 + d2 * (1.0 / 16.0 + d2 * (5.0 / 768.0 + d2 * (61.0 / 92160.0)))  # 1/(2 cos(d/2))
    elif ad < 0.3:  # truncation errors < d^13/13! < 2e-16
        sd = d * (1.0 - d2 / 6.0 * (1.0 - d2 / 20.0 * (1.0 - d2 / 42.0 * (1.0 - d2 / 72.0 * (1.0 - d2 / 110.0)))))
        cd = 1.0 - d2 / 2.0 * (1.0 - d2 / 12.0 * (1.0 - d2 / 30.0 * (1.0 - d2 / 56.0 * (1.0 - d2 / 90.0 * (
            1.0 - d2 / 132.0)))))
        half_sec = 1.0 / math.sqrt(2.0 + 2.0 * cd)  # 2 cos²(d/2) = 1 + cos d
    else:
        sd = math.sin(d)
        cd = math.cos(d)
        s1 = s * cd + c * sd
        return s1, c * cd - s * sd, s * math.cos(0.5 * d) + c * math.sin(0.5 * d)
    s1 = s * cd + c * sd
    return s1, c * cd - s * sd, (s + s1) * half_sec


@njit(cache=True, inline="always", error_model="numpy", fastmath=_FM)
def _table_force(f_ext: float, vib_ma: float, vib_w: float, t: float) -> float:  # pragma: no cover - compiled
    """Axial force on the table at time ``t``: the input force less the vibration's pseudo-force m a sin(ω t)."""
    if vib_ma == 0.0:
        return f_ext
    return f_ext - vib_ma * math.sin(vib_w * t)


@njit(cache=True, inline="always", error_model="numpy", fastmath=_FM)
def _quantize(value: float, q: float, inv_q: float) -> float:  # pragma: no cover
    return q * math.floor(value * inv_q + 0.5)


@njit(cache=True, error_model="numpy", fastmath=_FM, _nrt=False)
def step_batch(state: np.ndarray, params: np.ndarray, inputs: np.ndarray, keys: np.ndarray,
               out: np.ndarray) -> int:  # pragma: no cover - compiled
    """Advance every plant one control period in place; return 0, or 1 + index of a plant with bad input."""
    code = first_bad_input(inputs)
    if code != 0:
        return code
    for i in range(state.shape[0]):
        step_one(state[i], params[i], inputs[i], keys[i], out[i])
    return 0


@njit(cache=True, inline="always", error_model="numpy")
def first_bad_input(inputs: np.ndarray) -> int:  # pragma: no cover - compiled
    """0, or 1 + index of the first plant with a non-finite input (checked before any plant moves)."""
    for i in range(inputs.shape[0]):
        for j in range(N_INPUT):
            if not math.isfinite(inputs[i, j]):
                return i + 1
    return 0


@njit(cache=True, error_model="numpy", fastmath=_FM, _nrt=False)
def step_one(st: np.ndarray, prm: np.ndarray, u: np.ndarray, key: np.uint64, out: np.ndarray) -> None:
    # pragma: no cover - compiled
    """Advance one rigid plant one control period: one compiled body for every batch (serial or threaded)."""
    _step_one(st, prm, u, key, out)


@njit(cache=True, inline="always", error_model="numpy", fastmath=_FM)
def _lugre_factors(prm: np.ndarray, off: int, temp: float, load: float) -> tuple[float, float, float]:
    # pragma: no cover - compiled
    """Coulomb and static levels Fc, Fs [N·m or N] at the temperature and load factors, and the viscous σ2(T)."""
    dtemp = temp - prm[off + L_T0]
    load_factor = (load + prm[off + L_NPRE]) * prm[off + L_INV_LOAD]
    scale = _exp_moderate(-prm[off + L_KAPPA] * dtemp) * load_factor
    sig2 = prm[off + L_SIG2] * _exp_moderate(-prm[off + L_LAMG] * dtemp)
    return prm[off + L_FC] * scale, prm[off + L_FS] * scale, sig2


@njit(cache=True, inline="always", error_model="numpy", fastmath=_FM)
def _lugre_constants(prm: np.ndarray, off: int) -> tuple[float, float, float, float]:  # pragma: no cover
    """Bristle stiffness σ0, micro-damping σ1, reciprocal Stribeck speed 1/vs and exponent δ of a LuGre component."""
    return prm[off + L_SIG0], prm[off + L_SIG1], prm[off + L_INV_VS], prm[off + L_DELTA]


@njit(cache=True, inline="always", error_model="numpy", fastmath=_FM)
def _command(u: float, prm: np.ndarray, off: int, theta: float, omega: float, key: np.uint64, step: float
             ) -> float:  # pragma: no cover - compiled
    """Torque [N·m] the current loop tracks over this plant step.

    The normalised command saturated to [−1, 1] times the peak torque; with an analog interface plus its input
    noise (saturated again); quantised to the drive's torque resolution and passed through its smooth dead
    zone at zero current (each only when set). Then the current loop's own errors (docs/physics.md §13): the
    loop makes the *measured* current follow the command, so the phase-current sensors' offset and gain
    mismatch appear in the realised torque as ripple at 1× and 2× the electrical angle (taken at the step's
    mid-point from the motor's angle ``theta`` and speed ``omega``), and the current noise as a torque error
    drawn each step (counter-based normals of the plant's ``key`` and ``step``, the motor's own channels).
    """
    peak = prm[off + M_TPEAK]
    c = min(1.0, max(-1.0, u)) * peak
    current = prm[off + M_CUR] != 0.0
    if current and prm[off + M_ANOISE] != 0.0:
        n_in = counter_normal(key, np.uint64(step), np.uint64(prm[off + M_CHANNEL]))
        c = min(peak, max(-peak, c + prm[off + M_ANOISE] * n_in))
    if prm[off + M_TRES] != 0.0:
        c = prm[off + M_TRES] * math.floor(c * prm[off + M_INV_TRES] + 0.5)
    if prm[off + M_DEADB] != 0.0:
        r = c * prm[off + M_INV_DEADB]
        c = c * (1.0 - _exp_moderate(-r * r)) if r * r < 8.0 else c * (1.0 - math.exp(-r * r))
    if current:
        theta_e = prm[off + M_POLES] * (theta + 0.5 * prm[P_DT] * omega)
        c += c * prm[off + M_GAIN_A] * math.sin(2.0 * theta_e + prm[off + M_GAIN_PH])
        c += prm[off + M_OFF_A] * math.sin(theta_e + prm[off + M_OFF_PH])
        if prm[off + M_CNOISE] != 0.0:
            c += prm[off + M_CNOISE] * counter_normal(key, np.uint64(step), np.uint64(prm[off + M_CHANNEL] + 1.0))
    return c


@njit(cache=True, inline="always", error_model="numpy", fastmath=_FM)
def _film_coefficients(prm: np.ndarray, t_nut: float, t_hb: float) -> tuple[float, float, float, float]:
    # pragma: no cover - compiled
    """Oil viscosities μ_nut, μ_hb [Pa·s] at the node temperatures and the film coefficients c = G μ [N·m·s/rad]."""
    law, mu_ref, t_ref, lam = prm[P_LAW], prm[P_MU_REF], prm[P_T_REF], prm[P_LAMBDA]
    wa, wb, rho = prm[P_WA], prm[P_WB], prm[P_RHO]
    mu_nut = _viscosity(law, mu_ref, t_ref, lam, wa, wb, rho, t_nut)
    mu_hb = _viscosity(law, mu_ref, t_ref, lam, wa, wb, rho, t_hb)
    return mu_nut, mu_hb, prm[P_G_NUT] * mu_nut, prm[P_G_HB] * mu_hb


@njit(cache=True, inline="always", error_model="numpy", fastmath=_FM)
def _substep_gains(prm: np.ndarray, h: float) -> tuple[float, float, float, float, float,
                                                       float, float, float, float, float]:  # pragma: no cover
    """Speed change per unit generalised torque over a sub-step, h·A [rad/s per N·m], then over half of one, ½h·A."""
    k_ns, k_nn, k_rs, k_rn, k_single = (h * prm[P_A_NS], h * prm[P_A_NN], h * prm[P_A_RS], h * prm[P_A_RN],
                                        h * prm[P_SINGLE_INV])
    return k_ns, k_nn, k_rs, k_rn, k_single, 0.5 * k_ns, 0.5 * k_nn, 0.5 * k_rs, 0.5 * k_rn, 0.5 * k_single


@njit(cache=True, inline="always", error_model="numpy", fastmath=_FM)
def _update_coefficients(dual: bool, p: float, k_ns: float, k_nn: float, k_rs: float, k_rn: float,
                         k_single: float) -> tuple[float, float, float, float, float, float]:  # pragma: no cover
    """Coefficients (cn, cr) of ω⁺ = ω⁰ + c·u in the forces u = (F_bs − τcog,s, F_g, F_bn − τcog,n) [rad/s per N·m]."""
    if dual:
        cn_s, cn_g, cn_n = -k_ns, p * (k_nn - k_ns), -k_nn
        cr_s, cr_g, cr_n = -k_rs, p * (k_rn - k_rs), -k_rn
    else:
        cn_s = cn_g = cn_n = 0.0
        cr_s, cr_g, cr_n = -k_single, -p * k_single, 0.0
    return cn_s, cn_g, cn_n, cr_s, cr_g, cr_n


@njit(cache=True, inline="always", error_model="numpy", fastmath=_FM)
def _predictor_coefficients(p: float, c_nut: float, c_hb: float, cn_s: float, cn_g: float, cn_n: float, cr_s: float,
                            cr_g: float, cr_n: float) -> tuple[float, float, float, float, float, float]:
    # pragma: no cover - compiled
    """Coefficients (qs, qn) of the forces u in the next predictor's generalised torques Q_s, Q_n [1, N·m/N]."""
    qs_s, qs_g, qs_n = -1.0 - c_nut * cr_s, -p - c_nut * cr_g, -c_nut * cr_n
    qn_s, qn_g, qn_n = c_nut * cr_s - c_hb * cn_s, p + c_nut * cr_g - c_hb * cn_g, -1.0 + c_nut * cr_n - c_hb * cn_n
    return qs_s, qs_g, qs_n, qn_s, qn_g, qn_n


@njit(cache=True, inline="always", error_model="numpy", fastmath=_FM)
def _gain_step(w: float, k_s: float, q_s: float, k_n: float, q_n: float) -> float:  # pragma: no cover - compiled
    """Speed [rad/s] (or its coefficient) advanced by gains times torques [N·m]: w + (k_s Q_s + k_n Q_n)."""
    return w + (k_s * q_s + k_n * q_n)


@njit(cache=True, inline="always", error_model="numpy", fastmath=_FM)
def _midpoint_coefficients(dual: bool, p: float, c_nut: float, c_hb: float, m_ns: float, m_nn: float, m_rs: float,
                           m_rn: float, m_single: float, cn_s: float, cn_g: float, cn_n: float, cr_s: float,
                           cr_g: float, cr_n: float) -> tuple[float, float, float, float, float, float]:
    # pragma: no cover - compiled
    """Coefficients (dn, dr) of u in the next mid-point speeds: the update's c plus ½h·A times the predictor's q."""
    qs_s, qs_g, qs_n, qn_s, qn_g, qn_n = _predictor_coefficients(p, c_nut, c_hb, cn_s, cn_g, cn_n, cr_s, cr_g, cr_n)
    if dual:
        dn_s, dn_g, dn_n = (_gain_step(cn_s, m_ns, qs_s, m_nn, qn_s), _gain_step(cn_g, m_ns, qs_g, m_nn, qn_g),
                            _gain_step(cn_n, m_ns, qs_n, m_nn, qn_n))
        dr_s, dr_g, dr_n = (_gain_step(cr_s, m_rs, qs_s, m_rn, qn_s), _gain_step(cr_g, m_rs, qs_g, m_rn, qn_g),
                            _gain_step(cr_n, m_rs, qs_n, m_rn, qn_n))
    else:
        dn_s = dn_g = dn_n = 0.0
        dr_s, dr_g, dr_n = cr_s + m_single * qs_s, cr_g + m_single * qs_g, cr_n + m_single * qs_n
    return dn_s, dn_g, dn_n, dr_s, dr_g, dr_n


@njit(cache=True, inline="always", error_model="numpy", fastmath=_FM)
def _lag(cmd: float, tm: float, lag: float) -> float:  # pragma: no cover - compiled
    """Current-loop torque [N·m] after the exact first-order lag: cmd + (T_m − cmd)·lag (end value or sub-step mean)."""
    return cmd + (tm - cmd) * lag


@njit(cache=True, inline="always", error_model="numpy", fastmath=_FM)
def _cogging(tmean: float, rip: float, amp: float, s_mid: float) -> float:  # pragma: no cover - compiled
    """Cogging and ripple torque [N·m] at the mid-angle sine: (r T̄_m + A_cog) sin ψ_mid."""
    return tmean * rip * s_mid + amp * s_mid


@njit(cache=True, inline="always", error_model="numpy", fastmath=_FM)
def _cogging2(tmean: float, rip: float, amp: float, s_mid: float, r_mid: float) -> float:  # pragma: no cover
    """Cogging and ripple [N·m] at their own harmonics: A_cog sin ψ_mid + r T̄_m sin ψ_rip,mid."""
    return tmean * rip * r_mid + amp * s_mid


@njit(cache=True, inline="always", error_model="numpy", fastmath=_FM)
def _force_step(w0: float, c_s: float, c_n: float, c_g: float, u_s: float, u_n: float, f_g: float) -> float:
    # pragma: no cover - compiled
    """A speed [rad/s] from its friction-free part w0 plus its terms c·u linear in the bearing and guide forces."""
    return w0 + ((c_s * u_s + c_n * u_n) + c_g * f_g)


@njit(cache=True, inline="always", error_model="numpy", fastmath=_FM)
def _film_node_flow(eta: float, ps: float, q: float, rho_cp: float, temp: float, t_in: float, cond: float,
                    t_amb: float) -> float:  # pragma: no cover - compiled
    """Heat flow [W] into an oil-film node besides shear: throttling η p_s Q less oil enthalpy and convection."""
    return eta * ps * q - rho_cp * q * (temp - t_in) - cond * (temp - t_amb)


@njit(cache=True, inline="always", error_model="numpy", fastmath=_FM)
def _rolling_node(prm: np.ndarray, off: int, temp: float, energy: float, t_amb: float) -> float:  # pragma: no cover
    """Temperature [°C] of a rolling node after one period: T + E/C − G (T − T_amb) dt/C."""
    return temp + (energy * prm[off + L_INV_CAP] - prm[off + L_COND] * (temp - t_amb) * prm[off + L_DT_CAP])


@njit(cache=True, inline="always", error_model="numpy", fastmath=_FM)
def _motor_bearings_end(st: np.ndarray, prm: np.ndarray, out: np.ndarray, mbf_s: bool, mbf_n: bool, z_ms: float,
                        z_mn: float, f_ms: float, f_mn: float, e_ms: float, e_mn: float, sum_f_ms: float,
                        sum_f_mn: float, t_amb: float) -> None:  # pragma: no cover - compiled
    """The motors' bearing friction after a period: bristles, friction memory, node temperatures, outputs."""
    if mbf_s:
        st[S_Z_MS], st[S_F_MS] = z_ms, f_ms
        st[S_T_MS] = _rolling_node(prm, P_LUGRE_MS, st[S_T_MS], e_ms, t_amb)
    if mbf_n:
        st[S_Z_MN], st[S_F_MN] = z_mn, f_mn
        st[S_T_MN] = _rolling_node(prm, P_LUGRE_MN, st[S_T_MN], e_mn, t_amb)
    inv_n, inv_dt = prm[P_INV_NSUB], prm[P_INV_DT]
    out[O_F_MS], out[O_F_MN] = sum_f_ms * inv_n, sum_f_mn * inv_n
    out[O_P_MS], out[O_P_MN] = e_ms * inv_dt, e_mn * inv_dt


@njit(cache=True, inline="always", error_model="numpy", fastmath=_FM)
def _renormalise(s: float, c: float) -> tuple[float, float]:  # pragma: no cover - compiled
    """(sin ψ, cos ψ) back onto the unit circle: one Newton step on 1/|.| (rotation rounding is ~1e-16)."""
    r = 1.5 - 0.5 * (s * s + c * c)
    return s * r, c * r


@njit(cache=True, inline="always", error_model="numpy", fastmath=_FM)
def _dwell_static(prm: np.ndarray, off: int, fs: float, age: float) -> float:  # pragma: no cover - compiled
    """Static level Fs [N or N·m] raised by the contact age θ [s]: Fs (1 + (r − 1) θ/(θ + γ)) (unchanged when off)."""
    r1 = prm[off + L_DW_R1]
    if r1 == 0.0:
        return fs
    return fs * (1.0 + r1 * age / (age + prm[off + L_DW_GAMMA]))


@njit(cache=True, inline="always", error_model="numpy", fastmath=_FM)
def _contact_age(prm: np.ndarray, off: int, age: float, disp: float, dt: float) -> float:  # pragma: no cover
    """Contact age [s] after a period with displacement ``disp`` [m or rad].

    Below the Stribeck velocity (sticking, pre-sliding and creep) the contacts age, θ += dt; at or above it
    they slide and renew over the slip D_c: dθ/dt = 1 − |v̄| θ / D_c at the period's mean speed v̄ = disp/dt
    (steady sliding: θ = D_c/|v̄|).
    """
    if prm[off + L_DW_R1] == 0.0:
        return age
    slip = abs(disp)
    if slip * prm[off + L_INV_VS] < dt:
        return age + dt
    x = slip * prm[off + L_INV_DC]
    return age * math.exp(-x) + dt * (-math.expm1(-x) / x)


@njit(cache=True, inline="always", error_model="numpy", fastmath=_FM)
def table_with_growth(prm: np.ndarray, x: float, t_screw: float) -> float:  # pragma: no cover - compiled
    """Table position [m] with the screw's thermal growth α L (T − T_ref) added (``x`` unchanged when it is off)."""
    g = prm[P_GROWTH]
    if g == 0.0:
        return x
    return x + g * (t_screw - prm[P_GROWTH_T0])


@njit(cache=True, inline="always", error_model="numpy", fastmath=_FM)
def _thermal_step(st: np.ndarray, prm: np.ndarray, t0: float, e_bs: float, e_g: float, e_bn: float, e_nut: float,
                  e_hb: float) -> float:  # pragma: no cover - compiled
    """Step the thermal nodes one control period on the energies [J] dissipated in it; return the ambient [°C]."""
    rho_cp = prm[P_RHO] * prm[P_CP]
    t_amb = prm[P_TAMB0] + prm[P_TAMB_DRIFT] * t0
    ps = prm[P_PS]
    q_nut, q_hb = prm[P_Q_NUT], prm[P_Q_HB]
    t_in = st[S_T_IN]
    t_nut, t_hb = st[S_T_NUT], st[S_T_HB]
    if prm[P_CAPILLARY] != 0.0:  # capillary restrictors: Q ∝ 1/μ at the supply temperature
        scale = prm[P_MU_FLOW_REF] / _viscosity(prm[P_LAW], prm[P_MU_REF], prm[P_T_REF], prm[P_LAMBDA], prm[P_WA],
                                                prm[P_WB], prm[P_RHO], t_in)
        q_nut, q_hb = q_nut * scale, q_hb * scale
    # (each oil node: T += E/C + Q dt/C, Q the heat flows other than the period's dissipated energy E, in W)
    flow_nut = _film_node_flow(prm[P_ETA_NUT], ps, q_nut, rho_cp, t_nut, t_in, prm[P_COND_NUT], t_amb)
    flow_hb = _film_node_flow(prm[P_ETA_HB], ps, q_hb, rho_cp, t_hb, t_in, prm[P_COND_HB], t_amb)
    heat_in = prm[P_PUMP] + (1.0 - prm[P_ETA_NUT]) * ps * q_nut + (1.0 - prm[P_ETA_HB]) * ps * q_hb \
        + rho_cp * (q_nut * (t_nut - t_in) + q_hb * (t_hb - t_in)) - prm[P_COND_RES] * (t_in - t_amb)
    st[S_T_NUT] = t_nut + (e_nut * prm[P_INV_CAP_NUT] + flow_nut * prm[P_DT_CAP_NUT])
    st[S_T_HB] = t_hb + (e_hb * prm[P_INV_CAP_HB] + flow_hb * prm[P_DT_CAP_HB])
    t_in_new = t_in + heat_in * prm[P_DT_CAP_RES]
    if prm[P_CHILL] != 0.0:
        # cooling-only chiller: removes what takes the supply towards its setpoint with its time
        # constant, within its capacity
        target = t_in - (t_in - prm[P_CHILL_SET]) * prm[P_CHILL_RATE]
        removal = min(max((t_in_new - target) / prm[P_DT_CAP_RES], 0.0), prm[P_CHILL_CAP])
        t_in_new -= removal * prm[P_DT_CAP_RES]
    st[S_T_IN] = t_in_new
    st[S_T_BS] = _rolling_node(prm, P_LUGRE_BS, st[S_T_BS], e_bs, t_amb)
    st[S_T_G] = _rolling_node(prm, P_LUGRE_G, st[S_T_G], e_g, t_amb)
    st[S_T_BN] = _rolling_node(prm, P_LUGRE_BN, st[S_T_BN], e_bn, t_amb)
    return t_amb


@njit(cache=True, inline="always", error_model="numpy", fastmath=_FM)
def _write_outputs(st: np.ndarray, prm: np.ndarray, key: np.uint64, out: np.ndarray, th_n: float, phi: float,
                   x_table: float, tm_s: float, tm_n: float, sum_tau_s: float, sum_tau_n: float, sum_f_bs: float,
                   sum_f_g: float, sum_f_bn: float, sum_f_nut: float, sum_f_hb: float, e_bs: float, e_g: float,
                   e_bn: float, e_nut: float, e_hb: float, mu_nut: float, mu_hb: float, w_motor: float, w_ext: float,
                   t_amb: float) -> None:  # pragma: no cover - compiled
    """Sensor readings (counter-based noise, one channel per source) and the period's diagnostics.

    The encoders read the motor angles, the grating the table position ``x_table`` [m].
    """
    ctr = np.uint64(st[S_STEP])
    n_grat, n_tq_s, n_tq_n, n_t_nut, n_t_hb = _sensor_normals(key, ctr)
    th_s = th_n + phi
    q_enc, iq_enc = prm[P_ENC_Q], prm[P_INV_ENC_Q]
    enc_noise = prm[P_ENC_NOISE]
    if enc_noise > 0.0:
        n_enc_s = counter_normal(key, ctr, np.uint64(5))
        n_enc_n = counter_normal(key, ctr, np.uint64(6))
        out[O_ENC_S] = _quantize(th_s + enc_noise * n_enc_s, q_enc, iq_enc)
        out[O_ENC_N] = _quantize(th_n + enc_noise * n_enc_n, q_enc, iq_enc)
    else:
        out[O_ENC_S] = _quantize(th_s, q_enc, iq_enc)
        out[O_ENC_N] = _quantize(th_n, q_enc, iq_enc)
    out[O_GRATING] = _quantize(x_table + prm[P_GRAT_NOISE] * n_grat, prm[P_GRAT_Q], prm[P_INV_GRAT_Q])
    tn = prm[P_TEMP_NOISE]
    tq, iq = prm[P_TEMP_Q], prm[P_INV_TEMP_Q]
    out[O_TEMP_NUT] = _quantize(st[S_T_NUT] + tn * n_t_nut, tq, iq)
    out[O_TEMP_HB] = _quantize(st[S_T_HB] + tn * n_t_hb, tq, iq)
    qn = prm[P_TORQUE_NOISE]
    out[O_TORQUE_S] = tm_s + qn * n_tq_s
    out[O_TORQUE_N] = tm_n + qn * n_tq_n
    # diagnostics: means over the control period
    inv_n = prm[P_INV_NSUB]
    out[O_TAU_S] = sum_tau_s * inv_n
    out[O_TAU_N] = sum_tau_n * inv_n
    out[O_F_BS] = sum_f_bs * inv_n
    out[O_F_G] = sum_f_g * inv_n
    out[O_F_BN] = sum_f_bn * inv_n
    out[O_F_NUT] = sum_f_nut * inv_n
    out[O_F_HB] = sum_f_hb * inv_n
    inv_dt = prm[P_INV_DT]
    out[O_P_BS] = e_bs * inv_dt
    out[O_P_G] = e_g * inv_dt
    out[O_P_BN] = e_bn * inv_dt
    out[O_P_NUT] = e_nut * inv_dt
    out[O_P_HB] = e_hb * inv_dt
    out[O_MU_NUT] = mu_nut
    out[O_MU_HB] = mu_hb
    out[O_W_MOTOR] = w_motor
    out[O_W_EXT] = w_ext
    out[O_T_AMB] = t_amb


@njit(cache=True, inline="always", error_model="numpy", fastmath=_FM)
def _step_one(st: np.ndarray, prm: np.ndarray, u: np.ndarray, key: np.uint64, out: np.ndarray) -> None:
    # pragma: no cover - compiled
    """Advance one plant one control period in place and write its outputs (steps 1–5 of the module docstring)."""
    p = prm[P_LEAD]
    h = prm[P_H]
    dt = prm[P_DT]
    nsub = int(prm[P_NSUB])
    dual = prm[P_DUAL] != 0.0
    t0 = st[S_STEP] * dt
    cmd_s = _command(u[U_SCREW], prm, P_MOTOR_S, st[S_THETA_N] + st[S_PHI], st[S_OMEGA_N] + st[S_OMEGA_R], key,
                     st[S_STEP])
    cmd_n = _command(u[U_NUT], prm, P_MOTOR_N, st[S_THETA_N], st[S_OMEGA_N], key, st[S_STEP]) if dual else 0.0
    f_ext = u[U_FORCE]
    # temperature- and load-dependent coefficients, held over the control period
    mu_nut, mu_hb, c_nut, c_hb = _film_coefficients(prm, st[S_T_NUT], st[S_T_HB])
    fc_bs, fs_bs, s2_bs = _lugre_factors(prm, P_LUGRE_BS, st[S_T_BS], abs(f_ext))
    fc_g, fs_g, s2_g = _lugre_factors(prm, P_LUGRE_G, st[S_T_G], prm[P_NORMAL_LOAD])
    fc_bn, fs_bn, s2_bn = _lugre_factors(prm, P_LUGRE_BN, st[S_T_BN], 0.0)
    dwell = prm[P_DWELL] != 0.0
    if dwell:  # rising static friction: Fs held over the period at the contact ages
        fs_bs = _dwell_static(prm, P_LUGRE_BS, fs_bs, st[S_AGE_BS])
        fs_g = _dwell_static(prm, P_LUGRE_G, fs_g, st[S_AGE_G])
        fs_bn = _dwell_static(prm, P_LUGRE_BN, fs_bn, st[S_AGE_BN])
    sig0_bs, sig1_bs, ivs_bs, d_bs = _lugre_constants(prm, P_LUGRE_BS)
    sig0_g, sig1_g, ivs_g, d_g = _lugre_constants(prm, P_LUGRE_G)
    sig0_bn, sig1_bn, ivs_bn, d_bn = _lugre_constants(prm, P_LUGRE_BN)
    k_ns, k_nn, k_rs, k_rn, k_single, m_ns, m_nn, m_rs, m_rn, m_single = _substep_gains(prm, h)
    lag_e_s, lag_m_s = prm[P_MOTOR_S + M_LAG_E], prm[P_MOTOR_S + M_LAG_M]
    lag_e_n, lag_m_n = prm[P_MOTOR_N + M_LAG_E], prm[P_MOTOR_N + M_LAG_M]
    vib_ma, vib_w = prm[P_MASS] * prm[P_VIB_A], prm[P_VIB_W]

    th_n, phi, w_n, w_r = st[S_THETA_N], st[S_PHI], st[S_OMEGA_N], st[S_OMEGA_R]
    z_bs, z_g, z_bn = st[S_Z_BS], st[S_Z_G], st[S_Z_BN]
    tm_s, tm_n = st[S_TM_S], st[S_TM_N]
    f_bs, f_g, f_bn = st[S_F_BS], st[S_F_G], st[S_F_BN]
    cog_s, cog_n = st[S_COG_S], st[S_COG_N]
    # cogging/ripple phase of each motor, advanced by rotation through the sub-steps
    amp_s, rip_s, kc_s = prm[P_MOTOR_S + M_COG_A], prm[P_MOTOR_S + M_RIP], prm[P_MOTOR_S + M_COG_K]
    amp_n, rip_n, kc_n = prm[P_MOTOR_N + M_COG_A], prm[P_MOTOR_N + M_RIP], prm[P_MOTOR_N + M_COG_K]
    has_cog_s = amp_s != 0.0 or rip_s != 0.0
    has_cog_n = dual and (amp_n != 0.0 or rip_n != 0.0)
    sin_s, cos_s, sin_n, cos_n = st[S_SIN_S], st[S_COS_S], st[S_SIN_N], st[S_COS_N]
    kr_s, kr_n = prm[P_MOTOR_S + M_RIP_K], prm[P_MOTOR_N + M_RIP_K]
    rsin_s, rcos_s, rsin_n, rcos_n = st[S_RSIN_S], st[S_RCOS_S], st[S_RSIN_N], st[S_RCOS_N]
    e_bs = e_g = e_bn = e_nut = e_hb = 0.0
    x_bs = x_g = x_bn = -1.0  # no previous sub-step: exp(−x) afresh (the series chain stays ≤ one period long)
    e_bs_ = e_g_ = e_bn_ = 1.0
    w_motor = w_ext = 0.0
    sum_tau_s = sum_tau_n = sum_f_nut = sum_f_hb = 0.0
    sum_f_bs = sum_f_g = sum_f_bn = 0.0
    # The velocity updates and the next sub-step's predicted mid-point velocities are linear in the
    # bearing and guide forces u = (f_bs − cog_s, f_g, f_bn − cog_n); with their coefficients formed
    # here, once per period, those forces (the end of each sub-step's dependency chain through the
    # bristles) enter last and once, which keeps the sub-step's critical path short.
    cn_s, cn_g, cn_n, cr_s, cr_g, cr_n = _update_coefficients(dual, p, k_ns, k_nn, k_rs, k_rn, k_single)
    dn_s, dn_g, dn_n, dr_s, dr_g, dr_n = _midpoint_coefficients(dual, p, c_nut, c_hb, m_ns, m_nn, m_rs, m_rn,
                                                                m_single, cn_s, cn_g, cn_n, cr_s, cr_g, cr_n)

    # 1. predictor of the first sub-step from the previous sub-step's mean friction and cogging
    #    (first-order accurate); later sub-steps get theirs from the step before
    f_table = _table_force(f_ext, vib_ma, vib_w, t0 + 0.5 * h)
    tmean_s = _lag(cmd_s, tm_s, lag_m_s)
    table = p * (f_g - f_table)
    q_s0 = (tmean_s + cog_s - f_bs - table) - c_nut * w_r
    if dual:
        tmean_n = _lag(cmd_n, tm_n, lag_m_n)
        q_n0 = (tmean_n + cog_n - f_bn + table) + (c_nut * w_r - c_hb * w_n)
        wn_mid = _gain_step(w_n, m_ns, q_s0, m_nn, q_n0)
        wr_mid = _gain_step(w_r, m_rs, q_s0, m_rn, q_n0)
    else:
        tmean_n = 0.0
        wn_mid = 0.0
        wr_mid = w_r + m_single * q_s0
    for k in range(nsub):
        ws_mid = wn_mid + wr_mid
        # 2. bristles, exact at frozen mid-point velocity
        z_bs, f_bs, x_bs, e_bs_ = lugre_substep(z_bs, w_n + w_r, ws_mid, sig0_bs, sig1_bs, s2_bs, fc_bs, fs_bs,
                                                 ivs_bs, d_bs, h, x_bs, e_bs_)
        z_g, f_g, x_g, e_g_ = lugre_substep(z_g, p * w_r, p * wr_mid, sig0_g, sig1_g, s2_g, fc_g, fs_g, ivs_g, d_g,
                                            h, x_g, e_g_)
        # 3. motors: exact first-order lag; cogging at the mid-point angle, from the same rotation
        #    that advances the phase
        tm_s = _lag(cmd_s, tm_s, lag_e_s)
        if has_cog_s:
            sin_s, cos_s, s_mid = _advance(sin_s, cos_s, h * kc_s * ws_mid)
            if kr_s != 0.0:  # the ripple at its own (electrical) harmonic
                rsin_s, rcos_s, r_mid = _advance(rsin_s, rcos_s, h * kr_s * ws_mid)
                cog_s = _cogging2(tmean_s, rip_s, amp_s, s_mid, r_mid)
            else:
                cog_s = _cogging(tmean_s, rip_s, amp_s, s_mid)
        tau_s = tmean_s + cog_s
        f_nut = c_nut * wr_mid
        # next sub-step's forcing (after the last sub-step the next predictor is not used)
        f_table1 = f_ext if k + 1 == nsub else _table_force(f_ext, vib_ma, vib_w, t0 + (k + 1.5) * h)
        tmean_s1 = _lag(cmd_s, tm_s, lag_m_s)
        # 4. mechanics: the friction-free parts of the velocity update and of the next predictor,
        #    then the forces u
        a_s = (tmean_s + p * f_table) - f_nut
        b_s = tmean_s1 + p * f_table1
        if dual:
            z_bn, f_bn, x_bn, e_bn_ = lugre_substep(z_bn, w_n, wn_mid, sig0_bn, sig1_bn, s2_bn, fc_bn, fs_bn,
                                                     ivs_bn, d_bn, h, x_bn, e_bn_)
            tm_n = _lag(cmd_n, tm_n, lag_e_n)
            if has_cog_n:
                sin_n, cos_n, s_mid = _advance(sin_n, cos_n, h * kc_n * wn_mid)
                if kr_n != 0.0:
                    rsin_n, rcos_n, r_mid = _advance(rsin_n, rcos_n, h * kr_n * wn_mid)
                    cog_n = _cogging2(tmean_n, rip_n, amp_n, s_mid, r_mid)
                else:
                    cog_n = _cogging(tmean_n, rip_n, amp_n, s_mid)
            tau_n = tmean_n + cog_n
            f_hb = c_hb * wn_mid
            tmean_n1 = _lag(cmd_n, tm_n, lag_m_n)
            a_n = (tmean_n - p * f_table) + (f_nut - f_hb)
            w_n0 = _gain_step(w_n, k_ns, a_s, k_nn, a_n)
            w_r0 = _gain_step(w_r, k_rs, a_s, k_rn, a_n)
            b_n = (tmean_n1 - p * f_table1) + (c_nut * w_r0 - c_hb * w_n0)
            b_s -= c_nut * w_r0
            wn_p = _gain_step(w_n0, m_ns, b_s, m_nn, b_n)
            wr_p = _gain_step(w_r0, m_rs, b_s, m_rn, b_n)
        else:
            tau_n = 0.0
            f_hb = 0.0
            tmean_n1 = 0.0
            w_n0 = 0.0
            w_r0 = w_r + k_single * a_s
            b_s -= c_nut * w_r0
            wn_p = 0.0
            wr_p = w_r0 + m_single * b_s
        u_s, u_n = f_bs - cog_s, f_bn - cog_n
        w_n1 = _force_step(w_n0, cn_s, cn_n, cn_g, u_s, u_n, f_g)
        w_r1 = _force_step(w_r0, cr_s, cr_n, cr_g, u_s, u_n, f_g)
        wn_bar = 0.5 * (w_n + w_n1)
        wr_bar = 0.5 * (w_r + w_r1)
        ws_bar = wn_bar + wr_bar
        th_n += h * wn_mid  # positions with the mid-point velocities, as the bristles and cogging phase
        phi += h * wr_mid
        w_n, w_r = w_n1, w_r1
        wn_mid = _force_step(wn_p, dn_s, dn_n, dn_g, u_s, u_n, f_g)
        wr_mid = _force_step(wr_p, dr_s, dr_n, dr_g, u_s, u_n, f_g)
        # energy ledger: powers with the trapezoid velocities (closes exactly with the kinetic energy),
        # summed here and scaled by h (and the lead ratio) once after the loop
        e_bs += f_bs * ws_bar
        e_g += f_g * wr_bar
        e_bn += f_bn * wn_bar
        e_nut += f_nut * wr_bar
        e_hb += f_hb * wn_bar
        w_motor += tau_s * ws_bar + tau_n * wn_bar
        w_ext += f_table * wr_bar
        sum_tau_s += tau_s
        sum_tau_n += tau_n
        sum_f_nut += f_nut
        sum_f_hb += f_hb
        sum_f_bs += f_bs
        sum_f_g += f_g
        sum_f_bn += f_bn
        tmean_s, tmean_n, f_table = tmean_s1, tmean_n1, f_table1
    hp = h * p
    e_bs, e_g, e_bn, e_nut, e_hb = h * e_bs, hp * e_g, h * e_bn, h * e_nut, h * e_hb
    w_motor, w_ext = h * w_motor, hp * w_ext

    # 5. thermal nodes: explicit step at the control rate, driven by the period's dissipated energy
    t_amb = _thermal_step(st, prm, t0, e_bs, e_g, e_bn, e_nut, e_hb)

    if dwell:  # contact ages, from each component's displacement over the period
        d_th, d_phi = th_n - st[S_THETA_N], phi - st[S_PHI]
        st[S_AGE_BS] = _contact_age(prm, P_LUGRE_BS, st[S_AGE_BS], d_th + d_phi, dt)
        st[S_AGE_G] = _contact_age(prm, P_LUGRE_G, st[S_AGE_G], p * d_phi, dt)
        st[S_AGE_BN] = _contact_age(prm, P_LUGRE_BN, st[S_AGE_BN], d_th, dt)
    st[S_THETA_N], st[S_PHI], st[S_OMEGA_N], st[S_OMEGA_R] = th_n, phi, w_n, w_r
    st[S_Z_BS], st[S_Z_G], st[S_Z_BN] = z_bs, z_g, z_bn
    st[S_TM_S], st[S_TM_N] = tm_s, tm_n
    st[S_F_BS], st[S_F_G], st[S_F_BN] = f_bs, f_g, f_bn
    st[S_COG_S], st[S_COG_N] = cog_s, cog_n
    st[S_SIN_S], st[S_COS_S] = _renormalise(sin_s, cos_s)
    st[S_SIN_N], st[S_COS_N] = _renormalise(sin_n, cos_n)
    if kr_s != 0.0:
        st[S_RSIN_S], st[S_RCOS_S] = _renormalise(rsin_s, rcos_s)
    if kr_n != 0.0:
        st[S_RSIN_N], st[S_RCOS_N] = _renormalise(rsin_n, rcos_n)
    step = st[S_STEP] + 1.0
    st[S_STEP] = step

    x_table = table_with_growth(prm, p * phi, st[S_T_NUT])
    _write_outputs(st, prm, key, out, th_n, phi, x_table, tm_s, tm_n, sum_tau_s, sum_tau_n, sum_f_bs, sum_f_g,
                   sum_f_bn, sum_f_nut, sum_f_hb, e_bs, e_g, e_bn, e_nut, e_hb, mu_nut, mu_hb, w_motor, w_ext, t_amb)
