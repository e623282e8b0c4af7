"""The command line: the main job runs and prints real figures; bench --quick writes positive finite keys."""

import json
import math
import subprocess
import sys

import pytest

from ddhls_gym.cli import main


def test_simulate_prints_a_table_and_writes_json(tmp_path, capsys):
    out = tmp_path / "sim.json"
    assert main(["simulate", "--feeds", "1um_s", "--duration", "1.0", "--settle", "0.5", "--quiet",
                 "--json", str(out), "--plot", str(tmp_path / "sim.png")]) == 0
    text = capsys.readouterr().out
    assert "dual" in text and "single" in text
    data = json.loads(out.read_text())
    assert {r["drive_mode"] for r in data["runs"]} == {"dual", "single"}
    assert all(r["rms_error_nm"] > 0 and math.isfinite(r["rms_error_nm"]) for r in data["runs"])
    assert (tmp_path / "sim.png").stat().st_size > 1000


@pytest.mark.slow  # runs every bench measurement (about 1.5 min); `ddhls-gym bench --quick` is the same
def test_bench_quick_json_keys_positive_and_finite(tmp_path):
    out = tmp_path / "bench.json"
    assert main(["bench", "--quick", "--json", str(out)]) == 0
    data = json.loads(out.read_text())
    for key in ("plant_steps_per_s", "single_plant_step_us", "plant_speedup_over_real_time_batch",
                "single_env_steps_per_s", "pendulum_steps_per_s", "vector_env_steps_per_s",
                "cartpole_vector_steps_per_s", "aaca_steps_per_s", "cold_start_s", "cold_start_first_ever_s",
                "vector_env_1024_peak_rss_mb", "residual_env_steps_per_s", "residual_vector_env_steps_per_s",
                "ppo_train_steps_per_s", "pendulum_ppo_train_steps_per_s", "ppo_train_vs_pendulum",
                "reset_us", "failing_policy_env_steps_per_s", "failing_policy_vector_env_steps_per_s",
                "cartpole_random_steps_per_s", "failing_policy_env_vs_pendulum", "vector_env_threaded_steps_per_s",
                "residual_vector_env_threaded_steps_per_s", "failing_policy_vector_env_threaded_steps_per_s"):
        assert data[key] > 0 and math.isfinite(data[key])
    assert data["cpu_count"] >= 1 and data["cpu_model"] and data["vector_env_threads"] >= 1
    assert data["env_id"] == "ddhls_gym/DDHLS-v2"


def test_portable_runs_the_command_in_a_new_process_compiling_for_x86_64_v3(monkeypatch):
    import subprocess

    seen = {}

    def fake_run(cmd, env, check):
        seen.update(cmd=cmd, env=env)
        return subprocess.CompletedProcess(cmd, 3)

    monkeypatch.setattr(subprocess, "run", fake_run)
    assert main(["--portable", "suites"]) == 3  # the child's status
    assert seen["cmd"][1:] == ["-m", "ddhls_gym.cli", "--portable", "suites"]
    assert seen["env"]["NUMBA_CPU_NAME"] == "x86-64-v3" and seen["env"]["NUMBA_CPU_FEATURES"] == ""


def test_portable_child_knows_its_target_and_runs_in_process():
    import os
    import subprocess
    import sys

    env = {**os.environ, "NUMBA_CPU_NAME": "x86-64-v3", "NUMBA_CPU_FEATURES": ""}
    code = ("from ddhls_gym.cli.portable import portable_here; from ddhls_gym.studies.bench import numba_target; "
            "print(portable_here(), numba_target())")
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True)
    assert out.stdout.split()[0] == "True" and "x86-64-v3" in out.stdout
    assert main(["--portable", "params"]) == 0  # a real child: prints the TOML, status 0


def test_params_prints_toml_and_bad_plant_is_a_clean_error(tmp_path, capsys):
    assert main(["params"]) == 0
    assert "[guide]" in capsys.readouterr().out
    bad = tmp_path / "bad.toml"
    bad.write_text("[guide]\nsigma_0 = 1\n")
    assert main(["params", "--plant", str(bad)]) == 2
    assert "sigma_0" in capsys.readouterr().err


def test_identify_quick_writes_json_and_a_toml_aaca_reads(tmp_path, capsys):
    from ddhls_gym.baselines.aaca import AACAController
    from ddhls_gym.physics.config import load_plant_params

    js, toml = tmp_path / "id.json", tmp_path / "id.toml"
    assert main(["identify", "--quick", "--quiet", "--json", str(js), "--params-out", str(toml)]) == 0
    rows = json.loads(js.read_text())["parameters"]
    assert {"name", "true", "estimate", "relative_error"} <= set(rows[0])
    guide = next(r for r in rows if r["name"] == "guide.coulomb")
    assert abs(guide["relative_error"]) < 0.05
    AACAController(load_plant_params(toml))
    assert "guide.coulomb" in capsys.readouterr().out


