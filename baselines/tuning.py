"""The documented tuning procedure of the PID baseline, on validation references outside every suite.

Procedure: sweep the closed-loop bandwidth over ``BANDWIDTHS_HZ``; on each validation reference
(below; none is a benchmark case) run the PID on the nominal dual-drive plant with seed 0; a
bandwidth is *admissible* when no run terminates and its mean RMS error is below 1 µm (no limit
cycle); the chosen bandwidth is the admissible one with the lowest mean RMS whose next grid value is
also admissible (one grid step of margin against model error). ``ddhls-gym tune-pid`` prints the
table.
"""

from __future__ import annotations

from typing import Any

import numpy as np

__all__ = ["BANDWIDTHS_HZ", "VALIDATION_REFERENCES", "tune_pid"]

BANDWIDTHS_HZ = (10.0, 15.0, 20.0, 30.0, 40.0, 50.0, 60.0)
VALIDATION_REFERENCES: tuple[dict[str, Any], ...] = (
    {"kind": "constant", "velocity_m_s": 300e-9, "duration_s": 3.0, "ramp_s": 0.4},
    {"kind": "sinusoid", "amplitude_m": 2e-6, "frequency_hz": 0.7, "duration_s": 3.0, "ramp_s": 0.4},
    {"kind": "staircase", "step_m": 30e-9, "dwell_s": 0.4, "duration_s": 3.0, "rise_s": 0.05},
)


def tune_pid(bandwidths: tuple[float, ...] = BANDWIDTHS_HZ) -> tuple[float, list[dict[str, Any]]]:
    """Run the procedure; return the chosen bandwidth [Hz] and one row per bandwidth."""
    from baselines.pid import PIDController
    from ddhls_gym.evaluate import run_case

    rows = []
    for bw in bandwidths:
        runs = [run_case(PIDController(bandwidth_hz=bw), reference=ref, seed=0) for ref in VALIDATION_REFERENCES]
        rms = [r.metrics["rms_error_nm"] for r in runs]
        terminated = any(r.metrics["terminated"] for r in runs)
        rows.append({"bandwidth_hz": bw, "mean_rms_error_nm": float(np.mean(rms)), "terminated": terminated,
                     "admissible": (not terminated) and float(np.mean(rms)) < 1000.0})
    candidates = [r for i, r in enumerate(rows[:-1]) if r["admissible"] and rows[i + 1]["admissible"]]
    if not candidates:
        raise RuntimeError("no admissible PID bandwidth with margin in the grid")
    best = min(candidates, key=lambda r: r["mean_rms_error_nm"])
    return float(best["bandwidth_hz"]), rows
