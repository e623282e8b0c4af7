"""Training configuration files (rl-zoo3-style YAML, one per algorithm) and their validation.

Everything a config sets is checked before any model is built: unknown keys, values outside their
range (each number is bounded, so a 400-digit integer is an error, not an overflow), non-finite
numbers, wrong types, and the keyword arguments sb3 passes on to torch's optimizer and to its
buffers (their keys are compared with the signatures of those classes). A problem is a
:class:`~ddhls_gym.errors.ConfigError` naming the file, the dotted key and the bad value.
"""

from __future__ import annotations

import copy
import functools
import math
import re
import warnings
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

from ddhls_gym.errors import ConfigError

__all__ = ["ALGOS", "CONTRIB_ALGOS", "HYPERPARAMS", "MAX_INT", "OFF_POLICY", "ON_POLICY", "POLICIES", "POLICY_KWARGS",
           "TRAIN_ALGOS", "TRAIN_ENV_IDS", "TrainConfig", "check_plain_data", "check_track", "config_file_name",
           "config_from_mapping", "default_config_path", "load_config", "read_yaml", "set_dotted", "show_value",
           "track_config_path"]

#: The stable-baselines3 algorithms: those of ``train``, ``search``, ``sweep`` and the rl-zoo3 files.
ALGOS = ("ppo", "sac", "td3")
#: The sb3-contrib algorithms ``train`` also takes (docs/training.md).
CONTRIB_ALGOS = ("tqc", "recurrent-ppo", "crossq", "trpo")
#: Every algorithm a training configuration may name (``ddhls-gym train --algo``).
TRAIN_ALGOS = (*ALGOS, *CONTRIB_ALGOS)
#: The on-policy algorithms (sb3's ``ActorCriticPolicy`` family, a rollout buffer).
ON_POLICY = ("ppo", "trpo", "recurrent-ppo")
#: The off-policy algorithms (a replay buffer).
OFF_POLICY = ("sac", "td3", "tqc", "crossq")
#: The algorithms' names in messages.
_NAMES = {"ppo": "PPO", "sac": "SAC", "td3": "TD3", "tqc": "TQC", "recurrent-ppo": "RecurrentPPO", "crossq": "CrossQ",
          "trpo": "TRPO"}
#: The SAC-like algorithms: a squashed Gaussian actor whose residual initialisation sets the log-std layer.
_SQUASHED_GAUSSIAN = ("sac", "tqc", "crossq")

#: The environments a configuration may train on: the residual env on the v2 plant and on the v3 plant.
TRAIN_ENV_IDS = ("ddhls_gym/DDHLSResidual-v2", "ddhls_gym/DDHLSResidual-v3")
#: Most training environments of a config (they step as one batch; an episode page costs 32 kB per env-second).
MAX_ENVS = 4096
#: The largest magnitude of any integer in a configuration file (a signed 64-bit integer).
MAX_INT = 2**63 - 1
#: Counts (steps, frequencies, sizes) are at most this.
_MAX_COUNT = 2**31 - 1
#: A YAML file holds at most this many values (aliases counted at every use) and this nesting depth.
_MAX_VALUES = 200_000
_MAX_DEPTH = 64
_MAX_FILE_BYTES = 16 << 20

_KEYS = {"algo", "name", "env_id", "env_kwargs", "randomize", "n_envs", "normalize", "policy", "policy_kwargs",
         "hyperparams", "eval", "action_noise_std"}
_EVAL_KEYS = {"freq", "checkpoint_freq"}
_ACTIVATIONS = ("tanh", "relu", "elu")
#: The policy names a configuration may give, per algorithm (the first is the default).
POLICIES: dict[str, tuple[str, ...]] = {algo: ("MlpPolicy",) for algo in TRAIN_ALGOS}
POLICIES["recurrent-ppo"] = ("MlpLstmPolicy",)
_NAME = re.compile(r"[A-Za-z0-9_]{1,64}")
_MAX_ROLLOUT = 1_000_000
_MAX_WIDTH, _MAX_LAYERS = 4096, 16

#: A check of one value: returns the allowed range as text when the value is outside it, else None.
Check = Callable[[Any], "str | None"]