BAD_PLANT = "[guide]\ncoulomb = -1\n"
UNKNOWN_KEY_PLANT = "[guide]\nbogus = 1\n"
SWEEP = "name: tiny\nalgos: [ppo]\nseeds: [0]\ntimesteps: 600\nsuites: [micro-step]\n"

# (sub-command arguments, files written to the working directory, what the error line must name)
USER_ERRORS = {
    "train-negative-timesteps": (["train", "--algo", "ppo", "--timesteps", "-5", "--out", "x"], {}, "--timesteps"),
    "train-config-out-of-range": (["train", "--algo", "ppo", "--timesteps", "10", "--out", "x", "--config", "c.yaml"],
                                  {"c.yaml": "algo: ppo\nhyperparams:\n  learning_rate: -1\n"},
                                  "hyperparams.learning_rate"),
    "train-config-unknown-key": (["train", "--algo", "ppo", "--timesteps", "10", "--out", "x", "--config", "c.yaml"],
                                 {"c.yaml": "algo: ppo\nhyperparams:\n  learnin_rate: 0.001\n"}, "learnin_rate"),
    "train-out-is-a-file": (["train", "--algo", "ppo", "--timesteps", "10", "--out", "taken"], {"taken": "a file\n"},
                            "taken"),
    "train-missing-config": (["train", "--algo", "ppo", "--timesteps", "10", "--out", "x", "--config", "none.yaml"],
                             {}, "none.yaml"),
    "evaluate-missing-plant": (["evaluate", "--controller", "pid", "--suite", "micro-step", "--plant", "missing.toml"],
                               {}, "missing.toml"),
    "evaluate-plant-out-of-range": (["evaluate", "--controller", "pid", "--suite", "micro-step", "--plant", "p.toml"],
                                    {"p.toml": BAD_PLANT}, "guide.coulomb"),
    "evaluate-bad-model-directory": (["evaluate", "--controller", "residual", "--suite", "micro-step", "--model",
                                      "nomodel"], {"nomodel/readme.txt": "not a model\n"}, "nomodel"),
    "compare-plant-out-of-range": (["compare", "--plant", "p.toml", "--out", "o"], {"p.toml": BAD_PLANT},
                                   "guide.coulomb"),
    "compare-bad-seed": (["compare", "--seeds", "-1", "--out", "o"], {}, "--seeds"),
    "sweep-unknown-key": (["sweep", "--config", "s.yaml"], {"s.yaml": SWEEP + "bogus: 1\n"}, "bogus"),
    "sweep-out-of-range": (["sweep", "--config", "s.yaml"], {"s.yaml": SWEEP.replace("600", "0")}, "timesteps"),
    "sweep-malformed-yaml": (["sweep", "--config", "s.yaml"], {"s.yaml": "algos: [ppo\n"}, "s.yaml"),
    "identify-unknown-key": (["identify", "--quick", "--plant", "p.toml"], {"p.toml": UNKNOWN_KEY_PLANT},
                             "guide.bogus"),
    "bench-zero-substeps": (["bench", "--quick", "--substeps", "0"], {}, "--substeps"),
    "bench-plant-old-key": (["bench", "--quick", "--plant", "p.toml"],
                            {"p.toml": "[screw_motor]\npeak_torque_nm = 4\n"}, "screw_motor.peak_torque_n_m"),
    "verify-plant-bad-model": (["verify", "--plant", "p.toml"], {"p.toml": "[drivetrain]\nmodel = \"soft\"\n"},
                               "drivetrain.model"),
    "search-negative-timesteps": (["search", "--algo", "ppo", "--timesteps", "-5", "--out", "s"], {}, "--timesteps"),
    "search-missing-config": (["search", "--algo", "ppo", "--timesteps", "100", "--out", "s", "--config",
                               "none.yaml"], {}, "none.yaml"),
    "params-unknown-key": (["params", "--plant", "p.toml"], {"p.toml": UNKNOWN_KEY_PLANT}, "guide.bogus"),
    "params-malformed-toml": (["params", "--plant", "p.toml"], {"p.toml": "[guide\ncoulomb = 1\n"}, "p.toml"),
}


