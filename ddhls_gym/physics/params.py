"""Plant parameters: validated, documented, SI-unit dataclasses.

Every field carries metadata: ``unit``, ``doc``, admissible range and
``provenance`` (``src: ...`` for a readable source, ``assumed, typical`` for an
engineering choice, ``derived`` for a value computed from others). The
parameter reference in ``docs/parameters.md`` is generated from this metadata
(``ddhls-gym params --markdown``), so code and docs cannot drift.

Rotational LuGre components (screw support bearings, nut-side rolling support)
use torque/angle units; the LM guide uses force/length units. In the unit
strings below ``{F}`` stands for N or N·m and ``{x}`` for m or rad; error messages show the
resolved unit of the section (e.g. N for ``guide.coulomb``).

Every numeric key has a closed admissible range. Where no physical law sets a limit, the range holds
every real feed drive by orders of magnitude and says so (the ``why`` metadata, repeated in the
error message): its purpose is that no admissible value can overflow, underflow to zero or make a
matrix singular downstream (the shafts' mass matrix, the reciprocals the kernel precomputes, the
explicit thermal step, the AACA design). A value outside its range, a boolean or string where a
number belongs, NaN, ±inf and an integer too large for a float all raise `ConfigError` naming the key.
"""

from __future__ import annotations

import dataclasses
import difflib
import math
import numbers
from collections.abc import Mapping
from dataclasses import dataclass, field
from functools import cached_property
from typing import Any, ClassVar

from ddhls_gym.errors import ConfigError

__all__ = [
    "TORQUE_INTERFACES",
    "DisturbanceParams",
    "DriveParams",
    "DrivetrainParams",
    "HydrostaticBearingParams",
    "IntegratorParams",
    "LuGreParams",
    "MotorParams",
    "OilParams",
    "PlantParams",
    "SensorParams",
    "SupplyParams",
    "ThreadFilmParams",
    "TransmissionParams",
    "check_parameter",
    "real_number",
    "show_value",
]

# ----------------------------------------------------------------------------- admissible ranges
# Limits shared by several keys, each with the reason it holds (shown in the error message).
_MAX_TORQUE = 1e5
_WHY_TORQUE = "100 kN·m is beyond the largest direct-drive torque motors"
_MAX_FORCE = 1e7
_WHY_LOAD = "1 mN to 10 MN holds every preload and payload of a feed drive by orders of magnitude"
_MIN_HEAT_CAPACITY, _MAX_HEAT_CAPACITY = 1e-3, 1e18
_WHY_HEAT_CAPACITY = ("1 mJ/K is a few milligrams of steel; 1e18 J/K holds a node at its temperature (an "
                      "isothermal idealisation); between them the explicit thermal step stays finite")
_MAX_CONDUCTANCE = 1e6
_WHY_CONDUCTANCE = "1 MW/K is beyond any convection or oil cooling of a machine component"
_MAX_FLOW = 0.1
_WHY_FLOW = "100 L/s is beyond any hydrostatic supply (a feed drive's is about 1 L/min)"
_WHY_LEAD = "0.1 mm to 100 mm per turn holds every produced lead screw; the bias rule divides by the lead"
_WHY_INERTIA = ("1e-8 to 100 kg·m² holds the smallest servo rotor (about 1e-6) and the largest screw and motor "
                "(about 0.1) by orders of magnitude, and keeps the shafts' mass matrix invertible")
_WHY_MASS = "1 g (a MEMS stage) to 100 t (the heaviest machine-tool tables weigh tens of tonnes)"
_WHY_SPEED = "1e4 rad/s (95 000 rpm) is faster than any servo or spindle motor"
_WHY_BRISTLE_STIFFNESS = "1e12 N/m or N·m/rad is stiffer than any rolling contact (guides: 1e6 to 1e9 N/m)"
_WHY_DAMPING = "1e9 is far above any bristle damping or viscous friction of a rolling component"
_WHY_FRICTION = ("1e-15 is zero for every purpose and keeps the bristle bound g/σ0 and its reciprocal finite; "
                 "1e6 N or N·m is far above any guide or bearing")
_WHY_STRIBECK = "1e-9 to 1e3 m/s or rad/s; the kernel divides by the Stribeck velocity"
_WHY_VISCOSITY = "100 Pa·s is thicker than any lubricant (heavy gear oils are about 1 Pa·s cold)"
_WHY_WALTHER = "mineral and synthetic oils have A ≈ 7–12 and B ≈ 2.5–5 (ASTM D341)"
_WHY_OIL_PROPERTY = "liquids have 600–2 000 kg/m³ and 1 500–4 200 J/(kg·K)"
_WHY_SIZE = "a hydrostatic nut or bearing of a feed drive measures centimetres"
_WHY_POWER = "1 MW is beyond the hydraulic power unit of any machine tool"
_WHY_NOISE = "noise of that size would make the sensor useless"
_WHY_RESOLUTION = "the quantum's reciprocal is precomputed: it must stay finite"
#: Largest radius [m] of a thrust land (a hydrostatic thrust pad of a feed drive measures centimetres).
MAX_LAND_RADIUS_M = 1.0
#: Lowest temperature [°C] the oil can reach (the lowest ambient and initial oil temperature).
LOWEST_OIL_TEMPERATURE_C = -20.0
#: Largest kinematic viscosity [mm²/s] the Walther law may give at the lowest temperature.
MAX_WALTHER_VISCOSITY_CST = 1e7


def show_value(value: Any) -> str:
    """A short ``repr`` of ``value`` for an error message (a huge integer by its digit count).

    Parameters
    ----------
    value : object
        The offending value.

    Returns
    -------
    str
        ``repr(value)``, at most 80 characters; an integer of more than 20 digits as
        ``"an integer of N digits"`` (an integer of thousands of digits is too long for ``str``).
    """
    if isinstance(value, int) and not isinstance(value, bool) and abs(value) >= 10**20:
        sign = "-" if value < 0 else ""
        try:
            return f"{sign}an integer of {len(str(abs(value)))} digits"
        except ValueError:  # beyond the digits Python converts to text
            return f"{sign}an integer of about {int(abs(value).bit_length() * math.log10(2)) + 1} digits"
    try:
        text = repr(value)
    except Exception:  # a value whose repr fails is still named by its type
        text = f"<{type(value).__name__}>"
    return text if len(text) <= 80 else text[:77] + "..."


def real_number(value: Any, key: str, unit: str = "") -> float:
    """``value`` as a finite float, or `ConfigError` naming ``key``.

    Parameters
    ----------
    value : object
        A real number (``int``, ``float``, a numpy scalar; not a ``bool``).
    key : str
        The dotted key or argument name for the message.
    unit : str
        Appended to the message, e.g. ``" (s)"``.

    Returns
    -------
    float

    Raises
    ------
    ConfigError
        Not a number (a string, a boolean, a table, None...), NaN, ±inf, or an integer beyond the float range.
    """
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise ConfigError(f"{key} = {show_value(value)}: must be a number{unit}")
    try:
        out = float(value)
    except OverflowError:
        raise ConfigError(f"{key} = {show_value(value)}: out of range (beyond the float range){unit}") from None
    if not math.isfinite(out):
        raise ConfigError(f"{key} = {show_value(value)}: must be finite")
    return out


