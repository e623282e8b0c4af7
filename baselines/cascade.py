"""A fixed-gain cascaded PID per shaft acting on the plant's raw measurements.

Reference allocation (as AACA's, docs/aaca.md, "Signals"): the nut follows the bias ``θ_n^d = ω0 t``;
the screw closes the *table* loop through the grating,
``e_s = (x_d − x_grating)/p``, so the screw corrects every table error whatever
the nut does. Shaft speeds are estimated by backward differences of the
encoder readings (the grating for the table). Torque per shaft::

    τ = Kp e + Ki ∫e dt + Kd (ω_d − ω̂) + J ω̇_d

normalised by the motor's peak torque (saturated to [-1, 1] by the plant).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ddhls_gym.physics import layout as L
from ddhls_gym.physics.params import PlantParams
from ddhls_gym.task.references import Reference

__all__ = ["CascadeGains", "FixedGainCascade"]


@dataclass(frozen=True)
class CascadeGains:
    """PID gains of one shaft: Kp [N·m/rad], Ki [N·m/(rad·s)], Kd [N·m·s/rad]."""

    kp: float = 30.0
    ki: float = 300.0
    kd: float = 0.5


class FixedGainCascade:
    """Fixed-gain PID per shaft for a single plant; ``act(outputs_row, t)`` returns the normalised commands.

    Parameters
    ----------
    params : PlantParams
        Plant parameters (lead, inertias, peak torques); no friction knowledge is used.
    reference : Reference
        Table reference x_d(t).
    bias_rad_s : float
        Macro speed ω0 of both shafts (dual drive); ignored in single drive.
    drive_mode : {"dual", "single"}
    screw, nut : CascadeGains
    """

    def __init__(self, params: PlantParams, reference: Reference, bias_rad_s: float = 2 * np.pi,
                 drive_mode: str = "dual", screw: CascadeGains | None = None,
                 nut: CascadeGains | None = None) -> None:
        self.p = params.lead_ratio
        self.dt = params.plant_period_s
        self.js = params.transmission.screw_inertia_kg_m2 + params.transmission.table_mass_kg * self.p**2
        self.jn = params.transmission.nut_inertia_kg_m2
        self.peak = (params.screw_motor.peak_torque_n_m, params.nut_motor.peak_torque_n_m)
        self.reference = reference
        self.bias = bias_rad_s if drive_mode == "dual" else 0.0
        self.dual = drive_mode == "dual"
        self.screw = screw or CascadeGains()
        self.nut = nut or CascadeGains()
        self.reset()

    def reset(self) -> None:
        """Clear integrators and speed estimators."""
        self._int = np.zeros(2)
        self._prev: tuple[float, float] | None = None

    def preload(self, torques_n_m: np.ndarray) -> None:
        """Start the integrators at ``torques_n_m`` ``[screw, nut]`` (a bumpless start from a steady plant)."""
        self._int = np.asarray(torques_n_m, dtype=float) / np.array([self.screw.ki, self.nut.ki])

    def act(self, outputs: np.ndarray, t: float) -> np.ndarray:
        """Commands ``[screw, nut]`` from one plant's outputs row at time ``t`` [s]."""
        x_d, v_d, a_d = self.reference.evaluate(t)
        x_m = outputs[L.O_GRATING]
        th_n = outputs[L.O_ENC_N]
        if self._prev is None:
            w_r, w_n = v_d / self.p, self.bias
        else:
            w_r = (x_m - self._prev[0]) / self.p / self.dt
            w_n = (th_n - self._prev[1]) / self.dt
        self._prev = (x_m, th_n)
        e_s = (x_d - x_m) / self.p
        e_n = self.bias * t - th_n
        self._int += self.dt * np.array([e_s, e_n])
        g = self.screw
        tau_s = g.kp * e_s + g.ki * self._int[0] + g.kd * (v_d / self.p - w_r) + self.js * a_d / self.p
        if not self.dual:
            return np.array([tau_s / self.peak[0], 0.0])
        g = self.nut
        tau_n = g.kp * e_n + g.ki * self._int[1] + g.kd * (self.bias - w_n)
        return np.array([tau_s / self.peak[0], tau_n / self.peak[1]])
