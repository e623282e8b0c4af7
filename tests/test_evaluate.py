"""Suites and ``ddhls-gym evaluate``: JSON as the interfaces note says, deterministic, clean errors."""

import json

import numpy as np
import pytest

from ddhls_gym.cli import main
from ddhls_gym.errors import ConfigError
from ddhls_gym.task.suites import SUITES, get_case, list_cases, suites_for


def test_suites_hold_the_fixed_case_names():
    names = {c.name for c in list_cases("low-speed")}
    assert names == {f"low-speed/{n}" for n in ("100nm_s", "200nm_s", "500nm_s", "1um_s", "2um_s", "5um_s",
                                                "10um_s")}
    assert set(SUITES) == {"low-speed", "reversal", "micro-step", "thermal", "robust", "macro-speed"}
    assert set(suites_for(1)) == {"low-speed", "reversal", "micro-step", "thermal", "robust"}
    assert {c.name for c in list_cases("macro-speed")} >= {"macro-speed/1um_s_60rpm", "macro-speed/1um_s_600rpm"}
    assert all(c.plant or c.table_force_n for c in list_cases("robust"))
    with pytest.raises(ConfigError, match="unknown case"):
        get_case("low-speed/3um_s")


def test_every_case_makes_a_valid_episode():
    from ddhls_gym.envs import DDHLSEnv

    for case in list_cases():
        env = DDHLSEnv(task=case.name)
        obs, _ = env.reset(seed=case.seed)
        assert obs in env.observation_space, case.name
        if case.oil_temperature_c is not None:
            assert env.core.plant.state[0, 9] == case.oil_temperature_c
        for section, values in case.plant.items():
            for key, value in values.items():
                assert env.core.plant.params_list[0].get(f"{section}.{key}") == value


def test_evaluate_json_format_and_determinism(tmp_path, capsys):
    out1, out2 = tmp_path / "a.json", tmp_path / "b.json"
    args = ["evaluate", "--controller", "pid", "--suite", "micro-step", "--seeds", "0", "1", "--quiet"]
    assert main([*args, "--json", str(out1), "--plot", str(tmp_path / "p.png")]) == 0
    assert main([*args, "--json", str(out2)]) == 0
    assert out1.read_text() == out2.read_text()  # same seeds, identical JSON
    data = json.loads(out1.read_text())
    assert data["controller"] == "pid" and data["drive_mode"] == "dual"
    assert len(data["cases"]) == 2 * len(list_cases("micro-step"))
    rec = data["cases"][0]
    assert set(rec) == {"case", "seed", "rms_error_nm", "max_abs_error_nm", "mean_abs_error_nm",
                        "p95_abs_error_nm", "terminated"}
    mean_rms = sum(c["rms_error_nm"] for c in data["cases"]) / len(data["cases"])
    assert data["summary"]["rms_error_nm"] == pytest.approx(mean_rms)
    assert data["summary"]["max_abs_error_nm"] == max(c["max_abs_error_nm"] for c in data["cases"])
    assert (tmp_path / "p.png").stat().st_size > 1000


@pytest.mark.parametrize(("text", "match"), [
    ("time_s\n0\n1\n", "header"),
    ("time_s,position_m\n0,0\n0.5,1e-9\n0.5,2e-9\n", "strictly increase"),
    ("time_s,position_m\n0,0\n0.5,nan\n", "non-finite"),
    ("time_s,position_m\n0,0\n0.5\n", "2 columns"),
])
def test_evaluate_on_malformed_csv_names_the_problem(tmp_path, capsys, text, match):
    path = tmp_path / "ref.csv"
    path.write_text(text)
    assert main(["evaluate", "--controller", "pid", "--reference", str(path), "--quiet"]) == 2
    assert match in capsys.readouterr().err


def test_evaluate_on_a_csv(tmp_path, capsys):
    path = tmp_path / "ref.csv"
    path.write_text("time_s,position_m\n0,0\n0.5,0\n1.0,5e-8\n1.5,5e-8\n")
    assert main(["evaluate", "--controller", "pid", "--reference", str(path), "--quiet"]) == 0
    assert "ref.csv" in capsys.readouterr().out


@pytest.mark.parametrize("name", ["pid", "aaca-cc"])
def test_batched_cases_give_each_case_its_single_env_numbers(name):
    from ddhls_gym.studies.evaluate import design_plant, run_case, run_cases_batched
    from ddhls_gym.task.controllers import controller_factory

    cases = ["low-speed/100nm_s", "reversal/sine_100nm_2hz", "micro-step/20nm", "macro-speed/1um_s_600rpm"]
    make = controller_factory(name, design_plant(None))
    for run in run_cases_batched(make, cases, 3):
        single = run_case(make(), case=run.case, seed=3)
        assert run.metrics == single.metrics, run.case
        np.testing.assert_array_equal(run.error_m, single.error_m)


def test_batched_residual_with_a_warm_up_equals_its_single_env():
    from pathlib import Path

    from ddhls_gym.agents.policy import model_env_version
    from ddhls_gym.studies.evaluate import run_case, run_cases_batched
    from ddhls_gym.task.controllers import controller_factory

    model = Path(__file__).resolve().parents[1] / "agents" / "pretrained" / "ppo_cc_seed0"

    version = model_env_version(model)
    make = controller_factory("residual", model=model, env_id=f"ddhls_gym/DDHLSResidual-v{version}")
    assert make().env_kwargs.get("base_warmup_s", 0.0) > 0.0
    cases = ["low-speed/1um_s", "micro-step/50nm"]
    for run in run_cases_batched(make, cases, 0, version=version):
        single = run_case(make(), case=run.case, seed=0, version=version)
        assert run.metrics == single.metrics, run.case


def test_rows_of_several_controllers_give_each_row_its_single_env_numbers():
    from pathlib import Path

    from ddhls_gym.studies.evaluate import design_plant, run_case, run_rows_batched
    from ddhls_gym.task.controllers import controller_factory

    design = design_plant(None)
    pid, aaca = controller_factory("pid", design), controller_factory("aaca", design)
    cases = ["low-speed/100nm_s", "macro-speed/1um_s_600rpm"]
    runs = run_rows_batched([pid(), pid(), aaca(), aaca()], cases * 2, 1)
    for run, make in zip(runs, (pid, pid, aaca, aaca), strict=True):
        single = run_case(make(), case=run.case, seed=1)
        assert run.metrics == single.metrics, run.case
        np.testing.assert_array_equal(run.error_m, single.error_m)
    root = Path(__file__).resolve().parents[1] / "agents" / "pretrained"
    env_id = "ddhls_gym/DDHLSResidual-v2"
    policies = [controller_factory("residual", model=root / name, env_id=env_id)()
                for name in ("ppo_seed0", "sac_seed0")]
    rows = [policies[0], policies[0], policies[1], policies[1]]
    for run, policy in zip(run_rows_batched(rows, cases * 2, 0), rows, strict=True):
        assert run.metrics == run_case(policy, case=run.case, seed=0).metrics, run.case


def test_a_controller_with_state_cannot_fill_two_rows():
    from ddhls_gym.studies.evaluate import design_plant, run_rows_batched
    from ddhls_gym.task.controllers import make_controller

    pid = make_controller("pid", design_plant(None))
    with pytest.raises(ValueError, match="object per row"):
        run_rows_batched([pid, pid], ["low-speed/1um_s"] * 2, 0)
    with pytest.raises(ValueError, match="one per row"):
        run_rows_batched([pid], ["low-speed/1um_s"] * 2, 0)
