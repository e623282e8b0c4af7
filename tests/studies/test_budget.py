"""``ddhls-gym budget``: each row is ``evaluate`` on the plant without that mechanism, bit for bit."""

from __future__ import annotations

import dataclasses
import json
import math
import pathlib
import subprocess
import sys

import pytest

from ddhls_gym.cli import main
from ddhls_gym.errors import ConfigError
from ddhls_gym.studies.budget import (
    MECHANISMS,
    Mechanism,
    error_budget,
    find_mechanism,
    has_key,
    mechanism_table_markdown,
    variance_share,
)
from ddhls_gym.studies.evaluate import design_plant, evaluate_cases, summarize
from ddhls_gym.task.controllers import controller_factory

ROOT = pathlib.Path(__file__).resolve().parents[2]
CASE = "low-speed/1um_s"  # 3 s


def aaca_factory(params):
    return controller_factory("aaca", params)


def evaluate_rms(overrides, controller="aaca", cases=(CASE,), seeds=(0,)):
    """``evaluate``'s summary RMS with ``overrides`` read onto the v2 plant (as ``evaluate --plant`` reads a file)."""
    plant = design_plant(None)
    plant = plant.replace(**overrides) if overrides else plant
    make = controller_factory(controller, plant)
    runs = evaluate_cases(make, list(cases), list(seeds), plant=plant if overrides else None)
    return summarize(runs)["rms_error_nm"]


@pytest.fixture(scope="module")
def budget():
    return error_budget(aaca_factory, "low-speed", controller="aaca", cases=[CASE])


def row_of(result, name):
    return next(r for r in result["rows"] if r["mechanism"] == name)


def test_full_rms_is_evaluates_summary(budget):
    assert budget["full_rms_nm"] == evaluate_rms({})


@pytest.mark.parametrize("name", ["cogging", "computation delay"])  # one in the common batch, one in its own
def test_a_row_is_evaluate_with_that_mechanism_removed_bit_for_bit(budget, name):
    row = row_of(budget, name)
    assert row["present"] and row["overrides"]
    assert row["rms_nm"] == evaluate_rms(row["overrides"])


def test_the_bound_is_evaluate_with_every_disturbance_removed(budget):
    in_bound = {}
    for row in budget["rows"]:
        if row["in_bound"]:
            in_bound.update(row["overrides"])
    assert budget["bound_overrides"] == in_bound
    assert budget["bound_rms_nm"] == evaluate_rms(in_bound)
    assert budget["bound_rms_nm"] < 0.1 * budget["full_rms_nm"]  # cogging dominates AACA's error
    deterministic = {**in_bound, **{k: v for r in budget["rows"] if r["sensor"] for k, v in r["overrides"].items()}}
    assert budget["deterministic_overrides"] == deterministic
    assert budget["deterministic_overrides"]["sensors.grating_noise_m"] == 0.0
    assert budget["deterministic_overrides"]["sensors.grating_resolution_m"] == 1e-12


def test_several_seeds_run_together_and_give_evaluates_mean():
    result = error_budget(aaca_factory, "low-speed", controller="aaca", cases=[CASE], seeds=[0, 1],
                          mechanisms=["ripple"])
    assert result["runs"] == 4 * 2  # the plant, the row, the bound and the deterministic run, two seeds each
    assert result["full_rms_nm"] == evaluate_rms({}, seeds=(0, 1))
    row = row_of(result, "ripple")
    assert row["rms_nm"] == evaluate_rms(row["overrides"], seeds=(0, 1))


def test_shares_and_the_sensor_floor_follow_their_definitions(budget):
    full = budget["full_rms_nm"]
    for row in budget["rows"]:
        assert row["variance_share"] == 1.0 - (row["rms_nm"] / full) ** 2
    bound, det = budget["bound_rms_nm"], budget["deterministic_rms_nm"]
    assert budget["sensor_floor_nm"] == math.sqrt(max(0.0, bound**2 - det**2))
    assert row_of(budget, "cogging")["variance_share"] > 0.9
    assert variance_share(3.0, 0.0) == 0.0


def test_an_absent_mechanism_is_reported_and_costs_no_run(budget):
    row = row_of(budget, "floor vibration")  # the v2 plant has no floor vibration
    assert row == {"mechanism": "floor vibration", "rms_nm": budget["full_rms_nm"], "variance_share": 0.0,
                   "present": False, "in_bound": True, "sensor": False, "overrides": {}, "kept_by_cases": []}
    alone = error_budget(aaca_factory, "low-speed", controller="aaca", cases=[CASE], mechanisms=["Floor-Vibration"])
    assert alone["runs"] == 3  # the plant, the bound, the deterministic run: none for the absent row
    assert [r["mechanism"] for r in alone["rows"]] == ["floor vibration"]
    assert alone["bound_rms_nm"] == budget["bound_rms_nm"]


def test_a_key_the_plant_lacks_makes_its_mechanism_absent():
    plant = design_plant(None)
    assert has_key(plant, "sensors.grating_noise_m")
    assert not has_key(plant, "sensors.no_such_key") and not has_key(plant, "no_section.key")
    newer = Mechanism("newer", "a key of a newer plant", lambda p: {"no_section.key": 0.0, "screw_motor.no_key": 1})
    assert newer.overrides(plant) == {}
    if not has_key(plant, "screw_motor.current_noise_n_m"):
        assert find_mechanism("current noise").overrides(plant) == {}


