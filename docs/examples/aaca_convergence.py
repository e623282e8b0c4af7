"""AACA started 30 % off: whether its adapted parameters move toward the plant's true values.

AACA starts from parameters with the oil viscosity ×0.7 (both viscous coefficients 30 % low) and
runs a 20 s, 5 µm, 1 Hz sinusoid on the nominal plant; every 2 s it prints the adapted estimates
relative to the true values (docs/aaca.md, "Parameter convergence").

Run: python docs/examples/aaca_convergence.py
"""

import gymnasium as gym
import numpy as np

import ddhls_gym  # noqa: F401
from baselines.aaca import AACAController
from ddhls_gym.physics import PlantParams

true = PlantParams()
start = true.replace(**{"oil.reference_viscosity_pa_s": true.oil.reference_viscosity_pa_s * 0.7})
reference = {"kind": "sinusoid", "amplitude_m": 5e-6, "frequency_hz": 1.0, "duration_s": 20.0, "ramp_s": 0.3}
env = gym.make("ddhls_gym/DDHLS-v0", reference=reference, limits={"max_error_m": 1.0})
obs, _ = env.reset(seed=0)
ctrl = AACAController(start)
c_true = np.array([true.viscous_coefficients()["thread_film"], true.viscous_coefficients()["nut_bearings"]])
k = 0
while True:
    obs, _, terminated, truncated, _ = env.step(ctrl.act(obs))
    k += 1
    if k % 2000 == 0:
        adapted = ctrl.adapted_parameters()
        lugre = [(adapted[n] / est.theta_nom).round(3).tolist()
                 for n, est in (("screw_bearings", ctrl.bearings), ("guide", ctrl.guide),
                                ("nut_rolling", ctrl.nut_rolling))]
        print(f"t = {k / 1000:4.0f} s  c_hat/c_true {(ctrl.c_hat / c_true).round(3).tolist()}  "
              f"J_hat/J_nom {(ctrl.j_hat / ctrl.j_nom).round(3).tolist()}  LuGre theta/nominal {lugre}")
    if terminated or truncated:
        break
