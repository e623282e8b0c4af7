"""Where a residual's torque and the error it leaves lie in frequency, on one validation episode.

    python docs/examples/residual_spectrum.py agents/pretrained/ppo_seed0 sine_1um_1p3hz_480rpm

Runs the validation episode (``ddhls_gym.agents.validation``; by name, default the last) twice with
the model's base controller: with a zero residual and with the model. It prints both RMS errors after
the settling window, then the share of power per frequency band of the tracking error (base alone
and with the residual) and of the residual's screw and nut commands (periodogram of the samples after
the settling window, mean removed). One run takes a few seconds.
"""

import sys

import gymnasium as gym
import numpy as np

import ddhls_gym  # noqa: F401
from ddhls_gym.agents.policy import ResidualPolicy
from ddhls_gym.agents.validation import VALIDATION_CASES

BANDS_HZ = ((0, 5), (5, 20), (20, 50), (50, 150), (150, 300), (300, 501))
SETTLE = 500  # control periods of the settling window (0.5 s at 1 kHz)


def run(policy: ResidualPolicy, case: tuple, zero: bool) -> tuple[np.ndarray, np.ndarray]:
    """The tracking error [m] and the clipped residual (n, 2) after the settling window."""
    _, reference, plant, bias = case
    kwargs = dict(policy.env_kwargs, **({} if bias is None else {"bias_rad_s": bias}))
    env = gym.make(policy.env_id, reference=reference, plant=plant, **kwargs)
    obs, _ = env.reset(seed=0)
    policy.reset(0)
    errors, residuals = [], []
    while True:
        action = np.zeros(2, np.float32) if zero else policy.act(obs)
        obs, _, terminated, truncated, info = env.step(action)
        errors.append(info["tracking_error_m"])
        residuals.append(info["residual_action"])
        if terminated or truncated:
            return np.array(errors)[SETTLE:], np.array(residuals)[SETTLE:]


def band_shares(x: np.ndarray, dt: float = 1e-3) -> str:
    """Share of the periodogram's power in each band of ``BANDS_HZ``."""
    freq = np.fft.rfftfreq(x.size, dt)
    power = np.abs(np.fft.rfft(x - x.mean())) ** 2
    total = power.sum()
    return "  ".join(f"{lo}-{hi} Hz {power[(freq >= lo) & (freq < hi)].sum() / total:.2f}" for lo, hi in BANDS_HZ)


def main(path: str, name: str | None) -> None:
    """Print the RMS errors and the band shares."""
    policy = ResidualPolicy.load(path)
    case = next((c for c in VALIDATION_CASES if c[0] == name), None) if name else VALIDATION_CASES[-1]
    if case is None:
        raise SystemExit(f"unknown validation episode {name!r}: one of {[c[0] for c in VALIDATION_CASES]}")
    e_base, _ = run(policy, case, zero=True)
    e_res, r = run(policy, case, zero=False)
    print(f"{case[0]}: RMS base alone {np.sqrt(np.mean(e_base ** 2)) * 1e9:.1f} nm, "
          f"with {policy.name} {np.sqrt(np.mean(e_res ** 2)) * 1e9:.1f} nm")
    print(f"error, base alone   {band_shares(e_base)}")
    print(f"error, with residual {band_shares(e_res)}")
    print(f"residual, screw      {band_shares(r[:, 0])}")
    print(f"residual, nut        {band_shares(r[:, 1])}")


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2] if len(sys.argv) > 2 else None)
