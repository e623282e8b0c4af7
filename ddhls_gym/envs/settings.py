"""The constructor arguments of the environments, validated once, and what they build.

:class:`EnvSettings` holds the keyword arguments of ``ddhls_gym/DDHLS-v2`` (and ``-v1``) (shared by the single env
:class:`~ddhls_gym.envs.ddhls_env.DDHLSEnv` and the vector env
:class:`~ddhls_gym.envs.vector.DDHLSVectorEnv`); :class:`ResidualEnvSettings` adds those of
``ddhls_gym/DDHLSResidual-v2`` (and ``-v1``). Building one validates every argument (a bad one raises
:class:`~ddhls_gym.errors.ConfigError` naming its key) and builds, once, what the environments run
on: the :class:`~ddhls_gym.envs.episode.EpisodeConfig`, the :class:`~ddhls_gym.envs.core.TaskLimits`
and the :class:`~ddhls_gym.envs.core.RewardWeights`. The environments' constructor signatures hold the
defaults are the fields' defaults; every environment constructor passes its keyword arguments on
with :meth:`EnvSettings.from_kwargs`, which rejects unknown ones.
"""

from __future__ import annotations

import numbers
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any, TypeVar

from ddhls_gym.envs.core import RewardWeights, TaskBatch, TaskLimits, episode_steps
from ddhls_gym.envs.episode import EpisodeConfig, EpisodeOptions, env_plant, prepare_options
from ddhls_gym.envs.residual.base import (
    BASE_CONTROLLER,
    DEFAULT_RESIDUAL_RATE_WEIGHT,
    DEFAULT_RESIDUAL_SCALE,
    RESIDUAL_ACTIONS,
    BaseControllers,
    check_base_controller,
    check_residual_scale,
    check_warmup,
    check_weight,
)
from ddhls_gym.envs.residual.bias import BiasAction
from ddhls_gym.envs.residual.harmonic import HARMONIC_KINDS
from ddhls_gym.errors import ConfigError
from ddhls_gym.physics.params import PlantParams, show_value
from ddhls_gym.task.metrics import SETTLE_S
from ddhls_gym.task.references import MAX_DURATION_S, Reference

__all__ = ["INFO_LEVELS", "RENDER_MODES", "EnvSettings", "ResidualEnvSettings"]

#: ``info_level`` values: every documented key, or time and tracking error only (training).
INFO_LEVELS = ("full", "minimal")
#: ``render_mode`` values other than ``None``.
RENDER_MODES = ("rgb_array",)

_Settings = TypeVar("_Settings", bound="EnvSettings")
_Weights = TypeVar("_Weights", TaskLimits, RewardWeights, BiasAction)


def _overrides(cls: type[_Weights], spec: Mapping[str, Any] | None, key: str) -> _Weights:
    """``cls`` with the fields in ``spec`` overridden; unknown fields and non-numbers raise `ConfigError`."""
    if spec is None:
        return cls()
    names = [f.name for f in fields(cls)]
    if not isinstance(spec, Mapping):
        raise ConfigError(f"{key}: expected a mapping of {names} or None, got {type(spec).__name__}")
    unknown = sorted(set(spec) - set(names), key=str)
    if unknown:
        raise ConfigError(f"{key}: unknown key(s) {unknown}; allowed: {names}")
    for name, value in spec.items():
        if isinstance(value, bool) or not isinstance(value, numbers.Real):
            raise ConfigError(f"{key}.{name} = {value!r}: must be a number")
    return cls(**spec)  # its own checks name ``key.field`` of a non-finite or out-of-range value


