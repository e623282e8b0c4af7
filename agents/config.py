"""Training configuration files (rl-zoo3-style YAML, one per algorithm) and their validation."""

from __future__ import annotations

import copy
from collections.abc import Mapping
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

from ddhls_gym.errors import ConfigError

__all__ = ["ALGOS", "TrainConfig", "default_config_path", "load_config", "read_yaml", "set_dotted"]

ALGOS = ("ppo", "sac", "td3")

_KEYS = {"algo", "name", "env_id", "env_kwargs", "randomize", "n_envs", "normalize", "policy", "policy_kwargs",
         "hyperparams", "eval", "action_noise_std"}
_NORMALIZE_KEYS = {"norm_obs", "norm_reward", "clip_obs", "clip_reward"}
_EVAL_KEYS = {"freq", "checkpoint_freq"}
_ACTIVATIONS = ("tanh", "relu", "elu")


@dataclass(frozen=True)
class TrainConfig:
    """A validated training configuration (see ``agents/configs/*.yaml``)."""

    algo: str
    name: str = ""  # the model group: models are named ``<name>_seed<k>`` (default: the algorithm)
    env_id: str = "ddhls_gym/DDHLSResidual-v1"
    env_kwargs: dict[str, Any] = field(default_factory=dict)
    randomize: Any = "default"
    n_envs: int = 1
    normalize: dict[str, Any] = field(default_factory=lambda: {"norm_obs": True, "norm_reward": True})
    policy: str = "MlpPolicy"
    policy_kwargs: dict[str, Any] = field(default_factory=dict)
    hyperparams: dict[str, Any] = field(default_factory=dict)
    eval: dict[str, Any] = field(default_factory=dict)
    action_noise_std: float = 0.1

    @property
    def group(self) -> str:
        """The model group (``name``, or the algorithm when unnamed)."""
        return self.name or self.algo

    def env_kwargs_resolved(self) -> dict[str, Any]:
        """The env's keyword arguments with the randomisation spec resolved."""
        kwargs = copy.deepcopy(self.env_kwargs)
        kwargs["randomize"] = True if self.randomize == "default" else copy.deepcopy(self.randomize)
        return kwargs

    def to_mapping(self) -> dict[str, Any]:
        """Plain data (stored in a model's metadata)."""
        return {"algo": self.algo, "name": self.group, "env_id": self.env_id,
                "env_kwargs": copy.deepcopy(self.env_kwargs),
                "randomize": copy.deepcopy(self.randomize), "n_envs": self.n_envs,
                "normalize": dict(self.normalize), "policy": self.policy,
                "policy_kwargs": copy.deepcopy(self.policy_kwargs), "hyperparams": dict(self.hyperparams),
                "eval": dict(self.eval), "action_noise_std": self.action_noise_std}


def default_config_path(algo: str) -> Path:
    """The shipped configuration of ``algo``."""
    if algo not in ALGOS:
        raise ConfigError(f"algo = {algo!r}: must be one of {list(ALGOS)}")
    return Path(str(resources.files("agents") / "configs" / f"{algo}.yaml"))


def _check_keys(where: str, data: Mapping[str, Any], allowed: set[str]) -> None:
    unknown = sorted(set(data) - allowed)
    if unknown:
        raise ConfigError(f"{where}: unknown key(s) {unknown}; allowed: {sorted(allowed)}")


def _mapping(where: str, value: Any) -> dict[str, Any]:
    if value is None:
        return {}
    if not isinstance(value, Mapping):
        raise ConfigError(f"{where}: expected a mapping, got {type(value).__name__}")
    return dict(value)


