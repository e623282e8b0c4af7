"""``ddhls-gym regime-map``: single against dual drive on the axes that decide it, each drive at its strongest.

The map starts from one nominal condition on the ``DDHLS-v3`` plant (:data:`NOMINAL`: a 1 µm/s constant feed,
compensated motors, the catalogue screw-support bearings at 2.5 kN preload, a 4 kHz servo loop, the analog torque
interface and a 60 rpm bias) and moves one axis at a time through :data:`AXES` (three levels each: a
one-factor-at-a-time design, 15 conditions and two interactions instead of the full grid's 2,187, so that the
map runs in well under a minute):

- ``reference``: a constant feed, a reversal (a 1 µm, 0.5 Hz sinusoid) and a micro-step staircase (20 nm steps);
- ``feed_m_s``: 100 nm/s, 1 µm/s and 10 µm/s;
- ``motor_class``: slotless, compensated and slotted motors (:data:`ddhls_gym.physics.motors.MOTOR_CLASSES`);
- ``screw_support_preload_n``: the screw-support pair at 1, 2.5 and 5 kN preload, its friction from SKF's
  ``M = 0.5 μ P d`` (:func:`ddhls_gym.physics.bearings.support_bearing_friction`) and its bristle stiffness
  in proportion (the v3 plant's pre-sliding distance kept);
- ``servo_rate_hz``: 1, 2 and 4 kHz (the computation delay one servo period; sub-steps of 62.5 µs);
- ``torque_interface``: ideal, per mille of rated torque (CiA 402) and the 16-bit analog input;
- ``bias_rpm`` (the dual drive only): 60, 300 and 600 rpm;

and two conditions that move axes together (:data:`INTERACTIONS`): reversals on a 1 kHz servo loop, at the
nominal and at the heavy preload.

Each condition runs the single drive (nut locked) and the dual drive, each with its strongest registered
controller (:func:`strongest_controllers`: the lowest mean RMS on the tuning procedures' validation references,
on the nominal v3 plant, never on the map's conditions) and with AACA, the paper's design, each designed for the
condition's plant as ``evaluate`` designs it. Every row is exactly what
:func:`ddhls_gym.studies.evaluate.run_case` gives for that reference, plant and bias (a test checks a sample).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

__all__ = ["AXES", "CANDIDATES", "INTERACTIONS", "NOMINAL", "axis_conditions", "axis_rows", "condition_params",
           "plot_axes", "reference_of", "run_axis_condition", "strongest_controllers", "summarize_axes"]

#: The environment version the map runs.
VERSION = 3
#: The nominal condition every axis moves away from.
NOMINAL: dict[str, Any] = {"reference": "constant", "feed_m_s": 1e-6, "motor_class": "compensated",
                           "screw_support_preload_n": 2500.0, "servo_rate_hz": 4000.0, "torque_interface": "analog",
                           "bias_rpm": 60.0}
#: Each axis's levels (the nominal level among them).
AXES: dict[str, tuple[Any, ...]] = {
    "reference": ("constant", "reversal", "micro-step"),
    "feed_m_s": (100e-9, 1e-6, 10e-6),
    "motor_class": ("slotless", "compensated", "slotted"),
    "screw_support_preload_n": (1000.0, 2500.0, 5000.0),
    "servo_rate_hz": (1000.0, 2000.0, 4000.0),
    "torque_interface": ("ideal", "per_mille", "analog"),
    "bias_rpm": (60.0, 300.0, 600.0),
}
#: Conditions that move two or three axes together, where one axis at a time cannot show an interaction: reversals
#: (the single drive's screw through zero speed) on a 1 kHz servo loop, at the nominal and the heavy preload.
INTERACTIONS: tuple[dict[str, Any], ...] = (
    {"reference": "reversal", "servo_rate_hz": 1000.0},
    {"reference": "reversal", "servo_rate_hz": 1000.0, "screw_support_preload_n": 5000.0},
)
#: The registered controllers the strongest of each drive is chosen from.
CANDIDATES = ("pid", "aaca", "aaca-cc", "aaca-afc", "aaca-cc-afc", "aaca-cc-afc-ef")
_SUBSTEP_S = 62.5e-6  # the v3 plant's sub-step
_NOMINAL_SIGMA0 = 300.0  # the v3 plant's screw bearings at 2.5 kN


def reference_of(condition: Mapping[str, Any]) -> dict[str, Any]:
    """The reference mapping of a condition."""
    kind = condition["reference"]
    if kind == "constant":
        return {"kind": "constant", "velocity_m_s": float(condition["feed_m_s"]), "duration_s": 3.0, "ramp_s": 0.5}
    if kind == "reversal":
        return {"kind": "sinusoid", "amplitude_m": 1e-6, "frequency_hz": 0.5, "duration_s": 4.0, "ramp_s": 0.4}
    if kind == "micro-step":
        return {"kind": "staircase", "step_m": 20e-9, "dwell_s": 0.4, "duration_s": 3.0, "rise_s": 0.05}
    raise ValueError(f"reference {kind!r}: expected one of {AXES['reference']}")


def condition_params(condition: Mapping[str, Any]) -> Any:
    """The plant of a condition: the v3 plant with the condition's motors, bearings, servo rate and interface."""
    from ddhls_gym.physics.bearings import SupportBearings, support_bearing_friction
    from ddhls_gym.physics.motors import DEFAULT_CLASS, motor_class_overrides
    from ddhls_gym.studies.evaluate import design_plant

    plant = design_plant(None, VERSION)
    overrides: dict[str, Any] = {}
    if condition["motor_class"] != DEFAULT_CLASS:
        overrides.update(motor_class_overrides(condition["motor_class"], params=plant))
    preload = float(condition["screw_support_preload_n"])
    if preload != plant.screw_bearings.preload_n:
        friction = support_bearing_friction(SupportBearings(preload_n=preload))
        overrides.update(friction)
        overrides["screw_bearings.sigma0"] = _NOMINAL_SIGMA0 * friction["screw_bearings.coulomb"] / 0.125
    servo_s = 1.0 / float(condition["servo_rate_hz"])
    if not math.isclose(servo_s, plant.plant_period_s):
        control_s = plant.integrator.control_period_s
        overrides["drive.servo_period_s"] = 0.0 if math.isclose(servo_s, control_s) else servo_s
        overrides["integrator.substeps"] = round(servo_s / _SUBSTEP_S)
    if condition["torque_interface"] != plant.get("drive.torque_interface"):
        overrides["drive.torque_interface"] = condition["torque_interface"]
    return plant.replace(**overrides) if overrides else plant


