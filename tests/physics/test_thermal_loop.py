"""The thermal loop: capillary flow following viscosity, the supply chiller, the screw's thermal growth."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ddhls_gym.errors import ConfigError
from ddhls_gym.physics import Plant, PlantParams
from ddhls_gym.physics import layout as L
from ddhls_gym.physics.viscosity import viscosity


def _first_step_heating(params: PlantParams, temp: float) -> float:
    """Temperature rise [K] of the thread-film node in the first period of a uniform start at rest."""
    plant = Plant(params)
    plant.reset(oil_temperature_c=temp)
    plant.step(np.zeros(2))
    return plant.state[0, L.S_T_NUT] - temp


@pytest.mark.parametrize("temp", [20.0, 30.0, 45.0])
def test_capillary_flow_scales_as_one_over_viscosity(temp):
    """At rest the film node heats only by throttling, η p_s Q / C: its ratio to constant flow is μ(T_ref)/μ(T)."""
    still = {"disturbances.ambient_temperature_c": temp}
    constant = _first_step_heating(PlantParams().replace(**still), temp)
    capillary = _first_step_heating(PlantParams().replace(**still, **{"supply.flow_model": "capillary"}), temp)
    oil = PlantParams().oil
    assert constant > 0
    assert capillary / constant == pytest.approx(viscosity(oil, oil.reference_temperature_c) / viscosity(oil, temp),
                                                 rel=1e-9)


def _supply_temperatures(chiller: bool, seconds: float = 3000.0) -> np.ndarray:
    params = PlantParams().replace(**{"supply.chiller": chiller, "supply.chiller_setpoint_c": 20.0,
                                      "integrator.control_period_s": 0.01, "integrator.substeps": 8})
    plant = Plant(params)
    plant.reset(omega_screw=2 * np.pi, omega_nut=2 * np.pi)
    u = plant.state[0, [L.S_TM_S, L.S_TM_N]] / params.screw_motor.peak_torque_n_m
    temps = np.empty(round(seconds / plant.dt))
    for k in range(temps.size):
        plant.step(u)
        temps[k] = plant.state[0, L.S_T_IN]
    return temps


def test_the_chiller_holds_the_supply_within_its_band():
    """With the chiller the supply stays within 0.1 K of its setpoint for 50 min; without it, it drifts > 1 K."""
    held, free = _supply_temperatures(True), _supply_temperatures(False)
    assert np.max(np.abs(held - 20.0)) < 0.1
    assert free[-1] - 20.0 > 1.0


def test_a_saturated_chiller_removes_its_capacity():
    """From 5 K above the setpoint the chiller runs at capacity: the supply cools at (capacity − heat in) / C."""
    params = PlantParams().replace(**{"supply.chiller": True, "supply.chiller_capacity_w": 300.0})
    hot = Plant(params)
    hot.reset(oil_temperature_c=25.0)
    free = Plant(PlantParams())
    free.reset(oil_temperature_c=25.0)
    hot.step(np.zeros(2))
    free.step(np.zeros(2))
    cooling_w = (free.state[0, L.S_T_IN] - hot.state[0, L.S_T_IN]) * params.supply.reservoir_heat_capacity_j_k / hot.dt
    assert cooling_w == pytest.approx(300.0, rel=1e-9)


def test_screw_growth_is_alpha_l_delta_t_seen_by_the_grating_not_the_encoders():
    """At rest the nut's oil warms; the table moves by α L ΔT against the motor angles, which stay put."""
    still = {f"{m}.{k}": 0.0 for m in ("screw_motor", "nut_motor") for k in ("cogging_amplitude_n_m",
                                                                            "ripple_fraction")}
    params = PlantParams().replace(**{"drivetrain.thermal_growth": True, "sensors.grating_noise_m": 0.0}, **still)
    plant = Plant(params)
    plant.reset(position_m=1e-3)
    assert plant.table_position_m[0] == pytest.approx(1e-3, abs=1e-15)
    enc0 = plant.outputs[0, [L.O_ENC_S, L.O_ENC_N]].copy()
    t0 = plant.state[0, L.S_T_NUT]
    for _ in range(30000):
        plant.step(np.zeros(2))
    dt_k = plant.state[0, L.S_T_NUT] - t0
    dtp = params.drivetrain
    growth = dtp.screw_expansion_coefficient_1_k * dtp.screw_free_length_m * dt_k
    assert dt_k > 0.1  # throttling heat at rest
    assert plant.table_position_m[0] - 1e-3 == pytest.approx(growth, rel=1e-6)
    assert plant.outputs[0, L.O_GRATING] - 1e-3 == pytest.approx(growth, abs=1e-9)
    assert np.array_equal(plant.outputs[0, [L.O_ENC_S, L.O_ENC_N]], enc0)


@pytest.mark.parametrize(("key", "value", "match"), [
    ("supply.flow_model", "orifice", r"supply\.flow_model = 'orifice': must be one of"),
    ("supply.chiller", 1, r"supply\.chiller = 1: must be true or false"),
    ("supply.chiller_capacity_w", 0.0, r"supply\.chiller_capacity_w = 0\.0: must be > 0"),
    ("supply.chiller_setpoint_c", math.inf, r"supply\.chiller_setpoint_c = inf: must be finite"),
    ("drivetrain.screw_expansion_coefficient_1_k", -1e-6, r"screw_expansion_coefficient_1_k = -1e-06: must be >="),
    ("drivetrain.thermal_growth", "yes", r"drivetrain\.thermal_growth = 'yes': must be true or false"),
])
def test_bad_thermal_loop_values_name_the_key(key, value, match):
    with pytest.raises(ConfigError, match=match):
        PlantParams().replace(**{key: value})


def test_a_chiller_faster_than_the_thermal_step_is_refused():
    with pytest.raises(ConfigError, match=r"supply\.chiller_time_constant_s = 0\.05: below 100 plant steps"):
        PlantParams().replace(**{"supply.chiller": True, "supply.chiller_time_constant_s": 0.05})