def _param(
    default: Any,
    unit: str,
    doc: str,
    *,
    low: float | None = None,
    high: float | None = None,
    low_open: bool = False,
    provenance: str = "assumed, typical",
    choices: tuple[str, ...] | None = None,
    why: str | None = None,
) -> Any:
    return field(
        default=default,
        metadata={
            "unit": unit,
            "doc": doc,
            "low": low,
            "high": high,
            "low_open": low_open,
            "provenance": provenance,
            "choices": choices,
            "why": why,
        },
    )


def _unit_text(section: str, unit: str) -> str:
    """The unit string of a field of ``section`` with the ``{F}`` and ``{x}`` placeholders resolved.

    Parameters
    ----------
    section : str
        The section name (``guide``, ``screw_bearings``, ...). A LuGre field outside a named
        component (a bare ``LuGreParams``) gets both readings, rotational and translational.
    unit : str
        The field's ``unit`` metadata.

    Returns
    -------
    str
        E.g. ``"N"`` for ``guide.coulomb``, ``"N·m·s/rad"`` for ``screw_bearings.sigma1``.
    """
    if "{" not in unit:
        return unit
    if section in LUGRE_UNITS:
        force, length = LUGRE_UNITS[section]
        return unit.replace("{F}", force).replace("{x}", length)
    rotational = unit.replace("{F}", "N·m").replace("{x}", "rad")
    translational = unit.replace("{F}", "N").replace("{x}", "m")
    return f"{rotational} rotational, {translational} translational"


def _unit_suffix(prefix: str, meta: Mapping[str, Any]) -> str:
    """`` (unit)`` for an error message about a field of section ``prefix``; empty when dimensionless."""
    unit = _unit_text(prefix.rpartition(".")[2], meta["unit"])
    return f" ({unit})" if unit not in ("1", "-") else ""


#: Keys of earlier parameter files and their current names (torques in N·m are suffixed ``_n_m``).
RENAMED_KEYS: dict[str, str] = {
    "peak_torque_nm": "peak_torque_n_m",
    "rated_torque_nm": "rated_torque_n_m",
    "cogging_amplitude_nm": "cogging_amplitude_n_m",
    "torque_noise_nm": "torque_noise_n_m",
}


class _Section:
    """Mixin: range validation from field metadata and strict construction from mappings."""

    SECTION: ClassVar[str] = ""

    def __post_init__(self) -> None:
        self.validate(self.SECTION)

    def validate(self, prefix: str) -> None:
        """Check types, finiteness and ranges of every field; raise `ConfigError` naming the key."""
        for f in dataclasses.fields(self):  # type: ignore[arg-type]
            key = f"{prefix}.{f.name}" if prefix else f.name
            _check_field(f, getattr(self, f.name), key, prefix)
        self._check_consistency(prefix)

    def _check_consistency(self, prefix: str) -> None:
        """Cross-field rules; overridden where a section has them."""

    @classmethod
    def from_mapping(cls, data: Mapping[str, Any], prefix: str = "") -> Any:
        """Build the section from a mapping, rejecting unknown keys with a suggestion."""
        prefix = prefix or cls.SECTION
        if not isinstance(data, Mapping):
            raise ConfigError(f"{prefix}: expected a table of keys, got {type(data).__name__}")
        names = [f.name for f in dataclasses.fields(cls)]  # type: ignore[arg-type]
        kwargs: dict[str, Any] = {}
        for key, value in data.items():
            if key in RENAMED_KEYS:
                raise ConfigError(f"unknown key '{prefix}.{key}': renamed to '{prefix}.{RENAMED_KEYS[key]}' "
                                  f"(a torque in N·m ends in _n_m; _nm means nanometres)")
            if key not in names:
                hint = difflib.get_close_matches(str(key), names, n=1)
                extra = f" (did you mean '{hint[0]}'?)" if hint else ""
                raise ConfigError(f"unknown key '{prefix}.{key}'{extra}")
            if isinstance(value, list):
                value = tuple(tuple(v) if isinstance(v, list) else v for v in value)
            kwargs[key] = value
        obj = cls.__new__(cls)
        defaults = _defaults_of(cls)
        for name in names:
            object.__setattr__(obj, name, kwargs.get(name, getattr(defaults, name)))
        obj.validate(prefix)
        return obj

    def to_mapping(self) -> dict[str, Any]:
        """Plain mapping of this section (TOML-ready)."""
        out: dict[str, Any] = {}
        for f in dataclasses.fields(self):  # type: ignore[arg-type]
            value = getattr(self, f.name)
            if isinstance(value, tuple):
                value = [list(v) for v in value]
            out[f.name] = value
        return out


_DEFAULTS: dict[type, Any] = {}


def _defaults_of(cls: type) -> Any:
    """The section class's default instance (built once: sections are immutable)."""
    if cls not in _DEFAULTS:
        _DEFAULTS[cls] = cls()
    return _DEFAULTS[cls]


def _check_field(f: dataclasses.Field, value: Any, key: str, prefix: str) -> None:
    """Check one field's value: type, finiteness and admissible range; `ConfigError` naming ``key``."""
    meta = f.metadata
    if meta.get("choices"):
        if not isinstance(value, str) or value not in meta["choices"]:
            raise ConfigError(f"{key} = {show_value(value)}: must be one of {list(meta['choices'])}")
        return
    if isinstance(f.default, bool):
        if not isinstance(value, bool):
            raise ConfigError(f"{key} = {show_value(value)}: must be true or false")
        return
    if isinstance(f.default, tuple):
        _check_lands(key, value)
        return
    if isinstance(f.default, int):
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(f"{key} = {show_value(value)}: must be an integer")
    elif isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ConfigError(f"{key} = {show_value(value)}: must be a number{_unit_suffix(prefix, meta)}")
    if isinstance(value, float) and not math.isfinite(value):
        raise ConfigError(f"{key} = {value!r}: must be finite")
    # (an int compares exactly with the bounds, however large: it never goes through a float here)
    low, high = meta["low"], meta["high"]
    why = f": {meta['why']}" if meta.get("why") else ""
    if low is not None and (value < low or (meta["low_open"] and value == low)):
        op = ">" if meta["low_open"] else ">="
        raise ConfigError(f"{key} = {show_value(value)}: must be {op} {_bound(low)}{_unit_suffix(prefix, meta)}{why}")
    if high is not None and value > high:
        raise ConfigError(f"{key} = {show_value(value)}: must be <= {_bound(high)}{_unit_suffix(prefix, meta)}{why}")


def _bound(x: float) -> str:
    """A range bound for a message, as Python writes it (``1.0``, ``1e-05``, ``100000.0``)."""
    return str(x)


def check_parameter(dotted: str, value: Any) -> None:
    """Check one plant parameter's value alone: its type, finiteness and admissible range.

    The rules across keys (e.g. ``static >= coulomb``) are not checked: they need the other values.

    Parameters
    ----------
    dotted : str
        The key, ``"section.name"`` (e.g. ``"transmission.table_mass_kg"``).
    value : object
        The candidate value.

    Raises
    ------
    ConfigError
        An unknown key, or a value the key does not admit; the message names the key.
    """
    section, _, name = dotted.partition(".") if isinstance(dotted, str) else ("", "", "")
    cls = _SECTIONS.get(section)
    fields = {f.name: f for f in dataclasses.fields(cls)} if cls is not None else {}  # type: ignore[arg-type]
    if name not in fields:
        raise ConfigError(f"unknown key {show_value(dotted)}")
    _check_field(fields[name], value, dotted, section)


