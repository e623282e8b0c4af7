"""The v2 ``thermal`` suite: how much the oil warms or cools in each case, and AACA against PID there.

    python docs/examples/thermal_cases.py

Runs every ``thermal`` case of ``DDHLS-v2`` (ten minutes each) under AACA and the PID, both designed for
the v2 plant as ``ddhls-gym evaluate`` designs them, and prints, from the env's ``info``, the change of
each film's oil temperature and viscosity between the start and the end of the episode, with each
controller's RMS error after the settling window (and each film's peak temperature). A few minutes on one core.
"""

from __future__ import annotations

import gymnasium as gym

import ddhls_gym  # noqa: F401
from ddhls_gym.studies.evaluate import design_plant, match_episode
from ddhls_gym.task.controllers import make_controller
from ddhls_gym.task.suites import list_cases


def run(case: str, controller: str) -> tuple[dict, dict, dict, dict, float]:
    """Start, peak and end ``info`` temperatures, start and end viscosities, and the RMS error [nm]."""
    env = gym.make("ddhls_gym/DDHLS-v2", task=case, info_level="full")
    obs, info = env.reset(seed=0)
    ctrl = make_controller(controller, design_plant(None))
    match_episode(ctrl, env.unwrapped.episode)  # AACA's bias speed (and schedule) are the episode's
    ctrl.reset(0)
    t0, mu0 = dict(info["oil_temperature_c"]), dict(info["oil_viscosity_pa_s"])
    peak = dict(t0)
    while True:
        obs, _, terminated, truncated, info = env.step(ctrl.act(obs))
        for film, value in info["oil_temperature_c"].items():
            peak[film] = max(peak.get(film, value), value)
        if terminated or truncated:
            break
    return t0, mu0, peak, info, info["episode_metrics"]["rms_error_nm"]


print(f"{'case':<30} {'film':<13} {'T start':>8} {'T max':>7} {'T end':>7} {'dT [K]':>7} {'dmu':>7}"
      "   AACA / PID RMS [nm]")
for case in list_cases("thermal"):
    t0, mu0, peak, end, rms_aaca = run(case.name, "aaca")
    *_, rms_pid = run(case.name, "pid")
    for film in ("thread_film", "nut_bearings"):
        t1, mu1 = end["oil_temperature_c"][film], end["oil_viscosity_pa_s"][film]
        print(f"{case.name:<30} {film:<13} {t0[film]:>8.2f} {peak[film]:>7.2f} {t1:>7.2f} {t1 - t0[film]:>+7.2f} "
              f"{mu1 / mu0[film] - 1:>+7.1%}   {rms_aaca:.2f} / {rms_pid:.2f}")
