"""The baselines' tuned constants, per plant generation, as the documented procedures chose them.

The tuning procedures (:mod:`ddhls_gym.studies.tuning`; ``ddhls-gym tune-pid``, ``tune-aaca``,
``tune-aaca --cogging``, ``tune-aaca --cogging-gate``) choose the loop bandwidth, the adaptation rates and
AACA+CC's noise gate on validation references that no suite holds.
What a loop can take depends on the drive train: the rigid, undelayed plant of
``DDHLS-v1`` supports 40 Hz, while one period of computation delay on the compliant drive train
makes that loop unstable (``docs/physics.md``, section 12). So the constants are kept per plant
generation, and a controller designed for a plant takes those of its generation
(:func:`plant_generation`): ``"v1"`` for the rigid drive train without delay, ``"v3"`` for a plant that steps
faster than 1 kHz (the v3 plant's 4 kHz servo loop), ``"v2"`` for every other.
Explicit gains always win.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

from ddhls_gym.physics.params import PlantParams

__all__ = ["TUNED", "V3_PLANT_STEP_S", "TunedConstants", "loop_lag_s", "plant_generation", "tuned_constants"]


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
    cogging_rate_single : float
        The same rate on the single drive (``ddhls-gym tune-aaca --cogging --drive-mode single``).
    cogging_gate_margin : float
        The margin of AACA+CC's noise gate (``ddhls-gym tune-aaca --cogging-gate``; 0: no gate).
    afc_gain : float
        The harmonic canceller's adaptation gain (``ddhls-gym tune-afc``; ``ddhls_gym.baselines.afc``).
    lag_s : float
        The loop lag ``(d + 1) T`` of the plant the bandwidth was tuned on [s].
    """

    bandwidth_hz: float
    adaptation_rate: float
    cogging_rate: float
    cogging_rate_single: float
    cogging_gate_margin: float
    afc_gain: float
    lag_s: float


#: Plant generation -> its tuned constants (``docs/baselines.md`` has the tuning tables).
TUNED: dict[str, TunedConstants] = {
    "v1": TunedConstants(bandwidth_hz=40.0, adaptation_rate=0.1, cogging_rate=3.0, cogging_rate_single=10.0,
                         cogging_gate_margin=0.0, afc_gain=2.0, lag_s=1e-3),
    "v2": TunedConstants(bandwidth_hz=20.0, adaptation_rate=0.02, cogging_rate=3.0, cogging_rate_single=10.0,
                         cogging_gate_margin=4.0, afc_gain=1.0, lag_s=2e-3),
    "v3": TunedConstants(bandwidth_hz=50.0, adaptation_rate=0.05, cogging_rate=10.0, cogging_rate_single=30.0,
                         cogging_gate_margin=8.0, afc_gain=2.0, lag_s=5e-4),
}


#: A plant stepping faster than this [s] belongs to the ``v3`` generation (its servo loop runs above 1 kHz).
V3_PLANT_STEP_S = 1e-3


def plant_generation(params: PlantParams) -> str:
    """The plant's generation: ``"v1"``, ``"v2"`` or ``"v3"``.

    ``"v1"`` for the rigid drive train without computation delay, ``"v3"`` for a plant stepping faster than
    1 kHz (the v3 plant's 4 kHz servo loop, or any plant at such a control period), else ``"v2"``.
    """
    rigid = params.drivetrain.model == "rigid" and params.integrator.computation_delay_periods == 0
    if rigid:
        return "v1"
    return "v3" if params.plant_period_s < V3_PLANT_STEP_S else "v2"


def loop_lag_s(params: PlantParams) -> float:
    """The loop's lag ``(d + 1) T`` [s]: the computation delay and the hold, in the plant's steps."""
    return (params.integrator.computation_delay_periods + 1.0) * params.plant_period_s


def tuned_constants(params: PlantParams) -> TunedConstants:
    """The tuned constants of ``params``' plant generation, the bandwidth scaled down to a longer loop lag."""
    tuned = TUNED[plant_generation(params)]
    lag = loop_lag_s(params)
    if lag > tuned.lag_s * (1.0 + 1e-9):
        return dataclasses.replace(tuned, bandwidth_hz=tuned.bandwidth_hz * tuned.lag_s / lag)
    return tuned
