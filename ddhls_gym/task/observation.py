"""The observation schema of the tracking environments: every index, scale and bound, named once.

``DDHLS-v2`` (like ``DDHLS-v1``) observes 23 float32 entries (:class:`Obs`); the residual environments append four
(:class:`ResidualObs`). The environments, the baseline controllers (PID, AACA and its compiled law),
saved-model metadata and the tests read indices and scales from here and nowhere else, so a change of
layout or scale is a change of this module (and of the environment's version).

Scales keep nanometre (indeed picometre) detail in float32: position errors are in units of
``ERROR_SCALE_M`` (100 nm, so 1 nm = 0.01), table-equivalent speeds in ``SPEED_SCALE_M_S``
(10 µm/s), the reference acceleration in ``ACCEL_SCALE_M_S2`` and oil temperatures as
``(T − TEMPERATURE_OFFSET_C) / TEMPERATURE_SCALE_K``. This module is numpy-only, so controllers use
it without gymnasium.
"""

from __future__ import annotations

from enum import IntEnum

import numpy as np

__all__ = [
    "ACCEL_SCALE_M_S2",
    "BASE_ACTION",
    "BIAS_SPEED_NAME",
    "BIAS_SPEED_SCALE_RAD_S",
    "ERROR_MEMORY_NAMES",
    "ERROR_MEMORY_TAU_S",
    "ERROR_SCALE_M",
    "HARMONIC_NAMES",
    "HARMONIC_OBS_NAMES",
    "N_OBS",
    "N_RESIDUAL_OBS",
    "OBS_HIGH",
    "OBS_LOW",
    "OBS_NAMES",
    "PREVIEW",
    "PREVIOUS_ACTION",
    "PREVIOUS_RESIDUAL",
    "RESIDUAL_OBS_NAMES",
    "SPEED_SCALE_M_S",
    "TEMPERATURE_OFFSET_C",
    "TEMPERATURE_SCALE_K",
    "Obs",
    "ResidualObs",
    "oil_temperature_c",
    "residual_bounds",
]

#: Scale of position errors and preview offsets [m] (1 unit = 100 nm; 1 nm = 0.01).
ERROR_SCALE_M = 100e-9
#: Scale of (table-equivalent, ``p·ω``) speeds and speed errors [m/s].
SPEED_SCALE_M_S = 10e-6
#: Scale of the reference acceleration [m/s²].
ACCEL_SCALE_M_S2 = 1e-4
#: Oil temperatures are observed as ``(T − offset) / scale``: offset [°C] ...
TEMPERATURE_OFFSET_C = 20.0
#: ... and scale [K].
TEMPERATURE_SCALE_K = 10.0
#: Scale of the bias (macro) speed observed with ``observe_bias_speed`` [rad/s]: 600 rpm = 1.
BIAS_SPEED_SCALE_RAD_S = 20.0 * np.pi
#: Name of that optional last entry of the residual observation.
BIAS_SPEED_NAME = "bias_speed"
#: Time constant of the error memory observed with ``observe_error_memory`` [s]: long against a cogging
#: period at 60 rpm (28 ms at 36 per revolution), short against an episode.
ERROR_MEMORY_TAU_S = 0.1
#: Names of the error memory's entries, appended (after the bias speed, if observed) with ``observe_error_memory``.
ERROR_MEMORY_NAMES: tuple[str, ...] = ("error_memory_sin_screw_cogging", "error_memory_cos_screw_cogging",
                                       "error_memory_sin_nut_cogging", "error_memory_cos_nut_cogging",
                                       "error_memory_rms")
#: The motor harmonics of the harmonic residual (``residual_action="harmonic"``), in the order of its actions.
HARMONIC_NAMES: tuple[str, ...] = ("screw_cogging", "screw_ripple", "nut_cogging", "nut_ripple")
#: Names of the entries the harmonic residual appends (after the error memory, if observed): the amplitudes, then
#: the demodulated table errors, each as the sin and cos part of every harmonic.
HARMONIC_OBS_NAMES: tuple[str, ...] = (
    tuple(f"harmonic_amplitude_{part}_{h}" for h in HARMONIC_NAMES for part in ("sin", "cos"))
    + tuple(f"harmonic_error_{part}_{h}" for h in HARMONIC_NAMES for part in ("sin", "cos")))
#: Number of future reference samples in the observation.
PREVIEW = 5


