"""A bias speed that changes during the run (``bias_schedule``): the env follows it; a constant one changes nothing."""

import gymnasium as gym
import numpy as np
import pytest

import ddhls_gym  # noqa: F401
from ddhls_gym.envs.core import T_BIAS
from ddhls_gym.errors import ConfigError
from ddhls_gym.physics.bias_schedule import bias_at, pack_schedule
from ddhls_gym.studies.evaluate import design_plant, run_case
from ddhls_gym.task.controllers import make_controller
from ddhls_gym.task.suites import get_case, list_cases

from .rollout import assert_vector_matches_singles

ID, RESIDUAL_ID = "ddhls_gym/DDHLS-v2", "ddhls_gym/DDHLSResidual-v2"
W = 2 * np.pi
RAMP = [[0.0, W], [0.6, W], [1.6, 5 * W]]  # 60 rpm, then up to 300 rpm over a second
REF = {"kind": "constant", "velocity_m_s": 1e-6, "duration_s": 2.5, "ramp_s": 0.5}


@pytest.mark.parametrize("env_id", [ID, RESIDUAL_ID])
def test_a_one_knot_schedule_is_the_constant_bias_bit_for_bit(env_id):
    a = gym.make(env_id, task="low-speed/1um_s", bias_schedule=[[0.0, 3 * W]])
    b = gym.make(env_id, task="low-speed/1um_s", bias_rad_s=3 * W)
    obs_a, _ = a.reset(seed=1)
    obs_b, _ = b.reset(seed=1)
    np.testing.assert_array_equal(obs_a, obs_b)
    rng = np.random.default_rng(0)
    pid = make_controller("pid", design_plant(None))
    pid.reset(0)
    for _ in range(300):
        act = rng.uniform(-0.5, 0.5, 2).astype(np.float32) if env_id == RESIDUAL_ID else pid.act(obs_a)
        ra, rb = a.step(act), b.step(act)
        np.testing.assert_array_equal(ra[0], rb[0])
        assert ra[1:4] == rb[1:4]
        obs_a = ra[0]
        if ra[2] or ra[3]:
            break


def test_the_shafts_follow_the_schedule_and_the_nut_its_integral():
    env = gym.make(ID, reference=REF, bias_schedule=RAMP)
    obs, info = env.reset(seed=0)
    ctrl = make_controller("pid", design_plant(None))
    ctrl.reset(0)
    core, packed = env.unwrapped.core, pack_schedule(tuple(map(tuple, RAMP)))
    worst_speed, worst_error, worst_nut = 0.0, 0.0, 0.0
    while True:
        obs, _, term, trunc, info = env.step(ctrl.act(obs))
        t = info["time_s"]
        assert core.task[0, T_BIAS] == bias_at(packed, t)
        if t > 0.1:  # the nut turns at ω0(t), holds θ0(t) = ∫ω0, and the table keeps its feed through the ramp
            worst_speed = max(worst_speed, abs(info["nut_speed_rad_s"] / bias_at(packed, t) - 1.0))
            worst_error = max(worst_error, abs(info["tracking_error_m"]))
            worst_nut = max(worst_nut, abs(float(obs[1])))  # p(θ0 − θ_n) in units of 100 nm
        assert not term
        if trunc:
            break
    # ω0·t instead of the integral would put the nut 27.6 rad (22 mm at the lead) off by the ramp's end
    assert worst_speed < 0.03 and worst_error < 1e-6 and worst_nut < 10.0
    assert info["nut_speed_rad_s"] == pytest.approx(5 * W, rel=1e-3)


def test_vector_entry_point_matches_single_envs_with_a_schedule():
    kwargs = {"randomize": True, "episode_s": 0.12, "bias_schedule": [[0.0, W], [0.05, 2 * W]]}
    for env_id in (ID, RESIDUAL_ID):
        ends = assert_vector_matches_singles(env_id, 3, 2, kwargs, 250,
                                             lambda rng, obs_s: rng.uniform(-0.02, 0.02, (3, 2)), None)
        assert ends >= 3


def test_schedule_arguments_are_checked():
    with pytest.raises(ConfigError, match="give one of them"):
        gym.make(ID, bias_rad_s=W, bias_schedule=RAMP)
    with pytest.raises(ConfigError, match=r"bias_schedule\[1\]"):
        gym.make(ID, bias_schedule=[[0.0, W], [0.0, 2 * W]])


def test_the_thermal_suite_changes_the_bias_mid_run():
    case = get_case("thermal/bias_change")
    assert "thermal/bias_change" in [c.name for c in list_cases("thermal")]
    speeds = [w for _, w in case.bias_schedule]
    assert speeds[0] == pytest.approx(W) and max(speeds) == pytest.approx(10 * W) and speeds[-1] == speeds[0]
    assert case.bias_schedule[-1][0] < case.reference["duration_s"]
    env = gym.make(ID, task="thermal/bias_change")
    env.reset(seed=0)
    assert env.unwrapped.episode.bias_schedule == case.bias_schedule
    _, info = gym.make(ID, task="thermal/bias_change", bias_rad_s=3 * W).reset(seed=0)  # the argument wins
    assert info["nut_speed_rad_s"] == pytest.approx(3 * W)


@pytest.mark.parametrize("name", ["aaca", "aaca-cc"])
def test_aaca_tracks_through_a_bias_ramp_and_a_zero_residual_still_scores_it(name):
    from ddhls_gym.studies.evaluate import run_cases_batched

    kwargs = {"bias_schedule": RAMP}
    make = lambda: make_controller(name, design_plant(None))  # noqa: E731
    run = run_case(make(), reference=REF, env_kwargs=kwargs, env_id=ID)
    assert not run.metrics["terminated"] and run.metrics["rms_error_nm"] < 100.0
    ramp = (run.time_s > 0.6) & (run.time_s < 1.6)
    assert np.sqrt(np.mean(run.error_m[ramp] ** 2)) < 100e-9
    gains = {"cogging_compensation": True} if name == "aaca-cc" else {}
    zero = run_case(type("Zero", (), {"reset": lambda self, seed=None: None,
                                       "act": lambda self, obs: np.zeros(2, np.float32)})(),
                    reference=REF, env_id=RESIDUAL_ID, env_kwargs={**kwargs, "aaca_gains": gains})
    assert zero.metrics == run.metrics
    del run_cases_batched
