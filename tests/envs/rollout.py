"""A fixed rollout used by the determinism and golden tests (and by the cross-process check)."""

from __future__ import annotations

import hashlib

import gymnasium as gym
import numpy as np

import ddhls_gym  # noqa: F401
from ddhls_gym.task.observation import PREVIOUS_ACTION

ID = "ddhls_gym/DDHLS-v2"


def rollout(seed: int, steps: int = 600, env_id: str = ID, **kwargs) -> dict[str, np.ndarray]:
    """Observations, rewards and flags of a seeded rollout with seeded small random actions and resets."""
    env = gym.make(env_id, randomize=True, episode_s=0.25, **kwargs)
    obs, _ = env.reset(seed=seed)
    rng = np.random.default_rng(seed + 1000)
    out = {"obs": [obs], "reward": [], "flags": [], "time": []}
    for _ in range(steps):
        action = obs[PREVIOUS_ACTION] + rng.normal(0.0, 0.002, 2).astype(np.float32)
        obs, r, term, trunc, info = env.step(action)
        out["obs"].append(obs)
        out["reward"].append(r)
        out["flags"].append((term, trunc))
        out["time"].append(info["time_s"])
        if term or trunc:
            obs, _ = env.reset()
            out["obs"].append(obs)
    return {k: np.array(v) for k, v in out.items()}


def digest(data: dict[str, np.ndarray]) -> str:
    """SHA-256 of the rollout arrays' bytes."""
    h = hashlib.sha256()
    for key in sorted(data):
        h.update(np.ascontiguousarray(data[key]).tobytes())
    return h.hexdigest()


def obs_digest(data: dict[str, np.ndarray]) -> str:
    """SHA-256 of every observation of the rollout (not only the golden file's strided rows), bit for bit.

    Hashed: the ``(rows, 23)`` array of ``data["obs"]`` (reset observations included, in rollout order) as
    little-endian float32, C order, no header: ``sha256(obs.astype("<f4").tobytes())``. Rewards are float64
    sums whose last bits move with harmless rearrangements of the kernel's arithmetic, so they are compared
    to a tolerance instead and are not hashed.
    """
    obs = np.ascontiguousarray(data["obs"], dtype="<f4")
    return hashlib.sha256(obs.tobytes()).hexdigest()


if __name__ == "__main__":  # used by the cross-process test
    import sys

    print(digest(rollout(int(sys.argv[1]))))


def assert_vector_matches_singles(env_id: str, n: int, seed: int, kwargs: dict, steps: int, policy, check=None) -> int:
    """Step the vector entry point and ``n`` single envs (seeded ``seed + i``) side by side.

    ``policy(rng, observations) -> (n, 2)`` actions; ``check(i, info_v, info, ended)`` adds per-step
    assertions on the infos. Autoreset is ``NEXT_STEP``: the step after an episode's end resets that
    sub-env. Asserts identical observations, rewards and flags; returns the number of episode ends.
    """
    venv = gym.make_vec(env_id, num_envs=n, vectorization_mode="vector_entry_point", **kwargs)
    singles = [gym.make(env_id, **kwargs) for _ in range(n)]
    obs_v, _ = venv.reset(seed=seed)
    obs_s = [env.reset(seed=seed + i)[0] for i, env in enumerate(singles)]
    np.testing.assert_array_equal(obs_v, np.stack(obs_s))
    rng = np.random.default_rng(0)
    pending = [False] * n
    ends = 0
    for _ in range(steps):
        actions = policy(rng, obs_s)
        obs_v, rew_v, term_v, trunc_v, info_v = venv.step(actions)
        for i, env in enumerate(singles):
            if pending[i]:  # NEXT_STEP autoreset: this step resets sub-env i
                obs, _ = env.reset()
                rew, term, trunc, info = 0.0, False, False, None
                pending[i] = False
            else:
                obs, rew, term, trunc, info = env.step(actions[i])
            np.testing.assert_array_equal(obs_v[i], obs)
            assert rew_v[i] == rew and term_v[i] == term and trunc_v[i] == trunc
            if term or trunc:
                pending[i] = True
                ends += 1
            if check is not None and info is not None:
                check(i, info_v, info, term or trunc)
            obs_s[i] = obs
    return ends
