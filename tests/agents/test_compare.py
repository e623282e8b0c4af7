"""compare: report files, statistics on the right numbers, a zero residual scores exactly AACA."""

import json
from pathlib import Path

import numpy as np
import pytest

from ddhls_gym.agents.algorithms import build_model
from ddhls_gym.agents.compare import MODEL_BASED, evaluate_batched, markdown_table, pretrained_models, run_compare
from ddhls_gym.agents.config import load_config
from ddhls_gym.agents.train import _metadata, _save, make_training_env
from ddhls_gym.errors import ConfigError
from ddhls_gym.studies.evaluate import design_plant, evaluate_cases, summarize
from ddhls_gym.studies.results_schema import validate_results
from ddhls_gym.studies.statistics import aggregate
from ddhls_gym.task.controllers import make_controller
from ddhls_gym.task.suites import list_cases


def _torque_config(algo):
    """The shipped config of ``algo`` with a torque residual: an untrained model is its base alone."""
    from ddhls_gym.agents.config import config_from_mapping, set_dotted

    data = load_config(algo=algo).to_mapping()
    set_dotted(data, "env_kwargs.residual_action", "torque")
    set_dotted(data, "env_kwargs.observe_bias_speed", False)
    data["env_kwargs"].pop("harmonic_gate", None)  # the gate is the phased law's
    return config_from_mapping(data)


@pytest.fixture(scope="module")
def zero_models(tmp_path_factory):
    root = tmp_path_factory.mktemp("models")
    dirs = []
    for algo, seed in (("ppo", 0), ("ppo", 1)):
        config = _torque_config(algo)
        env = make_training_env(config, seed)
        model = build_model(config, env, seed)
        d = root / f"{algo}_seed{seed}"
        _save(model, env, d, _metadata(config, seed, 0, "test", {}))
        dirs.append(d)
    return dirs


def test_compare_writes_the_report_and_a_zero_residual_equals_aaca(zero_models, tmp_path):
    result = run_compare(["micro-step"], zero_models, tmp_path, seeds=[0], workers=2, progress=False)
    for name in ("results.json", "results.md", "leaderboard.md", "traces.png", "learning_curves.png"):
        assert (tmp_path / name).exists(), name
    saved = json.loads((tmp_path / "results.json").read_text())
    # the leaderboard's table of this one submission, as `ddhls-gym leaderboard --results` builds it from the file
    from ddhls_gym.studies.leaderboard import build_leaderboard, leaderboard_markdown, load_results

    board = build_leaderboard(load_results([tmp_path]))
    assert (tmp_path / "leaderboard.md").read_text() == leaderboard_markdown(board)
    assert saved["aggregates"].keys() == result["aggregates"].keys()
    row = result["aggregates"]["micro-step"]
    assert row["ppo"]["n_seeds"] == 2 and row["ppo"]["n_cases"] == 4
    assert row["ppo"]["improvement"] == 0.0 and row["ppo"]["probability_of_improvement"] == 0.5
    cases = [c.name for c in list_cases("micro-step")]
    ref = summarize(evaluate_cases(lambda: make_controller("aaca", design_plant(None)), cases, [0]))
    assert row["aaca"]["mean_rms_nm"] == pytest.approx(ref["rms_error_nm"], rel=1e-12)
    assert result["do_no_harm"]["ppo_seed0"]["cases_worse_than_aaca_by_5pct"] == []
    assert "| micro-step | PPO | 2×4 |" in (tmp_path / "results.md").read_text()
    # a zero residual scores exactly 0; the bound is AACA's with every removable disturbance removed
    assert row["ppo"]["normalized_score"] == 0.0 and row["aaca"]["normalized_score"] == 0.0
    bound = result["bound"]
    assert bound["controller"] == "aaca" and "screw_motor.cogging_amplitude_n_m" in bound["overrides"]
    assert 0.0 < row["aaca"]["bound_rms_nm"] < 0.05 * row["aaca"]["mean_rms_nm"]
    assert row["aaca"]["headroom_nm"] == pytest.approx(row["aaca"]["mean_rms_nm"] - row["aaca"]["bound_rms_nm"])
    # the registered stacks run beside AACA, and the strongest of them is the learned models' paired reference
    for name in ("aaca-afc", "aaca-cc-afc"):
        assert 0.5 < row[name]["normalized_score"] < 1.0, name
    best = result["strongest_model_based"]["micro-step"]
    assert row[best]["mean_rms_nm"] == min(row[k]["mean_rms_nm"] for k in MODEL_BASED)
    assert result["against_strongest"]["micro-step"]["ppo"]["improvement"] < 0.0  # a zero residual is AACA
    # the saved file is what the shipped schema describes, and a broken copy is refused naming the path
    validate_results(saved)
    broken = json.loads(json.dumps(saved))
    broken["aggregates"]["micro-step"]["ppo"]["normalized_score"] = "high"
    with pytest.raises(ConfigError, match="aggregates/micro-step/ppo"):
        validate_results(broken)