def config_from_mapping(data: Any, source: str = "config") -> TrainConfig:
    """Validate a parsed configuration; errors name the file and key."""
    if not isinstance(data, Mapping):
        raise ConfigError(f"{source}: expected a mapping at the top level")
    _check_keys(source, data, _KEYS)
    algo = data.get("algo")
    if algo not in ALGOS:
        raise ConfigError(f"{source}: algo = {algo!r}: must be one of {list(ALGOS)}")
    env_id = data.get("env_id", "ddhls_gym/DDHLSResidual-v1")
    if env_id != "ddhls_gym/DDHLSResidual-v1":
        raise ConfigError(f"{source}: env_id = {env_id!r}: residual training runs on ddhls_gym/DDHLSResidual-v1")
    n_envs = data.get("n_envs", 1)
    if isinstance(n_envs, bool) or not isinstance(n_envs, int) or not 1 <= n_envs <= 256:
        raise ConfigError(f"{source}: n_envs = {n_envs!r}: must be an integer in [1, 256]")
    normalize = _mapping(f"{source}: normalize", data.get("normalize", {"norm_obs": True, "norm_reward": True}))
    _check_keys(f"{source}: normalize", normalize, _NORMALIZE_KEYS)
    evals = _mapping(f"{source}: eval", data.get("eval"))
    _check_keys(f"{source}: eval", evals, _EVAL_KEYS)
    for key, value in evals.items():
        if isinstance(value, bool) or not isinstance(value, int) or value < 1:
            raise ConfigError(f"{source}: eval.{key} = {value!r}: must be a positive integer")
    policy_kwargs = _mapping(f"{source}: policy_kwargs", data.get("policy_kwargs"))
    act = policy_kwargs.get("activation_fn")
    if act is not None and act not in _ACTIVATIONS:
        raise ConfigError(f"{source}: policy_kwargs.activation_fn = {act!r}: must be one of {list(_ACTIVATIONS)}")
    randomize = data.get("randomize", "default")
    if not (randomize in ("default", False) or isinstance(randomize, Mapping)):
        raise ConfigError(f"{source}: randomize = {randomize!r}: 'default' (the env's DEFAULT_SPEC), false or a "
                          "spec mapping (docs/environment.md)")
    name = data.get("name", "")
    if not isinstance(name, str) or (name and not name.replace("_", "").isalnum()):
        raise ConfigError(f"{source}: name = {name!r}: must be letters, digits and underscores")
    noise = data.get("action_noise_std", 0.1)
    if isinstance(noise, bool) or not isinstance(noise, (int, float)) or not 0 <= noise <= 1:
        raise ConfigError(f"{source}: action_noise_std = {noise!r}: must be in [0, 1]")
    return TrainConfig(algo=algo, name=name, env_id=env_id,
                       env_kwargs=_mapping(f"{source}: env_kwargs", data.get("env_kwargs")),
                       randomize=randomize, n_envs=n_envs, normalize=normalize,
                       policy=str(data.get("policy", "MlpPolicy")), policy_kwargs=policy_kwargs,
                       hyperparams=_mapping(f"{source}: hyperparams", data.get("hyperparams")), eval=evals,
                       action_noise_std=float(noise))


def set_dotted(config: dict[str, Any], dotted: str, value: Any) -> None:
    """Set ``config["a"]["b"] = value`` for ``dotted = "a.b"`` (creating missing levels)."""
    node = config
    *parents, key = dotted.split(".")
    for p in parents:
        node = node.setdefault(p, {})
    node[key] = value


def read_yaml(path: str | Path) -> Any:
    """Parse a YAML file; an unreadable file or a syntax error is a `ConfigError` naming the file."""
    import yaml

    path = Path(path)
    try:
        return yaml.safe_load(path.read_text(encoding="utf-8"))
    except OSError as exc:
        raise ConfigError(f"{path}: cannot read ({exc.strerror})") from None
    except yaml.YAMLError as exc:
        raise ConfigError(f"{path}: YAML syntax error: {exc}") from None


def load_config(path: str | Path | None = None, algo: str | None = None) -> TrainConfig:
    """Read a YAML configuration (``path``) or the shipped one of ``algo``.

    Raises
    ------
    ConfigError
        Unreadable file, YAML syntax error, unknown key, bad value, or an ``algo`` that contradicts
        the file's.
    """
    if path is None:
        if algo is None:
            raise ConfigError("load_config: give a path or an algo")
        path = default_config_path(algo)
    path = Path(path)
    config = config_from_mapping(read_yaml(path), str(path))
    if algo is not None and config.algo != algo:
        raise ConfigError(f"{path}: algo = {config.algo!r} but --algo {algo!r} was asked for")
    return config
