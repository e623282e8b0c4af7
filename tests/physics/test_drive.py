"""The drive's torque interface, current loop and servo period, and the support bearings from their preload."""

from __future__ import annotations

import math

import numpy as np
import pytest
from numba import njit

from ddhls_gym.errors import ConfigError
from ddhls_gym.physics import Plant, PlantParams
from ddhls_gym.physics import layout as L
from ddhls_gym.physics.bearings import SupportBearings, frictional_moment_n_m, support_bearing_friction
from ddhls_gym.physics.kernel import _command
from ddhls_gym.physics.presets import plant_preset

BIAS = 2 * np.pi  # 60 rpm


@njit(cache=True)
def _commands(u, prm, off, theta, omega, key, steps, out) -> None:
    """``_command`` of plant row ``prm`` for each (u, θ, ω, step), as the kernel calls it."""
    for j in range(u.shape[0]):
        out[j] = _command(u[j], prm, off, theta[j], omega[j], key, steps[j])


def _drive(params: PlantParams, u, theta, omega=None, steps=None, motor: str = "screw") -> np.ndarray:
    prm = L.pack_params(params)
    off = L.P_MOTOR_S if motor == "screw" else L.P_MOTOR_N
    u = np.broadcast_to(np.asarray(u, dtype=np.float64), np.shape(theta)).copy()
    omega = np.zeros_like(theta) if omega is None else omega
    steps = np.arange(len(theta), dtype=np.float64) if steps is None else steps
    out = np.empty(len(theta))
    _commands(u, prm, off, theta, omega, np.uint64(12345), steps, out)
    return out


def _harmonics(theta: np.ndarray, y: np.ndarray, orders: tuple[int, ...]) -> dict[int, float]:
    """Least-squares amplitude of ``y`` at each order of ``theta`` (with a constant)."""
    cols = [np.ones_like(theta)] + [f(k * theta) for k in orders for f in (np.sin, np.cos)]
    coef, *_ = np.linalg.lstsq(np.column_stack(cols), y, rcond=None)
    return {k: math.hypot(coef[1 + 2 * j], coef[2 + 2 * j]) for j, k in enumerate(orders)}


def _current_plant(**extra) -> PlantParams:
    base = {"screw_motor.pole_pairs": 4, "screw_motor.cogging_amplitude_n_m": 0.0,
            "screw_motor.ripple_fraction": 0.0, "nut_motor.cogging_amplitude_n_m": 0.0,
            "nut_motor.ripple_fraction": 0.0}
    return PlantParams().replace(**{**base, **extra})


def test_the_offset_and_gain_mismatch_ripple_lands_at_1x_and_2x_the_electrical_angle_with_its_amplitude():
    params = _current_plant(**{"screw_motor.current_offset_fraction": 0.002,
                               "screw_motor.current_gain_mismatch": 0.01})
    theta = np.linspace(0.0, 2 * np.pi, 720, endpoint=False)
    c = 0.25 * params.screw_motor.peak_torque_n_m
    ripple = _drive(params, 0.25, theta) - c
    amp = _harmonics(theta, ripple, (1, 2, 4, 8, 12, 24))
    rated = params.screw_motor.rated_torque_n_m
    assert amp[4] == pytest.approx(0.002 * rated, rel=1e-9)  # 1× electrical: 4 per revolution
    assert amp[8] == pytest.approx(0.01 / math.sqrt(3) * c, rel=1e-9)  # 2× electrical: 8 per revolution
    assert max(amp[k] for k in (1, 2, 12, 24)) < 1e-12


def test_the_gain_mismatch_is_the_analysis_of_two_measured_phases():
    """The ripple factor (k_a − k_b)/√3 is, to first order, what phase sensors of gains 1 + k_a, 1 + k_b give."""
    ka, kb = 0.004, 0.001
    th = np.linspace(0.0, 2 * np.pi, 2048, endpoint=False)
    alpha, beta = -np.sin(th), np.cos(th)  # the commanded q-axis current of 1 in the stationary frame
    ia, ib = alpha / (1 + ka), ((-alpha + math.sqrt(3) * beta) / 2) / (1 + kb)  # what the loop makes flow
    iq = -ia * np.sin(th) + ((ia + 2 * ib) / math.sqrt(3)) * np.cos(th)
    assert _harmonics(th, iq, (2,))[2] == pytest.approx((ka - kb) / math.sqrt(3), rel=1e-2)  # to first order


