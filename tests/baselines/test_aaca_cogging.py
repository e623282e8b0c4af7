"""AACA+CC: AACA with adaptive cogging compensation (an addition to the paper's design, off by default)."""
from functools import partial

import gymnasium as gym
import numpy as np
import pytest

import ddhls_gym  # noqa: F401
from ddhls_gym.baselines.aaca import AACAController, AACAGains
from ddhls_gym.studies.evaluate import run_case as _run_case
from ddhls_gym.studies.tuning import VALIDATION_REFERENCES

from .lockstep import step_in_lockstep

CC = AACAGains(cogging_compensation=True)

#: These tests check the v1 design (the parameter defaults) on the v1 plant it was published on.
run_case = partial(_run_case, version=1)


@pytest.mark.parametrize("drive_mode", ["dual", "single"])
def test_compiled_cogging_law_equals_the_python_reference_bit_for_bit(drive_mode):
    fast, ref = AACAController(gains=CC, drive_mode=drive_mode), AACAController(gains=CC, drive_mode=drive_mode)
    env = gym.make("ddhls_gym/DDHLS-v1", task="reversal/sine_5um_1hz", drive_mode=drive_mode, episode_s=1.5)
    obs, _ = env.reset(seed=2)
    step_in_lockstep(fast, ref, env, obs, 1200)
    np.testing.assert_array_equal(fast.adapted_parameters()["cogging"], ref._cog)
    assert np.any(fast.adapted_parameters()["cogging"] != 0.0)


def test_off_by_default_and_then_the_coefficients_stay_zero():
    ctrl = AACAController()
    assert not ctrl.gains.cogging_compensation
    run_case(ctrl, reference=VALIDATION_REFERENCES[0])
    assert np.all(ctrl.adapted_parameters()["cogging"] == 0.0)


@pytest.mark.parametrize("reference", VALIDATION_REFERENCES, ids=["constant", "sinusoid", "staircase"])
def test_cogging_compensation_learns_the_cogging_and_removes_most_of_the_error(reference):
    """On validation references (no suite case): the (sin, cos) estimate has the cogging's magnitude."""
    plain = run_case(AACAController(), reference=reference).metrics["rms_error_nm"]
    ctrl = AACAController(gains=CC)
    cc = run_case(ctrl, reference=reference).metrics["rms_error_nm"]
    assert cc < plain / 5.0, (plain, cc)  # measured: about 21 nm -> 1 nm
    amp = ctrl.params.screw_motor.cogging_amplitude_n_m
    coef = ctrl.adapted_parameters()["cogging"]
    for k in (0, 2):  # screw, nut: |estimate| within 30 % of the amplitude (ripple and phase lag add to it)
        assert 0.7 * amp < np.hypot(coef[k], coef[k + 1]) < 1.3 * amp, coef


def test_cogging_free_plant_is_not_harmed():
    plant = {"screw_motor": {"cogging_amplitude_n_m": 0.0, "ripple_fraction": 0.0},
             "nut_motor": {"cogging_amplitude_n_m": 0.0, "ripple_fraction": 0.0}}
    ref = VALIDATION_REFERENCES[1]
    plain = run_case(AACAController(), reference=ref, plant=plant).metrics["rms_error_nm"]
    cc = run_case(AACAController(gains=CC), reference=ref, plant=plant).metrics["rms_error_nm"]
    assert cc < 1.1 * plain, (plain, cc)