def test_aggregate_statistics_against_hand_computed_values():
    aaca = np.array([10.0, 20.0, 40.0, 80.0])
    scores = np.array([[5.0, 10.0, 20.0, 40.0], [10.0, 20.0, 40.0, 80.0], [2.5, 5.0, 10.0, 20.0]])
    st = aggregate(scores, aaca)
    assert st["mean_rms_nm"] == pytest.approx(scores.mean())
    ratio = (scores / aaca).ravel()  # 0.5 ×4, 1 ×4, 0.25 ×4: IQM trims 3 from each end of 12
    assert st["improvement"] == pytest.approx(1 - np.mean(np.sort(ratio)[3:9]))
    assert st["probability_of_improvement"] == pytest.approx((4 * 1 + 4 * 0.5 + 4 * 1) / 12)
    assert st["improvement_ci_low"] <= st["improvement"] <= st["improvement_ci_high"]
    assert st["iqm_ci_low_nm"] <= st["iqm_rms_nm"] <= st["iqm_ci_high_nm"]
    assert st["worst_case_ratio"] == 1.0


def test_bootstrap_interval_narrows_with_more_seeds():
    rng = np.random.default_rng(0)
    aaca = np.full(6, 20.0)
    wide = aggregate(rng.normal(10, 3, (3, 6)), aaca)
    narrow = aggregate(rng.normal(10, 3, (30, 6)), aaca)
    assert (narrow["iqm_ci_high_nm"] - narrow["iqm_ci_low_nm"]) < (wide["iqm_ci_high_nm"] - wide["iqm_ci_low_nm"])


def test_markdown_table_renders_every_controller():
    a = np.array([10.0, 20.0])
    result = {"seeds": [0], "drive_mode": "dual",
              "aggregates": {"s": {"aaca": aggregate(a[None], a), "sac": aggregate(a[None] / 2, a)}},
              "do_no_harm": {"sac_seed0": {"worst_case": "s/x", "worst_ratio_to_aaca": 0.5,
                                           "cases_worse_than_aaca_by_5pct": []}}}
    text = markdown_table(result)
    assert "| s | SAC | 1×2 | 7.50 |" in text and "+50.0%" in text


def test_shipped_models_load_with_their_metadata():
    from ddhls_gym.agents.policy import ResidualPolicy

    assert pretrained_models(2) and pretrained_models(3)
    assert sorted(pretrained_models(2) + pretrained_models(3)) == pretrained_models()
    for version in (2, 3):
        for d in pretrained_models(version):
            policy = ResidualPolicy.load(d, env_id=f"ddhls_gym/DDHLSResidual-v{version}")
            assert policy.metadata["command"].startswith("ddhls-gym train")
            assert policy.metadata["env_id"] == f"ddhls_gym/DDHLSResidual-v{version}"
            if policy.metadata["env_kwargs"].get("residual_action", "torque") != "torque":
                assert policy.metadata["env_kwargs"]["harmonic_gate"] is True
                assert policy.env_kwargs["harmonic_gate"] is True  # evaluate and compare run it with its gate
            if version == 3:  # every v3 model is shipped for a track
                from ddhls_gym.agents.compare import model_track

                assert model_track(d) is not None, d.name


@pytest.mark.parametrize("seed", [0, 3])
def test_shipped_residuals_on_aaca_cc_beat_aaca_cc_on_the_validation_set(seed):
    """The validation set (no suite case) chose their checkpoints; each beats its base there on average.

    Measured (seed 0): 0.50–0.71 of AACA+CC's RMS on five cases and 1.30 on the sinusoid at 480 rpm with a
    cogging-free screw motor, the one condition where the residual does harm."""
    from ddhls_gym.agents.policy import ResidualPolicy
    from ddhls_gym.agents.validation import VALIDATION_CASES
    from ddhls_gym.studies.evaluate import design_plant, run_case
    from ddhls_gym.task.controllers import make_controller

    policy = ResidualPolicy.load(Path(__file__).resolve().parents[2] / "agents" / "pretrained" / f"ppo_cc_seed{seed}")
    assert policy.group == "ppo_cc" and policy.env_kwargs["aaca_gains"] == {"cogging_compensation": True}
    ratios = []
    for _, ref, plant, bias in VALIDATION_CASES:
        ref = {**ref, "duration_s": 3.0}
        extra = {} if bias is None else {"bias_rad_s": bias}
        base = run_case(make_controller("aaca-cc", design_plant(plant)), reference=ref, plant=plant, env_kwargs=extra)
        res = run_case(policy, reference=ref, plant=plant, env_kwargs={**policy.env_kwargs, **extra})
        ratios.append(res.metrics["rms_error_nm"] / base.metrics["rms_error_nm"])
    print("residual / AACA+CC per validation case:", np.round(ratios, 3))
    assert np.mean(ratios) < 0.8 and max(ratios) < 1.5, ratios


