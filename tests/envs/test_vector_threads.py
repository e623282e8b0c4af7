"""``num_threads``: the vector env's step shared among numba's threads gives the bits of one thread."""

import gymnasium as gym
import numba
import numpy as np
import pytest

import ddhls_gym  # noqa: F401
from ddhls_gym.errors import ConfigError, PlantInputError
from ddhls_gym.task.observation import PREVIOUS_ACTION

needs_two = pytest.mark.skipif(numba.config.NUMBA_NUM_THREADS < 2, reason="numba has one thread here")


def _flat(tree, prefix=""):
    """``{"a/b": array}`` for a nested info dict."""
    out = {}
    for key, value in tree.items():
        if isinstance(value, dict):
            out.update(_flat(value, f"{prefix}{key}/"))
        else:
            out[prefix + key] = np.asarray(value)
    return out


def _rollout(env_id, kwargs, threads, steps=240, n=24):
    venv = gym.make_vec(env_id, num_envs=n, vectorization_mode="vector_entry_point", num_threads=threads, **kwargs)
    obs, _ = venv.reset(seed=7)
    rng = np.random.default_rng(3)
    record, ends = [], 0
    for _ in range(steps):
        if env_id.startswith("ddhls_gym/DDHLSResidual"):
            action = rng.uniform(-0.5, 0.5, (n, 2)).astype(np.float32)
        else:  # hold the start's torques, with a little noise (some episodes still end on the error limit)
            action = (obs[:, PREVIOUS_ACTION] + rng.normal(0.0, 0.003, (n, 2))).astype(np.float32)
        obs, reward, terminated, truncated, info = venv.step(action)
        ends += int(terminated.sum() + truncated.sum())
        record.append((obs, reward, terminated, truncated, _flat(info)))
    core = venv.unwrapped.core
    assert core.threads == threads
    return record, core.plant.state.copy(), core.plant.command_queue.copy(), ends


@needs_two
@pytest.mark.parametrize("env_id, kwargs", [
    ("ddhls_gym/DDHLS-v2", {"task": "random", "episode_s": 0.08}),  # compliant drive train, delay queue
    ("ddhls_gym/DDHLS-v1", {"task": "random", "episode_s": 0.08}),  # rigid, no delay
    ("ddhls_gym/DDHLSResidual-v2", {"episode_s": 0.08}),            # AACA inside
])
@pytest.mark.filterwarnings("ignore::DeprecationWarning")
def test_two_threads_give_the_bits_of_one_through_autoresets(env_id, kwargs):
    one, state_one, queue_one, ends = _rollout(env_id, kwargs, 1)
    two, state_two, queue_two, _ = _rollout(env_id, kwargs, 2)
    assert ends >= 24  # every sub-env crossed an episode boundary
    for (o1, r1, te1, tr1, i1), (o2, r2, te2, tr2, i2) in zip(one, two, strict=True):
        np.testing.assert_array_equal(o1, o2)
        np.testing.assert_array_equal(r1, r2)
        np.testing.assert_array_equal(te1, te2)
        np.testing.assert_array_equal(tr1, tr2)
        assert i1.keys() == i2.keys()
        for key in i1:
            np.testing.assert_array_equal(i1[key], i2[key], err_msg=key)
    np.testing.assert_array_equal(state_one, state_two)
    np.testing.assert_array_equal(queue_one, queue_two)


@needs_two
def test_a_bad_action_moves_nothing_with_threads():
    n = 8
    venv = gym.make_vec("ddhls_gym/DDHLS-v2", num_envs=n, vectorization_mode="vector_entry_point", num_threads=2)
    obs, _ = venv.reset(seed=0)
    hold = obs[:, PREVIOUS_ACTION].copy()
    venv.step(hold)
    core = venv.unwrapped.core
    before = [a.copy() for a in (core.plant.state, core.plant.command_queue, core.task, core.obs)]
    bad = hold.copy()
    bad[5, 1] = np.nan
    with pytest.raises(PlantInputError, match="env 5"):
        venv.step(bad)
    for was, now in zip(before, (core.plant.state, core.plant.command_queue, core.task, core.obs), strict=True):
        np.testing.assert_array_equal(was, now)


@pytest.mark.parametrize("bad", [-1, 1.5, True, "2", numba.config.NUMBA_NUM_THREADS + 1])
def test_num_threads_out_of_range_raises_a_config_error_naming_it(bad):
    with pytest.raises(ConfigError, match="num_threads"):
        gym.make_vec("ddhls_gym/DDHLS-v2", num_envs=2, vectorization_mode="vector_entry_point", num_threads=bad)


def test_num_threads_zero_takes_every_thread_and_single_envs_reject_it():
    venv = gym.make_vec("ddhls_gym/DDHLSResidual-v2", num_envs=2, vectorization_mode="vector_entry_point",
                        num_threads=0)
    assert venv.unwrapped.core.threads == numba.config.NUMBA_NUM_THREADS
    with pytest.raises(ConfigError, match="num_threads"):
        gym.make("ddhls_gym/DDHLS-v2", num_threads=2)
