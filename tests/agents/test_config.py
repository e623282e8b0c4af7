"""Training configs: the shipped YAML files load; malformed ones raise ConfigError naming the key."""

import contextlib
import os
import pathlib

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from ddhls_gym.agents.config import TRAIN_ALGOS, load_config
from ddhls_gym.errors import ConfigError


@pytest.mark.parametrize("algo", TRAIN_ALGOS)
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
    ("algo: ppo\nhyperparams: {learning_rate: -1}\n", r"hyperparams\.learning_rate = -1: must be a number in \(0, 1\]"),
    ("algo: ppo\nhyperparams: {learning_rate: .nan}\n", r"hyperparams\.learning_rate = nan"),
    ("algo: ppo\nhyperparams: {gamma: 1.5}\n", r"hyperparams\.gamma = 1\.5: must be a number in \[0, 1\]"),
    ("algo: ppo\nhyperparams: {learnin_rate: 0.1}\n", r"hyperparams: unknown key.*learnin_rate"),
    ("algo: ppo\nhyperparams: {buffer_size: 100}\n", r"hyperparams: unknown key.*buffer_size"),
    ("algo: ppo\nhyperparams: {clip_range: not-a-number}\n", r"hyperparams\.clip_range = 'not-a-number'"),
    ("algo: ppo\nn_envs: 1\nhyperparams: {n_steps: 1}\n", r"hyperparams\.n_steps = 1: n_steps \* n_envs"),
    ("algo: ppo\nhyperparams: {batch_size: 1}\n", r"hyperparams\.batch_size = 1: must be >= 2"),
    ("algo: sac\nhyperparams: {ent_coef: auto_-1}\n", r"hyperparams\.ent_coef = 'auto_-1'"),
    ("algo: sac\nhyperparams: {tau: 0}\n", r"hyperparams\.tau = 0: must be a number in \(0, 1\]"),
    ("algo: td3\nhyperparams: {policy_delay: 0}\n", r"hyperparams\.policy_delay = 0: must be an integer in \[1, "),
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


# --- every bad input is one typed error naming the key -------------------------------------------------------

HUGE = "9" * 400


