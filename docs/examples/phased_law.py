"""The untrained loop-phased law (zero policy output) of the shipped configurations on the validation episodes.

    python docs/examples/phased_law.py

For ``agents/configs/ppo.yaml`` (on AACA) and ``ppo_cc.yaml`` (on AACA+CC, the ripple alone), runs each of the six
validation episodes (``ddhls_gym.agents.validation``) in the config's residual environment with the null action (the
base alone) and with a zero action (the law at half gain, no angle correction), and prints the ratio and the IQM
of the six ratios (``scipy.stats.trim_mean``, 25 %). About 10 s.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
from scipy import stats

import ddhls_gym  # noqa: F401
from ddhls_gym.agents.config import load_config
from ddhls_gym.agents.policy import model_env_kwargs
from ddhls_gym.agents.validation import VALIDATION_CASES
from ddhls_gym.envs.residual.base import null_action


def rms(kwargs: dict, reference: dict, plant: dict | None, bias: float | None, action: np.ndarray) -> float:
    """RMS error [nm] of one validation episode with a constant action."""
    extra = {} if bias is None else {"bias_rad_s": bias}
    env = gym.make("ddhls_gym/DDHLSResidual-v2", reference=reference, plant=plant, **kwargs, **extra)
    env.reset(seed=0)
    while True:
        *_, terminated, truncated, info = env.step(action)
        if terminated or truncated:
            return float(info["episode_metrics"]["rms_error_nm"])


def main() -> None:
    """Print the law's validation ratios per shipped configuration."""
    for name in ("ppo", "ppo_cc"):
        config = load_config(f"agents/configs/{name}.yaml")
        kwargs = model_env_kwargs(config.env_kwargs)  # what a model of the configuration is evaluated with
        null = null_action(kwargs["residual_action"])
        ratios = [rms(kwargs, ref, plant, bias, np.zeros_like(null)) / rms(kwargs, ref, plant, bias, null)
                  for _, ref, plant, bias in VALIDATION_CASES]
        print(f"{name:7s} untrained law / base: " + " ".join(f"{r:.3f}" for r in ratios)
              + f"   IQM {stats.trim_mean(ratios, 0.25):.3f}", flush=True)


if __name__ == "__main__":
    main()
