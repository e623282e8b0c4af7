"""What the plant's optional mechanisms do to the single and the dual drive (``ddhls-gym mechanisms``).

Two measurements on the plant alone (no environment), each under the fixed-gain cascade of
:class:`~ddhls_gym.baselines.cascade.FixedGainCascade` with pole-placement gains (the PID baseline's rule,
``Kd = 3Jω_c``, ``Kp = 3Jω_c²``, ``Ki = Jω_c³`` per shaft, J the rigid inertia the shaft drives):

- **bandwidth**: tracking error of constant feeds against the loop bandwidth on the rigid drive train,
  the compliant one, and the compliant one with one period of computation delay: what the axial mode and
  the delay leave of the bandwidth the rigid model hands the loop;
- **zero crossings**: the error of a start from rest and of sinusoidal reversals with and without rising
  static friction (dwell time) and the drive's torque resolution and dead zone near zero current.

Every figure in ``docs/physics.md`` sections 7, 8 and 12 about these comes from :func:`run_study`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from ddhls_gym.baselines.cascade import CascadeGains, FixedGainCascade
from ddhls_gym.baselines.pid import pole_placement_gains
from ddhls_gym.physics import Plant, PlantParams
from ddhls_gym.physics import layout as L
from ddhls_gym.studies.simulate import run_closed_loop
from ddhls_gym.task.references import ConstantFeed, Reference, Sinusoid

__all__ = ["DRIVE_TRAINS", "ZERO_CROSSING", "bandwidth_rows", "run_study", "zero_crossing_rows"]

BIAS_RAD_S = 2 * math.pi
#: Drive-train variants of the bandwidth study.
DRIVE_TRAINS: dict[str, dict[str, Any]] = {
    "rigid": {},
    "compliant": {"drivetrain.model": "compliant"},
    "compliant+delay": {"drivetrain.model": "compliant", "integrator.computation_delay_periods": 1},
}
#: Zero-crossing variants: rising static friction on every rolling component, the drive's current loop.
ZERO_CROSSING: dict[str, dict[str, Any]] = {
    "none": {},
    "dwell": {f"{c}.dwell_static_ratio": 1.05 for c in ("screw_bearings", "guide", "nut_rolling")},
    "current loop": {f"{m}.{k}": v for m in ("screw_motor", "nut_motor")
                     for k, v in (("torque_resolution_n_m", 1e-3), ("dead_band_n_m", 2e-3))},
}
ZERO_CROSSING["dwell + current loop"] = {**ZERO_CROSSING["dwell"], **ZERO_CROSSING["current loop"]}
#: Runs whose error exceeds this after settling count as unstable (the loop lost the table).
UNSTABLE_M = 10e-6


def _cascade(params: PlantParams, reference: Reference, drive_mode: str, bandwidth_hz: float) -> FixedGainCascade:
    tr, p = params.transmission, params.lead_ratio
    w = 2 * math.pi * bandwidth_hz
    screw = CascadeGains(*pole_placement_gains(tr.screw_inertia_kg_m2 + tr.table_mass_kg * p * p, w))
    nut = CascadeGains(*pole_placement_gains(tr.nut_inertia_kg_m2, w))
    bias = BIAS_RAD_S if drive_mode == "dual" else 0.0
    return FixedGainCascade(params, reference, bias_rad_s=bias, drive_mode=drive_mode, screw=screw, nut=nut)


def _run(params: PlantParams, reference: Reference, drive_mode: str, bandwidth_hz: float, settle_s: float
         ) -> tuple[np.ndarray, np.ndarray]:
    """Time [s] and true error [m] after ``settle_s`` of one closed loop."""
    plant = Plant(params, drive_mode=drive_mode)
    bias = BIAS_RAD_S if drive_mode == "dual" else 0.0
    plant.reset(omega_screw=bias, omega_nut=bias)
    ctrl = _cascade(params, reference, drive_mode, bandwidth_hz)
    ctrl.preload(plant.state[0, [L.S_TM_S, L.S_TM_N]])  # bumpless: the integrators hold the start's torques
    res = run_closed_loop(plant, ctrl.act, reference)
    mask = res.window(settle_s)
    err = res.error_m[mask]
    return res.time_s[mask], np.where(np.isfinite(err), err, np.inf)


def bandwidth_rows(base: PlantParams | None = None,
                   bandwidths_hz: Sequence[float] = (10, 15, 20, 25, 30, 40, 50, 60, 80),
                   feeds_m_s: Sequence[float] = (100e-9, 1e-6, 10e-6), duration_s: float = 2.0,
                   settle_s: float = 1.0) -> list[dict[str, Any]]:
    """RMS and max error [nm] per drive train, drive mode, bandwidth and feed; ``stable`` per run."""
    base = base or PlantParams()
    rows = []
    for name, overrides in DRIVE_TRAINS.items():
        params = base.replace(**overrides) if overrides else base
        for mode in ("dual", "single"):
            for bw in bandwidths_hz:
                for feed in feeds_m_s:
                    _, err = _run(params, ConstantFeed(feed, duration_s=duration_s, ramp_s=0.5), mode, bw, settle_s)
                    peak = float(np.max(np.abs(err)))
                    rows.append({"drive_train": name, "drive_mode": mode, "bandwidth_hz": float(bw),
                                 "feed_m_s": feed, "rms_error_nm": float(np.sqrt(np.mean(err**2)) * 1e9),
                                 "max_abs_error_nm": peak * 1e9, "stable": bool(peak < UNSTABLE_M)})
    return rows


def zero_crossing_rows(base: PlantParams | None = None, bandwidth_hz: float | Mapping[str, float] = 40.0,
                       duration_s: float = 4.0, drive_train: str = "rigid") -> list[dict[str, Any]]:
    """Errors [nm] of a start from rest (1 µm/s feed) and of reversals (5 µm, 0.5 Hz sinusoid) per variant.

    ``start_max_abs_error_nm`` is the largest error in the first second (the start), ``reversal_max_abs_error_nm``
    the largest within ±50 ms of the reference's velocity reversals after its fade-in. ``bandwidth_hz``: one
    bandwidth, or one per drive mode; ``drive_train``: a key of :data:`DRIVE_TRAINS` applied to ``base``.
    """
    base = base or PlantParams()
    overrides_dt = DRIVE_TRAINS[drive_train]
    base = base.replace(**overrides_dt) if overrides_dt else base
    rows = []
    sine = Sinusoid(5e-6, 0.5, duration_s=duration_s, ramp_s=0.5)
    reversals = np.arange(1, int(duration_s * 1.0) + 1) * 1.0  # x = A(1 − cos ωt): v = 0 at t = k / f
    for name, overrides in ZERO_CROSSING.items():
        params = base.replace(**overrides) if overrides else base
        for mode in ("dual", "single"):
            bw = bandwidth_hz[mode] if isinstance(bandwidth_hz, Mapping) else float(bandwidth_hz)
            t, err = _run(params, ConstantFeed(1e-6, duration_s=2.0, ramp_s=0.5), mode, bw, 0.0)
            start = float(np.max(np.abs(err[t <= 1.0])))
            t, err = _run(params, sine, mode, bw, 0.0)
            near = np.zeros_like(t, dtype=bool)
            for tr in reversals[reversals > sine.ramp_s]:
                near |= np.abs(t - tr) <= 0.05
            rows.append({"drive_train": drive_train, "variant": name, "drive_mode": mode, "bandwidth_hz": bw,
                         "start_max_abs_error_nm": start * 1e9,
                         "reversal_max_abs_error_nm": float(np.max(np.abs(err[near]))) * 1e9,
                         "sinusoid_rms_error_nm": float(np.sqrt(np.mean(err[t >= 1.0] ** 2))) * 1e9})
    return rows


def achievable_bandwidth(rows: Sequence[Mapping[str, Any]]) -> list[dict[str, Any]]:
    """Per drive train and drive mode: the bandwidth with the lowest mean RMS error over the feeds, all stable."""
    out = []
    keys = sorted({(r["drive_train"], r["drive_mode"]) for r in rows}, key=lambda k: (list(DRIVE_TRAINS).index(k[0]),
                                                                                       k[1] != "dual"))
    for train, mode in keys:
        by_bw: dict[float, list[Mapping[str, Any]]] = {}
        for r in rows:
            if (r["drive_train"], r["drive_mode"]) == (train, mode):
                by_bw.setdefault(r["bandwidth_hz"], []).append(r)
        stable = {bw: float(np.mean([r["rms_error_nm"] for r in rs])) for bw, rs in by_bw.items()
                  if all(r["stable"] for r in rs)}
        best = min(stable, key=stable.get) if stable else None
        out.append({"drive_train": train, "drive_mode": mode, "best_bandwidth_hz": best,
                    "best_mean_rms_error_nm": stable.get(best) if best is not None else None,
                    "highest_stable_bandwidth_hz": max(stable) if stable else None})
    return out


def run_study(base: PlantParams | None = None, quick: bool = False) -> dict[str, Any]:
    """Both studies; ``quick``: fewer bandwidths and feeds, shorter runs (for tests).

    The zero crossings run on the rigid drive train at the PID baseline's 40 Hz and on the compliant one with
    delay at the bandwidth the first study found best for it (per drive mode).
    """
    if quick:
        rows = bandwidth_rows(base, bandwidths_hz=(20, 80), feeds_m_s=(1e-6,), duration_s=1.2, settle_s=0.8)
    else:
        rows = bandwidth_rows(base)
    best = {r["drive_mode"]: r["best_bandwidth_hz"] for r in achievable_bandwidth(rows)
            if r["drive_train"] == "compliant+delay" and r["best_bandwidth_hz"] is not None}
    duration = 2.0 if quick else 4.0
    zc = zero_crossing_rows(base, 40.0, duration, "rigid")
    if len(best) == 2:
        zc += zero_crossing_rows(base, best, duration, "compliant+delay")
    return {"bandwidth": rows, "achievable_bandwidth": achievable_bandwidth(rows), "zero_crossing": zc}
