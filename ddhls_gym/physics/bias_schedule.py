"""A bias (macro) speed that changes during a run: piecewise-linear knots, packed for compiled code.

The dual drive's shafts both turn at the bias speed ω0 (plus the feed's share on the screw). A
machine may change ω0 during a long feed, for example to trade motor-disturbance frequency against
oil heating. A schedule is a list of knots ``[(t_0 = 0, ω_0), (t_1, ω_1), ...]`` [s, rad/s]: ω0 is
linear between knots and holds the last value after the last knot. The nut's reference angle is
the exact integral ``θ0(t) = ∫₀ᵗ ω0``. Both the environment (observation) and the AACA law (its
shaft-speed references) evaluate the same packed schedule with the same compiled functions.

Packed layout (float64, :data:`SCHEDULE_SIZE`): ``[n, t_0 … t_7, ω_0 … ω_7, θ_0]``; ``n = 0`` means no
schedule (a constant bias). ``θ_0`` is the angle at the first knot (0 for a schedule from t = 0): when the
bias is decided during the run (``ddhls_gym.envs.residual.bias``), :func:`ramp_to` rewrites the schedule as
one ramp from the present time on, and θ0 carries on from the angle reached.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np
from numba import njit

from ddhls_gym.errors import ConfigError

__all__ = ["MAX_KNOTS", "SCHEDULE_SIZE", "S_ANGLE", "bias_angle_at", "bias_at", "bias_rate_at", "check_schedule",
           "pack_schedule", "ramp_to"]

#: Most knots in a schedule.
MAX_KNOTS = 8
#: Length of a packed schedule: the knot count, the times, the speeds, then the angle at the first knot.
SCHEDULE_SIZE = 2 + 2 * MAX_KNOTS
#: Index of the angle at the first knot [rad] in a packed schedule.
S_ANGLE = SCHEDULE_SIZE - 1
#: Highest bias speed [rad/s] (as the environments' ``bias_rad_s``).
MAX_BIAS_RAD_S = 300.0


def _finite_number(v: Any) -> bool:
    """A real number (not a bool) that is finite as a float: an integer beyond the float range is not."""
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        return False
    try:
        return math.isfinite(float(v))
    except OverflowError:
        return False


def _show(value: Any, limit: int = 80) -> str:
    text = repr(value)
    return text if len(text) <= limit else text[:limit] + "…"


def check_schedule(knots: Any, key: str = "bias_schedule") -> tuple[tuple[float, float], ...]:
    """Validated knots as a tuple of ``(time_s, bias_rad_s)`` pairs.

    Raises
    ------
    ConfigError
        Naming ``key``: not a sequence of pairs, more than :data:`MAX_KNOTS` knots, a first knot not at
        t = 0, times not strictly increasing, a non-finite value or a speed outside (0, 300] rad/s.
    """
    if isinstance(knots, (str, bytes)) or not isinstance(knots, Sequence) or not 1 <= len(knots) <= MAX_KNOTS:
        raise ConfigError(f"{key} = {knots!r}: must be 1 to {MAX_KNOTS} [time_s, bias_rad_s] knots")
    out = []
    for i, knot in enumerate(knots):
        if isinstance(knot, (str, bytes)) or not isinstance(knot, Sequence) or len(knot) != 2 or not all(
                _finite_number(v) for v in knot):
            raise ConfigError(f"{key}[{i}] = {_show(knot)}: must be a pair of finite numbers [time_s, bias_rad_s]")
        t, w = float(knot[0]), float(knot[1])
        if not 0.0 < w <= MAX_BIAS_RAD_S:
            raise ConfigError(f"{key}[{i}] = {knot!r}: the bias speed must be in (0, {MAX_BIAS_RAD_S:g}] rad/s")
        if i == 0 and t != 0.0:
            raise ConfigError(f"{key}[0] = {knot!r}: the first knot must be at time 0")
        if i > 0 and t <= out[-1][0]:
            raise ConfigError(f"{key}[{i}] = {knot!r}: times must increase strictly")
        out.append((t, w))
    return tuple(out)


def pack_schedule(knots: Sequence[tuple[float, float]] | None) -> np.ndarray:
    """The packed schedule of validated ``knots`` (:func:`check_schedule`); zeros (no schedule) for None."""
    packed = np.zeros(SCHEDULE_SIZE)
    if knots:
        n = len(knots)
        packed[0] = n
        packed[1:1 + n] = [t for t, _ in knots]
        packed[1 + MAX_KNOTS:1 + MAX_KNOTS + n] = [w for _, w in knots]
    return packed


@njit(cache=True, error_model="numpy", _nrt=False)
def _segment(schedule, t):  # pragma: no cover - compiled
    """Index j of the first knot after ``t`` (the segment from knot j − 1 to j), or n after the last knot."""
    n = int(schedule[0])
    for j in range(1, n):
        if t < schedule[1 + j]:
            return j
    return n


@njit(cache=True, error_model="numpy", _nrt=False)
def bias_at(schedule, t):  # pragma: no cover - compiled
    """ω0(t) [rad/s] of a packed schedule (``n >= 1``): linear between knots, the last value after them."""
    j, w = _segment(schedule, t), 1 + MAX_KNOTS
    if j == int(schedule[0]):
        return schedule[w + j - 1]
    t0, t1 = schedule[j], schedule[1 + j]
    w0, w1 = schedule[w + j - 1], schedule[w + j]
    return w0 + (w1 - w0) * ((t - t0) / (t1 - t0))


@njit(cache=True, error_model="numpy", _nrt=False)
def bias_rate_at(schedule, t):  # pragma: no cover - compiled
    """dω0/dt(t) [rad/s²] of a packed schedule (``n >= 1``): the slope of t's segment, 0 after the last knot."""
    j, w = _segment(schedule, t), 1 + MAX_KNOTS
    if j == int(schedule[0]):
        return 0.0
    return (schedule[w + j] - schedule[w + j - 1]) / (schedule[1 + j] - schedule[j])