def _check_lands(key: str, lands: Any) -> None:
    if not isinstance(lands, tuple) or not lands:
        raise ConfigError(f"{key} = {show_value(lands)}: must be a non-empty list of [inner, outer] radii (m)")
    for land in lands:
        ok = (
            isinstance(land, tuple)
            and len(land) == 2
            and all(isinstance(r, (int, float)) and not isinstance(r, bool) for r in land)
            and all(0 < r <= MAX_LAND_RADIUS_M for r in land)  # (exact for ints of any size; False for NaN)
            and land[0] < land[1]
        )
        if not ok:
            raise ConfigError(f"{key}: land {show_value(land)} must be [inner, outer] radii with 0 < inner < outer "
                              f"<= {MAX_LAND_RADIUS_M:g} (m): a thrust pad of a feed drive measures centimetres")


@dataclass(frozen=True, kw_only=True)
class TransmissionParams(_Section):
    """Lead screw, inertias and the translating mass (docs/physics.md, section 1)."""

    SECTION: ClassVar[str] = "transmission"
    lead_m: float = _param(0.010, "m", "Screw lead P_h (single start); table moves lead/(2π) per rad", low=1e-4,
                           high=0.1, why=_WHY_LEAD)
    screw_inertia_kg_m2: float = _param(1.35e-3, "kg·m²", "Screw shaft + screw motor rotor + coupling inertia J_s",
                                        low=1e-8, high=100.0, why=_WHY_INERTIA,
                                        provenance="assumed; computed from geometry")
    nut_inertia_kg_m2: float = _param(2.7e-3, "kg·m²", "Nut body + pulleys + nut motor rotor inertia J_n",
                                      low=1e-8, high=100.0, why=_WHY_INERTIA,
                                      provenance="assumed; computed from geometry")
    table_mass_kg: float = _param(25.0, "kg", "Translating mass m (table, nut housing, payload)", low=1e-3,
                                  high=1e5, why=_WHY_MASS)


@dataclass(frozen=True, kw_only=True)
class DrivetrainParams(_Section):
    """Rigid or compliant axial drive train (docs/physics.md, section 12).

    ``rigid``: the table is locked to the shafts, x = p (θ_s − θ_n). ``compliant``: the table is a
    separate mass on the axial stiffness chain (support bearings, screw, nut oil film in series) with
    a viscous (squeeze-film) damper; the grating reads the table, the encoders the motors.
    """

    SECTION: ClassVar[str] = "drivetrain"
    model: str = _param("rigid", "-", "Drive-train model: 'rigid' (x = p φ) or 'compliant' (table on the axial "
                        "spring chain)", choices=("rigid", "compliant"))
    support_bearing_stiffness_n_per_m: float = _param(
        2e8, "N/m", "Axial stiffness of the screw's fixed-end support bearings (preloaded angular-contact pair)",
        low=1e6, high=1e11, provenance="assumed, typical of preloaded angular-contact pairs (docs/physics.md §12)")
    screw_root_diameter_m: float = _param(0.030, "m", "Screw root diameter d_r (axial stiffness E π d_r²/4 / L)",
                                          low=1e-3, high=0.2, provenance="assumed; 35 mm screw, 10 mm lead")
    screw_free_length_m: float = _param(0.30, "m", "Screw length L between the fixed bearing and the nut",
                                        low=0.01, high=5.0)
    youngs_modulus_pa: float = _param(2.1e11, "Pa", "Young's modulus E of the screw steel", low=1e10, high=5e11,
                                      provenance="src: steel, E ≈ 210 GPa (any handbook)")
    nut_film_stiffness_n_per_m: float = _param(
        4.8e8, "N/m", "Axial stiffness of the hydrostatic thread film (opposed flanks, capillary restrictors)",
        low=1e6, high=1e11, provenance="derived: 6 p_s β(1−β) A_e/h0, opposed flanks, β = 0.5 (docs/physics.md §12)")
    damping_ratio: float = _param(0.025, "1", "Damping ratio ζ of the axial mode (squeeze film, structure)",
                                  low=0.0, high=2.0, provenance="assumed, typical of feed-drive axial modes")
    thermal_growth: bool = _param(False, "-", "Screw thermal growth: the table moves by α L (T − T_ref) against "
                                  "the motor angles (seen by the grating, not by the encoders)")
    screw_expansion_coefficient_1_k: float = _param(11.8e-6, "1/K", "Thermal expansion coefficient α of the screw",
                                                    low=0.0, high=5e-5, provenance="src: steel, 11.5–12e-6 /K")
    growth_reference_temperature_c: float = _param(20.0, "°C", "Temperature T_ref at which the lead is true",
                                                   low=-20.0, high=60.0,
                                                   provenance="src: ISO 1 standard reference temperature")

    def axial_stiffness_n_per_m(self) -> float:
        """Series stiffness k of support bearings, screw (E A / L) and nut film [N/m]."""
        screw = self.youngs_modulus_pa * math.pi * self.screw_root_diameter_m**2 / 4.0 / self.screw_free_length_m
        return 1.0 / (1.0 / self.support_bearing_stiffness_n_per_m + 1.0 / screw
                      + 1.0 / self.nut_film_stiffness_n_per_m)