@pytest.mark.parametrize("case", list(USER_ERRORS))
def test_a_user_error_is_one_line_naming_the_key_or_file(tmp_path, case):
    argv, files, named = USER_ERRORS[case]
    for name, text in files.items():
        (tmp_path / name).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / name).write_text(text, encoding="utf-8")
    proc = subprocess.run([sys.executable, "-m", "ddhls_gym.cli", *argv], cwd=tmp_path, capture_output=True,
                          text=True, timeout=120)
    assert proc.returncode == 2, proc.stderr
    assert "Traceback" not in proc.stderr
    lines = proc.stderr.splitlines()
    assert len(lines) == 1, proc.stderr
    assert lines[0].startswith("ddhls-gym: error: ")
    assert named in lines[0]


@pytest.mark.parametrize(("key", "unit"), [("guide.coulomb", "(N)"), ("screw_bearings.sigma1", "(N·m·s/rad)"),
                                           ("guide.stribeck_velocity", "(m/s)")])
def test_a_parameter_error_shows_the_resolved_unit(tmp_path, capsys, key, unit):
    section, name = key.split(".")
    bad = tmp_path / "bad.toml"
    bad.write_text(f"[{section}]\n{name} = -1\n", encoding="utf-8")
    assert main(["params", "--plant", str(bad)]) == 2
    err = capsys.readouterr().err
    assert f"{key} = -1" in err and unit in err and "{" not in err


def test_a_bare_lugre_section_names_both_unit_readings():
    from ddhls_gym.errors import ConfigError
    from ddhls_gym.physics.params import LuGreParams

    with pytest.raises(ConfigError, match=r"lugre\.coulomb = -1.*N·m rotational, N translational") as info:
        LuGreParams(coulomb=-1)
    assert "{" not in str(info.value)


def test_usage_errors_and_help_return_their_status(capsys):
    assert main(["train", "--algo", "ppo", "--timesteps", "abc", "--out", "x"]) == 2
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 1 and err[0].startswith("ddhls-gym: error: train: argument --timesteps: abc")
    assert main(["params", "--help"]) == 0
    assert "--plant" in capsys.readouterr().out


def _raising(exc):
    def command(args):
        raise exc

    return command


@pytest.mark.parametrize(("exc", "line"), [
    (PermissionError(13, "Permission denied", "out/results.json"), "out/results.json: Permission denied"),
    (IsADirectoryError(21, "Is a directory", "plant.toml"), "plant.toml: Is a directory"),
])
def test_file_system_errors_are_one_line_naming_the_file(monkeypatch, capsys, exc, line):
    import ddhls_gym.cli.plant as cli

    monkeypatch.setattr(cli, "_cmd_params", _raising(exc))
    assert main(["params"]) == 2
    assert capsys.readouterr().err == f"ddhls-gym: error: {line}\n"


def test_a_yaml_syntax_error_escaping_a_command_names_the_file(tmp_path, monkeypatch, capsys):
    import yaml

    import ddhls_gym.cli.plant as cli

    path = tmp_path / "c.yaml"
    path.write_text("a: [1\n", encoding="utf-8")
    with open(path, encoding="utf-8") as fh, pytest.raises(yaml.YAMLError) as info:
        yaml.safe_load(fh)
    monkeypatch.setattr(cli, "_cmd_params", _raising(info.value))
    assert main(["params"]) == 2
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 1 and err[0].startswith(f"ddhls-gym: error: {path}: YAML syntax error at line 2")


def test_an_unexpected_exception_keeps_its_traceback(monkeypatch):
    import ddhls_gym.cli.plant as cli

    monkeypatch.setattr(cli, "_cmd_params", _raising(ZeroDivisionError("a bug")))
    with pytest.raises(ZeroDivisionError, match="a bug"):
        main(["params"])


def test_verify_writes_its_table_for_a_compliant_plant(tmp_path):
    """``verify --plant --json``: one row per feed with the kernel-vs-Radau difference, and the convergence orders."""
    (tmp_path / "c.toml").write_text('[drivetrain]\nmodel = "compliant"\n', encoding="utf-8")
    proc = subprocess.run([sys.executable, "-m", "ddhls_gym.cli", "verify", "--plant", "c.toml", "--duration", "0.1",
                           "--json", "v.json"], cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    report = json.loads((tmp_path / "v.json").read_text(encoding="utf-8"))
    assert report["drivetrain_model"] == "compliant"
    assert [row["feed_m_s"] for row in report["cases"]] == [100e-9, 1e-6, 10e-6]
    assert all(0 < row["rms_diff_nm"] < 0.1 and row["substeps"] == 8 for row in report["cases"])
    assert all(o > 1.8 for o in report["self_convergence"]["observed_orders"])
