"""regime-map on the axes: every axis and level is covered, rows are evaluate's numbers, each drive its strongest."""

import json
import math

import pytest

from ddhls_gym.cli import main
from ddhls_gym.studies.evaluate import evaluate_cases
from ddhls_gym.studies.regime_axes import AXES, INTERACTIONS, NOMINAL, condition_params, reference_of
from ddhls_gym.task.controllers import make_controller


@pytest.fixture(scope="module")
def axes_map(tmp_path_factory):
    out = tmp_path_factory.mktemp("axes")
    assert main(["regime-map", "--quiet", "--json", str(out / "m.json"), "--plot", str(out / "m.png")]) == 0
    return json.loads((out / "m.json").read_text()), out


def test_the_map_moves_every_axis_through_its_levels_with_both_drives(axes_map):
    data, out = axes_map
    rows, strongest = data["rows"], data["strongest"]
    assert data["env_id"] == "ddhls_gym/DDHLS-v3" and (out / "m.png").stat().st_size > 5_000
    for axis, levels in AXES.items():
        seen = {r["level"] for r in rows if r["axis"] == axis} | {NOMINAL[axis]}
        assert seen == set(levels), axis
        drives = {r["drive_mode"] for r in rows if r["axis"] == axis}
        assert drives == ({"dual"} if axis == "bias_rpm" else {"dual", "single"}), axis
    assert len([r for r in rows if r["axis"] == "interaction"]) == len(INTERACTIONS) * 2 * len(
        {strongest["dual"], "aaca"})
    # the strongest controller of each drive is the best on its validation runs, and every row has it and AACA
    for drive in ("dual", "single"):
        scores = strongest["validation"][drive]
        assert strongest[drive] == min(scores, key=scores.get)
        assert {r["controller"] for r in rows if r["drive_mode"] == drive} == {strongest[drive], "aaca"}
    for s in data["summary"]:
        assert s["winner"] == ("dual" if s["dual_rms_error_nm"] < s["single_rms_error_nm"] else "single")
    # the conditions change the plant as their axis says
    preload = next(r for r in rows if r["axis"] == "screw_support_preload_n" and r["level"] == 5000.0)
    assert preload["screw_bearing_coulomb_n_m"] == pytest.approx(2 * 0.125)
    slotless = next(r for r in rows if r["axis"] == "motor_class" and r["level"] == "slotless")
    assert slotless["cogging_amplitude_n_m"] == 0.0


@pytest.mark.parametrize("axis, level, drive", [("servo_rate_hz", 1000.0, "dual"),
                                                ("torque_interface", "per_mille", "single"),
                                                ("reference", "reversal", "dual"),
                                                ("screw_support_preload_n", 5000.0, "single")])
def test_a_row_is_evaluates_number_for_its_plant_reference_and_bias(axes_map, axis, level, drive):
    rows = axes_map[0]["rows"]
    row = next(r for r in rows if r["axis"] == axis and r["level"] == level and r["drive_mode"] == drive
               and r["controller"] == "aaca")
    condition = {**NOMINAL, axis: level}
    plant = condition_params(condition)
    kwargs = {"bias_rad_s": NOMINAL["bias_rpm"] / 60 * 2 * math.pi} if drive == "dual" else None
    run = evaluate_cases(lambda: make_controller("aaca", plant, drive_mode=drive), [], [0], plant=plant,
                         drive_mode=drive, reference=reference_of(condition), env_kwargs=kwargs, version=3)[0]
    assert row["rms_error_nm"] == run.metrics["rms_error_nm"]
    assert row["max_abs_error_nm"] == run.metrics["max_abs_error_nm"]


def test_a_slower_servo_loop_gets_the_bandwidth_its_lag_allows():
    """The v3 gains (50 Hz at a 0.5 ms loop lag) would limit-cycle on a 2 kHz servo; the lag rule halves them."""
    from ddhls_gym.baselines.tuned import TUNED, loop_lag_s, tuned_constants

    plant = condition_params({**NOMINAL, "servo_rate_hz": 2000.0})
    assert plant.plant_period_s == 5e-4 and loop_lag_s(plant) == pytest.approx(1e-3)
    assert tuned_constants(plant).bandwidth_hz == pytest.approx(TUNED["v3"].bandwidth_hz / 2)
    assert tuned_constants(condition_params(NOMINAL)) == TUNED["v3"]


def test_quick_is_an_option_of_the_grid(capsys):
    assert main(["regime-map", "--quick"]) == 2
    assert "--grid" in capsys.readouterr().err
