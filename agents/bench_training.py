"""Training throughput for ``ddhls-gym bench``: PPO and SAC on ``DDHLSResidual-v2`` beside PPO on Pendulum-v1.

Three trainers, each with torch on one thread and the figure in environment steps per second of
``model.learn`` (collection and updates) after a warm-up ``learn`` that builds everything:

- **single path** (``ppo_train_steps_per_s``): sb3's ``make_vec_env`` (a ``DummyVecEnv`` of single
  envs) with the small-batch PPO configuration ``agents/configs/ppo_small_batch.yaml`` (8 envs, rollout
  4 000, minibatch 500, 10 epochs);
- **vector path** (``ppo_vector_train_steps_per_s``): :class:`~ddhls_gym.agents.vec_env.BatchedVecEnv` on
  the batched entry point with the shipped PPO configuration ``agents/configs/ppo.yaml`` (its
  ``n_envs`` recorded as ``ppo_vector_train_n_envs``); the share of its time spent in the PPO update is
  ``ppo_vector_update_share``;
- **SAC** (``sac_vector_train_steps_per_s``): ``agents/configs/sac.yaml`` through ``BatchedVecEnv``,
  timed after ``learning_starts``; ``sac_updates_per_env_step`` is its replay ratio (gradient steps per
  environment step).

Each PPO trainer also runs, with the same settings and vectorisation, on Pendulum-v1 (whose vector
env is Gymnasium's ``SyncVectorEnv``). The trainers alternate, repeat by repeat, so a load spike on a
shared machine hits all of them; the ratios are medians of the ratios within a repeat.
"""

from __future__ import annotations

import time
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["SMALL_BATCH_CONFIG", "ppo_training_rates"]

#: The single-path PPO configuration (the shipped models' settings before the batched path).
SMALL_BATCH_CONFIG = "ppo_small_batch.yaml"


def _config_path(name: str) -> Path:
    return Path(str(resources.files("ddhls_gym.agents") / "configs" / name))


def _model(env_id: str, env_kwargs: dict[str, Any], config_name: str, vector: bool) -> tuple[Any, Any, int]:
    import torch
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import VecNormalize

    import ddhls_gym  # noqa: F401
    from ddhls_gym.agents.algorithms import build_model
    from ddhls_gym.agents.config import load_config
    from ddhls_gym.agents.vec_env import make_batched_vec_env

    torch.set_num_threads(1)
    config = load_config(_config_path(config_name))
    make = make_batched_vec_env if vector else make_vec_env
    venv = make(env_id, config.n_envs, seed=0, env_kwargs=env_kwargs)
    venv = VecNormalize(venv, gamma=float(config.hyperparams.get("gamma", 0.99)), **config.normalize)
    model = build_model(config, venv, seed=0)
    if config.algo == "ppo":
        rollout = config.n_envs * int(config.hyperparams.get("n_steps", 2048))
        model.learn(rollout)  # warm-up
    else:  # off-policy: past the warm-up of learning_starts, so that every timed step trains
        rollout = config.n_envs * 50
        model.learn(int(config.hyperparams.get("learning_starts", 100)) + rollout)
    return model, venv, rollout


class _UpdateTimer:
    """Accumulates the wall time of a model's ``train`` (the PPO update) while it learns."""

    def __init__(self, model: Any) -> None:
        self.seconds = 0.0
        inner = model.train

        def timed() -> None:
            t0 = time.perf_counter()
            inner()
            self.seconds += time.perf_counter() - t0

        model.train = timed


def _time_learn(model: Any, steps: int, timer: _UpdateTimer | None = None) -> tuple[float, float]:
    """Steps per second of ``learn(steps)`` and the share of that time in the update (0 without ``timer``)."""
    before = timer.seconds if timer is not None else 0.0
    t0 = time.perf_counter()
    model.learn(steps, reset_num_timesteps=False)
    elapsed = time.perf_counter() - t0
    update = (timer.seconds - before) if timer is not None else 0.0
    return steps / elapsed, update / elapsed


def ppo_training_rates(quick: bool = False, env_id: str = "ddhls_gym/DDHLSResidual-v2",
                       sac: bool = True) -> dict[str, float]:
    """The training throughputs and ratios of the module docstring (``sac=False`` leaves SAC out)."""
    from ddhls_gym.agents.config import load_config

    single_cfg = load_config(_config_path(SMALL_BATCH_CONFIG))
    vector_cfg = load_config(_config_path("ppo.yaml"))
    repeats = 1 if quick else 5
    models = {
        "single": _model(env_id, single_cfg.env_kwargs_resolved(), SMALL_BATCH_CONFIG, vector=False),
        "single_pendulum": _model("Pendulum-v1", {}, SMALL_BATCH_CONFIG, vector=False),
        "vector": _model(env_id, vector_cfg.env_kwargs_resolved(), "ppo.yaml", vector=True),
        "vector_pendulum": _model("Pendulum-v1", {}, "ppo.yaml", vector=True),
    }
    timer = _UpdateTimer(models["vector"][0])
    budget = {"single": 4000 if quick else 16000, "vector": 16000 if quick else 96000}
    steps = {k: max(m[2], budget[k.split("_")[0]] // m[2] * m[2]) for k, m in models.items()}
    rounds = []
    for _ in range(repeats):
        rates = {k: _time_learn(m[0], steps[k], timer if k == "vector" else None) for k, m in models.items()}
        rounds.append(rates)
    for _, venv, _ in models.values():
        venv.close()

    def median(key: str, index: int = 0) -> float:
        return float(np.median([r[key][index] for r in rounds]))

    def ratio(a: str, b: str) -> float:
        return float(np.median([r[a][0] / r[b][0] for r in rounds]))

    out = {"ppo_train_steps_per_s": median("single"), "pendulum_ppo_train_steps_per_s": median("single_pendulum"),
           "ppo_train_vs_pendulum": ratio("single", "single_pendulum"),
           "ppo_vector_train_steps_per_s": median("vector"), "ppo_vector_train_n_envs": float(vector_cfg.n_envs),
           "pendulum_ppo_vector_train_steps_per_s": median("vector_pendulum"),
           "ppo_vector_train_vs_pendulum": ratio("vector", "vector_pendulum"),
           "ppo_vector_train_vs_single": ratio("vector", "single"),
           "ppo_vector_update_share": median("vector", 1)}
    if sac:
        sac_cfg = load_config(_config_path("sac.yaml"))
        model, venv, rollout = _model(env_id, sac_cfg.env_kwargs_resolved(), "sac.yaml", vector=True)
        sac_steps = max(rollout, (2000 if quick else 12000) // rollout * rollout)
        out["sac_vector_train_steps_per_s"] = float(np.median([_time_learn(model, sac_steps)[0]
                                                               for _ in range(1 if quick else 3)]))
        venv.close()
        hp = sac_cfg.hyperparams
        train_freq = hp.get("train_freq", 1)
        freq = train_freq[0] if isinstance(train_freq, (list, tuple)) else train_freq
        out["sac_vector_train_n_envs"] = float(sac_cfg.n_envs)
        out["sac_updates_per_env_step"] = float(hp.get("gradient_steps", 1)) / (float(freq) * sac_cfg.n_envs)
    return out
