"""Error-feedback rounding of a controller's torque command to the drive's torque step (noise shaping).

The arithmetic (first-order error feedback, each motor with its own step and state) is
:mod:`ddhls_gym.task.command_rounding`'s; :class:`ErrorFeedbackRounding` applies it to one controller's
commands. The command sent is already a multiple of the drive's step, which the drive's own rounding leaves as
it is.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ddhls_gym.baselines.base import Controller
from ddhls_gym.physics.params import PlantParams
from ddhls_gym.task.command_rounding import CommandRounding, command_steps_n_m

__all__ = ["ErrorFeedbackRounding", "command_steps_n_m"]


class ErrorFeedbackRounding(Controller):
    """``base``'s command rounded to the drive's step by first-order error feedback.

    The arithmetic is :mod:`ddhls_gym.task.command_rounding`'s.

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
        self._rounding = CommandRounding(params)
        self.peak = self._rounding.peak
        self.steps = self._rounding.steps
        self._command = np.zeros((1, 2))

    def __getattr__(self, name: str) -> Any:  # shaft_loop, match_bias, ... of the base controller
        if name == "base":
            raise AttributeError(name)
        return getattr(self.base, name)

    def reset(self, seed: int | None = None) -> None:
        """Reset the base controller and the fed-back errors."""
        self.base.reset(seed)
        self._rounding.reset()

    def act(self, observation: np.ndarray) -> np.ndarray:
        """The base command [normalised], rounded to each motor's step with the last rounding error fed back."""
        command = self._command
        command[0] = self.base.act(observation)
        return self._rounding.apply(command)[0].astype(np.float32)
