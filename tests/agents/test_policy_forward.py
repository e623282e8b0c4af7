"""ResidualPolicy.act's compiled forward pass, rebuilt from weights and metadata, equals sb3's torch policy."""

import numpy as np
import pytest
import torch

from ddhls_gym.agents.compare import pretrained_models
from ddhls_gym.agents.model_files import load_sb3_model
from ddhls_gym.agents.policy import ResidualPolicy, model_env_version
from ddhls_gym.studies.evaluate import env_id_of


@pytest.mark.parametrize("path", pretrained_models()[::3], ids=lambda p: p.name)
def test_numpy_forward_equals_the_torch_policy(path):
    policy = ResidualPolicy.load(path, env_id=env_id_of(model_env_version(path), residual=True))
    sb3 = load_sb3_model(path, trust_pickled_code=True)  # the shipped archive, trusted here to build the reference
    rng = np.random.default_rng(0)
    for _ in range(100):
        obs = (3.0 * rng.normal(size=policy.mean.shape)).astype(np.float32)
        with torch.no_grad():
            ref = sb3.policy._predict(torch.as_tensor(policy.normalize(obs)[None]), deterministic=True)
        ref = np.clip(ref.numpy()[0], -1.0, 1.0)
        # float32 sums in another order than torch's and another tanh: measured at most 2.6e-7 (PPO) and 2.3e-6
        # (SAC, whose output is squashed by one more tanh) on the shipped models
        np.testing.assert_allclose(policy.act(obs), ref, rtol=0, atol=5e-6)
        np.testing.assert_array_equal(policy.act(obs), policy.act(obs))  # deterministic
        np.testing.assert_array_equal(policy.predict(obs)[0], policy.act(obs))


@pytest.mark.parametrize("algo", ["ppo", "trpo"])
def test_a_squashed_gsde_actor_is_rebuilt_with_its_tanh(algo, tmp_path):
    """``squash_output`` (with gSDE): sb3's deterministic action is tanh of the mean, unscaled to the bounds."""
    import yaml

    from ddhls_gym.agents.algorithms import build_model
    from ddhls_gym.agents.config import config_from_mapping, default_config_path
    from ddhls_gym.agents.train import _metadata, _save, make_training_env

    data = yaml.safe_load(default_config_path(algo).read_text(encoding="utf-8"))
    data.update(n_envs=1)
    data["hyperparams"].update(n_steps=64, batch_size=64, use_sde=True)
    data["policy_kwargs"]["squash_output"] = True
    config = config_from_mapping(data)
    env = make_training_env(config, 0)
    model = build_model(config, env, 0)
    torch.manual_seed(0)
    model.policy.action_net.reset_parameters()  # a non-zero mean, some entries far enough out that tanh and
    with torch.no_grad():                        # clipping differ
        model.policy.action_net.bias.uniform_(-3.0, 3.0)
    _save(model, env, tmp_path / "m", _metadata(config, 0, 0, "test", {}))
    policy = ResidualPolicy.load(tmp_path / "m")
    obs = (3.0 * np.random.default_rng(0).normal(size=(64, policy.mean.size))).astype(np.float32)
    ref, _ = model.predict(policy.normalize(obs), deterministic=True)
    assert 0.1 < np.mean(np.abs(ref) > 0.9) < 0.9  # saturated and unsaturated entries
    np.testing.assert_allclose(policy.act_batch(obs), ref, rtol=0, atol=1e-6)
