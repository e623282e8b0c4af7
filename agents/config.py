"""Training configuration files (rl-zoo3-style YAML, one per algorithm) and their validation."""

from __future__ import annotations

import copy
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

from ddhls_gym.errors import ConfigError

__all__ = ["ALGOS", "HYPERPARAMS", "POLICY_KWARGS", "TrainConfig", "default_config_path", "load_config", "read_yaml",
           "set_dotted"]

ALGOS = ("ppo", "sac", "td3")

_KEYS = {"algo", "name", "env_id", "env_kwargs", "randomize", "n_envs", "normalize", "policy", "policy_kwargs",
         "hyperparams", "eval", "action_noise_std"}
_EVAL_KEYS = {"freq", "checkpoint_freq"}
_ACTIVATIONS = ("tanh", "relu", "elu")
_POLICIES = ("MlpPolicy",)

#: A check of one value: returns the allowed range as text when the value is outside it, else None.
Check = Callable[[Any], "str | None"]


def _is_number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


def _is_int(value: Any) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


def _real(low: float | None = None, high: float | None = None, *, low_open: bool = False) -> Check:
    """A finite number in the interval; ``low_open`` excludes ``low``."""
    if low is not None and high is not None:
        text = f"a number in {'(' if low_open else '['}{low:g}, {high:g}]"
    elif low is not None:
        text = f"a finite number {'>' if low_open else '>='} {low:g}"
    elif high is not None:
        text = f"a finite number <= {high:g}"
    else:
        text = "a finite number"

    def check(value: Any) -> str | None:
        ok = (_is_number(value) and (low is None or value > low or (not low_open and value == low))
              and (high is None or value <= high))
        return None if ok else text

    return check


def _integer(low: int, high: int | None = None) -> Check:
    """An integer in ``[low, high]``."""
    text = f"an integer >= {low}" + (f" and <= {high}" if high is not None else "")

    def check(value: Any) -> str | None:
        return None if _is_int(value) and value >= low and (high is None or value <= high) else text

    return check


def _boolean(value: Any) -> str | None:
    return None if isinstance(value, bool) else "true or false"


def _optional(inner: Check) -> Check:
    """``inner`` or null."""

    def check(value: Any) -> str | None:
        problem = None if value is None else inner(value)
        return None if problem is None else f"{problem}, or null"

    return check


def _mapping_value(value: Any) -> str | None:
    return None if isinstance(value, Mapping) else "a mapping"


def _train_freq(value: Any) -> str | None:
    if _is_int(value) and value >= 1:
        return None
    if (isinstance(value, (list, tuple)) and len(value) == 2 and _is_int(value[0]) and value[0] >= 1
            and value[1] in ("step", "episode")):
        return None
    return "an integer >= 1 or [n, 'step' | 'episode']"


def _ent_coef_sac(value: Any) -> str | None:
    text = "'auto', 'auto_<initial value > 0>' or a finite number >= 0"
    if value == "auto" or (_is_number(value) and value >= 0):
        return None
    if isinstance(value, str) and value.startswith("auto_"):
        try:
            init = float(value[len("auto_"):])
        except ValueError:
            return text
        return None if math.isfinite(init) and init > 0 else text
    return text


def _target_entropy(value: Any) -> str | None:
    return None if value == "auto" or _is_number(value) else "'auto' or a finite number"


_COMMON = {"learning_rate": _real(0.0, low_open=True), "gamma": _real(0.0, 1.0), "stats_window_size": _integer(1)}
_OFF_POLICY = {**_COMMON, "buffer_size": _integer(1), "learning_starts": _integer(0), "batch_size": _integer(1),
               "tau": _real(0.0, 1.0, low_open=True), "train_freq": _train_freq, "gradient_steps": _integer(-1),
               "replay_buffer_kwargs": _mapping_value, "optimize_memory_usage": _boolean, "n_steps": _integer(1)}

#: The sb3 constructor arguments a config may set under ``hyperparams``, per algorithm, with their checks.
HYPERPARAMS: dict[str, dict[str, Check]] = {
    "ppo": {**_COMMON, "n_steps": _integer(1), "batch_size": _integer(1), "n_epochs": _integer(1),
            "gae_lambda": _real(0.0, 1.0), "clip_range": _real(0.0, low_open=True),
            "clip_range_vf": _optional(_real(0.0, low_open=True)), "normalize_advantage": _boolean,
            "ent_coef": _real(0.0), "vf_coef": _real(0.0), "max_grad_norm": _real(0.0, low_open=True),
            "use_sde": _boolean, "sde_sample_freq": _integer(-1), "rollout_buffer_kwargs": _mapping_value,
            "target_kl": _optional(_real(0.0, low_open=True))},
    "sac": {**_OFF_POLICY, "ent_coef": _ent_coef_sac, "target_update_interval": _integer(1),
            "target_entropy": _target_entropy, "use_sde": _boolean, "sde_sample_freq": _integer(-1),
            "use_sde_at_warmup": _boolean},
    "td3": {**_OFF_POLICY, "policy_delay": _integer(1), "target_policy_noise": _real(0.0),
            "target_noise_clip": _real(0.0)},
}


