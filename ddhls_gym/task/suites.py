"""Benchmark suites: named, versioned sets of cases (reference + plant condition + bias + seed).

A case is named ``<suite>/<case>``. Every case is fixed data below; changing any of it is a new
suite version. Each environment version runs its own suite set: ``DDHLS-v2`` the v2 suites
(:data:`SUITES`, version :data:`SUITES_VERSION`), ``DDHLS-v1`` the v0 suites it was published with
(:data:`SUITES_V0`). ``ddhls-gym suites`` lists the newest. The ``low-speed``, ``reversal`` and
``micro-step`` cases keep their names and references in both; the ``low-speed`` names are fixed by
the interfaces note (``low-speed/100nm_s`` ... ``low-speed/10um_s``).

A case's plant condition is read onto the environment's plant (for ``DDHLS-v2`` the v2 plant), so
``robust/...__slotted_motors`` is the v2 plant with slotted motors. Each case runs from the env's
steady start; metrics are taken after the settling window (0.5 s, the smooth start of the references).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from ddhls_gym.errors import ConfigError
from ddhls_gym.physics.motors import motor_class_overrides

__all__ = ["MACRO_SPEEDS_RPM", "SUITES", "SUITES_V0", "SUITES_V3", "SUITES_VERSION", "Case", "get_case",
           "list_cases", "suites_for"]

#: The newest suite set's version (the suites of ``DDHLS-v2``).
SUITES_VERSION = "v2"


@dataclass(frozen=True)
class Case:
    """One benchmark case: the env arguments that make it."""

    name: str
    reference: Mapping[str, Any]
    plant: Mapping[str, Mapping[str, Any]] = field(default_factory=dict)
    oil_temperature_c: float | None = None
    table_force_n: float = 0.0
    seed: int = 0
    description: str = ""
    bias_rad_s: float | None = None  #: the case's bias (macro) speed; None: the env's rule
    #: knots ``((0, ω0), (t1, ω1), ...)`` [s, rad/s] of a bias speed that changes during the run
    #: (``ddhls_gym.physics.bias_schedule``); None: constant
    bias_schedule: tuple[tuple[float, float], ...] | None = None


_FEEDS = {"100nm_s": 100e-9, "200nm_s": 200e-9, "500nm_s": 500e-9, "1um_s": 1e-6, "2um_s": 2e-6,
          "5um_s": 5e-6, "10um_s": 10e-6}

_LOW_SPEED = [Case(f"low-speed/{name}", {"kind": "constant", "velocity_m_s": v, "duration_s": 3.0, "ramp_s": 0.5},
                   description=f"constant feed {v * 1e9:g} nm/s after a 0.5 s smooth start")
              for name, v in _FEEDS.items()]

_REVERSAL = [
    Case("reversal/sine_100nm_2hz", {"kind": "sinusoid", "amplitude_m": 100e-9, "frequency_hz": 2.0,
                                     "duration_s": 3.0, "ramp_s": 0.5}, description="x = 100 nm (1 − cos 2π·2t)"),
    Case("reversal/sine_1um_0p5hz", {"kind": "sinusoid", "amplitude_m": 1e-6, "frequency_hz": 0.5,
                                     "duration_s": 4.0, "ramp_s": 0.5}, description="x = 1 µm (1 − cos 2π·0.5t)"),
    Case("reversal/sine_5um_1hz", {"kind": "sinusoid", "amplitude_m": 5e-6, "frequency_hz": 1.0,
                                   "duration_s": 4.0, "ramp_s": 0.5}, description="x = 5 µm (1 − cos 2πt)"),
    Case("reversal/triangle_500nm_1um_s", {"kind": "triangle", "stroke_m": 500e-9, "speed_m_s": 1e-6,
                                           "duration_s": 4.0, "blend_s": 0.1},
         description="500 nm strokes at 1 µm/s, 0.1 s reversals"),
    Case("reversal/triangle_2um_5um_s", {"kind": "triangle", "stroke_m": 2e-6, "speed_m_s": 5e-6,
                                         "duration_s": 4.0, "blend_s": 0.1},
         description="2 µm strokes at 5 µm/s, 0.1 s reversals"),
]

_MICRO_STEP = [
    Case(f"micro-step/{h}nm", {"kind": "staircase", "step_m": h * 1e-9, "dwell_s": dwell, "duration_s": 3.0,
                               "rise_s": 0.05}, description=f"{h} nm steps every {dwell} s, 50 ms rises")
    for h, dwell in ((10, 0.3), (20, 0.3), (50, 0.5), (100, 0.5))
]

_THERMAL = [
    Case("thermal/cold_start", {"kind": "constant", "velocity_m_s": 1e-6, "duration_s": 60.0, "ramp_s": 0.5},
         oil_temperature_c=15.0, description="1 µm/s for 60 s, oil starting 5 K below ambient"),
    Case("thermal/hot_start", {"kind": "constant", "velocity_m_s": 1e-6, "duration_s": 60.0, "ramp_s": 0.5},
         oil_temperature_c=30.0, description="1 µm/s for 60 s, oil starting 10 K above ambient"),
    Case("thermal/ambient_drift", {"kind": "constant", "velocity_m_s": 1e-6, "duration_s": 60.0, "ramp_s": 0.5},
         plant={"disturbances": {"ambient_drift_k_s": 0.5 / 60.0}},
         description="1 µm/s for 60 s while the ambient warms by 0.5 K/min"),
]

_PERTURBED = {
    "guide_friction_plus30": {"guide": {"coulomb": 10.4, "static": 13.0}},
    "bearings_minus20_heavy": {"screw_bearings": {"coulomb": 0.016, "static": 0.024},
                               "transmission": {"table_mass_kg": 30.0}},
    "thin_oil_warm_room": {"oil": {"reference_viscosity_pa_s": 0.016}, "disturbances": {"ambient_temperature_c": 25.0}},
    "strong_cogging": {"screw_motor": {"cogging_amplitude_n_m": 0.012}, "nut_motor": {"cogging_amplitude_n_m": 0.012}},
}
_ROBUST = [
    Case(f"robust/{base.name.split('/')[1]}__{tag}", base.reference, plant=plant, table_force_n=force,
         description=f"{base.description}; plant: {tag}" + (f"; {force:g} N axial load" if force else ""))
    for base in (_LOW_SPEED[3], _REVERSAL[1], _MICRO_STEP[2])
    for (tag, plant), force in zip(_PERTURBED.items(), (0.0, -30.0, 0.0, 0.0), strict=True)
]

#: The v0 suites, run by ``DDHLS-v1`` (and published with it).
SUITES_V0: dict[str, list[Case]] = {"low-speed": _LOW_SPEED, "reversal": _REVERSAL, "micro-step": _MICRO_STEP,
                                    "thermal": _THERMAL, "robust": _ROBUST}


# ---------------------------------------------------------------------------------------------- v2 suites
def _nested(dotted: Mapping[str, Any]) -> dict[str, dict[str, Any]]:
    out: dict[str, dict[str, Any]] = {}
    for key, value in dotted.items():
        section, _, name = key.partition(".")
        out.setdefault(section, {})[name] = value
    return out


def _rpm(rpm: float) -> float:
    return rpm * 2.0 * math.pi / 60.0


#: Bias (macro) speeds of the ``macro-speed`` suite [rpm]: the paper's range of macro speeds, from the
#: speed at which shear heating is negligible (60 rpm, 1 W) to the one at which it dominates (600 rpm, 110 W).
MACRO_SPEEDS_RPM = (60, 120, 300, 600)
_MACRO_FEEDS = {"100nm_s": 100e-9, "1um_s": 1e-6, "10um_s": 10e-6}
_MACRO_SPEED = [
    Case(f"macro-speed/{name}_{rpm}rpm", {"kind": "constant", "velocity_m_s": v, "duration_s": 3.0, "ramp_s": 0.5},
         bias_rad_s=_rpm(rpm), description=f"constant feed {v * 1e9:g} nm/s at a {rpm} rpm bias speed")
    for name, v in _MACRO_FEEDS.items() for rpm in MACRO_SPEEDS_RPM
]

#: Length of the v2 thermal runs [s]: ten minutes, several time constants of the oil film nodes (50 s, 92 s).
THERMAL_RUN_S = 600.0
_THERMAL_FEED = {"kind": "constant", "velocity_m_s": 1e-6, "duration_s": THERMAL_RUN_S, "ramp_s": 0.5}
_NO_CHILLER = {"supply": {"chiller": False}}
#: 60 rpm, 600 rpm from 2:10 to 6:00 (10 s ramps), 60 rpm again from 6:10
_BIAS_CHANGE = ((0.0, _rpm(60)), (120.0, _rpm(60)), (130.0, _rpm(600)), (360.0, _rpm(600)), (370.0, _rpm(60)))
_THERMAL_V2 = [
    Case("thermal/cold_start", _THERMAL_FEED, oil_temperature_c=15.0,
         description="1 µm/s for 10 min at 60 rpm, oil starting 5 K below the chiller's setpoint"),
    Case("thermal/hot_start", _THERMAL_FEED, oil_temperature_c=30.0,
         description="1 µm/s for 10 min at 60 rpm, oil starting 10 K above the setpoint, the chiller pulling it down"),
    Case("thermal/ambient_drift", _THERMAL_FEED, plant={"disturbances": {"ambient_drift_k_s": 0.5 / 60.0}},
         description="1 µm/s for 10 min at 60 rpm while the room warms by 0.5 K/min"),
    Case("thermal/fast_bias", _THERMAL_FEED, bias_rad_s=_rpm(600),
         description="1 µm/s for 10 min at a 600 rpm bias: shear heats the films, the chiller holds the supply"),
    Case("thermal/fast_bias_no_chiller", _THERMAL_FEED, bias_rad_s=_rpm(600), plant=_NO_CHILLER,
         description="1 µm/s for 10 min at a 600 rpm bias without the chiller"),
    Case("thermal/no_chiller", _THERMAL_FEED, plant=_NO_CHILLER,
         description="1 µm/s for 10 min at 60 rpm without the chiller (pump and throttling heat the oil)"),
    Case("thermal/bias_change", _THERMAL_FEED, bias_schedule=_BIAS_CHANGE,
         description="1 µm/s for 10 min; the bias runs 60 rpm, rises to 600 rpm over 10 s at 2 min, "
                     "falls back to 60 rpm over 10 s at 6 min: the films heat, then cool while the feed goes on"),
]

_PERTURBED_V2 = {  # strong_cogging is the slotted class now
    **{tag: plant for tag, plant in _PERTURBED.items() if tag != "strong_cogging"},
    "slotted_motors": _nested(motor_class_overrides("slotted")),
    "slotless_motors": _nested(motor_class_overrides("slotless")),
    # a screw shaft 22 % lighter than AACA's model (v1 finding: the inertia law then takes up cogging)
    "light_screw": {"transmission": {"screw_inertia_kg_m2": 1.35e-3 * 0.78}},
    # nothing periodic to cancel: slotless motors without ripple and with calibrated current sensors
    "slotless_calibrated": {motor: {"cogging_amplitude_n_m": 0.0, "ripple_fraction": 0.0,
                                    "current_offset_fraction": 0.0, "current_gain_mismatch": 0.0}
                            for motor in ("screw_motor", "nut_motor")},
}


def _robust(perturbed: Mapping[str, Mapping[str, Any]]) -> list[Case]:
    """The robust cases of the v2 and v3 suites: three base cases on each perturbed plant (-30 N on the heavy one)."""
    return [
        Case(f"robust/{base.name.split('/')[1]}__{tag}", base.reference, plant=plant,
             table_force_n=-30.0 if tag == "bearings_minus20_heavy" else 0.0,
             description=f"{base.description}; plant: {tag}"
             + ("; -30 N axial load" if tag == "bearings_minus20_heavy" else ""))
        for base in (_LOW_SPEED[3], _REVERSAL[1], _MICRO_STEP[2])
        for tag, plant in perturbed.items()
    ]


_ROBUST_V2 = _robust(_PERTURBED_V2)

#: The v2 suites, run by ``DDHLS-v2`` (the newest).
SUITES: dict[str, list[Case]] = {"low-speed": _LOW_SPEED, "reversal": _REVERSAL, "micro-step": _MICRO_STEP,
                                 "thermal": _THERMAL_V2, "robust": _ROBUST_V2, "macro-speed": _MACRO_SPEED}

# ---------------------------------------------------------------------------------------------- v3 suites
#: The robust plants of the v3 suites: the v2 ones, with the screw-bearing perturbations relative to the v3 plant's
#: catalogue bearings (0.125 / 0.1875 N·m) and their bristle stiffness following the friction level (the
#: pre-sliding distance F_s/σ0 of the v3 plant kept).
_PERTURBED_V3 = {
    **{tag: plant for tag, plant in _PERTURBED_V2.items() if tag != "bearings_minus20_heavy"},
    "bearings_minus20_heavy": {"screw_bearings": {"coulomb": 0.1, "static": 0.15, "sigma0": 240.0},
                               "transmission": {"table_mass_kg": 30.0}},
    "bearings_plus50_stiff": {"screw_bearings": {"coulomb": 0.1875, "static": 0.28125, "sigma0": 450.0}},
}
_ROBUST_V3 = _robust(_PERTURBED_V3)
#: The v3 suites, run by ``DDHLS-v3``: the v2 suites with the robust plants of the v3 plant.
SUITES_V3: dict[str, list[Case]] = {**SUITES, "robust": _ROBUST_V3}
_SETS = {1: SUITES_V0, 2: SUITES, 3: SUITES_V3}
_BY_NAME = {version: {case.name: case for cases in sets.values() for case in cases} for version, sets in _SETS.items()}


def suites_for(version: int = 2) -> dict[str, list[Case]]:
    """The suite set of environment version ``version`` (1: the v0 suites; 2: the v2 suites; 3: the v3 suites)."""
    try:
        return _SETS[version]
    except KeyError:
        raise ConfigError(f"environment version {version!r}: suites exist for {sorted(_SETS)}") from None


def get_case(name: str, version: int = 2) -> Case:
    """The case called ``name`` (``<suite>/<case>``) in the suites of environment version ``version``."""
    suites_for(version)
    try:
        return _BY_NAME[version][name]
    except KeyError:
        raise ConfigError(f"unknown case {name!r} (suites of DDHLS-v{version}); see `ddhls-gym suites`") from None


def list_cases(suite: str | None = None, version: int = 2) -> list[Case]:
    """Every case of ``suite`` (all suites when None) in the suites of environment version ``version``."""
    sets = suites_for(version)
    if suite is None:
        return list(_BY_NAME[version].values())
    if suite not in sets:
        raise ConfigError(f"unknown suite {suite!r}: one of {sorted(sets)} (DDHLS-v{version})")
    return list(sets[suite])
