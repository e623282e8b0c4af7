"""The table error's response to a harmonic torque, measured on the plant, against the loop model's phase.

    python docs/examples/loop_phase.py [--base aaca|aaca-cc]

``residual_action="harmonic_phased"`` turns its adaptation by the phase of ``Z/T``, the table error's response to
each motor's torque, from AACA's linearised loop (``ddhls_gym.task.loop_model``). This measures that response on the
nominal ``DDHLS-v2`` plant with the motors' cogging and ripple set to zero: for each bias speed it runs a 3 s,
1 µm/s episode twice, with the base alone and with a unit sine amplitude at one motor's cogging harmonic (the
``"harmonic"`` action), demodulates the difference of the two table errors at that harmonic over the last 1.5 s,
and prints the measured phase next to the model's. The gap is what a policy's angle correction (at most 30°) and
the law's 90° margin must absorb. About 2 s per bias speed.
"""

from __future__ import annotations

import argparse
import math

import gymnasium as gym
import numpy as np

import ddhls_gym  # noqa: F401
from ddhls_gym.envs.residual.harmonic import harmonic_orders
from ddhls_gym.task.loop_model import angle_response
from ddhls_gym.task.observation import Obs

QUIET = {"cogging_amplitude_n_m": 0.0, "ripple_fraction": 0.0}
PLANT = {"screw_motor": QUIET, "nut_motor": QUIET}
REFERENCE = {"kind": "constant", "velocity_m_s": 1e-6, "duration_s": 3.0, "ramp_s": 0.3}
BASES = {"aaca": {}, "aaca-cc": {"aaca_gains": {"cogging_compensation": True}}}
SETTLED = 1500  # periods before the demodulation window


def run(bias: float, action: np.ndarray, base: str) -> tuple[np.ndarray, np.ndarray, object]:
    """The table error [100 nm] and the encoder angles (n, 2) of one episode, and its env."""
    env = gym.make("ddhls_gym/DDHLSResidual-v2", reference=REFERENCE, plant=PLANT, bias_rad_s=bias,
                   residual_action="harmonic", **BASES[base])
    env.reset(seed=0)
    z, angles = [], []
    while True:
        obs, _, terminated, truncated, _ = env.step(action)
        z.append(float(obs[Obs.TABLE_ERROR]))
        angles.append((math.atan2(obs[Obs.SIN_SCREW], obs[Obs.COS_SCREW]),
                       math.atan2(obs[Obs.SIN_NUT], obs[Obs.COS_NUT])))
        if terminated or truncated:
            return np.array(z), np.array(angles), env


def main() -> None:
    """Print measured and modelled phases per bias speed and motor."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--base", choices=sorted(BASES), default="aaca")
    args = parser.parse_args()
    print("bias   motor  harmonic   measured   model   gap [deg]")
    for rpm in (50, 80, 120, 160, 200, 300, 400):
        bias = rpm / 60 * 2 * math.pi
        z0, _, env = run(bias, np.zeros(8, np.float32), args.base)
        base = env.unwrapped.base
        orders = harmonic_orders(base.params)
        loop = base._factory(base.params, drive_mode="dual", control_period_s=base.dt).shaft_loop()
        for motor, h in ((0, 0), (1, 2)):  # each motor's cogging harmonic
            action = np.zeros(8, np.float32)
            action[2 * h] = 1.0  # sine amplitude 1: the torque sin(N θ⁺)
            z1, angles, _ = run(bias, action, args.base)
            response = 2.0 * np.mean((z1 - z0)[SETTLED:] * np.exp(-1j * orders[h] * angles[SETTLED:, motor]))
            measured = math.degrees(np.angle(response / -1j))  # the torque's phasor is −j
            w = orders[h] * bias
            re, im = angle_response(w, *loop[motor, :7])
            sign = -1.0 if motor == 0 else 1.0  # z = x_d − x
            model = math.degrees(math.atan2(sign * im, sign * re))
            gap = (measured - model + 180.0) % 360.0 - 180.0
            print(f"{rpm:4d} rpm  {'screw' if motor == 0 else 'nut  '}  {w / (2 * math.pi):5.0f} Hz  {measured:8.1f}  "
                  f"{model:7.1f}  {gap:+7.1f}", flush=True)


if __name__ == "__main__":
    main()