@pytest.mark.slow  # ten-minute cases
def test_compare_with_long_cases_batched_across_controllers_gives_the_same_records(zero_models, tmp_path,
                                                                                   monkeypatch):
    import ddhls_gym.agents.compare as compare
    import ddhls_gym.studies.evaluate as evaluate
    from ddhls_gym.agents.config import config_from_mapping, set_dotted

    data = load_config(algo="ppo").to_mapping()
    set_dotted(data, "env_kwargs.observe_bias_speed", False)  # a third configuration, also on AACA, with its law
    config = config_from_mapping(data)
    env = make_training_env(config, 5)
    _save(build_model(config, env, 5), env, tmp_path / "ppo_seed5", _metadata(config, 5, 0, "test", {}))
    models = [*zero_models, pretrained_models()[0], tmp_path / "ppo_seed5"]  # AACA, AACA+CC with warm-up, AACA
    plain = run_compare(["reversal"], models, tmp_path / "plain", workers=1, progress=False)
    monkeypatch.setattr(evaluate, "BATCH_MIN_S", 3.5)  # the 4 s reversal cases run batched across controllers
    calls = []
    monkeypatch.setattr(compare, "evaluate_batched", lambda *a: calls.append(a[0]) or evaluate_batched(*a))
    batched = run_compare(["reversal"], models, tmp_path / "batched", workers=1, progress=False)
    # the long and the short cases of each group: the PID and the three stacks; the third configuration with its
    # law; AACA+CC with its model and their law; the zero models with AACA (each base once)
    assert sorted(len(members) for members in calls) == [2, 2, 3, 3, 3, 3, 4, 4]
    assert len(batched["controllers"]["aaca"]["cases"]) == len(plain["controllers"]["aaca"]["cases"]) == 5
    assert batched["controllers"] == plain["controllers"]
    assert batched["aggregates"] == plain["aggregates"]
    # and a batched record is the single env's run (a residual with a warm-up)
    from ddhls_gym.agents.policy import ResidualPolicy
    from ddhls_gym.studies.evaluate import run_case

    policy = ResidualPolicy.load(models[2])
    record = next(r for r in plain["controllers"][policy.name]["cases"] if r["case"] == "reversal/sine_100nm_2hz")
    assert record["rms_error_nm"] == run_case(policy, case="reversal/sine_100nm_2hz").metrics["rms_error_nm"]


@pytest.mark.parametrize(("options", "size", "last"), [
    ({"observe_bias_speed": True}, 28, "bias_speed"),
    ({"observe_bias_speed": True, "observe_error_memory": True}, 33, "error_memory_rms"),
    ({"observe_bias_speed": True, "residual_action": "harmonic_adaptation"}, 44, "harmonic_error_cos_nut_ripple"),
    ({"observe_bias_speed": True, "residual_action": "harmonic_phased"}, 44, "harmonic_error_cos_nut_ripple")])
def test_a_model_trained_with_optional_entries_loads_with_them_and_evaluates(tmp_path, options, size, last):
    from ddhls_gym.agents.config import config_from_mapping, set_dotted
    from ddhls_gym.agents.policy import ModelMismatchError, ResidualPolicy
    from ddhls_gym.studies.evaluate import run_case, run_cases_batched

    data = _torque_config("ppo").to_mapping()
    for key, value in options.items():
        set_dotted(data, f"env_kwargs.{key}", value)
    config = config_from_mapping(data)
    env = make_training_env(config, 0)
    assert env.observation_space.shape == (size,)
    _save(build_model(config, env, 0), env, tmp_path / "m", _metadata(config, 0, 0, "test", {}))
    policy = ResidualPolicy.load(tmp_path / "m")
    assert all(policy.env_kwargs[key] == value for key, value in options.items())
    assert policy.metadata["observation_names"][-1] == last and len(policy.metadata["observation_names"]) == size
    assert policy.metadata["action_dim"] == env.action_space.shape[0]
    single = run_case(policy, case="macro-speed/1um_s_300rpm", seed=0)
    batched = run_cases_batched(lambda: policy, ["macro-speed/1um_s_300rpm"], 0)[0]
    assert batched.metrics == single.metrics
    meta = json.loads((tmp_path / "m" / "metadata.json").read_text())
    meta["env_kwargs"].pop(list(options)[-1])  # the recorded layout no longer matches the recorded kwargs
    (tmp_path / "m" / "metadata.json").write_text(json.dumps(meta))
    with pytest.raises(ModelMismatchError, match="observation layout differs"):
        ResidualPolicy.load(tmp_path / "m")


