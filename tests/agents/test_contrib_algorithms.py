"""The sb3-contrib algorithms (TQC, RecurrentPPO, CrossQ, TRPO): shipped configs and their validation, the residual
initialisation, weights-only actors equal to sb3's ``predict`` (an LSTM's state across steps and episode starts,
BatchRenorm's running statistics), and training to a model directory that ``evaluate`` and ``compare`` run, a
recurrent policy with one state per row, reset at every episode start."""

import json
import math

import numpy as np
import pytest
import torch
import yaml

from ddhls_gym.agents.algorithms import ALGORITHM_CLASSES, build_model
from ddhls_gym.agents.config import (
    ALGOS,
    CONTRIB_ALGOS,
    TRAIN_ALGOS,
    config_file_name,
    config_from_mapping,
    default_config_path,
    load_config,
    set_dotted,
)
from ddhls_gym.agents.model_files import export_sb3_model, load_sb3_model
from ddhls_gym.agents.policy import ResidualPolicy
from ddhls_gym.agents.train import _metadata, _save, make_training_env, train
from ddhls_gym.errors import ConfigError
from ddhls_gym.studies.evaluate import run_case

CASES = ["micro-step/20nm", "micro-step/50nm"]
N_OBS, N_ACT = 44, 8  # the loop-phased harmonic law with the bias speed observed


def _tiny(algo, n_envs=1, **edits):
    """The shipped config of ``algo``, small (short episodes, small rollouts and buffers), with dotted ``edits``."""
    data = yaml.safe_load(default_config_path(algo).read_text(encoding="utf-8"))
    data["env_kwargs"]["episode_s"] = 0.2
    data["n_envs"] = n_envs
    data["eval"] = {"freq": 400, "checkpoint_freq": 400}
    hp = data["hyperparams"]
    if algo == "trpo":
        hp.update(n_steps=100, batch_size=100, n_critic_updates=2)
    elif algo == "recurrent-ppo":
        hp.update(n_steps=100, batch_size=100, n_epochs=2)
    else:
        hp.update(learning_starts=100, buffer_size=2000, batch_size=32)
    for key, value in edits.items():
        set_dotted(data, key, value)
    return data


def _nonzero(model):
    """Give the zero-initialised layers torch's default initialisation and BatchRenorm layers running statistics,
    so that the actor's output depends on every part of it (a zero against a zero checks nothing)."""
    torch.manual_seed(1)
    with torch.no_grad():
        for module in model.policy.modules():
            if isinstance(module, torch.nn.Linear) and not module.weight.any():
                module.reset_parameters()
            if type(module).__name__ == "BatchRenorm1d":
                module.ra_mean.normal_(0.0, 0.5)
                module.ra_var.uniform_(0.5, 2.0)
                module.scale.uniform_(0.5, 1.5)
                module.bias.normal_(0.0, 0.3)


def _model_directory(path, algo, seed=0, measured=False, **edits):
    """A model directory as ``train`` writes it, of a non-zero actor and non-trivial observation statistics.

    ``measured``: the statistics of 600 steps of the environment (zero residual), so that the normalised
    observations of an evaluation are of unit scale; else random ones (the observations are then random too).
    """
    config = config_from_mapping(_tiny(algo, **edits))
    env = make_training_env(config, seed)
    model = build_model(config, env, seed)
    _nonzero(model)
    if measured:
        env.reset()
        for _ in range(600):
            env.step(np.zeros((config.n_envs, N_ACT), dtype=np.float32))
    else:
        rng = np.random.default_rng(seed)
        env.obs_rms.mean = rng.normal(size=N_OBS)
        env.obs_rms.var = rng.uniform(0.5, 2.0, size=N_OBS)
    _save(model, env, path, _metadata(config, seed, 0, "test", {}))
    return model, env


def _observations(steps, rows, seed=0):
    return (3.0 * np.random.default_rng(seed).normal(size=(steps, rows, N_OBS))).astype(np.float32)


