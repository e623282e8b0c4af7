"""Error budget of a controller on a suite: its RMS error with each plant mechanism removed (``ddhls-gym budget``).

For a controller and a suite on the environment's plant (the version's preset with the user's plant
read onto it, as ``evaluate --plant`` reads it), the budget runs

- the plant as it is: ``full_rms_nm``, the mean over cases and seeds of the per-case RMS error after
  the settling window, exactly ``evaluate``'s ``summary.rms_error_nm``;
- the plant with one mechanism removed, for every mechanism of :data:`MECHANISMS` that the plant has:
  one row each, with its ``variance_share = 1 − (rms_nm / full_rms_nm)²``;
- the plant with every disturbance of the bound removed together (``in_bound``): ``bound_rms_nm``, what
  the loop itself leaves, without any disturbance it could be given a means to reject;
- the same with every sensor's noise and quantisation removed as well (``sensor``):
  ``deterministic_rms_nm``, and ``sensor_floor_nm = √max(0, bound² − deterministic²)``, the part of the
  bound that the sensors cause.

A mechanism is removed by dotted plant overrides applied on top of the plant (:meth:`Mechanism.overrides`);
a mechanism whose removal would change no key is absent from the plant (``present = false``) and costs no
run. Every variant's controller is designed for the variant's plant and every case runs as ``evaluate``
runs it, so a row's RMS is ``evaluate``'s summary with the row's overrides as the plant, bit for bit. A
case's own plant condition (those of the ``robust`` and ``thermal`` suites) is read onto the plant after
the removal, as ``evaluate`` reads it: a mechanism that a case sets itself stays in that case, even one
the plant does not have (the row names such cases in ``kept_by_cases``).

The runs are batched: every row of every variant of a baseline runs in one vector environment (per
group of variants that can share a batch: the same control and servo period, sub-steps, computation
delay and drive-train model), each sub-environment on its own plant with a controller of its own. A
controller that names its own environment (a residual policy, whose base controller is built from the
environment's plant) runs each variant in a batch of its own. A new mechanism is one line in
:data:`MECHANISMS`.
"""

from __future__ import annotations

import dataclasses
import difflib
import math
import os
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ddhls_gym.atomic import save_figure
from ddhls_gym.errors import ConfigError
from ddhls_gym.physics.params import PlantParams
from ddhls_gym.studies.evaluate import (
    NEWEST_VERSION,
    case_duration_s,
    design_plant,
    env_id_of,
    match_episode,
    run_rows_batched,
)

__all__ = ["MAX_BATCH_PERIODS", "MECHANISMS", "Mechanism", "error_budget", "find_mechanism", "has_key",
           "mechanism_names", "mechanism_table_markdown", "plot_budget", "variance_share"]

MOTORS = ("screw_motor", "nut_motor")
ROLLING = ("screw_bearings", "guide", "nut_rolling")
#: The finest grating and thermometer resolution a deterministic run uses (or the key's lower bound, if higher).
FINEST_RESOLUTION = 1e-12
#: Most control periods that one batch of runs holds at once (each keeps 32 bytes per period: 256 MB).
MAX_BATCH_PERIODS = 8_000_000


# ---------------------------------------------------------------------------------------------- plant keys
def has_key(params: PlantParams, dotted: str) -> bool:
    """Whether ``params`` has the dotted key ``section.name`` (a plant without a newer key has not)."""
    section, _, name = dotted.partition(".")
    part = getattr(params, section, None)
    if part is None or not dataclasses.is_dataclass(part):
        return False
    return name in {f.name for f in dataclasses.fields(part)}


def _metadata(params: PlantParams, dotted: str) -> Mapping[str, Any]:
    """The field metadata (unit, range, ...) of an existing dotted key."""
    section, _, name = dotted.partition(".")
    return next(f.metadata for f in dataclasses.fields(getattr(params, section)) if f.name == name)


def _keys(params: PlantParams, candidate: Mapping[str, Any]) -> dict[str, Any]:
    """The overrides of ``candidate`` that the plant has and that change its value."""
    return {k: v for k, v in candidate.items() if has_key(params, k) and params.get(k) != v}