class Obs(IntEnum):
    """Indices of the ``DDHLS-v2`` (and ``-v1``) observation (the environment docstring has the table)."""

    TABLE_ERROR = 0          #: x_d − x_grating [ERROR_SCALE_M]
    NUT_ERROR = 1            #: p(ω0 t − θ_n,enc) [ERROR_SCALE_M]
    SCREW_SPEED_ERROR = 2    #: p(ω_s^d − ω̂_s) [SPEED_SCALE_M_S]
    NUT_SPEED_ERROR = 3      #: p(ω0 − ω̂_n) [SPEED_SCALE_M_S]
    REFERENCE_VELOCITY = 4   #: v_d [SPEED_SCALE_M_S]
    REFERENCE_ACCELERATION = 5  #: a_d [ACCEL_SCALE_M_S2]
    PREVIEW_1 = 6            #: x_d(t + dt) − x_d(t) [ERROR_SCALE_M]
    PREVIEW_2 = 7
    PREVIEW_3 = 8
    PREVIEW_4 = 9
    PREVIEW_5 = 10
    SIN_SCREW = 11           #: sin of the screw encoder angle
    COS_SCREW = 12
    SIN_NUT = 13             #: sin of the nut encoder angle
    COS_NUT = 14
    SIN_SCREW_COGGING = 15   #: sin of N_cog × the screw encoder angle
    COS_SCREW_COGGING = 16
    SIN_NUT_COGGING = 17     #: sin of N_cog × the nut encoder angle
    COS_NUT_COGGING = 18
    OIL_TEMP_THREAD_FILM = 19  #: (T − 20 °C) / 10 K, thread film
    OIL_TEMP_NUT_BEARINGS = 20  #: (T − 20 °C) / 10 K, nut bearings
    PREVIOUS_ACTION_SCREW = 21  #: previous clipped screw command / peak torque
    PREVIOUS_ACTION_NUT = 22    #: previous clipped nut command / peak torque


N_OBS = len(Obs)
#: The previous action ``[screw, nut]`` (at reset: the start's steady torques), as a slice.
PREVIOUS_ACTION = slice(Obs.PREVIOUS_ACTION_SCREW, Obs.PREVIOUS_ACTION_NUT + 1)


class ResidualObs(IntEnum):
    """Indices the residual environments append to the ``DDHLS`` observation."""

    BASE_ACTION_SCREW = N_OBS      #: the base controller's screw command (normalised)
    BASE_ACTION_NUT = N_OBS + 1
    PREVIOUS_RESIDUAL_SCREW = N_OBS + 2  #: the previous clipped residual
    PREVIOUS_RESIDUAL_NUT = N_OBS + 3


N_RESIDUAL_OBS = N_OBS + len(ResidualObs)
#: The base controller's action ``[screw, nut]`` in the residual observation, as a slice.
BASE_ACTION = slice(ResidualObs.BASE_ACTION_SCREW, ResidualObs.BASE_ACTION_NUT + 1)
#: The previous clipped residual ``[screw, nut]`` in the residual observation, as a slice.
PREVIOUS_RESIDUAL = slice(ResidualObs.PREVIOUS_RESIDUAL_SCREW, ResidualObs.PREVIOUS_RESIDUAL_NUT + 1)

#: Entry names in order, as saved-model metadata records them.
OBS_NAMES: tuple[str, ...] = tuple(m.name.lower() for m in Obs)
RESIDUAL_OBS_NAMES: tuple[str, ...] = tuple(m.name.lower() for m in ResidualObs)


def _bound(index: Obs) -> float:
    if index in (Obs.TABLE_ERROR, Obs.NUT_ERROR) or Obs.PREVIEW_1 <= index <= Obs.PREVIEW_5:
        return 1e3
    if index <= Obs.REFERENCE_ACCELERATION:
        return 1e4
    if index in (Obs.OIL_TEMP_THREAD_FILM, Obs.OIL_TEMP_NUT_BEARINGS):
        return 20.0
    return 1.0


#: Finite observation bounds: the values are clipped to them (see the environment docstring).
OBS_HIGH = np.array([_bound(m) for m in Obs], dtype=np.float32)
OBS_LOW = -OBS_HIGH


def residual_bounds(observe_bias_speed: bool = False, observe_error_memory: bool = False, harmonic: bool = False
                    ) -> tuple[np.ndarray, np.ndarray]:
    """Bounds of the residual observation: ``DDHLS``'s, then ±1 for the four appended entries.

    With ``observe_bias_speed`` the bias-speed entry follows, bounded by ±10 (6000 rpm; the
    environments allow at most 300 rad/s, 4.8 in these units). With ``observe_error_memory`` the five
    error-memory entries follow, bounded by ±2000 (twice the table error's bound: the harmonic entries
    are twice a filtered product; the RMS entry is at most 1000). With ``harmonic`` (the harmonic residual) its
    eight amplitudes (±1) and eight demodulated errors (±2000, as the error memory) follow.
    """
    extra = [np.ones(len(ResidualObs), dtype=np.float32)]
    if observe_bias_speed:
        extra.append(np.full(1, 10.0, dtype=np.float32))
    if observe_error_memory:
        extra.append(np.full(len(ERROR_MEMORY_NAMES), 2000.0, dtype=np.float32))
    if harmonic:
        n = 2 * len(HARMONIC_NAMES)
        extra += [np.ones(n, dtype=np.float32), np.full(n, 2000.0, dtype=np.float32)]
    high = np.concatenate(extra)
    return np.concatenate([OBS_LOW, -high]), np.concatenate([OBS_HIGH, high])


def oil_temperature_c(observed: float) -> float:
    """The oil temperature [°C] from its observed (scaled) value."""
    return observed * TEMPERATURE_SCALE_K + TEMPERATURE_OFFSET_C
