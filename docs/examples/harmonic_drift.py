"""A harmonic residual over a long case: its RMS and amplitudes, every 30 s.

    python docs/examples/harmonic_drift.py MODEL_DIR [CASE]

MODEL_DIR is a model trained with a harmonic ``residual_action`` (for example with
``docs/examples/configs/ppo_cc_harmonic_ripple.yaml``); CASE defaults to ``thermal/hot_start``, a
ten-minute run whose oil starts at 30 °C. Every 30 simulated seconds it prints the RMS tracking error over
those seconds and the observed harmonic amplitudes and demodulated errors (``docs/environment.md``): an
adaptation turned by the wrong angle runs its amplitudes to their bounds (±1). About 1 minute for ten
simulated minutes.
"""

from __future__ import annotations

import sys

import gymnasium as gym
import numpy as np

import ddhls_gym  # noqa: F401
from ddhls_gym.agents.policy import ResidualPolicy
from ddhls_gym.task.observation import HARMONIC_OBS_NAMES

WINDOW = 30_000  # control periods per line (30 s at 1 kHz)


def main() -> None:
    """Run the model on the case and print one line per window."""
    policy = ResidualPolicy.load(sys.argv[1])
    case = sys.argv[2] if len(sys.argv) > 2 else "thermal/hot_start"
    kwargs = dict(policy.env_kwargs)
    env = gym.make(policy.env_id, task=case, info_level="minimal", **kwargs)
    obs, _ = env.reset(seed=0)
    n = len(HARMONIC_OBS_NAMES)
    errors: list[float] = []
    while True:
        obs, _, terminated, truncated, info = env.step(policy.act(obs))
        errors.append(info["tracking_error_m"])
        if len(errors) % WINDOW == 0 or terminated or truncated:
            e = np.array(errors[-WINDOW:]) * 1e9
            extra = obs[-n:]
            print(f"t = {len(errors) * 1e-3:5.0f} s  RMS {np.sqrt(np.mean(e * e)):7.2f} nm  "
                  f"amplitudes {np.round(extra[:n // 2], 2)}  errors {np.round(extra[n // 2:], 2)}", flush=True)
        if terminated or truncated:
            return


if __name__ == "__main__":
    main()
