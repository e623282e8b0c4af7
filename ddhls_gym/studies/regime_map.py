"""``ddhls-gym regime-map``: where the dual drive beats the single drive, and why.

The DDHLS paper's central claim is that driving the screw *and* the nut fast in the same direction
keeps both motors out of their low-speed region, so the table feeds smoothly at nanometre speeds.
Whether that pays depends on what disturbs the loop: the dual drive turns the motors' cogging and
ripple into disturbances at the bias (macro) speed's harmonics, the single drive into disturbances
at the feed's, far below any loop bandwidth, where the integrator rejects them. The map runs every
combination of

- drive mode: ``dual`` at each bias speed of :data:`BIAS_SPEEDS_RPM`, and ``single`` (nut locked);
- motor class: ``slotless`` (no cogging), ``compensated`` (the v2 default) and ``slotted``
  (:data:`ddhls_gym.physics.motors.MOTOR_CLASSES`), on both motors;
- feed: :data:`FEEDS_M_S`, each a constant feed after a 0.5 s smooth start, 3 s long;
- controller: PID, AACA and AACA+CC, each designed for the condition's plant as ``evaluate`` does,

on the ``DDHLS-v2`` plant with seed 0, and reports the true tracking error's RMS and maximum after
the settling window. Every row is exactly what :func:`ddhls_gym.studies.evaluate.run_case` gives for that
reference, plant and bias (a test checks a sample).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from ddhls_gym.atomic import save_figure

__all__ = ["BIAS_SPEEDS_RPM", "CONTROLLERS", "FEEDS_M_S", "MOTOR_CLASS_NAMES", "condition_plant",
           "dual_against_single", "plot_regime_map", "reference_for", "regime_rows", "run_condition",
           "summarize_regimes"]

#: Constant table feeds [m/s], 100 nm/s to 10 µm/s.
FEEDS_M_S = (100e-9, 1e-6, 3e-6, 10e-6)
#: Motor classes, from no cogging to the slotted motor's.
MOTOR_CLASS_NAMES = ("slotless", "compensated", "slotted")
#: Bias (macro) speeds of the dual drive [rpm].
BIAS_SPEEDS_RPM = (60, 300, 600)
#: The controllers compared.
CONTROLLERS = ("pid", "aaca", "aaca-cc")
_DURATION_S, _RAMP_S = 3.0, 0.5


def reference_for(feed_m_s: float) -> dict[str, Any]:
    """The reference mapping of a feed (the ``low-speed`` suite's shape)."""
    return {"kind": "constant", "velocity_m_s": float(feed_m_s), "duration_s": _DURATION_S, "ramp_s": _RAMP_S}


def condition_plant(motor_class: str) -> Any:
    """The ``DDHLS-v2`` plant with both motors of ``motor_class`` (the v2 plant itself for its own class)."""
    from ddhls_gym.physics.motors import DEFAULT_CLASS, motor_class_overrides
    from ddhls_gym.studies.evaluate import design_plant

    plant = design_plant(None)
    if motor_class == DEFAULT_CLASS:  # the v2 plant's motors are of this class
        return plant
    return plant.replace(**motor_class_overrides(motor_class, params=plant))


def run_condition(controller: str, drive_mode: str, feed_m_s: float, motor_class: str,
                  bias_rad_s: float | None, seed: int = 0) -> dict[str, Any]:
    """One row: ``controller`` on one condition (``bias_rad_s`` None for the single drive)."""
    from ddhls_gym.studies.evaluate import run_case
    from ddhls_gym.task.controllers import make_controller

    plant = condition_plant(motor_class)
    env_kwargs = {} if bias_rad_s is None else {"bias_rad_s": float(bias_rad_s)}
    run = run_case(make_controller(controller, plant, drive_mode=drive_mode), reference=reference_for(feed_m_s),
                   plant=plant, drive_mode=drive_mode, seed=seed, env_kwargs=env_kwargs)
    amplitude = plant.screw_motor.cogging_amplitude_n_m
    return {"drive_mode": drive_mode, "controller": controller, "feed_m_s": float(feed_m_s),
            "motor_class": motor_class, "cogging_amplitude_n_m": amplitude,
            "bias_rad_s": 0.0 if bias_rad_s is None else float(bias_rad_s),
            "rms_error_nm": run.metrics["rms_error_nm"], "max_abs_error_nm": run.metrics["max_abs_error_nm"],
            "terminated": bool(run.metrics["terminated"]), "seed": seed}


def _conditions(feeds: Sequence[float], classes: Sequence[str], biases_rpm: Sequence[float],
                controllers: Sequence[str]) -> list[tuple[str, str, float, str, float | None]]:
    drives: list[tuple[str, float | None]] = [("dual", rpm / 60.0 * 2.0 * math.pi) for rpm in biases_rpm]
    drives.append(("single", None))
    return [(ctrl, mode, feed, cls, bias) for ctrl in controllers for mode, bias in drives
            for cls in classes for feed in feeds]


def regime_rows(feeds: Sequence[float] = FEEDS_M_S, classes: Sequence[str] = MOTOR_CLASS_NAMES,
                biases_rpm: Sequence[float] = BIAS_SPEEDS_RPM, controllers: Sequence[str] = CONTROLLERS,
                progress: bool = False) -> list[dict[str, Any]]:
    """Every row of the map (the ``rows`` of ``regime-map --json``)."""
    from tqdm import tqdm

    jobs = _conditions(feeds, classes, biases_rpm, controllers)
    return [run_condition(*job) for job in tqdm(jobs, desc="regime-map", disable=not progress)]


def summarize_regimes(rows: Sequence[dict[str, Any]]) -> list[dict[str, Any]]:
    """Per (controller, motor class, feed, bias): dual RMS, single RMS, their ratio and the winner."""
    single = {(r["controller"], r["motor_class"], r["feed_m_s"]): r for r in rows if r["drive_mode"] == "single"}
    out = []
    for r in rows:
        if r["drive_mode"] != "dual":
            continue
        s = single.get((r["controller"], r["motor_class"], r["feed_m_s"]))
        if s is None:
            continue
        out.append({"controller": r["controller"], "motor_class": r["motor_class"], "feed_m_s": r["feed_m_s"],
                    "bias_rad_s": r["bias_rad_s"], **dual_against_single(r, s)})
    return out


def dual_against_single(dual: dict[str, Any], single: dict[str, Any]) -> dict[str, Any]:
    """Both RMS errors of a pair of rows, their ratio and the winner (the summaries' common entries)."""
    ratio = dual["rms_error_nm"] / single["rms_error_nm"]
    return {"dual_rms_error_nm": dual["rms_error_nm"], "single_rms_error_nm": single["rms_error_nm"],
            "dual_over_single": ratio, "winner": "dual" if ratio < 1.0 else "single"}


def plot_regime_map(rows: Sequence[dict[str, Any]], path: str) -> None:
    """Heat map of log10(dual RMS / single RMS): one panel per (bias speed, controller); blue = dual wins."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    summary = summarize_regimes(rows)
    controllers = list(dict.fromkeys(r["controller"] for r in summary))
    biases = sorted({r["bias_rad_s"] for r in summary})
    classes = list(dict.fromkeys(r["motor_class"] for r in summary))
    feeds = sorted({r["feed_m_s"] for r in summary})
    fig, axes = plt.subplots(len(biases), len(controllers), figsize=(3.4 * len(controllers), 2.4 * len(biases)),
                             squeeze=False, sharex=True, sharey=True)
    image = None
    for i, bias in enumerate(biases):
        for j, ctrl in enumerate(controllers):
            grid = np.full((len(classes), len(feeds)), np.nan)
            for r in summary:
                if r["controller"] == ctrl and r["bias_rad_s"] == bias:
                    grid[classes.index(r["motor_class"]), feeds.index(r["feed_m_s"])] = r["dual_over_single"]
            ax = axes[i, j]
            image = ax.imshow(np.log10(grid), cmap="coolwarm", vmin=-2, vmax=2, aspect="auto")
            for (a, b), value in np.ndenumerate(grid):
                ax.text(b, a, f"{value:.2g}", ha="center", va="center", fontsize=7)
            ax.set_title(f"{ctrl}, dual at {bias * 60 / (2 * math.pi):.0f} rpm", fontsize=8)
            ax.set_xticks(range(len(feeds)), [f"{f * 1e6:g}" for f in feeds], fontsize=7)
            ax.set_yticks(range(len(classes)), classes, fontsize=7)
            if i == len(biases) - 1:
                ax.set_xlabel("feed [µm/s]", fontsize=8)
    fig.suptitle("dual RMS / single RMS (blue: dual drive wins)", fontsize=9)
    if image is not None:
        fig.colorbar(image, ax=axes, shrink=0.8, label="log10 ratio")
    save_figure(fig, path, dpi=110)
    plt.close(fig)