def axis_conditions() -> list[dict[str, Any]]:
    """The nominal condition, each axis's other levels, then :data:`INTERACTIONS`.

    ``axis`` and ``level`` name the change; an interaction's level lists its axes, e.g.
    ``"reference=reversal, servo_rate_hz=1000"``.
    """
    out = [{**NOMINAL, "axis": "nominal", "level": "nominal"}]
    for axis, levels in AXES.items():
        for level in levels:
            if level != NOMINAL[axis]:
                out.append({**NOMINAL, axis: level, "axis": axis, "level": level})
    for change in INTERACTIONS:
        level = ", ".join(f"{k}={v:g}" if isinstance(v, float) else f"{k}={v}" for k, v in change.items())
        out.append({**NOMINAL, **change, "axis": "interaction", "level": level})
    return out


def run_axis_condition(controller: str, drive_mode: str, condition: Mapping[str, Any],
                       seed: int = 0) -> dict[str, Any]:
    """One row: ``controller`` on ``drive_mode`` in ``condition`` (the bias only for the dual drive)."""
    from ddhls_gym.studies.evaluate import run_case
    from ddhls_gym.task.controllers import make_controller

    plant = condition_params(condition)
    dual = drive_mode == "dual"
    bias = float(condition["bias_rpm"]) / 60.0 * 2.0 * math.pi if dual else None
    env_kwargs = {} if bias is None else {"bias_rad_s": bias}
    run = run_case(make_controller(controller, plant, drive_mode=drive_mode), reference=reference_of(condition),
                   plant=plant, drive_mode=drive_mode, seed=seed, env_kwargs=env_kwargs, version=VERSION)
    return {"drive_mode": drive_mode, "controller": controller, "axis": condition["axis"],
            "level": condition["level"], "reference": condition["reference"],
            "feed_m_s": float(condition["feed_m_s"]) if condition["reference"] == "constant" else None,
            "motor_class": condition["motor_class"], "cogging_amplitude_n_m": plant.screw_motor.cogging_amplitude_n_m,
            "screw_support_preload_n": float(condition["screw_support_preload_n"]),
            "screw_bearing_coulomb_n_m": plant.screw_bearings.coulomb,
            "servo_rate_hz": float(condition["servo_rate_hz"]), "torque_interface": condition["torque_interface"],
            "bias_rad_s": 0.0 if bias is None else bias, "rms_error_nm": run.metrics["rms_error_nm"],
            "max_abs_error_nm": run.metrics["max_abs_error_nm"], "terminated": bool(run.metrics["terminated"]),
            "seed": seed}


