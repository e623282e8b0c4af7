"""search: the space holds the shipped configs; Ray proposes the local trials; a killed study resumes.

A study resumes from its SQLite file alone (a planted pickle runs nowhere), and every bad argument or
base-config value is one ``ConfigError`` line.
"""

import copy
import json
import math
import os
import pathlib
import pickle
import re
import sqlite3
import subprocess
import sys
import time

import numpy as np
import pytest
import yaml

optuna = pytest.importorskip("optuna")

from ddhls_gym.agents import search  # noqa: E402
from ddhls_gym.agents.config import config_from_mapping, default_config_path  # noqa: E402
from ddhls_gym.errors import ConfigError  # noqa: E402

ROOT = pathlib.Path(__file__).resolve().parents[2]


def make_stub(hang_on=None):
    """A deterministic stand-in for training: a score from the learning rate and gamma, four reports.

    A nested function, so that Ray pickles it by value.
    """

    def stub(algo, config, directory, timesteps, report):
        if hang_on is not None and directory.name == f"{hang_on:04d}":
            (directory / "hanging").touch()  # every parameter of the trial is sampled and stored by now
            time.sleep(600)  # killed here
        lr, gamma = config["hyperparams"]["learning_rate"], config["hyperparams"]["gamma"]
        target = -10 * abs(math.log10(lr) + 3.3) - 100 * abs(gamma - 0.98)
        best = -math.inf
        for k in range(1, 5):
            best = max(best, target * (1 + 1 / k))
            if report(best):
                break
        return best

    return stub


def stub_runner(algo, config, directory, timesteps, report):
    """:func:`make_stub`'s runner at module level (a process pool pickles it by reference)."""
    (directory / "ran").touch()
    return make_stub()(algo, config, directory, timesteps, report)


STUB = {"algo": "ppo", "timesteps": 1000, "eval_freq": 500, "aaca_reference": False, "sampler_startup": 2,
        "pruner_startup": 2}


def _trials(out):
    study = optuna.load_study(study_name="ppo", storage=f"sqlite:///{out / 'study.db'}")
    return study.trials


def _proposals(summary):
    return [(r["number"], r["state"], r["value"], r["params"]) for r in summary["trials"]]


@pytest.mark.parametrize("algo", ["ppo", "sac", "td3"])
def test_the_shipped_config_is_trial_zero_of_its_space(algo):
    base = yaml.safe_load(default_config_path(algo).read_text(encoding="utf-8"))
    params = search.baseline_params(base, search.SPACES[algo])
    assert search.trial_config(base, params, search.SPACES[algo], {}) == base


@pytest.mark.parametrize("algo", ["ppo", "sac", "td3"])
def test_every_point_of_the_space_is_a_valid_config(algo):
    base = yaml.safe_load(default_config_path(algo).read_text(encoding="utf-8"))
    study = optuna.create_study(sampler=optuna.samplers.RandomSampler(seed=0))
    for _ in range(25):
        params = search.suggest_params(study.ask(), search.SPACES[algo])
        config = config_from_mapping(search.trial_config(base, params, search.SPACES[algo], {"eval.freq": 500}))
        assert config.eval["freq"] == 500


def test_a_base_config_outside_the_space_is_refused_before_any_trial(tmp_path):
    base = yaml.safe_load(default_config_path("ppo").read_text(encoding="utf-8"))
    base["hyperparams"]["learning_rate"] = 0.5
    path = tmp_path / "ppo.yaml"
    path.write_text(yaml.safe_dump(base), encoding="utf-8")
    with pytest.raises(ConfigError, match=r"hyperparams.learning_rate = 0.5: outside the search space"):
        search.run_search(n_trials=2, out=tmp_path / "out", config_path=path, runner=make_stub(hang_on=0),
                          **STUB)
    assert not (tmp_path / "out" / "trials").exists()


