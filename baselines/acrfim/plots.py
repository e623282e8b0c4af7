"""Figures of ACRFIM: measured versus fitted Stribeck curves."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from ddhls_gym.atomic import save_figure

__all__ = ["plot_stribeck"]


def plot_stribeck(result: Any, path: str | Path) -> None:
    """Measured versus fitted steady-state curves of every component at the reference condition.

    ``result`` is an :class:`~ddhls_gym.baselines.acrfim.result.IdentificationResult` with its static fit.

    Measured points are each run's cogging-free mean torque with the *other* components' fitted
    models subtracted (screw bearings: screw torque, table held; nut rolling support: nut torque
    minus the fitted nut-bearing film; guide: (screw torque − fitted bearings − fitted thread film)/p);
    the hydrostatic panel shows the film coefficient of each high-speed run against its measured oil
    temperature.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fit = result.static_fit
    assert fit is not None
    m = fit.machine
    p = m.lead_ratio_m_rad
    pts = fit.points
    room = min(pt.run.condition.room_c for pt in pts)

    def ref(pt: Any) -> bool:
        c = pt.run.condition
        return c.room_c == room and c.oil_c is None and c.payload_n == 0 and pt.run.table_force_n == 0

    a = [pt for pt in pts if pt.run.omega_rel == 0.0 and ref(pt)]
    b = [pt for pt in pts if pt.run.omega_rel != 0.0 and ref(pt)]
    fig, axes = plt.subplots(2, 2, figsize=(11, 8))
    ws = np.array([pt.omega_screw for pt in a])
    grid = np.exp(np.linspace(np.log(np.abs(ws).min() * 0.7), np.log(np.abs(ws).max() * 1.3), 200))
    ax = axes[0, 0]
    for sgn, mk in ((1, "o"), (-1, "s")):
        sel = [pt for pt in a if np.sign(pt.omega_screw) == sgn]
        ax.plot([abs(pt.omega_screw) for pt in sel], [sgn * pt.torque_screw_n_m for pt in sel], mk, mfc="none",
                label=f"measured, {'+' if sgn > 0 else '−'} direction")
    ax.plot(grid, fit.force("screw_bearings", grid, room, 0.0), "k-", label="fitted")
    ax.set(xscale="log", xlabel="|ω_s| [rad/s]", ylabel="|T| [N·m]", title="screw support bearings")
    ax.legend(fontsize=8)
    ax = axes[0, 1]
    for sgn, mk in ((1, "o"), (-1, "s")):
        sel = [pt for pt in a if np.sign(pt.omega_nut) == sgn]
        y = [sgn * (pt.torque_nut_n_m - float(fit.hydro("nut_bearings", pt.temp_nut_bearings_c)) * pt.omega_nut)
             for pt in sel]
        ax.plot([abs(pt.omega_nut) for pt in sel], y, mk, mfc="none",
                label=f"measured − fitted film, {'+' if sgn > 0 else '−'} direction")
    ax.plot(grid, fit.force("nut_rolling", grid, room, 0.0), "k-", label="fitted")
    ax.set(xscale="log", xlabel="|ω_n| [rad/s]", ylabel="|T| [N·m]", title="nut-side rolling support")
    ax.legend(fontsize=8)
    ax = axes[1, 0]
    load = m.guide_normal_load_n
    vv = np.array([pt.table_speed for pt in b])
    vgrid = np.exp(np.linspace(np.log(np.abs(vv).min() * 0.7), np.log(np.abs(vv).max() * 1.3), 200))
    for sgn, mk in ((1, "o"), (-1, "s")):
        sel = [pt for pt in b if np.sign(pt.table_speed) == sgn]
        y = [sgn * (pt.torque_screw_n_m - float(fit.force("screw_bearings", np.array(pt.omega_screw), room, 0.0))
                    - float(fit.hydro("thread_film", pt.temp_thread_film_c)) * pt.table_speed / p) / p for pt in sel]
        ax.plot([abs(pt.table_speed) for pt in sel], y, mk, mfc="none",
                label=f"(screw torque − bearings − film)/p, {'+' if sgn > 0 else '−'}")
    ax.plot(vgrid, fit.force("guide", vgrid, room, load), "k-", label="fitted")
    ax.set(xscale="log", xlabel="|v| [m/s]", ylabel="|F| [N]", title="LM guide")
    ax.legend(fontsize=8)
    ax = axes[1, 1]
    hb = [pt for pt in pts if pt.run.omega_rel == 0.0 and pt.run.table_force_n == 0 and abs(pt.omega_nut) > 5.0]
    t = np.array([pt.temp_nut_bearings_c for pt in hb])
    c = [(pt.torque_nut_n_m - float(fit.force("nut_rolling", np.array(pt.omega_nut), pt.run.condition.room_c, 0.0)))
         / pt.omega_nut for pt in hb]
    ax.plot(t, c, "o", mfc="none", label="nut bearings, measured")
    tf = [pt for pt in pts if pt.run.omega_rel != 0.0 and pt.run.condition.payload_n == 0
          and abs(pt.table_speed) > 5e-3]
    ct = [(pt.torque_screw_n_m - float(fit.force("screw_bearings", np.array(pt.omega_screw), pt.run.condition.room_c,
                                                0.0))
           - p * float(fit.force("guide", np.array(pt.table_speed), pt.run.condition.room_c, load)))
          / (pt.table_speed / p) for pt in tf]
    ax.plot([pt.temp_thread_film_c for pt in tf], np.array(ct) * 10, "s", mfc="none",
            label="thread film ×10, measured")
    tg = np.linspace(min(t.min(), 15.0), max(t.max(), 45.0), 100)
    ax.plot(tg, fit.hydro("nut_bearings", tg), "k-", label="fitted c(T)")
    ax.plot(tg, fit.hydro("thread_film", tg) * 10, "k--", label="fitted c(T) ×10")
    ax.set(xlabel="measured oil temperature [°C]", ylabel="c [N·m·s/rad]", title="hydrostatic films")
    ax.legend(fontsize=8)
    fig.suptitle("ACRFIM: measured versus fitted steady-state friction (room "
                 f"{room:g} °C, no load; hydrostatic panel: all temperatures)")
    fig.tight_layout()
    save_figure(fig, path, dpi=110)
    plt.close(fig)
