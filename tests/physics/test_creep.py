"""Creep / stick-slip of the conventional (single) drive versus smooth feed of the dual drive.

The probe controller has velocity damping (Kd = 0.05 N·m·s/rad) below the screw bearings' largest
negative Stribeck slope ((Fs − Fc)/vs = 0.2 N·m·s/rad for δ = 1), the classic stick-slip condition.
Cogging and ripple are off so that the velocity variation measured is the friction's alone.
"""

import numpy as np
import pytest

from ddhls_gym.baselines import CascadeGains, FixedGainCascade
from ddhls_gym.physics import Plant, PlantParams
from ddhls_gym.studies.simulate import run_closed_loop
from ddhls_gym.task.metrics import velocity_cov
from ddhls_gym.task.references import ConstantFeed

WEAK = CascadeGains(kp=3.0, ki=30.0, kd=0.05)


def _cov(feed: float, mode: str) -> float:
    params = PlantParams().replace(**{f"{m}.{k}": 0.0 for m in ("screw_motor", "nut_motor")
                                      for k in ("cogging_amplitude_n_m", "ripple_fraction")})
    bias = 2 * np.pi if mode == "dual" else 0.0
    plant = Plant(params, drive_mode=mode)
    plant.reset(omega_screw=bias, omega_nut=bias)
    ref = ConstantFeed(feed, duration_s=6.0, ramp_s=0.5)
    ctrl = FixedGainCascade(params, ref, bias_rad_s=bias, drive_mode=mode, screw=WEAK, nut=WEAK)
    res = run_closed_loop(plant, ctrl.act, ref)
    mask = res.window(2.0)
    return velocity_cov(res.time_s[mask], res.position_m[mask], window_s=0.01)


@pytest.mark.parametrize("feed", [10e-6, 30e-6, 100e-6], ids=["10um_s", "30um_s", "100um_s"])
def test_single_drive_stick_slips_where_dual_drive_is_smooth(feed):
    single = _cov(feed, "single")
    dual = _cov(feed, "dual")
    assert single > 0.5, f"single drive CoV {single:.3f}"
    assert dual < 0.05, f"dual drive CoV {dual:.3f}"


def test_single_drive_is_smooth_above_the_band():
    assert _cov(300e-6, "single") < 0.05
