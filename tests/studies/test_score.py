"""The normalised score: 0 = the reference controller (AACA), 1 = its disturbance-free bound (``budget``'s)."""

from __future__ import annotations

import json

import gymnasium as gym
import numpy as np
import pytest

import ddhls_gym  # noqa: F401
from ddhls_gym.cli import main
from ddhls_gym.errors import ConfigError
from ddhls_gym.studies import score as score_module
from ddhls_gym.studies.budget import error_budget
from ddhls_gym.studies.evaluate import design_plant, evaluate_cases, run_case
from ddhls_gym.studies.score import REFERENCE_CONTROLLER, bound_overrides, case_matrix, reference_and_bound
from ddhls_gym.studies.statistics import MIN_HEADROOM_FRACTION, normalized_score
from ddhls_gym.task.controllers import controller_factory
from ddhls_gym.task.suites import list_cases

CASES = ["low-speed/100nm_s", "low-speed/1um_s"]  # 3 s each on DDHLS-v3
SLOTTED = "robust/1um_s__slotted_motors"  # its plant condition sets both motors' cogging amplitude
SLOTLESS = "robust/1um_s__slotless_motors"  # the same condition with no cogging


# --- normalized_score on analytic arrays -----------------------------------------------------------------------


def test_the_score_is_zero_at_the_reference_one_at_the_bound_and_linear_between():
    base, bound = np.array([10.0, 20.0]), np.array([0.0, 10.0])
    half = normalized_score([[5.0, 15.0]], base, bound)
    assert half["normalized_score"] == 0.5 and half["normalized_score_mean"] == 0.5
    assert half["normalized_score_ci_low"] == half["normalized_score_ci_high"] == 0.5  # one run: the point
    assert normalized_score([base], base, bound)["normalized_score"] == 0.0
    assert normalized_score([bound], base, bound)["normalized_score"] == 1.0
    assert normalized_score([[15.0, 25.0]], base, bound)["normalized_score"] == -0.5  # worse than the reference
    assert normalized_score([[-1.0, 9.0]], base, bound)["normalized_score"] == pytest.approx(1.1)  # past the bound


def test_the_headroom_and_the_means_are_over_runs_and_cases():
    result = normalized_score([[5.0, 15.0], [7.0, 11.0]], [10.0, 20.0], [0.0, 10.0])
    assert result["headroom_nm"] == pytest.approx(np.mean([5.0, 5.0, 7.0, 1.0]))
    assert result["bound_rms_nm"] == 5.0 and result["base_rms_nm"] == 15.0
    assert result["normalized_score_mean"] == pytest.approx(np.mean([0.5, 0.5, 0.3, 0.9]))
    assert (result["n_cases_scored"], result["unscored_cases"]) == (2, [])
    assert json.loads(json.dumps(result)) == result  # plain JSON types


def test_several_runs_give_a_bootstrap_ci_around_the_iqm():
    rng = np.random.default_rng(1)
    base, bound = np.array([10.0, 20.0, 40.0]), np.array([2.0, 4.0, 8.0])
    scores = bound + (base - bound) * rng.uniform(0.1, 0.9, size=(8, 3))
    result = normalized_score(scores, base, bound)
    norm = (base - scores) / (base - bound)
    assert result["normalized_score"] == pytest.approx(float(np.mean(np.sort(norm.ravel())[6:18])))  # the IQM
    low, point, high = result["normalized_score_ci_low"], result["normalized_score"], result["normalized_score_ci_high"]
    assert low < point < high
    assert low >= 0.1 and high <= 0.9
    assert normalized_score(scores, base, bound) == result  # a fixed bootstrap seed
    assert normalized_score(scores, base, bound, seed=5)["normalized_score_ci_low"] != low


def test_a_case_within_the_headroom_fraction_of_its_bound_is_not_scored():
    assert MIN_HEADROOM_FRACTION == 0.05
    base, bound = np.array([10.0, 20.0, 20.0]), np.array([9.6, 10.0, 19.0])  # spans 4 %, 50 %, exactly 5 %
    result = normalized_score([[9.8, 15.0, 19.5]], base, bound)
    assert (result["n_cases_scored"], result["unscored_cases"]) == (2, [0])
    assert result["normalized_score"] == pytest.approx(0.5)  # cases 1 and 2 only, each 0.5
    assert result["headroom_nm"] == pytest.approx(np.mean([0.2, 5.0, 0.5]))  # every case
    assert result["base_rms_nm"] == pytest.approx(50.0 / 3.0)


def test_no_case_scored_gives_no_score_and_still_the_headroom():
    result = normalized_score([[10.0, 20.0]], [10.0, 20.0], [10.0, 19.5])
    assert result["unscored_cases"] == [0, 1] and result["n_cases_scored"] == 0
    for key in ("normalized_score", "normalized_score_ci_low", "normalized_score_ci_high", "normalized_score_mean"):
        assert result[key] is None  # JSON null
    assert result["headroom_nm"] == pytest.approx(0.25)
    assert json.loads(json.dumps(result, allow_nan=False)) == result


