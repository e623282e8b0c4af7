"""Plots (matplotlib, headless Agg backend)."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

__all__ = ["plot_closed_loop"]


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
    fig.savefig(path, dpi=110)
    plt.close(fig)