def _net_arch(value: Any) -> str | None:
    def layers(v: Any) -> bool:
        return isinstance(v, list) and all(_is_int(n) and n >= 1 for n in v)

    ok = layers(value) or (isinstance(value, Mapping) and set(value) <= {"pi", "vf", "qf"}
                           and all(layers(v) for v in value.values()))
    return None if ok else "a list of positive layer widths, or a mapping of pi/vf/qf to such lists"


def _activation(value: Any) -> str | None:
    return None if value in _ACTIVATIONS else f"one of {list(_ACTIVATIONS)}"


_POLICY_COMMON = {"net_arch": _net_arch, "activation_fn": _activation, "normalize_images": _boolean,
                  "optimizer_kwargs": _mapping_value, "share_features_extractor": _boolean}

#: The policy keyword arguments a config may set under ``policy_kwargs``, per algorithm, with their checks.
POLICY_KWARGS: dict[str, dict[str, Check]] = {
    "ppo": {**_POLICY_COMMON, "ortho_init": _boolean, "use_sde": _boolean, "log_std_init": _real(),
            "full_std": _boolean, "use_expln": _boolean, "squash_output": _boolean},
    "sac": {**_POLICY_COMMON, "use_sde": _boolean, "log_std_init": _real(), "use_expln": _boolean,
            "clip_mean": _real(0.0, low_open=True), "n_critics": _integer(1)},
    "td3": {**_POLICY_COMMON, "n_critics": _integer(1)},
}

_NORMALIZE_CHECKS: dict[str, Check] = {"norm_obs": _boolean, "norm_reward": _boolean,
                                       "clip_obs": _real(0.0, low_open=True),
                                       "clip_reward": _real(0.0, low_open=True)}


def _check_values(where: str, section: str, data: Mapping[str, Any], checks: Mapping[str, Check]) -> None:
    """Reject unknown keys of ``data`` and values outside their allowed range (``section.key = value``)."""
    _check_keys(f"{where}: {section}", data, set(checks))
    for key, value in data.items():
        problem = checks[key](value)
        if problem is not None:
            raise ConfigError(f"{where}: {section}.{key} = {value!r}: must be {problem}")


def _check_ppo_sizes(where: str, hyperparams: Mapping[str, Any], n_envs: int) -> None:
    """PPO's rollout and minibatch sizes: more than one transition per rollout and per normalised batch."""
    n_steps = hyperparams.get("n_steps", 2048)
    if n_steps * n_envs < 2:
        raise ConfigError(f"{where}: hyperparams.n_steps = {n_steps!r}: n_steps * n_envs must be >= 2 "
                          f"(n_envs = {n_envs})")
    batch = hyperparams.get("batch_size", 64)
    if hyperparams.get("normalize_advantage", True) and batch < 2:
        raise ConfigError(f"{where}: hyperparams.batch_size = {batch!r}: must be >= 2 when advantages are "
                          "normalised (normalize_advantage)")


def _check_env_kwargs(where: str, env_kwargs: Mapping[str, Any], randomize: Any) -> None:
    """Validate ``env_kwargs`` and the randomisation spec as the residual environment will (keys and values)."""
    from ddhls_gym.envs.settings import ResidualEnvSettings

    if "randomize" in env_kwargs:
        raise ConfigError(f"{where}: env_kwargs.randomize: set the top-level key randomize instead")
    try:
        ResidualEnvSettings.from_kwargs(env_kwargs)
    except ConfigError as exc:
        raise ConfigError(f"{where}: env_kwargs: {exc}") from None
    spec = True if randomize == "default" else randomize
    try:
        ResidualEnvSettings.from_kwargs({**env_kwargs, "randomize": spec})
    except ConfigError as exc:
        raise ConfigError(f"{where}: randomize: {exc}") from None


