"""A residual policy on top of AACA+CC against a zero residual: reward terms, RMS and error bands.

    python docs/examples/residual_on_aaca_cc.py agents/pretrained/ppo_cc_seed0

For each, on ``low-speed/1um_s`` with the model's base controller and warm-up, it prints:
- the mean reward terms per step;
- the RMS after the settling window;
- the RMS of the tracking error in frequency bands (Welch spectrum of the whole episode after the
  first step).

The reward counts every step of an episode, and the metric (RMS) only the steps after the settling
window. So a model trained without a warm-up can score a better reward and a worse RMS
(docs/benchmark.md, "What it says").
"""

import sys

import gymnasium as gym
import numpy as np
from scipy.signal import welch

import ddhls_gym  # noqa: F401
from ddhls_gym.agents.policy import ResidualPolicy

policy = ResidualPolicy.load(sys.argv[1])
for name, pol in (("zero residual (AACA+CC alone)", None), (policy.name, policy)):
    env = gym.make(policy.env_id, task="low-speed/1um_s", **policy.env_kwargs)
    obs, _ = env.reset(seed=0)
    terms: dict[str, float] = {}
    errors = []
    n = 0
    while True:
        action = np.zeros(2, np.float32) if pol is None else pol.act(obs)
        obs, _, terminated, truncated, info = env.step(action)
        n += 1
        errors.append(info["tracking_error_m"])
        for key, value in info["reward_terms"].items():
            terms[key] = terms.get(key, 0.0) + value
        if terminated or truncated:
            break
    mean = {key: round(value / n, 6) for key, value in terms.items()}
    freq, psd = welch(np.array(errors[1:]) * 1e9, fs=1.0 / env.unwrapped.core.dt, nperseg=512)
    bands = {}
    for lo, hi in ((0, 20), (20, 50), (50, 150), (150, 500)):
        band = (freq >= lo) & (freq < hi)
        bands[f"{lo}-{hi} Hz"] = float(np.sqrt(np.trapezoid(psd[band], freq[band])))
    print(f"{name}: mean reward terms per step {mean}; RMS after settling "
          f"{info['episode_metrics']['rms_error_nm']:.2f} nm; error RMS by band [nm] "
          f"{ {k: round(v, 2) for k, v in bands.items()} }")
