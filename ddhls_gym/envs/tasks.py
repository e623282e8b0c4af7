"""Tasks: named benchmark cases, the random training distribution, and the bias-speed rule.

A *task* is a reference trajectory plus the plant condition it runs on. ``task="random"`` draws
from the training distribution below with the environment's seeded generator; a case name such as
``"low-speed/1um_s"`` selects the reference of a benchmark case (``ddhls_gym.task.suites``; its plant
condition is applied by ``ddhls-gym evaluate``, or pass it as ``plant=``).

Training distribution (``task="random"``), every draw from the env's generator:

| kind | probability | parameters |
|---|---|---|
| constant feed | 0.35 | speed log-uniform in [100 nm/s, 10 µm/s], sign ±, ramp 0.2–0.5 s |
| sinusoid | 0.2 | amplitude log-uniform [50 nm, 5 µm], frequency log-uniform [0.2, 2] Hz |
| triangle | 0.15 | stroke log-uniform [100 nm, 5 µm], speed log-uniform [200 nm/s, 10 µm/s] |
| staircase | 0.15 | step uniform [10, 100] nm, dwell uniform [0.2, 0.6] s |
| S-curve | 0.15 | distance log-uniform [1, 10] µm, speed log-uniform [1, 10] µm/s |

Episodes of the random task last ``episode_s`` (default 2 s).
"""

from __future__ import annotations

import bisect
import math

import numpy as np

from ddhls_gym.envs.draws import between
from ddhls_gym.errors import ConfigError
from ddhls_gym.physics.params import show_value
from ddhls_gym.task.references import (
    MAX_DURATION_S,
    ConstantFeed,
    Reference,
    SCurve,
    Sinusoid,
    Staircase,
    Triangle,
)

__all__ = ["bias_speed", "check_episode_length", "draw_random_reference", "random_reference"]

#: Minimum bias speed [rad/s] (60 rpm): ≥ 100× the rolling bearings' Stribeck speed of 0.05 rad/s.
MIN_BIAS_RAD_S = 2 * math.pi
#: The bias is at least this multiple of the largest relative shaft speed |v_d|/p, so no shaft reverses.
BIAS_MARGIN = 10.0


def bias_speed(reference: Reference, lead_ratio: float) -> float:
    """The documented bias-speed rule: ``ω0 = max(2π rad/s, 10 · max|v_d| / p)``.

    The reference's :meth:`~ddhls_gym.task.references.Reference.speed_bound` settles the common case of a
    slow reference (rule at its minimum) without sampling the trajectory.

    60 rpm keeps both shafts far above the bearings' Stribeck region (vs = 0.05 rad/s) while the
    shear heat of the nut bearings stays below 1 W (c_hb ω0² ≈ 0.8 W); the factor 10 keeps the
    screw within ±10 % of the nut speed, so neither shaft ever reverses, even at table reversals.
    """
    bound = reference.speed_bound()
    if bound is not None and BIAS_MARGIN * bound * (1.0 + 1e-9) / lead_ratio < MIN_BIAS_RAD_S:
        return MIN_BIAS_RAD_S  # the sampled maximum is below the bound: the rule gives the minimum
    return max(MIN_BIAS_RAD_S, BIAS_MARGIN * reference.max_speed() / lead_ratio)


#: Probabilities of the five kinds of the training distribution (table above).
KIND_PROBABILITIES = (0.35, 0.2, 0.15, 0.15, 0.15)
# the cumulative distribution exactly as ``Generator.choice`` forms it (cumsum, then divided by its end)
_KIND_CDF = (np.cumsum(KIND_PROBABILITIES) / np.cumsum(KIND_PROBABILITIES)[-1]).tolist()


def _log_bounds(lo: float, hi: float) -> tuple[float, float]:
    """``(log lo, log hi)``: the bounds of a log-uniform draw in [lo, hi]."""
    return math.log(lo), math.log(hi)


