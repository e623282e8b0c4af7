"""The environments' keyword arguments: one definition (EnvSettings), documented, validated."""

import dataclasses
import re

import gymnasium as gym
import pytest

import ddhls_gym  # noqa: F401
from ddhls_gym.envs.ddhls_env import DDHLSEnv
from ddhls_gym.envs.settings import EnvSettings, ResidualEnvSettings
from ddhls_gym.errors import ConfigError


def _documented_defaults(doc: str) -> dict[str, str]:
    call = re.search(r'``gym\.make\("ddhls_gym/DDHLS-v2", (.*?)\)``', doc, re.S).group(1)
    return dict(item.strip().split("=", 1) for item in " ".join(call.split()).split(", "))


def test_the_docstring_lists_every_argument_with_its_default():
    documented = _documented_defaults(DDHLSEnv.__doc__)
    fields = {f.name: f.default for f in dataclasses.fields(EnvSettings) if f.name in EnvSettings.argument_names()}
    assert list(documented) == list(fields)
    assert {k: repr(v).replace("'", '"') for k, v in fields.items()} == documented


@pytest.mark.parametrize("env_id", ["ddhls_gym/DDHLS-v2", "ddhls_gym/DDHLSResidual-v2"])
def test_an_unknown_argument_is_a_config_error_naming_it(env_id):
    with pytest.raises(ConfigError, match="'episode_length'"):
        gym.make(env_id, episode_length=1.0)
    with pytest.raises(ConfigError, match="'episode_length'"):
        gym.make_vec(env_id, num_envs=2, vectorization_mode="vector_entry_point", episode_length=1.0)


def test_residual_arguments_extend_the_plain_ones():
    plain = EnvSettings.argument_names()
    residual = ResidualEnvSettings.argument_names()
    assert residual[:len(plain)] == plain
    assert residual[len(plain):] == ["residual_scale", "aaca_params", "aaca_gains", "residual_rate_weight",
                                     "base_warmup_s", "observe_bias_speed", "observe_error_memory", "relative_reward",
                                     "residual_action", "residual_harmonics", "harmonic_gate", "bias_action",
                                     "base_controller"]
    with pytest.raises(ConfigError, match="residual_scale"):
        gym.make("ddhls_gym/DDHLS-v2", residual_scale=0.1)  # not an argument of the plain env
