"""leaderboard: rows from any set of results files, ordered by normalised score, with a profile; bad inputs named."""

import json
import shutil

import pytest

from ddhls_gym.cli import main
from ddhls_gym.errors import ConfigError
from ddhls_gym.studies.leaderboard import build_leaderboard, load_results


@pytest.fixture(scope="module")
def two_results(tmp_path_factory):
    root = tmp_path_factory.mktemp("lb")
    for name, seed in (("machine_a", "0"), ("machine_b", "1")):
        assert main(["compare", "--baselines-only", "--suite", "micro-step", "--seeds", seed, "--quiet",
                     "--out", str(root / name)]) == 0
    return root


def test_the_board_ranks_every_entry_of_every_file_by_its_normalised_score(two_results, tmp_path):
    out = tmp_path / "board"
    assert main(["leaderboard", "--results", str(two_results / "machine_a"),
                 str(two_results / "machine_b" / "results.json"), "--out", str(out)]) == 0
    board = json.loads((out / "leaderboard.json").read_text())
    assert board["submissions"] == ["machine_a", "machine_b"]
    rows = [r for r in board["rows"] if r["suite"] == "micro-step"]
    assert len(rows) == 2 * 6  # six registered model-based controllers per file
    scores = [r["normalized_score"] for r in rows]
    assert scores == sorted(scores, reverse=True)
    # each row is its file's aggregate, unchanged
    a = json.loads((two_results / "machine_a" / "results.json").read_text())
    row = next(r for r in rows if r["submission"] == "machine_a" and r["entry"] == "aaca-cc-afc")
    assert row["normalized_score"] == a["aggregates"]["micro-step"]["aaca-cc-afc"]["normalized_score"]
    assert next(r for r in rows if r["entry"] == "aaca")["normalized_score"] == 0.0
    table = (out / "leaderboard.md").read_text()
    assert "| micro-step | 1 |" in table and "machine_b" in table
    assert (out / "profile.png").stat().st_size > 5_000
    # the profile's per-case scores are (B − X) / (B − L) of the records: the reference's are all 0
    assert set(board["profiles"]["machine_a: aaca"]) == {0.0}
    assert min(board["profiles"]["machine_a: aaca-cc-afc-ef"]) > 0.5


def test_a_file_that_is_not_a_result_or_of_another_version_is_refused_naming_it(two_results, tmp_path):
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"suites": []}))
    with pytest.raises(ConfigError, match=r"bad\.json"):
        load_results([bad])
    with pytest.raises(ConfigError, match=r"no results\.json"):
        load_results([tmp_path / "nowhere"])
    other = tmp_path / "v3"
    shutil.copytree(two_results / "machine_a", other)
    data = json.loads((other / "results.json").read_text())
    data["env_version"] = 3
    (other / "results.json").write_text(json.dumps(data))
    with pytest.raises(ConfigError, match="different environment versions"):
        load_results([two_results / "machine_a", other])
    assert main(["leaderboard", "--results", str(bad), "--out", str(tmp_path / "x")]) == 2
    assert build_leaderboard(load_results([other]))["env_version"] == 3


@pytest.fixture(scope="module")
def outside_model(tmp_path_factory):
    """A residual trained with stable-baselines3 directly (not ``ddhls-gym train``), one PPO update, exported in the
    safe model format (``docs/ecosystem.md``, "stable-baselines3 directly")."""
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecNormalize

    from ddhls_gym.agents.model_files import export_sb3_model
    from ddhls_gym.agents.policy import observation_names_of
    from ddhls_gym.agents.vec_env import make_batched_vec_env

    env_id, kwargs = "ddhls_gym/DDHLSResidual-v2", {"task": "random", "episode_s": 0.5, "info_level": "minimal"}
    torch.set_num_threads(1)
    venv = VecNormalize(make_batched_vec_env(env_id, 8, seed=0, env_kwargs=kwargs), gamma=0.99)
    model = PPO("MlpPolicy", venv, n_steps=64, batch_size=256, n_epochs=1, seed=0, device="cpu",
                policy_kwargs={"net_arch": [16, 16]})
    model.learn(total_timesteps=512)
    directory = tmp_path_factory.mktemp("outside") / "my_ppo"
    export_sb3_model(model, directory, {"env_id": env_id, "observation_names": observation_names_of(kwargs),
                                        "action_dim": 2, "algo": "ppo", "seed": 0, "env_kwargs": kwargs,
                                        "config": {"name": "my_ppo"}}, venv)
    return directory


