"""AACA's screw-shaft identifier: convergence on a persistently exciting reference, idle on the suites."""
from functools import partial

import gymnasium as gym
import numpy as np
import pytest

import ddhls_gym  # noqa: F401
from ddhls_gym.baselines.aaca import AACAController, AACAGains
from ddhls_gym.physics import PlantParams
from ddhls_gym.studies.evaluate import run_case as _run_case

from .lockstep import step_in_lockstep

#: These tests check the v1 design (the parameter defaults) on the v1 plant it was published on.
run_case = partial(_run_case, version=1)

TRUE = PlantParams()
#: AACA's starting parameters: screw inertia 30 % high (the shaft's J_s + m p²: 28.7 %),
#: oil viscosity (both film coefficients) 30 % low
START = TRUE.replace(**{"oil.reference_viscosity_pa_s": TRUE.oil.reference_viscosity_pa_s * 0.7,
                        "transmission.screw_inertia_kg_m2": TRUE.transmission.screw_inertia_kg_m2 * 1.3})
#: persistently exciting: 200 µm, 1 Hz (inertia and film torques ≈ 7 and 1.2 mN·m, above the 1 mN·m gate)
PE = {"kind": "sinusoid", "amplitude_m": 200e-6, "frequency_hz": 1.0, "duration_s": 6.0, "ramp_s": 0.3}

def _truth() -> tuple[float, float]:
    tr, p = TRUE.transmission, TRUE.lead_ratio
    return tr.screw_inertia_kg_m2 + tr.table_mass_kg * p * p, TRUE.viscous_coefficients()["thread_film"]


def _run(ctrl: AACAController, reference=None, task=None, steps=None):
    kwargs = {"reference": reference, "limits": {"max_error_m": 1.0}} if reference else {"task": task}
    env = gym.make("ddhls_gym/DDHLS-v1", **kwargs)
    obs, _ = env.reset(seed=0)
    ctrl.match_bias(env.unwrapped.episode.bias_rad_s)
    actions, k = [], 0
    while steps is None or k < steps:
        act = ctrl.act(obs)
        actions.append(act)
        obs, _, terminated, truncated, _ = env.step(act)
        k += 1
        if terminated or truncated:
            break
    return np.array(actions)


def test_screw_inertia_and_film_coefficient_converge_on_a_persistently_exciting_reference():
    j_true, c_true = _truth()
    ctrl = AACAController(START)
    assert ctrl.j_hat[0] / j_true > 1.28 and ctrl.c_hat[0] / c_true == pytest.approx(0.7)  # (m p² is not scaled)
    _run(ctrl, reference=PE)
    assert ctrl.identified["in_use"]
    assert abs(ctrl.j_hat[0] / j_true - 1.0) < 0.05, ctrl.j_hat[0] / j_true  # from 30 % off (measured: 2.3 %)
    assert abs(ctrl.c_hat[0] / c_true - 1.0) < 0.05, ctrl.c_hat[0] / c_true  # from 30 % off (measured: 1.4 %)
    # every estimate stays inside its projection bounds
    lo, hi = ctrl.gains.bounds
    adapted = ctrl.adapted_parameters()
    for name, est in (("screw_bearings", ctrl.bearings), ("guide", ctrl.guide), ("nut_rolling", ctrl.nut_rolling)):
        assert np.all(adapted[name] >= lo * est.theta_nom) and np.all(adapted[name] <= hi * est.theta_nom)
    assert np.all(ctrl.c_hat >= ctrl.c_low) and np.all(ctrl.c_hat <= ctrl.c_high)
    ilo, ihi = ctrl.gains.inertia_bounds
    assert np.all(ctrl.j_hat >= ilo * ctrl.j_nom - 1e-15) and np.all(ctrl.j_hat <= ihi * ctrl.j_nom + 1e-15)


def test_the_gradient_laws_alone_do_not_converge():
    """The comparison that motivates the identifier: same start and reference, identifier off."""
    j_true, c_true = _truth()
    ctrl = AACAController(START, AACAGains(identifier=False))
    _run(ctrl, reference=PE)
    assert ctrl.identified["samples"] == 0
    assert abs(ctrl.j_hat[0] / j_true - 1.0) > 0.1 and abs(ctrl.c_hat[0] / c_true - 1.0) > 0.2


@pytest.mark.parametrize("case", ["reversal/sine_5um_1hz", "micro-step/50nm", "low-speed/100nm_s"])
def test_idle_on_the_suites_nanometre_references(case):
    """Their inertia and film torques stay below the gate: the law is exactly the gradient design."""
    on, off = AACAController(), AACAController(gains=AACAGains(identifier=False))
    np.testing.assert_array_equal(_run(on, task=case, steps=1500), _run(off, task=case, steps=1500))
    assert on.identified["samples"] == 0 and not on.identified["in_use"]


def test_compiled_identifier_equals_the_python_reference_bit_for_bit():
    fast, ref = AACAController(START), AACAController(START)
    env = gym.make("ddhls_gym/DDHLS-v1", reference=PE, limits={"max_error_m": 1.0})
    obs, _ = env.reset(seed=1)
    fast.match_bias(env.unwrapped.episode.bias_rad_s)
    ref.match_bias(env.unwrapped.episode.bias_rad_s)
    step_in_lockstep(fast, ref, env, obs, 2500)
    assert fast.identified["in_use"]
    np.testing.assert_array_equal(fast.j_hat, ref._j_hat)
    np.testing.assert_array_equal(fast.c_hat, ref._c_hat)
    np.testing.assert_array_equal(list(fast.identified.values())[:6], ref._id["theta"])


def test_run_case_gives_aaca_the_episodes_bias_speed():
    """A fast reference raises the env's bias above 2π rad/s; AACA's shaft speeds must use the same ω0."""
    short = {**PE, "duration_s": 1.0}
    env = gym.make("ddhls_gym/DDHLS-v1", reference=short, limits={"max_error_m": 1.0})
    env.reset(seed=0)
    bias = env.unwrapped.episode.bias_rad_s
    assert bias > 2 * np.pi
    ctrl = AACAController()
    run_case(ctrl, reference=short, env_kwargs={"limits": {"max_error_m": 1.0}})
    assert ctrl.bias == bias


def test_idle_on_the_most_exciting_training_reference():
    """The random training task's largest sinusoid (5 µm at 2 Hz) with 1.5× cogging stays below the gate,
    so the identifier leaves DDHLSResidual-v1's base controller exactly the gradient design."""
    plant = {"screw_motor": {"cogging_amplitude_n_m": 0.009}, "nut_motor": {"cogging_amplitude_n_m": 0.009}}
    ref = {"kind": "sinusoid", "amplitude_m": 5e-6, "frequency_hz": 2.0, "duration_s": 3.0, "ramp_s": 0.2}
    env = gym.make("ddhls_gym/DDHLS-v1", reference=ref, plant=plant)
    obs, _ = env.reset(seed=0)
    ctrl = AACAController(PlantParams.from_mapping(plant))
    ctrl.match_bias(env.unwrapped.episode.bias_rad_s)
    while True:
        obs, _, terminated, truncated, _ = env.step(ctrl.act(obs))
        if terminated or truncated:
            break
    assert ctrl.identified["samples"] == 0
