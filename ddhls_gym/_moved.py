"""Module paths of earlier releases, kept importable: each names the module that now holds its code.

``import ddhls_gym.evaluate`` (or ``from ddhls_gym.references import CsvReference``) gives the module at its
new place (``ddhls_gym.studies.evaluate``, ``ddhls_gym.task.references``): the same module object, so
its functions, classes and state are shared. A meta-path finder resolves the old name only when it is
imported, and imports nothing before that.
"""

from __future__ import annotations

import importlib
import importlib.abc
import importlib.util
import sys
from types import ModuleType
from typing import Any

__all__ = ["MOVED", "install"]

#: Earlier dotted module path -> where the module is now.
MOVED: dict[str, str] = {
    "ddhls_gym.references": "ddhls_gym.task.references",
    "ddhls_gym.reference_kernel": "ddhls_gym.task.reference_kernel",
    "ddhls_gym.suites": "ddhls_gym.task.suites",
    "ddhls_gym.metrics": "ddhls_gym.task.metrics",
    "ddhls_gym.observation": "ddhls_gym.task.observation",
    "ddhls_gym.loop_model": "ddhls_gym.task.loop_model",
    "ddhls_gym.controllers": "ddhls_gym.task.controllers",
    "ddhls_gym.envs.residual_env": "ddhls_gym.envs.residual.env",
    "ddhls_gym.envs.residual_base": "ddhls_gym.envs.residual.base",
    "ddhls_gym.envs.residual_harmonic": "ddhls_gym.envs.residual.harmonic",
    "ddhls_gym.envs.residual_bias": "ddhls_gym.envs.residual.bias",
    "ddhls_gym.envs.residual_reward": "ddhls_gym.envs.residual.reward",
    "ddhls_gym.envs.residual_shadow": "ddhls_gym.envs.residual.shadow",
    "ddhls_gym.envs.residual_vector": "ddhls_gym.envs.residual.vector",
    "ddhls_gym.evaluate": "ddhls_gym.studies.evaluate",
    "ddhls_gym.tuning": "ddhls_gym.studies.tuning",
    "ddhls_gym.bench": "ddhls_gym.studies.bench",
    "ddhls_gym.simulate": "ddhls_gym.studies.simulate",
    "ddhls_gym.verify": "ddhls_gym.studies.verify",
    "ddhls_gym.mechanisms": "ddhls_gym.studies.mechanisms",
    "ddhls_gym.regime_map": "ddhls_gym.studies.regime_map",
    "ddhls_gym.acrfim_study": "ddhls_gym.studies.acrfim_study",
    "ddhls_gym.plotting": "ddhls_gym.studies.plotting",
}


class _Alias(importlib.abc.Loader):
    """Loads an earlier module path as the module at its new place."""

    def __init__(self, target: str) -> None:
        self.target = target

    def create_module(self, spec: Any) -> ModuleType:
        module = importlib.import_module(self.target)
        self._own_spec = module.__spec__  # importlib sets the alias's spec on it next; put back in exec_module
        return module

    def exec_module(self, module: ModuleType) -> None:
        """The module is already executed at its new place: only its own spec is put back."""
        module.__spec__ = self._own_spec


class _Finder(importlib.abc.MetaPathFinder):
    """Finds the earlier module paths of :data:`MOVED`."""

    def find_spec(self, fullname: str, path: Any = None, target: Any = None) -> Any:
        new = MOVED.get(fullname)
        if new is None:
            return None
        return importlib.util.spec_from_loader(fullname, _Alias(new))


def install() -> None:
    """Put the finder on ``sys.meta_path`` (once)."""
    if not any(isinstance(f, _Finder) for f in sys.meta_path):
        sys.meta_path.append(_Finder())