@pytest.mark.parametrize(("text", "match"), [
    ("algo: ppo\npolicy_kwargs: {optimizer_kwargs: {bogus: 1}}\n",
     r"policy_kwargs\.optimizer_kwargs \(keywords of torch\.optim\.Adam\): unknown key\(s\) \['bogus'\]"),
    ("algo: ppo\npolicy_kwargs: {optimizer_kwargs: {lr: 0.1}}\n", r"optimizer_kwargs\.lr = 0\.1: set hyperparams"),
    ("algo: ppo\npolicy_kwargs: {optimizer_kwargs: {eps: -1.0}}\n", r"optimizer_kwargs\.eps = -1\.0: must be"),
    ("algo: ppo\npolicy_kwargs: {optimizer_kwargs: {betas: [0.9, 1.5]}}\n",
     r"optimizer_kwargs\.betas = \[0\.9, 1\.5\]"),
    ("algo: ppo\npolicy_kwargs: {optimizer_kwargs: {fused: true, foreach: true}}\n", "torch.optim.Adam rejects it"),
    ("algo: ppo\nhyperparams: {rollout_buffer_kwargs: {bogus: 1}}\n",
     r"hyperparams\.rollout_buffer_kwargs = \{'bogus': 1\}: RolloutBuffer takes no keywords"),
    ("algo: sac\nhyperparams: {replay_buffer_kwargs: {bogus: 1}}\n",
     r"hyperparams\.replay_buffer_kwargs \(keywords of sb3's ReplayBuffer.*unknown key\(s\) \['bogus'\]"),
    ("algo: sac\nhyperparams: {replay_buffer_kwargs: {handle_timeout_termination: 1}}\n",
     r"replay_buffer_kwargs\.handle_timeout_termination = 1: must be true or false"),
    ("algo: sac\nhyperparams: {optimize_memory_usage: true}\n", "handle_timeout_termination = false"),
    (f"algo: ppo\nhyperparams: {{learning_rate: {HUGE}}}\n",
     r"hyperparams\.learning_rate = <an integer of about 400 digits>: out of range.*\[-2\*\*63, 2\*\*63 - 1\]"),
    (f"algo: ppo\nhyperparams: {{n_steps: {HUGE}}}\n", r"hyperparams\.n_steps = <an integer of about 400 digits>"),
    (f"algo: ppo\nn_envs: {HUGE}\n", r"n_envs = <an integer of about 400 digits>"),
    ("algo: ppo\nhyperparams: {n_steps: " + "9" * 5000 + "}\n", r"a number out of range.*\[-2\*\*63"),
    ("algo: ppo\nhyperparams: {n_steps: 9223372036854775807}\n", r"hyperparams\.n_steps = 9223372036854775807: "
                                                                 r"must be an integer in \[1, 1000000\]"),
    ("algo: ppo\nn_envs: 8\nhyperparams: {n_steps: 200000}\n", r"n_steps \* n_envs must be in \[2, 1000000\]"),
    ("algo: ppo\nhyperparams: {learning_rate: 1.0e+400}\n", r"hyperparams\.learning_rate = inf"),
    ("algo: ppo\nhyperparams: {learning_rate: -.inf}\n", r"hyperparams\.learning_rate = -inf"),
    ("algo: ppo\nhyperparams: {learning_rate: 0}\n", r"learning_rate = 0: must be a number in \(0, 1\]"),
    ("algo: ppo\nhyperparams: {learning_rate: 3e-4}\n", r"learning_rate = '3e-4'.*YAML reads this as text"),
    ("algo: ppo\nhyperparams: {learning_rate: true}\n", r"learning_rate = True: must be a number"),
    ("algo: ppo\nhyperparams: {n_epochs: 2.5}\n", r"n_epochs = 2\.5: must be an integer"),
    ("algo: ppo\nhyperparams: {gamma: [0.9]}\n", r"gamma = \[0\.9\]: must be a number in \[0, 1\]"),
    ("algo: ppo\nhyperparams: 5\n", r"hyperparams = 5: expected a mapping, got an integer"),
    ("algo: ppo\nn_envs: 0\n", r"n_envs = 0: must be an integer in \[1, 4096\]"),
    ("algo: ppo\nn_envs: true\n", r"n_envs = True"),
    ("algo: ppo\nn_envs: '8'\n", r"n_envs = '8'"),
    ("algo: ppo\naction_noise_std: .nan\n", r"action_noise_std = nan"),
    ("algo: ppo\neval: {freq: 1.0e+10}\n", r"eval\.freq = 10000000000\.0"),
    ("algo: ppo\nbogus: 1\n", r"unknown key\(s\) \['bogus'\]"),
    ("algo: PPO\n", "algo = 'PPO': must be one of"),
    ("algo: [ppo]\n", r"algo = \['ppo'\]"),
    ("", "empty; expected a mapping"),
    ("# only a comment\n", "empty; expected a mapping"),
    ("algo: !!python/object/apply:os.system ['true']\n", "unsupported YAML tag at line 1.*python/object/apply"),
    ("!!python/object:pathlib.Path {}\n", "unsupported YAML tag"),
    ("algo: ppo\nname: !!binary aGk=\n", r"name = b'hi': a bytes is not a configuration value"),
    ("algo: ppo\nname: 2020-01-01\n", r"name = datetime\.date\(2020, 1, 1\): a date is not"),
    ("algo: ppo\nenv_kwargs: !!set {a, b}\n", r"env_kwargs = .*: a set is not a configuration value"),
    ("algo: ppo\nhyperparams: {1: 2}\n", r"hyperparams: key 1 is an integer; keys must be text"),
    ("algo: ppo\nenv_kwargs: &a {x: *a}\n", r"env_kwargs\.x: refers to itself"),
    ("a: &a [1, 1, 1, 1, 1, 1, 1, 1, 1, 1]\nb: &b [*a, *a, *a, *a, *a, *a, *a, *a, *a, *a]\n"
     "c: &c [*b, *b, *b, *b, *b, *b, *b, *b, *b, *b]\nd: &d [*c, *c, *c, *c, *c, *c, *c, *c, *c, *c]\n"
     "e: &e [*d, *d, *d, *d, *d, *d, *d, *d, *d, *d]\nf: [*e, *e, *e, *e, *e, *e, *e, *e, *e, *e]\n",
     "more than 200000 values"),
    ("a: " + "[" * 100 + "]" * 100 + "\n", "nested more than 64 levels deep"),
    ("a: " + "[" * 5000 + "]" * 5000 + "\n", "nested too deeply"),
    ("algo: ppo\nname: ../../evil\n", r"name = '\.\./\.\./evil': must be 1-64 ASCII letters"),
    ("algo: ppo\nname: ppö\n", r"name = 'ppö'"),
    ("algo: ppo\npolicy_kwargs: {use_sde: true}\n", r"policy_kwargs\.use_sde = True: set hyperparams\.use_sde"),
    ("algo: ppo\npolicy_kwargs: {squash_output: true}\n", r"squash_output = True: needs hyperparams\.use_sde"),
    ("algo: sac\nhyperparams: {use_sde: true}\n", r"hyperparams\.use_sde = True: not available for SAC"),
    ("algo: ppo\npolicy_kwargs: {net_arch: {pi: [8], qf: [8]}}\n", r"mapping of pi/vf"),
    ("algo: sac\npolicy_kwargs: {net_arch: {pi: [8]}}\n", r"mapping of exactly pi/qf"),
    ("algo: ppo\npolicy_kwargs: {net_arch: [100000]}\n", r"net_arch = \[100000\].*widths in \[1, 4096\]"),
    ("algo: ppo\npolicy_kwargs: {log_std_init: 1.0e+300}\n", r"log_std_init = 1e\+300: must be a number in \[-20, 2\]"),
    ("algo: td3\nn_envs: 4\nhyperparams: {train_freq: [1, episode]}\n",
     r"train_freq = \[1, 'episode'\]: episodic .* n_envs = 1"),
    ("algo: td3\nhyperparams: {train_freq: [0, step]}\n", r"hyperparams\.train_freq = \[0, 'step'\]"),
    ("algo: sac\nhyperparams: {buffer_size: 1000000000}\n", r"buffer_size = 1000000000: must be an integer in"),
])
def test_every_bad_value_is_one_config_error_naming_the_key(tmp_path, text, match):
    path = tmp_path / "bad.yaml"
    path.write_text(text, encoding="utf-8")
    with pytest.raises(ConfigError, match=match) as info:
        load_config(path)
    assert "\n" not in str(info.value) and len(str(info.value)) < 1000