def _sb3_sequence(model, policy, raw, starts):
    """sb3's deterministic actions on the normalised rows of ``raw`` (steps, rows, obs), its state carried."""
    state, out = None, []
    for t in range(len(raw)):
        action, state = model.predict(policy.normalize(raw[t]), state=state, episode_start=starts[t],
                                      deterministic=True)
        out.append(action)
    return np.array(out)


# --- configurations ----------------------------------------------------------------------------------------------


def test_train_takes_every_algorithm_and_each_has_its_shipped_config():
    import argparse

    from ddhls_gym.cli import training

    assert set(CONTRIB_ALGOS) == {"tqc", "recurrent-ppo", "crossq", "trpo"}
    assert set(ALGORITHM_CLASSES) == set(TRAIN_ALGOS) == {*ALGOS, *CONTRIB_ALGOS}
    assert config_file_name("recurrent-ppo") == "recurrent_ppo.yaml" and config_file_name("tqc") == "tqc.yaml"
    parser = argparse.ArgumentParser()
    training.add_parsers(parser.add_subparsers(dest="command"))
    for algo in TRAIN_ALGOS:
        assert default_config_path(algo).is_file(), algo
        assert parser.parse_args(["train", "--algo", algo, "--timesteps", "1", "--out", "x"]).algo == algo
    with pytest.raises(SystemExit):
        parser.parse_args(["train", "--algo", "recurrent_ppo", "--timesteps", "1", "--out", "x"])
    with pytest.raises(ConfigError, match="algo = 'recurrent_ppo': must be one of"):
        default_config_path("recurrent_ppo")


@pytest.mark.parametrize("algo", CONTRIB_ALGOS)
def test_a_config_round_trips_through_its_mapping(algo):
    """``to_mapping`` (a model's metadata, ``train --n-envs``) validates again: the default group is the algorithm's
    name, hyphen included; another hyphenated name is refused."""
    config = load_config(algo=algo)
    mapping = config.to_mapping()
    assert mapping["name"] == algo and config_from_mapping(mapping).to_mapping() == mapping
    mapping["n_envs"] = 3
    assert config_from_mapping(mapping).n_envs == 3
    with pytest.raises(ConfigError, match=r"name = 'my-run': must be 1-64 ASCII letters"):
        config_from_mapping({**mapping, "name": "my-run"})


@pytest.mark.parametrize("algo", CONTRIB_ALGOS)
def test_shipped_config_validates_and_builds_a_model_whose_untrained_policy_outputs_zero(algo):
    config = load_config(algo=algo)
    assert config.algo == algo and config.env_kwargs["residual_action"] == "harmonic_phased"
    assert config.policy == ("MlpLstmPolicy" if algo == "recurrent-ppo" else "MlpPolicy")
    if algo == "recurrent-ppo":  # a rollout of whole episodes: n_steps a multiple of the episode's steps
        assert config.hyperparams["n_steps"] % round(config.env_kwargs["episode_s"] / 1e-3) == 0
    small = config_from_mapping(_tiny(algo))
    env = make_training_env(small, seed=0)
    model = build_model(small, env, seed=0)
    assert isinstance(model, ALGORITHM_CLASSES[algo])
    obs = np.random.default_rng(0).normal(0, 3, (16, N_OBS)).astype(np.float32)
    actions, _ = model.predict(obs, episode_start=np.ones(16, dtype=bool), deterministic=True)
    assert np.array_equal(actions, np.zeros((16, N_ACT), dtype=np.float32))


@pytest.mark.parametrize("algo", ["tqc", "crossq"])
def test_no_full_scale_random_warmup(algo):
    config = config_from_mapping(_tiny(algo, **{"hyperparams.learning_starts": 10**6}))
    model = build_model(config, make_training_env(config, seed=0), seed=0)
    model.learn(200)
    acts = model.replay_buffer.actions[:model.replay_buffer.pos].reshape(-1, N_ACT)
    # the policy's initial σ = exp(-2); uniform draws would put 30 % of the entries above 0.7
    assert acts.shape[0] >= 150 and np.max(np.abs(acts)) < 0.7
    assert np.std(acts) > 0.01  # but it explores