@dataclass(frozen=True, kw_only=True)
class MotorParams(_Section):
    """Servo motor with a torque-mode drive (docs/physics.md, section 8)."""

    SECTION: ClassVar[str] = "motor"
    peak_torque_n_m: float = _param(4.0, "N·m", "Peak torque; the command in [-1, 1] is scaled to it and saturates",
                                   low=0.0, low_open=True, high=_MAX_TORQUE, why=_WHY_TORQUE)
    rated_torque_n_m: float = _param(1.27, "N·m", "Rated (continuous) torque, 400 W class", low=0.0, low_open=True,
                                    high=_MAX_TORQUE, why=_WHY_TORQUE)
    current_loop_time_constant_s: float = _param(3e-4, "s", "First-order current-loop lag τ_i", low=1e-6, high=0.01)
    cogging_amplitude_n_m: float = _param(0.006, "N·m", "Cogging torque amplitude (≈0.5 % of rated)", low=0.0,
                                          high=_MAX_TORQUE, why=_WHY_TORQUE)
    cogging_periods_per_rev: int = _param(36, "1/rev", "Cogging/ripple harmonic (slot harmonic)", low=0, high=1000)
    cogging_phase_rad: float = _param(0.0, "rad", "Cogging phase offset", low=-10.0, high=10.0)
    ripple_fraction: float = _param(0.005, "1", "Torque ripple amplitude as a fraction of the applied torque",
                                    low=0.0, high=0.2)
    pole_pairs: int = _param(0, "1", "Pole pairs p_p; the ripple then acts at ripple_electrical_harmonic × p_p per "
                             "rev (0: the ripple rides on the cogging harmonic)", low=0, high=50)
    ripple_electrical_harmonic: int = _param(6, "1", "Electrical harmonic of the current-related ripple (6th for a "
                                             "3-phase PMSM)", low=1, high=48,
                                             provenance="src: 3-phase PMSM ripple at 6 f_el (docs/physics.md §8)")
    ripple_phase_rad: float = _param(0.0, "rad", "Phase of the ripple at its own harmonic", low=-10.0, high=10.0)
    max_speed_rad_s: float = _param(314.0, "rad/s", "Rated maximum speed (3000 rpm); used by safety limits",
                                    low=0.0, low_open=True, high=1e4, why=_WHY_SPEED)
    bearing_friction: bool = _param(False, "-", "The motor's own bearings and shaft seal as a LuGre component "
                                    "(section screw_motor_bearings / nut_motor_bearings) on its shaft")
    torque_resolution_n_m: float = _param(0.0, "N·m", "Quantum of the torque (current) command the drive "
                                          "realises; 0: continuous", low=0.0, high=0.1,
                                          provenance="assumed: ≈ 1e-3 N·m is 13 bit over ±4 N·m (docs/physics.md §8)")
    dead_band_n_m: float = _param(0.0, "N·m", "Width d of the current loop's smooth dead zone at zero current: "
                                  "T = T_c (1 − exp(−(T_c/d)²)); 0: none", low=0.0, high=0.1,
                                  provenance="assumed, low confidence (docs/physics.md §8)")
    current_offset_fraction: float = _param(
        0.0, "1", "Offset of the phase-current measurement: amplitude of the q-axis current error it leaves, as a "
        "fraction of rated current (torque ripple at 1× the electrical frequency, this times rated torque); a "
        "single phase's offset o gives 2o/√3", low=0.0, high=0.05,
        provenance="src: offset → 1× f_el ripple (Chung and Sul 1998; Song et al. 2025); magnitude assumed "
        "(docs/physics.md §13)")
    current_offset_phase_rad: float = _param(0.0, "rad", "Phase of the offset ripple at the electrical angle",
                                             low=-10.0, high=10.0)
    current_gain_mismatch: float = _param(
        0.0, "1", "Gain difference k_a − k_b of the two measured phase currents: torque ripple at 2× the electrical "
        "frequency of amplitude (k_a − k_b)/√3 times the applied torque", low=0.0, high=0.1,
        provenance="src: gain mismatch → 2× f_el ripple (Chung and Sul 1998); magnitude assumed "
        "(docs/physics.md §13)")
    current_gain_phase_rad: float = _param(0.0, "rad", "Phase of the gain-mismatch ripple at twice the electrical "
                                           "angle", low=-10.0, high=10.0)
    current_noise_n_m: float = _param(
        0.0, "N·m", "Current-loop noise reaching the torque: standard deviation of the torque error, drawn each "
        "servo period and tracked through the current loop's lag", low=0.0, high=1.0, why=_WHY_NOISE,
        provenance="derived: current sensing of 13 effective bits over ± peak, averaged over a servo period "
        "(docs/physics.md §13)")

    def _check_consistency(self, prefix: str) -> None:
        if (self.current_offset_fraction > 0.0 or self.current_gain_mismatch > 0.0) and self.pole_pairs == 0:
            raise ConfigError(f"{prefix}.current_offset_fraction / current_gain_mismatch: the current-sensor ripple "
                              f"acts at the electrical angle, which needs {prefix}.pole_pairs > 0")
        if self.rated_torque_n_m > self.peak_torque_n_m:
            raise ConfigError(f"{prefix}.rated_torque_n_m = {self.rated_torque_n_m}: must be <= peak_torque_n_m "
                              f"= {self.peak_torque_n_m}")


@dataclass(frozen=True, kw_only=True)
class LuGreParams(_Section):
    """LuGre friction of one rolling component with temperature and load factors (docs/physics.md, section 7).

    ``F = σ0 z + σ1 dz/dt + σ2(T) v``, ``dz/dt = v − σ0 |v| z / g(v)``,
    ``g(v) = f_T f_N [Fc + (Fs − Fc) exp(−(|v|/vs)^δ)]``,
    ``f_T = exp(−κ_T (T − T0))``, ``f_N = (N + N_pre)/(N0 + N_pre)``,
    ``σ2(T) = σ2 exp(−λ_g (T − T0))``.
    """

    SECTION: ClassVar[str] = "lugre"
    sigma0: float = _param(300.0, "{F}/{x}", "Bristle stiffness σ0", low=0.0, low_open=True, high=1e12,
                           why=_WHY_BRISTLE_STIFFNESS)
    sigma1: float = _param(0.5, "{F}·s/{x}", "Bristle micro-damping σ1", low=0.0, high=1e9, why=_WHY_DAMPING)
    sigma2: float = _param(1e-3, "{F}·s/{x}", "Viscous coefficient σ2 at T0", low=0.0, high=1e9, why=_WHY_DAMPING)
    coulomb: float = _param(0.02, "{F}", "Coulomb level Fc at T0 and nominal load", low=1e-15, high=1e6,
                            why=_WHY_FRICTION)
    static: float = _param(0.03, "{F}", "Static (break-away) level Fs at T0 and nominal load", low=1e-15, high=1e6,
                           why=_WHY_FRICTION)
    stribeck_velocity: float = _param(0.05, "{x}/s", "Stribeck velocity vs", low=1e-9, high=1e3, why=_WHY_STRIBECK)
    stribeck_exponent: float = _param(1.0, "1", "Stribeck shape exponent δ (1: exponential, 2: Gaussian)",
                                      low=0.5, high=2.0)
    temperature_coefficient: float = _param(0.01, "1/K", "κ_T: Fc, Fs scale by exp(−κ_T (T − T0))", low=0.0,
                                            high=0.2)
    viscous_temperature_coefficient: float = _param(0.036, "1/K", "λ_g: σ2 scales by exp(−λ_g (T − T0))",
                                                    low=0.0, high=0.2)
    reference_temperature_c: float = _param(20.0, "°C", "T0 of the friction parameters", low=-20.0, high=100.0)
    preload_n: float = _param(1000.0, "N", "N_pre in the load factor f_N", low=1e-3, high=_MAX_FORCE, why=_WHY_LOAD)
    nominal_load_n: float = _param(0.0, "N", "N0: load at which Fc, Fs are given", low=0.0, high=_MAX_FORCE,
                                   why=_WHY_LOAD)
    heat_capacity_j_k: float = _param(2000.0, "J/K", "Heat capacity of the component's thermal node",
                                      low=_MIN_HEAT_CAPACITY, high=_MAX_HEAT_CAPACITY, why=_WHY_HEAT_CAPACITY)
    conductance_w_k: float = _param(2.0, "W/K", "Convection conductance of the node to ambient", low=0.0,
                                    low_open=True, high=_MAX_CONDUCTANCE, why=_WHY_CONDUCTANCE)
    dwell_static_ratio: float = _param(1.0, "1", "F_s∞/F_s: break-away after a long rest over that after none "
                                       "(rising static friction; 1: none)", low=1.0, high=3.0,
                                       provenance="assumed (Armstrong-Hélouvry 1994 form; docs/physics.md §7)")
    dwell_time_constant_s: float = _param(10.0, "s", "γ in F_s(t) = F_s + (F_s∞ − F_s) t/(t + γ), t the contact age",
                                          low=1e-3, high=1e4, provenance="assumed (Armstrong-Hélouvry 1994 form)")

    def memory_distance(self) -> float:
        """Slip D_c [m or rad] over which the contacts renew: the pre-sliding distance F_s/σ0."""
        return self.static / self.sigma0

    def _check_consistency(self, prefix: str) -> None:
        if self.static < self.coulomb:
            raise ConfigError(f"{prefix}.static = {self.static}: must be >= {prefix}.coulomb = {self.coulomb}")