def test_a_file_that_is_not_utf8_a_directory_or_missing_is_a_config_error(tmp_path):
    (tmp_path / "latin1.yaml").write_bytes("algo: ppo\nname: caf\xe9\n".encode("latin-1"))
    with pytest.raises(ConfigError, match=r"latin1\.yaml: cannot read \(not UTF-8 text"):
        load_config(tmp_path / "latin1.yaml")
    (tmp_path / "binary.yaml").write_bytes(b"\x80\x04\x95\x00\xff\xfe")
    with pytest.raises(ConfigError, match=r"binary\.yaml: cannot read \(not UTF-8"):
        load_config(tmp_path / "binary.yaml")
    with pytest.raises(ConfigError, match=r"cannot read \(Is a directory\)"):
        load_config(tmp_path)
    os.mkfifo(tmp_path / "fifo.yaml")  # reading it would block
    with pytest.raises(ConfigError, match=r"fifo\.yaml: cannot read \(not a regular file\)"):
        load_config(tmp_path / "fifo.yaml")
    (tmp_path / "huge.yaml").write_text("algo: ppo\n" + "#" * (17 << 20) + "\n", encoding="utf-8")
    with pytest.raises(ConfigError, match=r"huge\.yaml: larger than 16 MiB"):
        load_config(tmp_path / "huge.yaml")


def test_a_python_tag_is_never_constructed(tmp_path):
    marker = tmp_path / "ran"
    path = tmp_path / "evil.yaml"
    path.write_text(f"algo: !!python/object/apply:pathlib.Path.touch [!!python/object/apply:pathlib.Path "
                    f"['{marker}']]\n", encoding="utf-8")
    with pytest.raises(ConfigError, match="unsupported YAML tag"):
        load_config(path)
    assert not marker.exists()


def test_every_yaml_reader_of_the_agents_is_safe_load():
    """No ``yaml.load``/``unsafe_load``/``full_load`` and no non-safe loader anywhere in ``agents/``."""
    import re

    root = pathlib.Path(__file__).resolve().parents[2] / "agents"
    for path in root.rglob("*.py"):
        text = path.read_text(encoding="utf-8")
        assert not re.search(r"yaml\.(load|unsafe_load|full_load|load_all)\(|yaml\.(Unsafe|Full)?Loader\b", text), path


