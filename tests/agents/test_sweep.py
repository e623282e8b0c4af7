"""sweep: local and Ray backends give identical numbers; failures are recorded; resume runs only the rest.

Resume files are JSON only (a planted pickle runs nowhere), trial names stay inside ``OUT``, and every
bad sweep value is one ``ConfigError`` line.
"""

import dataclasses
import json
import logging
import os
import pathlib
import pickle
import re
import shutil
import subprocess
import sys
import time

import numpy as np
import pytest
import yaml
from hypothesis import given, settings
from hypothesis import strategies as st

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


def test_a_failing_trial_is_reported_and_the_others_kept(tmp_path, monkeypatch):
    from ddhls_gym.agents import sweep

    data = {**TINY, "algos": ["ppo"], "seeds": [0], "workers": 1,
            "grid": {"ppo": {"hyperparams.clip_range": [0.2, 0.3]}}}
    config = load_sweep(_write(tmp_path, data))
    good, bad = (t.name for t in config.trials())
    train = sweep.train_trial

    def train_or_diverge(trial, directory):
        if trial.name == bad:
            raise FloatingPointError("training diverged")
        return train(trial, directory)

    monkeypatch.setattr(sweep, "train_trial", train_or_diverge)
    report = run_sweep(config, tmp_path / "out", progress=False)
    errors = report["sweep"]["errors"]
    assert list(errors) == [bad] and "training diverged" in errors[bad]
    assert json.loads((tmp_path / "out" / "trials" / bad / "error.json").read_text())["trial"] == bad
    assert good in report["controllers"] and bad not in report["controllers"]


@pytest.mark.slow  # kills and resumes a training sweep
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


@pytest.mark.slow  # starts a Ray cluster; the local backend's test is in the default set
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


# --- safe on files from elsewhere: JSON resume files, names that stay inside OUT, typed errors -----------------

class _Payload:
    """A pickle that, if ever loaded, creates ``marker``."""

    def __init__(self, marker):
        self.marker = marker

    def __reduce__(self):
        return (pathlib.Path.touch, (self.marker,))


def _plant(path, marker):
    path.write_bytes(pickle.dumps(_Payload(marker)))


def test_the_payload_is_live(tmp_path):
    """The planted files below would run code if unpickled."""
    _plant(tmp_path / "p.pkl", tmp_path / "ran")
    pickle.loads((tmp_path / "p.pkl").read_bytes())
    assert (tmp_path / "ran").exists()


def test_resume_reads_json_only_and_runs_trials_with_planted_or_old_files_again(local_report, tmp_path, caplog):
    """A payload in every file a resume reads runs nowhere; the resumed report equals the uninterrupted one."""
    src, report = local_report
    out = tmp_path / "out"
    shutil.copytree(src / "out", out)
    marker = tmp_path / "payload-ran"
    trials = out / "trials"
    for name in ("ppo_seed0", "ppo_seed1", "sac_seed0", "sac_seed1"):
        assert (trials / name / "evaluation.json").exists() and not (trials / name / "evaluation.pkl").exists()
    _plant(trials / "ppo_seed0" / "evaluation.json", marker)  # a pickle in place of the JSON
    _plant(trials / "ppo_seed0" / "result.json", marker)
    (trials / "ppo_seed1" / "evaluation.json").unlink()  # the earlier format only
    _plant(trials / "ppo_seed1" / "evaluation.pkl", marker)
    _plant(trials / "sac_seed0" / "evaluation.pkl", marker)  # beside a valid evaluation.json: never opened
    with caplog.at_level(logging.WARNING, logger="ddhls_gym.agents.sweep"):
        resumed = run_sweep(load_sweep(_write(tmp_path, TINY)), out, resume=True, progress=False)
    assert not marker.exists()
    assert sorted(resumed["sweep"]["ran"]) == ["ppo_seed0", "ppo_seed1"]
    assert resumed["sweep"]["skipped_finished"] == ["sac_seed0", "sac_seed1"] and resumed["sweep"]["errors"] == {}
    assert _numbers(resumed) == _numbers(report)
    original = json.loads((src / "out" / "results.json").read_text(encoding="utf-8").replace(str(src / "out"),
                                                                                           str(out)))
    assert json.loads((out / "results.json").read_text(encoding="utf-8")) == original
    lines = {r.getMessage() for r in caplog.records}
    assert all("\n" not in line for line in lines)
    assert any("ppo_seed0" in line and "evaluation.json: not UTF-8 text; running the trial again" in line
               for line in lines)
    assert any("ppo_seed1" in line and "evaluation.pkl, a pickle, is no longer read" in line for line in lines)
    assert not any("sac_seed" in line for line in lines)
    assert not (trials / "ppo_seed1" / "evaluation.pkl").exists()  # the trial ran again: its old output is gone