@dataclass(frozen=True)
class EnvSettings:
    """Validated keyword arguments of ``ddhls_gym/DDHLS-v2`` (and ``-v1``) and what they build.

    The fields, with their defaults, are the environment's keyword arguments, documented in
    :class:`~ddhls_gym.envs.ddhls_env.DDHLSEnv`; ``settle_s`` is stored as a float.

    Attributes
    ----------
    episode : EpisodeConfig
        Task, reference, plant (with the control period applied), drive mode, randomisation, bias
        speed, episode length and oil temperature, validated by ``EpisodeConfig.build``.
    task_limits : TaskLimits
        The termination limits, defaults overridden by ``limits``.
    reward_weights : RewardWeights
        The reward weights, defaults overridden by ``reward``.

    Raises
    ------
    ConfigError
        On construction, naming the first invalid argument (or ``limits.<field>``,
        ``reward.<field>``, a plant or randomisation key).
    """

    task: str = "random"
    reference: str | Path | Mapping[str, Any] | Reference | None = None
    plant: str | Path | Mapping[str, Any] | PlantParams | None = None
    drive_mode: str = "dual"
    randomize: bool | Mapping[str, Any] | None = False
    render_mode: str | None = None
    bias_rad_s: float | None = None
    bias_schedule: Sequence[Sequence[float]] | None = None
    episode_s: float = 2.0
    settle_s: float = SETTLE_S
    oil_temperature_c: float | None = None
    limits: Mapping[str, float] | None = None
    reward: Mapping[str, float] | None = None
    control_period_s: float | None = None
    info_level: str = "full"
    version: int = field(default=2, metadata={"kwarg": False})  # the environment's, set by its class
    episode: EpisodeConfig = field(init=False, repr=False, compare=False)
    task_limits: TaskLimits = field(init=False, repr=False, compare=False)
    reward_weights: RewardWeights = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if self.info_level not in INFO_LEVELS:
            raise ConfigError(f"info_level = {self.info_level!r}: must be one of {list(INFO_LEVELS)}")
        if self.render_mode is not None and self.render_mode not in RENDER_MODES:
            raise ConfigError(f"render_mode = {self.render_mode!r}: must be None or one of {list(RENDER_MODES)}")
        settle = self.settle_s
        if isinstance(settle, bool) or not isinstance(settle, numbers.Real) or not 0 <= settle <= MAX_DURATION_S:
            raise ConfigError(f"settle_s = {show_value(settle)}: must be a time in [0, {MAX_DURATION_S:g}] s (at most "
                              "the longest episode)")
        episode = EpisodeConfig.build(task=self.task, reference=self.reference, plant=self.plant,
                                      drive_mode=self.drive_mode, randomize=self.randomize,
                                      bias_rad_s=self.bias_rad_s, episode_s=self.episode_s,
                                      oil_temperature_c=self.oil_temperature_c,
                                      control_period_s=self.control_period_s, version=self.version,
                                      bias_schedule=self.bias_schedule)
        derived = {"settle_s": float(settle), "episode": episode,
                   "task_limits": _overrides(TaskLimits, self.limits, "limits"),
                   "reward_weights": _overrides(RewardWeights, self.reward, "reward")}
        for name, value in derived.items():
            object.__setattr__(self, name, value)  # frozen: set once, here

    @classmethod
    def argument_names(cls) -> list[str]:
        """The environment's keyword arguments, in order."""
        return [f.name for f in fields(cls) if f.init and f.metadata.get("kwarg", True)]

    @classmethod
    def from_kwargs(cls: type[_Settings], kwargs: Mapping[str, Any], version: int = 2) -> _Settings:
        """The settings from an environment's keyword arguments (missing ones take the defaults).

        Parameters
        ----------
        kwargs : mapping
            Argument name to value, as given to ``gym.make`` or the environment class.
        version : int
            The environment's version (its plant preset and suites): 1, 2 or 3.

        Returns
        -------
        EnvSettings
            An instance of ``cls``, validated.

        Raises
        ------
        ConfigError
            For an unknown argument (naming it and listing the known ones) or an invalid value.
        """
        names = cls.argument_names()
        unknown = sorted(set(kwargs) - set(names), key=str)
        if unknown:
            raise ConfigError(f"unknown argument(s) {unknown}; the environment takes {names}")
        return cls(**kwargs, version=version)

    @property
    def servo_steps(self) -> int:
        """Plant steps per agent step: the plant's servo periods per control period (1 without a servo period)."""
        return self.episode.plant.servo_steps

    def task_batch(self, n: int) -> TaskBatch:
        """A :class:`~ddhls_gym.envs.core.TaskBatch` of ``n`` tasks on the configured plant.

        Parameters
        ----------
        n : int
            Number of environments.

        Returns
        -------
        TaskBatch
        """
        episode = self.episode
        return TaskBatch(n, episode.drive_mode, episode.plant, self.task_limits, self.reward_weights,
                         settle_s=self.settle_s, version=self.version)