def _screw_bearings() -> LuGreParams:
    return LuGreParams(sigma0=300.0, sigma1=0.5, sigma2=1e-3, coulomb=0.02, static=0.03, stribeck_velocity=0.05,
                       preload_n=1000.0, nominal_load_n=0.0)


def _guide() -> LuGreParams:
    return LuGreParams(sigma0=1e7, sigma1=3e3, sigma2=100.0, coulomb=8.0, static=10.0, stribeck_velocity=1e-3,
                       preload_n=2000.0, nominal_load_n=245.0, heat_capacity_j_k=5000.0, conductance_w_k=5.0)


def _nut_rolling() -> LuGreParams:
    return LuGreParams(sigma0=300.0, sigma1=0.3, sigma2=1e-3, coulomb=0.01, static=0.015, stribeck_velocity=0.05,
                       preload_n=500.0, nominal_load_n=0.0, heat_capacity_j_k=1000.0, conductance_w_k=1.0)


def _motor_bearings() -> LuGreParams:
    return LuGreParams(sigma0=80.0, sigma1=0.1, sigma2=1e-4, coulomb=0.005, static=0.008, stribeck_velocity=0.05,
                       preload_n=100.0, nominal_load_n=0.0, heat_capacity_j_k=1500.0, conductance_w_k=1.5)


@dataclass(frozen=True, kw_only=True)
class OilParams(_Section):
    """Lubricating oil: viscosity–temperature law and thermophysical properties (docs/physics.md, sections 5–6)."""

    SECTION: ClassVar[str] = "oil"
    viscosity_law: str = _param("exponential", "-", "Viscosity law: 'exponential' (Reynolds) or 'walther' "
                                "(ASTM D341)", choices=("exponential", "walther"))
    reference_viscosity_pa_s: float = _param(0.0186, "Pa·s", "Dynamic viscosity μ_ref at T_ref (spindle oil #1)",
                                             low=0.0, low_open=True, high=100.0, why=_WHY_VISCOSITY,
                                             provenance="src: Stachowiak & Batchelor Tab. 2.3")
    reference_temperature_c: float = _param(30.0, "°C", "T_ref of μ_ref", low=-20.0, high=150.0,
                                            provenance="src: Stachowiak & Batchelor Tab. 2.3")
    viscosity_temperature_coefficient: float = _param(0.036, "1/K", "λ in μ = μ_ref exp(−λ (T − T_ref))",
                                                      low=0.0, low_open=True, high=0.2,
                                                      provenance="src: Stachowiak & Batchelor Tab. 2.3 (30–60 °C)")
    walther_a: float = _param(11.0359, "1", "Walther A in log10 log10(ν[cSt] + 0.7) = A − B log10(T[K])",
                              low=0.0, high=30.0, why=_WHY_WALTHER,
                              provenance="derived: fit of spindle oil #1 at 30 and 100 °C")
    walther_b: float = _param(4.3951, "1", "Walther B", low=0.0, low_open=True, high=20.0, why=_WHY_WALTHER,
                              provenance="derived: fit of spindle oil #1 at 30 and 100 °C")
    density_kg_m3: float = _param(868.0, "kg/m³", "Oil density ρ", low=0.0, low_open=True, high=1e5,
                                  why=_WHY_OIL_PROPERTY, provenance="src: Modelica MineralOil")
    specific_heat_j_kg_k: float = _param(2010.0, "J/(kg·K)", "Oil specific heat c_p", low=0.0, low_open=True,
                                         high=1e5, why=_WHY_OIL_PROPERTY, provenance="src: Modelica MineralOil")

    def _check_consistency(self, prefix: str) -> None:
        """The Walther law must give a finite viscosity down to the lowest oil temperature.

        ``log10 log10(ν + 0.7) = A − B log10(T)`` is largest at the lowest temperature; ν there must not
        exceed :data:`MAX_WALTHER_VISCOSITY_CST` (thicker than any lubricant), else ``10^(10^…)`` overflows.
        """
        if self.viscosity_law != "walther":
            return
        exponent = self.walther_a - self.walther_b * math.log10(LOWEST_OIL_TEMPERATURE_C + 273.15)
        if exponent > math.log10(math.log10(MAX_WALTHER_VISCOSITY_CST + 0.7)):
            raise ConfigError(f"{prefix}.walther_a = {self.walther_a!r}, {prefix}.walther_b = {self.walther_b!r}: "
                              f"the Walther viscosity at {LOWEST_OIL_TEMPERATURE_C:g} °C would be 10^(10^"
                              f"{exponent:.3g}) mm²/s; it must be at most {MAX_WALTHER_VISCOSITY_CST:g} mm²/s "
                              "(thicker than any lubricant)")


@dataclass(frozen=True, kw_only=True)
class ThreadFilmParams(_Section):
    """Hydrostatic thread film between nut and screw (docs/physics.md, section 4).

    Torque ``T_nut = μ(T) r_m² A_L / h0 · (ω_s − ω_n)``: linear through the origin, no static friction.
    """

    SECTION: ClassVar[str] = "thread_film"
    mean_radius_m: float = _param(0.0175, "m", "Mean thread flank radius r_m", low=0.0, low_open=True, high=1.0,
                                  why=_WHY_SIZE)
    land_area_m2: float = _param(4.1e-3, "m²", "Total land area A_L (both flanks, all engaged turns)", low=0.0,
                                 low_open=True, high=10.0, why=_WHY_SIZE,
                                 provenance="derived: 2 flanks × 6 turns × 2π r_m b_L / cos 15°")
    clearance_m: float = _param(15e-6, "m", "Flank clearance h0", low=1e-7, high=1e-3)
    flow_m3_s: float = _param(2.5e-5, "m³/s", "Oil flow through the nut (≈1.5 L/min)", low=0.0, low_open=True,
                              high=_MAX_FLOW, why=_WHY_FLOW)
    heat_capacity_j_k: float = _param(2300.0, "J/K", "Heat capacity of the nut node (≈5 kg steel)",
                                      low=_MIN_HEAT_CAPACITY, high=_MAX_HEAT_CAPACITY, why=_WHY_HEAT_CAPACITY)
    conductance_w_k: float = _param(2.0, "W/K", "Convection conductance nut → ambient", low=0.0,
                                    high=_MAX_CONDUCTANCE, why=_WHY_CONDUCTANCE)
    throttle_heat_fraction: float = _param(0.8, "1", "η_thr: share of p_s·Q dissipated in this node", low=0.0,
                                           high=1.0)

    def torque_coefficient_geometry(self) -> float:
        """Geometry factor G [m³] such that the viscous coefficient is c = G μ."""
        return self.mean_radius_m**2 * self.land_area_m2 / self.clearance_m


