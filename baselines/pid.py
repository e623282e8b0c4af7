"""Cascaded PID per shaft on the ``DDHLS-v2`` observation, tuned by pole placement to a bandwidth.

Per shaft (screw: the table loop through the grating; nut: its bias angle)::

    τ = Kp e + Ki ∫e dt + Kd ė + J a_ff,       Kd = 3Jω_c, Kp = 3Jω_c², Ki = Jω_c³

i.e. the closed loop of the rigid inertia J has a triple pole at −ω_c (the *bandwidth*). The same
ω_c sets the linear part of AACA, so the two are compared at equal bandwidth. The integrators start
at the observation's previous action (the env's steady start torques), so the start is bumpless,
and are clamped to the motor's peak torque (anti-windup). ``ddhls-gym tune-pid`` documents how the
default bandwidth was chosen (``docs/baselines.md``).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ddhls_gym.baselines.base import Controller
from ddhls_gym.baselines.tuned import TUNED, tuned_constants
from ddhls_gym.physics.config import plant_params_from
from ddhls_gym.physics.params import PlantParams
from ddhls_gym.physics.presets import plant_preset
from ddhls_gym.task.observation import ACCEL_SCALE_M_S2, ERROR_SCALE_M, SPEED_SCALE_M_S, Obs

__all__ = ["DEFAULT_BANDWIDTH_HZ", "PIDController", "make_pid", "pole_placement_gains"]

#: Chosen by ``ddhls-gym tune-pid`` on the validation references of the v1 plant (docs/baselines.md);
#: a controller designed for another plant takes its generation's (:mod:`ddhls_gym.baselines.tuned`).
DEFAULT_BANDWIDTH_HZ = TUNED["v1"].bandwidth_hz



def pole_placement_gains(inertia: float, bandwidth_rad_s: float) -> tuple[float, float, float]:
    """(Kp, Ki, Kd) placing the rigid closed loop's three poles at −ω_c."""
    w = bandwidth_rad_s
    return 3.0 * inertia * w * w, inertia * w**3, 3.0 * inertia * w


class PIDController(Controller):
    """Fixed-gain cascaded PID; ``act(obs)`` returns the normalised torque commands.

    Parameters
    ----------
    params : PlantParams, optional
        Nominal plant (lead, inertias, peak torques); no friction model is used.
    bandwidth_hz : float, optional
        Closed-loop bandwidth ω_c / 2π of both shafts; by default the tuned one of the plant's
        generation (:func:`~ddhls_gym.baselines.tuned.tuned_constants`).
    drive_mode : {"dual", "single"}
    control_period_s : float
        Integration step of the integrators (the env's control period).
    """

    def __init__(self, params: PlantParams | None = None, bandwidth_hz: float | None = None,
                 drive_mode: str = "dual", control_period_s: float = 1e-3) -> None:
        self.params = params = params or PlantParams()  # the design plant (as AACA's ``params``)
        if bandwidth_hz is None:
            bandwidth_hz = tuned_constants(params).bandwidth_hz
        tr = params.transmission
        self.p = params.lead_ratio
        mp2 = tr.table_mass_kg * self.p**2
        self.inertia = np.array([tr.screw_inertia_kg_m2 + mp2, tr.nut_inertia_kg_m2 + mp2])
        self.peak = np.array([params.screw_motor.peak_torque_n_m, params.nut_motor.peak_torque_n_m])
        w = 2 * np.pi * bandwidth_hz
        gains = [pole_placement_gains(j, w) for j in self.inertia]
        self.kp, self.ki, self.kd = (np.array(g) for g in zip(*gains, strict=True))
        self.dual = drive_mode == "dual"
        self.dt = control_period_s
        self.bandwidth_hz = bandwidth_hz
        self._integral: np.ndarray | None = None

    def reset(self, seed: int | None = None) -> None:
        """Forget the integrators (re-initialised bumplessly from the next observation)."""
        del seed
        self._integral = None

    def act(self, observation: np.ndarray) -> np.ndarray:
        """Normalised torque commands ``[screw, nut]`` (float32) for one observation."""
        obs = np.asarray(observation, dtype=np.float64)
        # screw: table error; nut: bias angle error [rad]
        err = np.array([obs[Obs.TABLE_ERROR], obs[Obs.NUT_ERROR]]) * (ERROR_SCALE_M / self.p)
        # speed errors [rad/s]
        derr = np.array([obs[Obs.SCREW_SPEED_ERROR], obs[Obs.NUT_SPEED_ERROR]]) * (SPEED_SCALE_M_S / self.p)
        if self._integral is None:  # bumpless: integral term = the start torques
            previous = np.array([obs[Obs.PREVIOUS_ACTION_SCREW], obs[Obs.PREVIOUS_ACTION_NUT]])
            self._integral = previous * self.peak / self.ki
        self._integral = self._integral + self.dt * err
        limit = self.peak / self.ki
        np.clip(self._integral, -limit, limit, out=self._integral)
        ff = np.array([self.inertia[0] * obs[Obs.REFERENCE_ACCELERATION] * ACCEL_SCALE_M_S2 / self.p, 0.0])
        tau = self.kp * err + self.ki * self._integral + self.kd * derr + ff
        if not self.dual:
            tau[1] = 0.0
        return np.clip(tau / self.peak, -1.0, 1.0).astype(np.float32)


def make_pid(params: PlantParams | Any = None, *, drive_mode: str = "dual", bandwidth_hz: float | None = None,
             control_period_s: float | None = None) -> PIDController:
    """The registry's factory (``"pid"`` in :mod:`ddhls_gym.task.controllers`).

    ``params`` may be a TOML path or mapping (read onto the newest plant, ``DDHLS-v2``'s), or None
    (that plant); ``bandwidth_hz`` None takes the tuned one of the plant's generation. ``control_period_s``
    None runs the loop at the plant's step (its servo period, or its control period without one).
    """
    params = plant_params_from(params, base=plant_preset("v2"))
    return PIDController(params, bandwidth_hz=bandwidth_hz, drive_mode=drive_mode,
                         control_period_s=params.plant_period_s if control_period_s is None else control_period_s)