@dataclass(frozen=True)
class ResidualEnvSettings(EnvSettings):
    """Validated keyword arguments of ``ddhls_gym/DDHLSResidual-v2`` and ``-v1``: the base env's and the residual's.

    The added fields, with their defaults, are documented in
    :class:`~ddhls_gym.envs.residual.env.DDHLSResidualEnv`; ``residual_scale``, ``residual_rate_weight`` and
    ``base_warmup_s`` are stored as floats, ``residual_harmonics`` as a tuple, ``bias_action`` as a
    :class:`~ddhls_gym.envs.residual.bias.BiasAction` (or None). ``aaca_params`` and ``aaca_gains``
    are checked when :meth:`base_controllers` builds the controllers.

    Raises
    ------
    ConfigError
        On construction, naming the first invalid argument.
    """

    residual_scale: float = DEFAULT_RESIDUAL_SCALE
    aaca_params: str | Path | Mapping[str, Any] | PlantParams | None = None
    aaca_gains: Mapping[str, Any] | None = None
    residual_rate_weight: float = DEFAULT_RESIDUAL_RATE_WEIGHT
    base_warmup_s: float = 0.0
    observe_bias_speed: bool = False
    observe_error_memory: bool = False
    relative_reward: bool = False
    residual_action: str = "torque"
    residual_harmonics: tuple[str, ...] | list[str] = HARMONIC_KINDS
    harmonic_gate: bool = False
    bias_action: Mapping[str, float] | BiasAction | None = None
    base_controller: str = BASE_CONTROLLER

    def __post_init__(self) -> None:
        super().__post_init__()
        bias = self.bias_action  # None: off; a mapping: BiasAction's fields (unknown keys raise ConfigError)
        if bias is not None and not isinstance(bias, BiasAction):
            bias = _overrides(BiasAction, bias, "bias_action")
        if bias is not None:
            if self.episode.drive_mode != "dual":
                raise ConfigError("bias_action: the single drive has no bias speed; use drive_mode='dual'")
            if self.observe_bias_speed is not True:
                raise ConfigError("bias_action: set observe_bias_speed=True as well (the agent must see the bias "
                                  "speed it sets)")
        object.__setattr__(self, "bias_action", bias)
        check_base_controller(self.base_controller)
        for name in ("observe_bias_speed", "observe_error_memory", "relative_reward", "harmonic_gate"):
            if not isinstance(getattr(self, name), bool):
                raise ConfigError(f"{name} = {getattr(self, name)!r}: must be True or False")
        if not isinstance(self.residual_action, str) or self.residual_action not in RESIDUAL_ACTIONS:
            raise ConfigError(f"residual_action = {self.residual_action!r}: must be one of {list(RESIDUAL_ACTIONS)}")
        kinds = self.residual_harmonics
        if (not isinstance(kinds, (tuple, list)) or not kinds
                or any(not isinstance(k, str) or k not in HARMONIC_KINDS for k in kinds)
                or len(set(kinds)) != len(kinds)):
            raise ConfigError(f"residual_harmonics = {kinds!r}: must be a non-empty list of distinct names from "
                              f"{list(HARMONIC_KINDS)}")
        object.__setattr__(self, "residual_harmonics", tuple(kinds))
        if self.harmonic_gate and self.residual_action != "harmonic_phased":
            raise ConfigError(f"harmonic_gate = True: the noise gate weights the loop-phased law; set "
                              f"residual_action='harmonic_phased' (got {self.residual_action!r})")
        checked = {"residual_scale": check_residual_scale(self.residual_scale),
                   "residual_rate_weight": check_weight(self.residual_rate_weight, "residual_rate_weight"),
                   "base_warmup_s": check_warmup(self.base_warmup_s, self.episode_s)}
        for name, value in checked.items():
            object.__setattr__(self, name, value)  # frozen: set once, here
        self.check_agent_steps()

    def check_agent_steps(self, prepared: EpisodeOptions | None = None) -> None:
        """Refuse an episode that is not a whole number of agent steps (a plant with a servo period).

        One agent step is :attr:`servo_steps` plant steps, and an episode ends at the agent step on which its
        reference ends; the env's configured episode (``prepared`` None) or a reset's prepared options must
        therefore last a multiple of ``servo_steps`` plant steps.

        Raises
        ------
        ConfigError
            Naming the argument that sets the episode's length: ``episode_s``, ``task`` or ``reference``.
        """
        n = self.servo_steps
        if n == 1:
            return
        if prepared is None:
            prepared = prepare_options(self.episode, None)
        plant = self.episode.plant
        dt = plant.plant_period_s
        reference = prepared.reference
        if reference is None:  # the random task: its references last episode_s
            duration, key = self.episode.episode_s, f"episode_s = {self.episode.episode_s!r}"
            steps = max(1, round(duration / dt))
        else:
            duration, steps = reference.duration_s, episode_steps(reference, dt)
            key = f"task = {prepared.case.name!r}" if prepared.case is not None else "reference"
        if steps % n:
            raise ConfigError(f"{key}: the episode ({duration:g} s) is {steps} servo periods of {dt:g} s, not a whole "
                              f"number of agent steps of {n} servo periods (control_period_s = "
                              f"{plant.integrator.control_period_s:g} s)")

    def base_controllers(self, n: int, control_period_s: float, plain: bool = False) -> BaseControllers:
        """The base controllers of ``n`` environments: ``base_controller`` on ``aaca_params`` or the plant.

        Parameters
        ----------
        n : int
            Number of environments.
        control_period_s : float
            The base controllers' period [s]: the environments' plant step (the servo period, or the control
            period without one).
        plain : bool
            Only the controllers, for a run of the base alone: no optional observation entries and a torque
            residual (their state does not change the base's commands).

        Returns
        -------
        BaseControllers

        Raises
        ------
        ConfigError
            For invalid ``aaca_params`` or ``aaca_gains``.
        """
        params = self.episode.plant if self.aaca_params is None else self.aaca_params
        if self.aaca_params is not None and self.version != 1:  # a file or mapping is read onto the env's preset
            params = env_plant(self.aaca_params, self.version)
        if plain:
            return BaseControllers(n, self.episode.drive_mode, params, self.aaca_gains, control_period_s,
                                   base_controller=self.base_controller)
        return BaseControllers(n, self.episode.drive_mode, params, self.aaca_gains, control_period_s,
                               base_controller=self.base_controller,
                               observe_bias_speed=self.observe_bias_speed,
                               observe_error_memory=self.observe_error_memory,
                               residual_action=self.residual_action, residual_scale=self.residual_scale,
                               residual_harmonics=self.residual_harmonics, harmonic_gate=self.harmonic_gate,
                               bias_action=self.bias_action is not None)
