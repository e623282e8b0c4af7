"""rl-zoo3 files generated from the project's configs, the zoo runs on them, and docs/ecosystem.md's code blocks."""

from __future__ import annotations

import argparse
import os
import pathlib
import subprocess
import sys

import numpy as np
import pytest
import torch
import yaml

from ddhls_gym.agents.algorithms import ResidualSAC, ResidualTD3, build_model
from ddhls_gym.agents.config import ALGOS, default_config_path, load_config
from ddhls_gym.agents.train import make_training_env
from ddhls_gym.agents.zoo import (
    POLICIES,
    PolicyWarmup,
    ResidualPPOPolicy,
    check_zoo_files,
    main,
    zoo_config_path,
    zoo_eval_env_kwargs,
    zoo_hyperparams,
)

pytest.importorskip("rl_zoo3")

ROOT = pathlib.Path(__file__).resolve().parents[2]
DOC = ROOT / "docs" / "ecosystem.md"
ENV_ID = "ddhls_gym/DDHLSResidual-v2"
RUN = f"{ENV_ID.replace('/', '-')}"  # the zoo's folder and file name of the env


def _env() -> dict[str, str]:
    """The environment of a subprocess: this interpreter's ``python`` first on PATH, one BLAS thread."""
    return {**os.environ, "PATH": f"{pathlib.Path(sys.executable).parent}{os.pathsep}{os.environ['PATH']}",
            "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}


def _run(command: list[str] | str, cwd: pathlib.Path, timeout: float = 300) -> subprocess.CompletedProcess:
    shell = isinstance(command, str)
    result = subprocess.run(["bash", "-euo", "pipefail", "-c", command] if shell else command, cwd=cwd,
                            env=_env(), capture_output=True, text=True, timeout=timeout)
    assert result.returncode == 0, (f"{command}\n--- stdout\n{result.stdout[-3000:]}\n"
                                    f"--- stderr\n{result.stderr[-3000:]}")
    return result


def _state(model) -> dict[str, torch.Tensor]:
    return model.policy.state_dict()


def _same_weights(a, b) -> bool:
    sa, sb = _state(a), _state(b)
    return sa.keys() == sb.keys() and all(torch.equal(sa[k], sb[k]) for k in sa)


# --- the generated files ---------------------------------------------------------------------------------------


def test_shipped_files_equal_the_generator():
    assert check_zoo_files() == [], "run: python -m ddhls_gym.agents.zoo"
    for algo in ALGOS:
        assert zoo_config_path(algo) == default_config_path(algo).parent / "zoo" / f"{algo}.yml"


@pytest.mark.parametrize("algo", ALGOS)
def test_the_file_carries_every_setting_of_the_project_config(algo):
    config = load_config(algo=algo)
    entry = yaml.safe_load(zoo_config_path(algo).read_text(encoding="utf-8"))
    assert list(entry) == [ENV_ID]
    entry = entry[ENV_ID]
    assert entry == zoo_hyperparams(config)
    assert entry["n_envs"] == config.n_envs and entry["normalize"] == config.normalize
    assert entry["env_kwargs"] == config.env_kwargs_resolved() and entry["env_kwargs"]["info_level"] == "minimal"
    assert {k: entry[k] for k in config.hyperparams} == config.hyperparams
    assert entry["policy"] == POLICIES[algo]
    assert ("callback" in entry) == (algo != "ppo")
    assert ("noise_std" in entry) == (algo == "td3")


def test_the_command_line_converts_any_config_and_checks_the_shipped_files(tmp_path, capsys):
    out = tmp_path / "ppo_cc.yml"
    assert main(["--config", str(ROOT / "agents/configs/ppo_cc.yaml"), "--out", str(out), "--n-timesteps", "1000"]) == 0
    entry = yaml.safe_load(out.read_text(encoding="utf-8"))[ENV_ID]
    assert entry["n_timesteps"] == 1000 and entry["env_kwargs"]["aaca_gains"] == {"cogging_compensation": True}
    assert "name: 'ppo_cc'" in out.read_text(encoding="utf-8")
    assert main(["--check"]) == 0
    assert main(["--path", "sac"]) == 0
    assert capsys.readouterr().out.strip() == str(zoo_config_path("sac"))


# --- rl-zoo3's own reading of the files -----------------------------------------------------------------------


@pytest.mark.parametrize("algo", ALGOS)
def test_the_zoo_builds_the_model_of_ddhls_gym_train(algo, tmp_path, monkeypatch):
    from rl_zoo3.exp_manager import ExperimentManager
    from stable_baselines3.common.utils import set_random_seed

    monkeypatch.chdir(tmp_path)
    manager = ExperimentManager(argparse.Namespace(), algo, ENV_ID, str(tmp_path / "logs"), eval_freq=-1, seed=0,
                                device="cpu", config=str(zoo_config_path(algo)), verbose=0)
    set_random_seed(0)  # as rl_zoo3.train does before building
    model, _ = manager.setup_experiment()
    config = load_config(algo=algo)
    venv = make_training_env(config, 0)
    reference = build_model(config, venv, seed=0)
    try:
        assert type(model.policy).__name__ == POLICIES[algo].rsplit(".", 1)[-1]
        assert _same_weights(model, reference)
        assert model.env.num_envs == config.n_envs and manager.env_kwargs == config.env_kwargs_resolved()
        zoo_norm, norm = model.get_vec_normalize_env(), reference.get_vec_normalize_env()
        for key in ("gamma", "clip_obs", "clip_reward", "norm_obs", "norm_reward"):
            assert getattr(zoo_norm, key) == getattr(norm, key), key
        for key, value in config.hyperparams.items():
            got = getattr(model, key)
            if key == "learning_rate":
                got = model.lr_schedule(1.0)
            elif key == "clip_range":
                got = model.clip_range(1.0)
            elif key == "train_freq":
                got = got.frequency
            elif key == "ent_coef":
                got = model.ent_coef
            assert got == value, key
        if algo == "td3":
            assert np.array_equal(model.action_noise._sigma, reference.action_noise._sigma)
        assert [type(c) for c in manager.callbacks] == ([] if algo == "ppo" else [PolicyWarmup])
        n_obs, n_act = venv.observation_space.shape[0], venv.action_space.shape[0]
        obs = np.random.default_rng(0).normal(0, 3, (16, n_obs)).astype(np.float32)
        assert np.array_equal(model.predict(obs, deterministic=True)[0], np.zeros((16, n_act), np.float32))
    finally:
        model.env.close()
        venv.close()


@pytest.mark.parametrize(("algo", "residual"), [("sac", ResidualSAC), ("td3", ResidualTD3)])
def test_policy_warmup_makes_the_zoo_model_the_residual_algorithm(algo, residual):
    from stable_baselines3 import SAC, TD3

    config = load_config(algo=algo)
    venv = make_training_env(config, 0)
    try:
        model = {"sac": SAC, "td3": TD3}[algo]("MlpPolicy", venv, seed=0, device="cpu", buffer_size=100)
        callback = PolicyWarmup()
        callback.init_callback(model)
        callback.on_training_start({}, {})
        assert type(model) is residual
    finally:
        venv.close()


def test_policy_warmup_leaves_ppo_alone():
    config = load_config(algo="ppo")
    venv = make_training_env(config, 0)
    try:
        from stable_baselines3 import PPO

        model = PPO(ResidualPPOPolicy, venv, n_steps=64, batch_size=64, seed=0, device="cpu")
        callback = PolicyWarmup()
        callback.init_callback(model)
        callback.on_training_start({}, {})
        assert type(model) is PPO
    finally:
        venv.close()


# --- slow: whole trainings ------------------------------------------------------------------------------------


@pytest.mark.slow
@pytest.mark.parametrize(("algo", "steps"), [("ppo", 8000), ("sac", 4400), ("td3", 4400)])
def test_zoo_training_equals_ddhls_gym_train(algo, steps, tmp_path):
    """Two PPO updates / 400 SAC and TD3 gradient steps after the warm-up: identical weights and statistics.

    The zoo evaluates every 2000 steps and ``ddhls-gym train`` not at all at these budgets: the
    evaluation leaves training unchanged.
    """
    import pickle

    from ddhls_gym.agents.algorithms import ALGORITHM_CLASSES

    _run(["python", "-m", "rl_zoo3.train", "--algo", algo, "--env", ENV_ID, "--gym-packages", "ddhls_gym",
          "--conf-file", str(zoo_config_path(algo)), "-n", str(steps), "--eval-freq", "2000", "--eval-episodes", "1",
          "--eval-env-kwargs", *zoo_eval_env_kwargs(load_config(algo=algo)),
          "--num-threads", "1", "--device", "cpu", "--seed", "0", "--log-folder", "logs"], tmp_path)
    _run(["ddhls-gym", "train", "--algo", algo, "--timesteps", str(steps), "--seed", "0", "--out", "project",
          "--quiet"], tmp_path)
    cls = ALGORITHM_CLASSES[algo]
    zoo = cls.load(tmp_path / "logs" / algo / f"{RUN}_1" / f"{RUN}.zip", device="cpu")
    project = cls.load(tmp_path / "project" / "final" / "model.zip", device="cpu")
    assert _same_weights(zoo, project)
    config = load_config(algo=algo)
    venv = make_training_env(config, 0)
    assert not _same_weights(zoo, build_model(config, venv, seed=0))  # training moved the weights
    venv.close()
    with open(tmp_path / "logs" / algo / f"{RUN}_1" / RUN / "vecnormalize.pkl", "rb") as f:
        rms = pickle.load(f).obs_rms
    stats = np.load(tmp_path / "project" / "final" / "normalization.npz")
    assert np.array_equal(rms.mean, stats["mean"]) and np.array_equal(rms.var, stats["var"])
