"""Gymnasium environments of ddhls-gym (this subpackage is the only layer that imports gymnasium)."""

from ddhls_gym.envs.ddhls_env import DDHLSEnv

__all__ = ["DDHLSEnv"]