def test_a_pair_train_freq_becomes_the_tuple_sb3_takes():
    from ddhls_gym.agents.config import config_from_mapping

    data = _shipped("td3")
    data["n_envs"] = 1
    data["hyperparams"]["train_freq"] = [2, "episode"]
    assert config_from_mapping(data).hyperparams["train_freq"] == (2, "episode")


def _shipped(algo):
    import yaml

    from ddhls_gym.agents.config import default_config_path

    return yaml.safe_load(default_config_path(algo).read_text(encoding="utf-8"))


@pytest.mark.parametrize(("algo", "edits"), [
    ("ppo", {"policy_kwargs.optimizer_kwargs": {"betas": [0.8, 0.99], "eps": 1e-6, "weight_decay": 1e-4,
                                                "amsgrad": True, "foreach": None},
             "hyperparams.use_sde": True, "policy_kwargs.squash_output": True, "hyperparams.rollout_buffer_kwargs": {},
             "policy_kwargs.net_arch": {"pi": [16]}}),
    ("sac", {"hyperparams.optimize_memory_usage": True,
             "hyperparams.replay_buffer_kwargs": {"handle_timeout_termination": False},
             "policy_kwargs.net_arch": {"pi": [16], "qf": [8, 8]}, "hyperparams.ent_coef": "auto_0.5"}),
    ("td3", {"hyperparams.train_freq": [2, "episode"], "policy_kwargs.optimizer_kwargs": {"maximize": False}}),
])
def test_what_the_validation_accepts_sb3_builds(algo, edits):
    """The edge of the accepted values: sb3 builds each model (no TypeError/ValueError at model build)."""
    pytest.importorskip("stable_baselines3")
    from ddhls_gym.agents.algorithms import build_model
    from ddhls_gym.agents.config import config_from_mapping, set_dotted
    from ddhls_gym.agents.train import make_training_env

    data = _shipped(algo)
    data["n_envs"] = 1
    data["env_kwargs"]["episode_s"] = 0.2
    data["hyperparams"].update({"n_steps": 64, "batch_size": 64} if algo == "ppo" else {"buffer_size": 1000})
    for key, value in edits.items():
        set_dotted(data, key, value)
    config = config_from_mapping(data)
    build_model(config, make_training_env(config, seed=0), seed=0)


# --- property tests: any value of any key is accepted or a DDHLSError ---------------------------------------

_SCALARS = st.one_of(
    st.integers(min_value=-(10**420), max_value=10**420),
    st.sampled_from([0, 1, -1, 2, 2**31, 2**63, -(2**63) - 1, 10**400, 5e-324, 1e-300, 1e300, -0.0, 0.5, 0.99]),
    st.floats(allow_nan=True, allow_infinity=True),
    st.booleans(), st.none(),
    st.text(max_size=12),
    st.sampled_from(["3e-4", "auto", "auto_0.1", "auto_-1", "auto_nan", "step", "episode", "tanh", "nan", "../x"]),
    st.integers(min_value=-3, max_value=5000), st.floats(min_value=-1.0, max_value=2.0),  # near the valid ranges
)
_VALUES = st.one_of(_SCALARS, st.recursive(
    _SCALARS,
    lambda inner: st.one_of(st.lists(inner, max_size=4),
                            st.dictionaries(st.sampled_from(["pi", "vf", "qf", "bogus", "eps", "betas", "fused",
                                                             "handle_timeout_termination", "amsgrad"]), inner,
                                            max_size=3)),
    max_leaves=8))
#: YAML text of values the Python strategies cannot make: tags, aliases, numbers YAML reads oddly.
_RAW_YAML = st.sampled_from([
    "1e400", "1.0e+400", ".nan", "-.inf", "0x1F", "0o17", "1_000", "~", "'3'", "9" * 400, "-" + "9" * 400,
    "2020-01-01", "!!binary aGk=", "!!set {a, b}", "!!python/object:os.system {}", "!!python/name:os.system",
    "!!float 1", "!!int '7'", "!!str 5", "[1, [2, [3]]]", "{pi: [64], qf: [64]}", "[64, 64]", "[1, step]",
    "[4, episode]", "{}", "[]", "''", "yes", "off", "1:30", "&x [*x]", "{betas: [0.9, 0.999], eps: 1.0e-8}",
])