def show_value(value: Any, limit: int = 80) -> str:
    """``repr(value)`` for an error message: huge integers by their size, long texts shortened."""
    if isinstance(value, int) and not isinstance(value, bool) and value.bit_length() > 128:
        digits = math.floor((value.bit_length() - 1) * math.log10(2)) + 1  # those of 2**(bits - 1)
        digits += abs(value) >= 10**digits
        return f"{'-' if value < 0 else ''}<an integer of about {digits} digits>"
    try:
        text = repr(value)
    except (ValueError, RecursionError):  # a nested huge integer, or a self-referencing value
        text = f"<a {type(value).__name__}>"
    return text if len(text) <= limit else text[:limit - 4] + " ..."


def _kind(value: Any) -> str:
    return {bool: "a boolean", int: "an integer", float: "a number", str: "a string", list: "a list",
            dict: "a mapping", type(None): "null"}.get(type(value), f"a {type(value).__name__}")


def check_plain_data(data: Any, source: str, where: str = "") -> None:
    """Reject what no configuration value may be: non-YAML-core types, out-of-range integers, non-text keys.

    Every value must be null, a boolean, an integer in ``[-MAX_INT - 1, MAX_INT]``, a number, a
    string, a list (or tuple) or a mapping with string keys; the whole holds at most 200 000 values (aliases
    counted at every use) nested at most 64 deep, and refers to itself nowhere.

    Parameters
    ----------
    data : object
        Parsed YAML.
    source : str
        How messages name the file.
    where : str
        Dotted key of ``data`` inside the file ("" for the top level).

    Raises
    ------
    ConfigError
        Naming the dotted key and the value.
    """
    count = 0
    stack: list[tuple[Any, str, int, frozenset[int]]] = [(data, where, 0, frozenset())]
    while stack:
        value, key, depth, parents = stack.pop()
        count += 1
        at = key or "(top level)"
        if count > _MAX_VALUES:
            raise ConfigError(f"{source}: more than {_MAX_VALUES} values (aliases counted at every use); "
                              "a configuration is much smaller")
        if depth > _MAX_DEPTH:
            raise ConfigError(f"{source}: {at}: nested more than {_MAX_DEPTH} levels deep")
        if value is None or isinstance(value, (bool, float, str)):
            continue
        if isinstance(value, int):
            if not -MAX_INT - 1 <= value <= MAX_INT:
                raise ConfigError(f"{source}: {at} = {show_value(value)}: out of range; integers must be in "
                                  f"[-2**63, 2**63 - 1]")
            continue
        if isinstance(value, (list, tuple, dict)):
            if id(value) in parents:
                raise ConfigError(f"{source}: {at}: refers to itself (a recursive YAML alias)")
            inner = parents | {id(value)}
            if isinstance(value, (list, tuple)):  # a tuple: sb3's train_freq pair of a validated config
                stack.extend((v, f"{key}[{i}]", depth + 1, inner) for i, v in enumerate(value))
                continue
            for k, v in value.items():
                if not isinstance(k, str):
                    raise ConfigError(f"{source}: {at}: key {show_value(k)} is {_kind(k)}; keys must be text")
                stack.append((v, f"{key}.{k}" if key else k, depth + 1, inner))
            continue
        raise ConfigError(f"{source}: {at} = {show_value(value)}: {_kind(value)} is not a configuration value "
                          "(null, true/false, a number, a string, a list or a mapping)")


def _is_int(value: Any) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


def _is_number(value: Any) -> bool:
    """A finite real: a float that is finite, or an integer within the float range."""
    if isinstance(value, float):
        return math.isfinite(value)
    if _is_int(value):
        try:
            return math.isfinite(float(value))
        except OverflowError:
            return False
    return False


def _real(low: float | None = None, high: float | None = None, *, low_open: bool = False,
          high_open: bool = False) -> Check:
    """A finite number in the interval; ``low_open``/``high_open`` exclude the bound."""
    if low is not None and high is not None:
        text = f"a number in {'(' if low_open else '['}{low:g}, {high:g}{')' if high_open else ']'}"
    elif low is not None:
        text = f"a finite number {'>' if low_open else '>='} {low:g}"
    elif high is not None:
        text = f"a finite number {'<' if high_open else '<='} {high:g}"
    else:
        text = "a finite number"

    def check(value: Any) -> str | None:
        ok = (_is_number(value) and (low is None or value > low or (not low_open and value == low))
              and (high is None or value < high or (not high_open and value == high)))
        return None if ok else text

    return check


def _integer(low: int, high: int = _MAX_COUNT) -> Check:
    """An integer in ``[low, high]``."""
    text = f"an integer in [{low}, {high}]"

    def check(value: Any) -> str | None:
        return None if _is_int(value) and low <= value <= high else text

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
    if _is_int(value) and 1 <= value <= _MAX_COUNT:
        return None
    if (isinstance(value, (list, tuple)) and len(value) == 2 and _is_int(value[0]) and 1 <= value[0] <= _MAX_COUNT
            and value[1] in ("step", "episode")):
        return None
    return f"an integer in [1, {_MAX_COUNT}] or [n, 'step' | 'episode']"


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


