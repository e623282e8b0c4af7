"""What one episode runs on: reference, plant, bias, and the seeded draws that choose them.

Both the single and the vector environment call :func:`draw_episode` with the episode's own
generator (``env.np_random``; sub-environment i of a vector env is seeded ``seed + i``), so a vector
env reproduces N single envs exactly. Draw order: task (random reference), randomisation, noise key.

A reset's options are checked by :func:`prepare_options` first, without the generator: the
environments call it before they reseed, so a reset refused for a bad option leaves the
environment (its generator included) exactly as it was.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from ddhls_gym.envs.draws import integer_below
from ddhls_gym.envs.randomization import check_spec_ranges, sample_randomization, validate_spec
from ddhls_gym.envs.tasks import bias_speed, check_episode_length, draw_random_reference
from ddhls_gym.errors import ConfigError
from ddhls_gym.physics.bias_schedule import check_schedule, pack_schedule
from ddhls_gym.physics.config import plant_params_from
from ddhls_gym.physics.layout import DRIVE_MODES
from ddhls_gym.physics.params import PlantParams, check_parameter, real_number, show_value
from ddhls_gym.physics.presets import plant_preset
from ddhls_gym.task.references import CsvReference, Reference, reference_from_mapping
from ddhls_gym.task.suites import get_case

__all__ = ["MAX_EPISODE_STEPS", "RESET_OPTIONS", "Episode", "EpisodeConfig", "EpisodeOptions", "check_seed",
           "draw_episode", "prepare_options"]

RESET_OPTIONS = ("reference", "plant", "task", "oil_temperature_c", "plant_overrides")
_NO_OPTIONS: Mapping[str, Any] = {}
#: Most control periods of an episode: an hour at the default 1 ms period. An environment keeps a page of
#: 32 bytes per period for the whole episode (115 MB per sub-environment at the limit).
MAX_EPISODE_STEPS = 3_600_000


def check_seed(seed: Any, key: str = "seed") -> int | None:
    """A reset's generator seed: None or a non-negative integer (a numpy integer is converted).

    Raises
    ------
    ConfigError
        Naming ``key``: a boolean, a float, a string or a negative integer.
    """
    if seed is None:
        return None
    if isinstance(seed, (bool, np.bool_)) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ConfigError(f"{key} = {show_value(seed)}: must be None or a non-negative integer")
    return int(seed)


def _check_steps(reference: Reference, dt: float, key: str) -> None:
    """Refuse an episode of more than :data:`MAX_EPISODE_STEPS` plant steps (its page would not fit)."""
    steps = reference.duration_s / dt
    if steps > MAX_EPISODE_STEPS + 0.5:
        raise ConfigError(f"{key}: {reference.duration_s:g} s at the plant step {dt:g} s is {steps:.4g} steps; "
                          f"an episode has at most {MAX_EPISODE_STEPS} (an hour at 1 ms: the environment keeps every "
                          "period's reference and error)")


def _reference_from(spec: Any) -> Reference:
    if isinstance(spec, Reference):
        return spec
    if isinstance(spec, (str, Path)):
        return CsvReference(str(spec))
    if isinstance(spec, Mapping):
        return reference_from_mapping(spec)
    raise ConfigError(f"reference: expected a CSV path, a mapping or a Reference, got {type(spec).__name__}")


def _check_task(task: Any, version: int) -> str:
    if not isinstance(task, str):
        raise ConfigError(f"task = {task!r}: expected 'random' or a case name")
    if task != "random":
        get_case(task, version)  # raises ConfigError naming an unknown case
    return task


def _check_temperature(value: Any, key: str) -> float | None:
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not (-20.0 <= value <= 100.0):
        raise ConfigError(f"{key} = {show_value(value)}: must be a temperature in [-20, 100] °C or None")
    return float(value)


#: Environment version -> the plant preset its ``plant`` argument is read onto.
PLANT_PRESET_OF = {1: "v1", 2: "v2", 3: "v3"}


def env_plant(spec: Any, version: int) -> PlantParams:
    """The plant of environment version ``version`` from its ``plant`` argument (read onto the version's preset)."""
    params = plant_params_from(spec, base=plant_preset(PLANT_PRESET_OF[version]))
    return _v1_plant(params) if version == 1 else params


def _v1_plant(params: PlantParams) -> PlantParams:
    """``params`` if ``DDHLS-v1``'s plant model runs it: the rigid drive train without computation delay."""
    if params.drivetrain.model != "rigid":
        raise ConfigError(f"drivetrain.model = {params.drivetrain.model!r}: this environment runs the rigid drive "
                          "train; the compliant one runs in DDHLS-v2")
    if params.drivetrain.thermal_growth:
        raise ConfigError("drivetrain.thermal_growth = true: this environment's table position is p φ (no growth); "
                          "the growth runs in DDHLS-v2")
    if params.integrator.computation_delay_periods != 0:
        raise ConfigError(f"integrator.computation_delay_periods = {params.integrator.computation_delay_periods}: "
                          "this environment applies each action in the period it is computed for (0); "
                          "DDHLS-v2 models the delay")
    return params


@dataclass(frozen=True)
class EpisodeConfig:
    """Validated constructor arguments of an environment."""

    task: str
    reference: Reference | None
    plant: PlantParams
    drive_mode: str
    randomize: Mapping[str, tuple[str, float, float]] | None
    bias_rad_s: float | None
    episode_s: float
    oil_temperature_c: float | None
    version: int = 2
    bias_schedule: tuple[tuple[float, float], ...] | None = None

    @classmethod
    def build(cls, *, task: str, reference: Any, plant: Any, drive_mode: str, randomize: Any,
              bias_rad_s: float | None, episode_s: float, oil_temperature_c: float | None,
              control_period_s: float | None = None, version: int = 2,
              bias_schedule: Any = None) -> EpisodeConfig:
        """Validate every argument; raise `ConfigError` naming the bad one.

        ``control_period_s`` overrides the plant's control period and scales its sub-steps so the
        physics step stays that of the default (1 ms / 8). ``version`` is the environment's: its plant
        preset and its suites.
        """
        if not isinstance(drive_mode, str) or drive_mode not in DRIVE_MODES:
            raise ConfigError(f"drive_mode = {show_value(drive_mode)}: must be one of {list(DRIVE_MODES)}")
        if bias_rad_s is not None:
            bias = real_number(bias_rad_s, "bias_rad_s", " (rad/s) or None")
            if not 0 < bias <= 300:
                raise ConfigError(f"bias_rad_s = {bias_rad_s!r}: must be in (0, 300] rad/s or None")
        if bias_schedule is not None:
            if bias_rad_s is not None:
                raise ConfigError("bias_rad_s and bias_schedule: give one of them (the schedule starts at its "
                                  "first knot's speed)")
            bias_schedule = check_schedule(bias_schedule)
        episode_s = check_episode_length(episode_s)
        spec = None if randomize is False or randomize is None else validate_spec(randomize, version)
        params = env_plant(plant, version)
        if control_period_s is not None:
            period = real_number(control_period_s, "control_period_s", " (s)")
            check_parameter("integrator.control_period_s", period)  # its range, before the sub-steps scale with it
            base = params.integrator
            if params.drive.servo_period_s > 0.0:  # the agent's period alone: the plant keeps its servo step
                params = params.replace(**{"integrator.control_period_s": period})
            else:
                sub = max(1, round(base.substeps * period / base.control_period_s))
                params = params.replace(**{"integrator.control_period_s": period, "integrator.substeps": sub})
        if spec is not None:
            check_spec_ranges(spec, params)
        config = cls(task=_check_task(task, version),
                     reference=None if reference is None else _reference_from(reference), plant=params,
                     drive_mode=drive_mode, randomize=spec,
                     bias_rad_s=None if bias_rad_s is None else float(bias_rad_s), episode_s=float(episode_s),
                     oil_temperature_c=_check_temperature(oil_temperature_c, "oil_temperature_c"), version=version,
                     bias_schedule=bias_schedule)
        dt = params.plant_period_s
        if config.reference is not None:
            _check_steps(config.reference, dt, "reference")
        elif config.task == "random" and episode_s / dt > MAX_EPISODE_STEPS + 0.5:
            raise ConfigError(f"episode_s = {episode_s!r}: at the plant step {dt:g} s that is "
                              f"{episode_s / dt:.4g} steps; an episode has at most {MAX_EPISODE_STEPS}")
        return config


class Episode(NamedTuple):
    """The draws of one episode (immutable; a named tuple, which is cheaper to build at every reset)."""

    reference: Reference
    params: PlantParams
    bias_rad_s: float
    table_force_n: float
    noise_key: int
    oil_temperature_c: float | None
    #: The bias speed's knots ``((0, ω0), (t1, ω1), ...)`` when it changes during the run, else None.
    bias_schedule: tuple[tuple[float, float], ...] | None = None

    @property
    def packed_schedule(self) -> np.ndarray | None:
        """The bias schedule packed for the compiled code (``physics.bias_schedule``), or None."""
        return None if self.bias_schedule is None else pack_schedule(self.bias_schedule)


class EpisodeOptions(NamedTuple):
    """A reset's options, checked and resolved (:func:`prepare_options`): everything but the seeded draws."""

    #: The episode's reference, or None to draw one of the training distribution.
    reference: Reference | None
    #: The benchmark case (its table force, temperature and bias), or None.
    case: Any
    #: The plant before the randomisation: the env's, the option's, with the case's condition.
    params: PlantParams
    #: The oil temperature at the start [°C] (None: the plant's ambient).
    oil_temperature_c: float | None


def prepare_options(config: EpisodeConfig, options: Any) -> EpisodeOptions:
    """Check and resolve a reset's ``options`` without touching any generator.

    Parameters
    ----------
    config : EpisodeConfig
        The environment's validated arguments.
    options : mapping or None
        ``reset(options=...)``: keys from :data:`RESET_OPTIONS`.

    Returns
    -------
    EpisodeOptions

    Raises
    ------
    ConfigError
        ``options`` is not a mapping, has an unknown key, or a value is invalid (naming the key); also a
        reference longer than :data:`MAX_EPISODE_STEPS` control periods.
    """
    if options is None:
        options = _NO_OPTIONS
    elif not isinstance(options, Mapping):
        raise ConfigError(f"reset options = {show_value(options)}: expected a mapping (dict) with keys from "
                          f"{list(RESET_OPTIONS)}, or None")
    elif options:
        unknown = [k for k in options if not isinstance(k, str) or k not in RESET_OPTIONS]
        if unknown:
            raise ConfigError(f"reset options: unknown key(s) {sorted(unknown, key=str)}; allowed: "
                              f"{list(RESET_OPTIONS)}")
    case = None
    reference: Reference | None
    if options.get("reference") is not None:
        reference = _reference_from(options["reference"])
    else:
        task = _check_task(options["task"], config.version) if options.get("task") is not None else (
            None if config.reference is not None else config.task)
        if task is None:
            reference = config.reference
        elif task == "random":
            reference = None  # drawn from the generator
        else:
            case = get_case(task, config.version)
            reference = reference_from_mapping(case.reference)
    params = config.plant
    if options.get("plant") is not None:
        params = env_plant(options["plant"], config.version)
    if case is not None and case.plant:
        params = PlantParams.from_mapping(case.plant, base=params)  # the case's plant condition
    if options.get("plant_overrides") is not None:  # dotted keys over the case's condition (a case's bound)
        overrides = options["plant_overrides"]
        if not isinstance(overrides, Mapping):
            raise ConfigError(f"reset options: plant_overrides = {show_value(overrides)}: expected a mapping of "
                              "dotted plant keys ('screw_motor.cogging_amplitude_n_m') to values")
        if overrides:
            try:
                params = params.replace(**dict(overrides))
            except ConfigError as exc:
                raise ConfigError(f"reset options: plant_overrides: {exc}") from None
    integrator = config.plant.integrator
    if params is not config.plant and (params.integrator.control_period_s, params.integrator.substeps) != (
            integrator.control_period_s, integrator.substeps):
        params = params.replace(**{"integrator.control_period_s": integrator.control_period_s,
                                   "integrator.substeps": integrator.substeps})
    if reference is not None and reference is not config.reference:
        _check_steps(reference, params.plant_period_s, "reference")
    if "oil_temperature_c" in options:
        temp = _check_temperature(options["oil_temperature_c"], "oil_temperature_c")
    elif case is not None and case.oil_temperature_c is not None:
        temp = _check_temperature(case.oil_temperature_c, "oil_temperature_c")
    else:
        temp = config.oil_temperature_c  # (checked when the environment was built)
    return EpisodeOptions(reference, case, params, temp)


def draw_episode(config: EpisodeConfig, rng: np.random.Generator,
                 options: EpisodeOptions | Mapping[str, Any] | None) -> Episode:
    """Choose the episode's reference and plant from ``config``, ``options`` and ``rng``.

    ``options`` is a reset's options, or those already checked by :func:`prepare_options` (which a raw
    mapping goes through first, so no option is checked after the generator has been drawn from).
    """
    prepared = options if isinstance(options, EpisodeOptions) else prepare_options(config, options)
    reference, case, params, temp = prepared
    if reference is None:
        reference = draw_random_reference(rng, config.episode_s)
    extras: dict[str, float] = {"table_force_n": case.table_force_n} if case is not None else {}
    if config.randomize:
        params, drawn = sample_randomization(config.randomize, params, rng)
        extras.update(drawn)
    noise_key = integer_below(rng, 2**63 - 1)  # = int(rng.integers(0, 2**63 - 1))
    # the env's argument (a speed or a schedule), else the case's, else a randomised one, else the rule
    bias, schedule = config.bias_rad_s, config.bias_schedule
    if bias is None and schedule is None and case is not None:
        bias, schedule = case.bias_rad_s, case.bias_schedule
    if schedule is not None:
        bias = schedule[0][1]
    if bias is None:
        bias = bias_speed(reference, params.lead_ratio)
        if "bias_rad_s" in extras:  # never below the rule: neither shaft may reverse
            bias = max(bias, extras["bias_rad_s"])
    # positional, in the fields' order (reference, params, bias, table force, noise key, oil temperature, schedule)
    return Episode(reference, params, bias, float(extras.get("table_force_n", 0.0)), noise_key, temp, schedule)