@dataclass(frozen=True)
class TrainConfig:
    """A validated training configuration (see ``agents/configs/*.yaml``)."""

    algo: str
    name: str = ""  # the model group: models are named ``<name>_seed<k>`` (default: the algorithm)
    env_id: str = "ddhls_gym/DDHLSResidual-v2"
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
    return Path(str(resources.files("ddhls_gym.agents") / "configs" / f"{algo}.yaml"))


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
    env_id = data.get("env_id", "ddhls_gym/DDHLSResidual-v2")
    if env_id != "ddhls_gym/DDHLSResidual-v2":
        raise ConfigError(f"{source}: env_id = {env_id!r}: residual training runs on ddhls_gym/DDHLSResidual-v2")
    n_envs = data.get("n_envs", 1)
    if isinstance(n_envs, bool) or not isinstance(n_envs, int) or not 1 <= n_envs <= 256:
        raise ConfigError(f"{source}: n_envs = {n_envs!r}: must be an integer in [1, 256]")
    normalize = _mapping(f"{source}: normalize", data.get("normalize", {"norm_obs": True, "norm_reward": True}))
    _check_values(source, "normalize", normalize, _NORMALIZE_CHECKS)
    evals = _mapping(f"{source}: eval", data.get("eval"))
    _check_keys(f"{source}: eval", evals, _EVAL_KEYS)
    for key, value in evals.items():
        if isinstance(value, bool) or not isinstance(value, int) or value < 1:
            raise ConfigError(f"{source}: eval.{key} = {value!r}: must be a positive integer")
    policy = data.get("policy", "MlpPolicy")
    if policy not in _POLICIES:
        raise ConfigError(f"{source}: policy = {policy!r}: must be one of {list(_POLICIES)} (the observation is a "
                          "flat vector)")
    policy_kwargs = _mapping(f"{source}: policy_kwargs", data.get("policy_kwargs"))
    _check_values(source, "policy_kwargs", policy_kwargs, POLICY_KWARGS[algo])
    hyperparams = _mapping(f"{source}: hyperparams", data.get("hyperparams"))
    _check_values(source, "hyperparams", hyperparams, HYPERPARAMS[algo])
    if algo == "ppo":
        _check_ppo_sizes(source, hyperparams, n_envs)
    env_kwargs = _mapping(f"{source}: env_kwargs", data.get("env_kwargs"))
    randomize = data.get("randomize", "default")
    if not (randomize in ("default", False) or isinstance(randomize, Mapping)):
        raise ConfigError(f"{source}: randomize = {randomize!r}: 'default' (the env's DEFAULT_SPEC), false or a "
                          "spec mapping (docs/environment.md)")
    _check_env_kwargs(source, env_kwargs, randomize)
    name = data.get("name", "")
    if not isinstance(name, str) or (name and not name.replace("_", "").isalnum()):
        raise ConfigError(f"{source}: name = {name!r}: must be letters, digits and underscores")
    noise = data.get("action_noise_std", 0.1)
    if isinstance(noise, bool) or not isinstance(noise, (int, float)) or not 0 <= noise <= 1:
        raise ConfigError(f"{source}: action_noise_std = {noise!r}: must be in [0, 1]")
    return TrainConfig(algo=algo, name=name, env_id=env_id, env_kwargs=env_kwargs, randomize=randomize,
                       n_envs=n_envs, normalize=normalize, policy=policy, policy_kwargs=policy_kwargs,
                       hyperparams=hyperparams, eval=evals, action_noise_std=float(noise))


def set_dotted(config: dict[str, Any], dotted: str, value: Any) -> None:
    """Set ``config["a"]["b"] = value`` for ``dotted = "a.b"`` (creating missing levels)."""
    node = config
    *parents, key = dotted.split(".")
    for depth, p in enumerate(parents):
        node = node.setdefault(p, {})
        if not isinstance(node, dict):
            where = ".".join(parents[:depth + 1])
            raise ConfigError(f"{dotted}: {where} = {node!r} is not a mapping")
    node[key] = value


def read_yaml(path: str | Path) -> Any:
    """Parse a YAML file; an unreadable file or a syntax error is a `ConfigError` naming the file."""
    import yaml

    path = Path(path)
    try:
        return yaml.safe_load(path.read_text(encoding="utf-8"))
    except OSError as exc:
        raise ConfigError(f"{path}: cannot read ({exc.strerror or exc})") from None
    except UnicodeDecodeError as exc:
        raise ConfigError(f"{path}: cannot read (not UTF-8 text: {exc.reason} at byte {exc.start})") from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark is not None else ""
        problem = getattr(exc, "problem", None) or " ".join(str(exc).split())
        raise ConfigError(f"{path}: YAML syntax error{where}: {problem}") from None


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