@pytest.mark.parametrize(("algo", "key", "value", "match"), [
    ("tqc", "hyperparams.top_quantiles_to_drop_per_net", 25,
     r"hyperparams\.top_quantiles_to_drop_per_net = 25: must be less than policy_kwargs\.n_quantiles \(25\)"),
    ("tqc", "policy_kwargs.n_quantiles", 0, r"policy_kwargs\.n_quantiles = 0: must be an integer in \[1, 1000\]"),
    ("tqc", "hyperparams.use_sde", True, r"hyperparams\.use_sde = True: not available for TQC"),
    ("crossq", "hyperparams.tau", 0.005, r"hyperparams: unknown key\(s\) \['tau'\]"),
    ("crossq", "policy_kwargs.batch_norm_momentum", 0, r"policy_kwargs\.batch_norm_momentum = 0: must be a number "
     r"in \(0, 1\]"),
    ("crossq", "policy_kwargs.batch_norm_eps", "1e-3", r"policy_kwargs\.batch_norm_eps = '1e-3'.*YAML reads this"),
    ("crossq", "policy_kwargs.renorm_warmup_steps", -1, r"policy_kwargs\.renorm_warmup_steps = -1"),
    ("crossq", "hyperparams.policy_delay", 0, r"hyperparams\.policy_delay = 0"),
    ("recurrent-ppo", "policy", "MlpPolicy", r"policy = 'MlpPolicy': must be one of \['MlpLstmPolicy'\]"),
    ("recurrent-ppo", "policy_kwargs.lstm_hidden_size", 0, r"policy_kwargs\.lstm_hidden_size = 0"),
    ("recurrent-ppo", "policy_kwargs.n_lstm_layers", 17, r"policy_kwargs\.n_lstm_layers = 17"),
    ("recurrent-ppo", "policy_kwargs.lstm_kwargs", {"bidirectional": True}, r"unknown key\(s\) \['lstm_kwargs'\]"),
    ("recurrent-ppo", "policy_kwargs.shared_lstm", True,
     r"policy_kwargs\.shared_lstm = True: needs policy_kwargs\.enable_critic_lstm = false"),
    ("recurrent-ppo", "hyperparams.rollout_buffer_kwargs", {}, r"unknown key\(s\) \['rollout_buffer_kwargs'\]"),
    ("recurrent-ppo", "hyperparams.batch_size", 1, r"hyperparams\.batch_size = 1: must be >= 2"),
    ("trpo", "hyperparams.target_kl", None, r"hyperparams\.target_kl = None: must be a finite number > 0"),
    ("trpo", "hyperparams.line_search_shrinking_factor", 1.0,
     r"hyperparams\.line_search_shrinking_factor = 1\.0: must be a number in \(0, 1\)"),
    ("trpo", "hyperparams.n_epochs", 10, r"hyperparams: unknown key\(s\) \['n_epochs'\]"),
    ("trpo", "policy_kwargs.squash_output", True, r"policy_kwargs\.squash_output = True: needs hyperparams\.use_sde"),
    ("trpo", "hyperparams.cg_max_steps", 0, r"hyperparams\.cg_max_steps = 0: must be an integer in \[1, 1000\]"),
])
def test_a_bad_key_or_value_of_a_shipped_config_is_a_config_error_naming_it(tmp_path, algo, key, value, match):
    data = yaml.safe_load(default_config_path(algo).read_text(encoding="utf-8"))
    set_dotted(data, key, value)
    path = tmp_path / config_file_name(algo)
    path.write_text(yaml.safe_dump(data), encoding="utf-8")
    with pytest.raises(ConfigError, match=match) as err:
        load_config(path)
    assert str(path) in str(err.value)


