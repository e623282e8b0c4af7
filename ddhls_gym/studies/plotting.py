"""Plots (matplotlib, headless Agg backend)."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from ddhls_gym.atomic import save_figure

__all__ = ["plot_cases", "plot_closed_loop"]


def plot_closed_loop(traces: Mapping[tuple[float, str], Any], path: str) -> None:
    """Tracking error [nm] versus time, one panel per feed, one line per drive mode."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    feeds = sorted({feed for feed, _ in traces})
    fig, axes = plt.subplots(len(feeds), 1, figsize=(8, 2.2 * len(feeds)), sharex=True, squeeze=False)
    for ax, feed in zip(axes[:, 0], feeds, strict=True):
        for (f, mode), res in sorted(traces.items()):
            if f == feed:
                ax.plot(res.time_s, res.error_m * 1e9, lw=0.8, label=f"{mode} drive")
        ax.set_ylabel("error [nm]")
        ax.set_title(f"feed {feed * 1e9:g} nm/s", fontsize=9)
        ax.legend(fontsize=8, loc="upper right")
    axes[-1, 0].set_xlabel("time [s]")
    fig.tight_layout()
    save_figure(fig, path, dpi=110)
    plt.close(fig)


def plot_cases(runs, path: str) -> None:
    """Reference and position [nm] (left) and error [nm] (right), one row per evaluated case."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(len(runs), 2, figsize=(10, 1.9 * len(runs) + 0.5), squeeze=False)
    for (ax_pos, ax_err), run in zip(axes, runs, strict=True):
        ax_pos.plot(run.time_s, run.reference_m * 1e9, lw=1.0, label="reference")
        ax_pos.plot(run.time_s, (run.reference_m - run.error_m) * 1e9, lw=0.8, label="table")
        ax_pos.set_ylabel("x [nm]")
        ax_pos.set_title(f"{run.case} (seed {run.seed})", fontsize=8)
        ax_err.plot(run.time_s, run.error_m * 1e9, lw=0.7, color="C3")
        ax_err.set_ylabel("error [nm]")
        ax_err.set_title(f"RMS {run.metrics['rms_error_nm']:.2f} nm", fontsize=8)
    axes[0, 0].legend(fontsize=7)
    axes[-1, 0].set_xlabel("time [s]")
    axes[-1, 1].set_xlabel("time [s]")
    fig.tight_layout()
    save_figure(fig, path, dpi=100)
    plt.close(fig)
