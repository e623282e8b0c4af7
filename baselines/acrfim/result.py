"""The identification result: estimates with uncertainties, the parameter file AACA reads, the JSON report.

Parameter names are the plant's dotted TOML keys, except the two hydrostatic coefficients, which the
plant derives from geometry and viscosity: ``thread_film.c_ref`` and ``nut_bearings.c_ref`` are
``c = G μ`` at the oil's reference temperature (``PlantParams.viscous_coefficients()``).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ddhls_gym.atomic import write_json
from ddhls_gym.baselines.acrfim.fitting import ROLLING, PreslidingFit, StaticFit
from ddhls_gym.errors import ConfigError
from ddhls_gym.physics.params import PlantParams
from ddhls_gym.physics.viscosity import viscosity

__all__ = ["IdentificationResult", "ParameterEstimate", "true_values"]

_UNITS = {
    "screw_bearings": ("N·m", "rad"),
    "nut_rolling": ("N·m", "rad"),
    "guide": ("N", "m"),
}


def _category(key: str) -> str:
    if key in ("coulomb", "static", "stribeck_velocity"):
        return "static"
    if key in ("sigma2", "c_ref"):
        return "viscous"
    if key in ("sigma0", "sigma1"):
        return "dynamic"
    if key.endswith("inertia_kg_m2"):
        return "inertia"
    return "factor"


def _unit(comp: str, key: str) -> str:
    if comp in _UNITS:
        f, x = _UNITS[comp]
        return {"coulomb": f, "static": f, "stribeck_velocity": f"{x}/s", "sigma2": f"{f}·s/{x}",
                "sigma0": f"{f}/{x}", "sigma1": f"{f}·s/{x}", "temperature_coefficient": "1/K",
                "viscous_temperature_coefficient": "1/K", "preload_n": "N"}[key]
    if key == "c_ref":
        return "N·m·s/rad"
    if key.endswith("inertia_kg_m2"):
        return "kg·m²"
    return "1/K"


@dataclass(frozen=True)
class ParameterEstimate:
    """One identified parameter: estimate, standard deviation (Jacobian covariance), unit and category."""

    name: str
    estimate: float
    std: float
    unit: str
    category: str


def true_values(params: PlantParams) -> dict[str, float]:
    """The plant's values of every identified quantity (for the report only; never used by the fit)."""
    out: dict[str, float] = {}
    for comp, keys in ROLLING.items():
        lug = getattr(params, comp)
        for key in (*keys, "sigma0", "sigma1"):
            out[f"{comp}.{key}"] = float(getattr(lug, key))
    c = params.viscous_coefficients()
    out["thread_film.c_ref"] = c["thread_film"]
    out["nut_bearings.c_ref"] = c["nut_bearings"]
    oil = params.oil
    if oil.viscosity_law == "exponential":
        out["oil.viscosity_temperature_coefficient"] = oil.viscosity_temperature_coefficient
    else:  # local slope −d ln μ / dT at the reference temperature
        t, h = oil.reference_temperature_c, 0.5
        ratio = viscosity(oil, t + h) / viscosity(oil, t - h)
        out["oil.viscosity_temperature_coefficient"] = -math.log(ratio) / (2 * h)
    out["transmission.screw_inertia_kg_m2"] = params.transmission.screw_inertia_kg_m2
    out["transmission.nut_inertia_kg_m2"] = params.transmission.nut_inertia_kg_m2
    return out


