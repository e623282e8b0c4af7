"""``BatchedVecEnv`` reproduces SB3's ``DummyVecEnv`` over single envs, bit for bit, through autoresets."""

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode
from stable_baselines3 import PPO
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.vec_env import VecNormalize

import ddhls_gym  # noqa: F401
from ddhls_gym.agents.vec_env import BatchedVecEnv, make_batched_vec_env, make_vector_env
from ddhls_gym.envs.residual.base import null_action
from ddhls_gym.errors import ConfigError
from ddhls_gym.task.observation import PREVIOUS_ACTION

RESIDUAL = "ddhls_gym/DDHLSResidual-v2"
PLAIN = "ddhls_gym/DDHLS-v2"
#: Short random-task episodes under domain randomisation, with an error limit that a random residual reaches:
#: episodes end both by termination and by truncation within the test's steps.
RESIDUAL_KWARGS = {"task": "random", "episode_s": 0.04, "randomize": True, "residual_action": "harmonic_phased",
                   "observe_bias_speed": True, "residual_scale": 0.3, "limits": {"max_error_m": 2e-7}}


def _pair(env_id, n, seed, kwargs):
    dummy = make_vec_env(env_id, n_envs=n, seed=seed, env_kwargs=kwargs)
    batched = make_batched_vec_env(env_id, n, seed=seed, env_kwargs=kwargs)
    return dummy, batched


def _run_both(dummy, batched, policy, steps):
    """Step both on the actions ``policy(obs)``; assert every output equal; return (terminated, truncated) counts."""
    o1 = dummy.reset()
    assert np.array_equal(o1, batched.reset())
    ends = [0, 0]
    for _ in range(steps):
        a = policy(o1)
        o1, r1, d1, i1 = dummy.step(a)
        o2, r2, d2, i2 = batched.step(a)
        assert o1.dtype == o2.dtype and r1.dtype == r2.dtype and d1.dtype == d2.dtype
        assert np.array_equal(o1, o2) and np.array_equal(r1, r2) and np.array_equal(d1, d2)
        for a_info, b_info in zip(i1, i2, strict=True):
            assert a_info["TimeLimit.truncated"] == b_info["TimeLimit.truncated"]
            assert ("terminal_observation" in a_info) == ("terminal_observation" in b_info)
            if "terminal_observation" in a_info:
                assert np.array_equal(a_info["terminal_observation"], b_info["terminal_observation"])
                assert a_info["episode"]["r"] == b_info["episode"]["r"]
                assert a_info["episode"]["l"] == b_info["episode"]["l"]
                ends[int(a_info["TimeLimit.truncated"])] += 1
    return ends


def _random(rng, n, size, scale=1.3):  # beyond the action bounds: saturated alike
    return lambda obs: rng.uniform(-scale, scale, (n, size)).astype(np.float32)


def _hold(rng):  # the previous command plus noise: episodes end by the time limit and by the error limit
    return lambda obs: (obs[:, PREVIOUS_ACTION] + rng.normal(0, 0.002, (len(obs), 2))).astype(np.float32)


@pytest.mark.parametrize("env_id, kwargs", [
    (RESIDUAL, RESIDUAL_KWARGS), (PLAIN, {"task": "random", "episode_s": 0.04, "randomize": True})])
def test_batched_vec_env_equals_dummy_vec_env_through_autoresets(env_id, kwargs):
    n = 4
    rng = np.random.default_rng(3)
    policy = _random(rng, n, 8) if env_id == RESIDUAL else _hold(rng)
    dummy, batched = _pair(env_id, n, 11, kwargs)
    terminated, truncated = _run_both(dummy, batched, policy, 130)
    assert terminated >= 1 and truncated >= 1  # both kinds of episode end happened


def test_batched_vec_env_equals_dummy_vec_env_under_vec_normalize_with_reseeding():
    n = 3
    dummy, batched = _pair(RESIDUAL, n, 5, RESIDUAL_KWARGS)
    dummy, batched = VecNormalize(dummy, gamma=0.995), VecNormalize(batched, gamma=0.995)
    rng = np.random.default_rng(1)
    for seed in (5, None, 9):  # a seeded reset, a reset continuing the generators, another seed
        if seed is not None:
            dummy.seed(seed)
            batched.seed(seed)
        _run_both(dummy, batched, _random(rng, n, 8, 1.0), 60)
        assert np.array_equal(dummy.obs_rms.mean, batched.obs_rms.mean)
        assert np.array_equal(dummy.ret_rms.var, batched.ret_rms.var)


