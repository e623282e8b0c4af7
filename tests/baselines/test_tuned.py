"""The baselines' constants per plant generation, and AACA+CC's phase-compensated law on the v2 plant."""

import math

import gymnasium as gym
import numpy as np
import pytest

import ddhls_gym  # noqa: F401
from ddhls_gym.baselines.aaca import AACAGains, make_aaca, tuned_gains
from ddhls_gym.baselines.tuned import TUNED
from ddhls_gym.errors import ConfigError
from ddhls_gym.studies.evaluate import design_plant, run_case
from ddhls_gym.studies.regime_map import condition_plant, reference_for
from ddhls_gym.studies.tuning import tune_aaca, tune_aaca_cogging, tune_aaca_cogging_gate

from .lockstep import step_in_lockstep


def test_v2_adaptation_rate_is_what_the_documented_procedure_chooses():
    chosen, rows = tune_aaca(version=2)
    assert chosen == TUNED["v2"].adaptation_rate
    assert any(not r["admissible"] for r in rows)


def test_v2_cogging_rate_is_what_the_documented_procedure_chooses():
    chosen, _ = tune_aaca_cogging(version=2)
    assert chosen == TUNED["v2"].cogging_rate


@pytest.mark.slow
@pytest.mark.parametrize("version", [1, 2, 3])
def test_the_single_drive_cogging_rate_is_what_the_procedure_chooses_on_the_single_drive(version):
    assert tune_aaca_cogging(version=version, drive_mode="single")[0] == TUNED[f"v{version}"].cogging_rate_single
    assert make_aaca(design_plant(None, version), drive_mode="single").gains.cogging_rate == (
        TUNED[f"v{version}"].cogging_rate_single)


@pytest.mark.slow
def test_v3_rates_are_what_the_documented_procedures_choose():
    assert tune_aaca(version=3)[0] == TUNED["v3"].adaptation_rate
    assert tune_aaca_cogging(version=3)[0] == TUNED["v3"].cogging_rate


@pytest.mark.slow
@pytest.mark.parametrize("version", [2, 3])
def test_the_cogging_gate_margin_is_what_its_documented_procedure_chooses(version):
    """At the tuned cogging rate; and the rate, chosen with the gate, is its own procedure's (a fixed point)."""
    chosen, rows = tune_aaca_cogging_gate(version=version)
    assert chosen == TUNED[f"v{version}"].cogging_gate_margin
    assert all(r["slotless_ratio_to_aaca"] <= 1.05 for r in rows if r["cogging_gate_margin"] == chosen)


def test_the_v3_plant_is_its_own_generation_and_takes_its_gains():
    from ddhls_gym.baselines.pid import make_pid
    from ddhls_gym.baselines.tuned import plant_generation
    from ddhls_gym.physics.presets import plant_preset

    v3 = plant_preset("v3")
    assert plant_generation(v3) == "v3"
    assert plant_generation(v3.replace(**{"drive.servo_period_s": 0.0, "integrator.substeps": 16})) == "v2"
    flat = v3.replace(**{"drive.servo_period_s": 0.0, "integrator.control_period_s": 250e-6})  # the same 4 kHz loop
    assert plant_generation(flat) == "v3"
    aaca = make_aaca(v3)
    assert (aaca.gains.bandwidth_hz, aaca.gains.adaptation_rate, aaca.gains.cogging_rate) == (
        TUNED["v3"].bandwidth_hz, TUNED["v3"].adaptation_rate, TUNED["v3"].cogging_rate)
    assert aaca.dt == make_pid(v3).dt == v3.plant_period_s


def test_a_controller_takes_its_plant_generations_gains_and_explicit_ones_win():
    v2 = make_aaca()
    assert (v2.gains.bandwidth_hz, v2.gains.adaptation_rate) == (TUNED["v2"].bandwidth_hz, TUNED["v2"].adaptation_rate)
    v1 = make_aaca(design_plant(None, 1))
    assert (v1.gains.bandwidth_hz, v1.gains.adaptation_rate) == (TUNED["v1"].bandwidth_hz, TUNED["v1"].adaptation_rate)
    assert make_aaca(gains={"adaptation_rate": 0.3}).gains.adaptation_rate == 0.3
    with pytest.raises(ConfigError, match="bogus"):
        tuned_gains(design_plant(None), bogus=1.0)


