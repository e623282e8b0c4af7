"""A residual policy trained on top of AACA+CC: where its reward and the benchmark's metric disagree.

Train one first (about a minute on one core), then compare its reward terms with a zero residual:

    ddhls-gym train --algo ppo --timesteps 400000 --seed 0 --out ppo_cc_seed0 --config agents/configs/ppo_cc.yaml
    python docs/examples/residual_on_aaca_cc.py ppo_cc_seed0/best

The reward counts every step of an episode, the metric (RMS) only the steps after the settling
window, so a residual that helps AACA+CC while its cogging estimate is still converging can score a
better reward and a worse RMS (docs/benchmark.md, "Against AACA+CC").
"""

import sys

import gymnasium as gym
import numpy as np

import ddhls_gym  # noqa: F401
from agents.policy import ResidualPolicy

policy = ResidualPolicy.load(sys.argv[1])
for name, pol in (("zero residual (AACA+CC alone)", None), (policy.name, policy)):
    env = gym.make("ddhls_gym/DDHLSResidual-v0", task="low-speed/1um_s", **policy.env_kwargs)
    obs, _ = env.reset(seed=0)
    terms: dict[str, float] = {}
    n = 0
    while True:
        action = np.zeros(2, np.float32) if pol is None else pol.act(obs)
        obs, _, terminated, truncated, info = env.step(action)
        n += 1
        for key, value in info["reward_terms"].items():
            terms[key] = terms.get(key, 0.0) + value
        if terminated or truncated:
            break
    mean = {key: round(value / n, 6) for key, value in terms.items()}
    print(f"{name}: mean reward terms per step {mean}; RMS after settling "
          f"{info['episode_metrics']['rms_error_nm']:.2f} nm")
