"""The controller registry: benchmark controllers by name, resolved from entry-point strings when used.

Like Gymnasium's environment registry, an entry names its factory as ``"module:attribute"``; the
module is imported only when a controller is made. So the residual environment gets its base
controller (AACA) by name without importing :mod:`ddhls_gym.baselines`, and evaluation, comparison,
sweeps and the command line share one list of controllers instead of each dispatching on names.

A factory is called as ``factory(params, drive_mode=..., **kwargs)`` and returns an object with
``reset(seed=None)`` and ``act(observation) -> action``. A controller that runs in an environment other
than ``DDHLS-v2`` (a residual policy) says so with the attributes ``env_id`` and ``env_kwargs``.

>>> from ddhls_gym.task.controllers import controller_names, make_controller
>>> controller_names()
['pid', 'aaca', 'aaca-cc', 'aaca-afc', 'aaca-cc-afc', 'aaca-cc-afc-ef', 'residual']
>>> ctrl = make_controller("aaca-cc")            # AACA with adaptive cogging compensation
"""

from __future__ import annotations

import importlib
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

from ddhls_gym.errors import ConfigError

__all__ = ["COMMAND_ROUNDINGS", "ControllerSpec", "controller_factory", "controller_names", "controller_spec",
           "load_entry_point", "make_controller", "register_controller"]


@dataclass(frozen=True)
class ControllerSpec:
    """One registered controller.

    Attributes
    ----------
    name : str
        The name used by ``evaluate --controller``, ``compare``, sweeps and the residual env.
    entry_point : str
        ``"module:attribute"`` of the factory.
    description : str
        One line for help texts.
    kwargs : Mapping
        Preset keyword arguments of the factory (a mapping ``gains`` is merged key by key with the
        caller's ``gains``).
    needs_model : bool
        The factory takes ``model=PATH`` (a trained policy directory).
    reusable : bool
        One instance serves every episode (``reset`` between episodes), e.g. a loaded policy.
    """

    name: str
    entry_point: str
    description: str
    kwargs: Mapping[str, Any] = field(default_factory=dict)
    needs_model: bool = False
    reusable: bool = False


_REGISTRY: dict[str, ControllerSpec] = {}
#: ``command_rounding`` of any baseline: None (the drive rounds the command) or ``"error_feedback"`` (the command
#: is rounded to the drive's step with its last rounding error fed back: ``ddhls_gym.baselines.rounding``).
COMMAND_ROUNDINGS = (None, "error_feedback")
#: The wrapper of ``command_rounding="error_feedback"``.
ERROR_FEEDBACK_ENTRY_POINT = "ddhls_gym.baselines.rounding:ErrorFeedbackRounding"


def register_controller(name: str, entry_point: str, description: str, *, kwargs: Mapping[str, Any] | None = None,
                        needs_model: bool = False, reusable: bool = False) -> ControllerSpec:
    """Register (or replace) a controller under ``name``; returns its spec."""
    if ":" not in entry_point:
        raise ConfigError(f"controller {name!r}: entry point {entry_point!r} must read 'module:attribute'")
    spec = ControllerSpec(name, entry_point, description, dict(kwargs or {}), needs_model, reusable)
    _REGISTRY[name] = spec
    return spec


def controller_names() -> list[str]:
    """Registered controller names, in registration order."""
    return list(_REGISTRY)


def controller_spec(name: str) -> ControllerSpec:
    """The spec of ``name``; an unknown name raises ``ConfigError`` listing the known ones."""
    try:
        return _REGISTRY[name]
    except KeyError:
        raise ConfigError(f"controller {name!r} is not registered; known: {controller_names()}") from None


def load_entry_point(entry_point: str) -> Callable[..., Any]:
    """Import ``"module:attribute"`` (the attribute may be dotted) and return the attribute."""
    module_name, _, attr = entry_point.partition(":")
    obj: Any = importlib.import_module(module_name)
    for part in attr.split("."):
        obj = getattr(obj, part)
    return obj


def _merged_kwargs(spec: ControllerSpec, kwargs: Mapping[str, Any]) -> dict[str, Any]:
    merged = {**spec.kwargs, **kwargs}
    preset_gains, gains = spec.kwargs.get("gains"), kwargs.get("gains")
    if isinstance(preset_gains, Mapping) and isinstance(gains, Mapping):
        merged["gains"] = {**preset_gains, **gains}
    return merged