@pytest.mark.slow  # starts Ray (about 20 s); the local backend's searches run in the default set
def test_ray_backend_proposes_the_same_trials_as_local(tmp_path):
    """One worker, sampler seed 0: the same parameters, states and values in the same order on both backends.

    Four trials: the shipped config, one random start-up trial, two TPE proposals (the second pruned
    after two evaluations), so that TPE's proposals and the pruning decisions are compared.
    """
    pytest.importorskip("ray")
    local = search.run_search(n_trials=4, out=tmp_path / "local", runner=make_stub(), **STUB)
    ray = search.run_search(n_trials=4, out=tmp_path / "ray", backend="ray", runner=make_stub(), **STUB)
    assert [r["number"] for r in local["trials"]] == [0, 1, 2, 3]
    assert _proposals(ray) == _proposals(local)
    assert local["trials"][0]["baseline"] and local["baseline"]["number"] == 0
    assert [r["state"] for r in local["trials"]] == ["COMPLETE"] * 3 + ["PRUNED"]
    pruned = [t for t in _trials(tmp_path / "ray") if t.state.name == "PRUNED"]
    assert [len(t.intermediate_values) for t in pruned] == [2]  # stopped at the pruning evaluation
    assert (tmp_path / "ray" / "ray" / "ppo-0").is_dir()  # Tune's own records


