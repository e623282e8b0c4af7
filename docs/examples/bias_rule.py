"""The bias speed as a decision: AACA at its case's bias, at the fastest bias, and with the thermal bias rule.

    python docs/examples/bias_rule.py [CASE ...]

Runs ``DDHLSResidual-v2`` with ``bias_action={}`` (the defaults of
``ddhls_gym.envs.residual.bias.BiasAction``: 60–600 rpm, 60 rpm/s, oil limit 22 °C, heating weight 1) and a
zero residual, so that only the bias speed differs between three policies:

- ``hold``: the bias decision 0, i.e. AACA alone at the case's own bias (bit for bit its evaluation);
- ``fastest``: the decision +1, the bias ramps to 600 rpm and stays there;
- ``rule``: ``ddhls_gym.baselines.bias_rule.BiasRule`` (the fastest bias the oil limit allows).

For each it prints the RMS table error after the settling window, the hotter film's peak temperature,
the share of the run above the limit, the heating term's sum, the whole return and the final bias. The
cases default to four ten-minute ``thermal`` ones (about 50 s per run on one core, 10 minutes in all).
"""

from __future__ import annotations

import math
import sys

import gymnasium as gym
import numpy as np

import ddhls_gym  # noqa: F401
from ddhls_gym.baselines.bias_rule import BiasRule

CASES = ("thermal/cold_start", "thermal/ambient_drift", "thermal/no_chiller", "thermal/bias_change")
RPM = 60.0 / (2.0 * math.pi)


def run(case: str, policy: str) -> dict[str, float]:
    """One episode of ``case`` under ``policy``; its figures."""
    env = gym.make("ddhls_gym/DDHLSResidual-v2", task=case, bias_action={}, observe_bias_speed=True,
                   info_level="full").unwrapped
    obs, info = env.reset(seed=0)
    null = env.base.null_action
    rule = BiasRule(null[:-1], oil_limit_c=env.bias.spec.oil_limit_c)
    fixed = {"hold": null, "fastest": np.append(null[:-1], np.float32(1.0))}
    settle_steps = round(env.settings.settle_s / env.core.dt)
    sq, n, hot_peak, above, heating, ret, k = 0.0, 0, -math.inf, 0, 0.0, 0.0, 0
    while True:
        action = rule.act(obs) if policy == "rule" else fixed[policy]
        obs, reward, terminated, truncated, info = env.step(action)
        k += 1
        ret += reward
        hot = max(info["oil_temperature_c"]["thread_film"], info["oil_temperature_c"]["nut_bearings"])
        hot_peak = max(hot_peak, hot)
        above += hot > env.bias.spec.oil_limit_c
        heating += info["reward_terms"]["oil_heating"]
        if k > settle_steps:
            sq += info["tracking_error_m"] ** 2
            n += 1
        if terminated or truncated:
            break
    return {"rms_nm": 1e9 * math.sqrt(sq / n), "peak_c": hot_peak, "above": above / k, "heating": heating,
            "return": ret, "bias_rpm": info["bias_speed_rad_s"] * RPM, "terminated": float(terminated)}


if __name__ == "__main__":
    print(f"{'case':<24} {'policy':<8} {'RMS [nm]':>9} {'T peak':>7} {'>limit':>7} {'heating':>10} {'return':>10} "
          f"{'bias end':>9}")
    for case in sys.argv[1:] or CASES:
        for policy in ("hold", "fastest", "rule"):
            r = run(case, policy)
            print(f"{case:<24} {policy:<8} {r['rms_nm']:>9.2f} {r['peak_c']:>7.2f} {r['above']:>7.1%} "
                  f"{r['heating']:>10.0f} {r['return']:>10.0f} {r['bias_rpm']:>5.0f} rpm"
                  + ("  (terminated)" if r["terminated"] else ""))
