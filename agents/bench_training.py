"""Training throughput for ``ddhls-gym bench``: PPO on ``DDHLSResidual-v2`` beside PPO on Pendulum-v1.

Both runs use the shipped PPO configuration (``agents/configs/ppo.yaml``: the same number of envs,
rollout length, batch, epochs, network and ``VecNormalize``) with torch on one thread; the residual
env runs its training distribution (random task, default domain randomisation). The figure is
environment steps per second of ``model.learn`` (collection and updates) after a warm-up ``learn``
that builds everything; the two envs alternate, repeat by repeat, and the ratio is the median of
the paired ratios.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

__all__ = ["ppo_training_rates"]


def _model(env_id: str, env_kwargs: dict[str, Any]) -> tuple[Any, Any, int]:
    import torch
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import VecNormalize

    import ddhls_gym  # noqa: F401
    from ddhls_gym.agents.algorithms import build_model
    from ddhls_gym.agents.config import load_config

    torch.set_num_threads(1)
    config = load_config(algo="ppo")
    venv = VecNormalize(make_vec_env(env_id, n_envs=config.n_envs, seed=0, env_kwargs=env_kwargs),
                        gamma=float(config.hyperparams.get("gamma", 0.99)), **config.normalize)
    model = build_model(config, venv, seed=0)
    rollout = config.n_envs * int(config.hyperparams.get("n_steps", 2048))
    model.learn(rollout)  # warm-up
    return model, venv, rollout


def _time_learn(model: Any, steps: int) -> float:
    t0 = time.perf_counter()
    model.learn(steps, reset_num_timesteps=False)
    return steps / (time.perf_counter() - t0)


def ppo_training_rates(quick: bool = False, env_id: str = "ddhls_gym/DDHLSResidual-v2") -> dict[str, float]:
    """``ppo_train_steps_per_s`` (on ``env_id``), ``pendulum_ppo_train_steps_per_s`` and their ratio.

    The two are measured in alternation (residual, Pendulum, residual, ...), so a load spike on a
    shared machine hits both; the ratio is the median of the paired ratios.
    """
    from ddhls_gym.agents.config import load_config

    config = load_config(algo="ppo")
    steps, repeats = (4000, 1) if quick else (16000, 5)
    residual, r_venv, rollout = _model(env_id, config.env_kwargs_resolved())
    pendulum, p_venv, _ = _model("Pendulum-v1", {})
    steps = max(rollout, steps // rollout * rollout)
    pairs = [(_time_learn(residual, steps), _time_learn(pendulum, steps)) for _ in range(repeats)]
    r_venv.close()
    p_venv.close()
    return {"ppo_train_steps_per_s": float(np.median([a for a, _ in pairs])),
            "pendulum_ppo_train_steps_per_s": float(np.median([b for _, b in pairs])),
            "ppo_train_vs_pendulum": float(np.median([a / b for a, b in pairs]))}