_COMMON = {"learning_rate": _real(0.0, 1.0, low_open=True), "gamma": _real(0.0, 1.0),
           "stats_window_size": _integer(1, 1_000_000)}
_OFF_POLICY = {**_COMMON, "buffer_size": _integer(1, 10_000_000), "learning_starts": _integer(0),
               "batch_size": _integer(1, 1_000_000), "tau": _real(0.0, 1.0, low_open=True), "train_freq": _train_freq,
               "gradient_steps": _integer(-1), "replay_buffer_kwargs": _mapping_value,
               "optimize_memory_usage": _boolean, "n_steps": _integer(1, 10_000)}

#: The sb3 constructor arguments a config may set under ``hyperparams``, per algorithm, with their checks.
HYPERPARAMS: dict[str, dict[str, Check]] = {
    "ppo": {**_COMMON, "n_steps": _integer(1, _MAX_ROLLOUT), "batch_size": _integer(1, _MAX_ROLLOUT),
            "n_epochs": _integer(1, 100_000), "gae_lambda": _real(0.0, 1.0), "clip_range": _real(0.0, low_open=True),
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
HYPERPARAMS["tqc"] = {**HYPERPARAMS["sac"], "top_quantiles_to_drop_per_net": _integer(0, 1000)}
#: CrossQ has no target networks (no ``tau``, no ``target_update_interval``) and delays its actor updates.
HYPERPARAMS["crossq"] = {**{k: v for k, v in HYPERPARAMS["sac"].items() if k not in ("tau", "target_update_interval")},
                         "policy_delay": _integer(1)}
#: RecurrentPPO takes PPO's arguments but a buffer of its own (no ``rollout_buffer_kwargs``).
HYPERPARAMS["recurrent-ppo"] = {k: v for k, v in HYPERPARAMS["ppo"].items() if k != "rollout_buffer_kwargs"}
HYPERPARAMS["trpo"] = {
    **_COMMON, "n_steps": _integer(1, _MAX_ROLLOUT), "batch_size": _integer(1, _MAX_ROLLOUT),
    "gae_lambda": _real(0.0, 1.0), "normalize_advantage": _boolean, "use_sde": _boolean,
    "sde_sample_freq": _integer(-1), "rollout_buffer_kwargs": _mapping_value, "target_kl": _real(0.0, low_open=True),
    "cg_max_steps": _integer(1, 1000), "cg_damping": _real(0.0), "line_search_shrinking_factor":
    _real(0.0, 1.0, low_open=True, high_open=True), "line_search_max_iter": _integer(1, 1000),
    "n_critic_updates": _integer(1, 100_000), "sub_sampling_factor": _integer(1, _MAX_ROLLOUT)}


def _layers(value: Any) -> bool:
    return (isinstance(value, list) and len(value) <= _MAX_LAYERS
            and all(_is_int(n) and 1 <= n <= _MAX_WIDTH for n in value))


def _net_arch(heads: tuple[str, ...], required: bool) -> Check:
    """A list of layer widths, or a mapping of ``heads`` (all of them if ``required``) to such lists."""
    text = (f"a list of at most {_MAX_LAYERS} layer widths in [1, {_MAX_WIDTH}], or a mapping of "
            f"{'exactly ' if required else ''}{'/'.join(heads)} to such lists")

    def check(value: Any) -> str | None:
        ok = _layers(value) or (isinstance(value, Mapping) and set(value) <= set(heads)
                                and (not required or set(value) == set(heads))
                                and all(_layers(v) for v in value.values()))
        return None if ok else text

    return check


def _activation(value: Any) -> str | None:
    return None if value in _ACTIVATIONS else f"one of {list(_ACTIVATIONS)}"


_POLICY_COMMON = {"activation_fn": _activation, "normalize_images": _boolean, "optimizer_kwargs": _mapping_value,
                  "share_features_extractor": _boolean}

#: The policy keyword arguments a config may set under ``policy_kwargs``, per algorithm, with their checks.
POLICY_KWARGS: dict[str, dict[str, Check]] = {
    "ppo": {**_POLICY_COMMON, "net_arch": _net_arch(("pi", "vf"), required=False), "ortho_init": _boolean,
            "log_std_init": _real(-20.0, 2.0), "full_std": _boolean, "use_expln": _boolean,
            "squash_output": _boolean},
    "sac": {**_POLICY_COMMON, "net_arch": _net_arch(("pi", "qf"), required=True), "log_std_init": _real(-20.0, 2.0),
            "use_expln": _boolean, "clip_mean": _real(0.0, low_open=True), "n_critics": _integer(1, 16)},
    "td3": {**_POLICY_COMMON, "net_arch": _net_arch(("pi", "qf"), required=True), "n_critics": _integer(1, 16)},
}
POLICY_KWARGS["tqc"] = {**POLICY_KWARGS["sac"], "n_quantiles": _integer(1, 1000)}
POLICY_KWARGS["crossq"] = {**POLICY_KWARGS["sac"], "batch_norm": _boolean,
                           "batch_norm_momentum": _real(0.0, 1.0, low_open=True),
                           "batch_norm_eps": _real(0.0, 1.0, low_open=True), "renorm_warmup_steps": _integer(0)}
POLICY_KWARGS["trpo"] = dict(POLICY_KWARGS["ppo"])
#: The actor's LSTM: ``lstm_hidden_size`` units in each of ``n_lstm_layers`` layers (``lstm_kwargs`` is not
#: taken: its options change the layout the weights-only loader rebuilds).
POLICY_KWARGS["recurrent-ppo"] = {**POLICY_KWARGS["ppo"], "lstm_hidden_size": _integer(1, _MAX_WIDTH),
                                  "n_lstm_layers": _integer(1, _MAX_LAYERS), "shared_lstm": _boolean,
                                  "enable_critic_lstm": _boolean}

_NORMALIZE_CHECKS: dict[str, Check] = {"norm_obs": _boolean, "norm_reward": _boolean,
                                       "clip_obs": _real(0.0, low_open=True),
                                       "clip_reward": _real(0.0, low_open=True)}

#: Checks of the keyword arguments of ``torch.optim.Adam`` (sb3's optimizer of every policy).
_ADAM_CHECKS: dict[str, Check] = {
    "betas": lambda v: None if (isinstance(v, list) and len(v) == 2
                                and all(_real(0.0, 1.0, high_open=True)(b) is None for b in v))
    else "a list of two numbers in [0, 1)",
    "eps": _real(0.0), "weight_decay": _real(0.0), "amsgrad": _boolean, "maximize": _boolean,
    "capturable": _boolean, "differentiable": _boolean, "decoupled_weight_decay": _boolean,
    "foreach": _optional(_boolean), "fused": _optional(_boolean),
}


def _number_hint(value: Any) -> str:
    """A hint for a number YAML read as text (``3e-4`` without a dot is a string in YAML 1.1)."""
    if isinstance(value, str):
        try:
            float(value)
        except ValueError:
            return ""
        return " (YAML reads this as text: write a number with a dot and a signed exponent, e.g. 3.0e-4)"
    return ""


def _check_values(where: str, section: str, data: Mapping[str, Any], checks: Mapping[str, Check]) -> None:
    """Reject unknown keys of ``data`` and values outside their allowed range (``section.key = value``)."""
    _check_keys(f"{where}: {section}", data, set(checks))
    for key, value in data.items():
        problem = checks[key](value)
        if problem is not None:
            raise ConfigError(f"{where}: {section}.{key} = {show_value(value)}: must be {problem}"
                              f"{_number_hint(value)}")


@functools.cache
def _signature_keys(cls: type) -> frozenset[str]:
    import inspect

    return frozenset(inspect.signature(cls).parameters)


def _check_optimizer_kwargs(where: str, kwargs: Mapping[str, Any]) -> None:
    """``policy_kwargs.optimizer_kwargs``: keywords of ``torch.optim.Adam`` (its signature), valid values."""
    import torch

    section = "policy_kwargs.optimizer_kwargs"
    if "lr" in kwargs:
        raise ConfigError(f"{where}: {section}.lr = {show_value(kwargs['lr'])}: set hyperparams.learning_rate "
                          "instead (sb3 passes it to the optimizer)")
    allowed = _signature_keys(torch.optim.Adam) - {"params", "lr"}
    _check_keys(f"{where}: {section} (keywords of torch.optim.Adam)", kwargs, set(allowed))
    _check_values(where, section, kwargs, {k: _ADAM_CHECKS.get(k, lambda v: None) for k in allowed})
    try:  # what the signature and the value checks cannot see (e.g. foreach with fused)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            torch.optim.Adam([torch.zeros(1, requires_grad=True)], lr=1e-3, **kwargs)
    except (TypeError, ValueError, RuntimeError) as exc:
        raise ConfigError(f"{where}: {section} = {show_value(dict(kwargs))}: torch.optim.Adam rejects it: "
                          f"{' '.join(str(exc).split())}") from None


def _check_buffer_kwargs(where: str, algo: str, hyperparams: Mapping[str, Any]) -> None:
    """``rollout_buffer_kwargs`` (PPO, TRPO) and ``replay_buffer_kwargs`` (the off-policy algorithms).

    The keys allowed are those of the buffer class's signature that sb3 does not pass itself.
    """
    on_policy = algo in ON_POLICY
    if on_policy:
        key, passed = "rollout_buffer_kwargs", {"buffer_size", "observation_space", "action_space", "device",
                                                "gamma", "gae_lambda", "n_envs"}
    else:
        key, passed = "replay_buffer_kwargs", {"buffer_size", "observation_space", "action_space", "device",
                                               "n_envs", "optimize_memory_usage"}
    kwargs = hyperparams.get(key) or {}
    if kwargs:
        from stable_baselines3.common.buffers import ReplayBuffer, RolloutBuffer

        cls = RolloutBuffer if on_policy else ReplayBuffer
        allowed = set(_signature_keys(cls)) - passed
        what = f"keywords of sb3's {cls.__name__} not set by the algorithm"
        if not allowed:
            raise ConfigError(f"{where}: hyperparams.{key} = {show_value(dict(kwargs))}: {cls.__name__} takes no "
                              "keywords beyond those the algorithm sets; leave it empty")
        _check_keys(f"{where}: hyperparams.{key} ({what})", kwargs, allowed)
        _check_values(where, f"hyperparams.{key}", kwargs, {k: _boolean for k in allowed})
    if not on_policy and hyperparams.get("optimize_memory_usage"):
        if hyperparams.get("n_steps", 1) > 1:
            raise ConfigError(f"{where}: hyperparams.optimize_memory_usage = True: not available with n-step "
                              f"returns (hyperparams.n_steps = {hyperparams['n_steps']})")
        if kwargs.get("handle_timeout_termination", True):
            raise ConfigError(f"{where}: hyperparams.optimize_memory_usage = True: needs "
                              "hyperparams.replay_buffer_kwargs.handle_timeout_termination = false (sb3's replay "
                              "buffer supports one of the two)")


def _check_sizes(where: str, algo: str, hyperparams: Mapping[str, Any], n_envs: int) -> None:
    """The on-policy rollout and minibatch sizes; the episodic ``train_freq`` of the off-policy ones (one env only)."""
    if algo in ON_POLICY:
        n_steps = hyperparams.get("n_steps", 128 if algo == "recurrent-ppo" else 2048)
        if n_steps * n_envs < 2 or n_steps * n_envs > _MAX_ROLLOUT:
            raise ConfigError(f"{where}: hyperparams.n_steps = {n_steps!r}: n_steps * n_envs must be in "
                              f"[2, {_MAX_ROLLOUT}] (n_envs = {n_envs})")
        batch = hyperparams.get("batch_size", 128 if algo == "recurrent-ppo" else 64)
        # TRPO normalises the advantages over the whole rollout; PPO and RecurrentPPO over each minibatch
        if algo != "trpo" and hyperparams.get("normalize_advantage", True) and batch < 2:
            raise ConfigError(f"{where}: hyperparams.batch_size = {batch!r}: must be >= 2 when advantages are "
                              "normalised (normalize_advantage)")
        return
    train_freq = hyperparams.get("train_freq", 1)
    if isinstance(train_freq, (list, tuple)) and train_freq[1] == "episode" and n_envs > 1:
        raise ConfigError(f"{where}: hyperparams.train_freq = {show_value(train_freq)}: episodic training needs "
                          f"n_envs = 1 (n_envs = {n_envs})")


def _check_sde(where: str, algo: str, policy_kwargs: Mapping[str, Any], hyperparams: Mapping[str, Any]) -> None:
    """gSDE, set by ``hyperparams.use_sde`` (sb3 passes it to the policy), and what needs it."""
    use_sde = hyperparams.get("use_sde", False)
    if algo in _SQUASHED_GAUSSIAN and use_sde:
        raise ConfigError(f"{where}: hyperparams.use_sde = True: not available for {_NAMES[algo]} here (the residual "
                          "initialisation sets the state-independent log-std layer that gSDE replaces); must be false")
    if algo in ON_POLICY and policy_kwargs.get("squash_output") and not use_sde:
        raise ConfigError(f"{where}: policy_kwargs.squash_output = True: needs hyperparams.use_sde = true")


def _check_algorithm_options(where: str, algo: str, policy_kwargs: Mapping[str, Any],
                             hyperparams: Mapping[str, Any]) -> None:
    """Combinations sb3-contrib rejects: TQC's truncation of all quantiles, RecurrentPPO's LSTM sharing."""
    if algo == "tqc":
        n_quantiles = policy_kwargs.get("n_quantiles", 25)
        drop = hyperparams.get("top_quantiles_to_drop_per_net", 2)
        if drop >= n_quantiles:
            raise ConfigError(f"{where}: hyperparams.top_quantiles_to_drop_per_net = {drop!r}: must be less than "
                              f"policy_kwargs.n_quantiles ({n_quantiles}); the target would keep no quantile")
    if algo == "recurrent-ppo" and policy_kwargs.get("shared_lstm", False):
        if policy_kwargs.get("enable_critic_lstm", True):
            raise ConfigError(f"{where}: policy_kwargs.shared_lstm = True: needs policy_kwargs.enable_critic_lstm = "
                              "false (the critic either shares the actor's LSTM or has its own)")
        if not policy_kwargs.get("share_features_extractor", True):
            raise ConfigError(f"{where}: policy_kwargs.shared_lstm = True: needs policy_kwargs."
                              "share_features_extractor = true (an LSTM is shared only over shared features)")


def _check_env_kwargs(where: str, env_kwargs: Mapping[str, Any], randomize: Any) -> None:
    """Validate ``env_kwargs`` and the randomisation spec as the residual environment will (keys and values)."""
    from ddhls_gym.envs.settings import ResidualEnvSettings

    if "randomize" in env_kwargs:
        raise ConfigError(f"{where}: env_kwargs.randomize: set the top-level key randomize instead")
    spec = True if randomize == "default" else randomize
    for label, kwargs in (("env_kwargs", env_kwargs), ("randomize", {**env_kwargs, "randomize": spec})):
        try:
            ResidualEnvSettings.from_kwargs(kwargs)
        except ConfigError as exc:
            raise ConfigError(f"{where}: {label}: {exc}") from None
        except (TypeError, ValueError, KeyError, AttributeError, OverflowError) as exc:
            raise ConfigError(f"{where}: {label}: {type(exc).__name__}: {' '.join(str(exc).split())[:200]}"
                              ) from None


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


def config_file_name(algo: str) -> str:
    """The file name of the shipped configuration of ``algo``: the name with ``-`` written ``_``, then ``.yaml``.

    ``recurrent-ppo`` ships as ``recurrent_ppo.yaml``; the other names are their own file names.
    """
    return f"{algo.replace('-', '_')}.yaml"


def default_config_path(algo: str) -> Path:
    """The shipped configuration of ``algo`` (``agents/configs/<file>``, :func:`config_file_name`).

    Raises
    ------
    ConfigError
        ``algo`` is not one of :data:`TRAIN_ALGOS`.
    """
    if algo not in TRAIN_ALGOS:
        raise ConfigError(f"algo = {show_value(algo)}: must be one of {list(TRAIN_ALGOS)}")
    return Path(str(resources.files("ddhls_gym.agents") / "configs" / config_file_name(algo)))


def track_config_path(track: str, algo: str) -> Path:
    """The shipped configuration of ``algo`` on ``track``: ``agents/configs/tracks/<track>/<file>``.

    Raises
    ------
    ConfigError
        An unknown track or algorithm, or no shipped configuration of that algorithm on the track (its known
        ones named).
    """
    from ddhls_gym.task.tracks import get_track

    get_track(track)
    if algo not in TRAIN_ALGOS:
        raise ConfigError(f"algo = {show_value(algo)}: must be one of {list(TRAIN_ALGOS)}")
    folder = Path(str(resources.files("ddhls_gym.agents") / "configs" / "tracks" / track))
    path = folder / config_file_name(algo)
    if not path.is_file():
        shipped = sorted(p.stem.replace("_", "-") for p in folder.glob("*.yaml"))
        raise ConfigError(f"--track {track}: no shipped config of {algo} (shipped: {shipped}); give --config")
    return path


def check_track(config: TrainConfig, track: str, where: str) -> None:
    """``ConfigError`` unless ``config``'s environment is one of ``track``'s (:mod:`ddhls_gym.task.tracks`)."""
    from ddhls_gym.task.tracks import get_track

    spec = get_track(track)
    if not spec.matches(config.env_id, config.env_kwargs):
        raise ConfigError(f"{where}: its environment ({config.env_id}, base_controller "
                          f"{config.env_kwargs.get('base_controller', 'aaca')!r}, residual_action "
                          f"{config.env_kwargs.get('residual_action', 'torque')!r}) is not of track {track} "
                          f"({spec.env_id}, base {spec.base_controller!r}, residual actions "
                          f"{list(spec.residual_actions)})")


def _check_keys(where: str, data: Mapping[str, Any], allowed: set[str]) -> None:
    unknown = sorted(str(k) for k in set(data) - allowed)
    if unknown:
        raise ConfigError(f"{where}: unknown key(s) {show_value(unknown, 200)}; allowed: {sorted(allowed)}")


def _mapping(where: str, value: Any) -> dict[str, Any]:
    if value is None:
        return {}
    if not isinstance(value, Mapping):
        raise ConfigError(f"{where} = {show_value(value)}: expected a mapping, got {_kind(value)}")
    return dict(value)


def config_from_mapping(data: Any, source: str = "config") -> TrainConfig:
    """Validate a parsed configuration; errors name the file and key.

    Parameters
    ----------
    data : object
        The parsed YAML (a mapping).
    source : str
        How messages name the configuration (its file).

    Returns
    -------
    TrainConfig
        The validated configuration (a list ``hyperparams.train_freq`` becomes sb3's tuple).

    Raises
    ------
    ConfigError
        An unknown key or a bad value, naming the dotted key, the value and the allowed range.
    """
    if data is None:
        raise ConfigError(f"{source}: empty; expected a mapping with at least the key algo")
    if not isinstance(data, Mapping):
        raise ConfigError(f"{source}: expected a mapping at the top level, got {_kind(data)}")
    check_plain_data(data, source)
    _check_keys(source, data, _KEYS)
    algo = data.get("algo")
    if algo not in TRAIN_ALGOS:
        raise ConfigError(f"{source}: algo = {show_value(algo)}: must be one of {list(TRAIN_ALGOS)}")
    env_id = data.get("env_id", "ddhls_gym/DDHLSResidual-v2")
    if env_id not in TRAIN_ENV_IDS:
        raise ConfigError(f"{source}: env_id = {show_value(env_id)}: residual training runs on one of "
                          f"{list(TRAIN_ENV_IDS)}")
    n_envs = data.get("n_envs", 1)
    if isinstance(n_envs, bool) or not isinstance(n_envs, int) or not 1 <= n_envs <= MAX_ENVS:
        raise ConfigError(f"{source}: n_envs = {show_value(n_envs)}: must be an integer in [1, {MAX_ENVS}]")
    normalize = _mapping(f"{source}: normalize", data.get("normalize", {"norm_obs": True, "norm_reward": True}))
    _check_values(source, "normalize", normalize, _NORMALIZE_CHECKS)
    evals = _mapping(f"{source}: eval", data.get("eval"))
    _check_values(source, "eval", evals, dict.fromkeys(_EVAL_KEYS, _integer(1)))
    policy = data.get("policy", POLICIES[algo][0])
    if policy not in POLICIES[algo]:
        raise ConfigError(f"{source}: policy = {show_value(policy)}: must be one of {list(POLICIES[algo])} (the "
                          "observation is a flat vector)")
    policy_kwargs = _mapping(f"{source}: policy_kwargs", data.get("policy_kwargs"))
    hyperparams = _mapping(f"{source}: hyperparams", data.get("hyperparams"))
    if "use_sde" in policy_kwargs:
        raise ConfigError(f"{source}: policy_kwargs.use_sde = {show_value(policy_kwargs['use_sde'])}: set "
                          "hyperparams.use_sde instead (the algorithm passes it to the policy)")
    _check_values(source, "policy_kwargs", policy_kwargs, POLICY_KWARGS[algo])
    if policy_kwargs.get("optimizer_kwargs"):
        _check_optimizer_kwargs(source, policy_kwargs["optimizer_kwargs"])
    _check_values(source, "hyperparams", hyperparams, HYPERPARAMS[algo])
    _check_sde(source, algo, policy_kwargs, hyperparams)
    _check_buffer_kwargs(source, algo, hyperparams)
    _check_sizes(source, algo, hyperparams, n_envs)
    _check_algorithm_options(source, algo, policy_kwargs, hyperparams)
    if isinstance(hyperparams.get("train_freq"), list):  # sb3 takes the pair as a tuple only
        hyperparams["train_freq"] = tuple(hyperparams["train_freq"])
    env_kwargs = _mapping(f"{source}: env_kwargs", data.get("env_kwargs"))
    randomize = data.get("randomize", "default")
    if not (randomize in ("default", False) or isinstance(randomize, Mapping)):
        raise ConfigError(f"{source}: randomize = {show_value(randomize)}: 'default' (the env's DEFAULT_SPEC), "
                          "false or a spec mapping (docs/environment.md)")
    _check_env_kwargs(source, env_kwargs, randomize)
    name = data.get("name", "")
    # the algorithm's own name is the default group (``to_mapping`` writes it), hyphen included
    if not isinstance(name, str) or (name and not _NAME.fullmatch(name) and name != algo):
        raise ConfigError(f"{source}: name = {show_value(name)}: must be 1-64 ASCII letters, digits and "
                          "underscores (or the algorithm's name)")
    noise = data.get("action_noise_std", 0.1)
    if isinstance(noise, bool) or not isinstance(noise, (int, float)) or not 0 <= noise <= 1:
        raise ConfigError(f"{source}: action_noise_std = {show_value(noise)}: must be a number in [0, 1]")
    return TrainConfig(algo=algo, name=name, env_id=env_id, env_kwargs=env_kwargs, randomize=randomize,
                       n_envs=n_envs, normalize=normalize, policy=policy, policy_kwargs=policy_kwargs,
                       hyperparams=hyperparams, eval=evals, action_noise_std=float(noise))


def set_dotted(config: dict[str, Any], dotted: str, value: Any) -> None:
    """Set ``config["a"]["b"] = value`` for ``dotted = "a.b"`` (creating missing levels).

    Raises
    ------
    ConfigError
        ``dotted`` is not a dotted key of non-empty parts, or a level on its way is not a mapping.
    """
    if not isinstance(dotted, str) or not dotted or any(not part for part in dotted.split(".")):
        raise ConfigError(f"{show_value(dotted)}: not a dotted key (non-empty names joined by dots)")
    node = config
    *parents, key = dotted.split(".")
    for depth, p in enumerate(parents):
        node = node.setdefault(p, {})
        if not isinstance(node, dict):
            where = ".".join(parents[:depth + 1])
            raise ConfigError(f"{dotted}: {where} = {show_value(node)} is not a mapping")
    node[key] = value


def read_yaml(path: str | Path) -> Any:
    """Parse a YAML file with ``yaml.safe_load`` (no Python tags); any problem is a `ConfigError` naming the file.

    Parameters
    ----------
    path : path
        The file.

    Returns
    -------
    object
        The parsed data, checked by :func:`check_plain_data`.

    Raises
    ------
    ConfigError
        The file is missing, a directory, not a regular file, larger than 16 MiB, unreadable or not
        UTF-8; a YAML syntax error; a tag that is not plain data (``!!python/...``); a value
        :func:`check_plain_data` rejects.
    """
    import yaml

    path = Path(path)
    try:
        if path.exists() and not path.is_dir():
            if not path.is_file():
                raise ConfigError(f"{path}: cannot read (not a regular file)")
            if path.stat().st_size > _MAX_FILE_BYTES:
                raise ConfigError(f"{path}: larger than {_MAX_FILE_BYTES >> 20} MiB; a configuration is much smaller")
        data = yaml.safe_load(path.read_text(encoding="utf-8"))
    except ConfigError:
        raise
    except OSError as exc:
        raise ConfigError(f"{path}: cannot read ({exc.strerror or exc})") from None
    except UnicodeDecodeError as exc:
        raise ConfigError(f"{path}: cannot read (not UTF-8 text: {exc.reason} at byte {exc.start})") from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark is not None else ""
        problem = getattr(exc, "problem", None) or " ".join(str(exc).split())
        kind = "unsupported YAML tag" if isinstance(exc, yaml.constructor.ConstructorError) else "YAML syntax error"
        raise ConfigError(f"{path}: {kind}{where}: {problem}") from None
    except ValueError as exc:  # an integer of more than 4300 digits
        raise ConfigError(f"{path}: a number out of range ({' '.join(str(exc).split()[:8])}); integers must be in "
                          "[-2**63, 2**63 - 1]") from None
    except RecursionError:
        raise ConfigError(f"{path}: nested too deeply") from None
    check_plain_data(data, str(path))
    return data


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