def _motors(key: str, value: Any) -> Callable[[PlantParams], dict[str, Any]]:
    """Removal: ``key = value`` on both motors."""
    return lambda p: {f"{m}.{key}": value for m in MOTORS}


def _rolling(key: str, value: Any) -> Callable[[PlantParams], dict[str, Any]]:
    """Removal: ``key = value`` on the screw bearings, the guide and the nut-side rolling support."""
    return lambda p: {f"{c}.{key}": value for c in ROLLING}


def _set(key: str, value: Any) -> Callable[[PlantParams], dict[str, Any]]:
    """Removal: one key to one value."""
    return lambda p: {key: value}


def _finest(key: str) -> Callable[[PlantParams], dict[str, Any]]:
    """Removal of a quantiser: its resolution at :data:`FINEST_RESOLUTION`, or the key's lower bound if higher."""
    def removal(p: PlantParams) -> dict[str, Any]:
        if not has_key(p, key):
            return {}
        meta = _metadata(p, key)
        low = meta.get("low")
        if low is None or low < FINEST_RESOLUTION:
            return {key: FINEST_RESOLUTION}
        return {key: float(low) * (1.0 + 1e-9) if meta.get("low_open") else float(low)}
    return removal


def _largest(key: str) -> Callable[[PlantParams], dict[str, Any]]:
    """Removal of a quantiser given in counts: the largest count the key allows."""
    def removal(p: PlantParams) -> dict[str, Any]:
        if not has_key(p, key):
            return {}
        high = _metadata(p, key).get("high")
        return {} if high is None else {key: type(p.get(key))(high)}
    return removal


def _torque_resolution(p: PlantParams) -> dict[str, Any]:
    """Both motors' own command quantum 0, and the drive's interface ideal where the plant has one."""
    return {**_motors("torque_resolution_n_m", 0.0)(p), "drive.torque_interface": "ideal"}


def _analog_noise(p: PlantParams) -> dict[str, Any]:
    """The analog command input's noise: its effective bits equal to its converter's bits (present if analog)."""
    if not has_key(p, "drive.torque_interface") or p.get("drive.torque_interface") != "analog":
        return {}
    return {"drive.analog_effective_bits": float(p.get("drive.analog_bits"))}


#: The drive-train keys that set the axial stiffness (not the screw's free length, which also sets its growth).
STIFFNESS_KEYS = ("drivetrain.support_bearing_stiffness_n_per_m", "drivetrain.nut_film_stiffness_n_per_m",
                  "drivetrain.youngs_modulus_pa", "drivetrain.screw_root_diameter_m")


def _stiff_chain(p: PlantParams) -> dict[str, Any]:
    """The axial chain at its stiffest admissible values (present with the compliant drive train only)."""
    if p.drivetrain.model != "compliant":
        return {}
    return {k: float(_metadata(p, k)["high"]) for k in STIFFNESS_KEYS if has_key(p, k)}


# ---------------------------------------------------------------------------------------------- the registry
@dataclass(frozen=True)
class Mechanism:
    """One plant mechanism of the budget and how to remove it.

    Attributes
    ----------
    name : str
        The row's name (``--mechanisms`` takes it; case, ``-`` and ``_`` are ignored there).
    doc : str
        What is removed, and how (one line of the documentation's table).
    removal : callable
        ``removal(params) -> {dotted key: value}``: the overrides that remove the mechanism from the
        plant ``params``. Keys the plant does not have are dropped, and so are values it already has
        (:meth:`overrides`), so a mechanism of a newer plant is absent from an older one.
    in_bound : bool
        A disturbance: removed, with every other one, for ``bound_rms_nm``.
    sensor : bool
        A sensor's noise or quantisation: removed, with the bound's, for ``deterministic_rms_nm``.
    """

    name: str
    doc: str
    removal: Callable[[PlantParams], Mapping[str, Any]]
    in_bound: bool = False
    sensor: bool = False

    def overrides(self, params: PlantParams) -> dict[str, Any]:
        """The dotted overrides that remove this mechanism from ``params`` (empty: the plant has none)."""
        return _keys(params, self.removal(params))

    @property
    def group(self) -> str:
        """``bound``, ``deterministic`` (sensors) or ``row only``: the figures this mechanism's removal enters."""
        return "bound" if self.in_bound else "deterministic" if self.sensor else "row only"


