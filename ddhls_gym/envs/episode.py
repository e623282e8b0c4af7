"""What one episode runs on: reference, plant, bias, and the seeded draws that choose them.

Both the single and the vector environment call :func:`draw_episode` with the episode's own
generator (``env.np_random``; sub-environment i of a vector env is seeded ``seed + i``), so a vector
env reproduces N single envs exactly. Draw order: task (random reference), randomisation, noise key.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from ddhls_gym.envs.draws import integer_below
from ddhls_gym.envs.randomization import sample_randomization, validate_spec
from ddhls_gym.envs.tasks import bias_speed, check_episode_length, draw_random_reference
from ddhls_gym.errors import ConfigError
from ddhls_gym.physics.bias_schedule import check_schedule, pack_schedule
from ddhls_gym.physics.config import plant_params_from
from ddhls_gym.physics.layout import DRIVE_MODES
from ddhls_gym.physics.params import PlantParams
from ddhls_gym.physics.presets import plant_preset
from ddhls_gym.references import CsvReference, Reference, reference_from_mapping
from ddhls_gym.suites import get_case

__all__ = ["RESET_OPTIONS", "Episode", "EpisodeConfig", "draw_episode"]

RESET_OPTIONS = ("reference", "plant", "task", "oil_temperature_c")
_NO_OPTIONS: Mapping[str, Any] = {}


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
        raise ConfigError(f"{key} = {value!r}: must be a temperature in [-20, 100] °C or None")
    return float(value)


#: Environment version -> the plant preset its ``plant`` argument is read onto.
PLANT_PRESET_OF = {1: "v1", 2: "v2"}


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
        if drive_mode not in DRIVE_MODES:
            raise ConfigError(f"drive_mode = {drive_mode!r}: must be one of {list(DRIVE_MODES)}")
        if bias_rad_s is not None and not (isinstance(bias_rad_s, (int, float)) and math.isfinite(bias_rad_s)
                                           and 0 < bias_rad_s <= 300):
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
            if not (isinstance(control_period_s, (int, float)) and math.isfinite(control_period_s)):
                raise ConfigError(f"control_period_s = {control_period_s!r}: must be a number of seconds")
            base = params.integrator
            sub = max(1, round(base.substeps * control_period_s / base.control_period_s))
            params = params.replace(**{"integrator.control_period_s": float(control_period_s),
                                       "integrator.substeps": sub})
        return cls(task=_check_task(task, version), reference=None if reference is None else _reference_from(reference),
                   plant=params, drive_mode=drive_mode, randomize=spec,
                   bias_rad_s=None if bias_rad_s is None else float(bias_rad_s), episode_s=float(episode_s),
                   oil_temperature_c=_check_temperature(oil_temperature_c, "oil_temperature_c"), version=version,
                   bias_schedule=bias_schedule)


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


def draw_episode(config: EpisodeConfig, rng: np.random.Generator, options: Mapping[str, Any] | None) -> Episode:
    """Choose the episode's reference and plant from ``config``, ``options`` and ``rng``."""
    options = dict(options) if options else _NO_OPTIONS
    unknown = sorted(set(options) - set(RESET_OPTIONS)) if options else None
    if unknown:
        raise ConfigError(f"reset options: unknown key(s) {unknown}; allowed: {list(RESET_OPTIONS)}")
    case = None
    if options.get("reference") is not None:
        reference = _reference_from(options["reference"])
    else:
        task = _check_task(options["task"], config.version) if options.get("task") is not None else (
            None if config.reference is not None else config.task)
        if task is None:
            reference = config.reference
        elif task == "random":
            reference = draw_random_reference(rng, config.episode_s)
        else:
            case = get_case(task, config.version)
            reference = reference_from_mapping(case.reference)
    params = config.plant
    if options.get("plant") is not None:
        params = env_plant(options["plant"], config.version)
    if case is not None and case.plant:
        params = PlantParams.from_mapping(case.plant, base=params)  # the case's plant condition
    integrator = config.plant.integrator
    if params is not config.plant and (params.integrator.control_period_s, params.integrator.substeps) != (
            integrator.control_period_s, integrator.substeps):
        params = params.replace(**{"integrator.control_period_s": integrator.control_period_s,
                                   "integrator.substeps": integrator.substeps})
    extras: dict[str, float] = {"table_force_n": case.table_force_n} if case is not None else {}
    if config.randomize:
        params, drawn = sample_randomization(config.randomize, params, rng)
        extras.update(drawn)
    noise_key = integer_below(rng, 2**63 - 1)  # = int(rng.integers(0, 2**63 - 1))
    if "oil_temperature_c" in options:
        temp = _check_temperature(options["oil_temperature_c"], "oil_temperature_c")
    elif case is not None and case.oil_temperature_c is not None:
        temp = _check_temperature(case.oil_temperature_c, "oil_temperature_c")
    else:
        temp = config.oil_temperature_c  # (checked when the environment was built)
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