def test_a_model_trained_outside_the_project_enters_the_board_beside_another_machines_baselines(
        two_results, outside_model, tmp_path):
    submitted = tmp_path / "submitted"
    assert main(["compare", "--models", str(outside_model), "--suite", "micro-step", "--seeds", "0", "--quiet",
                 "--out", str(submitted)]) == 0
    out = tmp_path / "board"
    assert main(["leaderboard", "--results", str(submitted), str(two_results / "machine_b"), "--out", str(out)]) == 0
    board = json.loads((out / "leaderboard.json").read_text())
    assert board["submissions"] == ["submitted", "machine_b"]
    (row,) = [r for r in board["rows"] if r["entry"] == "my_ppo"]
    result = json.loads((submitted / "results.json").read_text())
    assert row["submission"] == "submitted" and row["suite"] == "micro-step"
    assert row["normalized_score"] == result["aggregates"]["micro-step"]["my_ppo"]["normalized_score"]
    assert "my_ppo" in (out / "leaderboard.md").read_text()
    assert "submitted: my_ppo" in board["profiles"]


def test_a_track_keeps_its_models_and_the_registered_controllers(outside_model, tmp_path):
    submitted = tmp_path / "submitted"
    assert main(["compare", "--models", str(outside_model), "--suite", "micro-step", "--seeds", "0", "--quiet",
                 "--out", str(submitted)]) == 0
    result = json.loads((submitted / "results.json").read_text())
    (label,) = [k for k, c in result["controllers"].items() if c["kind"] == "residual"]
    assert result["controllers"][label]["track"] is None  # a v2 model: no track
    result["controllers"][label]["track"] = "on-aaca"  # as a v3 model of the track records it
    (submitted / "results.json").write_text(json.dumps(result))
    (data,) = load_results([submitted])
    on = build_leaderboard([data], track="on-aaca")
    assert {r["entry"] for r in on["rows"]} == set(result["aggregates"]["micro-step"])
    assert next(r for r in on["rows"] if r["entry"] == "my_ppo")["track"] == "on-aaca"
    off = build_leaderboard([data], track="on-strongest")
    assert "my_ppo" not in {r["entry"] for r in off["rows"]} and "submitted: my_ppo" not in off["profiles"]
    assert {r["entry"] for r in off["rows"]} == set(result["aggregates"]["micro-step"]) - {"my_ppo"}
    out = tmp_path / "board"
    assert main(["leaderboard", "--results", str(submitted), "--track", "on-strongest", "--out", str(out)]) == 0
    assert "track on-strongest" in (out / "leaderboard.md").read_text()
    with pytest.raises(ConfigError, match="track = 'nope'"):
        build_leaderboard([data], track="nope")


def test_compare_full_runs_every_track_at_every_level_and_keeps_what_is_finished(tmp_path, monkeypatch):
    import ddhls_gym.agents.compare as compare
    from ddhls_gym.task import tracks

    monkeypatch.setattr(tracks, "LEVELS", (tracks.Level("quick", ("micro-step",), None, "four short cases"),))
    asked = []

    def shipped(version=None):  # the registered controllers only
        asked.append(version)
        return []
    monkeypatch.setattr(compare, "pretrained_models", shipped)
    out = tmp_path / "full"
    assert main(["compare", "--full", "--quiet", "--out", str(out)]) == 0
    assert asked == [3] * len(tracks.TRACKS)  # every track's shipped models, in one comparison per level
    result = json.loads((out / "quick" / "results.json").read_text())
    assert result["level"] == "quick" and "track" not in result and result["env_version"] == 3
    board = json.loads((out / "leaderboard-quick.json").read_text())
    assert board["submissions"] == ["quick"]
    assert "| micro-step | 1 |" in (out / "leaderboard-quick.md").read_text()
    calls = []
    monkeypatch.setattr(compare, "run_compare", lambda *a, **k: calls.append(a))
    assert main(["compare", "--full", "--quiet", "--out", str(out)]) == 0
    assert calls == []  # the level was finished: kept
    (out / "stray.txt").write_text("x")
    assert main(["compare", "--full", "--out", str(out)]) == 2  # a directory holding other files: refused
    assert main(["compare", "--full", "--suite", "micro-step", "--out", str(tmp_path / "y")]) == 2