def test_the_ripple_reaches_the_shaft_through_the_current_loop_in_a_running_plant():
    """Open loop at 60 rpm: the current loop's torque carries the 4- and 8-per-revolution ripple."""
    params = _current_plant(**{"screw_motor.current_offset_fraction": 0.003,
                               "screw_motor.current_gain_mismatch": 0.02})
    plant = Plant(params, drive_mode="single")
    plant.reset(omega_screw=BIAS)
    u = plant.state[0, L.S_TM_S] / params.screw_motor.peak_torque_n_m
    c = u * params.screw_motor.peak_torque_n_m
    theta, torque = [], []
    for _ in range(2000):
        plant.step(np.array([u, 0.0]))
        theta.append(plant.state[0, L.S_THETA_N] + plant.state[0, L.S_PHI])
        torque.append(plant.state[0, L.S_TM_S] - c)
    amp = _harmonics(np.array(theta), np.array(torque), (4, 8))
    rated = params.screw_motor.rated_torque_n_m
    assert amp[4] == pytest.approx(0.003 * rated, rel=0.02)
    assert amp[8] == pytest.approx(0.02 / math.sqrt(3) * abs(c), rel=0.02)


def test_the_per_mille_interface_steps_by_rated_torque_over_1000():
    params = PlantParams().replace(**{"drive.torque_interface": "per_mille"})
    rated = params.screw_motor.rated_torque_n_m
    assert params.torque_resolution_n_m("screw_motor") == rated / 1000
    u = np.linspace(-0.01, 0.01, 4001)
    out = _drive(params, u, np.zeros_like(u))
    levels = np.unique(out)
    np.testing.assert_allclose(np.diff(levels), rated / 1000, rtol=1e-12)
    np.testing.assert_allclose(levels / (rated / 1000), np.round(levels / (rated / 1000)), atol=1e-9)


def test_an_explicit_resolution_overrides_the_interface_and_ideal_has_none():
    params = PlantParams().replace(**{"drive.torque_interface": "per_mille", "nut_motor.torque_resolution_n_m": 2e-3})
    assert params.torque_resolution_n_m("nut_motor") == 2e-3
    assert PlantParams().torque_resolution_n_m("screw_motor") == 0.0


def test_the_analog_interface_quantises_to_its_bits_and_adds_noise_of_its_effective_bits():
    params = PlantParams().replace(**{"drive.torque_interface": "analog", "drive.analog_bits": 16,
                                      "drive.analog_effective_bits": 14.0})
    peak = params.screw_motor.peak_torque_n_m
    q = 2 * peak / 2**16
    assert params.torque_resolution_n_m("screw_motor") == q
    n = 40000
    out = _drive(params, 0.1, np.zeros(n))
    np.testing.assert_allclose(out / q, np.round(out / q), atol=1e-9)  # on the converter's grid
    sigma = 2 * peak / 2**14 / math.sqrt(12)
    # noise σ on a grid of step q: the spread is σ² + q²/12 (a dithered quantiser)
    assert np.std(out) == pytest.approx(math.sqrt(sigma**2 + q**2 / 12), rel=0.03)
    assert abs(np.mean(out) - 0.1 * peak) < 4 * sigma / math.sqrt(n) + q / 2
    # the noise is a function of the step: the same steps give the same bits, other steps others
    again = _drive(params, 0.1, np.zeros(n))
    assert np.array_equal(out, again)
    assert not np.array_equal(out, _drive(params, 0.1, np.zeros(n), steps=np.arange(n, 2 * n, dtype=np.float64)))


def test_the_current_noise_has_its_standard_deviation_and_each_motor_its_own_stream():
    params = PlantParams().replace(**{"screw_motor.current_noise_n_m": 1e-4, "nut_motor.current_noise_n_m": 1e-4})
    n = 40000
    screw = _drive(params, 0.1, np.zeros(n)) - 0.1 * params.screw_motor.peak_torque_n_m
    nut = _drive(params, 0.1, np.zeros(n), motor="nut") - 0.1 * params.nut_motor.peak_torque_n_m
    assert np.std(screw) == pytest.approx(1e-4, rel=0.03)
    assert abs(np.corrcoef(screw, nut)[0, 1]) < 0.03