@pytest.mark.parametrize(("scores", "base", "bound"), [
    ([[1.0, 2.0, 3.0]], [2.0, 3.0], [0.0, 1.0]),  # more cases in the scores
    ([1.0, 2.0], [2.0, 3.0], [0.0, 1.0]),  # one-dimensional scores
    ([[1.0, 2.0]], [2.0, 3.0], [0.0]),  # a bound per case missing
])
def test_mismatched_shapes_raise_value_error(scores, base, bound):
    with pytest.raises(ValueError, match="do not match"):
        normalized_score(scores, base, bound)


def test_case_matrix_averages_seeds_in_the_order_of_the_cases():
    records = [{"case": "a", "rms_error_nm": 1.0}, {"case": "b", "rms_error_nm": 4.0},
               {"case": "a", "rms_error_nm": 3.0}]
    np.testing.assert_array_equal(case_matrix(records, ["b", "a"]), [4.0, 2.0])
    with pytest.raises(KeyError):
        case_matrix(records, ["c"])


# --- the reference and its bound --------------------------------------------------------------------------------


def test_the_bound_removes_every_motor_harmonic_and_the_drives_errors_of_the_v3_plant():
    overrides = bound_overrides(design_plant(None, 3))
    for motor in ("screw_motor", "nut_motor"):
        for key in ("cogging_amplitude_n_m", "ripple_fraction", "current_offset_fraction", "current_gain_mismatch",
                    "current_noise_n_m"):
            assert overrides[f"{motor}.{key}"] == 0.0
    assert overrides["drive.torque_interface"] == "ideal"
    assert "integrator.computation_delay_periods" not in overrides  # the delay is not a removable disturbance


def test_the_bound_of_a_case_without_plant_condition_is_budgets_bit_for_bit():
    ref = reference_and_bound(CASES, [0], version=3)
    budget = error_budget(lambda p: controller_factory("aaca", p), "low-speed", controller="aaca", version=3,
                          cases=CASES, mechanisms=["cogging"])
    assert np.mean([r["rms_error_nm"] for r in ref["bound"]]) == budget["bound_rms_nm"]
    assert np.mean([r["rms_error_nm"] for r in ref["base"]]) == budget["full_rms_nm"]
    assert ref["bound_overrides"] == budget["bound_overrides"]
    assert ref["controller"] == REFERENCE_CONTROLLER == "aaca"
    assert [(r["case"], r["seed"]) for r in ref["bound"]] == [(c, 0) for c in CASES]
    for base, bound in zip(ref["base"], ref["bound"], strict=True):
        assert bound["rms_error_nm"] < 0.1 * base["rms_error_nm"]  # measured 0.35 nm against 16.7 nm


def test_given_base_records_are_returned_as_they_are_and_the_reference_is_not_run(monkeypatch):
    calls = []
    real = score_module.evaluate_cases

    def counting(*args, **kwargs):
        calls.append(kwargs.get("plant_overrides"))
        return real(*args, **kwargs)

    monkeypatch.setattr(score_module, "evaluate_cases", counting)
    mine = [{"case": CASES[0], "seed": 0, "rms_error_nm": 123.0, "max_abs_error_nm": 456.0,
             "mean_abs_error_nm": 1.0, "p95_abs_error_nm": 2.0, "terminated": False}]
    ref = reference_and_bound(CASES[:1], [0], version=3, base_records=mine)
    assert ref["base"] == mine and ref["base"][0] is mine[0]
    assert len(calls) == 1 and calls[0] == ref["bound_overrides"]  # the bound's run only
    assert len(ref["bound"]) == 1 and ref["bound"][0]["rms_error_nm"] < 1.0


def test_a_case_that_sets_a_disturbance_is_bounded_without_it():
    """The overrides go over the case's plant condition: the slotted and slotless cases share one bound."""
    ref = reference_and_bound([SLOTTED, SLOTLESS], [0], version=3)
    base = {r["case"]: r["rms_error_nm"] for r in ref["base"]}
    bound = {r["case"]: r["rms_error_nm"] for r in ref["bound"]}
    assert base[SLOTTED] > 5.0 * base[SLOTLESS]  # measured 50 nm against 2.9 nm: the case's cogging counts
    assert bound[SLOTTED] == bound[SLOTLESS]
    assert bound[SLOTTED] < 0.2 * base[SLOTLESS]  # measured 0.35 nm against 2.9 nm


# --- the reset option plant_overrides ---------------------------------------------------------------------------


@pytest.fixture
def slotted_env():
    env = gym.make("ddhls_gym/DDHLS-v3", task=SLOTTED)
    yield env
    env.close()