def _evaluation(tmp_path):
    traces = (np.linspace(0.0, 1.0, 11), np.random.default_rng(0).normal(size=11).astype(np.float32),
              np.array([np.nan, np.inf, -np.inf, -0.0, 5e-324, 1e300, 0.1, 1 / 3, -1.0, 2.0, 3.0]))
    return {"label": "ppo_seed0", "kind": "residual",
            "meta": {"algo": "ppo", "group": "ppo", "base": "aaca", "seed": 0, "path": str(tmp_path / "best"),
                     "command": None},
            "records": [{"case": "micro-step/20nm", "seed": 0, "rms_error_nm": np.float64(1.25),
                         "max_abs_error_nm": 3.0, "mean_abs_error_nm": 1.0, "p95_abs_error_nm": 2.0,
                         "terminated": False}],
            "traces": {"micro-step/20nm": traces}}


def test_an_evaluation_round_trips_through_json_exactly(tmp_path):
    from ddhls_gym.agents.sweep import TrialEvaluation

    evaluation = _evaluation(tmp_path.resolve())
    TrialEvaluation.from_evaluation(evaluation).write(tmp_path / "evaluation.json")
    stored = json.loads((tmp_path / "evaluation.json").read_text(encoding="utf-8"))
    assert stored["meta"]["path"] == "best"  # relative to the trial directory
    back = TrialEvaluation.read(tmp_path / "evaluation.json")
    text = json.dumps(back.to_json_dict())  # NaN != NaN: compare the text
    assert json.dumps(TrialEvaluation.from_json(json.loads(text)).to_json_dict()) == text
    again = back.to_evaluation()
    assert again["meta"] == evaluation["meta"] and again["records"] == evaluation["records"]
    for got, want in zip(again["traces"]["micro-step/20nm"], evaluation["traces"]["micro-step/20nm"], strict=True):
        assert got.dtype == want.dtype and np.array_equal(got, want, equal_nan=True)
        assert np.array_equal(np.signbit(got), np.signbit(want))


@pytest.mark.parametrize(("text", "match"), [
    (b"\x80\x04K\x01.", "not UTF-8"), ("[]", "expected a JSON object"), ("{", "not valid JSON"),
    ('{"format": "pickle"}', "format = 'pickle'"), ("[" * 100000 + "]" * 100000, "not valid JSON"),
    ('{"format": "ddhls-gym sweep evaluation 1", "n": 1' + "0" * 5000 + "}", "not valid JSON"),
    ("META_PATH ../../elsewhere", "meta.path = '../../elsewhere': must lie inside"),
    ("META_PATH /etc", "meta.path = '/etc': must lie inside"),
    ("DTYPE object", "dtype = 'object'"), ("SHAPE [5]", r"data: must be 5 values"),
    ("DATA [\"1\", 2, 3, 4, 5, 6, 7, 8, 9, 10, 11]", "data: must be 11 values of dtype float64"),
    ("KIND aaca", "label and kind"), ("RECORDS []", "records: expected a non-empty list"),
])
def test_a_malformed_evaluation_file_is_one_config_error(tmp_path, text, match):
    from ddhls_gym.agents.sweep import TrialEvaluation

    path = tmp_path / "evaluation.json"
    if isinstance(text, bytes):
        path.write_bytes(text)
    elif text.split()[0].isupper():
        what, value = text.split(" ", 1)
        TrialEvaluation.from_evaluation(_evaluation(tmp_path)).write(path)
        data = json.loads(path.read_text(encoding="utf-8"))
        arrays = data["traces"]["micro-step/20nm"][0]
        {"META_PATH": lambda: data["meta"].update(path=value), "DTYPE": lambda: arrays.update(dtype=value),
         "SHAPE": lambda: arrays.update(shape=json.loads(value)), "DATA": lambda: arrays.update(data=json.loads(value)),
         "KIND": lambda: data.update(kind=value), "RECORDS": lambda: data.update(records=json.loads(value))}[what]()
        path.write_text(json.dumps(data), encoding="utf-8")
    else:
        path.write_text(text, encoding="utf-8")
    with pytest.raises(ConfigError, match=match) as info:
        TrialEvaluation.read(path)
    assert "\n" not in str(info.value)


