"""Table reference trajectories x_d(t) with analytic velocity and acceleration (SI units).

A reference is any object with ``evaluate(t) -> (x, v, a)`` and a ``duration_s``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from ddhls_gym.errors import ConfigError

__all__ = ["ConstantFeed", "Reference"]


class Reference:
    """Base class of table references."""

    duration_s: float

    def evaluate(self, t: float) -> tuple[float, float, float]:
        """Return the reference position [m], velocity [m/s] and acceleration [m/s²] at time ``t``."""
        raise NotImplementedError


@dataclass(frozen=True)
class ConstantFeed(Reference):
    """Constant table feed after a smooth (cosine-blended) start, from x = 0 at rest.

    Parameters
    ----------
    velocity_m_s : float
        Feed rate after the start [m/s], e.g. ``100e-9`` for 100 nm/s.
    duration_s : float
        Length of the trajectory [s].
    ramp_s : float
        Duration of the smooth start; the acceleration is a half-cosine pulse.
    """

    velocity_m_s: float
    duration_s: float = 4.0
    ramp_s: float = 0.5

    def __post_init__(self) -> None:
        for name in ("velocity_m_s", "duration_s", "ramp_s"):
            if not math.isfinite(getattr(self, name)):
                raise ConfigError(f"ConstantFeed.{name} = {getattr(self, name)!r}: must be finite")
        if self.duration_s <= 0 or self.ramp_s < 0:
            raise ConfigError(f"ConstantFeed: duration_s = {self.duration_s} must be > 0 and ramp_s = "
                              f"{self.ramp_s} >= 0")

    def evaluate(self, t: float) -> tuple[float, float, float]:
        """Position, velocity and acceleration at ``t``."""
        v, tr = self.velocity_m_s, self.ramp_s
        if t <= 0.0:
            return 0.0, 0.0, 0.0
        if t < tr:
            w = math.pi / tr
            vel = 0.5 * v * (1.0 - math.cos(w * t))
            pos = 0.5 * v * (t - math.sin(w * t) / w)
            return pos, vel, 0.5 * v * w * math.sin(w * t)
        return 0.5 * v * tr + v * (t - tr), v, 0.0