@pytest.mark.parametrize(("algo", "edits"), [
    ("tqc", {"policy_kwargs.n_quantiles": 5, "hyperparams.top_quantiles_to_drop_per_net": 4,
             "policy_kwargs.n_critics": 3}),
    ("crossq", {"policy_kwargs.batch_norm": False, "hyperparams.n_steps": 3}),
    ("recurrent-ppo", {"policy_kwargs.shared_lstm": True, "policy_kwargs.enable_critic_lstm": False,
                       "policy_kwargs.n_lstm_layers": 2, "hyperparams.target_kl": 0.05}),
    ("trpo", {"hyperparams.use_sde": True, "policy_kwargs.squash_output": True, "hyperparams.sub_sampling_factor": 2,
              "hyperparams.rollout_buffer_kwargs": {}}),
])
def test_what_the_validation_accepts_sb3_contrib_builds(algo, edits):
    config = config_from_mapping(_tiny(algo, **edits))
    build_model(config, make_training_env(config, seed=0), seed=0)


# --- the weights-only actor equals sb3's predict -----------------------------------------------------------------


@pytest.mark.parametrize(("algo", "edits"), [
    ("tqc", {}),
    ("crossq", {}),
    ("crossq", {"policy_kwargs.batch_norm": False}),
    ("trpo", {}),
    ("trpo", {"hyperparams.use_sde": True, "policy_kwargs.squash_output": True}),
], ids=["tqc", "crossq", "crossq-no-batch-norm", "trpo", "trpo-squashed-gsde"])
def test_a_feed_forward_actor_from_weights_alone_equals_sb3_predict(tmp_path, algo, edits):
    model, _ = _model_directory(tmp_path / "m", algo, **edits)
    policy = ResidualPolicy.load(tmp_path / "m")
    assert not policy.recurrent
    kinds = [k for k, _, _ in policy.layers]
    assert ("batch_renorm" in kinds) == (algo == "crossq" and not edits)
    raw = _observations(20, 4)
    for rows in raw:
        ref, _ = model.predict(policy.normalize(rows), deterministic=True)
        got = policy.act_batch(rows)
        np.testing.assert_allclose(got, ref, rtol=0, atol=1e-6)  # float32 sums in another order than torch's
        assert np.abs(ref).max() > 0.05  # a non-trivial action
        for i in range(len(rows)):  # a batch equals its rows one at a time, bit for bit
            np.testing.assert_array_equal(policy.act(rows[i]), got[i])


def test_crossq_acts_with_the_running_statistics_and_exports_its_eps(tmp_path):
    """BatchRenorm in evaluation mode: the running statistics, never the batch's; ``eps`` is no tensor, so
    ``export_sb3_model`` states it in an ``actor`` block and a non-default one is used."""
    model, env = _model_directory(tmp_path / "m", "crossq", **{"policy_kwargs.batch_norm_eps": 0.05})
    meta = json.loads((tmp_path / "m" / "metadata.json").read_text())
    exported = export_sb3_model(model, tmp_path / "e", {k: meta[k] for k in (
        "env_id", "observation_names", "action_dim", "algo", "env_kwargs")}, env)  # no config: eps from the block
    block = json.loads((exported / "metadata.json").read_text())["actor"]
    assert [e["batch_renorm"]["eps"] for e in block["layers"] if isinstance(e, dict) and "batch_renorm" in e] == [
        0.05] * 3
    raw = _observations(1, 8)[0]
    for directory in (tmp_path / "m", exported):
        policy = ResidualPolicy.load(directory)
        ref, _ = model.predict(policy.normalize(raw), deterministic=True)
        np.testing.assert_allclose(policy.act_batch(raw), ref, rtol=0, atol=1e-6)
    with torch.no_grad():  # batch statistics (training mode) would give other actions
        model.actor.set_training_mode(True)
        mean_train = model.actor(torch.as_tensor(policy.normalize(raw)), deterministic=True).numpy()
        model.actor.set_training_mode(False)
    assert np.abs(mean_train - ref).max() > 1e-3


