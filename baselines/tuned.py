"""The baselines' tuned constants, per plant generation, as the documented procedures chose them.

The tuning procedures (:mod:`ddhls_gym.studies.tuning`; ``ddhls-gym tune-pid``, ``tune-aaca``,
``tune-aaca --cogging``) choose the loop bandwidth and the adaptation rates on validation references
that no suite holds. What a loop can take depends on the drive train: the rigid, undelayed plant of
``DDHLS-v1`` supports 40 Hz, while one period of computation delay on the compliant drive train
makes that loop unstable (``docs/physics.md``, section 12). So the constants are kept per plant
generation, and a controller designed for a plant takes those of its generation
(:func:`plant_generation`): ``"v1"`` for the rigid drive train without delay, ``"v2"`` for every other.
Explicit gains always win.
"""

from __future__ import annotations

from dataclasses import dataclass

from ddhls_gym.physics.params import PlantParams

__all__ = ["TUNED", "TunedConstants", "plant_generation", "tuned_constants"]


@dataclass(frozen=True)
class TunedConstants:
    """What the tuning procedures chose on one plant generation.

    Attributes
    ----------
    bandwidth_hz : float
        Closed-loop bandwidth of PID and AACA's linear part (``ddhls-gym tune-pid``).
    adaptation_rate : float
        AACA's adaptation rate (``ddhls-gym tune-aaca``).
    cogging_rate : float
        AACA+CC's cogging-compensation rate (``ddhls-gym tune-aaca --cogging``).
    """

    bandwidth_hz: float
    adaptation_rate: float
    cogging_rate: float


#: Plant generation -> its tuned constants (``docs/baselines.md`` has the tuning tables).
TUNED: dict[str, TunedConstants] = {
    "v1": TunedConstants(bandwidth_hz=40.0, adaptation_rate=0.1, cogging_rate=3.0),
    "v2": TunedConstants(bandwidth_hz=20.0, adaptation_rate=0.02, cogging_rate=1.0),
}


def plant_generation(params: PlantParams) -> str:
    """``"v1"`` for the rigid drive train without computation delay, else ``"v2"``."""
    rigid = params.drivetrain.model == "rigid" and params.integrator.computation_delay_periods == 0
    return "v1" if rigid else "v2"


def tuned_constants(params: PlantParams) -> TunedConstants:
    """The tuned constants of ``params``' plant generation."""
    return TUNED[plant_generation(params)]