M = Mechanism
#: Every mechanism of the budget, in the order of its rows.
MECHANISMS: tuple[Mechanism, ...] = (
    M("cogging", "`cogging_amplitude_n_m = 0` on both motors: the cogging torque at the slot harmonic",
      _motors("cogging_amplitude_n_m", 0.0), in_bound=True),
    M("ripple", "`ripple_fraction = 0` on both motors: the torque ripple proportional to the applied torque",
      _motors("ripple_fraction", 0.0), in_bound=True),
    M("torque resolution", "`torque_resolution_n_m = 0` on both motors and `drive.torque_interface = \"ideal\"`: "
      "the quantum of the realised torque command (and an analog interface's input noise with it)",
      _torque_resolution, in_bound=True),
    M("dead band", "`dead_band_n_m = 0` on both motors: the current loop's smooth dead zone at zero current",
      _motors("dead_band_n_m", 0.0), in_bound=True),
    M("current offset", "`current_offset_fraction = 0` on both motors: the current sensors' offset "
      "(ripple at 1× the electrical frequency)", _motors("current_offset_fraction", 0.0), in_bound=True),
    M("current gain mismatch", "`current_gain_mismatch = 0` on both motors: the current sensors' gain mismatch "
      "(ripple at 2× the electrical frequency)", _motors("current_gain_mismatch", 0.0), in_bound=True),
    M("current noise", "`current_noise_n_m = 0` on both motors: the current loop's noise reaching the torque",
      _motors("current_noise_n_m", 0.0), in_bound=True),
    M("analog input noise", "`drive.analog_effective_bits = drive.analog_bits`: the analog command input's "
      "noise (present with `drive.torque_interface = \"analog\"`)", _analog_noise, in_bound=True),
    M("dwell stiction", "`dwell_static_ratio = 1` on the screw bearings, guide and nut rolling support: static "
      "friction rising with the contacts' rest", _rolling("dwell_static_ratio", 1.0), in_bound=True),
    M("motor-bearing friction", "`bearing_friction = false` on both motors: the motors' own bearings and seals",
      _motors("bearing_friction", False), in_bound=True),
    M("thermal growth", "`drivetrain.thermal_growth = false`: the screw's thermal growth between bearing and nut",
      _set("drivetrain.thermal_growth", False), in_bound=True),
    M("floor vibration", "`disturbances.vibration_acceleration_m_s2 = 0`: the floor's vibration along the axis",
      _set("disturbances.vibration_acceleration_m_s2", 0.0), in_bound=True),
    M("ambient drift", "`disturbances.ambient_drift_k_s = 0`: the room temperature's drift",
      _set("disturbances.ambient_drift_k_s", 0.0), in_bound=True),
    M("computation delay", "`integrator.computation_delay_periods = 0`: the controller's output acts in the "
      "period it is computed for", _set("integrator.computation_delay_periods", 0)),
    M("axial compliance", "the drive train's stiffness keys (`support_bearing_stiffness_n_per_m`, "
      "`nut_film_stiffness_n_per_m`, `youngs_modulus_pa`, `screw_root_diameter_m`) at their maximum: a nearly "
      "rigid axial chain (present with `drivetrain.model = \"compliant\"`)", _stiff_chain),
    M("grating noise", "`sensors.grating_noise_m = 0`: the linear grating's noise",
      _set("sensors.grating_noise_m", 0.0), sensor=True),
    M("grating quantisation", "`sensors.grating_resolution_m = 1e-12` (or its lower bound): the grating's "
      "resolution", _finest("sensors.grating_resolution_m"), sensor=True),
    M("encoder noise", "`sensors.encoder_noise_rad = 0`: the motor encoders' noise",
      _set("sensors.encoder_noise_rad", 0.0), sensor=True),
    M("encoder quantisation", "`sensors.encoder_counts_per_rev` at its maximum: the motor encoders' resolution",
      _largest("sensors.encoder_counts_per_rev"), sensor=True),
    M("temperature noise", "`sensors.temperature_noise_k = 0`: the oil thermometers' noise",
      _set("sensors.temperature_noise_k", 0.0), sensor=True),
    M("temperature quantisation", "`sensors.temperature_resolution_k = 1e-12` (or its lower bound): the oil "
      "thermometers' resolution", _finest("sensors.temperature_resolution_k"), sensor=True),
    M("torque-readout noise", "`sensors.torque_noise_n_m = 0`: the motor torque (current) readout's noise",
      _set("sensors.torque_noise_n_m", 0.0), sensor=True),
)
del M


