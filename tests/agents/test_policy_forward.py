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
