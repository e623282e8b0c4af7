"""Plots of the comparison report (matplotlib, headless Agg backend)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ddhls_gym.agents.model_files import read_learning_curve
from ddhls_gym.atomic import save_figure

__all__ = ["VALIDATION_EPISODE_STEPS", "plot_learning_curves", "plot_traces"]

#: Steps of one validation episode (1.5 s at 1 ms), to turn mean episode reward into an RMS scale.
VALIDATION_EPISODE_STEPS = 1500


def _plt() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def plot_traces(traces: Mapping[str, Mapping[str, tuple[np.ndarray, np.ndarray, np.ndarray]]], path: Path) -> None:
    """Tracking error [nm] vs time, one panel per representative case, one line per controller."""
    plt = _plt()
    cases = sorted({c for per in traces.values() for c in per})
    if not cases:
        return
    fig, axes = plt.subplots(len(cases), 1, figsize=(9, 2.4 * len(cases)), squeeze=False)
    for ax, case in zip(axes[:, 0], cases, strict=True):
        for label, per in traces.items():
            if case in per:
                t, _, err = per[case]
                ax.plot(t, err * 1e9, lw=0.7, label=label)
        ax.set_title(case, fontsize=9)
        ax.set_ylabel("error [nm]")
        ax.legend(fontsize=7, loc="upper right", ncol=3)
    axes[-1, 0].set_xlabel("time [s]")
    fig.tight_layout()
    save_figure(fig, path, dpi=110)
    plt.close(fig)


def plot_learning_curves(models: Sequence[str | Path], path: Path) -> None:
    """Validation error during training (from sb3's ``evaluations.npz``), one line per model.

    The y value is ``100 nm · sqrt(−mean episode reward / steps)``: the RMS error implied by the
    tracking reward (the effort and rate terms are below 10⁻³ of it), including the settling window.
    """
    plt = _plt()
    fig, ax = plt.subplots(figsize=(7, 4))
    drawn = False
    for m in models:
        curve = read_learning_curve(Path(m))
        if curve is None:
            continue
        timesteps, results = curve
        rms = 100.0 * np.sqrt(np.maximum(-results.mean(axis=1), 0.0) / VALIDATION_EPISODE_STEPS)
        ax.plot(timesteps, rms, lw=1, label=Path(m).name)
        drawn = True
    ax.set_xlabel("environment steps")
    ax.set_ylabel("validation RMS-equivalent [nm]")
    ax.set_yscale("log")
    if drawn:
        ax.legend(fontsize=7, ncol=2)
    fig.tight_layout()
    save_figure(fig, path, dpi=110)
    plt.close(fig)
