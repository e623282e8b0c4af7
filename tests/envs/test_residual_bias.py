"""The bias speed as the residual agent's decision (``bias_action``): ramp, limits, reward, base alone and errors."""

import math

import gymnasium as gym
import numpy as np
import pytest

import ddhls_gym
from ddhls_gym.baselines import aaca_kernel as K
from ddhls_gym.baselines.bias_rule import BiasRule
from ddhls_gym.envs.core import T_SCHED
from ddhls_gym.envs.residual.bias import HEATING_CAP_K, BiasAction, BiasDecision
from ddhls_gym.errors import ConfigError
from ddhls_gym.physics.bias_schedule import (
    S_ANGLE,
    SCHEDULE_SIZE,
    bias_angle_at,
    bias_at,
    bias_rate_at,
    check_schedule,
    pack_schedule,
    ramp_to,
)
from ddhls_gym.task.observation import TEMPERATURE_OFFSET_C, TEMPERATURE_SCALE_K, Obs

ID = "ddhls_gym/DDHLSResidual-v2"
W = 2 * np.pi
BASE = {"task": "low-speed/1um_s", "observe_bias_speed": True, "episode_s": 1.5}


def _env(**kwargs):
    return gym.make(ID, **{**BASE, **kwargs}).unwrapped


def _schedule(env):
    return env.core.task[0, T_SCHED:T_SCHED + SCHEDULE_SIZE]


def test_a_ramp_keeps_speed_and_angle_continuous_and_integrates_exactly():
    packed = pack_schedule(check_schedule([[0.0, W], [0.5, 3 * W]]))
    t0, t1 = 0.25, 0.26
    w0, theta0 = bias_at(packed, t0), bias_angle_at(packed, t0)
    ramp_to(packed, 0.0, t0, t1, 4 * W)
    assert bias_at(packed, t0) == w0 and bias_angle_at(packed, t0) == theta0 and packed[S_ANGLE] == theta0
    assert bias_rate_at(packed, t0) == pytest.approx((4 * W - w0) / (t1 - t0), rel=1e-12)
    assert bias_at(packed, 0.3) == 4 * W and bias_rate_at(packed, 0.3) == 0.0
    # after the ramp: the trapezoid of the ramp, then the held speed
    expected = theta0 + 0.5 * (t1 - t0) * (w0 + 4 * W) + 4 * W * (1.0 - t1)
    assert bias_angle_at(packed, 1.0) == pytest.approx(expected, rel=1e-14)
    constant = np.zeros(SCHEDULE_SIZE)  # a constant bias: the angle carries on from ω0·t0, as the env computes it
    ramp_to(constant, W, 0.1, 0.2, 2 * W)
    assert bias_angle_at(constant, 0.1) == W * 0.1 and bias_at(constant, 0.1) == W


RAMP = [[0.0, W], [0.05, W], [0.25, 3 * W]]  # the episode's own schedule: 60 rpm, up to 180 rpm within 0.2 s


@pytest.mark.parametrize("schedule", [None, RAMP])
def test_a_zero_decision_is_the_env_without_it_bit_for_bit(schedule):
    kwargs = {"bias_schedule": schedule, "residual_action": "harmonic_phased"}
    a, b = _env(**kwargs), _env(bias_action={}, **kwargs)
    obs_a, _ = a.reset(seed=2)
    obs_b, _ = b.reset(seed=2)
    np.testing.assert_array_equal(obs_a, obs_b)
    assert b.action_space.shape == (a.action_space.shape[0] + 1,) and b.base.null_action[-1] == 0.0
    rng = np.random.default_rng(0)
    for _ in range(300):
        residual = rng.uniform(-1, 1, a.action_space.shape).astype(np.float32)
        out_a = a.step(residual)
        out_b = b.step(np.append(residual, np.float32(0.0)))
        # all but the bias entry, which shows ω0 now with bias_action (the episode's first ω0 without)
        np.testing.assert_array_equal(np.delete(out_a[0], 27), np.delete(out_b[0], 27))
        assert out_b[0][27] == np.float32(out_b[4]["bias_speed_rad_s"] / (20 * np.pi))
        assert out_a[1] == out_b[1]
        assert out_b[4]["reward_terms"]["oil_heating"] == 0.0  # 20 °C oil, under the 22 °C limit
    np.testing.assert_array_equal(_schedule(a), _schedule(b))  # nothing was rewritten