def test_plant_overrides_go_over_the_cases_plant_condition(slotted_env):
    env = slotted_env.unwrapped
    slotted_env.reset(seed=0)
    assert env.episode.params.screw_motor.cogging_amplitude_n_m == pytest.approx(0.0127)  # the case's value
    slotted_env.reset(seed=0, options={"plant_overrides": {"screw_motor.cogging_amplitude_n_m": 0.0}})
    assert env.episode.params.screw_motor.cogging_amplitude_n_m == 0.0
    assert env.episode.params.nut_motor.cogging_amplitude_n_m == pytest.approx(0.0127)  # not overridden
    assert env.episode.params.screw_motor.pole_pairs == 4  # the rest of the case's condition holds
    slotted_env.reset(seed=0)
    assert env.episode.params.screw_motor.cogging_amplitude_n_m == pytest.approx(0.0127)  # for that reset only


def test_plant_overrides_reach_the_physics():
    """The slotted case with its cogging overridden to 0 runs exactly as the slotless case."""
    make = controller_factory("aaca", design_plant(None, 3))
    zero = {"screw_motor.cogging_amplitude_n_m": 0.0, "nut_motor.cogging_amplitude_n_m": 0.0}
    overridden = run_case(make(), case=SLOTTED, version=3, plant_overrides=zero)
    slotless = run_case(make(), case=SLOTLESS, version=3)
    assert overridden.metrics == slotless.metrics
    np.testing.assert_array_equal(overridden.error_m, slotless.error_m)
    batched = evaluate_cases(make, [SLOTTED], [0], version=3, plant_overrides=zero)
    assert batched[0].metrics == slotless.metrics


@pytest.mark.parametrize(("overrides", "named"), [
    ("screw_motor.cogging_amplitude_n_m=0", "plant_overrides"),
    ([("screw_motor.cogging_amplitude_n_m", 0.0)], "plant_overrides"),
    ({"screw_motor.cogging_amplitud_n_m": 0.0}, "screw_motor.cogging_amplitud_n_m"),
    ({"no_section.key": 0.0}, "no_section"),
    ({"screw_motor.cogging_amplitude_n_m": -1.0}, "screw_motor.cogging_amplitude_n_m"),
])
def test_bad_plant_overrides_are_refused_naming_them_and_leave_the_env_usable(slotted_env, overrides, named):
    obs, _ = slotted_env.reset(seed=3)
    action = np.zeros(2, dtype=np.float32)
    for _ in range(5):
        before = slotted_env.step(action)[0]
    with pytest.raises(ConfigError, match=named):
        slotted_env.reset(seed=0, options={"plant_overrides": overrides})
    after = slotted_env.step(action)[0]  # the episode goes on from where it was

    twin = gym.make("ddhls_gym/DDHLS-v3", task=SLOTTED)
    np.testing.assert_array_equal(twin.reset(seed=3)[0], obs)
    for _ in range(5):
        twin_before = twin.step(action)[0]
    np.testing.assert_array_equal(twin_before, before)
    np.testing.assert_array_equal(twin.step(action)[0], after)
    twin.close()
    again, _ = slotted_env.reset(seed=3)
    np.testing.assert_array_equal(again, obs)


# --- the command line -------------------------------------------------------------------------------------------


def test_evaluate_score_writes_the_score_block(tmp_path, capsys):
    out = tmp_path / "afc.json"
    assert main(["evaluate", "--controller", "aaca-afc", "--suite", "low-speed", "--env-version", "3", "--score",
                 "--json", str(out), "--quiet"]) == 0
    data = json.loads(out.read_text(encoding="utf-8"))
    cases = [c.name for c in list_cases("low-speed", 3)]
    assert [r["case"] for r in data["cases"]] == cases
    block = data["score"]
    assert block["reference"] == "aaca" and block["bound"].startswith("aaca")
    assert 0.0 < block["normalized_score"] <= 1.0  # measured 0.957
    assert block["bound_rms_nm"] < block["base_rms_nm"]  # measured 0.35 nm and 16.7 nm
    assert block["n_cases_scored"] == len(cases) and block["unscored_cases"] == []
    own = np.array([[r["rms_error_nm"] for r in data["cases"]]])
    assert block["headroom_nm"] == pytest.approx(float(np.mean(own)) - block["bound_rms_nm"])
    assert block["bound_overrides"] == bound_overrides(design_plant(None, 3))
    printed = capsys.readouterr().out
    assert "normalised score" in printed and "headroom" in printed


def test_evaluate_score_of_the_reference_is_zero(tmp_path):
    out = tmp_path / "aaca.json"
    assert main(["evaluate", "--controller", "aaca", "--suite", "micro-step", "--env-version", "3", "--score",
                 "--json", str(out), "--quiet"]) == 0
    block = json.loads(out.read_text(encoding="utf-8"))["score"]
    scored = block["n_cases_scored"]
    assert scored > 0, block
    assert block["normalized_score"] == 0.0 and block["headroom_nm"] > 0.0


def test_evaluate_score_with_a_reference_csv_is_an_error_naming_score(tmp_path, capsys):
    csv = tmp_path / "ref.csv"
    csv.write_text("time_s,position_m\n0.0,0.0\n1.0,1e-6\n", encoding="utf-8")
    assert main(["evaluate", "--controller", "aaca", "--reference", str(csv), "--env-version", "3",
                 "--score", "--quiet"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("ddhls-gym: error:") and err.count("\n") == 1
    assert "--score" in err
