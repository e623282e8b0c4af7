"""Actions, termination vs truncation, reward terms, information, pickling, long runs."""

import pickle

import gymnasium as gym
import numpy as np
import pytest

import ddhls_gym  # noqa: F401
from ddhls_gym.envs import DDHLSEnv
from ddhls_gym.envs.core import T_EPISODE
from ddhls_gym.errors import PlantInputError, ResetNeededError
from ddhls_gym.physics import layout as L
from ddhls_gym.task.observation import ERROR_SCALE_M, PREVIOUS_ACTION, Obs

ID = "ddhls_gym/DDHLS-v2"


def _hold(obs):
    """The steady torques of the starting state: a crude open-loop 'policy'."""
    return obs[PREVIOUS_ACTION].copy()


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_nonfinite_action_raises_before_anything_changes(bad):
    env = DDHLSEnv(task="low-speed/1um_s")
    obs, _ = env.reset(seed=0)
    env.step(_hold(obs))
    before = env.core.plant.state.copy(), env.core.task.copy(), env.core.obs.copy()
    with pytest.raises(PlantInputError):
        env.step(np.array([0.0, bad]))
    after = env.core.plant.state, env.core.task, env.core.obs
    for b, a in zip(before, after, strict=True):
        np.testing.assert_array_equal(b, a)
    with pytest.raises(ValueError):
        env.step(np.zeros(3))
    with pytest.raises(ValueError):
        env.step("go")


def test_out_of_range_action_equals_the_bound():
    a, b = DDHLSEnv(task="low-speed/1um_s"), DDHLSEnv(task="low-speed/1um_s")
    a.reset(seed=4)
    b.reset(seed=4)
    for _ in range(30):
        ra = a.step(np.array([3.0, -9.0]))
        rb = b.step(np.array([1.0, -1.0]))
        np.testing.assert_array_equal(ra[0], rb[0])
        assert ra[1] == rb[1]
        if ra[2] or ra[3]:
            break


def test_termination_penalty_and_step_after_end_raises():
    env = DDHLSEnv(task="low-speed/1um_s")
    env.reset(seed=0)
    total, steps = 0.0, 0
    while True:
        _, r, term, trunc, info = env.step(np.array([1.0, -1.0]))  # drive the table away
        total += r
        steps += 1
        if term or trunc:
            break
    assert term and not trunc
    assert info["episode_metrics"]["terminated"] and info["episode_metrics"]["termination_reason"]
    # the penalty equals the worst possible reward of every remaining step: continuing can only score
    # better, so ending early never pays
    remaining = env.core.task[0, T_EPISODE] - steps
    assert info["reward_terms"]["termination"] == pytest.approx(env.core.weights.min_step_reward * remaining)
    assert remaining > 0 and total < env.core.weights.min_step_reward * remaining
    with pytest.raises(ResetNeededError):
        env.step(np.zeros(2))


def test_truncation_only_at_the_end_of_the_reference():
    env = DDHLSEnv(reference={"kind": "constant", "velocity_m_s": 1e-6, "duration_s": 0.3, "ramp_s": 0.1})
    obs, _ = env.reset(seed=0)
    for k in range(300):
        obs, _, term, trunc, info = env.step(_hold(obs))
        assert not term
        assert trunc == (k == 299)
    assert set(info["episode_metrics"]) >= {"rms_error_nm", "max_abs_error_nm", "mean_abs_error_nm",
                                            "p95_abs_error_nm", "terminated"}


def test_documented_worst_step_reward():
    """The docstring's bound: −(100 + 0.5·1e-3·2 + 0.5·1e-2·8) = −100.041."""
    assert DDHLSEnv().core.weights.min_step_reward == pytest.approx(-100.041)
    assert "−100.041" in DDHLSEnv.__doc__


def test_reward_is_the_sum_of_its_terms_and_info_matches_obs():
    env = DDHLSEnv()
    obs, _ = env.reset(seed=2)
    rng = np.random.default_rng(0)
    for _ in range(200):
        action = _hold(obs) + rng.normal(0, 0.01, 2)
        obs, r, term, trunc, info = env.step(action)
        terms = info["reward_terms"]
        assert r == terms["tracking"] + terms["effort"] + terms["rate"] + terms["termination"]
        assert env.core.weights.min_step_reward - 1e-9 <= r - terms["termination"] <= 0.0
        assert obs[Obs.TABLE_ERROR] == np.float32(info["measured_tracking_error_m"] / ERROR_SCALE_M)
        assert obs in env.observation_space
        if term or trunc:
            obs, _ = env.reset()


def test_observation_keeps_nanometre_detail_in_float32():
    env = DDHLSEnv(task="low-speed/100nm_s")
    obs, info = env.reset(seed=0)
    for _ in range(50):
        obs, _, _, _, info = env.step(_hold(obs))
    err_nm = info["measured_tracking_error_m"] * 1e9
    obs_nm = float(obs[Obs.TABLE_ERROR]) * ERROR_SCALE_M * 1e9
    assert abs(obs_nm - err_nm) < 1e-4  # < 0.1 pm lost to float32


def test_pickle_mid_episode_continues_identically():
    env = gym.make(ID, task="low-speed/1um_s", limits={"max_error_m": 1.0})
    obs, _ = env.reset(seed=5)
    for _ in range(100):
        obs, *_ = env.step(_hold(obs))
    clone = pickle.loads(pickle.dumps(env))
    rng = np.random.default_rng(3)
    for _ in range(200):
        a = _hold(obs) + rng.normal(0.0, 0.01, 2).astype(np.float32)  # varying actions must reach both
        r1 = env.step(a)
        r2 = clone.step(a)
        np.testing.assert_array_equal(r1[0], r2[0])
        assert r1[1] == r2[1]
        obs = r1[0]
    fresh = gym.make(ID, task="low-speed/1um_s", limits={"max_error_m": 1.0})
    fresh.reset(seed=5)
    assert not np.array_equal(fresh.step(_hold(obs))[0], r1[0])  # anti-test: the actions mattered


def test_single_drive_ignores_the_nut_command():
    a, b = DDHLSEnv(drive_mode="single", task="low-speed/1um_s"), DDHLSEnv(drive_mode="single",
                                                                           task="low-speed/1um_s")
    a.reset(seed=0)
    b.reset(seed=0)
    for _ in range(20):
        # everything but the previous (clipped) commands, which differ in the ignored nut entry
        np.testing.assert_array_equal(a.step(np.array([0.01, 0.9]))[0][:Obs.PREVIOUS_ACTION_SCREW],
                                      b.step(np.array([0.01, -0.4]))[0][:Obs.PREVIOUS_ACTION_SCREW])
    assert a.core.plant.state[0, L.S_OMEGA_N] == 0.0  # the nut never turns


def test_control_period_kwarg_scales_substeps_and_time():
    env = DDHLSEnv(task="low-speed/1um_s", control_period_s=2e-3)
    obs, _ = env.reset(seed=0)
    assert env.core.plant.params_list[0].integrator.substeps == 16
    _, _, _, _, info = env.step(_hold(obs))
    assert info["time_s"] == 2e-3
    assert env.core.task[0, T_EPISODE] == 1500  # a 3 s case at 2 ms