def strongest_controllers(candidates: Sequence[str] = CANDIDATES) -> dict[str, Any]:
    """Per drive, the candidate with the lowest mean RMS on the validation references (nominal v3 plant, seed 0).

    Returns ``{"dual": name, "single": name, "validation": {drive: {name: mean RMS [nm]}}}``.
    """
    from ddhls_gym.studies.evaluate import design_plant, run_case
    from ddhls_gym.studies.tuning import VALIDATION_REFERENCES
    from ddhls_gym.task.controllers import make_controller

    plant = design_plant(None, VERSION)
    scores: dict[str, dict[str, float]] = {}
    for drive in ("dual", "single"):
        scores[drive] = {name: float(np.mean([
            run_case(make_controller(name, plant, drive_mode=drive), reference=ref, drive_mode=drive, seed=0,
                     version=VERSION).metrics["rms_error_nm"] for ref in VALIDATION_REFERENCES]))
            for name in candidates}
    return {"dual": min(scores["dual"], key=scores["dual"].get), "single": min(scores["single"],
                                                                              key=scores["single"].get),
            "validation": scores}


def axis_rows(strongest: Mapping[str, str], conditions: Sequence[Mapping[str, Any]] | None = None,
              progress: bool = False) -> list[dict[str, Any]]:
    """Every row: each condition and drive, with that drive's strongest controller and with AACA.

    The bias axis runs the dual drive only (the single drive's row is the nominal one).
    """
    from tqdm import tqdm

    conditions = axis_conditions() if conditions is None else list(conditions)
    jobs = []
    for cond in conditions:
        for drive in ("dual", "single"):
            if drive == "single" and cond["axis"] == "bias_rpm":
                continue  # the single drive has no bias: its row is the nominal one
            for controller in dict.fromkeys((strongest[drive], "aaca")):
                jobs.append((controller, drive, cond))
    return [run_axis_condition(*job) for job in tqdm(jobs, desc="regime-map", disable=not progress)]


def summarize_axes(rows: Sequence[dict[str, Any]], strongest: Mapping[str, str]) -> list[dict[str, Any]]:
    """Per (axis, level): each drive's strongest controller's RMS, their ratio and the winner.

    The single drive's nominal row stands for the bias levels.
    """
    from ddhls_gym.studies.regime_map import dual_against_single

    def find(drive: str, axis: str, level: Any) -> dict[str, Any] | None:
        return next((r for r in rows if r["drive_mode"] == drive and r["controller"] == strongest[drive]
                     and r["axis"] == axis and r["level"] == level), None)

    out = []
    for r in rows:
        if r["drive_mode"] != "dual" or r["controller"] != strongest["dual"]:
            continue
        s = find("single", r["axis"], r["level"]) if r["axis"] != "bias_rpm" else find("single", "nominal", "nominal")
        if s is None:
            continue
        out.append({"axis": r["axis"], "level": r["level"], "dual_controller": strongest["dual"],
                    "single_controller": strongest["single"], **dual_against_single(r, s)})
    return out


def plot_axes(summary: Sequence[dict[str, Any]], path: str) -> None:
    """Bars of dual RMS / single RMS per (axis, level), log scale; below 1 the dual drive wins."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ddhls_gym.atomic import save_figure

    labels = [f"{r['axis']}: {r['level']:g}" if isinstance(r["level"], float) else f"{r['axis']}: {r['level']}"
              for r in summary]
    ratios = [r["dual_over_single"] for r in summary]
    fig, ax = plt.subplots(figsize=(7.5, 0.28 * len(labels) + 1.2))
    colors = ["tab:blue" if q < 1.0 else "tab:red" for q in ratios]
    ax.barh(range(len(labels)), ratios, color=colors)
    ax.axvline(1.0, color="k", lw=0.8)
    ax.set_xscale("log")
    ax.set_yticks(range(len(labels)), labels, fontsize=7)
    ax.invert_yaxis()
    ax.set_xlabel("dual RMS / single RMS (blue: the dual drive wins)")
    fig.tight_layout()
    save_figure(fig, path, dpi=110)
    plt.close(fig)
