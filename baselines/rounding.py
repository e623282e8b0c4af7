"""Error-feedback rounding of a controller's torque command to the drive's torque step (noise shaping).

A drive realises a torque command only to its resolution q (``torque_resolution_n_m``, or the interface's
step: ``docs/physics.md`` §13), rounding half up. Rounded as it is, a slowly varying command leaves an error that
is a staircase at low frequency, where the loop and the plant pass it to the table. Error-feedback rounding
(first-order noise shaping, the ΣΔ modulator's principle; Gray 1987 on quantisation noise) sends instead

``v_k = u_k + e_{k−1}``, ``c_k = q · floor(v_k / q + ½)``, ``e_k = v_k − c_k``,

so the realised torque's error is ``e_k − e_{k−1}``: the same quantum, its spectrum moved to high frequency,
where the drive train's inertia filters it. The command sent is already a multiple of q, which the drive's own
rounding leaves as it is. Each motor has its own step and state.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ddhls_gym.baselines.base import Controller
from ddhls_gym.physics.params import PlantParams

__all__ = ["ErrorFeedbackRounding", "command_steps_n_m"]


def command_steps_n_m(params: PlantParams) -> np.ndarray:
    """Each motor's torque step [N·m] (screw, nut): its explicit resolution, or the interface's; 0 for none."""
    steps = []
    for motor in ("screw_motor", "nut_motor"):
        resolution = getattr(params, "torque_resolution_n_m", None)
        steps.append(float(resolution(motor)) if callable(resolution)
                     else float(getattr(params, motor).torque_resolution_n_m))
    return np.array(steps)


class ErrorFeedbackRounding(Controller):
    """``base``'s command rounded to the drive's step with first-order error feedback (module docstring).

    Parameters
    ----------
    base : Controller
        Any controller with ``params`` (its design plant) or an explicit ``params``.
    params : PlantParams, optional
        The plant whose torque steps and peak torques apply (default: ``base.params``).
    """

    def __init__(self, base: Any, params: PlantParams | None = None) -> None:
        self.base = base
        self.params = params = params or base.params
        self.dt = getattr(base, "dt", None)
        self.peak = np.array([params.screw_motor.peak_torque_n_m, params.nut_motor.peak_torque_n_m])
        self.steps = command_steps_n_m(params)
        self._error = np.zeros(2)

    def __getattr__(self, name: str) -> Any:  # shaft_loop, match_bias, ... of the base controller
        if name == "base":
            raise AttributeError(name)
        return getattr(self.base, name)

    def reset(self, seed: int | None = None) -> None:
        """Reset the base controller and the fed-back errors."""
        self.base.reset(seed)
        self._error[:] = 0.0

    def act(self, observation: np.ndarray) -> np.ndarray:
        """The base command [normalised], rounded to each motor's step with the last rounding error fed back."""
        u = np.asarray(self.base.act(observation), dtype=np.float64)
        out = u.copy()
        for m in range(2):
            q = self.steps[m]
            if q <= 0.0:
                continue
            v = u[m] * self.peak[m] + self._error[m]
            v = min(self.peak[m], max(-self.peak[m], v))  # the drive saturates: keep the fed-back error bounded
            c = q * math.floor(v / q + 0.5)
            self._error[m] = v - c
            out[m] = c / self.peak[m]
        return out.astype(np.float32)