def test_ppo_trained_on_the_batched_env_equals_ppo_trained_on_dummy_vec_env():
    kwargs = {**RESIDUAL_KWARGS, "residual_scale": 0.01, "limits": {"max_error_m": 1e-5}}
    params = []
    for venv in _pair(RESIDUAL, 2, 0, kwargs):
        model = PPO("MlpPolicy", VecNormalize(venv), n_steps=64, batch_size=64, n_epochs=2, seed=0, device="cpu",
                    policy_kwargs={"net_arch": [16, 16]})
        model.learn(256)
        params.append({k: v.clone() for k, v in model.policy.state_dict().items()})
    assert all(bool((params[0][k] == params[1][k]).all()) for k in params[0])


def test_pendulum_through_a_sync_vector_env_equals_dummy_vec_env():
    dummy, batched = _pair("Pendulum-v1", 3, 2, None)
    rng = np.random.default_rng(0)
    _, truncated = _run_both(dummy, batched, _random(rng, 3, 1, 2.5), 210)
    assert truncated == 3  # Pendulum's 200-step limit


def test_fixed_reset_seeds_and_options_replay_the_same_episodes():
    options = [{"task": "low-speed/1um_s"}, {"task": "low-speed/100nm_s"}]
    venv = BatchedVecEnv(make_vector_env(RESIDUAL, 2, {"episode_s": 0.05, "bias_rad_s": 21.0}),
                         reset_options=options, reset_seeds=[4, 9])
    zero = np.zeros((2, 2), np.float32)

    def run() -> np.ndarray:
        return np.stack([venv.reset()] + [venv.step(zero)[0] for _ in range(5)])

    first = run()
    assert np.array_equal(run(), first)  # the same seeds and options at every reset: the same episodes
    singles = [gym.make(RESIDUAL, episode_s=0.05, bias_rad_s=21.0) for _ in options]
    for i, (env, s, o) in enumerate(zip(singles, (4, 9), options, strict=True)):
        expected = [env.reset(seed=s, options=o)[0]] + [env.step(zero[0])[0] for _ in range(5)]
        assert np.array_equal(first[:, i], np.stack(expected))
    venv.seed(5)  # an explicit seed overrides the fixed ones for one reset (other sensor noise)
    assert not np.array_equal(run(), first)
    assert np.array_equal(run(), first)
    assert venv.get_attr("num_envs") == [2, 2]
    assert venv.env_is_wrapped(gym.Wrapper) == [False, False]


def test_bad_inputs_are_config_errors():
    with pytest.raises(ConfigError, match="SAME_STEP"):
        BatchedVecEnv(gym.make_vec(PLAIN, num_envs=2, vectorization_mode="vector_entry_point"))
    with pytest.raises(ConfigError, match="reset_options"):
        BatchedVecEnv(make_vector_env(PLAIN, 2), reset_options=[{}])
    with pytest.raises(ConfigError, match="VectorEnv"):
        BatchedVecEnv([])
    with pytest.raises(ConfigError, match="reset_seeds"):
        BatchedVecEnv(make_vector_env(PLAIN, 2), reset_seeds=[1, 2, 3])
    with pytest.raises(ConfigError, match="autoreset_mode"):
        gym.make_vec(PLAIN, num_envs=2, vectorization_mode="vector_entry_point", autoreset_mode="disabled")


def test_same_step_mode_reports_final_observations_and_starts_the_next_episode():
    n = 3
    venv = gym.make_vec(RESIDUAL, num_envs=n, vectorization_mode="vector_entry_point",
                        autoreset_mode=AutoresetMode.SAME_STEP, episode_s=0.01, residual_action="harmonic_phased")
    nxt = gym.make_vec(RESIDUAL, num_envs=n, vectorization_mode="vector_entry_point", episode_s=0.01,
                       residual_action="harmonic_phased")
    assert venv.metadata["autoreset_mode"] is AutoresetMode.SAME_STEP
    a = np.tile(null_action("harmonic_phased"), (n, 1))
    o_same, _ = venv.reset(seed=1)
    o_next, _ = nxt.reset(seed=1)
    assert np.array_equal(o_same, o_next)
    for _ in range(10):  # 10 periods: the episodes end at the last
        o_same, r_same, _, tr, info = venv.step(a)
        o_next, r_next, _, tr_n, _ = nxt.step(a)
        assert np.array_equal(r_same, r_next)
    assert tr.all() and tr_n.all() and info["_final_obs"].all()
    assert np.array_equal(np.stack(list(info["final_obs"])), o_next)  # the final observation, as NEXT_STEP's
    o_next, *_ = nxt.step(a)  # NEXT_STEP resets now: the same first observation SAME_STEP returned already
    assert np.array_equal(o_same, o_next)
    assert "episode_metrics" in info and info["final_info"]["_episode_metrics"].all()