@pytest.mark.parametrize("edits", [{}, {"policy_kwargs.n_lstm_layers": 2, "policy_kwargs.shared_lstm": True,
                                        "policy_kwargs.enable_critic_lstm": False},
                                   {"policy_kwargs.enable_critic_lstm": False, "policy_kwargs.net_arch": []}],
                         ids=["shipped", "two-layers-shared", "no-critic-lstm-no-hidden"])
def test_a_recurrent_actor_from_weights_alone_equals_sb3_predict_across_steps_and_episode_starts(tmp_path, edits):
    model, _ = _model_directory(tmp_path / "m", "recurrent-ppo", **edits)
    policy = ResidualPolicy.load(tmp_path / "m")
    assert policy.recurrent and policy.state_shape == (edits.get("policy_kwargs.n_lstm_layers", 1), 64)
    steps, rows = 16, 3
    raw = _observations(steps, rows)
    starts = np.zeros((steps, rows), dtype=bool)
    starts[0] = True
    starts[7, 1] = True  # row 1 starts a new episode in the middle
    ref = _sb3_sequence(model, policy, raw, starts)
    state = None
    for t in range(steps):  # sb3-style predict: the state passed in and out, a start zeroing its row
        got, state = policy.predict(raw[t], state=state, episode_start=starts[t])
        np.testing.assert_allclose(got, ref[t], rtol=0, atol=1e-6)
    assert state[0].shape == (policy.state_shape[0], rows, 64)
    # the policy's own state (evaluation): every row starts at reset, then carries on
    at_reset = np.zeros((steps, rows), dtype=bool)
    at_reset[0] = True
    continued = _sb3_sequence(model, policy, raw, at_reset)
    policy.reset(seed=0)
    own = np.array([policy.act_batch(raw[t]) for t in range(steps)])
    np.testing.assert_allclose(own, continued, rtol=0, atol=1e-6)
    assert np.abs(own[7:, 1] - ref[7:, 1]).max() > 1e-3  # the mid-episode start changed row 1's actions
    assert np.abs(own[1:] - own[:1]).max() > 1e-3  # the state matters: the same inputs would act alike
    for i in range(rows):  # a row alone (act, one state) equals its row of the batch, bit for bit
        policy.reset()
        np.testing.assert_array_equal(np.array([policy.act(raw[t, i]) for t in range(steps)]), own[:, i])
    policy.reset()
    own_again = np.array([policy.act_batch(raw[t]) for t in range(steps)])
    np.testing.assert_array_equal(own_again, own)  # reset restarts every row from the zero state


def test_a_recurrent_policy_refuses_a_change_of_rows_without_reset(tmp_path):
    _model_directory(tmp_path / "m", "recurrent-ppo")
    policy = ResidualPolicy.load(tmp_path / "m")
    raw = _observations(1, 3)[0]
    policy.act_batch(raw)
    with pytest.raises(ValueError, match="one state per row: it acts on 3 row"):
        policy.act(raw[0])
    policy.reset()
    assert policy.act(raw[0]).shape == (N_ACT,)


def test_an_lstm_layout_the_loader_does_not_rebuild_is_one_clean_error(tmp_path):
    from ddhls_gym.agents.policy import ModelFileError

    _model_directory(tmp_path / "m", "recurrent-ppo")
    state = torch.load(tmp_path / "m" / "policy.pth", weights_only=True)
    state["lstm_actor.weight_ih_l0_reverse"] = state["lstm_actor.weight_ih_l0"]  # a bidirectional LSTM
    torch.save(state, tmp_path / "m" / "policy.pth")
    with pytest.raises(ModelFileError, match=r"'lstm_actor\.weight_ih_l0_reverse': the rebuilt LSTM supports one "
                                             "direction"):
        ResidualPolicy.load(tmp_path / "m")
    del state["lstm_actor.weight_ih_l0_reverse"], state["lstm_actor.bias_hh_l0"]
    torch.save(state, tmp_path / "m" / "policy.pth")
    with pytest.raises(ModelFileError, match=r"needs tensor lstm_actor\.bias_hh_l0"):
        ResidualPolicy.load(tmp_path / "m")