def controller_factory(name: str, params: Any = None, *, drive_mode: str = "dual", model: Any = None,
                       **kwargs: Any) -> Callable[[], Any]:
    """A zero-argument callable giving the controller for one episode.

    Parameters
    ----------
    name : str
        A registered name (:func:`controller_names`).
    params : PlantParams, mapping, TOML path or None
        The plant model the controller is designed for (default: the default plant). A residual
        policy's base controller starts from the environment's plant instead.
    drive_mode : {"dual", "single"}
    model : path, optional
        The policy directory, for controllers registered with ``needs_model``.
    **kwargs
        Further factory arguments (e.g. ``gains`` for AACA, ``bandwidth_hz`` for the PID), and, for any
        baseline, ``command_rounding`` (:data:`COMMAND_ROUNDINGS`).
    """
    spec = controller_spec(name)
    if spec.needs_model and model is None:
        raise ConfigError(f"controller {name!r} needs a model directory (model=PATH, --model DIR)")
    if not spec.needs_model and model is not None:
        raise ConfigError(f"controller {name!r} takes no model (a model is for the residual controller)")
    factory = load_entry_point(spec.entry_point)
    args = _merged_kwargs(spec, kwargs)
    rounding = args.pop("command_rounding", None)
    if rounding not in COMMAND_ROUNDINGS:
        raise ConfigError(f"command_rounding = {rounding!r}: expected one of {list(COMMAND_ROUNDINGS)}")
    if rounding is not None and spec.needs_model:
        raise ConfigError(f"command_rounding: controller {name!r} acts in its own environment; only the "
                          "baselines take it")
    if spec.needs_model:
        args["model"] = model
    build = _Build(factory, params, drive_mode, args, rounding)
    if spec.reusable:
        return _Instance(build())
    return build


@dataclass(frozen=True, eq=False)  # compared and hashed by identity, as a function is
class _Build:
    """A fresh controller per call: ``factory(params, drive_mode=..., **args)``, wrapped by its command rounding.

    A plain object (not a closure), so that what holds it (a residual env's base controllers) can be pickled.
    """

    factory: Callable[..., Any]
    params: Any
    drive_mode: str
    args: Mapping[str, Any]
    rounding: str | None

    def __call__(self) -> Any:
        controller = self.factory(self.params, drive_mode=self.drive_mode, **self.args)
        if self.rounding == "error_feedback":  # resolved by name, as the factories are
            controller = load_entry_point(ERROR_FEEDBACK_ENTRY_POINT)(controller)
        return controller


@dataclass(frozen=True, eq=False)
class _Instance:
    """The one instance of a reusable controller, for every call."""

    instance: Any

    def __call__(self) -> Any:
        return self.instance


def make_controller(name: str, params: Any = None, *, drive_mode: str = "dual", model: Any = None,
                    **kwargs: Any) -> Any:
    """One controller instance; see :func:`controller_factory` for the arguments."""
    return controller_factory(name, params, drive_mode=drive_mode, model=model, **kwargs)()


register_controller("pid", "ddhls_gym.baselines.pid:make_pid",
                    "cascaded PID per shaft at the bandwidth ddhls-gym tune-pid chose")
register_controller("aaca", "ddhls_gym.baselines.aaca:make_aaca",
                    "the paper's all-component adaptive friction compensation (AACA)")
register_controller("aaca-cc", "ddhls_gym.baselines.aaca:make_aaca",
                    "AACA with adaptive cogging compensation (an addition to the paper's design)",
                    kwargs={"gains": {"cogging_compensation": True}})
register_controller("aaca-afc", "ddhls_gym.baselines.afc:make_afc",
                    "AACA with adaptive feedforward cancellation of every motor harmonic (cogging, ripple, "
                    "current-sensor orders)")
register_controller("aaca-cc-afc", "ddhls_gym.baselines.afc:make_afc",
                    "AACA+CC with adaptive feedforward cancellation of the motor harmonics besides the cogging",
                    kwargs={"gains": {"cogging_compensation": True}, "kinds": ("ripple", "current_offset",
                                                                               "current_gain")})
register_controller("aaca-cc-afc-ef", "ddhls_gym.baselines.afc:make_afc",
                    "AACA+CC+AFC with the torque command rounded to the drive's step by error feedback",
                    kwargs={"gains": {"cogging_compensation": True}, "kinds": ("ripple", "current_offset",
                                                                               "current_gain"),
                            "command_rounding": "error_feedback"})
register_controller("residual", "ddhls_gym.agents.policy:load_residual_policy",
                    "a trained residual policy on top of its base controller (needs a model directory)",
                    needs_model=True, reusable=True)
