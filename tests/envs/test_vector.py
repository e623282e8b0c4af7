"""The batched vector entry point reproduces N single envs; sync and async vectorisation work."""

import gymnasium as gym
import numpy as np
import pytest

import ddhls_gym  # noqa: F401
from ddhls_gym.errors import PlantInputError
from ddhls_gym.task.metrics import METRIC_KEYS, tracking_metrics
from ddhls_gym.task.observation import N_OBS, PREVIOUS_ACTION

from .rollout import assert_vector_matches_singles

ID = "ddhls_gym/DDHLS-v2"


@pytest.mark.parametrize("drive_mode, extra", [
    ("dual", {"randomize": True}), ("single", {"randomize": True}),
    ("dual", {}),  # one plant for all: sub-envs that end together share one start (copied in one assignment)
    ("dual", {"bias_schedule": [[0.0, 6.3], [0.05, 12.0]]}),
])
def test_vector_entry_point_matches_single_envs_through_autoresets(drive_mode, extra):
    def policy(rng, obs_s):
        return np.stack([o[PREVIOUS_ACTION] for o in obs_s]) + rng.normal(0, 0.002, (len(obs_s), 2))

    def check(i, info_v, info, ended):
        assert info["time_s"] == info_v["time_s"][i]
        if ended:
            assert info_v["_episode_metrics"][i]
            assert info_v["episode_metrics"]["rms_error_nm"][i] == info["episode_metrics"]["rms_error_nm"]

    n = 5
    kwargs = {"episode_s": 0.15, "drive_mode": drive_mode, **extra}
    ends = assert_vector_matches_singles(ID, n, 21, kwargs, 400, policy, check)
    assert ends >= n  # every sub-env crossed an episode boundary


@pytest.mark.parametrize("mode", ["sync", "async"])
def test_sync_and_async_vectorisation(mode):
    venv = gym.make_vec(ID, num_envs=2, vectorization_mode=mode, task="low-speed/1um_s")
    obs, _ = venv.reset(seed=0)
    for _ in range(10):
        obs, rew, _, _, _ = venv.step(obs[:, PREVIOUS_ACTION])
    assert obs.shape == (2, N_OBS) and np.all(np.isfinite(rew))
    venv.close()


def test_vector_bad_actions_raise():
    venv = gym.make_vec(ID, num_envs=3, vectorization_mode="vector_entry_point")
    venv.reset(seed=0)
    with pytest.raises(PlantInputError):
        venv.step(np.zeros((2, 2)))
    actions = np.zeros((3, 2))
    actions[2, 1] = np.nan
    state = venv.unwrapped.core.plant.state.copy() if hasattr(venv, "unwrapped") else None
    with pytest.raises(PlantInputError, match="env 2"):
        venv.step(actions)
    if state is not None:
        np.testing.assert_array_equal(state, venv.unwrapped.core.plant.state)


@pytest.mark.parametrize("spread", [0.0, 0.05])
def test_episode_metrics_of_a_step_are_per_sub_env_arrays_with_zero_where_none_ended(spread):
    """Each column equals the sub-envs' own ``episode_metrics``: when all end at once (zero actions) and when
    some run on (small random actions end episodes at different steps), which changes the columns' dtypes."""
    n = 64
    venv = gym.make_vec(ID, num_envs=n, vectorization_mode="vector_entry_point", task="random")
    venv.reset(seed=0)
    core = venv.unwrapped.core
    rng = np.random.default_rng(0)
    steps_with_ends, partial = 0, 0
    for _ in range(120):
        _, _, term, trunc, info = venv.step(rng.uniform(-spread, spread, (n, 2)))
        done = term | trunc
        if not done.any():
            continue
        steps_with_ends += 1
        partial += not done.all()
        metrics = [core.episode_metrics(i) if done[i] else None for i in range(n)]
        for i in np.flatnonzero(done):  # the settling window's rule, against the metrics' own function
            k = metrics[i]["steps"]
            window = core.refs[i, min(core.settle_steps + 1, k):k + 1, 3]
            assert {key: metrics[i][key] for key in METRIC_KEYS} == tracking_metrics(window)
        for key, column in info["episode_metrics"].items():
            default = "" if key == "termination_reason" else 0
            expected = np.array([m[key] if m else default for m in metrics])
            assert column.dtype == expected.dtype and np.array_equal(column, expected), key
    assert steps_with_ends >= 2  # these actions end episodes on the error limit within a few dozen steps
    assert (partial > 0) == (spread > 0)


def test_batched_refills_give_every_page_the_whole_sample():
    """Pages refilled together (compiled kinds in one call, a CSV one by one) hold one whole ``sample``."""
    from pathlib import Path

    from ddhls_gym.envs.core import RewardWeights, TaskBatch, TaskLimits
    from ddhls_gym.physics import PlantParams
    from ddhls_gym.task.references import ConstantFeed, CsvReference, Sinusoid, Staircase

    params = PlantParams()
    csv = Path(__file__).resolve().parents[2] / "docs" / "examples" / "unseen_reference.csv"
    references = [ConstantFeed(1e-6, duration_s=1.3, ramp_s=0.2), Sinusoid(1e-6, 2.0, duration_s=0.7),
                  Staircase(30e-9, 0.1, duration_s=1.0), CsvReference(str(csv))]
    core = TaskBatch(len(references), "dual", params, TaskLimits(max_error_m=1.0), RewardWeights())  # open loop
    for i, ref in enumerate(references):
        core.reset_env(i, ref, params, bias_rad_s=2 * np.pi, oil_temperature_c=None, table_force_n=0.0,
                       noise_key=i)
    from ddhls_gym.envs.core import T_ACTIVE, T_TERMINATED, T_TRUNCATED

    hold = core.obs[:, PREVIOUS_ACTION].astype(np.float64)  # the start's torques
    while core.task[:, T_ACTIVE].any():
        core.step(hold)
        core.task[(core.task[:, T_TERMINATED] != 0) | (core.task[:, T_TRUNCATED] != 0), T_ACTIVE] = 0.0
    assert (core.task[:, T_TRUNCATED] == 1.0).all()  # every episode ran to its end
    dt = core.dt
    for i, ref in enumerate(references):
        filled = int(core.filled[i])
        assert filled == core.needed[i]  # every row the episode reads was filled
        x, v, a = ref.sample(dt, filled)
        np.testing.assert_array_equal(core.refs[i, :filled, :3], np.stack([x, v, a], axis=1))
