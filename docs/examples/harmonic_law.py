"""A fixed harmonic-adaptation policy on the validation episodes: what the harmonic action space can give.

    python docs/examples/harmonic_law.py [--base aaca|aaca-cc] [--gain 0.5]

Runs ``DDHLSResidual-v2`` with ``residual_action="harmonic_adaptation"`` and one constant action: every
harmonic's amplitudes move against its demodulated error turned by an angle ψ, ``(a, b) = gain (cos ψ, sin ψ)``
(``docs/environment.md``). For each of the six validation episodes (``ddhls_gym.agents.validation``: no suite
holds them) it prints the base controller's RMS alone and the ratio with the policy at eight angles. No
learning: the angle that cancels the cogging and ripple is the closed loop's phase at their frequencies, so it
depends on the bias speed, and a wrong angle makes the adaptation diverge. About 1 s per run.
"""

from __future__ import annotations

import argparse

import gymnasium as gym
import numpy as np

import ddhls_gym  # noqa: F401
from ddhls_gym.agents.validation import VALIDATION_CASES

#: The residual configurations of the shipped models on each base (``agents/configs``).
BASES = {"aaca": {}, "aaca-cc": {"aaca_gains": {"cogging_compensation": True}, "residual_scale": 0.002}}


def rms(reference: dict, plant: dict | None, bias: float | None, base: str, action: np.ndarray) -> float:
    """RMS error [nm] of one validation episode with a constant action."""
    kwargs = {"reference": reference, "plant": plant, "residual_action": "harmonic_adaptation", **BASES[base]}
    if bias is not None:
        kwargs["bias_rad_s"] = bias
    env = gym.make("ddhls_gym/DDHLSResidual-v2", **kwargs)
    env.reset(seed=0)
    while True:
        *_, terminated, truncated, info = env.step(action)
        if terminated or truncated:
            return float(info["episode_metrics"]["rms_error_nm"])


def main() -> None:
    """Print the validation episodes' ratios at eight angles."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--base", choices=sorted(BASES), default="aaca")
    parser.add_argument("--gain", type=float, default=0.5)
    args = parser.parse_args()
    angles = np.arange(8) * 45
    print(f"base {args.base}, gain {args.gain}; RMS / base at psi = {', '.join(f'{a}°' for a in angles)}")
    for name, reference, plant, bias in VALIDATION_CASES:
        alone = rms(reference, plant, bias, args.base, np.zeros(8, dtype=np.float32))
        ratios = []
        for psi in np.radians(angles):
            action = np.tile([args.gain * np.cos(psi), args.gain * np.sin(psi)], 4).astype(np.float32)
            ratios.append(rms(reference, plant, bias, args.base, action) / alone)
        print(f"{name:34s} {alone:7.2f} nm  " + " ".join(f"{r:5.2f}" for r in ratios), flush=True)


if __name__ == "__main__":
    main()
