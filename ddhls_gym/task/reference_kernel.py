"""Compiled evaluation of the analytic reference kinds (``ddhls_gym.task.references``).

Each kind is a function of its own time only, evaluated point by point from a short coefficient
vector that its ``Reference`` class computes once (every scalar sub-expression of the formulas, in
Python, so the per-point arithmetic is the only part compiled). The kernels run without
``fastmath``: every operation is the IEEE one, in the order the formulas in ``references`` give,
so a sample is the same float whether one point or a whole episode is evaluated, and whether the
caller is ``Reference.evaluate``, ``Reference.sample`` or an environment's reset.

Kinds and their coefficient vectors (``c``; S-curve: t_c the cruise time, t_0 the start, x_a = V T_a/2):

| code | kind | c |
|---|---|---|
| 0 | constant feed | v0, T_ramp, w = π/T_ramp, 0.5 v0, 0.5 v0 T_ramp, 0.5 v0 w |
| 1 | sinusoid | A, ω, T_ramp, w_b = π/T_ramp, 0.5 w_b, 0.5 w_b², A ω, A ω² |
| 2 | triangle | V, h, k, c, leg, period, x_b, V k, −V, −V k |
| 3 | staircase | h, T_rise, dwell, h/T_rise, 2π h/T_rise² |
| 4 | S-curve | sign, V, T_a, t_c, t_0, t2 = T_a+t_c, w, t2 + T_a, 0.5 V, 0.5 V w, −0.5 V w, x_a, x_a + V t_c, abs(d) |
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

__all__ = ["CONSTANT", "N_COEFFICIENTS", "SCURVE", "SINUSOID", "STAIRCASE", "TRIANGLE", "evaluate_points", "fill_page",
           "fill_pages", "fill_rows"]

CONSTANT, SINUSOID, TRIANGLE, STAIRCASE, SCURVE = 0, 1, 2, 3, 4
#: Length of every coefficient vector (each kind's own entries first, zeros after).
N_COEFFICIENTS = 16
_TWO_PI = 2 * math.pi


@njit(cache=True, _nrt=False)
def _constant(c: np.ndarray, t: float) -> tuple[float, float, float]:  # pragma: no cover - compiled
    v0, tr, w = c[0], c[1], c[2]
    if tr <= 0:
        return v0 * t, v0, 0.0
    if t < tr:
        return c[3] * (t - math.sin(w * t) / w), c[3] * (1 - math.cos(w * t)), c[5] * math.sin(w * t)
    return c[4] + v0 * (t - tr), v0, 0.0


@njit(cache=True, _nrt=False)
def _sinusoid(c: np.ndarray, t: float) -> tuple[float, float, float]:  # pragma: no cover - compiled
    a, w, ramp, wb = c[0], c[1], c[2], c[3]
    if ramp <= 0:
        s, ds, dds = 1.0, 0.0, 0.0
    elif t < ramp:
        s, ds, dds = 0.5 * (1 - math.cos(wb * t)), c[4] * math.sin(wb * t), c[5] * math.cos(wb * t)
    else:
        s, ds, dds = 1.0, 0.0, 0.0
    f, df, ddf = a * (1 - math.cos(w * t)), c[6] * math.sin(w * t), c[7] * math.cos(w * t)
    return s * f, ds * f + s * df, dds * f + 2 * ds * df + s * ddf


@njit(cache=True, _nrt=False)
def _fmod(a: float, b: float) -> float:  # pragma: no cover - compiled
    """The remainder of ``np.mod`` for floats: the remainder with the sign of the divisor."""
    m = np.fmod(a, b)
    if m != 0.0:
        if (b < 0) != (m < 0):
            m += b
    else:
        m = math.copysign(0.0, b)
    return m


@njit(cache=True, _nrt=False)
def _triangle(c: np.ndarray, t: float) -> tuple[float, float, float]:  # pragma: no cover - compiled
    v0, h, k, cc, leg, period, x_b, v0k, mv0, mv0k = c[0], c[1], c[2], c[3], c[4], c[5], c[6], c[7], c[8], c[9]
    u = _fmod(t, period)
    if u < h:
        return cc * (1 - math.cos(k * u)), v0 * math.sin(k * u), v0k * math.cos(k * u)
    if u < leg - h:
        return cc + v0 * (u - h), v0, 0.0
    if u < leg + h:
        s_c = u - leg
        return x_b + cc * math.cos(k * s_c), mv0 * math.sin(k * s_c), mv0k * math.cos(k * s_c)
    if u < period - h:
        return x_b - v0 * (u - leg - h), mv0, 0.0
    s_e = u - period
    return cc - cc * math.cos(k * s_e), v0 * math.sin(k * s_e), v0k * math.cos(k * s_e)


@njit(cache=True, _nrt=False)
def _staircase(c: np.ndarray, t: float) -> tuple[float, float, float]:  # pragma: no cover - compiled
    h, tr, dwell = c[0], c[1], c[2]
    k = math.floor(t / dwell)
    into = t - k * dwell
    u = min(max(into / tr, 0.0), 1.0)
    frac = u - math.sin(_TWO_PI * u) / _TWO_PI
    if into < tr:
        return h * (k + frac), c[3] * (1 - math.cos(_TWO_PI * u)), c[4] * math.sin(_TWO_PI * u)
    return h * (k + frac), 0.0, 0.0


@njit(cache=True, _nrt=False)
def _scurve(c: np.ndarray, t: float) -> tuple[float, float, float]:  # pragma: no cover - compiled
    sign, vmax, ta, t_start, t2, w, t2_end = c[0], c[1], c[2], c[4], c[5], c[6], c[7]
    tt = t - t_start
    if tt <= 0:
        return sign * 0.0, sign * 0.0, sign * 0.0
    if tt < ta:
        return (sign * (c[8] * (tt - math.sin(w * tt) / w)), sign * (c[8] * (1 - math.cos(w * tt))),
                sign * (c[9] * math.sin(w * tt)))
    if tt < t2:
        return sign * (c[11] + vmax * (tt - ta)), sign * vmax, sign * 0.0
    if tt < t2_end:
        d = tt - t2
        return (sign * (c[12] + c[8] * (d + math.sin(w * d) / w)), sign * (c[8] * (1 + math.cos(w * d))),
                sign * (c[10] * math.sin(w * d)))
    return sign * c[13], sign * 0.0, sign * 0.0


@njit(cache=True, _nrt=False)
def _point(code: int, c: np.ndarray, t: float) -> tuple[float, float, float]:  # pragma: no cover - compiled
    if code == CONSTANT:
        return _constant(c, t)
    if code == SINUSOID:
        return _sinusoid(c, t)
    if code == TRIANGLE:
        return _triangle(c, t)
    if code == STAIRCASE:
        return _staircase(c, t)
    return _scurve(c, t)


@njit(cache=True, _nrt=False)
def evaluate_points(code: int, c: np.ndarray, t: np.ndarray, out: np.ndarray) -> None:  # pragma: no cover
    """``out[j] = (x, v, a)`` of kind ``code`` with coefficients ``c`` at time ``t[j]`` (1-D)."""
    for j in range(t.shape[0]):
        x, v, a = _point(code, c, t[j])
        out[j, 0], out[j, 1], out[j, 2] = x, v, a


@njit(cache=True, _nrt=False)
def fill_rows(code: int, c: np.ndarray, dt: float, start: int, stop: int, rows: np.ndarray) -> None:  # pragma: no cover
    """Rows ``start..stop−1`` of an environment's reference page: x, v, a at t = k·dt, and 0 in column 3."""
    for k in range(start, stop):
        x, v, a = _point(code, c, float(k) * dt)
        rows[k, 0], rows[k, 1], rows[k, 2], rows[k, 3] = x, v, a, 0.0


@njit(cache=True, _nrt=False)
def fill_page(i: int, code: int, coefficients: np.ndarray, dt: float, start: int, stop: int,
              pages: np.ndarray) -> None:  # pragma: no cover - compiled
    """:func:`fill_rows` of ``pages[i]`` with ``coefficients[i]`` (no row views built by the caller)."""
    fill_rows(code, coefficients[i], dt, start, stop, pages[i])


@njit(cache=True, _nrt=False)
def fill_pages(rows: np.ndarray, codes: np.ndarray, coefficients: np.ndarray, dt: float, starts: np.ndarray,
               stops: np.ndarray, pages: np.ndarray) -> None:  # pragma: no cover - compiled
    """:func:`fill_rows` ``starts[j]..stops[j]−1`` of ``pages[rows[j]]`` (kind ``codes[j]``, ``coefficients[j]``)."""
    for j in range(rows.shape[0]):
        fill_rows(codes[j], coefficients[j], dt, starts[j], stops[j], pages[rows[j]])