def _sections(algo):
    from ddhls_gym.agents.config import HYPERPARAMS, POLICY_KWARGS

    keys = ([f"hyperparams.{k}" for k in HYPERPARAMS[algo]] + [f"policy_kwargs.{k}" for k in POLICY_KWARGS[algo]]
            + ["normalize.clip_obs", "normalize.norm_obs", "eval.freq", "eval.checkpoint_freq", "n_envs",
               "action_noise_std", "name", "algo", "randomize", "env_kwargs", "hyperparams", "policy_kwargs",
               "policy_kwargs.optimizer_kwargs.eps", "policy_kwargs.optimizer_kwargs.betas",
               "hyperparams.bogus", "env_kwargs.episode_s", "env_kwargs.residual_scale"])
    if algo in ("ppo", "trpo"):
        keys.append("hyperparams.rollout_buffer_kwargs.bogus")
    elif algo != "recurrent-ppo":  # RecurrentPPO takes no buffer keywords
        keys.append("hyperparams.replay_buffer_kwargs.handle_timeout_termination")
    return keys


def _outcome(load):
    """Run ``load``; success or a DDHLSError with a one-line message, nothing else."""
    from ddhls_gym.errors import DDHLSError

    try:
        load()
    except DDHLSError as exc:
        assert "\n" not in str(exc) and len(str(exc)) < 2000
        return
    except Exception as exc:  # pragma: no cover - the property fails with what escaped
        raise AssertionError(f"{type(exc).__name__} escaped: {exc!r}"[:500]) from exc


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(data=st.data())
def test_any_value_of_any_key_is_accepted_or_a_ddhls_error(data):
    from ddhls_gym.agents.config import config_from_mapping, set_dotted

    algo = data.draw(st.sampled_from(TRAIN_ALGOS))
    config = _shipped(algo)
    for _ in range(data.draw(st.integers(1, 3))):
        key = data.draw(st.sampled_from(_sections(algo)))
        value = data.draw(_VALUES)
        with contextlib.suppress(ConfigError):  # a level on the way is not a mapping
            set_dotted(config, key, value)
    _outcome(lambda: config_from_mapping(config))


@pytest.fixture(scope="module")
def yaml_dir(tmp_path_factory):
    return tmp_path_factory.mktemp("yaml")


@settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(data=st.data())
def test_any_yaml_text_of_any_key_loads_or_is_a_ddhls_error(yaml_dir, data):
    import yaml

    algo = data.draw(st.sampled_from(TRAIN_ALGOS))
    key = data.draw(st.sampled_from(_sections(algo)))
    raw = data.draw(st.one_of(_RAW_YAML, _VALUES.map(lambda v: yaml.safe_dump(v, default_flow_style=True).strip()
                                                              .removesuffix("...").strip())))
    *parents, last = key.split(".")
    text = yaml.safe_dump(_shipped(algo), sort_keys=False)
    snippet = "".join(f"{'  ' * i}{p}:\n" for i, p in enumerate(parents)) + f"{'  ' * len(parents)}{last}: {raw}\n"
    path = yaml_dir / "c.yaml"
    path.write_text(text + "\n" + snippet, encoding="utf-8")  # a repeated key: YAML keeps the last one
    _outcome(lambda: load_config(path))


def test_every_track_config_is_of_its_track_and_builds_its_env():
    import gymnasium as gym

    import ddhls_gym  # noqa: F401
    from ddhls_gym.agents.config import check_track, track_config_path
    from ddhls_gym.task.tracks import TRACKS

    root = pathlib.Path(__file__).resolve().parents[2] / "agents" / "configs" / "tracks"
    files = sorted(root.glob("*/*.yaml"))
    assert files
    for path in files:
        track, config = path.parent.name, load_config(path)
        assert track in TRACKS
        assert track_config_path(track, config.algo) == path.resolve()
        check_track(config, track, str(path))
        env = gym.make(config.env_id, **config.env_kwargs_resolved())
        obs, _ = env.reset(seed=0)
        assert env.observation_space.contains(obs)


def test_a_config_of_another_track_or_no_shipped_config_is_refused_naming_them():
    from ddhls_gym.agents.config import check_track, track_config_path

    with pytest.raises(ConfigError, match=r"not of track on-strongest.*'aaca-cc-afc-ef'"):
        check_track(load_config(algo="ppo"), "on-strongest", "ppo.yaml")  # a v2 residual on AACA
    with pytest.raises(ConfigError, match=r"--track on-strongest: no shipped config of trpo .*give --config"):
        track_config_path("on-strongest", "trpo")
    with pytest.raises(ConfigError, match=r"track = 'elsewhere'"):
        track_config_path("elsewhere", "ppo")
