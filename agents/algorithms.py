"""stable-baselines3 and sb3-contrib algorithms set up for residual learning.

Two departures from the library defaults, both from the residual-policy-learning literature
(Silver et al. 2018, Johannink et al. 2019) and the sb3 pitfalls in docs/benchmark.md:

- the policy's last layer is zero-initialised, so the untrained deterministic policy outputs a zero
  residual and the agent starts as AACA (PPO, TRPO and RecurrentPPO: ``action_net``; SAC, TQC and
  CrossQ: the actor's mean layer; TD3: the actor's last layer, and its target actor too);
- the off-policy algorithms have no uniform random warm-up: sb3 samples ``action_space.sample()``
  (full-scale random residuals) until ``learning_starts``; here the zero-initialised policy acts
  instead, with its own exploration (the small initial σ of SAC, TQC and CrossQ, TD3's Gaussian action
  noise), while the replay buffer fills.

The algorithms by configuration name: :data:`ALGORITHM_CLASSES` (docs/training.md).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch
from stable_baselines3 import PPO, SAC, TD3
from stable_baselines3.common.noise import NormalActionNoise

from ddhls_gym.agents.config import CONTRIB_ALGOS, TrainConfig
from ddhls_gym.errors import ConfigError

__all__ = ["ALGORITHM_CLASSES", "ResidualCrossQ", "ResidualSAC", "ResidualTD3", "ResidualTQC", "algorithm_class",
           "build_model", "zero_last_layer"]

_ACTIVATIONS = {"tanh": torch.nn.Tanh, "relu": torch.nn.ReLU, "elu": torch.nn.ELU}


class ResidualSAC(SAC):
    """SAC whose warm-up actions come from the (zero-initialised) policy, not from a uniform draw."""

    def _sample_action(self, learning_starts: int, action_noise: Any = None, n_envs: int = 1
                       ) -> tuple[np.ndarray, np.ndarray]:
        del learning_starts
        return super()._sample_action(0, action_noise, n_envs)


class ResidualTD3(TD3):
    """TD3 whose warm-up actions come from the (zero-initialised) policy plus its action noise."""

    def _sample_action(self, learning_starts: int, action_noise: Any = None, n_envs: int = 1
                       ) -> tuple[np.ndarray, np.ndarray]:
        del learning_starts
        return super()._sample_action(0, action_noise, n_envs)


#: The algorithm class of each configuration name (``algo`` of a config and of a model's metadata); the
#: sb3-contrib ones when sb3-contrib is installed.
ALGORITHM_CLASSES: dict[str, type[Any]] = {"ppo": PPO, "sac": ResidualSAC, "td3": ResidualTD3}

try:
    from sb3_contrib import TQC, TRPO, CrossQ, RecurrentPPO
except ImportError:  # pragma: no cover - sb3-contrib is an optional dependency of the agents
    pass
else:
    class ResidualTQC(TQC):
        """TQC whose warm-up actions come from the (zero-initialised) policy, not from a uniform draw."""

        def _sample_action(self, learning_starts: int, action_noise: Any = None, n_envs: int = 1
                           ) -> tuple[np.ndarray, np.ndarray]:
            del learning_starts
            return super()._sample_action(0, action_noise, n_envs)

    class ResidualCrossQ(CrossQ):
        """CrossQ whose warm-up actions come from the (zero-initialised) policy, not from a uniform draw."""

        def _sample_action(self, learning_starts: int, action_noise: Any = None, n_envs: int = 1
                           ) -> tuple[np.ndarray, np.ndarray]:
            del learning_starts
            return super()._sample_action(0, action_noise, n_envs)

    ALGORITHM_CLASSES.update({"tqc": ResidualTQC, "recurrent-ppo": RecurrentPPO, "crossq": ResidualCrossQ,
                              "trpo": TRPO})


def algorithm_class(algo: str) -> type[Any]:
    """The class of ``algo`` (:data:`ALGORITHM_CLASSES`).

    Raises
    ------
    ConfigError
        An sb3-contrib algorithm without sb3-contrib installed, or an unknown name.
    """
    if algo in ALGORITHM_CLASSES:
        return ALGORITHM_CLASSES[algo]
    if algo in CONTRIB_ALGOS:
        raise ConfigError(f"algo = {algo!r}: needs sb3-contrib (pip install sb3-contrib), which is not installed")
    raise ConfigError(f"algo = {algo!r}: must be one of {sorted(ALGORITHM_CLASSES)}")


#: Algorithms whose action mean comes from ``policy.action_net`` (sb3's ``ActorCriticPolicy`` family).
_ACTION_NET = ("ppo", "trpo", "recurrent-ppo")
#: Algorithms whose actor has a mean layer ``mu`` and a state-dependent ``log_std`` layer (squashed Gaussian).
_MEAN_LAYER = ("sac", "tqc", "crossq")


def _zero(linear: torch.nn.Linear, bias: float = 0.0) -> None:
    with torch.no_grad():
        linear.weight.zero_()
        linear.bias.fill_(bias)


def zero_last_layer(model: Any, algo: str, log_std_init: float | None = None) -> None:
    """Zero the layer that produces the action mean (the untrained policy outputs a zero residual).

    Parameters
    ----------
    model : sb3 model
        A freshly built model of ``algo``.
    algo : str
        Its configuration name (:data:`ALGORITHM_CLASSES`).
    log_std_init : float, optional
        SAC, TQC and CrossQ: the initial ``log σ`` of every action, set as the bias of the zeroed
        ``log_std`` layer (a state-independent initial σ); None keeps the library's initialisation.
    """
    if algo in _ACTION_NET:
        _zero(model.policy.action_net)
    elif algo in _MEAN_LAYER:
        _zero(model.actor.mu)
        if log_std_init is not None:
            _zero(model.actor.log_std, log_std_init)  # state-independent initial σ = exp(log_std_init)
    elif algo == "td3":
        last = [m for m in model.actor.mu if isinstance(m, torch.nn.Linear)][-1]
        _zero(last)
        model.actor_target.load_state_dict(model.actor.state_dict())
    else:  # pragma: no cover - validated by the config
        raise ValueError(algo)


def build_model(config: TrainConfig, env: Any, seed: int, tensorboard_log: str | None = None) -> Any:
    """The sb3 model of ``config`` on ``env`` with the residual initialisation applied."""
    policy_kwargs = dict(config.policy_kwargs)
    if "activation_fn" in policy_kwargs:
        policy_kwargs["activation_fn"] = _ACTIVATIONS[policy_kwargs["activation_fn"]]
    log_std_init = None
    if config.algo in _MEAN_LAYER:
        log_std_init = policy_kwargs.pop("log_std_init", None)  # sb3 uses it only with gSDE; we set the bias
    kwargs = dict(config.hyperparams)
    if config.algo == "td3":
        n_act = env.action_space.shape[0]
        kwargs["action_noise"] = NormalActionNoise(np.zeros(n_act), config.action_noise_std * np.ones(n_act))
    cls = algorithm_class(config.algo)
    model = cls(config.policy, env, seed=seed, policy_kwargs=policy_kwargs, tensorboard_log=tensorboard_log,
                device="cpu", verbose=0, **kwargs)
    zero_last_layer(model, config.algo, log_std_init)
    return model