def _log_between(u: float, bounds: tuple[float, float]) -> float:
    """The log-uniform draw of the uniform double ``u``: ``exp(uniform(log lo, log hi))``."""
    return math.exp(between(u, bounds[0], bounds[1]))


_FEED_SPEED = _log_bounds(100e-9, 10e-6)
_SINE_AMPLITUDE, _SINE_FREQUENCY = _log_bounds(50e-9, 5e-6), _log_bounds(0.2, 2.0)
_TRIANGLE_SPEED, _TRIANGLE_STROKE = _log_bounds(200e-9, 10e-6), _log_bounds(100e-9, 5e-6)
_SCURVE_SPEED = _SCURVE_DISTANCE = _log_bounds(1e-6, 10e-6)


def check_episode_length(episode_s: float) -> float:
    """``episode_s`` as a float if it is a length of episode in (0, 3600] s, else `ConfigError` naming it.

    3600 s is :data:`~ddhls_gym.task.references.MAX_DURATION_S`, the longest reference.
    """
    if isinstance(episode_s, bool) or not (isinstance(episode_s, (int, float)) and 0 < episode_s <= MAX_DURATION_S):
        raise ConfigError(f"episode_s = {show_value(episode_s)}: must be in (0, {MAX_DURATION_S:g}] s")
    return float(episode_s)


def random_reference(rng: np.random.Generator, episode_s: float = 2.0) -> Reference:
    """One draw of the training distribution (see the module docstring).

    Every kind takes four doubles of ``rng`` (kind, sign, then its two parameters), drawn at once. The
    parameters are valid by construction (each kind's bounds keep its constraints), so the reference is
    built without its constructor's checks; ``tests/test_references.py`` compares draws with checked ones.
    A bad ``episode_s`` raises `ConfigError` naming it.
    """
    return draw_random_reference(rng, check_episode_length(episode_s))


def draw_random_reference(rng: np.random.Generator, duration: float) -> Reference:
    """:func:`random_reference` of an episode length already checked (``check_episode_length``'s float).

    The environments draw through this at every reset: their length was checked when they were built.
    """
    u_kind, u_sign, u1, u2 = rng.random(4).tolist()  # = four rng.random() calls, values and state
    kind = bisect.bisect_right(_KIND_CDF, u_kind)  # = rng.choice(5, p=KIND_PROBABILITIES), faster
    sign = 1.0 if u_sign < 0.5 else -1.0
    if kind == 0:
        return ConstantFeed._valid({"velocity_m_s": sign * _log_between(u1, _FEED_SPEED), "duration_s": duration,
                                    "ramp_s": between(u2, 0.2, 0.5)})
    if kind == 1:
        return Sinusoid._valid({"amplitude_m": sign * _log_between(u1, _SINE_AMPLITUDE),
                                "frequency_hz": _log_between(u2, _SINE_FREQUENCY), "duration_s": duration,
                                "ramp_s": 0.3})
    if kind == 2:
        speed = _log_between(u1, _TRIANGLE_SPEED)
        stroke = max(_log_between(u2, _TRIANGLE_STROKE), speed * 0.1)  # ≥ the reversals' V T_b 2/π
        return Triangle._valid({"stroke_m": stroke, "speed_m_s": speed, "duration_s": duration, "blend_s": 0.1})
    if kind == 3:
        return Staircase._valid({"step_m": sign * between(u1, 10e-9, 100e-9),
                                 "dwell_s": between(u2, 0.2, 0.6), "duration_s": duration, "rise_s": 0.05})
    speed = _log_between(u1, _SCURVE_SPEED)
    distance = max(_log_between(u2, _SCURVE_DISTANCE), speed * 0.35)  # a cruise of ≥ 0.05 s after T_a = 0.3 s
    return SCurve._valid({"distance_m": sign * distance, "speed_m_s": speed, "duration_s": duration,
                          "accel_time_s": 0.3, "start_s": 0.2})