def mechanism_names() -> list[str]:
    """The names of :data:`MECHANISMS`, in order."""
    return [m.name for m in MECHANISMS]


def _normal(name: str) -> str:
    return " ".join(name.lower().replace("-", " ").replace("_", " ").split())


def find_mechanism(name: str) -> Mechanism:
    """The mechanism called ``name`` (case, ``-`` and ``_`` ignored).

    Raises
    ------
    ConfigError
        An unknown name: the message names it, suggests the closest and lists the known ones.
    """
    by_name = {_normal(m.name): m for m in MECHANISMS}
    if isinstance(name, str) and _normal(name) in by_name:
        return by_name[_normal(name)]
    hint = difflib.get_close_matches(_normal(str(name)), list(by_name), n=1)
    extra = f" (did you mean {by_name[hint[0]].name!r}?)" if hint else ""
    raise ConfigError(f"unknown mechanism {name!r}{extra}; known: {', '.join(mechanism_names())}")


def mechanism_table_markdown() -> str:
    """The Markdown table of :data:`MECHANISMS`, as ``docs/budget.md`` and ``budget --list-mechanisms`` show it."""
    lines = ["| mechanism | counted in | removed by |", "|---|---|---|"]
    lines += [f"| {m.name} | {m.group} | {m.doc} |" for m in MECHANISMS]
    return "\n".join(lines) + "\n"


def variance_share(rms_nm: float, full_rms_nm: float) -> float:
    """``1 − (rms_nm / full_rms_nm)²``: the share of the error's variance a removal takes away (0 if full is 0)."""
    return 0.0 if full_rms_nm == 0.0 else 1.0 - (rms_nm / full_rms_nm) ** 2


