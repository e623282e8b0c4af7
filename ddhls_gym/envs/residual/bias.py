"""The bias (macro) speed as the residual agent's decision: rate-limited, traded against oil heating.

With ``bias_action`` (a mapping of :class:`BiasAction` fields; ``{}`` for the defaults) the residual
environment's action gains a last entry ``u_b ∈ [−1, 1]``: the rate of the bias speed ω0 in units of
``rate_rad_s2``. The decision of step k acts from the next control period on, as a speed command reaches
the drives one period after it is issued: over ``[t_{k+1}, t_{k+2}]`` ω0 ramps linearly to

``ω_{k+2} = clip(ω_{k+1} + u_b · rate_rad_s2 · dt, min_rad_s, max_rad_s)``

with dt the agent's control period (on a plant with a servo period the ramp spans the servo periods of the next
agent step; a bias that starts outside the range is moved towards it at the rate, never stepped). The environment's
observation (the nut's reference angle ``θ0 = ∫ ω0``) and AACA's shaft-speed references follow the same
ramp: the environment rewrites the packed bias schedule (:func:`ddhls_gym.physics.bias_schedule.ramp_to`)
of its task and hands it to the controller. ``u_b = 0`` holds ω0; an episode whose bias follows a schedule
(``thermal/bias_change``) keeps it until the first ``u_b`` that moves ω0, after which the agent sets the
bias. While ω0 has not moved nothing is rewritten, so ``u_b = 0`` throughout is the base controller alone,
bit for bit.

Why it is a trade: the motors' cogging and ripple sit at 24 and 36 times ω0, so a faster bias moves them
above the loop's bandwidth, where the shafts' inertia filters them (AACA: 49 nm RMS at 60 rpm, 6.9 nm at
600 rpm on the ten-minute thermal cases), while the hydrostatic films' shear heating grows with ω0² (the
nut bearings' oil warms by 4.7 K at 600 rpm with the chiller). The reward therefore gains an oil-heating
term ``−heating_weight · min(max(0, T_hot − oil_limit_c), 10) `` per step, T_hot the hotter film [°C]: at
the default weight 1 K above the limit costs as much as a 100 nm tracking error.
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass, fields

import numpy as np

from ddhls_gym.errors import ConfigError
from ddhls_gym.physics.bias_schedule import MAX_BIAS_RAD_S, ramp_to
from ddhls_gym.physics.params import show_value

__all__ = ["HEATING_CAP_K", "BiasAction", "BiasDecision"]

#: Largest temperature excess [K] the heating term counts per step (bounds the reward; 10 K above any
#: sensible limit the oil film is outside its design range anyway).
HEATING_CAP_K = 10.0


#: Largest ``heating_weight`` (as the reward weights' bound).
MAX_HEATING_WEIGHT = 1e12


def _finite(value: numbers.Real) -> bool:
    """``math.isfinite`` of a real number; False for an integer beyond the float range."""
    try:
        return math.isfinite(value)
    except OverflowError:
        return False


@dataclass(frozen=True)
class BiasAction:
    """The limits of the bias speed as a decision and the heating term's weight and limit.

    Attributes
    ----------
    min_rad_s, max_rad_s : float
        The range the agent may set ω0 in [rad/s]; default 60–600 rpm, the ``macro-speed`` suite's.
    rate_rad_s2 : float
        The largest rate of ω0 [rad/s²] (``u_b = ±1``); default 60 rpm per second, so a change from 60
        to 600 rpm takes 9 s, against thermal time constants of minutes.
    oil_limit_c : float
        The oil temperature above which the heating term counts [°C]; default 22 °C, 2 K above the
        chiller's 20 °C supply (an assumption of the machine's thermal design, not a figure of the paper).
    heating_weight : float
        The heating term's weight per kelvin above the limit, ≥ 0 (0: no heating term).
    """

    min_rad_s: float = 2.0 * math.pi
    max_rad_s: float = 20.0 * math.pi
    rate_rad_s2: float = 2.0 * math.pi
    oil_limit_c: float = 22.0
    heating_weight: float = 1.0

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if isinstance(value, bool) or not isinstance(value, numbers.Real) or not _finite(value):
                raise ConfigError(f"bias_action.{f.name} = {show_value(value)}: must be a finite number")
            object.__setattr__(self, f.name, float(value))
        if not 0.0 < self.min_rad_s < self.max_rad_s <= MAX_BIAS_RAD_S:
            raise ConfigError(f"bias_action: min_rad_s = {self.min_rad_s!r}, max_rad_s = {self.max_rad_s!r}: need "
                              f"0 < min_rad_s < max_rad_s <= {MAX_BIAS_RAD_S:g}")
        if self.rate_rad_s2 <= 0.0:
            raise ConfigError(f"bias_action.rate_rad_s2 = {self.rate_rad_s2!r}: must be > 0")
        if not -20.0 <= self.oil_limit_c <= 100.0:
            raise ConfigError(f"bias_action.oil_limit_c = {self.oil_limit_c!r}: must be in [-20, 100] °C")
        if not 0.0 <= self.heating_weight <= MAX_HEATING_WEIGHT:
            raise ConfigError(f"bias_action.heating_weight = {self.heating_weight!r}: must be in [0, "
                              f"{MAX_HEATING_WEIGHT:g}] (the termination charge, its worst value times the steps "
                              "left, must stay finite)")


class BiasDecision:
    """The bias decision of one environment: its ramp and the oil-heating reward term.

    Parameters
    ----------
    spec : BiasAction
    dt : float
        The plant step [s]: the servo period, or the control period without one.
    servo_steps : int
        Plant steps per agent step: a decision ramps ω0 over one agent step, ``servo_steps × dt``.
    """

    def __init__(self, spec: BiasAction, dt: float, servo_steps: int = 1) -> None:
        self.spec = spec
        self.dt = float(dt)
        self.servo_steps = int(servo_steps)
        self._step = spec.rate_rad_s2 * self.dt * self.servo_steps  # the largest change of ω0 per agent step [rad/s]
        #: Whether the agent has taken the bias over in this episode (see :meth:`decide`).
        self.active = False

    def next_bias(self, u: float, bias_rad_s: float) -> float:
        """ω0 one agent step on from ``bias_rad_s`` for a clipped decision ``u``: rate-limited, kept in range.

        A bias outside the range is only moved towards it: the bounds widen to include the present value.
        """
        spec = self.spec
        lo, hi = min(spec.min_rad_s, bias_rad_s), max(spec.max_rad_s, bias_rad_s)
        return min(hi, max(lo, bias_rad_s + u * self._step))

    def start(self) -> None:
        """A new episode: the bias follows the episode's own until a decision moves it."""
        self.active = False

    def decide(self, u: float, schedule: np.ndarray, bias_rad_s: float, k: int) -> bool:
        """Apply decision ``u`` at plant step ``k`` (the agent step that has just begun): ramp ω0 over it.

        The ramp spans ``[k dt, (k + servo_steps) dt]``. ``schedule`` is the env's packed bias schedule (a view
        into its task row), ``bias_rad_s`` ω0 at ``k dt``. The first non-zero ``u`` of an episode takes the bias
        over from the episode's schedule. Returns whether ``schedule`` was rewritten: not before that, nor while
        ω0 holds after the last ramp (a held bias needs no new knots, so a zero ``u`` throughout is the base
        alone, bit for bit).
        """
        if not self.active:
            if u == 0.0:
                return False
            self.active = True
        target = self.next_bias(u, bias_rad_s)
        n = int(schedule[0])
        if target == bias_rad_s and (n == 0 or k * self.dt >= schedule[n]):
            return False
        ramp_to(schedule, bias_rad_s, k * self.dt, (k + self.servo_steps) * self.dt, target)
        return True

    def heating(self, film_temperatures_c: tuple[float, float]) -> float:
        """The oil-heating reward term of one step (≤ 0) for the two films' temperatures [°C]."""
        spec = self.spec
        excess = max(film_temperatures_c) - spec.oil_limit_c
        return -spec.heating_weight * min(max(0.0, excess), HEATING_CAP_K)

    def termination(self, remaining_steps: int) -> float:
        """The heating term's share of an early end: its worst value for every agent step left (ending never pays)."""
        return -self.spec.heating_weight * HEATING_CAP_K * remaining_steps