@dataclass(frozen=True, kw_only=True)
class HydrostaticBearingParams(_Section):
    """Hydrostatic journal + thrust bearings carrying the rotating nut (docs/physics.md, section 4).

    Journal (Petroff): ``c_j = μ (D/2)² A_land / h``; thrust lands: ``c_t = Σ π μ (Ro⁴ − Ri⁴)/(2h)``.
    """

    SECTION: ClassVar[str] = "nut_bearings"
    journal_diameter_m: float = _param(0.080, "m", "Journal diameter D", low=0.0, low_open=True, high=2.0,
                                       why=_WHY_SIZE)
    journal_length_m: float = _param(0.060, "m", "Journal length L", low=0.0, low_open=True, high=2.0, why=_WHY_SIZE)
    journal_land_fraction: float = _param(0.5, "1", "Land share of the journal area (rest are recesses)",
                                          low=0.0, low_open=True, high=1.0)
    journal_clearance_m: float = _param(20e-6, "m", "Journal radial clearance h", low=1e-7, high=1e-3)
    thrust_lands_m: tuple[tuple[float, float], ...] = _param(
        ((0.030, 0.035), (0.045, 0.050)), "m", "Annular thrust lands [inner, outer] radius of one pad")
    thrust_pads: int = _param(2, "1", "Number of thrust pads (opposed pair = 2)", low=0, high=8)
    thrust_clearance_m: float = _param(20e-6, "m", "Thrust film thickness", low=1e-7, high=1e-3)
    flow_m3_s: float = _param(1.7e-5, "m³/s", "Oil flow through the bearings (≈1 L/min)", low=0.0, low_open=True,
                              high=_MAX_FLOW, why=_WHY_FLOW)
    heat_capacity_j_k: float = _param(3000.0, "J/K", "Heat capacity of the bearing node", low=_MIN_HEAT_CAPACITY,
                                      high=_MAX_HEAT_CAPACITY, why=_WHY_HEAT_CAPACITY)
    conductance_w_k: float = _param(3.0, "W/K", "Convection conductance bearings → ambient", low=0.0,
                                    high=_MAX_CONDUCTANCE, why=_WHY_CONDUCTANCE)
    throttle_heat_fraction: float = _param(0.8, "1", "η_thr: share of p_s·Q dissipated in this node", low=0.0,
                                           high=1.0)

    def torque_coefficient_geometry(self) -> float:
        """Geometry factor G [m³] such that the viscous coefficient is c = G μ."""
        radius = 0.5 * self.journal_diameter_m
        land_area = math.pi * self.journal_diameter_m * self.journal_length_m * self.journal_land_fraction
        journal = radius**2 * land_area / self.journal_clearance_m
        pad = sum(math.pi * (ro**4 - ri**4) / (2.0 * self.thrust_clearance_m) for ri, ro in self.thrust_lands_m)
        return journal + self.thrust_pads * pad


@dataclass(frozen=True, kw_only=True)
class SupplyParams(_Section):
    """Hydraulic supply: pump, reservoir and its thermal node (docs/physics.md, sections 5–6)."""

    SECTION: ClassVar[str] = "supply"
    pressure_pa: float = _param(2e6, "Pa", "Supply pressure p_s (capillary restrictors)", low=0.0, low_open=True,
                                high=2e7)
    reservoir_heat_capacity_j_k: float = _param(3.5e4, "J/K", "Reservoir heat capacity (≈20 L of oil)",
                                                low=_MIN_HEAT_CAPACITY, high=_MAX_HEAT_CAPACITY,
                                                why=_WHY_HEAT_CAPACITY)
    reservoir_conductance_w_k: float = _param(8.0, "W/K", "Reservoir conductance to ambient (C/G ≈ 1.2 h)", low=0.0,
                                              low_open=True, high=_MAX_CONDUCTANCE, why=_WHY_CONDUCTANCE)
    pump_loss_w: float = _param(30.0, "W", "Pump and motor losses heating the reservoir", low=0.0, high=1e6,
                                why=_WHY_POWER)
    flow_model: str = _param("constant", "-", "Oil flow: 'constant' (the flow_m3_s keys) or 'capillary' (capillary "
                             "restrictors, Q ∝ 1/μ(T_supply); flow_m3_s at oil.reference_temperature_c)",
                             choices=("constant", "capillary"),
                             provenance="src: Hagen–Poiseuille, Q = π d⁴ Δp / (128 μ l) (Rowe 1989)")
    chiller: bool = _param(False, "-", "Supply-temperature control: a cooling-only chiller on the reservoir")
    chiller_setpoint_c: float = _param(20.0, "°C", "Chiller setpoint (machine tools often follow the room)",
                                       low=0.0, high=60.0)
    chiller_capacity_w: float = _param(500.0, "W", "Chiller cooling capacity (heat it can remove)", low=0.0,
                                       low_open=True, high=1e5, provenance="assumed, typical (small oil cooler)")
    chiller_time_constant_s: float = _param(120.0, "s", "Time constant with which the chiller pulls the supply to "
                                            "its setpoint (unsaturated)", low=0.0, low_open=True, high=1e5,
                                            provenance="assumed, typical")


@dataclass(frozen=True, kw_only=True)
class SensorParams(_Section):
    """Motor encoders, linear grating, oil thermometer and torque readout."""

    SECTION: ClassVar[str] = "sensors"
    encoder_counts_per_rev: int = _param(2**23, "1/rev", "Motor encoder counts per revolution (23 bit)", low=1,
                                         high=2**31)
    encoder_noise_rad: float = _param(0.0, "rad", "Encoder noise, standard deviation", low=0.0, high=1.0,
                                      why=_WHY_NOISE)
    grating_resolution_m: float = _param(1e-9, "m", "Linear grating resolution (interpolated)", low=1e-18,
                                         high=1e-5, why=_WHY_RESOLUTION,
                                         provenance="assumed, typical (LIP-class); TDMS bench used 10 nm")
    grating_noise_m: float = _param(0.3e-9, "m", "Grating noise, standard deviation", low=0.0, high=1e-3,
                                    why=_WHY_NOISE)
    temperature_resolution_k: float = _param(0.01, "K", "Oil thermometer resolution", low=1e-18, high=10.0,
                                             why=_WHY_RESOLUTION)
    temperature_noise_k: float = _param(0.005, "K", "Oil thermometer noise, standard deviation", low=0.0,
                                        high=10.0, why=_WHY_NOISE)
    torque_noise_n_m: float = _param(1e-3, "N·m", "Motor torque (current) readout noise, standard deviation",
                                    low=0.0, high=_MAX_TORQUE, why=_WHY_TORQUE)


@dataclass(frozen=True, kw_only=True)
class DisturbanceParams(_Section):
    """Environment of the machine: ambient temperature and its drift, floor vibration, extra loads."""

    SECTION: ClassVar[str] = "disturbances"
    ambient_temperature_c: float = _param(20.0, "°C", "Ambient temperature at t = 0", low=-20.0, high=60.0)
    ambient_drift_k_s: float = _param(0.0, "K/s", "Linear ambient temperature drift", low=-0.01, high=0.01)
    vibration_acceleration_m_s2: float = _param(0.0, "m/s²", "Floor vibration amplitude along the axis", low=0.0,
                                                high=50.0)
    vibration_frequency_hz: float = _param(30.0, "Hz", "Floor vibration frequency", low=0.0, low_open=True,
                                           high=500.0)
    extra_normal_load_n: float = _param(0.0, "N", "Extra normal load on the guide (payload)", low=0.0,
                                        high=_MAX_FORCE, why=_WHY_LOAD)