def test_the_bias_ramps_at_the_rate_stops_at_the_range_and_the_observation_shows_it():
    env = _env(bias_action={"max_rad_s": 2.5 * W, "rate_rad_s2": 10 * W})
    env.reset(seed=0)
    up = env.base.null_action.copy()
    up[-1] = 1.0
    speeds = []
    for _ in range(200):
        obs, *_, info = env.step(up)
        speeds.append(info["bias_speed_rad_s"])
        assert obs[27] == np.float32(info["bias_speed_rad_s"] / (20 * np.pi))
    steps = np.diff(speeds)
    # one period of delay, then 10·2π rad/s² · 1 ms per period up to 2.5·2π rad/s, then held
    assert speeds[0] == W and steps[0] == pytest.approx(10 * W * 1e-3, rel=1e-9)
    assert np.all(steps <= 10 * W * 1e-3 * (1 + 1e-9)) and speeds[-1] == 2.5 * W
    n_ramp = round(1.5 * W / (10 * W * 1e-3))
    np.testing.assert_allclose(steps[:n_ramp - 1], 10 * W * 1e-3, rtol=1e-9)
    # the nut's shaft follows the bias (its speed error is small against the 9.4 rad/s change)
    assert abs(info["nut_speed_rad_s"] - 2.5 * W) < 0.05
    down = up.copy()
    down[-1] = -0.5
    for _ in range(400):
        *_, info = env.step(down)
    assert info["bias_speed_rad_s"] == W  # the range's lower end (60 rpm default)


def test_the_first_moving_decision_takes_the_bias_over_from_the_episodes_schedule():
    env = _env(bias_action={"rate_rad_s2": W}, bias_schedule=RAMP)
    env.reset(seed=0)
    action = env.base.null_action.copy()
    for _ in range(100):  # 0.1 s: the episode's schedule, a quarter into its ramp
        *_, info = env.step(action)
    assert info["bias_speed_rad_s"] == pytest.approx(1.5 * W, rel=1e-12)
    action[-1] = -1.0
    speeds = []
    for _ in range(50):
        *_, info = env.step(action)
        speeds.append(info["bias_speed_rad_s"])
    # one period of the schedule's rate (10·2π rad/s²), then the agent's −2π rad/s² from there on
    assert speeds[0] == pytest.approx(1.5 * W + 10 * W * 1e-3, rel=1e-12)
    np.testing.assert_allclose(np.diff(speeds), -W * 1e-3, rtol=1e-9)
    action[-1] = 0.0
    for _ in range(200):  # past the schedule's ramp: the agent's bias holds
        *_, info = env.step(action)
    assert info["bias_speed_rad_s"] == speeds[-1] - W * 1e-3


def test_a_bias_outside_the_range_moves_towards_it_never_jumps():
    decision = BiasDecision(BiasAction(min_rad_s=W, max_rad_s=10 * W, rate_rad_s2=W), 1e-3)
    assert decision.next_bias(-1.0, 0.5 * W) == 0.5 * W  # below the range: held, not stepped to the bound
    assert decision.next_bias(1.0, 0.5 * W) == pytest.approx(0.5 * W + W * 1e-3, rel=1e-15)
    assert decision.next_bias(1.0, 12 * W) == 12 * W
    assert decision.next_bias(-1.0, 12 * W) == pytest.approx(12 * W - W * 1e-3, rel=1e-15)


def test_the_angle_the_env_and_aaca_follow_is_the_integral_of_the_decided_speeds():
    env = _env(bias_action={"rate_rad_s2": 20 * W})
    env.reset(seed=1)
    rng = np.random.default_rng(3)
    action = env.base.null_action.copy()
    speeds = [env.core.task[0, 2]]
    for _ in range(600):
        action[-1] = rng.uniform(-1, 1)
        *_, info = env.step(action)
        speeds.append(info["bias_speed_rad_s"])
    schedule = _schedule(env)
    t = 600 * env.core.dt
    theta = bias_angle_at(schedule, t)
    assert theta == pytest.approx(np.sum(0.5 * (np.add(speeds[1:], speeds[:-1]))) * env.core.dt, rel=1e-12)
    # AACA's constants hold the env's schedule, so its references follow the same ω0 and rate
    ctrl = env.base.controllers[0]
    np.testing.assert_array_equal(ctrl._const[K.C_SCHED:K.C_SCHED + SCHEDULE_SIZE], schedule)
    assert abs(info["tracking_error_m"]) < 1e-6
    env.reset(seed=1)  # a new episode: the episode's own (constant) bias again, in the env and in AACA
    assert _schedule(env)[0] == 0.0 and ctrl._const[K.C_SCHED] == 0.0 and env.base.controllers[0] is ctrl


