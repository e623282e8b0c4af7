"""Closed-loop simulation of one plant with a controller, in plain numpy (no gymnasium).

Used by ``ddhls-gym simulate`` and by the physics tests.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ddhls_gym.physics import layout as L
from ddhls_gym.physics.plant import Plant
from ddhls_gym.task.references import Reference

__all__ = ["ClosedLoopResult", "run_closed_loop"]


@dataclass
class ClosedLoopResult:
    """Time series of a closed-loop run, SI units, one sample per control period (after the step)."""

    time_s: np.ndarray
    reference_m: np.ndarray
    position_m: np.ndarray
    table_velocity_m_s: np.ndarray
    screw_speed_rad_s: np.ndarray
    nut_speed_rad_s: np.ndarray
    oil_temperature_c: np.ndarray
    commands: np.ndarray

    @property
    def error_m(self) -> np.ndarray:
        """True tracking error x_d − x [m]."""
        return self.reference_m - self.position_m

    def window(self, start_s: float) -> np.ndarray:
        """Boolean mask of the samples at or after ``start_s``."""
        return self.time_s >= start_s - 1e-12


def run_closed_loop(plant: Plant, controller: Callable[[np.ndarray, float], np.ndarray], reference: Reference,
                    duration_s: float | None = None) -> ClosedLoopResult:
    """Run ``plant`` (n = 1, already reset) under ``controller(outputs_row, t)`` for ``duration_s``."""
    if plant.n != 1:
        raise ValueError("run_closed_loop drives a single plant (n = 1)")
    duration = reference.duration_s if duration_s is None else duration_s
    steps = round(duration / plant.dt)
    rec = np.empty((steps, 7))
    cmds = np.empty((steps, 2))
    out = plant.outputs
    st = plant.state
    for k in range(steps):
        t = k * plant.dt
        cmd = controller(out[0], t)
        cmds[k] = cmd
        plant.step(cmd)
        t1 = (k + 1) * plant.dt
        rec[k] = (t1, reference.evaluate(t1)[0], plant.table_position_m[0], plant.table_velocity_m_s[0],
                  st[0, L.S_OMEGA_N] + st[0, L.S_OMEGA_R], st[0, L.S_OMEGA_N], st[0, L.S_T_NUT])
    return ClosedLoopResult(rec[:, 0], rec[:, 1], rec[:, 2], rec[:, 3], rec[:, 4], rec[:, 5], rec[:, 6], cmds)