def test_cases_that_set_a_mechanism_themselves_are_named():
    from ddhls_gym.studies.budget import _kept_by_cases

    keys = [k for k in find_mechanism("ambient drift").removal(design_plant(None))]
    assert _kept_by_cases(keys, ["thermal/cold_start", "thermal/ambient_drift"], 2) == ["thermal/ambient_drift"]


def test_the_registry_is_one_tuple_of_frozen_entries():
    assert isinstance(MECHANISMS, tuple)
    names = [m.name for m in MECHANISMS]
    assert len(set(names)) == len(names)
    assert all(dataclasses.is_dataclass(m) and m.__dataclass_params__.frozen for m in MECHANISMS)
    assert not any(m.in_bound and m.sensor for m in MECHANISMS)
    with pytest.raises(ConfigError, match=r"unknown mechanism 'coging' \(did you mean 'cogging'\?\)"):
        find_mechanism("coging")


def test_the_record_has_the_interfaces_note_keys(budget):
    record = json.loads(json.dumps(budget))  # plain JSON
    for key in ("controller", "suite", "full_rms_nm", "bound_rms_nm", "sensor_floor_nm", "rows",
                "deterministic_rms_nm", "plant", "seeds", "env_id"):
        assert key in record
    assert (record["controller"], record["suite"], record["plant"], record["seeds"], record["env_id"]) == (
        "aaca", "low-speed", None, [0], "ddhls_gym/DDHLS-v2")
    assert [r["mechanism"] for r in record["rows"]] == [m.name for m in MECHANISMS]
    for row in record["rows"]:
        assert {"mechanism", "rms_nm", "variance_share", "present", "in_bound", "overrides"} <= set(row)


def test_the_docs_table_is_the_registrys():
    doc = (ROOT / "docs" / "budget.md").read_text(encoding="utf-8")
    assert mechanism_table_markdown() in doc, "regenerate it with `ddhls-gym budget --list-mechanisms`"


def test_the_command_writes_json_and_png(tmp_path, capsys):
    out, png = tmp_path / "budget.json", tmp_path / "budget.png"
    args = ["budget", "--controller", "aaca", "--suite", "micro-step", "--mechanisms", "cogging", "dead band",
            "--json", str(out), "--plot", str(png), "--quiet"]
    assert main(args) == 0
    record = json.loads(out.read_text(encoding="utf-8"))
    assert [r["mechanism"] for r in record["rows"]] == ["cogging", "dead band"]
    assert record["suite"] == "micro-step" and len(record["cases"]) == 4
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    printed = capsys.readouterr().out
    assert "cogging" in printed and "sensor floor" in printed
    assert not list(tmp_path.glob(".*.tmp"))  # written atomically: no temporary file left


@pytest.mark.parametrize(("argv", "named"), [
    (["--controller", "aaca", "--suite", "no-such-suite"], "no-such-suite"),
    (["--controller", "aaca", "--suite", "low-speed", "--mechanisms", "gear backlash"], "gear backlash"),
    (["--suite", "low-speed"], "--controller"),
    (["--controller", "residual", "--suite", "low-speed"], "needs a model directory"),
])
def test_bad_arguments_are_one_line_naming_them(capsys, argv, named):
    assert main(["budget", *argv, "--quiet"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("ddhls-gym: error:") and err.count("\n") == 1 and named in err


def test_a_bad_controller_name_exits_nonzero_from_the_console():
    proc = subprocess.run([sys.executable, "-m", "ddhls_gym.cli", "budget", "--controller", "lqr", "--suite",
                           "low-speed"], capture_output=True, text=True, check=False)
    assert proc.returncode == 2
    assert proc.stderr.count("\n") == 1 and "'lqr'" in proc.stderr and "--controller" in proc.stderr


class NamesItsEnv:
    """An AACA that names its environment, as a residual policy does: the budget runs it a batch per variant."""

    env_id = "ddhls_gym/DDHLS-v2"
    env_kwargs = None

    def __init__(self, inner):
        self.inner = inner

    def __getattr__(self, name):  # reset, act, match_bias
        return getattr(self.inner, name)


def test_a_controller_naming_its_env_gets_the_same_numbers(budget):
    def factory(params):
        make = aaca_factory(params)
        return lambda: NamesItsEnv(make())

    result = error_budget(factory, "low-speed", controller="aaca", cases=[CASE], mechanisms=["cogging"])
    assert result["env_id"] == "ddhls_gym/DDHLS-v2"
    for key in ("full_rms_nm", "bound_rms_nm", "deterministic_rms_nm"):
        assert result[key] == budget[key]
    assert row_of(result, "cogging") == row_of(budget, "cogging")


def test_a_residual_row_is_evaluate_with_that_mechanism_removed():
    model = str(ROOT / "agents" / "pretrained" / "ppo_seed0")
    loaded = controller_factory("residual", None, model=model)
    result = error_budget(lambda params: loaded, "low-speed", controller="residual", cases=[CASE],
                          mechanisms=["torque resolution"])
    assert result["env_id"] == "ddhls_gym/DDHLSResidual-v2"
    row = row_of(result, "torque resolution")
    for overrides, rms in (({}, result["full_rms_nm"]), (row["overrides"], row["rms_nm"])):
        plant = design_plant(None).replace(**overrides) if overrides else None
        runs = evaluate_cases(loaded, [CASE], [0], plant=plant)
        assert summarize(runs)["rms_error_nm"] == rms
