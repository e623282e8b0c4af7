"""API conformance: Gymnasium's and SB3's checkers pass without warnings; spaces, options, rendering."""

import math
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env as gym_check_env
from stable_baselines3.common.env_checker import check_env as sb3_check_env

import ddhls_gym
from ddhls_gym.envs import DDHLSEnv
from ddhls_gym.errors import ConfigError
from ddhls_gym.physics import layout as L
from ddhls_gym.task.observation import PREVIOUS_ACTION

ID = "ddhls_gym/DDHLS-v2"


@pytest.mark.parametrize("drive_mode", ["dual", "single"])
def test_gymnasium_and_sb3_checkers_pass_without_warnings(drive_mode):
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        warnings.filterwarnings("ignore", message=ddhls_gym.V2_NOTICE, category=DeprecationWarning)
        made = gym.make(ID, drive_mode=drive_mode)
        gym_check_env(made.unwrapped, skip_render_check=True)
        sb3_check_env(made.unwrapped, warn=True)
        sb3_check_env(made, warn=True)
        gym_check_env(gym.make(ID, drive_mode=drive_mode, render_mode="rgb_array").unwrapped)


def test_prefix_make_and_spaces():
    env = gym.make(f"ddhls_gym:{ID}", task="low-speed/100nm_s")
    assert env.action_space == gym.spaces.Box(-1, 1, (2,), np.float32)
    assert env.observation_space.dtype == np.float32
    assert np.all(np.isfinite(env.observation_space.low)) and np.all(np.isfinite(env.observation_space.high))
    obs, info = env.reset(seed=1)
    assert obs in env.observation_space
    for key in ("time_s", "reference_position_m", "table_position_m", "tracking_error_m",
                "measured_tracking_error_m", "screw_speed_rad_s", "nut_speed_rad_s", "motor_torque_n_m",
                "oil_temperature_c", "oil_viscosity_pa_s", "friction_torque_n_m"):
        assert key in info
    assert set(info["friction_torque_n_m"]) >= {"screw_bearings", "guide", "nut_rolling", "thread_film",
                                                "nut_bearings"}


def test_render_rgb_array():
    env = gym.make(ID, task="low-speed/1um_s", render_mode="rgb_array")
    obs, _ = env.reset(seed=0)
    for _ in range(20):
        obs, *_ = env.step(obs[PREVIOUS_ACTION])
    frame = env.render()
    assert frame.dtype == np.uint8 and frame.ndim == 3 and frame.shape[2] == 3


@pytest.mark.parametrize(("kwargs", "match"), [
    ({"drive_mode": "triple"}, "drive_mode"),
    ({"task": "low-speed/3um_s"}, "low-speed/3um_s"),
    ({"randomize": {"guide.sigma_0": {"scale": [0.9, 1.1]}}}, "sigma_0"),
    ({"randomize": {"guide.sigma0": {"scale": [0.0, 1.1]}}}, "factors must be > 0"),
    ({"plant": {"guide": {"coulomb": -1.0}}}, r"guide\.coulomb"),
    ({"bias_rad_s": float("nan")}, "bias_rad_s"),
    ({"episode_s": float("nan")}, "episode_s"),
    ({"episode_s": True}, "episode_s"),
    ({"limits": {"travel_m": -1.0}}, "travel_m"),
    ({"reference": {"kind": "spiral"}}, "spiral"),
])
def test_bad_constructor_arguments_raise_config_error(kwargs, match):
    with pytest.raises(ConfigError, match=match):
        DDHLSEnv(**kwargs)


def test_reset_options_are_honoured_and_validated(tmp_path):
    csv = tmp_path / "ref.csv"
    csv.write_text("time_s,position_m\n0,0\n0.1,1e-8\n0.7,3e-8\n")  # at least MIN_CSV_DURATION_S (0.6 s)
    env = DDHLSEnv(limits={"max_error_m": 1.0})  # open loop (the start's torques held): no tracking-error end
    obs, _ = env.reset(seed=0, options={"reference": str(csv)})
    hold = obs[PREVIOUS_ACTION].copy()  # the steady torques of the start
    steps = 0
    while True:
        _, _, term, trunc, _ = env.step(hold)
        steps += 1
        if term or trunc:
            break
    assert steps == 700 and trunc and not term  # the episode lasts as long as the file
    env.reset(seed=0, options={"task": "low-speed/2um_s", "plant": {"guide": {"coulomb": 9.0}},
                               "oil_temperature_c": 25.0})
    assert env.core.plant.params_list[0].guide.coulomb == 9.0
    assert env.core.plant.state[0, L.S_T_NUT] == 25.0
    with pytest.raises(ConfigError, match="unknown key"):
        env.reset(seed=0, options={"refrence": str(csv)})


@pytest.mark.parametrize("value", [math.nan, 150.0, "hot", True])
def test_a_bad_oil_temperature_option_raises_and_the_cases_and_envs_temperatures_apply(value):
    env = DDHLSEnv(oil_temperature_c=24.0)
    with pytest.raises(ConfigError, match="oil_temperature_c"):
        env.reset(seed=0, options={"oil_temperature_c": value})
    env.reset(seed=0)
    assert env.core.plant.state[0, L.S_T_NUT] == 24.0
    env.reset(seed=0, options={"task": "thermal/cold_start"})  # the case's start temperature
    assert env.core.plant.state[0, L.S_T_NUT] == 15.0
    env.reset(seed=0, options={"task": "thermal/cold_start", "oil_temperature_c": None})  # the plant's ambient
    assert env.core.plant.state[0, L.S_T_NUT] == env.core.plant.params_list[0].disturbances.ambient_temperature_c


def test_reference_csv_errors(tmp_path):
    bad = tmp_path / "bad.csv"
    for text, match in [("t,x\n0,0\n1,1\n", "header"), ("time_s,position_m\n0,0\n0,1\n", "strictly increase"),
                        ("time_s,position_m\n1,0\n2,1\n", "start at 0"),
                        ("time_s,position_m\n0,0\n1,nan\n", "non-finite"), ("time_s,position_m\n0,0\n1,a\n", "number")]:
        bad.write_text(text)
        with pytest.raises(ConfigError, match=match):
            DDHLSEnv(reference=str(bad))


def test_csv_reference_velocity_is_the_slope_of_its_interpolant(tmp_path):
    from ddhls_gym.task.references import CsvReference

    path = tmp_path / "r.csv"
    path.write_text("time_s,position_m\n0,0\n1,2e-6\n2,2e-6\n")
    ref = CsvReference(str(path))
    assert ref.evaluate(0.5) == pytest.approx((1e-6, 2e-6, 0.0))
    assert ref.evaluate(1.5)[1] == 0.0
    assert ref.max_speed() == pytest.approx(2e-6, rel=0.01)