_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9._=-]*")
_GRID_VALUES = st.recursive(
    st.one_of(st.text(max_size=40), st.sampled_from(["../../x", "/etc/passwd", "..", ".hidden", "a/../../b", "\x00",
                                                     "é", "x" * 300, "", " ", "~", "$HOME", "C:\\\\x"]),
              st.integers(min_value=-(10**30), max_value=10**30), st.floats(), st.booleans(), st.none()),
    lambda inner: st.one_of(st.lists(inner, max_size=3), st.dictionaries(st.text(max_size=5), inner, max_size=3)),
    max_leaves=6)


@settings(max_examples=300, deadline=None)
@given(key=st.text(min_size=1, max_size=40), a=_GRID_VALUES, b=_GRID_VALUES)
def test_trial_names_are_safe_bounded_and_distinct(key, a, b):
    from ddhls_gym.agents.sweep import _canonical, _trial_directory, trial_name

    out = pathlib.Path("/nonexistent/out")
    names = [trial_name("ppo", [(key, v)], 3) for v in (a, b)]
    for name in names:
        assert _NAME.fullmatch(name) and len(name) <= 160 and name.endswith("_seed3")
        assert _trial_directory(out, name).resolve().is_relative_to(out / "trials")
    assert (names[0] == names[1]) == (_canonical(a) == _canonical(b))


def test_no_grid_value_or_trial_name_writes_outside_out(tmp_path, monkeypatch):
    from ddhls_gym.agents import sweep

    evil = ["../../../escape", "/tmp/abs", "..", ".hidden", "a/../../b", "x" * 500, "nul\x00", "é/../é", "", " "]
    config = sweep.SweepConfig(name="evil", algos=["ppo"], seeds=[0], timesteps=10, suites=["micro-step"],
                               grid={"ppo": {"env_kwargs.../../k": evil}}, workers=1)

    def refuse(trial, directory):
        raise RuntimeError("no training in this test")

    monkeypatch.setattr(sweep, "train_trial", refuse)
    out = tmp_path / "out"
    report = run_sweep(config, out, progress=False)
    assert sorted(report["sweep"]["errors"]) == sorted(t.name for t in config.trials())
    assert len({t.name for t in config.trials()}) == len(evil)
    with pytest.raises(ConfigError, match=r"trial name '\.\./\.\./escape'"):
        sweep.run_trial(dataclasses.replace(config.trials()[0], name="../../escape"), out, ["micro-step"], [0])
    written = [p for p in tmp_path.rglob("*") if p.is_file()]
    assert written and all(p.resolve().is_relative_to(out.resolve()) for p in written)
    for t in config.trials():
        assert {"error.json"} <= {p.name for p in (out / "trials" / t.name).iterdir()}
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]


def _sweep_error(tmp_path, text):
    path = tmp_path / "sweep.yaml"
    if isinstance(text, bytes):
        path.write_bytes(text)
    else:
        path.write_text(text if isinstance(text, str) else yaml.safe_dump(text), encoding="utf-8")
    with pytest.raises(ConfigError) as info:
        load_sweep(path)
    assert "\n" not in str(info.value) and len(str(info.value)) < 1000
    return str(info.value)


_ONE = {"name": "t", "algos": ["ppo"], "seeds": [0], "timesteps": 600, "suites": ["micro-step"]}


