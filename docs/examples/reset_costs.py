"""What a reset costs in the training configurations' environments (milliseconds per ``env.reset(seed=s)``).

    python docs/examples/reset_costs.py

``ddhls-gym bench`` measures the reset of ``DDHLS-v2(task="random")``, one plant for every episode.
Training draws a new plant every episode (``randomize=True``), and the residual env also starts AACA;
with ``relative_reward`` (the PPO on AACA+CC config) each reset also replays the episode with the base
controller alone. The residual rows use the shipped configs' own ``env_kwargs`` (``agents/configs``).
This times 100–2 000 seeded resets of each, after one to warm up. About 10 s.
"""

from __future__ import annotations

import time

import gymnasium as gym

import ddhls_gym  # noqa: F401  (registers the IDs)
from ddhls_gym.agents.config import load_config


def reset_ms(env_id: str, resets: int, **kwargs) -> float:
    """Mean wall time of ``resets`` seeded resets [ms]."""
    env = gym.make(env_id, **kwargs)
    env.reset(seed=0)
    start = time.perf_counter()
    for seed in range(1, resets + 1):
        env.reset(seed=seed)
    return (time.perf_counter() - start) / resets * 1e3


def main() -> None:
    """Print the reset cost of each configuration."""
    ppo, ppo_cc = load_config(algo="ppo"), load_config("agents/configs/ppo_cc.yaml")
    rows = [
        ("DDHLS-v2, task='random' (as bench)", "ddhls_gym/DDHLS-v2", 2000, {"task": "random"}),
        ("DDHLS-v2, task='random', randomize=True", "ddhls_gym/DDHLS-v2", 500,
         {"task": "random", "episode_s": 1.0, "randomize": True}),
        ("DDHLSResidual-v2, PPO and SAC configs", ppo.env_id, 200, ppo.env_kwargs_resolved()),
        ("DDHLSResidual-v2, PPO on AACA+CC config", ppo_cc.env_id, 100, ppo_cc.env_kwargs_resolved()),
        ("  the same without relative_reward", ppo_cc.env_id, 200,
         {**ppo_cc.env_kwargs_resolved(), "relative_reward": False}),
    ]
    for label, env_id, resets, kwargs in rows:
        print(f"{label:42s} {reset_ms(env_id, resets, **kwargs):8.3f} ms")


if __name__ == "__main__":
    main()