@njit(cache=True, error_model="numpy", _nrt=False)
def bias_angle_at(schedule, t):  # pragma: no cover - compiled
    """θ0(t) [rad] of a packed schedule (``n >= 1``): θ_0 plus trapezoids over the segments passed since its first knot.

    θ_0 = 0 and the first knot is at t = 0 for a schedule from :func:`pack_schedule`.
    """
    n = int(schedule[0])
    w = 1 + MAX_KNOTS
    angle = schedule[S_ANGLE]
    for j in range(1, n):
        t0, t1 = schedule[j], schedule[1 + j]
        w0, w1 = schedule[w + j - 1], schedule[w + j]
        if t < t1:
            s = t - t0
            return angle + s * (w0 + 0.5 * (w1 - w0) * (s / (t1 - t0)))
        angle += 0.5 * (t1 - t0) * (w0 + w1)
    return angle + schedule[w + n - 1] * (t - schedule[n])


def ramp_to(schedule: np.ndarray, bias_rad_s: float, t0: float, t1: float, target_rad_s: float) -> None:
    """Rewrite a packed ``schedule`` in place as one ramp from its ω0 at ``t0`` to ``target_rad_s`` at ``t1``.

    ω0 and θ0 stay continuous at ``t0``: the new first knot holds the old schedule's ω0 and θ0 there
    (``bias_rad_s`` and ``bias_rad_s · t0`` for a constant bias, ``n = 0``, exactly as the environment's
    observation computes them). After ``t1`` ω0 holds ``target_rad_s``.
    """
    if schedule[0] > 0.0:
        w0, angle = bias_at(schedule, t0), bias_angle_at(schedule, t0)
    else:
        w0, angle = bias_rad_s, bias_rad_s * t0
    schedule[:] = 0.0
    schedule[0] = 2.0
    schedule[1], schedule[2] = t0, t1
    schedule[1 + MAX_KNOTS], schedule[2 + MAX_KNOTS] = w0, target_rad_s
    schedule[S_ANGLE] = angle