def test_the_heating_term_counts_the_hotter_films_excess_capped():
    limit = 20.0
    env = _env(bias_action={"oil_limit_c": limit, "heating_weight": 2.0}, oil_temperature_c=23.0)
    env.reset(seed=0)
    *_, info = env.step(env.base.null_action)
    hot = max(info["oil_temperature_c"]["thread_film"], info["oil_temperature_c"]["nut_bearings"])
    assert hot > limit
    assert info["reward_terms"]["oil_heating"] == -2.0 * min(hot - limit, HEATING_CAP_K)
    cold = BiasDecision(BiasAction(oil_limit_c=30.0), 1e-3)
    assert cold.heating((25.0, 29.9)) == 0.0 and cold.heating((45.0, 20.0)) == -HEATING_CAP_K
    assert cold.termination(100) == -HEATING_CAP_K * 100  # an early end pays the worst term for every step left


@pytest.mark.parametrize(("kwargs", "match"), [
    ({"bias_action": {"max_rpm": 600}}, "unknown key.*max_rpm"),
    ({"bias_action": {"rate_rad_s2": math.nan}}, r"bias_action.rate_rad_s2 = nan"),
    ({"bias_action": {"min_rad_s": 30.0, "max_rad_s": 20.0}}, "min_rad_s = 30.0"),
    ({"bias_action": {"max_rad_s": 400.0}}, "max_rad_s = 400.0"),
    ({"bias_action": {"heating_weight": -1}}, "heating_weight = -1"),
    ({"bias_action": {"rate_rad_s2": 0}}, "rate_rad_s2 = 0"),
    ({"bias_action": [1, 2]}, "bias_action: expected a mapping"),
    ({"bias_action": {"heating_weight": True}}, r"bias_action.heating_weight = True"),
    ({"bias_action": {}, "observe_bias_speed": False}, "observe_bias_speed=True"),
    ({"bias_action": {}, "drive_mode": "single"}, "single drive"),
])
def test_bad_bias_action_arguments_raise_config_error_naming_them(kwargs, match):
    with pytest.raises(ConfigError, match=match):
        _env(**kwargs)


def test_the_vector_entry_point_rejects_the_bias_decision():
    with pytest.raises(ConfigError, match="bias_action"):
        gym.make_vec(ID, num_envs=2, vectorization_mode="vector_entry_point", bias_action={}, **BASE)


def test_a_non_finite_bias_decision_is_rejected_before_anything_moves():
    env = _env(bias_action={})
    env.reset(seed=0)
    before = env.core.task.copy()
    bad = env.base.null_action.copy()
    bad[-1] = np.nan
    with pytest.raises(Exception, match="non-finite"):
        env.step(bad)
    np.testing.assert_array_equal(env.core.task, before)


def _observation(thread_c, bearings_c):
    obs = np.zeros(28, dtype=np.float32)
    obs[Obs.OIL_TEMP_THREAD_FILM] = (thread_c - TEMPERATURE_OFFSET_C) / TEMPERATURE_SCALE_K
    obs[Obs.OIL_TEMP_NUT_BEARINGS] = (bearings_c - TEMPERATURE_OFFSET_C) / TEMPERATURE_SCALE_K
    return obs


def test_the_bias_rule_raises_the_bias_with_headroom_and_lowers_it_near_the_limit():
    rule = BiasRule(np.zeros(2), oil_limit_c=22.0, margin_k=0.5, band_k=0.5)
    assert rule.bias_decision(_observation(20.0, 20.5)) == 1.0
    assert rule.bias_decision(_observation(20.0, 22.3)) == -1.0  # the hotter film decides
    assert rule.bias_decision(_observation(21.25, 20.0)) == pytest.approx(0.5, abs=1e-6)
    action = rule.act(_observation(20.0, 20.0))
    assert action.dtype == np.float32 and action.tolist() == [0.0, 0.0, 1.0]
    with pytest.raises(ConfigError, match="band_k"):
        BiasRule(np.zeros(2), band_k=0.0)


def test_gymnasium_and_sb3_checkers_pass_with_the_bias_decision():
    import warnings

    from gymnasium.utils.env_checker import check_env
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        warnings.filterwarnings("ignore", message=ddhls_gym.V2_NOTICE, category=DeprecationWarning)
        check_env(_env(bias_action={}), skip_render_check=True)
        sb3_check_env(_env(bias_action={}), warn=True)
