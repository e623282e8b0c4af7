"""What a residual policy learned: its torque against the cogging torque AACA leaves uncompensated.

AACA models every friction component but not the motors' cogging (a torque periodic in shaft angle,
``N_cog`` periods per revolution: 36 Hz at the 60 rpm bias). For one episode this module records,
per shaft, the residual torque ``τ_r = residual_scale · τ_peak · r`` and the true cogging torque
``τ_cog`` of the plant (its state, which the policy never sees), and reports

- the correlation ``ρ(τ_r, τ_cog)`` of each shaft's residual with its own motor's cogging;
- the residual's component at the cogging frequency (single-frequency DFT): its amplitude against
  the cogging torque's, its phase relative to the cogging torque (180°: it opposes cogging), and the
  share of the residual's variance it carries (the rest is broadband feedback);
- the amplitude of the tracking error at the cogging frequency under AACA and under the residual
  (single-frequency DFT over the metrics window).
"""

from __future__ import annotations

from typing import Any

import numpy as np

__all__ = ["cogging_analysis"]


def _rollout(policy: Any, case: str, seed: int, env_kwargs: dict[str, Any], env_id: str) -> dict[str, np.ndarray]:
    import gymnasium as gym

    import ddhls_gym  # noqa: F401
    from ddhls_gym.physics import layout as L

    env = gym.make(env_id, task=case, **env_kwargs)
    residual_scale = env_kwargs["residual_scale"]
    obs, _ = env.reset(seed=seed)
    plant = env.unwrapped.core.plant
    peak = np.array([plant.params_list[0].screw_motor.peak_torque_n_m, plant.params_list[0].nut_motor.peak_torque_n_m])
    rows, errs = [], []
    while True:
        r = np.zeros(env.action_space.shape) if policy is None else policy.act(obs)
        obs, _, term, trunc, info = env.step(r)
        cog = plant.state[0, [L.S_COG_S, L.S_COG_N]]
        rows.append(np.concatenate([residual_scale * peak * info["residual_action"], cog]))
        errs.append(info["tracking_error_m"])
        if term or trunc:
            break
    env.close()
    data = np.array(rows)
    return {"residual_n_m": data[:, :2], "cogging_n_m": data[:, 2:], "error_m": np.array(errs),
            "dt": env.unwrapped.core.dt, "settle": env.unwrapped.core.settle_steps}


def _component(signal: np.ndarray, freq_hz: float, dt: float) -> complex:
    """Complex amplitude (half the peak) of ``signal`` at ``freq_hz``."""
    t = np.arange(signal.size) * dt
    return complex(np.mean((signal - signal.mean()) * np.exp(-2j * np.pi * freq_hz * t)))


def _amplitude_at(signal: np.ndarray, freq_hz: float, dt: float) -> float:
    return float(2.0 * abs(_component(signal, freq_hz, dt)))


def cogging_analysis(policy: Any, case: str = "low-speed/1um_s", seed: int = 0) -> dict[str, Any]:
    """Correlation and gain of the residual torque against the cogging torque, and the error at 36 Hz."""
    from ddhls_gym.physics.params import PlantParams

    params = PlantParams()
    freq = params.screw_motor.cogging_periods_per_rev * 1.0  # bias 2π rad/s = 1 rev/s
    res = _rollout(policy, case, seed, policy.env_kwargs, policy.env_id)
    base = _rollout(None, case, seed, policy.env_kwargs, policy.env_id)
    k = res["settle"] + 1
    out: dict[str, Any] = {"case": case, "seed": seed, "cogging_frequency_hz": freq}
    dt = res["dt"]
    for j, shaft in enumerate(("screw", "nut")):
        tr, tc = res["residual_n_m"][k:, j], res["cogging_n_m"][k:, j]
        rho = 0.0 if np.std(tr) == 0 or np.std(tc) == 0 else float(np.corrcoef(tr, tc)[0, 1])
        r_c, c_c = _component(tr, freq, dt), _component(tc, freq, dt)
        out[f"{shaft}_correlation"] = rho
        out[f"{shaft}_residual_at_cogging_n_m"] = float(2 * abs(r_c))
        out[f"{shaft}_cogging_at_cogging_n_m"] = float(2 * abs(c_c))
        out[f"{shaft}_phase_to_cogging_deg"] = float(np.degrees(np.angle(r_c / c_c))) if abs(r_c) > 0 else 0.0
        out[f"{shaft}_share_at_cogging"] = float(2 * abs(r_c) ** 2 / np.var(tr)) if np.var(tr) > 0 else 0.0
        out[f"{shaft}_residual_rms_n_m"] = float(np.sqrt(np.mean(tr**2)))
        out[f"{shaft}_cogging_rms_n_m"] = float(np.sqrt(np.mean(tc**2)))
    # the base controller's (AACA, or AACA+CC for a model trained on it)
    out["aaca_error_at_cogging_nm"] = _amplitude_at(base["error_m"][k:], freq, base["dt"]) * 1e9
    out["residual_error_at_cogging_nm"] = _amplitude_at(res["error_m"][k:], freq, res["dt"]) * 1e9
    return out