@dataclass
class IdentificationResult:
    """What ACRFIM identified, and (for the report) the values of the plant it ran on.

    Attributes
    ----------
    estimates : dict
        Dotted name -> :class:`ParameterEstimate`.
    truth : dict or None
        Dotted name -> the simulated plant's value; only used by :meth:`to_json_dict` and the docs table.
    static_fit : StaticFit or None
        The steady-state fit with its data (for :meth:`plot`).
    presliding : dict
        Component -> :class:`~ddhls_gym.baselines.acrfim.fitting.PreslidingFit`.
    info : dict
        Run statistics (runtime, simulated time, reduced χ²).
    """

    estimates: dict[str, ParameterEstimate]
    truth: dict[str, float] | None = None
    static_fit: StaticFit | None = None
    presliding: dict[str, PreslidingFit] = field(default_factory=dict)
    info: dict[str, Any] = field(default_factory=dict)

    # ------------------------------------------------------------------ access
    def value(self, name: str) -> float:
        """Estimate of one parameter."""
        try:
            return self.estimates[name].estimate
        except KeyError:
            raise ConfigError(f"unknown identified parameter '{name}'; known: {sorted(self.estimates)}") from None

    def relative_errors(self) -> dict[str, float]:
        """(estimate − true)/true of every parameter with a known true value."""
        if self.truth is None:
            return {}
        return {n: (e.estimate - self.truth[n]) / self.truth[n] for n, e in self.estimates.items()
                if n in self.truth and self.truth[n] != 0}

    # ------------------------------------------------------------------ outputs
    def to_json_dict(self) -> dict[str, Any]:
        """``{"parameters": [{"name", "true", "estimate", "relative_error", "std", "unit", "category"}], ...}``."""
        rel = self.relative_errors()
        rows = []
        for name, e in self.estimates.items():
            true = None if self.truth is None else self.truth.get(name)
            rows.append({"name": name, "true": true, "estimate": e.estimate, "relative_error": rel.get(name),
                         "std": e.std, "unit": e.unit, "category": e.category})
        return {"parameters": rows, "info": dict(self.info)}

    def write_outputs(self, params: PlantParams, json_path: str | Path | None = None,
                      params_out: str | Path | None = None, plot_path: str | Path | None = None) -> None:
        """Write the requested outputs of the ``identify`` commands.

        The JSON report, the plant TOML AACA reads (identified values on ``params``) and the
        Stribeck plot; each only when its path is given.
        """
        from ddhls_gym.physics.config import dump_plant_params

        if json_path:
            self.write_json(json_path)
        if params_out:
            dump_plant_params(self.to_plant_params(params), params_out)
        if plot_path:
            self.plot(plot_path)

    def write_json(self, path: str | Path) -> None:
        """Write :meth:`to_json_dict` to ``path``."""
        write_json(path, self.to_json_dict())

    @classmethod
    def from_json_dict(cls, data: Mapping[str, Any]) -> IdentificationResult:
        """Rebuild a result (estimates, truth, info) from :meth:`to_json_dict` output."""
        try:
            rows = data["parameters"]
            est = {r["name"]: ParameterEstimate(r["name"], float(r["estimate"]), float(r["std"]), r.get("unit", ""),
                                                r.get("category", _category(r["name"].rpartition(".")[2])))
                   for r in rows}
            truth = {r["name"]: float(r["true"]) for r in rows if r.get("true") is not None}
        except (KeyError, TypeError, ValueError) as exc:
            raise ConfigError(f"identification JSON: malformed ({exc})") from exc
        return cls(est, truth or None, info=dict(data.get("info", {})))

    def to_plant_params(self, base: PlantParams | None = None) -> PlantParams:
        """``base`` (default: ``PlantParams()``) with every identified value replacing the nominal one.

        The hydrostatic coefficients are written as film clearances (thread film: ``clearance_m``; nut
        bearings: journal and thrust clearance scaled together) so that ``viscous_coefficients()`` at
        the oil's reference temperature returns the identified ``c_ref``; the oil law becomes the
        exponential law with the identified λ, keeping the base ``reference_viscosity_pa_s``.
        """
        base = base or PlantParams()
        if not isinstance(base, PlantParams):
            raise ConfigError(f"base: expected PlantParams, got {type(base).__name__}")
        over: dict[str, Any] = {}
        for comp, keys in ROLLING.items():
            for key in (*keys, "sigma0", "sigma1"):
                name = f"{comp}.{key}"
                if name in self.estimates:
                    over[name] = self.estimates[name].estimate
        for comp in ROLLING:  # keep Fs >= Fc when only one of them was identified
            fc = over.get(f"{comp}.coulomb", getattr(base, comp).coulomb)
            fs = over.get(f"{comp}.static", getattr(base, comp).static)
            if fs < fc:
                over[f"{comp}.static"] = fc
        mu_ref = base.oil.reference_viscosity_pa_s
        if "thread_film.c_ref" in self.estimates:
            tf = base.thread_film
            g_needed = self.value("thread_film.c_ref") / mu_ref
            over["thread_film.clearance_m"] = tf.mean_radius_m**2 * tf.land_area_m2 / g_needed
        if "nut_bearings.c_ref" in self.estimates:
            hb = base.nut_bearings
            k = hb.torque_coefficient_geometry() * mu_ref / self.value("nut_bearings.c_ref")
            over["nut_bearings.journal_clearance_m"] = hb.journal_clearance_m * k
            over["nut_bearings.thrust_clearance_m"] = hb.thrust_clearance_m * k
        if "oil.viscosity_temperature_coefficient" in self.estimates:
            over["oil.viscosity_law"] = "exponential"
            over["oil.viscosity_temperature_coefficient"] = self.value("oil.viscosity_temperature_coefficient")
        for key in ("screw_inertia_kg_m2", "nut_inertia_kg_m2"):
            if f"transmission.{key}" in self.estimates:
                over[f"transmission.{key}"] = self.value(f"transmission.{key}")
        return base.replace(**over)

    def plot(self, path: str | Path) -> None:
        """Measured versus fitted Stribeck curves (and hydrostatic coefficients) to a PNG."""
        from ddhls_gym.baselines.acrfim.plots import plot_stribeck

        if self.static_fit is None:
            raise ConfigError("plot: this result carries no measurement data (loaded from JSON?)")
        plot_stribeck(self, path)

    def markdown_table(self) -> str:
        """Identified versus true values as a Markdown table."""
        rel = self.relative_errors()
        lines = ["| parameter | unit | true | estimate | rel. error | std |", "|---|---|---|---|---|---|"]
        for name, e in self.estimates.items():
            true = None if self.truth is None else self.truth.get(name)
            t = "—" if true is None else f"{true:.5g}"
            r = "—" if name not in rel else f"{100 * rel[name]:+.2f} %"
            lines.append(f"| `{name}` | {e.unit} | {t} | {e.estimate:.5g} | {r} | {e.std:.2g} |")
        return "\n".join(lines)


