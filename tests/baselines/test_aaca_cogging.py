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


def _gated_lockstep(plant, seconds=1.5, drive_mode="dual"):
    """The compiled and the reference v2 AACA+CC with its tuned noise gate, stepped together on ``plant``."""
    from ddhls_gym.baselines.aaca import make_aaca
    from ddhls_gym.studies.evaluate import design_plant

    model = design_plant(None)
    fast, ref = (make_aaca(model, gains={"cogging_compensation": True}, drive_mode=drive_mode) for _ in range(2))
    assert fast.gains.cogging_gate_margin > 0.0  # the v2 design gates its cogging law
    env = gym.make("ddhls_gym/DDHLS-v2", reference=VALIDATION_REFERENCES[0], plant=plant, episode_s=seconds,
                   drive_mode=drive_mode)
    obs, _ = env.reset(seed=3)
    step_in_lockstep(fast, ref, env, obs, int(seconds * 1000) - 10)
    np.testing.assert_array_equal(fast.adapted_parameters()["cogging"], ref._cog)
    return fast, ref


def test_the_gated_cogging_law_equals_its_python_reference_and_adapts_where_there_is_cogging():
    from ddhls_gym.baselines import aaca_kernel as K

    fast, ref = _gated_lockstep(None)
    np.testing.assert_array_equal(fast._state[K.S_CCG:K.S_SCRATCH], ref._cog_gate)
    cog = fast.adapted_parameters()["cogging"]
    amp = fast.params.screw_motor.cogging_amplitude_n_m
    assert np.hypot(cog[0], cog[1]) > 0.3 * amp, cog  # the gate opened on the nominal plant's cogging


def test_the_gate_keeps_the_cogging_law_still_where_there_is_no_cogging():
    """Slotless motors, no ripple, calibrated current sensors: the estimate stays far below any real cogging."""
    from ddhls_gym.studies.tuning import VALIDATION_SLOTLESS

    plant = {k: v for k, v in VALIDATION_SLOTLESS.items() if k != "guide"}
    fast, _ = _gated_lockstep(plant)
    cog = fast.adapted_parameters()["cogging"]
    assert np.hypot(cog[0], cog[1]) < 0.05 * fast.params.screw_motor.cogging_amplitude_n_m, cog


def test_on_a_shaft_too_slow_for_the_bands_the_law_adapts_ungated():
    """The single drive's screw turns at the feed: the gate's bands cannot separate, so the gate stands aside."""
    fast, _ = _gated_lockstep(None, drive_mode="single")
    ungated, ref = (AACAController(fast.params, AACAGains(**{**vars(fast.gains), "cogging_gate_margin": 0.0}),
                                   drive_mode="single", control_period_s=fast.dt) for _ in range(2))
    env = gym.make("ddhls_gym/DDHLS-v2", reference=VALIDATION_REFERENCES[0], episode_s=1.5, drive_mode="single")
    obs, _ = env.reset(seed=3)
    step_in_lockstep(ungated, ref, env, obs, 1490)
    np.testing.assert_array_equal(fast.adapted_parameters()["cogging"], ungated.adapted_parameters()["cogging"])
    assert np.any(fast.adapted_parameters()["cogging"][:2] != 0.0)


def test_a_gate_margin_below_one_is_refused():
    from ddhls_gym.errors import ConfigError

    with pytest.raises(ConfigError, match="cogging_gate_margin"):
        AACAGains(cogging_gate_margin=0.5)
    assert AACAGains(cogging_gate_margin=0.0).cogging_gate_margin == 0.0