def test_an_untrained_law_is_reported_beside_its_models(tmp_path):
    """A ``harmonic_phased`` model's zero output is the loop model's law, not AACA: compare measures it as ``law``,
    with the records of a zero output in that model's environment."""
    from ddhls_gym.agents.compare import _ZeroOutput
    from ddhls_gym.studies.evaluate import run_case

    config = load_config(algo="ppo")
    assert config.env_kwargs["residual_action"] == "harmonic_phased"
    env = make_training_env(config, 0)
    model_dir = tmp_path / "ppo_seed0"
    _save(build_model(config, env, 0), env, model_dir, _metadata(config, 0, 0, "test", {}))
    result = run_compare(["micro-step"], [model_dir], tmp_path / "out", workers=1, progress=False)
    law = result["controllers"]["law"]
    assert law["kind"] == "law" and law["base"] == "aaca" and len(law["cases"]) == 4
    from ddhls_gym.agents.policy import ResidualPolicy

    kwargs = ResidualPolicy.load(model_dir).env_kwargs
    run = run_case(_ZeroOutput("ddhls_gym/DDHLSResidual-v2", kwargs), case="micro-step/10nm")
    assert law["cases"][0]["rms_error_nm"] == run.metrics["rms_error_nm"]
    aaca = result["controllers"]["aaca"]["cases"][0]["rms_error_nm"]
    assert law["cases"][0]["rms_error_nm"] < 0.5 * aaca  # the law cancels the 60 rpm cogging and ripple
    assert "law" in result["do_no_harm"] and "| micro-step | untrained law on AACA | 1×4 |" in (
        tmp_path / "out" / "results.md").read_text()


def test_a_track_sets_the_suites_plant_version_and_its_shipped_models():
    from ddhls_gym.agents.compare import model_track, track_comparison
    from ddhls_gym.task.tracks import get_level

    suites, plant, version, models = track_comparison("on-aaca")
    assert suites == ["low-speed", "reversal", "thermal"] and plant is None and version == 3
    assert models and all(model_track(m) == "on-aaca" for m in models)
    assert sorted(models) == sorted(m for m in pretrained_models(3) if model_track(m) == "on-aaca")
    suites, plant, _, _ = track_comparison("on-aaca", "unseen", models=[])
    assert suites == ["low-speed", "reversal"] and plant == get_level("unseen").plant_path()
    assert track_comparison("on-aaca", "robust", models=[])[0] == ["robust"]


@pytest.mark.parametrize(("kwargs", "match"), [
    ({"suites": ["micro-step"]}, "the level sets the suites"),
    ({"plant": "x.toml"}, "the level sets the plant"),
    ({"version": 2}, "not environment version 2"),
    ({"models": ["agents/pretrained/ppo_seed0"]}, r"ppo_seed0: a model of no track, not of track on-aaca"),
])
def test_a_track_comparison_refuses_what_contradicts_the_track(kwargs, match):
    from ddhls_gym.agents.compare import track_comparison

    if "models" in kwargs:
        kwargs = {"models": [str(Path(__file__).resolve().parents[2] / kwargs["models"][0])]}
    with pytest.raises(ConfigError, match=match):
        track_comparison("on-aaca", **kwargs)


def test_a_baseline_joins_a_batch_of_residual_models_only_as_their_own_base():
    """AACA (or AACA+CC) runs as a zero residual among the models it is the base of, and nowhere else: a zero
    residual on another registered stack is that stack, not AACA."""
    from ddhls_gym.agents.compare import _batch_groups

    kwargs = {"on_stack": {"residual_scale": 0.002, "base_controller": "aaca-cc-afc-ef"},
              "on_aaca": {"residual_scale": 0.01},
              "on_cc": {"residual_scale": 0.002, "aaca_gains": {"cogging_compensation": True}}}
    groups = _batch_groups(kwargs)
    home = {kind: [g for g in groups if (kind, None) in g] for kind in MODEL_BASED}
    assert all(len(found) == 1 for found in home.values())  # each baseline runs once
    assert ("residual", "on_aaca") in home["aaca"][0] and ("residual", "on_cc") in home["aaca-cc"][0]
    assert not any(m[0] == "residual" for m in home["aaca-cc-afc-ef"][0])  # in DDHLS-v3, with the other stacks
    only_stack = _batch_groups({"on_stack": kwargs["on_stack"]})
    assert [("residual", "on_stack")] in only_stack and ("aaca", None) in only_stack[-1]