# --- training, evaluate and compare ------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    """One tiny training per algorithm (400 steps on 2 envs, one validation run): its ``best`` directory."""
    root = tmp_path_factory.mktemp("contrib")
    best = {}
    for algo in CONTRIB_ALGOS:
        out = root / algo
        out.mkdir()
        cfg = out / "tiny.yaml"
        cfg.write_text(yaml.safe_dump(_tiny(algo, n_envs=2)), encoding="utf-8")
        best[algo] = train(algo, 400, 0, out, cfg, progress=False)
    return best


@pytest.mark.parametrize("algo", CONTRIB_ALGOS)
def test_training_writes_a_model_that_loads_acts_as_sb3_and_evaluates(trained, algo):
    from ddhls_gym.studies.evaluate import design_plant, env_id_of, evaluate_cases
    from ddhls_gym.task.controllers import controller_factory

    best = trained[algo]
    assert {"metadata.json", "policy.pth", "normalization.npz", "model.zip"} <= {p.name for p in best.iterdir()}
    meta = json.loads((best / "metadata.json").read_text())
    assert meta["algo"] == algo and meta["name"] == f"{algo}_seed0" and "validation_mean_reward" in meta
    policy = ResidualPolicy.load(best)
    assert policy.recurrent == (algo == "recurrent-ppo")
    sb3 = load_sb3_model(best, trust_pickled_code=True)  # trained here: trusted, to build the reference
    raw = _observations(6, 2, seed=1)
    starts = np.zeros((6, 2), dtype=bool)
    starts[0] = True
    ref = _sb3_sequence(sb3, policy, raw, starts)
    policy.reset()
    np.testing.assert_allclose([policy.act_batch(r) for r in raw], ref, rtol=0, atol=1e-6)
    # what `ddhls-gym evaluate --controller residual --model DIR` runs
    make = controller_factory("residual", design_plant(None, 2), model=best, env_id=env_id_of(2, residual=True))
    runs = evaluate_cases(make, CASES[:1], [0], version=2)
    assert runs[0].metrics["steps"] == 3000 and math.isfinite(runs[0].metrics["rms_error_nm"])
    assert runs[0].metrics == run_case(ResidualPolicy.load(best), case=CASES[0], seed=0).metrics


@pytest.fixture(scope="module")
def recurrent_model(tmp_path_factory):
    """A RecurrentPPO model directory whose LSTM visibly shapes the actions (a non-zero actor)."""
    path = tmp_path_factory.mktemp("rppo") / "recurrent-ppo_seed0"
    # without the noise gate the harmonic amplitudes move in the 600 measured steps, so that every normalised
    # observation is of unit scale (a gated law's amplitudes would stay 0 there, and saturate the LSTM later)
    _model_directory(path, "recurrent-ppo", measured=True, **{"env_kwargs.harmonic_gate": False})
    return path


class _Recorded:
    """A policy that records its actions, and whose ``reset`` does nothing unless ``resets``."""

    def __init__(self, policy, resets):
        self.policy, self.resets, self.actions = policy, resets, []
        self.env_id, self.env_kwargs = policy.env_id, policy.env_kwargs

    def reset(self, seed=None):
        if self.resets:
            self.policy.reset(seed)

    def act(self, observation):
        self.actions.append(self.policy.act(observation))
        return self.actions[-1]


