"""``render_mode="rgb_array"``: a matplotlib plot of reference, position and error (nm)."""

from __future__ import annotations

import numpy as np

__all__ = ["render_episode"]


def render_episode(t: np.ndarray, x_ref: np.ndarray, x: np.ndarray, err: np.ndarray) -> np.ndarray:
    """RGB array (H, W, 3) uint8 of the episode so far."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(6, 4), dpi=80, sharex=True)
    ax1.plot(t, x_ref * 1e9, lw=1.0, label="reference")
    ax1.plot(t, x * 1e9, lw=0.8, label="table")
    ax1.set_ylabel("position [nm]")
    ax1.legend(fontsize=7, loc="upper left")
    ax2.plot(t, err * 1e9, lw=0.8, color="C3")
    ax2.set_ylabel("error [nm]")
    ax2.set_xlabel("time [s]")
    fig.tight_layout()
    fig.canvas.draw()
    image = np.asarray(fig.canvas.buffer_rgba())[..., :3].copy()
    plt.close(fig)
    return image