def _merge(parts: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    """The union of several removals' overrides (two removals may not set one key to different values)."""
    merged: dict[str, Any] = {}
    for part in parts:
        for key, value in part.items():
            if key in merged and merged[key] != value:
                raise ConfigError(f"{key}: two mechanisms remove it with different values ({merged[key]!r}, "
                                  f"{value!r})")
            merged[key] = value
    return merged


# ---------------------------------------------------------------------------------------------- the runs
@dataclass
class _Row:
    """One run: variant ``variant`` (its plant and a controller of its own) on one case and seed."""

    variant: int
    case: str
    seed: int
    params: PlantParams
    controller: Any
    periods: float


def _batch_key(p: PlantParams) -> tuple[Any, ...]:
    """What every plant of one vector environment must share (its step, sub-steps, delay and drive train)."""
    servo = p.get("drive.servo_period_s") if has_key(p, "drive.servo_period_s") else None
    return (p.integrator.control_period_s, p.integrator.substeps, p.integrator.computation_delay_periods,
            p.drivetrain.model, servo)


def _chunks(rows: Sequence[_Row]) -> list[list[_Row]]:
    """Rows in batches of at most :data:`MAX_BATCH_PERIODS` periods (as many rows as the longest holds)."""
    out: list[list[_Row]] = []
    for row in sorted(rows, key=lambda r: -r.periods):
        if out and (len(out[-1]) + 1) * out[-1][0].periods <= MAX_BATCH_PERIODS:
            out[-1].append(row)
        else:
            out.append([row])
    return out


def _run_rows(rows: Sequence[_Row], *, drive_mode: str, version: int, bar: Any) -> list[dict[str, Any]]:
    """Each row's episode metrics: all rows in one vector env, sub-env i on row i's plant, case and seed.

    Sub-env i starts as a single env made with ``plant=rows[i].params`` does after ``reset(seed)`` on the
    case, and steps as it would (:func:`ddhls_gym.studies.evaluate.run_rows_batched`, with a plant per row).
    """
    import gymnasium as gym

    import ddhls_gym  # noqa: F401

    n = len(rows)
    venv = gym.make_vec(env_id_of(version), num_envs=n, vectorization_mode="vector_entry_point",
                        drive_mode=drive_mode, plant=rows[0].params, info_level="minimal")
    try:
        inner = venv.unwrapped
        obs, _ = inner.reset_each([r.seed for r in rows], [{"task": r.case, "plant": r.params} for r in rows])
        core = inner.core
        for i, row in enumerate(rows):
            match_episode(row.controller, inner.episodes[i])
            row.controller.reset(row.seed)
        metrics: list[dict[str, Any] | None] = [None] * n
        actions = np.zeros((n, inner.single_action_space.shape[0]))
        while any(m is None for m in metrics):
            for i, row in enumerate(rows):
                actions[i] = 0.0 if metrics[i] is not None else row.controller.act(obs[i])
            obs, _, terminated, truncated, _ = venv.step(actions)
            for i in np.flatnonzero(terminated | truncated):
                if metrics[i] is None:
                    metrics[i] = core.episode_metrics(int(i))
                    bar.update(1)
    finally:
        venv.close()
    return [m for m in metrics if m is not None]


def _variant_plant(base: PlantParams, overrides: Mapping[str, Any], what: str) -> PlantParams:
    if not overrides:
        return base
    try:
        return base.replace(**overrides)
    except ConfigError as exc:
        raise ConfigError(f"{what}: removing it gives a plant the parameters refuse: {exc}") from None


def _kept_by_cases(keys: Sequence[str], cases: Sequence[str], version: int) -> list[str]:
    """The cases whose own plant condition sets one of ``keys`` (a mechanism's keys: it stays in those cases)."""
    from ddhls_gym.task.suites import get_case

    keys = set(keys)
    out = []
    for name in cases:
        condition = get_case(name, version).plant
        if any(f"{section}.{key}" in keys for section, values in condition.items() for key in values):
            out.append(name)
    return out


def _plant_label(plant: Any) -> str | None:
    if plant is None:
        return None
    if isinstance(plant, (str, os.PathLike)):
        return str(plant)
    return type(plant).__name__


def error_budget(make_factory: Callable[[PlantParams], Callable[[], Any]], suite: str, *, controller: str,
                 plant: Any = None, seeds: Sequence[int] = (0,), cases: Sequence[str] | None = None,
                 mechanisms: Sequence[str] | None = None, drive_mode: str = "dual", version: int = NEWEST_VERSION,
                 progress: bool = False) -> dict[str, Any]:
    """The error budget of one controller on one suite (module docstring); the ``budget --json`` record.

    Parameters
    ----------
    make_factory : callable
        ``make_factory(params)`` returns a zero-argument callable giving a fresh controller designed for
        the plant ``params`` (the command line passes
        ``lambda p: controller_factory(name, p, drive_mode=..., model=...)``, as ``evaluate`` builds its
        controller).
    suite : str
        The suite of environment version ``version`` whose cases run.
    controller : str
        The controller's name, recorded in the result.
    plant : TOML path, mapping, PlantParams or None
        Read onto the version's plant preset (:func:`~ddhls_gym.studies.evaluate.design_plant`).
    seeds : sequence of int
        Evaluation seeds; every figure is a mean over cases and seeds.
    cases : sequence of str, optional
        Only these cases (default: every case of ``suite``).
    mechanisms : sequence of str, optional
        Only these rows (names of :data:`MECHANISMS`); the bound and the deterministic run always remove
        every mechanism of their group.
    drive_mode : {"dual", "single"}
    version : int
        The environment version (its plant preset and suites).
    progress : bool
        Show a progress bar over the runs.

    Returns
    -------
    dict
        ``controller``, ``suite``, ``plant`` (the path, or None), ``seeds``, ``env_id``, ``drive_mode``,
        ``cases``, ``full_rms_nm``, ``bound_rms_nm``, ``deterministic_rms_nm``, ``sensor_floor_nm``,
        ``bound_overrides``, ``deterministic_overrides``, ``runs`` (episodes run) and ``rows``: per
        mechanism ``mechanism``, ``rms_nm``, ``variance_share``, ``present``, ``in_bound``, ``sensor``,
        ``overrides`` and ``kept_by_cases`` (the cases whose own plant condition sets one of the
        mechanism's keys).

    Raises
    ------
    ConfigError
        An unknown suite, case or mechanism, no seeds, a bad plant, or a removal the parameters refuse.
    """
    from tqdm import tqdm

    from ddhls_gym.task.suites import get_case, list_cases

    if isinstance(mechanisms, str):
        mechanisms = [mechanisms]
    selected = MECHANISMS if mechanisms is None else tuple(dict.fromkeys(find_mechanism(n) for n in mechanisms))
    suite_cases = [c.name for c in list_cases(suite, version)]
    if cases is None:
        cases = suite_cases
    else:
        cases = list(cases)
        for name in cases:
            get_case(name, version)  # an unknown case raises ConfigError naming it
        if not cases:
            raise ConfigError("cases: at least one case")
    seeds = [int(s) for s in seeds]
    if not seeds:
        raise ConfigError("seeds: at least one seed")
    base = design_plant(plant, version)

    removals = {m.name: m.overrides(base) for m in MECHANISMS}
    bound = _merge([removals[m.name] for m in MECHANISMS if m.in_bound])
    deterministic = _merge([bound, *(removals[m.name] for m in MECHANISMS if m.sensor)])
    wanted = [{}, bound, deterministic, *(removals[m.name] for m in selected if removals[m.name])]
    variants: dict[tuple[tuple[str, Any], ...], int] = {}
    for ov in wanted:
        variants.setdefault(tuple(sorted(ov.items())), len(variants))
    plants = [_variant_plant(base, dict(key), _describe(dict(key), removals)) for key in variants]

    factories = [make_factory(p) for p in plants]
    probe = factories[0]()
    own_env = getattr(probe, "env_id", None)
    env_id = own_env if own_env is not None else env_id_of(version)
    jobs = [(c, s) for c in cases for s in seeds]  # evaluate's order
    results: dict[tuple[int, str, int], dict[str, Any]] = {}
    with tqdm(total=len(plants) * len(jobs), desc="budget", disable=not progress) as bar:
        if own_env is not None:  # its environment builds the base controller from the env's plant: one batch each
            for v, (params, make) in enumerate(zip(plants, factories, strict=True)):
                for seed in seeds:
                    runs = run_rows_batched([make() for _ in cases], cases, seed, plant=params,
                                            drive_mode=drive_mode, version=version)
                    for run in runs:
                        results[(v, run.case, seed)] = run.metrics
                    bar.update(len(runs))
        else:
            groups: dict[tuple[Any, ...], list[_Row]] = {}
            for v, (params, make) in enumerate(zip(plants, factories, strict=True)):
                dt = params.integrator.control_period_s
                for case, seed in jobs:
                    row = _Row(v, case, seed, params, make(), case_duration_s(case, version) / dt)
                    groups.setdefault(_batch_key(params), []).append(row)
            for rows in groups.values():
                for chunk in _chunks(rows):
                    for row, metrics in zip(chunk, _run_rows(chunk, drive_mode=drive_mode, version=version,
                                                             bar=bar), strict=True):
                        results[(row.variant, row.case, row.seed)] = metrics

    def rms(overrides: Mapping[str, Any]) -> float:
        v = variants[tuple(sorted(overrides.items()))]
        return float(np.mean([results[(v, c, s)]["rms_error_nm"] for c, s in jobs]))  # evaluate's summary

    full = rms({})
    bound_rms, det_rms = rms(bound), rms(deterministic)
    rows = []
    for m in selected:
        ov = removals[m.name]
        value = rms(ov) if ov else full
        rows.append({"mechanism": m.name, "rms_nm": value, "variance_share": variance_share(value, full),
                     "present": bool(ov), "in_bound": m.in_bound, "sensor": m.sensor, "overrides": ov,
                     "kept_by_cases": _kept_by_cases([k for k in m.removal(base) if has_key(base, k)], cases,
                                                     version)})
    return {"controller": controller, "suite": suite, "plant": _plant_label(plant), "seeds": seeds,
            "env_id": env_id, "drive_mode": drive_mode, "cases": list(cases), "full_rms_nm": full,
            "bound_rms_nm": bound_rms, "deterministic_rms_nm": det_rms,
            "sensor_floor_nm": math.sqrt(max(0.0, bound_rms**2 - det_rms**2)),
            "bound_overrides": bound, "deterministic_overrides": deterministic,
            "runs": len(plants) * len(jobs), "rows": rows}


def _describe(overrides: Mapping[str, Any], removals: Mapping[str, Mapping[str, Any]]) -> str:
    """The mechanisms a variant's overrides remove (for an error message)."""
    names = [name for name, ov in removals.items() if ov and all(overrides.get(k) == v for k, v in ov.items())]
    return "mechanism " + ", ".join(repr(n) for n in names) if names else "the plant"


# ---------------------------------------------------------------------------------------------- the plot
def plot_budget(result: Mapping[str, Any], path: str) -> None:
    """A horizontal bar chart of the rows' variance shares, with the bound's and the sensor floor's as lines.

    The bound's line is at ``1 − (bound / full)²`` (every disturbance removed), the sensor floor's at
    ``(sensor_floor / full)²`` (the share of the full error's variance the sensors leave in the bound).
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = list(result["rows"])
    full, bound, floor = result["full_rms_nm"], result["bound_rms_nm"], result["sensor_floor_nm"]
    labels = [r["mechanism"] + ("" if r["present"] else " (absent)") for r in rows]
    shares = [100.0 * r["variance_share"] for r in rows]
    colours = ["C0" if r["in_bound"] else "C2" if r.get("sensor") else "C7" for r in rows]
    fig, ax = plt.subplots(figsize=(8, 0.32 * len(rows) + 1.6))
    y = np.arange(len(rows))
    ax.barh(y, shares, color=colours)
    for yi, share, row in zip(y, shares, rows, strict=True):
        if row["present"]:
            ax.text(max(share, 0.0) + 1.0, yi, f"{row['rms_nm']:.2f} nm", va="center", fontsize=7)
    ax.set_yticks(y, labels, fontsize=8)
    ax.invert_yaxis()
    ax.axvline(0.0, color="k", lw=0.6)
    for colour, what in (("C0", "disturbance (in the bound)"), ("C2", "sensor (deterministic run)"),
                         ("C7", "loop structure (row only)")):
        ax.barh([0], [0], color=colour, label=what)
    ax.axvline(100.0 * variance_share(bound, full), color="C3", ls="--", lw=1.0,
               label=f"bound: {bound:.2f} nm (every disturbance removed)")
    ax.axvline(100.0 * (floor / full) ** 2 if full else 0.0, color="C1", ls=":", lw=1.2,
               label=f"sensor floor: {floor:.2f} nm")
    ax.set_xlim(min(0.0, *shares) - 5.0, 115.0)
    ax.set_xlabel("variance share 1 − (RMS removed / RMS full)² [%]")
    ax.set_title(f"{result['controller']} on {result['suite']}: full {full:.2f} nm, bound {bound:.2f} nm, "
                 f"deterministic {result['deterministic_rms_nm']:.2f} nm", fontsize=9)
    ax.legend(fontsize=7, loc="lower right")
    fig.tight_layout()
    save_figure(fig, path, dpi=110)
    plt.close(fig)
