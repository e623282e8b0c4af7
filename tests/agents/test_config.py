"""Training configs: the shipped YAML files load; malformed ones raise ConfigError naming the key."""

import pytest

from ddhls_gym.agents.config import ALGOS, load_config
from ddhls_gym.errors import ConfigError


@pytest.mark.parametrize("algo", ALGOS)
def test_shipped_configs_load_and_make_the_residual_env(algo):
    import gymnasium as gym

    import ddhls_gym  # noqa: F401

    config = load_config(algo=algo)
    assert config.algo == algo
    env = gym.make(config.env_id, **config.env_kwargs_resolved())
    obs, _ = env.reset(seed=0)
    if algo == "td3":  # a torque residual
        assert obs.shape == (27,) and env.action_space.shape == (2,)
    else:  # the loop-phased harmonic law with the bias speed observed: 27 + 1 + 16 entries, 8 actions
        assert config.env_kwargs["residual_action"] == "harmonic_phased"
        assert obs.shape == (44,) and env.action_space.shape == (8,)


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
    ("algo: [ppo\n", "YAML syntax error at line 2"),
    ("algo: ppo\nhyperparams: {learning_rate: -1}\n", r"hyperparams\.learning_rate = -1: must be a finite number > 0"),
    ("algo: ppo\nhyperparams: {learning_rate: .nan}\n", r"hyperparams\.learning_rate = nan"),
    ("algo: ppo\nhyperparams: {gamma: 1.5}\n", r"hyperparams\.gamma = 1\.5: must be a number in \[0, 1\]"),
    ("algo: ppo\nhyperparams: {learnin_rate: 0.1}\n", r"hyperparams: unknown key.*learnin_rate"),
    ("algo: ppo\nhyperparams: {buffer_size: 100}\n", r"hyperparams: unknown key.*buffer_size"),
    ("algo: ppo\nhyperparams: {clip_range: not-a-number}\n", r"hyperparams\.clip_range = 'not-a-number'"),
    ("algo: ppo\nn_envs: 1\nhyperparams: {n_steps: 1}\n", r"hyperparams\.n_steps = 1: n_steps \* n_envs"),
    ("algo: ppo\nhyperparams: {batch_size: 1}\n", r"hyperparams\.batch_size = 1: must be >= 2"),
    ("algo: sac\nhyperparams: {ent_coef: auto_-1}\n", r"hyperparams\.ent_coef = 'auto_-1'"),
    ("algo: sac\nhyperparams: {tau: 0}\n", r"hyperparams\.tau = 0: must be a number in \(0, 1\]"),
    ("algo: td3\nhyperparams: {policy_delay: 0}\n", r"hyperparams\.policy_delay = 0: must be an integer >= 1"),
    ("algo: td3\npolicy_kwargs: {log_std_init: -1}\n", r"policy_kwargs: unknown key.*log_std_init"),
    ("algo: ppo\npolicy_kwargs: {net_arch: [64, 0]}\n", r"policy_kwargs\.net_arch = \[64, 0\]"),
    ("algo: ppo\npolicy: CnnPolicy\n", "policy = 'CnnPolicy'"),
    ("algo: ppo\nnormalize: {clip_obs: -1}\n", r"normalize\.clip_obs = -1"),
    ("algo: ppo\nenv_kwargs: {episode: 1}\n", r"env_kwargs: unknown argument.*'episode'"),
    ("algo: ppo\nenv_kwargs: {episode_s: -1}\n", r"env_kwargs: episode_s = -1"),
    ("algo: ppo\nrandomize: {bogus: 1}\n", r"randomize: unknown key 'bogus'"),
    ("algo: ppo\nenv_kwargs: {randomize: true}\n", r"env_kwargs\.randomize: set the top-level key randomize"),
    ("- just a list\n", "mapping at the top level"),
])
def test_malformed_config_names_the_problem(tmp_path, text, match):
    path = tmp_path / "bad.yaml"
    path.write_text(text, encoding="utf-8")
    with pytest.raises(ConfigError, match=match):
        load_config(path)


def test_algo_contradicting_the_file_is_an_error():
    from ddhls_gym.agents.config import default_config_path

    with pytest.raises(ConfigError, match="--algo 'sac'"):
        load_config(default_config_path("ppo"), algo="sac")


def test_every_shipped_hyperparameter_is_a_known_key_of_its_algorithm():
    from ddhls_gym.agents.config import HYPERPARAMS, POLICY_KWARGS, default_config_path

    for path in default_config_path("ppo").parent.glob("*.yaml"):
        config = load_config(path)
        assert set(config.hyperparams) <= set(HYPERPARAMS[config.algo]), path
        assert set(config.policy_kwargs) <= set(POLICY_KWARGS[config.algo]), path


def test_known_hyperparameters_are_constructor_arguments_of_the_sb3_classes():
    import inspect

    pytest.importorskip("stable_baselines3")
    from ddhls_gym.agents.algorithms import ALGORITHM_CLASSES
    from ddhls_gym.agents.config import HYPERPARAMS

    for algo, checks in HYPERPARAMS.items():
        assert set(checks) <= set(inspect.signature(ALGORITHM_CLASSES[algo].__init__).parameters), algo


@pytest.mark.parametrize(("timesteps", "seed", "match"), [(-5, 0, "timesteps = -5"), (0, 0, "timesteps = 0"),
                                                          (10, -1, "seed = -1"), (2.5, 0, "timesteps = 2.5")])
def test_train_rejects_bad_arguments_before_any_work(tmp_path, timesteps, seed, match):
    pytest.importorskip("stable_baselines3")
    from ddhls_gym.agents.train import train

    with pytest.raises(ConfigError, match=match):
        train("ppo", timesteps, seed, tmp_path / "out")
    assert not (tmp_path / "out").exists()


def test_set_dotted_into_a_non_mapping_names_the_key():
    from ddhls_gym.agents.config import set_dotted

    with pytest.raises(ConfigError, match=r"hyperparams\.gamma\.x: hyperparams\.gamma = 0\.9 is not a mapping"):
        set_dotted({"hyperparams": {"gamma": 0.9}}, "hyperparams.gamma.x", 1)


def test_missing_file_is_a_config_error(tmp_path):
    with pytest.raises(ConfigError, match="cannot read"):
        load_config(tmp_path / "nope.yaml")


def test_the_aaca_cc_config_names_its_group_and_builds_its_env():
    """``ppo_cc.yaml``: models are grouped as ``ppo_cc``; the env has AACA+CC and the warm-up."""
    import gymnasium as gym

    import ddhls_gym  # noqa: F401
    from ddhls_gym.agents.config import default_config_path

    config = load_config(default_config_path("ppo").with_name("ppo_cc.yaml"))
    assert config.group == "ppo_cc" and load_config(algo="ppo").group == "ppo"
    env = gym.make(config.env_id, **config.env_kwargs_resolved())
    _, info = env.reset(seed=0)
    assert info["time_s"] == 0.5
    assert env.unwrapped.base.gains.cogging_compensation
