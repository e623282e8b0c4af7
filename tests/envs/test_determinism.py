"""Seeded determinism: bit-identical across envs and processes, a golden trajectory, and anti-tests."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from ddhls_gym.physics import layout as L
from ddhls_gym.task.observation import N_OBS

from .rollout import PREVIOUS_ACTION, digest, obs_digest, rollout

DATA = Path(__file__).resolve().parents[1] / "data"
ENV_IDS = ("ddhls_gym/DDHLS-v1", "ddhls_gym/DDHLS-v2")


def _golden_path(env_id: str) -> Path:
    return DATA / f"golden_{env_id.split('/')[1]}.json"


def test_same_seed_is_bit_identical_and_another_seed_differs():
    a, b, c = rollout(7), rollout(7), rollout(8)
    for key in a:
        np.testing.assert_array_equal(a[key], b[key])
    assert sum(bool(f[0] or f[1]) for f in a["flags"]) >= 2  # the rollout crossed episode boundaries
    assert not np.array_equal(a["obs"], c["obs"])


def test_bit_identical_across_processes():
    root = Path(__file__).resolve().parents[2]
    out = subprocess.run([sys.executable, "-m", "tests.envs.rollout", "7"], capture_output=True, text=True,
                         check=True, cwd=root).stdout.strip()
    assert out == digest(rollout(7))


def test_global_numpy_rng_is_not_used():
    np.random.seed(1)  # noqa: NPY002  (the point: the global RNG must not matter)
    a = rollout(3, steps=100)
    np.random.seed(2)  # noqa: NPY002
    b = rollout(3, steps=100)
    np.testing.assert_array_equal(a["obs"], b["obs"])


def test_env_steps_with_the_installed_plant_kernel():
    """The env's compiled step embeds the plant kernel, and numba's cache does not notice when a called
    function changes: a stale ``env_step`` would keep an old kernel. The env must move exactly as
    ``Plant.step`` (which calls the kernel itself) moves a copy of its plant."""
    import copy

    import gymnasium as gym

    env = gym.make("ddhls_gym/DDHLS-v1", task="low-speed/1um_s")
    obs, _ = env.reset(seed=5)
    hold = obs[PREVIOUS_ACTION].copy()  # the steady commands
    core = env.unwrapped.core
    twin = copy.deepcopy(core.plant)
    for k in range(50):
        env.step(hold + np.float32(0.002 * np.sin(0.3 * k)))
        twin.step(core.plant.inputs[:, L.U_SCREW:L.U_NUT + 1].copy())  # the action as the env applied it
        np.testing.assert_array_equal(core.plant.state, twin.state)
        np.testing.assert_array_equal(core.plant.outputs, twin.outputs)
    env.close()


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_matches_the_golden_trajectory_of_this_env_version(env_id):
    """Regenerate with ``python -m tests.envs.test_determinism ENV_ID`` only when bumping that env's version.

    The file stores every ``stride``-th observation and reward (compared to a tolerance, so a failure shows
    where and by how much) and ``obs_sha256``, the SHA-256 of *all* float32 observations of the rollout
    (see :func:`tests.envs.rollout.obs_digest`), which must match bit for bit. Rewards are float64 and only
    compared to a tolerance: they are not part of the digest.
    """
    golden = json.loads(_golden_path(env_id).read_text())
    assert golden["env"] == env_id
    data = rollout(golden["seed"], steps=golden["steps"], env_id=env_id)
    np.testing.assert_allclose(data["obs"][:: golden["stride"]], np.array(golden["obs"], dtype=np.float32),
                               rtol=1e-6, atol=1e-6)
    np.testing.assert_allclose(data["reward"][:: golden["stride"]], golden["reward"], rtol=1e-9, atol=1e-12)
    assert data["obs"].dtype == np.float32 and data["obs"].shape[1] == N_OBS
    assert obs_digest(data) == golden["obs_sha256"]


def _write_golden(env_id: str) -> None:
    seed, steps, stride = 11, 600, 25
    data = rollout(seed, steps=steps, env_id=env_id)
    _golden_path(env_id).write_text(json.dumps({"env": env_id, "seed": seed, "steps": steps, "stride": stride,
                                  "obs": data["obs"][::stride].tolist(),
                                  "reward": data["reward"][::stride].tolist(), "obs_sha256": obs_digest(data)},
                                 indent=1))


if __name__ == "__main__":
    _write_golden(sys.argv[1])
