"""Residual training: zero-initialised policies start as AACA, no random warm-up, save/load/evaluate; the shipped
loop-phased configs train, save and load."""

import json

import numpy as np
import pytest
import yaml

from ddhls_gym.agents.algorithms import build_model
from ddhls_gym.agents.config import config_from_mapping, default_config_path, load_config
from ddhls_gym.agents.policy import ModelFileError, ModelMismatchError, ResidualPolicy
from ddhls_gym.agents.train import make_training_env, train
from ddhls_gym.studies.evaluate import design_plant, run_case
from ddhls_gym.task.controllers import make_controller

CASE = "micro-step/20nm"


def _tiny(algo, phased=False, **extra):
    """The shipped config of ``algo``, small; a torque residual (27 observations, 2 actions) unless ``phased``."""
    data = yaml.safe_load(default_config_path(algo).read_text(encoding="utf-8"))
    if not phased:
        data["env_kwargs"]["residual_action"] = "torque"
        data["env_kwargs"].pop("observe_bias_speed", None)
        data["env_kwargs"].pop("harmonic_gate", None)  # the gate is the phased law's
    data["env_kwargs"]["episode_s"] = 0.2
    data["n_envs"] = 2
    data["eval"] = {"freq": 400, "checkpoint_freq": 400}
    if algo == "ppo":
        data["hyperparams"].update({"n_steps": 64, "batch_size": 64, "n_epochs": 2})
    else:
        data["hyperparams"].update({"learning_starts": 100, "buffer_size": 2000, "batch_size": 32})
    data.update(extra)
    return data


@pytest.mark.parametrize("algo", ["ppo", "sac", "td3"])
def test_untrained_policy_outputs_exactly_zero(algo):
    config = config_from_mapping(_tiny(algo))
    env = make_training_env(config, seed=0)
    model = build_model(config, env, seed=0)
    obs = np.random.default_rng(0).normal(0, 3, (16, 27)).astype(np.float32)
    actions, _ = model.predict(obs, deterministic=True)
    assert np.array_equal(actions, np.zeros_like(actions))


@pytest.mark.parametrize("algo", ["sac", "td3"])
def test_no_full_scale_random_warmup(algo):
    config = config_from_mapping(_tiny(algo, hyperparams={**_tiny(algo)["hyperparams"], "learning_starts": 10**6}))
    env = make_training_env(config, seed=0)
    model = build_model(config, env, seed=0)
    model.learn(300)
    acts = model.replay_buffer.actions[:model.replay_buffer.pos].reshape(-1, 2)
    assert acts.shape[0] >= 250 and np.max(np.abs(acts)) < 0.7  # uniform warm-up: ~30 % of draws above 0.7
    from stable_baselines3 import SAC

    vanilla = SAC("MlpPolicy", make_training_env(config, seed=0), learning_starts=10**6, seed=0, device="cpu")
    vanilla.learn(300)
    vact = vanilla.replay_buffer.actions[:vanilla.replay_buffer.pos].reshape(-1, 2)
    assert np.max(np.abs(vact)) > 0.9  # what the override prevents


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    out = tmp_path_factory.mktemp("ppo")
    cfg = out / "tiny.yaml"
    cfg.write_text(yaml.safe_dump(_tiny("ppo")), encoding="utf-8")
    best = train("ppo", 1024, 3, out, cfg, progress=False)
    return out, best


def test_training_writes_models_curves_and_metadata(trained):
    out, best = trained
    for d in (best, out / "final"):
        assert {"model.zip", "normalization.npz", "metadata.json"} <= {p.name for p in d.iterdir()}
    meta = json.loads((out / "final" / "metadata.json").read_text())
    assert meta["env_id"] == "ddhls_gym/DDHLSResidual-v2" and meta["seed"] == 3 and len(meta["observation_names"]) == 27
    assert "--timesteps 1024" in meta["command"] and meta["train_steps_per_s"] > 0
    curve = np.load(out / "evaluations.npz")
    assert len(curve["timesteps"]) >= 1
    checkpoints = sorted((out / "checkpoints").iterdir())
    assert checkpoints
    assert ResidualPolicy.load(checkpoints[0]).metadata["seed"] == 3  # a checkpoint is a checked model directory


def test_save_load_evaluate_is_identical(trained):
    _, best = trained
    runs = [run_case(ResidualPolicy.load(best), case=CASE, seed=1, env_id="ddhls_gym/DDHLSResidual-v2")
            for _ in range(2)]
    assert runs[0].metrics == runs[1].metrics
    np.testing.assert_array_equal(runs[0].error_m, runs[1].error_m)


def test_frozen_normalisation_matches_vecnormalize(trained):
    out, _ = trained
    from stable_baselines3.common.vec_env import VecNormalize

    policy = ResidualPolicy.load(out / "final")
    env = make_training_env(load_config(out / "tiny.yaml"), seed=0)
    assert isinstance(env, VecNormalize)
    env.obs_rms.mean, env.obs_rms.var = policy.mean.copy(), (policy.std**2 - env.epsilon)
    obs = np.random.default_rng(1).normal(0, 2, (4, 27)).astype(np.float32)
    np.testing.assert_allclose(policy.normalize(obs), env.normalize_obs(obs), rtol=1e-6, atol=1e-6)


