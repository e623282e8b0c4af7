"""Profile the residual env inside sb3's DummyVecEnv + VecNormalize training stack.

Prints microseconds per env-step, then a cProfile table sorted by own time (docs/environment.md, ``info_level``).
``--info-level full`` reproduces the profile from before training switched to the minimal info.

Run: python docs/examples/profile_training_env.py [--info-level full|minimal]
"""

import argparse
import cProfile
import pstats
import time

import numpy as np
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.vec_env import VecNormalize

import ddhls_gym  # noqa: F401
from ddhls_gym.agents.config import load_config

parser = argparse.ArgumentParser()
parser.add_argument("--info-level", choices=["full", "minimal"], default="minimal")
args = parser.parse_args()
config = load_config(algo="ppo")
kwargs = {**config.env_kwargs_resolved(), "info_level": args.info_level}
venv = VecNormalize(make_vec_env(config.env_id, n_envs=8, seed=0, env_kwargs=kwargs))
venv.reset()
action = np.zeros((8, *venv.action_space.shape), np.float32)  # the shipped config's null output
for _ in range(200):
    venv.step(action)
t0 = time.perf_counter()
for _ in range(1000):
    venv.step(action)
print(f"{(time.perf_counter() - t0) / 8000 * 1e6:.1f} us per env-step")
profile = cProfile.Profile()
profile.enable()
for _ in range(1000):
    venv.step(action)
profile.disable()
pstats.Stats(profile).sort_stats("tottime").print_stats(12)