def test_a_killed_search_resumes_from_its_study(tmp_path):
    out = tmp_path / "out"
    script = (f"import sys; sys.path.insert(0, {str(ROOT)!r})\n"
              "from tests.agents.test_search import STUB, make_stub\n"
              "from ddhls_gym.agents.search import run_search\n"
              f"run_search(n_trials=6, out={str(out)!r}, runner=make_stub(hang_on=2), **STUB)\n")
    proc = subprocess.Popen([sys.executable, "-c", script], env={**os.environ}, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    deadline = time.time() + 120
    states = []
    hanging = out / "trials" / "0002" / "hanging"
    while time.time() < deadline and not (states == ["COMPLETE", "COMPLETE", "RUNNING"] and hanging.exists()):
        time.sleep(0.2)
        if (out / "study.db").exists():
            try:
                with sqlite3.connect(out / "study.db") as db:
                    states = [s for (s,) in db.execute("SELECT state FROM trials ORDER BY number")]
            except sqlite3.OperationalError:  # tables not created yet, or locked
                continue
    proc.kill()
    proc.wait()
    assert states == ["COMPLETE", "COMPLETE", "RUNNING"] and hanging.exists()
    before = _trials(out)[:2]

    summary = search.run_search(n_trials=4, out=out, runner=make_stub(), **STUB)
    after = _trials(out)
    assert summary["counts"]["COMPLETE"] + summary["counts"]["PRUNED"] == 4
    assert [(t.number, t.params, t.value, t.datetime_complete) for t in after[:2]] == \
        [(t.number, t.params, t.value, t.datetime_complete) for t in before]
    assert after[2].state.name == "FAIL" and after[2].user_attrs["interrupted"]
    assert after[3].params == after[2].params and after[3].user_attrs["retry_of"] == 2  # run again first
    assert len(after) == 5

    search.run_search(n_trials=4, out=out, runner=make_stub(hang_on=0), **STUB)  # already done: runs nothing
    assert len(_trials(out)) == 5


def test_a_local_pool_shares_the_study(tmp_path):
    summary = search.run_search(n_trials=4, out=tmp_path, workers=2, runner=stub_runner, **STUB)
    finished = [r for r in summary["trials"] if r["state"] in ("COMPLETE", "PRUNED")]
    assert 4 <= len(finished) <= 5  # each worker stops once the study holds 4; one may be mid-trial then
    assert [r["number"] for r in summary["trials"] if r["baseline"]] == [0]
    assert len({json.dumps(r["params"], sort_keys=True) for r in summary["trials"]}) == len(summary["trials"])
    assert all((tmp_path / "trials" / f"{r['number']:04d}" / "ran").exists() for r in summary["trials"])


def test_a_study_is_continued_only_with_its_protocol(tmp_path):
    search.run_search(n_trials=1, out=tmp_path, runner=make_stub(), **STUB)
    with pytest.raises(ConfigError, match=r"was run with timesteps = 1000, not 2000"):
        search.run_search(n_trials=2, out=tmp_path, runner=make_stub(), **{**STUB, "timesteps": 2000})


def _tiny_base(tmp_path):
    data = yaml.safe_load(default_config_path("ppo").read_text(encoding="utf-8"))
    data["env_kwargs"]["episode_s"] = 0.2
    data["n_envs"] = 4  # rollouts of 4 x 128 = 512 steps: the space's smallest minibatch
    data["hyperparams"].update({"n_steps": 128, "batch_size": 512, "n_epochs": 2})
    path = tmp_path / "tiny.yaml"
    path.write_text(yaml.safe_dump(data), encoding="utf-8")
    return path, data


def test_a_pruned_training_stops_at_that_evaluation(tmp_path):
    from stable_baselines3.common import callbacks

    original = callbacks.EvalCallback
    _, data = _tiny_base(tmp_path)
    data["eval"] = {"freq": 500, "checkpoint_freq": 1500}
    reports = []
    value = search.train_and_validate("ppo", copy.deepcopy(data), tmp_path / "trial", 1500,
                                      lambda v: reports.append(v) or True)
    curve = np.load(tmp_path / "trial" / "evaluations.npz")
    assert len(reports) == 1 and curve["timesteps"].tolist() == [500]  # 3 evaluations without pruning
    assert value == pytest.approx(reports[0]) == pytest.approx(curve["results"].mean())
    assert (tmp_path / "trial" / "best" / "model.zip").exists()
    assert callbacks.EvalCallback is original


# the space's minibatches divide the rollouts of the shipped 256 envs; the tiny base's 4 envs leave a remainder
@pytest.mark.filterwarnings("ignore:You have specified a mini-batch size")
def test_a_real_search_reports_best_next_to_the_base_config(tmp_path, capsys):
    path, _ = _tiny_base(tmp_path)
    out = tmp_path / "out"
    summary = search.run_search("ppo", 2, 1000, out, config_path=path, eval_freq=500, aaca_reference=False)
    assert [r["state"] for r in summary["trials"]] == ["COMPLETE", "COMPLETE"]
    assert all(r["evaluations"] >= 2 for r in summary["trials"])
    for number in (0, 1):
        curve = np.load(out / "trials" / f"{number:04d}" / "evaluations.npz")
        assert summary["trials"][number]["value"] == pytest.approx(curve["results"].mean(axis=1).max())
    assert summary["baseline"]["number"] == 0
    assert summary["best"]["value"] == max(r["value"] for r in summary["trials"])
    best = yaml.safe_load((out / "best_config.yaml").read_text(encoding="utf-8"))
    assert best["eval"] == {"freq": 500, "checkpoint_freq": 1000}
    assert json.loads((out / "summary.json").read_text())["counts"]["COMPLETE"] == 2
    assert "base config (trial 0)" in (out / "summary.md").read_text()

    assert search.main(["--summary", "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "best trial #" in printed and "shipped config (trial #0)" in printed


def test_docs_list_the_search_space():
    text = (ROOT / "docs" / "search.md").read_text(encoding="utf-8")
    for space in search.SPACES.values():
        for name, dim in space.items():
            assert f"| `{name}` | `{dim.key}` | {dim.describe()} |" in text


@pytest.mark.parametrize(("argv", "match"), [
    (["--algo", "ppo"], "--algo, --timesteps and --out are required"),
    (["--summary", "--out", "nowhere"], r"nowhere/study.db: no study here"),
    (["--algo", "ppo", "--timesteps", "100", "--out", "x", "--eval-freq", "500"], "eval_freq = 500"),
])
def test_command_line_user_errors_are_one_line(argv, match, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert search.main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith("ddhls-gym: error: ") and err.count("\n") == 1
    assert re.search(match, err)


# --- safe on files from elsewhere ----------------------------------------------------------------------------

class _Payload:
    """A pickle that, if ever loaded, creates ``marker``."""

    def __init__(self, marker):
        self.marker = marker

    def __reduce__(self):
        return (pathlib.Path.touch, (self.marker,))


def failing_runner(algo, config, directory, timesteps, report):
    """:func:`make_stub`, but trial 1 raises (it writes ``error.json``)."""
    if directory.name == "0001":
        raise FloatingPointError("diverged")
    return make_stub()(algo, config, directory, timesteps, report)


def test_a_resumed_search_reads_no_pickle_and_a_foreign_study_file_is_one_error(tmp_path, capsys):
    out = tmp_path / "out"
    first = search.run_search(n_trials=2, out=out, runner=failing_runner, **STUB)
    assert [r["state"] for r in first["trials"]] == ["COMPLETE", "FAIL"]
    assert first["trials"][1]["error"] == "FloatingPointError('diverged')"
    marker = tmp_path / "payload-ran"
    payload = pickle.dumps(_Payload(marker))
    for error in out.glob("trials/*/error.json"):
        error.write_bytes(payload)
    resumed = search.run_search(n_trials=3, out=out, runner=failing_runner, **STUB)
    assert not marker.exists()
    assert _proposals(resumed)[:2] == _proposals(first)
    assert [r["state"] for r in resumed["trials"]] == ["COMPLETE", "FAIL", "COMPLETE", "COMPLETE"]
    assert "error" not in resumed["trials"][1]  # an unreadable error.json is left out, never unpickled
    written = [p for p in tmp_path.rglob("*") if p.is_file()]
    assert all(p.resolve().is_relative_to(out.resolve()) for p in written)
    assert not [p for p in written if p.name.endswith(".tmp")]  # atomic writes leave no temporary files
    assert sorted(p.name for p in (out / "trials").iterdir()) == ["0000", "0001", "0002", "0003"]

    (out / "study.db").write_bytes(payload)
    with pytest.raises(ConfigError, match=r"study\.db: not an SQLite database"):
        search.run_search(n_trials=4, out=out, runner=failing_runner, **STUB)
    with pytest.raises(ConfigError, match=r"study\.db: not an SQLite database"):
        search.summarise(out)
    assert search.main(["--summary", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("ddhls-gym: error: ") and err.count("\n") == 1 and "not an SQLite database" in err
    (out / "study.db").write_bytes(b"SQLite format 3\x00" + payload * 50)
    with pytest.raises(ConfigError, match=r"study\.db: not a readable Optuna study") as info:
        search.summarise(out)
    assert "\n" not in str(info.value)
    assert not marker.exists()


@pytest.mark.parametrize(("edit", "match"), [
    ({"n_trials": 10**400}, r"n_trials = <an integer of about 401 digits>: must be an integer in \[1, 100000\]"),
    ({"timesteps": 10**11}, r"timesteps = 100000000000: must be an integer in \[1, 10000000000\]"),
    ({"seed": -1}, r"seed = -1: must be an integer in \[0, "), ({"seed": 2**32}, r"seed = 4294967296"),
    ({"workers": 0}, r"workers = 0"), ({"sampler_startup": 1.5}, r"sampler_startup = 1\.5"),
    ({"eval_freq": 10**400}, r"eval_freq = <an integer of about 401 digits>"), ({"algo": "dqn"}, "algo = 'dqn'"),
])
def test_bad_search_arguments_are_one_config_error(tmp_path, edit, match):
    args = {**STUB, "n_trials": 2, **edit}
    with pytest.raises(ConfigError, match=match):
        search.run_search(out=tmp_path / "out", runner=make_stub(hang_on=0), **args)
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize(("text", "match"), [
    ("hyperparams: {learning_rate: " + "9" * 400 + "}", r"hyperparams\.learning_rate = <an integer of about 400 "
                                                        r"digits>: out of range; integers must be in \[-2\*\*63"),
    ("hyperparams: {n_steps: 1.0e+400}", r"hyperparams\.n_steps = inf: must be an integer"),
    ("policy_kwargs: {optimizer_kwargs: {bogus: 1}}", r"optimizer_kwargs \(keywords of torch\.optim\.Adam\)"),
    ("hyperparams: {rollout_buffer_kwargs: {bogus: 1}}", r"RolloutBuffer takes no keywords"),
    ("name: !!python/object/apply:os.system ['true']", "unsupported YAML tag"),
])
def test_a_bad_base_config_is_one_config_error_before_any_trial(tmp_path, text, match):
    path = tmp_path / "base.yaml"
    path.write_text(default_config_path("ppo").read_text(encoding="utf-8") + text + "\n", encoding="utf-8")
    with pytest.raises(ConfigError, match=match):
        search.run_search(n_trials=2, out=tmp_path / "out", config_path=path, runner=make_stub(hang_on=0), **STUB)
    with pytest.raises(ConfigError, match=r"cannot read \(Is a directory\)"):
        search.run_search(n_trials=2, out=tmp_path / "out", config_path=tmp_path, runner=make_stub(hang_on=0),
                          **STUB)
    assert not (tmp_path / "out" / "trials").exists()