#: Torque command interfaces of the drive (docs/physics.md §13).
TORQUE_INTERFACES = ("ideal", "per_mille", "analog")


@dataclass(frozen=True, kw_only=True)
class DriveParams(_Section):
    """The servo drive's command interface and servo period (docs/physics.md, section 13).

    ``torque_interface`` sets the torque command's resolution when a motor's ``torque_resolution_n_m`` is 0:
    ``ideal`` none; ``per_mille`` the CiA 402 cyclic-synchronous-torque step, rated torque / 1000;
    ``analog`` a ±10 V input over ± peak torque, ``2 T_peak / 2^analog_bits``, plus input noise of
    ``analog_effective_bits``. A motor's own nonzero ``torque_resolution_n_m`` overrides the interface's step.
    """

    SECTION: ClassVar[str] = "drive"
    torque_interface: str = _param(
        "ideal", "-", "Torque command interface: 'ideal' (no quantisation), 'per_mille' (fieldbus, CiA 402 target "
        "torque 0x6071 in 0.1 % of rated torque 0x6076), 'analog' (±10 V input with a converter)",
        choices=TORQUE_INTERFACES, provenance="src: CiA 402 object dictionary (0x6071, 0x6076); docs/physics.md §13")
    analog_bits: int = _param(16, "1", "Resolution of the analog input's converter over ± peak torque", low=8,
                              high=24, provenance="src: Kollmorgen AKD analog command input, 16 bit")
    analog_effective_bits: float = _param(
        14.0, "1", "Effective bits of the analog input: input noise σ = 2 T_peak / 2^ENOB / √12, drawn each servo "
        "period", low=4.0, high=24.0,
        provenance="src: Kollmorgen AKD, about 14 bit signal-to-noise at 3 kHz (docs/physics.md §13)")
    servo_period_s: float = _param(
        0.0, "s", "Servo period: the base controllers' and the drive's command period, at which the plant steps "
        "inside one control period (0: the control period)", low=0.0, high=0.01,
        provenance="docs/physics.md §13 (precision stages close position loops at several kHz)")

    def _check_consistency(self, prefix: str) -> None:
        if self.analog_effective_bits > self.analog_bits:
            raise ConfigError(f"{prefix}.analog_effective_bits = {self.analog_effective_bits!r}: must be <= "
                              f"{prefix}.analog_bits = {self.analog_bits} (noise cannot be finer than the converter)")
        if 0.0 < self.servo_period_s < 1e-5:
            raise ConfigError(f"{prefix}.servo_period_s = {self.servo_period_s!r}: must be 0 (the control period) "
                              "or >= 1e-05 s (100 kHz is beyond any servo loop)")


@dataclass(frozen=True, kw_only=True)
class IntegratorParams(_Section):
    """Fixed-step integrator settings."""

    SECTION: ClassVar[str] = "integrator"
    control_period_s: float = _param(1e-3, "s", "Control period (zero-order hold of the torque commands)",
                                     low=1e-5, high=0.01)
    substeps: int = _param(8, "1", "Physics sub-steps per plant step: the servo period, or the control period "
                           "without one (8 per 1 ms: 0.1 nm RMS vs Radau, see docs)",
                           low=1, high=1000)
    computation_delay_periods: int = _param(
        0, "1", "Plant steps (servo periods, or control periods without one) between a measurement and the "
        "torque computed from it (0: the command acts in the period it was computed for)", low=0, high=10)


_SECTIONS: dict[str, type[_Section]] = {
    "transmission": TransmissionParams,
    "drivetrain": DrivetrainParams,
    "screw_motor": MotorParams,
    "nut_motor": MotorParams,
    "screw_bearings": LuGreParams,
    "guide": LuGreParams,
    "nut_rolling": LuGreParams,
    "screw_motor_bearings": LuGreParams,
    "nut_motor_bearings": LuGreParams,
    "thread_film": ThreadFilmParams,
    "nut_bearings": HydrostaticBearingParams,
    "oil": OilParams,
    "supply": SupplyParams,
    "sensors": SensorParams,
    "disturbances": DisturbanceParams,
    "drive": DriveParams,
    "integrator": IntegratorParams,
}

#: Rotational or translational units per LuGre component.
LUGRE_UNITS: dict[str, tuple[str, str]] = {
    "screw_bearings": ("N·m", "rad"),
    "guide": ("N", "m"),
    "nut_rolling": ("N·m", "rad"),
    "screw_motor_bearings": ("N·m", "rad"),
    "nut_motor_bearings": ("N·m", "rad"),
}