@pytest.mark.parametrize(("edit", "match"), [
    ({"overrides": {"ppo": 5}}, r"overrides\.ppo = 5: expected a mapping of dotted config keys"),
    ({"overrides": 5}, r"overrides = 5: expected a mapping keyed by algorithm"),
    ({"grid": {"ppo": [1, 2]}}, r"grid\.ppo = \[1, 2\]: expected a mapping"),
    ({"grid": {"ppo": {"hyperparams.gamma": 0.9}}}, r"grid\.ppo\.hyperparams\.gamma = 0\.9: expected a non-empty list"),
    ({"grid": {"ppo": {"hyperparams.gamma": [0.9, 0.9]}}}, r"\[1\] = 0\.9: repeats entry \[0\]"),
    ({"grid": {"ppo": {"hyperparams..gamma": [0.9]}}}, r"'hyperparams\.\.gamma' is not a dotted config key"),
    ({"grid": {"ppo": {"hyperparams.clip_range": [0.2, "not-a-number"]}}},
     r"trial ppo_clip_range=not-a-number_[0-9a-f]{10}: .*hyperparams\.clip_range = 'not-a-number'"),
    ({"overrides": {"ppo": {"policy_kwargs.optimizer_kwargs": {"bogus": 1}}}},
     r"trial ppo: .*optimizer_kwargs \(keywords of torch\.optim\.Adam\): unknown key\(s\) \['bogus'\]"),
    ({"overrides": {"ppo": {"hyperparams.rollout_buffer_kwargs": {"bogus": 1}}}}, r"rollout_buffer_kwargs"),
    ({"overrides": {"ppo": {"hyperparams.learning_rate": 10**400}}},
     r"overrides\.ppo\.hyperparams\.learning_rate = <an integer of about 401 digits>: out of range"),
    ({"overrides": {"ppo": {"hyperparams.gamma.x": 1}}}, r"hyperparams\.gamma = 0\.995 is not a mapping"),
    ({"overrides": {"ppo": {"hyperparams.gamma": 0.9}}, "grid": {"ppo": {"hyperparams.gamma": [0.9, 0.99]}}},
     r"both set \['hyperparams\.gamma'\]"),
    ({"grid": {"dqn": {}}}, r"grid\.dqn: unknown algorithm"),
    ({"configs": {"ppo": 5}}, r"configs\.ppo = 5: must be the path"),
    ({"timesteps": 10**400}, r"timesteps = <an integer of about 401 digits>"),
    ({"timesteps": 10**12}, r"timesteps = 1000000000000: must be an integer in \[1, 10000000000\]"),
    ({"timesteps": 6.0e2}, r"timesteps = 600\.0"), ({"timesteps": True}, r"timesteps = True"),
    ({"seeds": [0, 0]}, r"seeds = \[0, 0\]: must be a non-empty list of distinct"),
    ({"seeds": [-1]}, r"seeds = \[-1\]"), ({"eval_seeds": [2**32]}, r"eval_seeds = \[4294967296\]"),
    ({"seeds": 3}, r"seeds = 3"), ({"algos": ["ppo", "ppo"]}, r"algos = \['ppo', 'ppo'\]"),
    ({"algos": "ppo"}, r"algos = 'ppo'"), ({"suites": [{"a": 1}]}, r"suites = \[\{'a': 1\}\]"),
    ({"workers": 0}, r"workers = 0"), ({"workers": 10**6}, r"workers = 1000000: must be an integer in \[1, 1024\]"),
    ({"name": "../../x"}, r"name = '\.\./\.\./x': must be 1-64 letters"), ({"name": ".hidden"}, r"name = '\.hidden'"),
    ({"name": 5}, r"name = 5"), ({"bogus": 1}, r"unknown key\(s\) \['bogus'\]"),
    ({"grid": {"ppo": {f"hyperparams.k{i}": list(range(10)) for i in range(5)}}},
     r"100000 trials; a sweep has at most"),
])
def test_every_bad_sweep_value_is_one_config_error(tmp_path, edit, match):
    assert re.search(match, _sweep_error(tmp_path, {**_ONE, **edit}))


@pytest.mark.parametrize(("text", "match"), [
    ("", "empty; expected a mapping"), ("- a list\n", "mapping at the top level"),
    ("name: !!python/object/apply:os.system ['true']\n", "unsupported YAML tag"),
    (b"name: caf\xe9\n", r"cannot read \(not UTF-8"), ("name: [t\n", "YAML syntax error"),
    ("algos: " + "9" * 5000 + "\n", "a number out of range"),
])
def test_an_unreadable_sweep_file_is_one_config_error(tmp_path, text, match):
    assert re.search(match, _sweep_error(tmp_path, text))


def test_a_configs_file_of_another_algorithm_or_a_directory_is_refused(tmp_path):
    from ddhls_gym.agents.config import default_config_path

    sac = str(default_config_path("sac"))
    assert "the file's algo is 'sac'" in _sweep_error(tmp_path, {**_ONE, "configs": {"ppo": sac}})
    assert "cannot read (Is a directory)" in _sweep_error(tmp_path, {**_ONE, "configs": {"ppo": str(tmp_path)}})
    with pytest.raises(ConfigError, match=r"cannot read \(Is a directory\)"):
        load_sweep(tmp_path)


def test_a_bad_sweep_value_is_one_line_from_the_command_line(tmp_path, capsys):
    from ddhls_gym.cli import main

    path = _write(tmp_path, {**_ONE, "overrides": {"ppo": 5}})
    assert main(["sweep", "--config", str(path), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("ddhls-gym: error: ") and err.count("\n") == 1 and "overrides.ppo = 5" in err
    assert not (tmp_path / "out").exists()
