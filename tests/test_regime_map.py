"""regime-map: its rows are evaluate's numbers for the same conditions; the CLI writes JSON and a heat map."""

import json
import math

import pytest

from ddhls_gym.cli import main
from ddhls_gym.studies.evaluate import design_plant, evaluate_cases
from ddhls_gym.studies.regime_map import condition_plant, reference_for, run_condition, summarize_regimes
from ddhls_gym.task.controllers import make_controller


@pytest.fixture(scope="module")
def quick_map(tmp_path_factory):
    out = tmp_path_factory.mktemp("regime")
    assert main(["regime-map", "--grid", "--quick", "--quiet", "--json", str(out / "map.json"),
                 "--plot", str(out / "map.png")]) == 0
    return json.loads((out / "map.json").read_text()), out


def test_the_map_covers_every_dimension_and_writes_the_heat_map(quick_map):
    data, out = quick_map
    rows = data["rows"]
    assert (out / "map.png").stat().st_size > 10_000
    assert {r["drive_mode"] for r in rows} == {"dual", "single"}
    assert {r["motor_class"] for r in rows} == {"slotless", "compensated", "slotted"}
    assert sorted({r["cogging_amplitude_n_m"] for r in rows})[0] == 0.0
    assert len({r["feed_m_s"] for r in rows}) == 2 and len({r["controller"] for r in rows}) == 2
    assert len({r["bias_rad_s"] for r in rows if r["drive_mode"] == "dual"}) == 2
    assert len(rows) == 3 * 2 * 2 * 3  # classes x feeds x controllers x (two dual biases + single)
    for s in data["summary"]:
        assert s["winner"] == ("dual" if s["dual_rms_error_nm"] < s["single_rms_error_nm"] else "single")


@pytest.mark.parametrize("drive_mode", ["dual", "single"])
def test_rows_reproduce_evaluate_on_the_same_suite_case(quick_map, drive_mode):
    """The compensated class at 60 rpm is the v2 plant at the env's bias rule: ``low-speed/<feed>`` exactly."""
    rows = quick_map[0]["rows"]
    plant = design_plant(None)
    for feed, case in ((100e-9, "low-speed/100nm_s"), (10e-6, "low-speed/10um_s")):
        row = next(r for r in rows if r["controller"] == "aaca" and r["drive_mode"] == drive_mode
                   and r["motor_class"] == "compensated" and r["feed_m_s"] == feed
                   and r["bias_rad_s"] in (0.0, 2 * math.pi))
        run = evaluate_cases(lambda: make_controller("aaca", plant, drive_mode=drive_mode), [case], [0],
                             drive_mode=drive_mode)[0]
        assert row["rms_error_nm"] == run.metrics["rms_error_nm"]
        assert row["max_abs_error_nm"] == run.metrics["max_abs_error_nm"]


def test_a_row_reproduces_evaluate_on_another_plant_and_bias():
    plant = condition_plant("slotted")
    row = run_condition("pid", "dual", 1e-6, "slotted", 30.0)
    run = evaluate_cases(lambda: make_controller("pid", plant), [], [0], plant=plant, reference=reference_for(1e-6),
                         env_kwargs={"bias_rad_s": 30.0})[0]
    assert row["rms_error_nm"] == run.metrics["rms_error_nm"]
    assert row["cogging_amplitude_n_m"] == pytest.approx(0.0127)


def test_summary_pairs_each_dual_row_with_its_single_drive():
    rows = [{"drive_mode": "single", "controller": "pid", "motor_class": "x", "feed_m_s": 1.0, "bias_rad_s": 0.0,
             "rms_error_nm": 2.0},
            {"drive_mode": "dual", "controller": "pid", "motor_class": "x", "feed_m_s": 1.0, "bias_rad_s": 6.0,
             "rms_error_nm": 1.0}]
    (s,) = summarize_regimes(rows)
    assert s["dual_over_single"] == 0.5 and s["winner"] == "dual"
