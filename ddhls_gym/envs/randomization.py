"""Domain randomisation: a documented spec of parameter draws, sampled only from the env's generator.

A spec maps dotted plant keys (``section.name``) to a draw::

    {"guide.coulomb": {"scale": [0.8, 1.2]},              # multiply the base value by U(0.8, 1.2)
     "disturbances.ambient_temperature_c": {"uniform": [18, 24]},   # absolute U(18, 24)
     "table_force_n": {"uniform": [-20, 20]}}             # constant axial force on the table [N]

``randomize=True`` uses the environment version's default, :data:`DEFAULT_SPEC_V2` on ``DDHLS-v2`` and
``DDHLS-v3``, :data:`DEFAULT_SPEC` on ``DDHLS-v1``. Keys are drawn in sorted order, so a spec's draws do
not depend on how the mapping was written. Coulomb/static pairs that would invert are drawn with one
shared factor when both keys use the same ``scale`` range (``coupled`` below), keeping Fs ≥ Fc.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from ddhls_gym.envs.draws import uniform
from ddhls_gym.errors import ConfigError
from ddhls_gym.physics.params import PlantParams, check_parameter, real_number, show_value

__all__ = ["DEFAULT_SPEC", "DEFAULT_SPECS", "DEFAULT_SPEC_V2", "EXTRA_KEYS", "check_spec_ranges",
           "sample_randomization", "validate_spec"]

_LUGRE = ("screw_bearings", "guide", "nut_rolling")
DEFAULT_SPEC: dict[str, dict[str, list[float]]] = {
    **{f"{c}.coulomb": {"scale": [0.8, 1.2]} for c in _LUGRE},
    **{f"{c}.static": {"scale": [0.8, 1.2]} for c in _LUGRE},
    **{f"{c}.sigma0": {"scale": [0.7, 1.3]} for c in _LUGRE},
    "oil.reference_viscosity_pa_s": {"scale": [0.9, 1.1]},
    "transmission.table_mass_kg": {"scale": [0.8, 1.2]},
    "screw_motor.cogging_amplitude_n_m": {"scale": [0.5, 1.5]},
    "nut_motor.cogging_amplitude_n_m": {"scale": [0.5, 1.5]},
    "screw_motor.cogging_phase_rad": {"uniform": [0.0, 6.283185307179586]},
    "nut_motor.cogging_phase_rad": {"uniform": [0.0, 6.283185307179586]},
    "disturbances.ambient_temperature_c": {"uniform": [18.0, 24.0]},
    "table_force_n": {"uniform": [-20.0, 20.0]},
}
_TWO_PI = 6.283185307179586
#: ``DDHLS-v2``'s default spec: v1's, with the motor class drawn over the whole range (no cogging to the
#: slotted motor's 0.0127 N·m), the ripple's phase, a screw shaft up to 25 % lighter or 10 % heavier than
#: the model, and the bias (macro) speed from 60 to 600 rpm, so policies meet the v2 suites' dimensions.
DEFAULT_SPEC_V2: dict[str, dict[str, list[float]]] = {
    **{k: v for k, v in DEFAULT_SPEC.items() if not k.endswith("cogging_amplitude_n_m")},
    "screw_motor.cogging_amplitude_n_m": {"uniform": [0.0, 0.0127]},
    "nut_motor.cogging_amplitude_n_m": {"uniform": [0.0, 0.0127]},
    "screw_motor.ripple_phase_rad": {"uniform": [0.0, _TWO_PI]},
    "nut_motor.ripple_phase_rad": {"uniform": [0.0, _TWO_PI]},
    "transmission.screw_inertia_kg_m2": {"scale": [0.75, 1.1]},
    "bias_rad_s": {"uniform": [_TWO_PI, 10.0 * _TWO_PI]},
}
#: ``randomize=True`` per environment version.
DEFAULT_SPECS = {1: DEFAULT_SPEC, 2: DEFAULT_SPEC_V2, 3: DEFAULT_SPEC_V2}
#: Spec keys that are not plant parameters: a constant axial force on the table [N] and the bias speed
#: [rad/s] (used unless the env's ``bias_rad_s`` or the case sets it).
EXTRA_KEYS = ("table_force_n", "bias_rad_s")


def validate_spec(spec: Any, version: int = 2) -> dict[str, tuple[str, float, float]]:
    """Check a spec (``True``: the version's default); return ``{key: (kind, low, high)}``.

    Raises `ConfigError` naming the key.
    """
    if spec is True:
        spec = DEFAULT_SPECS[version]
    if not isinstance(spec, Mapping):
        raise ConfigError(f"randomize: expected False, True or a mapping, got {show_value(spec)}")
    base = PlantParams()
    out: dict[str, tuple[str, float, float]] = {}
    for key, draw in spec.items():
        if not isinstance(key, str):
            raise ConfigError(f"randomize: key {show_value(key)} must be a dotted plant key 'section.name' or one of "
                              f"{list(EXTRA_KEYS)}")
        if key not in EXTRA_KEYS:
            value = base.get(key)  # raises ConfigError for unknown keys
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise ConfigError(f"randomize['{key}']: only numeric keys are drawn ({key} is {show_value(value)})")
        if not isinstance(draw, Mapping) or len(draw) != 1 or next(iter(draw)) not in ("scale", "uniform"):
            raise ConfigError(f"randomize['{key}']: expected {{'scale': [lo, hi]}} or {{'uniform': [lo, hi]}}")
        kind, bounds = next(iter(draw.items()))
        if isinstance(bounds, (str, bytes)) or not isinstance(bounds, (list, tuple)) or len(bounds) != 2:
            raise ConfigError(f"randomize['{key}'].{kind} = {show_value(bounds)}: expected [low, high]")
        lo, hi = (real_number(b, f"randomize['{key}'].{kind}") for b in bounds)
        if not lo <= hi:
            raise ConfigError(f"randomize['{key}'].{kind} = {show_value(bounds)}: need finite low <= high")
        if kind == "scale" and lo <= 0:
            raise ConfigError(f"randomize['{key}'].scale = {bounds!r}: factors must be > 0")
        if key == "bias_rad_s" and not (kind == "uniform" and lo > 0 and hi <= 300):
            raise ConfigError(f"randomize['bias_rad_s'] = {dict(draw)!r}: must be {{'uniform': [lo, hi]}} "
                              "within (0, 300] rad/s")
        out[str(key)] = (kind, lo, hi)
    return out


def check_spec_ranges(spec: Mapping[str, tuple[str, float, float]], base: PlantParams) -> None:
    """Refuse a validated spec whose draws on ``base`` could leave a key's admissible range.

    Each key's extreme draws (``base`` value times the factors of a ``scale``, the bounds of a
    ``uniform``) are checked against its own range (``PlantParams``); the rules across keys are checked
    at each draw.

    Raises
    ------
    ConfigError
        Naming ``randomize['<key>']`` and the extreme value.
    """
    for key, (kind, lo, hi) in spec.items():
        if key in EXTRA_KEYS:
            continue
        value = base.get(key)
        for bound in (lo, hi):
            drawn = value * bound if kind == "scale" else bound
            try:
                if isinstance(value, int) and math.isfinite(drawn):
                    drawn = round(drawn)
                check_parameter(key, drawn)
            except ConfigError as exc:
                raise ConfigError(f"randomize['{key}'] = {{'{kind}': [{lo:g}, {hi:g}]}}: draws reach {drawn!r}, "
                                  f"outside the key's range ({exc})") from None


def sample_randomization(spec: Mapping[str, tuple[str, float, float]], base: PlantParams,
                         rng: np.random.Generator) -> tuple[PlantParams, dict[str, float]]:
    """Draw one plant (and the extra quantities such as ``table_force_n``) from a validated spec."""
    overrides: dict[str, Any] = {}
    extras: dict[str, float] = {}
    shared: dict[tuple[str, float, float], float] = {}
    for key in sorted(spec):
        kind, lo, hi = spec[key]
        section, _, name = key.partition(".")
        coupled = name in ("coulomb", "static") and kind == "scale"
        if coupled and (section, lo, hi) in shared:
            u = shared[(section, lo, hi)]
        else:
            u = uniform(rng, lo, hi)
            if coupled:
                shared[(section, lo, hi)] = u
        if key in EXTRA_KEYS:
            extras[key] = u
            continue
        value = base.get(key) * u if kind == "scale" else u
        overrides[key] = round(value) if isinstance(base.get(key), int) else value
    return (base.replace(**overrides) if overrides else base), extras
