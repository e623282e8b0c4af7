"""Training throughput for ``ddhls-gym bench``: PPO on ``DDHLSResidual-v0`` beside PPO on Pendulum-v1.

Both runs use the shipped PPO configuration (``agents/configs/ppo.yaml``: the same number of envs,
rollout length, batch, epochs, network and ``VecNormalize``) with torch on one thread; the residual
env runs its training distribution (random task, default domain randomisation). The figure is
environment steps per second of ``model.learn`` (collection and updates), the median over repeats
after a warm-up ``learn`` that builds everything.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

__all__ = ["ppo_training_rates"]


def _rate(env_id: str, env_kwargs: dict[str, Any], steps: int, repeats: int) -> float:
    import torch
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import VecNormalize

    import ddhls_gym  # noqa: F401
    from agents.algorithms import build_model
    from agents.config import load_config

    torch.set_num_threads(1)
    config = load_config(algo="ppo")
    venv = VecNormalize(make_vec_env(env_id, n_envs=config.n_envs, seed=0, env_kwargs=env_kwargs),
                        gamma=float(config.hyperparams.get("gamma", 0.99)), **config.normalize)
    model = build_model(config, venv, seed=0)
    rollout = config.n_envs * int(config.hyperparams.get("n_steps", 2048))
    steps = max(rollout, steps // rollout * rollout)
    model.learn(rollout)  # warm-up
    rates = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        model.learn(steps, reset_num_timesteps=False)
        rates.append(steps / (time.perf_counter() - t0))
    venv.close()
    return float(np.median(rates))


def ppo_training_rates(quick: bool = False) -> dict[str, float]:
    """``ppo_train_steps_per_s`` (DDHLSResidual-v0) and ``pendulum_ppo_train_steps_per_s``."""
    from agents.config import load_config

    config = load_config(algo="ppo")
    steps, repeats = (4000, 1) if quick else (24000, 3)
    residual = _rate("ddhls_gym/DDHLSResidual-v0", config.env_kwargs_resolved(), steps, repeats)
    pendulum = _rate("Pendulum-v1", {}, steps, repeats)
    return {"ppo_train_steps_per_s": residual, "pendulum_ppo_train_steps_per_s": pendulum,
            "ppo_train_vs_pendulum": residual / pendulum}
