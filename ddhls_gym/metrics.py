"""Tracking metrics (SI in, nanometres only where the name says so)."""

from __future__ import annotations

import numpy as np

__all__ = ["tracking_metrics", "velocity_cov"]


def tracking_metrics(error_m: np.ndarray) -> dict[str, float]:
    """RMS, max, mean and 95th-percentile absolute tracking error in nanometres."""
    err = np.abs(np.asarray(error_m, dtype=float))
    return {"rms_error_nm": float(np.sqrt(np.mean(err**2)) * 1e9), "max_abs_error_nm": float(err.max() * 1e9),
            "mean_abs_error_nm": float(err.mean() * 1e9), "p95_abs_error_nm": float(np.percentile(err, 95) * 1e9)}


def velocity_cov(time_s: np.ndarray, position_m: np.ndarray, window_s: float = 0.01) -> float:
    """Coefficient of variation (std / |mean|) of the table velocity averaged over ``window_s`` windows.

    Stick-slip shows as CoV > 0.5 (velocity alternating between ~0 and several times the mean);
    smooth feed as CoV well below 0.05.
    """
    dt = float(np.median(np.diff(time_s)))
    k = max(1, round(window_s / dt))
    vel = (position_m[k:] - position_m[:-k]) / (k * dt)
    mean = float(np.mean(vel))
    return float(np.std(vel) / abs(mean)) if mean != 0.0 else float("inf")
