"""The measurement interface of ACRFIM: what an experimenter can do to the machine and read from it.

The identification sees the machine only through a :class:`MeasurementRig`: it sets the operating
conditions an experimenter controls (room temperature, oil temperature at the start, a payload on the
table, an axial loading force it applies itself), applies normalised torque commands and reads the
sensors (:class:`Readings`: two motor encoders, the linear grating, two oil thermometers, the two
motor torque readouts). :class:`SimulatedRig` implements it on the simulated plant; it never hands
out the plant's parameters or any diagnostic output (true friction, bristle states, speeds).

:class:`MachineData` is the rest of what the experimenter knows without identifying it: datasheet and
drawing values (lead, peak torques, cogging harmonic, encoder resolution, nominal inertias and mass)
and the conventions of the friction model (reference temperatures, reference loads, Stribeck shape).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from ddhls_gym.errors import ConfigError
from ddhls_gym.physics import layout as L
from ddhls_gym.physics.params import PlantParams
from ddhls_gym.physics.plant import Plant

__all__ = ["Condition", "MachineData", "MeasurementRig", "Readings", "SimulatedRig"]


@dataclass(frozen=True)
class Condition:
    """Operating condition of one run, set by the experimenter before the run starts.

    Attributes
    ----------
    room_c : float
        Room temperature [°C]; the machine is soaked at it, so the rolling components start at it.
    oil_c : float or None
        Oil temperature at the start [°C] (oil conditioning unit); ``None``: the room temperature.
    payload_n : float
        Weight of an extra payload on the table [N] (raises the guide's normal load).
    """

    room_c: float = 20.0
    oil_c: float | None = None
    payload_n: float = 0.0

    def __post_init__(self) -> None:
        for name in ("room_c", "payload_n"):
            value = getattr(self, name)
            if not isinstance(value, (int, float)) or not math.isfinite(value):
                raise ConfigError(f"Condition.{name} = {value!r}: must be a finite number")
        if self.oil_c is not None and (not isinstance(self.oil_c, (int, float)) or not math.isfinite(self.oil_c)):
            raise ConfigError(f"Condition.oil_c = {self.oil_c!r}: must be a finite number or None")
        if self.payload_n < 0:
            raise ConfigError(f"Condition.payload_n = {self.payload_n!r}: must be >= 0")

    @property
    def oil_start_c(self) -> float:
        """Oil temperature at the start [°C]."""
        return self.room_c if self.oil_c is None else float(self.oil_c)


@dataclass(frozen=True)
class Readings:
    """Sensor readings of every plant of a batch after one control period (arrays of shape (n,))."""

    encoder_screw_rad: np.ndarray
    encoder_nut_rad: np.ndarray
    grating_m: np.ndarray
    temp_thread_film_c: np.ndarray
    temp_nut_bearings_c: np.ndarray
    torque_screw_n_m: np.ndarray
    torque_nut_n_m: np.ndarray


class MeasurementRig(Protocol):
    """What the identification may do to the machine (the only object the experiments receive)."""

    @property
    def dt(self) -> float:
        """Control period [s]."""
        ...

    def start(self, conditions: Sequence[Condition], noise_keys: Sequence[int]) -> None:
        """Bring ``len(conditions)`` machines to rest at their conditions (one run each)."""
        ...

    def step(self, commands: np.ndarray, table_force_n: np.ndarray) -> Readings:
        """Apply normalised torque commands (n, 2) and a known axial table force (n,) for one period."""
        ...


@dataclass(frozen=True)
class MachineData:
    """Datasheet, drawing and model-convention values the identification may use (nothing it identifies).

    Lead, peak torques and current-loop time constants of the drives, the cogging harmonic (slot count),
    nominal inertias and table mass (drawings; used for controller gains and as known terms), the
    control period, and the model's conventions (friction and oil reference temperatures, reference
    loads, Stribeck shape exponent).

    Built from a parameter set by :meth:`from_params`, which copies only these fields; the friction,
    viscosity and dynamic parameters are never part of it.
    """

    lead_ratio_m_rad: float
    peak_torque_n_m: tuple[float, float]
    current_loop_time_constant_s: tuple[float, float]
    cogging_periods_per_rev: tuple[int, int]
    screw_inertia_kg_m2: float
    nut_inertia_kg_m2: float
    table_mass_kg: float
    oil_reference_temperature_c: float
    friction_reference_temperature_c: tuple[float, float, float]
    nominal_load_n: tuple[float, float, float]
    stribeck_exponent: tuple[float, float, float]
    control_period_s: float

    @property
    def guide_normal_load_n(self) -> float:
        """Weight of the table on the guide without payload [N]."""
        return self.table_mass_kg * L.GRAVITY

    @classmethod
    def from_params(cls, params: PlantParams) -> MachineData:
        """Copy the datasheet/convention fields of ``params`` (friction values are not read)."""
        comps = (params.screw_bearings, params.guide, params.nut_rolling)
        tr = params.transmission
        return cls(
            lead_ratio_m_rad=params.lead_ratio,
            peak_torque_n_m=(params.screw_motor.peak_torque_n_m, params.nut_motor.peak_torque_n_m),
            current_loop_time_constant_s=(params.screw_motor.current_loop_time_constant_s,
                                          params.nut_motor.current_loop_time_constant_s),
            cogging_periods_per_rev=(params.screw_motor.cogging_periods_per_rev,
                                     params.nut_motor.cogging_periods_per_rev),
            screw_inertia_kg_m2=tr.screw_inertia_kg_m2,
            nut_inertia_kg_m2=tr.nut_inertia_kg_m2,
            table_mass_kg=tr.table_mass_kg,
            oil_reference_temperature_c=params.oil.reference_temperature_c,
            friction_reference_temperature_c=tuple(c.reference_temperature_c for c in comps),  # type: ignore[arg-type]
            nominal_load_n=tuple(c.nominal_load_n for c in comps),  # type: ignore[arg-type]
            stribeck_exponent=tuple(c.stribeck_exponent for c in comps),  # type: ignore[arg-type]
            control_period_s=params.plant_period_s,
        )


_SENSOR_COLUMNS = (L.O_ENC_S, L.O_ENC_N, L.O_GRATING, L.O_TEMP_NUT, L.O_TEMP_HB, L.O_TORQUE_S, L.O_TORQUE_N)


class SimulatedRig:
    """:class:`MeasurementRig` on the simulated plant, dual drive.

    Parameters
    ----------
    params : PlantParams
        The simulated machine. Kept private: the rig exposes sensor readings only.
    plant_hook : callable, optional
        Called with every freshly built and reset :class:`~ddhls_gym.physics.Plant` (tests use it to
        poison the plant's parameter attributes).
    """

    def __init__(self, params: PlantParams, plant_hook: Callable[[Plant], None] | None = None) -> None:
        if not isinstance(params, PlantParams):
            raise ConfigError(f"params: expected PlantParams, got {type(params).__name__}")
        self.__params = params
        self.__hook = plant_hook
        self.__plant: Plant | None = None
        self.__dt = params.plant_period_s
        self.plant_steps = 0  # plant-periods simulated (a cost counter, not a measurement)

    @property
    def dt(self) -> float:
        """Control period [s]."""
        return self.__dt

    def start(self, conditions: Sequence[Condition], noise_keys: Sequence[int]) -> None:
        """Build one plant per condition at rest, soaked at the room temperature, oil at its start value."""
        conditions = list(conditions)
        if not conditions or len(noise_keys) != len(conditions):
            raise ConfigError("start: need one noise key per condition and at least one condition")
        base = self.__params
        plist = [base.replace(**{"disturbances.ambient_temperature_c": c.room_c,
                                 "disturbances.extra_normal_load_n": c.payload_n}) for c in conditions]
        plant = Plant(plist, drive_mode="dual")
        room = np.array([c.room_c for c in conditions])
        plant.reset(oil_temperature_c=room, noise_key=np.asarray(noise_keys, dtype=np.uint64))
        oil = np.array([c.oil_start_c for c in conditions])
        for col in (L.S_T_NUT, L.S_T_HB, L.S_T_IN):  # the conditioning unit brought the oil to oil_c
            plant.state[:, col] = oil
        if self.__hook is not None:
            self.__hook(plant)
        self.__plant = plant

    def step(self, commands: np.ndarray, table_force_n: np.ndarray) -> Readings:
        """One control period; returns the sensor readings only."""
        if self.__plant is None:
            raise ConfigError("step: call start() first")
        out = self.__plant.step(commands, table_force_n)
        self.plant_steps += self.__plant.n
        cols = [out[:, c].copy() for c in _SENSOR_COLUMNS]
        return Readings(*cols)
