"""Error-feedback rounding of torque commands to the drive's torque step (first-order noise shaping).

A drive realises a torque command only to its resolution q (``torque_resolution_n_m``, or the interface's
step: ``docs/physics.md`` §13), rounding half up. Rounded as it is, a slowly varying command leaves an error that
is a staircase at low frequency, where the loop and the plant pass it to the table. Error-feedback rounding
(first-order noise shaping, the ΣΔ modulator's principle; Gray 1987 on quantisation noise) sends instead

``v_k = u_k + e_{k−1}``, ``c_k = q · floor(v_k / q + ½)``, ``e_k = v_k − c_k``,

so the realised torque's error is ``e_k − e_{k−1}``: the same quantum, its spectrum moved to high frequency,
where the drive train's inertia filters it. The command sent is already a multiple of q, which the drive's own
rounding leaves as it is. Each motor has its own step and state.

:class:`CommandRounding` holds the rounding errors of n command streams (one per environment) and rounds rows of
commands in one compiled pass. The baseline wrapper ``ErrorFeedbackRounding`` rounds one stream with it; the
residual environment rounds the total command (base plus residual) of a base registered with
``command_rounding="error_feedback"`` with it, so that the residual passes through the same output stage.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numba import njit

__all__ = ["CommandRounding", "command_steps_n_m"]


def command_steps_n_m(params: Any) -> np.ndarray:
    """Each motor's torque step [N·m] (screw, nut): its explicit resolution, or the interface's; 0 for none."""
    steps = []
    for motor in ("screw_motor", "nut_motor"):
        resolution = getattr(params, "torque_resolution_n_m", None)
        steps.append(float(resolution(motor)) if callable(resolution)
                     else float(getattr(params, motor).torque_resolution_n_m))
    return np.array(steps)


@njit(cache=True, error_model="numpy", _nrt=False)
def _round_rows(command: np.ndarray, rows: np.ndarray, steps: np.ndarray, peak: np.ndarray,
                error: np.ndarray) -> None:  # pragma: no cover - compiled
    """Round ``command[i]`` (normalised, float64) of each row i in ``rows`` in place, carrying ``error[i]`` [N·m].

    The drive saturates at its peak torque, so the fed-back error stays bounded; the command sent is the rounded
    torque over the peak torque, rounded to float32 (what a controller's float32 command carries).
    """
    for k in range(rows.shape[0]):
        i = rows[k]
        for m in range(2):
            q = steps[m]
            if q <= 0.0:
                continue
            v = command[i, m] * peak[m] + error[i, m]
            v = min(peak[m], max(-peak[m], v))
            c = q * np.floor(v / q + 0.5)
            error[i, m] = v - c
            command[i, m] = np.float64(np.float32(c / peak[m]))


class CommandRounding:
    """Error-feedback rounding of ``n`` streams of (screw, nut) commands to the drive's torque steps.

    Parameters
    ----------
    params : PlantParams
        The plant whose torque steps (:func:`command_steps_n_m`) and peak torques apply.
    n : int
        Number of command streams (environments).
    """

    def __init__(self, params: Any, n: int = 1) -> None:
        #: Each motor's peak torque [N·m] (the normalised command's unit).
        self.peak = np.array([params.screw_motor.peak_torque_n_m, params.nut_motor.peak_torque_n_m], dtype=np.float64)
        #: Each motor's torque step [N·m].
        self.steps = command_steps_n_m(params)
        #: Each stream's last rounding error [N·m], (n, 2).
        self.error = np.zeros((int(n), 2))
        self._all = np.arange(int(n), dtype=np.int64)

    def reset(self, i: int | None = None) -> None:
        """Forget the fed-back errors of stream ``i`` (every stream for None)."""
        if i is None:
            self.error[:] = 0.0
        else:
            self.error[i] = 0.0

    def apply(self, command: np.ndarray, rows: np.ndarray | None = None) -> np.ndarray:
        """Round the rows ``rows`` (int64 indices; every row for None) of ``command`` (n, 2) float64 in place."""
        _round_rows(command, self._all if rows is None else rows, self.steps, self.peak, self.error)
        return command