def test_a_recurrent_model_in_compare_carries_one_state_per_row_reset_at_every_episode(recurrent_model, trained):
    from ddhls_gym.agents.compare import evaluate_batched, evaluate_controller

    for path in (str(recurrent_model), str(trained["recurrent-ppo"])):
        # compare's batched job: the same model twice, two cases, two seeds: 4 rows of one policy per seed
        batched = evaluate_batched([("residual", path), ("residual", path)], CASES, [0, 1])
        assert batched[0] == batched[1]
        # compare's single job (evaluate_cases: one episode after another, the policy reset at each)
        single = evaluate_controller("residual", path, CASES, [0, 1])["records"]
        key = [(r["case"], r["seed"]) for r in batched[0]]
        assert sorted(key) == sorted((r["case"], r["seed"]) for r in single)
        assert sorted(batched[0], key=lambda r: (r["case"], r["seed"])) == sorted(
            single, key=lambda r: (r["case"], r["seed"]))
    # the same case twice: the same actions from the first step on, so the same metrics; without the reset the
    # second episode would start from the first one's last state
    policy = ResidualPolicy.load(recurrent_model)
    for resets in (True, False):
        recorded = _Recorded(policy, resets)
        first = run_case(recorded, case=CASES[0], seed=0)
        second = run_case(recorded, case=CASES[0], seed=0)
        n = len(recorded.actions) // 2
        assert n == 3000
        if resets:
            np.testing.assert_array_equal(recorded.actions[n:], recorded.actions[:n])
            assert second.metrics == first.metrics
        else:
            assert np.abs(recorded.actions[n] - recorded.actions[0]).max() > 1e-3


def test_an_explicit_actor_block_names_a_recurrent_network_of_any_naming(tmp_path):
    """A trainer with its own tensor names states the LSTM's prefix and the layers after it."""
    import shutil

    _model_directory(tmp_path / "m", "recurrent-ppo")
    shutil.copytree(tmp_path / "m", tmp_path / "r")
    state = torch.load(tmp_path / "m" / "policy.pth", weights_only=True)
    renamed = {k.replace("lstm_actor.", "memory."): v for k, v in state.items() if k.startswith("lstm_actor.")}
    renamed.update({"h.w": state["mlp_extractor.policy_net.0.weight"], "h.b": state["mlp_extractor.policy_net.0.bias"],
                    "out.w": state["action_net.weight"], "out.b": state["action_net.bias"]})
    torch.save(renamed, tmp_path / "r" / "policy.pth")
    meta = json.loads((tmp_path / "r" / "metadata.json").read_text())
    meta.update(algo="my-recurrent-trainer", actor={
        "lstm": "memory", "squash_output": False,
        "layers": [{"linear": {"weight": "h.w", "bias": "h.b"}}, "tanh",
                   {"linear": {"weight": "out.w", "bias": "out.b"}}]})
    (tmp_path / "r" / "metadata.json").write_text(json.dumps(meta))
    a, b = ResidualPolicy.load(tmp_path / "m"), ResidualPolicy.load(tmp_path / "r")
    raw = _observations(5, 2)
    np.testing.assert_array_equal([b.act_batch(r) for r in raw], [a.act_batch(r) for r in raw])


def test_without_sb3_contrib_only_its_algorithms_are_refused_and_their_models_still_evaluate(recurrent_model):
    """sb3-contrib is needed to train its algorithms (a ConfigError saying so), not to load their models."""
    import subprocess
    import sys
    import textwrap

    code = textwrap.dedent(f"""
        import sys
        sys.modules["sb3_contrib"] = None  # import sb3_contrib raises ImportError
        from ddhls_gym.agents.algorithms import ALGORITHM_CLASSES, algorithm_class
        from ddhls_gym.agents.policy import ResidualPolicy
        from ddhls_gym.errors import ConfigError
        assert sorted(ALGORITHM_CLASSES) == ["ppo", "sac", "td3"], ALGORITHM_CLASSES
        try:
            algorithm_class("tqc")
        except ConfigError as exc:
            assert "needs sb3-contrib" in str(exc), exc
        else:
            raise AssertionError("no ConfigError")
        policy = ResidualPolicy.load({str(recurrent_model)!r})
        policy.act_batch([[0.0] * 44] * 2)
        assert policy.recurrent and "sb3_contrib" not in {{m for m in sys.modules if sys.modules[m] is not None}}
        print("ok")
    """)
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0 and done.stdout.strip() == "ok", done.stderr[-2000:]