def test_zero_policy_evaluates_exactly_as_aaca(tmp_path):
    config = config_from_mapping(_tiny("td3"))
    env = make_training_env(config, seed=0)
    model = build_model(config, env, seed=0)
    from ddhls_gym.agents.train import _metadata, _save

    _save(model, env, tmp_path, _metadata(config, 0, 0, "test", {}))
    res = run_case(ResidualPolicy.load(tmp_path), case=CASE, seed=2, env_id="ddhls_gym/DDHLSResidual-v2")
    ref = run_case(make_controller("aaca", design_plant(None)), case=CASE, seed=2)
    assert res.metrics == ref.metrics


@pytest.mark.parametrize(("field", "value", "match"), [
    ("env_id", "ddhls_gym/DDHLS-v2", "trained for env 'ddhls_gym/DDHLS-v2'"),
    ("observation_names", ["table_error"] * 27, "observation layout differs.*index 1"),
    ("format", 99, "metadata format"),
])
def test_loading_a_mismatched_model_fails_clearly(trained, tmp_path, field, value, match):
    import shutil

    _, best = trained
    bad = tmp_path / "bad"
    shutil.copytree(best, bad)
    meta = json.loads((bad / "metadata.json").read_text())
    meta[field] = value
    (bad / "metadata.json").write_text(json.dumps(meta))
    with pytest.raises(ModelMismatchError, match=match):
        ResidualPolicy.load(bad)


def test_a_model_of_a_compatible_earlier_version_loads_and_an_older_plants_model_does_not(trained, tmp_path):
    """v1 changed only the plant kernel: a model saved for DDHLSResidual-v0 loads for v1. v2 is another plant:
    neither a v0 nor a v1 model loads for it."""
    import shutil

    _, best = trained
    old = tmp_path / "old"
    shutil.copytree(best, old)
    meta = json.loads((old / "metadata.json").read_text())
    meta["env_id"] = "ddhls_gym/DDHLSResidual-v0"
    (old / "metadata.json").write_text(json.dumps(meta))
    v1 = "ddhls_gym/DDHLSResidual-v1"
    assert ResidualPolicy.load(old, env_id=v1).metadata["env_id"] == "ddhls_gym/DDHLSResidual-v0"
    for env_id in ("ddhls_gym/DDHLSResidual-v0", v1):
        meta["env_id"] = env_id
        (old / "metadata.json").write_text(json.dumps(meta))
        with pytest.raises(ModelMismatchError, match="not 'ddhls_gym/DDHLSResidual-v2'; retrain"):
            ResidualPolicy.load(old)


def test_not_a_model_directory(tmp_path):
    with pytest.raises(ModelFileError, match=r"no metadata\.json"):
        ResidualPolicy.load(tmp_path)


def test_training_is_deterministic_for_a_seed(tmp_path, trained):
    out, _ = trained
    again = train("ppo", 1024, 3, tmp_path / "again", out / "tiny.yaml", progress=False)
    a = ResidualPolicy.load(out / "final").weights
    b = ResidualPolicy.load(again.parent / "final").weights
    assert a.keys() == b.keys() and all(np.array_equal(a[k], b[k]) for k in a)


def test_info_level_does_not_change_training(tmp_path):
    models = []
    for level in ("full", "minimal"):
        data = _tiny("ppo")
        data["env_kwargs"]["info_level"] = level
        cfg = tmp_path / f"{level}.yaml"
        cfg.write_text(yaml.safe_dump(data), encoding="utf-8")
        train("ppo", 512, 1, tmp_path / level, cfg, progress=False)
        models.append(ResidualPolicy.load(tmp_path / level / "final").weights)
    assert all(np.array_equal(models[0][k], models[1][k]) for k in models[0])


def test_ppo_learns_to_beat_aaca_on_the_validation_set(tmp_path):
    """End to end: 60 k steps of the shipped PPO config beat AACA by far (on the v2 validation set: measured −89
    against AACA's −928; the loop-phased law starts there)."""
    from ddhls_gym.agents.search import aaca_validation_reward

    data = yaml.safe_load(default_config_path("ppo").read_text(encoding="utf-8"))
    data["eval"] = {"freq": 20000, "checkpoint_freq": 60000}
    cfg = tmp_path / "ppo.yaml"
    cfg.write_text(yaml.safe_dump(data), encoding="utf-8")
    train("ppo", 60000, 0, tmp_path / "run", cfg, progress=False)
    best = np.load(tmp_path / "run" / "evaluations.npz")["results"].mean(axis=1).max()
    aaca = aaca_validation_reward()
    assert aaca < -80.0
    assert best > 0.5 * aaca  # at least a 50 % lower validation cost than AACA's


@pytest.mark.parametrize("algo", ["ppo", "sac"])
def test_the_shipped_loop_phased_configs_train_save_and_load(algo, tmp_path):
    config = config_from_mapping(_tiny(algo, phased=True))
    assert config.env_kwargs["residual_action"] == "harmonic_phased"
    env = make_training_env(config, seed=0)
    model = build_model(config, env, seed=0)
    obs = np.random.default_rng(0).normal(0, 3, (4, 44)).astype(np.float32)
    assert np.array_equal(model.predict(obs, deterministic=True)[0], np.zeros((4, 8), dtype=np.float32))
    model.learn(300)
    from ddhls_gym.agents.train import _metadata, _save

    _save(model, env, tmp_path / "m", _metadata(config, 0, 300, "test", {}))
    policy = ResidualPolicy.load(tmp_path / "m")
    assert policy.metadata["action_dim"] == 8 and policy.env_kwargs["residual_action"] == "harmonic_phased"
    assert policy.act(np.zeros(44, dtype=np.float32)).shape == (8,)