def test_compiled_phase_compensated_cogging_law_equals_the_python_reference_bit_for_bit():
    plant = design_plant(None)
    gains = tuned_gains(plant, cogging_compensation=True)
    fast, ref = (make_aaca(plant, gains=gains, bias_rad_s=21.0) for _ in range(2))
    assert fast._cog_tau > 0.0  # the phase compensation is on for the v2 plant
    env = gym.make("ddhls_gym/DDHLS-v2", reference=reference_for(1e-6), bias_rad_s=21.0, episode_s=1.0)
    obs, _ = env.reset(seed=1)
    step_in_lockstep(fast, ref, env, obs, 800)
    np.testing.assert_array_equal(fast.adapted_parameters()["cogging"], ref._cog)


def test_phase_compensation_keeps_the_cogging_law_stable_at_a_bias_no_suite_uses():
    """Slotted motors at 200 rpm, 1 µm/s: the gradient law without the loop's phase diverges (measured
    2.39 µm at the tuned rate); with it the error stays near AACA's (measured 24.5 nm)."""
    plant = condition_plant("slotted")
    bias = 200 / 60 * 2 * math.pi

    def rms(**gains):
        ctrl = make_aaca(plant, gains={"cogging_compensation": True, **gains})
        return run_case(ctrl, reference=reference_for(1e-6), plant=plant,
                        env_kwargs={"bias_rad_s": bias}).metrics["rms_error_nm"]

    phased, plain = rms(), rms(cogging_phase_compensation=False)
    assert phased < 60.0 and plain > 500.0, (phased, plain)


def test_the_v1_design_is_kept_as_published():
    gains = AACAGains(cogging_compensation=True)
    ctrl = make_aaca(design_plant(None, 1), gains=gains)
    assert ctrl._cog_tau < 0.0 and ctrl._cog_lead == [0.0, 0.0]


def test_the_cogging_law_holds_still_near_the_axial_mode():
    """On the compliant v2 plant the estimate adapts only below 0.7 of the 345 Hz mode (about 400 rpm)."""
    from ddhls_gym.baselines.aaca import COGGING_MODE_FRACTION
    from ddhls_gym.physics.drivetrain import axial_mode

    plant = design_plant(None)
    mode_hz, _ = axial_mode(plant, "dual")
    assert make_aaca(plant, gains={"cogging_compensation": True})._cog_wmax == pytest.approx(
        2 * math.pi * COGGING_MODE_FRACTION * mode_hz)
    estimates = {}
    for rpm in (300, 600):
        ctrl = make_aaca(plant, gains={"cogging_compensation": True})
        run_case(ctrl, reference=reference_for(1e-6), env_kwargs={"bias_rad_s": rpm / 60 * 2 * math.pi})
        estimates[rpm] = ctrl.adapted_parameters()["cogging"]
    assert np.any(estimates[300] != 0.0)
    assert np.all(estimates[600] == 0.0)


@pytest.mark.slow  # about 6 min: twelve gate settings on the validation and slotless plants
def test_the_noise_gate_is_what_its_documented_procedure_chooses():
    from ddhls_gym.studies.tuning import tune_afc_gate
    from ddhls_gym.task.noise_gate import GATE_MARGIN, GATE_WARMUP_S

    chosen, rows = tune_afc_gate(version=2)
    assert chosen == (GATE_MARGIN, GATE_WARMUP_S)
    assert any(not r["admissible"] for r in rows)


@pytest.mark.slow  # a few minutes per generation
@pytest.mark.parametrize("version", [1, 2, 3])
def test_the_canceller_gain_is_what_its_documented_procedure_chooses(version):
    from ddhls_gym.studies.tuning import tune_afc

    assert tune_afc(version=version)[0] == TUNED[f"v{version}"].afc_gain