@dataclass(frozen=True, kw_only=True)
class PlantParams:
    """All parameters of the DDHLS plant, one section per component.

    Build variants with :meth:`replace` (dotted keys) or :func:`dataclasses.replace`;
    load from TOML with :func:`ddhls_gym.physics.load_plant_params`.
    """

    transmission: TransmissionParams = field(default_factory=TransmissionParams)
    drivetrain: DrivetrainParams = field(default_factory=DrivetrainParams)
    screw_motor: MotorParams = field(default_factory=MotorParams)
    nut_motor: MotorParams = field(default_factory=MotorParams)
    screw_bearings: LuGreParams = field(default_factory=_screw_bearings)
    guide: LuGreParams = field(default_factory=_guide)
    nut_rolling: LuGreParams = field(default_factory=_nut_rolling)
    screw_motor_bearings: LuGreParams = field(default_factory=_motor_bearings)
    nut_motor_bearings: LuGreParams = field(default_factory=_motor_bearings)
    thread_film: ThreadFilmParams = field(default_factory=ThreadFilmParams)
    nut_bearings: HydrostaticBearingParams = field(default_factory=HydrostaticBearingParams)
    oil: OilParams = field(default_factory=OilParams)
    supply: SupplyParams = field(default_factory=SupplyParams)
    sensors: SensorParams = field(default_factory=SensorParams)
    disturbances: DisturbanceParams = field(default_factory=DisturbanceParams)
    drive: DriveParams = field(default_factory=DriveParams)
    integrator: IntegratorParams = field(default_factory=IntegratorParams)

    def __post_init__(self) -> None:
        for name, cls in _SECTIONS.items():
            section = getattr(self, name)
            if not isinstance(section, cls):
                raise ConfigError(f"{name}: expected {cls.__name__}, got {type(section).__name__}")
            # (its ranges were checked when it was built, by its own __post_init__ or from_mapping: they do
            # not depend on where the section sits; the rules across sections follow)
        for motor in ("screw_motor", "nut_motor"):
            if getattr(self, motor).bearing_friction and self.drivetrain.model != "compliant":
                raise ConfigError(f"{motor}.bearing_friction = true: the motors' bearing friction runs with "
                                  "drivetrain.model = 'compliant' (in the rigid model it is lumped into the "
                                  "screw_bearings and nut_rolling components)")
        for name in ("screw_motor_bearings", "nut_motor_bearings"):
            if getattr(self, name).dwell_static_ratio != 1.0:
                raise ConfigError(f"{name}.dwell_static_ratio = {getattr(self, name).dwell_static_ratio}: rising "
                                  "static friction is modelled on the screw bearings, guide and nut rolling support "
                                  "only (must be 1)")
        self._check_servo_period()
        self._check_thermal_step()

    def _check_servo_period(self) -> None:
        """The servo period must divide the control period into a whole number of plant steps."""
        servo, control = self.drive.servo_period_s, self.integrator.control_period_s
        if servo == 0.0:
            return
        ratio = control / servo
        if servo > control or abs(ratio - round(ratio)) > 1e-9 * ratio:
            raise ConfigError(f"drive.servo_period_s = {servo!r}: must divide integrator.control_period_s = "
                              f"{control!r} into a whole number of servo periods (ratio {ratio:.6g})")

    def _check_thermal_step(self) -> None:
        """Demand thermal time constants of at least 100 plant steps (explicit thermal step)."""
        dt = self.plant_period_s
        rho_cp = self.oil.density_kg_m3 * self.oil.specific_heat_j_kg_k
        nodes = {
            "thread_film.heat_capacity_j_k": (self.thread_film.heat_capacity_j_k,
                                              rho_cp * self.thread_film.flow_m3_s + self.thread_film.conductance_w_k),
            "nut_bearings.heat_capacity_j_k": (self.nut_bearings.heat_capacity_j_k,
                                               rho_cp * self.nut_bearings.flow_m3_s
                                               + self.nut_bearings.conductance_w_k),
            "supply.reservoir_heat_capacity_j_k": (
                self.supply.reservoir_heat_capacity_j_k,
                rho_cp * (self.thread_film.flow_m3_s + self.nut_bearings.flow_m3_s)
                + self.supply.reservoir_conductance_w_k),
        }
        for comp in LUGRE_UNITS:
            lug: LuGreParams = getattr(self, comp)
            nodes[f"{comp}.heat_capacity_j_k"] = (lug.heat_capacity_j_k, lug.conductance_w_k)
        if self.supply.chiller and self.supply.chiller_time_constant_s < 100.0 * dt:
            raise ConfigError(f"supply.chiller_time_constant_s = {self.supply.chiller_time_constant_s}: below 100 "
                              f"plant steps ({100 * dt:.3g} s)")
        for key, (cap, cond) in nodes.items():
            if cap / cond < 100.0 * dt:
                raise ConfigError(f"{key} = {cap}: thermal time constant {cap / cond:.3g} s is below 100 plant "
                                  f"steps ({100 * dt:.3g} s); the thermal model needs a slower node")

    # ------------------------------------------------------------------ construction
    @classmethod
    def from_mapping(cls, data: Mapping[str, Any], *, base: PlantParams | None = None) -> PlantParams:
        """Build parameters from a nested mapping; keys absent from ``data`` keep ``base`` (default) values."""
        if not isinstance(data, Mapping):
            raise ConfigError(f"plant parameters: expected a table, got {type(data).__name__}")
        base = base or cls()
        kwargs: dict[str, Any] = {}
        for name, value in data.items():
            if name not in _SECTIONS:
                hint = difflib.get_close_matches(str(name), list(_SECTIONS), n=1)
                extra = f" (did you mean '{hint[0]}'?)" if hint else ""
                raise ConfigError(f"unknown section '{name}'{extra}")
            merged = {**getattr(base, name).to_mapping(), **_as_mapping(name, value)}
            kwargs[name] = _SECTIONS[name].from_mapping(merged, prefix=name)
        return dataclasses.replace(base, **kwargs)

    def replace(self, **dotted: Any) -> PlantParams:
        """Copy with dotted-key overrides, e.g. ``p.replace(**{"guide.coulomb": 9.0})``."""
        nested: dict[str, dict[str, Any]] = {}
        for key, value in dotted.items():
            section, _, name = key.partition(".")
            if not name:
                raise ConfigError(f"'{key}': use a dotted key 'section.name'")
            nested.setdefault(section, {})[name] = value
        return self.from_mapping(nested, base=self)

    def to_mapping(self) -> dict[str, dict[str, Any]]:
        """Nested plain mapping of every parameter (TOML-ready)."""
        return {name: getattr(self, name).to_mapping() for name in _SECTIONS}

    def get(self, dotted: str) -> Any:
        """Value of one dotted key."""
        section, _, name = dotted.partition(".")
        if name in RENAMED_KEYS:
            raise ConfigError(f"unknown key '{dotted}': renamed to '{section}.{RENAMED_KEYS[name]}'")
        try:
            return getattr(getattr(self, section), name)
        except AttributeError:
            raise ConfigError(f"unknown key '{dotted}'") from None

    # ------------------------------------------------------------------ derived values
    @cached_property
    def plant_period_s(self) -> float:
        """The plant's step [s]: the servo period, or the control period without one."""
        return self.drive.servo_period_s or self.integrator.control_period_s

    @cached_property
    def servo_steps(self) -> int:
        """Servo periods per control period (1 without a servo period)."""
        return max(1, round(self.integrator.control_period_s / self.plant_period_s))

    def torque_resolution_n_m(self, motor: str) -> float:
        """The torque command's quantum [N·m] of ``motor`` (``"screw_motor"`` or ``"nut_motor"``).

        The motor's own nonzero ``torque_resolution_n_m``, else the step of ``drive.torque_interface``.
        """
        m: MotorParams = getattr(self, motor)
        if m.torque_resolution_n_m > 0.0:
            return m.torque_resolution_n_m
        interface = self.drive.torque_interface
        if interface == "per_mille":
            return m.rated_torque_n_m / 1000.0
        if interface == "analog":
            return 2.0 * m.peak_torque_n_m / 2.0**self.drive.analog_bits
        return 0.0

    def analog_noise_n_m(self, motor: str) -> float:
        """Standard deviation [N·m] of the analog input's noise for ``motor`` (0 unless the interface is analog)."""
        if self.drive.torque_interface != "analog":
            return 0.0
        return 2.0 * getattr(self, motor).peak_torque_n_m / 2.0**self.drive.analog_effective_bits / math.sqrt(12.0)

    @cached_property
    def lead_ratio(self) -> float:
        """P = P_h / (2π) [m/rad] (computed once: every reset reads it)."""
        return self.transmission.lead_m / (2.0 * math.pi)

    def viscous_coefficients(self, temperature_c: float | None = None) -> dict[str, float]:
        """Hydrostatic viscous coefficients c = G μ(T) [N·m·s/rad] at one oil temperature."""
        from ddhls_gym.physics.viscosity import viscosity

        temp = self.oil.reference_temperature_c if temperature_c is None else temperature_c
        mu = viscosity(self.oil, temp)
        return {
            "thread_film": self.thread_film.torque_coefficient_geometry() * mu,
            "nut_bearings": self.nut_bearings.torque_coefficient_geometry() * mu,
        }


def _as_mapping(name: str, value: Any) -> Mapping[str, Any]:
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return value.to_mapping()  # type: ignore[union-attr]
    if not isinstance(value, Mapping):
        raise ConfigError(f"{name}: expected a table of keys, got {type(value).__name__}")
    return value


def section_classes() -> dict[str, type]:
    """Section name -> parameter class, in documentation order."""
    return dict(_SECTIONS)