def test_without_the_new_keys_the_command_is_the_one_of_before():
    """Saturation, resolution and dead zone alone: the plants of v1 and v2 keep their bits."""
    params = plant_preset("v2")
    u = np.linspace(-1.5, 1.5, 3001)
    out = _drive(params, u, np.linspace(0.0, 50.0, u.size))
    peak, q, d = 4.0, 1e-3, 2e-3
    c = np.clip(u, -1, 1) * peak
    c = q * np.floor(c * (1 / q) + 0.5)
    r = c * (1 / d)
    expected = np.where(r * r < 8.0, np.nan, c * (1.0 - np.exp(-r * r)))
    far = ~np.isnan(expected)
    np.testing.assert_array_equal(out[far], expected[far])
    assert L.pack_params(params)[L.P_MOTOR_S + L.M_CUR] == 0.0


def test_the_screw_bearings_of_the_v3_plant_are_the_catalogue_moment_at_their_preload():
    v3 = plant_preset("v3").screw_bearings
    pair = SupportBearings(preload_n=v3.preload_n)
    assert v3.coulomb == pair.running_n_m() == 2 * 0.5 * 0.0020 * v3.preload_n * 0.025
    assert v3.static == pair.startup_n_m() == 1.5 * v3.coulomb
    assert 0.1 <= v3.coulomb <= 0.2  # SKF's range for a preloaded pair on a 25–30 mm journal at 2–3 kN
    assert support_bearing_friction(pair)["screw_bearings.coulomb"] == v3.coulomb
    assert frictional_moment_n_m(1000.0, 0.025) == pytest.approx(0.025)


@pytest.mark.parametrize("bad", [{"load_n": 0.0}, {"bore_m": -1.0}, {"mu": math.nan}, {"load_n": "1"}])
def test_bad_bearing_values_raise_config_error_naming_them(bad):
    args = {"load_n": 1000.0, "bore_m": 0.025, "mu": 0.002, **bad}
    with pytest.raises(ConfigError, match=next(iter(bad))):
        frictional_moment_n_m(**args)


def test_a_servo_period_steps_the_plant_at_it_bit_for_bit_as_a_control_period_would():
    """N servo periods of a plant with a servo period are N control periods of the same plant without one."""
    v3 = plant_preset("v3")
    servo = v3.drive.servo_period_s
    flat = v3.replace(**{"drive.servo_period_s": 0.0, "integrator.control_period_s": servo})
    assert v3.plant_period_s == flat.plant_period_s == servo and v3.servo_steps == 4 and flat.servo_steps == 1
    a, b = Plant(v3), Plant(flat)
    assert np.array_equal(a.packed, b.packed) and np.array_equal(a.packed_drivetrain, b.packed_drivetrain)
    for plant in (a, b):
        plant.reset(omega_screw=BIAS, omega_nut=BIAS, noise_key=7)
    rng = np.random.default_rng(0)
    for _ in range(400):
        u = 0.05 + 0.01 * rng.standard_normal(2)
        a.step(u)
        b.step(u)
    assert np.array_equal(a.state, b.state) and np.array_equal(a.outputs, b.outputs)


@pytest.mark.parametrize(("key", "value", "match"), [
    ("drive.servo_period_s", 3e-4, "whole number"),
    ("drive.servo_period_s", 2e-3, "whole number"),
    ("drive.servo_period_s", 5e-6, "servo_period_s"),
    ("drive.analog_effective_bits", 17.0, "analog_effective_bits"),
    ("drive.torque_interface", "ethercat", "torque_interface"),
    ("screw_motor.current_offset_fraction", -0.1, "current_offset_fraction"),
    ("nut_motor.current_noise_n_m", math.inf, "current_noise_n_m"),
])
def test_non_physical_drive_values_raise_config_error_naming_the_key(key, value, match):
    with pytest.raises(ConfigError, match=match):
        PlantParams().replace(**{key: value})


def test_the_current_sensor_ripple_needs_pole_pairs():
    with pytest.raises(ConfigError, match="pole_pairs"):
        PlantParams().replace(**{"screw_motor.current_gain_mismatch": 0.01})
