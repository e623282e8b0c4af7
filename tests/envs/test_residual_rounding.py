"""A base whose output stage rounds its command by error feedback rounds the total command, residual included.

``aaca-cc-afc-ef`` sends commands on the drive's torque grid, their rounding error fed back (noise shaping). A
residual added after that stage would leave the sum off the grid, and the drive's own rounding would undo the
shaping; so the residual env rounds base plus residual through the stage. A zero residual is the base alone,
bit for bit.
"""

from __future__ import annotations

import itertools

import gymnasium as gym
import numpy as np
import pytest

from ddhls_gym.studies.evaluate import design_plant, evaluate_cases
from ddhls_gym.task.command_rounding import CommandRounding
from ddhls_gym.task.controllers import controller_factory
from ddhls_gym.task.observation import PREVIOUS_ACTION

from .test_residual_vector_fused import policy, run_against_singles

BASE = "aaca-cc-afc-ef"


def _episode(env, actions):
    env.reset(seed=1)
    for a in actions:
        _, _, term, trunc, info = env.step(a)
        if term or trunc:
            return info["episode_metrics"]
    raise AssertionError("the episode did not end")


@pytest.mark.parametrize("version", [2, 3])
def test_a_zero_residual_on_the_rounded_stack_is_its_evaluation_bit_for_bit(version):
    case = "micro-step/10nm"
    env = gym.make(f"ddhls_gym/DDHLSResidual-v{version}", task=case, base_controller=BASE, info_level="minimal")
    assert env.unwrapped.base.rounding is not None
    metrics = _episode(env, itertools.repeat(np.zeros(2, np.float32)))
    (run,) = evaluate_cases(controller_factory(BASE, design_plant(None, version)), [case], [1], version=version)
    assert metrics == run.metrics


def test_the_total_command_is_on_the_drive_grid_and_its_error_is_shaped():
    env = gym.make("ddhls_gym/DDHLSResidual-v2", task="low-speed/1um_s", base_controller=BASE, residual_scale=0.003)
    obs, _ = env.reset(seed=0)
    rounding = CommandRounding(env.unwrapped.base.params)
    q, peak = rounding.steps[0], rounding.peak[0]
    rng = np.random.default_rng(0)
    wanted, sent = [], []
    for _ in range(400):
        obs, _, term, trunc, info = env.step(rng.uniform(-1, 1, 2).astype(np.float32))
        assert not (term or trunc)
        wanted.append(info["base_action"].astype(np.float64) + 0.003 * info["residual_action"])
        sent.append(obs[PREVIOUS_ACTION].astype(np.float64))
    wanted_n_m, sent_n_m = np.array(wanted) * peak, np.array(sent) * peak
    # on the grid (to float32's rounding of the normalised command), though the residual is not a multiple of q
    assert np.max(np.abs(sent_n_m / q - np.round(sent_n_m / q))) < 1e-3
    assert np.max(np.abs(wanted_n_m / q - np.round(wanted_n_m / q))) > 0.3
    # the running sum of the realised error stays within half a step: the error is shaped, not left to walk
    assert np.max(np.abs(np.cumsum(sent_n_m - wanted_n_m, axis=0))) <= 0.5 * q * (1 + 1e-3)


@pytest.mark.parametrize("version", [2, 3])
def test_the_vector_env_rounds_as_single_envs_bit_for_bit(version):
    n = 3
    kwargs = {"task": "random", "episode_s": 0.04, "base_controller": BASE, "residual_scale": 0.003}
    env_id = f"ddhls_gym/DDHLSResidual-v{version}"
    assert run_against_singles(kwargs, n, 90, policy("torque", np.float32, n), env_id=env_id) >= n


def test_a_pickled_training_env_on_the_stack_goes_on_as_the_original_bit_for_bit():
    """The trainer's resumable state pickles its envs: a registered stack's factory and controllers included."""
    import pickle

    from ddhls_gym.agents.vec_env import make_batched_vec_env

    kwargs = {"task": "random", "episode_s": 0.05, "base_controller": BASE, "residual_scale": 0.002}
    venv = make_batched_vec_env("ddhls_gym/DDHLSResidual-v3", 3, seed=0, env_kwargs=kwargs)
    venv.reset()
    rng = np.random.default_rng(0)
    for _ in range(20):
        venv.step(rng.uniform(-1, 1, (3, 2)).astype(np.float32))
    copy = pickle.loads(pickle.dumps(venv))
    for a in rng.uniform(-1, 1, (60, 3, 2)).astype(np.float32):  # past the episodes' end (50 steps)
        assert np.array_equal(venv.step(a)[0], copy.step(a)[0])