def build_estimates(static: StaticFit, pre: Mapping[str, PreslidingFit]) -> dict[str, ParameterEstimate]:
    """Collect the steady-state and pre-sliding estimates under their dotted names."""
    est: dict[str, ParameterEstimate] = {}
    for comp, keys in ROLLING.items():
        for key in keys:
            n = f"{comp}.{key}"
            est[n] = ParameterEstimate(n, static.value(n), static.std(n), _unit(comp, key), _category(key))
        if comp in pre:
            f = pre[comp]
            est[f"{comp}.sigma0"] = ParameterEstimate(f"{comp}.sigma0", f.sigma0, f.sigma0_std,
                                                      _unit(comp, "sigma0"), "dynamic")
            est[f"{comp}.sigma1"] = ParameterEstimate(f"{comp}.sigma1", f.sigma1, f.sigma1_std,
                                                      _unit(comp, "sigma1"), "dynamic")
    for n in ("thread_film.c_ref", "nut_bearings.c_ref", "oil.viscosity_temperature_coefficient"):
        key = n.rpartition(".")[2]
        est[n] = ParameterEstimate(n, static.value(n), static.std(n), _unit(n.partition(".")[0], key),
                                   "viscous" if key == "c_ref" else "factor")
    for comp, key in (("screw_bearings", "screw_inertia_kg_m2"), ("nut_rolling", "nut_inertia_kg_m2")):
        if comp in pre and pre[comp].inertia is not None:
            n = f"transmission.{key}"
            est[n] = ParameterEstimate(n, float(pre[comp].inertia), float(pre[comp].inertia_std or 0.0), "kg·m²",
                                       "inertia")
    return est

