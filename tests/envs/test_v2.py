"""DDHLS-v2: its plant, suites, randomisation and info keys; DDHLS-v1 kept as it was, with a deprecation."""

import math
import warnings

import gymnasium as gym
import numpy as np
import pytest

import ddhls_gym
from ddhls_gym.errors import ConfigError
from ddhls_gym.physics.presets import plant_preset
from ddhls_gym.task.suites import get_case, list_cases

V1, V2 = "ddhls_gym/DDHLS-v1", "ddhls_gym/DDHLS-v2"


def test_v2_runs_the_v2_plant_and_reads_a_plant_onto_it():
    env = gym.make(V2, task="low-speed/1um_s")
    env.reset(seed=0)
    core = env.unwrapped.core
    assert core.plant.compliant and core.plant.command_queue.shape[1] == 1
    assert env.unwrapped.config.plant == plant_preset("v2")
    changed = gym.make(V2, plant={"guide": {"coulomb": 9.0, "static": 11.0}}).unwrapped.config.plant
    assert changed.guide.coulomb == 9.0
    assert changed.drivetrain.model == "compliant" and changed.integrator.computation_delay_periods == 1
    assert changed.screw_motor.cogging_amplitude_n_m == plant_preset("v2").screw_motor.cogging_amplitude_n_m


def test_v1_keeps_the_rigid_plant_refuses_v2_mechanisms_and_warns():
    with pytest.warns(DeprecationWarning, match="DDHLS-v1 is out of date"):
        env = gym.make(V1)
    assert env.unwrapped.config.plant == plant_preset("v1")
    with pytest.raises(ConfigError, match=r"drivetrain\.model"):
        gym.make(V1, plant={"drivetrain": {"model": "compliant"}})
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        warnings.filterwarnings("ignore", message=ddhls_gym.V2_NOTICE, category=DeprecationWarning)
        gym.make(V2)  # the newest version: no warning


def test_info_keys_name_torques_in_n_m_from_v2_on():
    _, info2 = gym.make(V2, task="low-speed/1um_s").reset(seed=0)
    _, info1 = gym.make(V1, task="low-speed/1um_s").reset(seed=0)
    assert {"motor_torque_n_m", "friction_torque_n_m"} <= set(info2)
    assert not {"motor_torque_nm", "friction_torque_nm"} & set(info2)
    assert {"motor_torque_nm", "friction_torque_nm"} <= set(info1)
    assert {"screw_motor_bearings", "nut_motor_bearings"} <= set(info2["friction_torque_n_m"])
    assert "supply" in info2["oil_temperature_c"]
    for info in (info1, info2):  # the start reports its steady torques and the oil's viscosity
        torque = info.get("motor_torque_n_m", info.get("motor_torque_nm"))
        assert np.all(torque > 0.0)
        assert all(v > 0.0 for v in info["oil_viscosity_pa_s"].values())


def test_vector_env_reports_the_same_keys():
    venv = gym.make_vec(V2, num_envs=2, vectorization_mode="vector_entry_point")
    _, infos = venv.reset(seed=0)
    _, _, _, _, infos = venv.step(np.zeros((2, 2), dtype=np.float32))
    assert infos["motor_torque_n_m"].shape == (2, 2)
    assert set(infos["friction_torque_n_m"]) >= {"screw_motor_bearings", "guide"}


def test_each_version_runs_its_own_suites():
    assert get_case("thermal/hot_start", 2).reference["duration_s"] >= 600.0
    assert get_case("thermal/hot_start", 1).reference["duration_s"] == 60.0
    assert gym.make(V2, task="thermal/hot_start").unwrapped.config.task == "thermal/hot_start"
    with pytest.raises(ConfigError, match="macro-speed"):
        gym.make(V1, task="macro-speed/1um_s_300rpm")
    names = {c.name for c in list_cases("low-speed", 2)}
    assert names == {c.name for c in list_cases("low-speed", 1)}


def test_a_case_sets_the_bias_speed_and_the_argument_overrides_it():
    env = gym.make(V2, task="macro-speed/1um_s_600rpm")
    env.reset(seed=0)
    assert env.unwrapped.episode.bias_rad_s == pytest.approx(20 * math.pi)
    env = gym.make(V2, task="macro-speed/1um_s_600rpm", bias_rad_s=15.0)
    env.reset(seed=0)
    assert env.unwrapped.episode.bias_rad_s == 15.0


def test_default_randomisation_of_v2_draws_motor_class_inertia_and_bias():
    env = gym.make(V2, randomize=True, episode_s=0.2)
    biases, cogging, inertia = [], [], []
    for seed in range(30):
        env.reset(seed=seed)
        ep = env.unwrapped.episode
        biases.append(ep.bias_rad_s)
        cogging.append(ep.params.screw_motor.cogging_amplitude_n_m)
        inertia.append(ep.params.transmission.screw_inertia_kg_m2)
    assert 2 * math.pi <= min(biases) and max(biases) <= 20 * math.pi and np.ptp(biases) > 20.0
    assert min(cogging) >= 0.0 and max(cogging) <= 0.0127 and np.ptp(cogging) > 0.005
    nominal = plant_preset("v2").transmission.screw_inertia_kg_m2
    assert 0.75 * nominal <= min(inertia) and max(inertia) <= 1.1 * nominal


@pytest.mark.parametrize("draw", [{"uniform": [0.0, 10.0]}, {"uniform": [1.0, 400.0]}, {"scale": [1.0, 2.0]}])
def test_a_bad_bias_draw_is_refused_naming_the_key(draw):
    with pytest.raises(ConfigError, match="bias_rad_s"):
        gym.make(V2, randomize={"bias_rad_s": draw})
