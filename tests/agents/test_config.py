"""Training configs: the shipped YAML files load; malformed ones raise ConfigError naming the key."""

import pytest

from agents.config import ALGOS, load_config
from ddhls_gym.errors import ConfigError


@pytest.mark.parametrize("algo", ALGOS)
def test_shipped_configs_load_and_make_the_residual_env(algo):
    import gymnasium as gym

    import ddhls_gym  # noqa: F401

    config = load_config(algo=algo)
    assert config.algo == algo
    env = gym.make(config.env_id, **config.env_kwargs_resolved())
    obs, _ = env.reset(seed=0)
    assert obs.shape == (27,)


@pytest.mark.parametrize(("text", "match"), [
    ("algo: ppo\nlearning_rate: 0.1\n", "unknown key.*learning_rate"),
    ("algo: dqn\n", "algo = 'dqn'"),
    ("algo: ppo\nn_envs: 0\n", "n_envs"),
    ("algo: ppo\nnormalize: {norm_obs: true, clip: 3}\n", "normalize.*unknown key.*clip"),
    ("algo: ppo\neval: {freq: -5}\n", "eval.freq"),
    ("algo: ppo\nenv_id: CartPole-v1\n", "env_id"),
    ("algo: ppo\npolicy_kwargs: {activation_fn: sigmoid}\n", "activation_fn"),
    ("algo: ppo\nrandomize: maybe\n", "randomize"),
    ("algo: ppo\nname: ppo cc\n", "name = 'ppo cc'"),
    ("algo: [ppo\n", "YAML syntax error"),
    ("- just a list\n", "mapping at the top level"),
])
def test_malformed_config_names_the_problem(tmp_path, text, match):
    path = tmp_path / "bad.yaml"
    path.write_text(text, encoding="utf-8")
    with pytest.raises(ConfigError, match=match):
        load_config(path)


def test_algo_contradicting_the_file_is_an_error():
    from agents.config import default_config_path

    with pytest.raises(ConfigError, match="--algo 'sac'"):
        load_config(default_config_path("ppo"), algo="sac")


def test_missing_file_is_a_config_error(tmp_path):
    with pytest.raises(ConfigError, match="cannot read"):
        load_config(tmp_path / "nope.yaml")


def test_the_aaca_cc_config_names_its_group_and_builds_its_env():
    """``ppo_cc.yaml``: models are grouped as ``ppo_cc``; the env has AACA+CC and the warm-up."""
    import gymnasium as gym

    import ddhls_gym  # noqa: F401
    from agents.config import default_config_path

    config = load_config(default_config_path("ppo").with_name("ppo_cc.yaml"))
    assert config.group == "ppo_cc" and load_config(algo="ppo").group == "ppo"
    env = gym.make(config.env_id, **config.env_kwargs_resolved())
    _, info = env.reset(seed=0)
    assert info["time_s"] == 0.5
    assert env.unwrapped.base.gains.cogging_compensation
