"""sweep: local and Ray backends give identical numbers; failures are recorded; resume runs only the rest."""

import json
import os
import pathlib
import subprocess
import sys
import time

import pytest
import yaml

from ddhls_gym.agents.sweep import load_sweep, run_sweep
from ddhls_gym.errors import ConfigError

TINY = {"name": "tiny", "algos": ["ppo", "sac"], "seeds": [0, 1], "timesteps": 600, "suites": ["micro-step"],
        "eval_seeds": [0], "workers": 2,
        "overrides": {"ppo": {"hyperparams.n_steps": 64, "hyperparams.batch_size": 64, "hyperparams.n_epochs": 1,
                              "n_envs": 2, "eval.freq": 400, "env_kwargs.episode_s": 0.2},
                      "sac": {"hyperparams.learning_starts": 100, "hyperparams.batch_size": 32, "n_envs": 2,
                              "eval.freq": 400, "env_kwargs.episode_s": 0.2}}}


def _write(tmp_path, data, name="sweep.yaml"):
    path = tmp_path / name
    path.write_text(yaml.safe_dump(data), encoding="utf-8")
    return path


def _numbers(report):
    return {name: [(r["case"], r["rms_error_nm"], r["max_abs_error_nm"]) for r in c["cases"]]
            for name, c in report["controllers"].items()}


@pytest.fixture(scope="module")
def local_report(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("local")
    return tmp, run_sweep(load_sweep(_write(tmp, TINY)), tmp / "out", backend="local", progress=False)


def test_local_sweep_writes_the_compare_report(local_report):
    tmp, report = local_report
    out = tmp / "out"
    for name in ("results.json", "results.md", "traces.png", "sweep.json"):
        assert (out / name).exists()
    assert sorted(report["controllers"]) == ["aaca", "aaca-cc", "pid", "ppo_seed0", "ppo_seed1", "sac_seed0",
                                             "sac_seed1"]
    assert report["aggregates"]["micro-step"]["ppo"]["n_seeds"] == 2
    assert report["sweep"]["errors"] == {}


@pytest.mark.slow  # a Ray cluster for four trials (about 50 s); the relative-out test below runs the Ray backend too
def test_ray_backend_gives_identical_numbers(local_report, tmp_path):
    pytest.importorskip("ray")
    _, local = local_report
    ray_report = run_sweep(load_sweep(_write(tmp_path, TINY)), tmp_path / "out", backend="ray", progress=False)
    assert _numbers(ray_report) == _numbers(local)
    assert (tmp_path / "out" / "ray" / "tiny").is_dir()  # Tune's own records
    assert len(list((tmp_path / "out" / "ray" / "tiny").glob("*/checkpoint_*/metadata.json"))) == 4


def test_a_failing_trial_is_reported_and_the_others_kept(tmp_path):
    data = {**TINY, "algos": ["ppo"], "seeds": [0],
            "grid": {"ppo": {"hyperparams.clip_range": [0.2, "not-a-number"]}}}
    report = run_sweep(load_sweep(_write(tmp_path, data)), tmp_path / "out", progress=False)
    errors = report["sweep"]["errors"]
    assert list(errors) == ["ppo_clip_range=not-a-number_seed0"]
    assert (tmp_path / "out" / "trials" / "ppo_clip_range=not-a-number_seed0" / "error.json").exists()
    assert "ppo_clip_range=0.2_seed0" in report["controllers"]


def test_killed_sweep_resumes_only_the_missing_trials(tmp_path):
    data = {**TINY, "algos": ["ppo"], "seeds": [0, 1], "workers": 1}
    cfg = _write(tmp_path, data)
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "ddhls_gym.cli", "sweep", "--config", str(cfg), "--out", str(out), "--quiet"]
    proc = subprocess.Popen(cmd, env={**os.environ}, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    first = out / "trials" / "ppo_seed0" / "result.json"
    deadline = time.time() + 240
    while not first.exists() and time.time() < deadline:
        time.sleep(0.2)
    proc.kill()
    proc.wait()
    assert first.exists()
    finished = {p.parent.name: p.stat().st_mtime_ns for p in out.glob("trials/*/result.json")}
    assert len(finished) < 2
    report = run_sweep(load_sweep(cfg), out, resume=True, progress=False)
    assert sorted(report["sweep"]["skipped_finished"]) == sorted(finished)
    assert sorted(report["sweep"]["ran"]) == sorted({"ppo_seed0", "ppo_seed1"} - set(finished))
    for name, mtime in finished.items():  # untouched
        assert (out / "trials" / name / "result.json").stat().st_mtime_ns == mtime
    assert json.loads((out / "sweep.json").read_text())["errors"] == {}


ONE_TRIAL = {**TINY, "algos": ["ppo"], "seeds": [0], "workers": 1}


def _check_relative_out_report(tmp_path, report):
    out = tmp_path / "out"
    assert report["sweep"]["errors"] == {}
    assert (out / "results.md").exists() and (out / "sweep.json").exists()
    result = json.loads((out / "trials" / "ppo_seed0" / "result.json").read_text())
    model = pathlib.Path(result["model"])
    assert model.is_absolute() and model.is_relative_to(out.resolve()) and (model / "model.zip").exists()


def test_local_sweep_resolves_a_relative_out_against_the_callers_directory(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    report = run_sweep(load_sweep(_write(tmp_path, ONE_TRIAL)), "out", backend="local", progress=False)
    _check_relative_out_report(tmp_path, report)


def test_ray_sweep_resolves_a_relative_out_against_the_callers_directory(tmp_path, monkeypatch):
    """Tune runs each trial in a working directory of its own; a relative ``out`` still lands here."""
    pytest.importorskip("ray")
    monkeypatch.chdir(tmp_path)
    report = run_sweep(load_sweep(_write(tmp_path, ONE_TRIAL)), "out", backend="ray", progress=False)
    _check_relative_out_report(tmp_path, report)
    assert (tmp_path / "out" / "ray" / "tiny").is_dir()


def test_a_missing_configs_file_is_an_error_before_any_trial(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(ConfigError, match=r"missing\.yaml: cannot read"):
        load_sweep(_write(tmp_path, {**ONE_TRIAL, "configs": {"ppo": "missing.yaml"}}))


@pytest.mark.parametrize(("edit", "match"), [
    ({"algos": ["dqn"]}, "algos"), ({"timesteps": 0}, "timesteps"), ({"suites": ["fast"]}, "suites"),
    ({"seeds": []}, "seeds"), ({"bogus": 1}, "unknown key"), ({"grid": {"ppo": {"a.b": []}}}, "grid.ppo"),
])
def test_malformed_sweep_names_the_key(tmp_path, edit, match):
    with pytest.raises(ConfigError, match=match):
        load_sweep(_write(tmp_path, {**TINY, **edit}))
