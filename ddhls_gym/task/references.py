"""Table reference trajectories x_d(t) with analytic velocity and acceleration (SI units).

Every reference has ``duration_s`` and a vectorised ``evaluate(t) -> (x, v, a)``; ``sample(dt, n)``
returns the arrays at ``t = k·dt``, k = 0..n−1, which is what the environments use. All start at
x = 0 at rest and blend in smoothly, so a controller starting at rest is not kicked.

Kinds
-----
``ConstantFeed``   constant feed after a half-cosine acceleration pulse.
``SCurve``         point-to-point move with a trapezoidal velocity profile and cosine-blended corners.
``Sinusoid``       ``x = A (1 − cos ωt)`` (velocity reverses every half period), faded in.
``Triangle``       constant-speed back-and-forth with half-sine velocity reversals.
``Staircase``      micro-steps of a given height and dwell, each a smooth (cycloidal) rise.
``CsvReference``   a user file ``time_s,position_m``, resampled by linear interpolation of position
                   (velocity and acceleration by differences of the resampled samples).

Admissible values
-----------------
Every field is a finite number (not a boolean or a string). A reference lasts at most
:data:`MAX_DURATION_S` (the longest episode; an environment holds a page of samples for the whole
episode); positions stay within :data:`MAX_POSITION_M`, speeds within :data:`MAX_SPEED_M_S`,
frequencies within :data:`MAX_FREQUENCY_HZ`; a ramp, blend, rise or dwell that is not zero lasts at
least :data:`MIN_TIME_S`. A CSV file has at most :data:`MAX_CSV_ROWS` samples, at least
:data:`MIN_CSV_DURATION_S` of them in time, and samples at least :data:`MIN_TIME_S` apart. Anything
else raises `ConfigError` naming the field, or the file and line.
"""

from __future__ import annotations

import csv
import dataclasses
import math
import struct
from collections.abc import Mapping
from dataclasses import asdict, dataclass
from functools import cached_property
from pathlib import Path
from typing import Any, ClassVar, TypeVar

import numpy as np

from ddhls_gym.errors import ConfigError
from ddhls_gym.physics.params import real_number, show_value
from ddhls_gym.task.metrics import SETTLE_S
from ddhls_gym.task.reference_kernel import (
    CONSTANT,
    N_COEFFICIENTS,
    SCURVE,
    SINUSOID,
    STAIRCASE,
    TRIANGLE,
    evaluate_points,
)

__all__ = [
    "MAX_CSV_ROWS",
    "MAX_DURATION_S",
    "MAX_FREQUENCY_HZ",
    "MAX_POSITION_M",
    "MAX_SPEED_M_S",
    "MIN_CSV_DURATION_S",
    "MIN_TIME_S",
    "REFERENCE_KINDS",
    "ConstantFeed",
    "CsvReference",
    "Reference",
    "SCurve",
    "Sinusoid",
    "Staircase",
    "Triangle",
    "reference_from_mapping",
]

ArrayOrFloat = Any
_R = TypeVar("_R", bound="Reference")
_PACK_COEFFICIENTS = struct.Struct(f"={N_COEFFICIENTS}d")
_ZERO_COEFFICIENTS = (0.0,) * N_COEFFICIENTS
_COEFFICIENT_SHAPE = (N_COEFFICIENTS,)
_FLOAT64 = np.dtype(np.float64)

#: Longest reference [s]: an hour, the longest episode (``episode_s``). An environment keeps the whole
#: episode's samples (32 bytes per control period: 115 MB for an hour at 1 ms), so the duration bounds memory.
MAX_DURATION_S = 3600.0
#: Largest |position| [m]: longer than any feed axis (the environments' default travel limit is 50 mm).
MAX_POSITION_M = 10.0
#: Largest |speed| [m/s]: ten times the rapid traverse of the fastest feed drives.
MAX_SPEED_M_S = 10.0
#: Smallest speed [m/s] of a kind that divides by it (triangle, S-curve): a picometre per second.
MIN_SPEED_M_S = 1e-12
#: Largest frequency [Hz]: far above any feed drive's bandwidth (some hundred hertz) and its control rate.
MAX_FREQUENCY_HZ = 1e4
#: Shortest ramp, blend, rise, dwell or CSV sample spacing [s]: below any control period (at least 10 µs).
MIN_TIME_S = 1e-6
#: Most samples of a CSV file: an hour sampled every millisecond is 3.6 million rows. The environments
#: resample at their control period, so finer rows add memory and reading time, not information.
MAX_CSV_ROWS = 4_000_000
#: Time the metrics need after the settling window (``metrics.SETTLE_S``): 100 periods at 1 ms.
MIN_SCORED_S = 0.1
#: Shortest CSV reference [s]: the metrics start after the settling window, so a shorter file would be
#: scored on its last sample alone.
MIN_CSV_DURATION_S = SETTLE_S + MIN_SCORED_S


_POSITION_LIMIT = (0.0, MAX_POSITION_M, "longer than any feed axis")
_SPEED_LIMIT = (0.0, MAX_SPEED_M_S, "ten times the fastest feed drive's rapid traverse")
_DIVISOR_SPEED_LIMIT = (MIN_SPEED_M_S, MAX_SPEED_M_S, "a picometre per second to ten times the fastest rapid "
                        "traverse")
_FREQUENCY_LIMIT = (0.0, MAX_FREQUENCY_HZ, "far above any feed drive's bandwidth")
_TIME_LIMIT = (MIN_TIME_S, MAX_DURATION_S, "1 µs, below any control period, to the longest episode")


class Reference:
    """Base class of table references.

    The analytic kinds are evaluated by compiled code (``ddhls_gym.task.reference_kernel``) from the
    coefficient vector their ``_coefficients`` gives; a kind evaluated in Python overrides ``_eval``.
    """

    KIND: ClassVar[str] = ""
    #: The kind's code in ``ddhls_gym.task.reference_kernel`` (None: evaluated in Python).
    CODE: ClassVar[int | None] = None
    duration_s: float

    def evaluate(self, t: ArrayOrFloat) -> tuple[ArrayOrFloat, ArrayOrFloat, ArrayOrFloat]:
        """Return the reference position [m], velocity [m/s] and acceleration [m/s²] at time(s) ``t``."""
        tt = np.asarray(t, dtype=float)
        x, v, a = self._eval(np.clip(tt, 0.0, None))
        if tt.ndim == 0:
            return float(x), float(v), float(a)
        return x, v, a

    def _eval(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        times = np.ascontiguousarray(t, dtype=np.float64).ravel()
        out = np.empty((times.size, 3))
        evaluate_points(self.CODE, self.coefficients, times, out)
        return out[:, 0].reshape(t.shape), out[:, 1].reshape(t.shape), out[:, 2].reshape(t.shape)

    @cached_property
    def coefficients(self) -> np.ndarray:
        """The compiled kind's coefficient vector (``ddhls_gym.task.reference_kernel``)."""
        out = np.empty(N_COEFFICIENTS)
        self.write_coefficients(out)
        return out

    def write_coefficients(self, out: np.ndarray) -> None:
        """Write :attr:`coefficients` into ``out`` (contiguous float64, length ``N_COEFFICIENTS``), no array built.

        Raises ``ValueError`` for another shape or dtype (and numpy's for a non-contiguous ``out``).
        """
        if out.shape != _COEFFICIENT_SHAPE or (out.dtype is not _FLOAT64 and out.dtype != _FLOAT64):
            raise ValueError(f"out: expected a contiguous float64 array of shape ({N_COEFFICIENTS},), "
                             f"got {out.dtype} {out.shape}")
        values = self._coefficients()
        _PACK_COEFFICIENTS.pack_into(out, 0, *values, *_ZERO_COEFFICIENTS[len(values):])  # one C call, exact doubles

    def _coefficients(self) -> tuple[float, ...]:
        raise NotImplementedError

    def sample(self, dt: float, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Arrays of x, v, a at t = k·dt for k = 0..n−1 (time from the integer step count)."""
        return self.sample_range(dt, 0, n)

    def sample_range(self, dt: float, start: int, stop: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Rows ``start..stop−1`` of :meth:`sample`: x, v, a at t = k·dt for k = start..stop−1.

        The values are those of one ``sample`` of the whole range, element for element (each is a
        function of its own time only), so a trajectory can be sampled in pieces.
        """
        x, v, a = self._eval(np.arange(start, stop) * dt)
        return np.asarray(x, float), np.asarray(v, float), np.asarray(a, float)

    def speed_bound(self) -> float | None:
        """An upper bound of |v_d| [m/s] known without sampling, or ``None``."""
        return None

    def max_speed(self) -> float:
        """Largest |v_d| over the trajectory [m/s] (sampled at 1 ms, end points included)."""
        n = max(2, int(self.duration_s / 1e-3) + 1)
        return float(np.max(np.abs(self.sample(self.duration_s / (n - 1), n)[1])))

    def to_mapping(self) -> dict[str, Any]:
        """Plain mapping with a ``kind`` key (inverse of :func:`reference_from_mapping`)."""
        return {"kind": self.KIND, **asdict(self)}  # type: ignore[call-overload]

    @classmethod
    def _valid(cls: type[_R], fields: dict[str, float]) -> _R:
        """An instance of ``cls`` with ``fields`` (every field, each known valid), the constructor's checks skipped.

        For draws valid by construction (``envs.tasks.random_reference``; its test compares each draw with
        the checked constructor's instance), where the checks would be most of a reset's reference cost.
        """
        obj = object.__new__(cls)
        obj.__dict__.update(fields)
        return obj

    def _check(self, positive: tuple[str, ...] = (), nonnegative: tuple[str, ...] = (),
               limits: Mapping[str, tuple[float, float, str]] | None = None) -> None:
        """Check every field: a finite number, ``positive`` ones > 0, ``nonnegative`` ones >= 0, all within limits.

        ``limits`` maps a field to ``(low, high, why)`` for its magnitude (``low`` applies unless the
        field is 0 where 0 is allowed); ``duration_s`` is always in (0, :data:`MAX_DURATION_S`].
        """
        cls = type(self).__name__
        for name, value in vars(self).items():  # the fields (``__post_init__`` runs before anything else is set)
            real_number(value, f"{cls}.{name}")
        for name in ("duration_s", *positive):
            if getattr(self, name) <= 0:
                raise ConfigError(f"{cls}.{name} = {getattr(self, name)!r}: must be > 0")
        for name in nonnegative:
            if getattr(self, name) < 0:
                raise ConfigError(f"{cls}.{name} = {getattr(self, name)!r}: must be >= 0")
        bounds = {"duration_s": (0.0, MAX_DURATION_S, "the longest episode; an environment keeps every sample of "
                                 "it"), **(limits or {})}
        for name, (low, high, why) in bounds.items():
            value = abs(getattr(self, name))
            if value > high or (value != 0.0 and value < low) or (value == 0.0 and name in positive):
                low_text = f"{low:g} to " if low > 0 else "at most "
                raise ConfigError(f"{cls}.{name} = {getattr(self, name)!r}: its magnitude must be {low_text}{high:g} "
                                  f"({why})")


@dataclass(frozen=True)
class ConstantFeed(Reference):
    """Constant table feed ``velocity_m_s`` after a smooth start of ``ramp_s`` (half-cosine acceleration)."""

    KIND: ClassVar[str] = "constant"
    CODE: ClassVar[int | None] = CONSTANT
    velocity_m_s: float
    duration_s: float = 4.0
    ramp_s: float = 0.5

    def __post_init__(self) -> None:
        self._check(nonnegative=("ramp_s",), limits={"velocity_m_s": _SPEED_LIMIT, "ramp_s": _TIME_LIMIT})

    def speed_bound(self) -> float:
        """|v0|: the start pulse rises monotonically to the feed."""
        return abs(self.velocity_m_s)

    def _coefficients(self) -> tuple[float, ...]:
        """Position v0 (t − sin(wt)/w)/2 during the ramp (w = π/T_ramp), then v0 T_ramp/2 + v0 (t − T_ramp)."""
        v0, tr = self.velocity_m_s, self.ramp_s
        w = math.pi / tr if tr > 0 else 0.0
        return v0, tr, w, 0.5 * v0, 0.5 * v0 * tr, 0.5 * v0 * w


@dataclass(frozen=True)
class Sinusoid(Reference):
    """``x = A (1 − cos 2πft)``, faded in over ``ramp_s`` (amplitude multiplied by a smooth step)."""

    KIND: ClassVar[str] = "sinusoid"
    CODE: ClassVar[int | None] = SINUSOID
    amplitude_m: float
    frequency_hz: float
    duration_s: float = 4.0
    ramp_s: float = 0.5

    def __post_init__(self) -> None:
        self._check(positive=("frequency_hz",), nonnegative=("ramp_s",),
                    limits={"amplitude_m": _POSITION_LIMIT, "frequency_hz": _FREQUENCY_LIMIT, "ramp_s": _TIME_LIMIT})

    def speed_bound(self) -> float:
        """|A|(ω + π/T_ramp): |s'| ≤ π/(2 T_ramp) times |f| ≤ 2|A|, plus |f'| ≤ |A|ω."""
        w = 2 * math.pi * self.frequency_hz
        return abs(self.amplitude_m) * (w + (math.pi / self.ramp_s if self.ramp_s > 0 else 0.0))

    def _coefficients(self) -> tuple[float, ...]:
        """Position s(t) A (1 − cos ωt), s the smooth step (1 − cos(πt/T_ramp))/2 up to T_ramp, then 1."""
        a, w, ramp = self.amplitude_m, 2 * math.pi * self.frequency_hz, self.ramp_s
        wb = math.pi / ramp if ramp > 0 else 0.0
        return a, w, ramp, wb, 0.5 * wb, 0.5 * wb * wb, a * w, a * w * w


@dataclass(frozen=True)
class Triangle(Reference):
    """Back-and-forth between 0 and ``stroke_m`` at ``speed_m_s`` with half-sine velocity reversals.

    Each reversal lasts ``blend_s``; the motion starts from rest at the bottom of a reversal.
    """

    KIND: ClassVar[str] = "triangle"
    CODE: ClassVar[int | None] = TRIANGLE
    stroke_m: float
    speed_m_s: float
    duration_s: float = 4.0
    blend_s: float = 0.1

    def __post_init__(self) -> None:
        self._check(positive=("stroke_m", "speed_m_s", "blend_s"),
                    limits={"stroke_m": _POSITION_LIMIT, "speed_m_s": _DIVISOR_SPEED_LIMIT, "blend_s": _TIME_LIMIT})
        if self.speed_m_s * self.blend_s * 2 / math.pi > self.stroke_m:
            raise ConfigError(f"Triangle.blend_s = {self.blend_s}: the reversals do not fit in the stroke")

    def speed_bound(self) -> float:
        """The leg speed: the reversals are half sines of that amplitude."""
        return abs(self.speed_m_s)

    def _coefficients(self) -> tuple[float, ...]:
        """Legs at ±V between half-sine reversals of length T_b (u = t mod the period)."""
        v0, tb = self.speed_m_s, self.blend_s
        h = 0.5 * tb
        k = math.pi / tb
        c = v0 / k  # V tb / π
        leg = self.stroke_m / v0 + tb * (1 - 2 / math.pi)  # reversal centre to reversal centre
        x_b = c + v0 * (leg - 2 * h)  # position at the start of the upper reversal
        return v0, h, k, c, leg, 2 * leg, x_b, v0 * k, -v0, -v0 * k


@dataclass(frozen=True)
class Staircase(Reference):
    """Micro-steps of ``step_m`` every ``dwell_s``; each rise is cycloidal over ``rise_s``."""

    KIND: ClassVar[str] = "staircase"
    CODE: ClassVar[int | None] = STAIRCASE
    step_m: float
    dwell_s: float
    duration_s: float = 4.0
    rise_s: float = 0.05

    def __post_init__(self) -> None:
        self._check(positive=("dwell_s", "rise_s"),
                    limits={"step_m": _POSITION_LIMIT, "dwell_s": _TIME_LIMIT, "rise_s": _TIME_LIMIT})
        if self.rise_s > self.dwell_s:
            raise ConfigError(f"Staircase.rise_s = {self.rise_s}: must not exceed dwell_s = {self.dwell_s}")

    def speed_bound(self) -> float:
        """The cycloidal rise's peak speed 2|h|/T_rise."""
        return 2.0 * abs(self.step_m) / self.rise_s

    def _coefficients(self) -> tuple[float, ...]:
        """Step k = ⌊t/dwell⌋, then a cycloidal rise x = h (k + u − sin(2πu)/(2π)), u = (t − k dwell)/T_rise."""
        h, tr = self.step_m, self.rise_s
        return h, tr, self.dwell_s, h / tr, h / tr**2 * 2 * math.pi


@dataclass(frozen=True)
class SCurve(Reference):
    """Point-to-point move of ``distance_m`` at ``speed_m_s``: trapezoidal speed, cosine-blended corners."""

    KIND: ClassVar[str] = "scurve"
    CODE: ClassVar[int | None] = SCURVE
    distance_m: float
    speed_m_s: float
    duration_s: float = 4.0
    accel_time_s: float = 0.3
    start_s: float = 0.2

    def __post_init__(self) -> None:
        self._check(positive=("speed_m_s", "accel_time_s"), nonnegative=("start_s",),
                    limits={"distance_m": _POSITION_LIMIT, "speed_m_s": _DIVISOR_SPEED_LIMIT,
                            "accel_time_s": _TIME_LIMIT, "start_s": (0.0, MAX_DURATION_S, "the longest episode")})
        cruise = abs(self.distance_m) / self.speed_m_s - self.accel_time_s
        if cruise < 0:
            raise ConfigError(f"SCurve: distance_m = {self.distance_m} is too short for speed_m_s = "
                              f"{self.speed_m_s} and accel_time_s = {self.accel_time_s}")

    def speed_bound(self) -> float:
        """The cruise speed: the corners are cosine blends up to it."""
        return abs(self.speed_m_s)

    def _coefficients(self) -> tuple[float, ...]:
        """Cosine-blended acceleration and deceleration of T_a each around a cruise at V, from t_start."""
        sign = 1.0 if self.distance_m >= 0 else -1.0
        vmax, ta = self.speed_m_s, self.accel_time_s
        t_cruise = abs(self.distance_m) / vmax - ta
        t2 = ta + t_cruise
        w = math.pi / ta
        x_acc_end = 0.5 * vmax * ta
        return (sign, vmax, ta, t_cruise, self.start_s, t2, w, t2 + ta, 0.5 * vmax, 0.5 * vmax * w, -0.5 * vmax * w,
                x_acc_end, x_acc_end + vmax * t_cruise, abs(self.distance_m))


@dataclass(frozen=True)
class CsvReference(Reference):
    """A reference read from a CSV file with header ``time_s,position_m`` (see module docstring)."""

    KIND: ClassVar[str] = "csv"
    path: str
    duration_s: float = 0.0

    def __post_init__(self) -> None:
        if not isinstance(self.path, (str, Path)):
            raise ConfigError(f"CsvReference.path = {show_value(self.path)}: must be the path of a CSV file")
        times, positions = _read_reference_csv(self.path)
        object.__setattr__(self, "duration_s", float(times[-1]))
        object.__setattr__(self, "_times", times)
        object.__setattr__(self, "_positions", positions)

    def _eval(self, t):
        """Linear interpolant: position, its piecewise-constant slope, zero acceleration.

        ``sample`` (what the environments use) derives velocity and acceleration from the resampled
        positions instead, as documented in the module docstring.
        """
        times, positions = self._times, self._positions  # type: ignore[attr-defined]
        x = np.interp(t, times, positions)
        seg = np.clip(np.searchsorted(times, t, side="right") - 1, 0, len(times) - 2)
        v = np.where(t <= times[-1], (positions[seg + 1] - positions[seg]) / (times[seg + 1] - times[seg]), 0.0)
        return x, v, np.zeros_like(x)

    def sample(self, dt: float, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Linear interpolation of position; velocity and acceleration by differences of the samples."""
        x = np.interp(np.arange(n) * dt, self._times, self._positions)  # type: ignore[attr-defined]
        v = np.gradient(x, dt) if n > 1 else np.zeros(n)
        a = np.gradient(v, dt) if n > 1 else np.zeros(n)
        return x, v, a


def _read_reference_csv(path: str | Path) -> tuple[np.ndarray, np.ndarray]:
    """Times and positions of a reference CSV (header ``time_s,position_m``), checked row by row.

    The file is read as UTF-8 (a byte-order mark is skipped) and streamed, so a file of more than
    :data:`MAX_CSV_ROWS` rows is refused without being read whole.
    """
    path = Path(path)
    times: list[float] = []
    positions: list[float] = []
    lineno = 0
    try:
        with path.open(encoding="utf-8-sig", newline="") as handle:
            reader = csv.reader(handle)
            header = next(reader, None)
            lineno = 1
            if header is None:
                raise ConfigError(f"{path}: the file is empty; expected the header 'time_s,position_m' and rows")
            if [c.strip() for c in header] != ["time_s", "position_m"]:
                raise ConfigError(f"{path}: the header must be exactly 'time_s,position_m', got "
                                  f"{show_value(','.join(header))}")
            for row in reader:
                lineno = reader.line_num
                if not row or all(not c.strip() for c in row):
                    continue
                if len(times) >= MAX_CSV_ROWS:
                    raise ConfigError(f"{path}:{lineno}: more than {MAX_CSV_ROWS} samples (an hour every millisecond "
                                      "is 3.6 million; the environment resamples at its control period)")
                t, x = _csv_row(path, lineno, row)
                if times and t <= times[-1]:
                    raise ConfigError(f"{path}:{lineno}: time_s must strictly increase ({t!r} after {times[-1]!r})")
                if times and t - times[-1] < MIN_TIME_S:
                    raise ConfigError(f"{path}:{lineno}: samples {t - times[-1]:.3g} s apart; they must be at least "
                                      f"{MIN_TIME_S:g} s apart (below any control period)")
                times.append(t)
                positions.append(x)
    except ConfigError:
        raise
    except OSError as exc:
        raise ConfigError(f"{path}: cannot read reference CSV ({exc.strerror or exc})") from exc
    except UnicodeDecodeError as exc:
        raise ConfigError(f"{path}: cannot read reference CSV (not UTF-8 text: {exc.reason})") from exc
    except csv.Error as exc:
        raise ConfigError(f"{path}:{lineno + 1}: malformed CSV ({exc})") from exc
    except ValueError as exc:  # e.g. a NUL character in the path
        raise ConfigError(f"{path!r}: cannot read reference CSV ({exc})") from exc
    if len(times) < 2:
        raise ConfigError(f"{path}: needs at least two samples")
    ta = np.array(times)
    if ta[0] != 0.0:
        raise ConfigError(f"{path}: time_s must start at 0, starts at {ta[0]}")
    if ta[-1] < MIN_CSV_DURATION_S:
        raise ConfigError(f"{path}: lasts {ta[-1]:g} s; a reference must last at least {MIN_CSV_DURATION_S:g} s: the "
                          f"metrics start after the {SETTLE_S:g} s settling window and need {MIN_SCORED_S:g} s after "
                          "it (a shorter file would be scored on its last sample alone)")
    return ta, np.array(positions)


def _csv_row(path: Path, lineno: int, row: list[str]) -> tuple[float, float]:
    """The (time, position) of one data row, or `ConfigError` naming the file and line."""
    if len(row) != 2:
        raise ConfigError(f"{path}:{lineno}: expected 2 columns, got {len(row)}")
    try:
        t, x = float(row[0]), float(row[1])
    except ValueError:
        raise ConfigError(f"{path}:{lineno}: not a number: {show_value(row)}") from None
    if not (math.isfinite(t) and math.isfinite(x)):
        raise ConfigError(f"{path}:{lineno}: non-finite value {show_value(row)} (NaN, inf, or beyond the float range)")
    if t > MAX_DURATION_S:
        raise ConfigError(f"{path}:{lineno}: time_s = {t!r} beyond {MAX_DURATION_S:g} s (the longest episode; an "
                          "environment keeps every sample of it)")
    if abs(x) > MAX_POSITION_M:
        raise ConfigError(f"{path}:{lineno}: position_m = {x!r}: its magnitude must be at most {MAX_POSITION_M:g} m "
                          "(longer than any feed axis)")
    return t, x


REFERENCE_KINDS: dict[str, type[Reference]] = {
    cls.KIND: cls for cls in (ConstantFeed, Sinusoid, Triangle, Staircase, SCurve, CsvReference)
}


def reference_from_mapping(data: Mapping[str, Any]) -> Reference:
    """Build a reference from ``{"kind": ..., <fields>}``; unknown kinds or fields raise `ConfigError`."""
    if not isinstance(data, Mapping) or "kind" not in data:
        raise ConfigError(f"reference: expected a mapping with a 'kind' key, got {show_value(data)}")
    kind = data["kind"]
    if not isinstance(kind, str) or kind not in REFERENCE_KINDS:
        raise ConfigError(f"reference.kind = {show_value(kind)}: must be one of {sorted(REFERENCE_KINDS)}")
    cls = REFERENCE_KINDS[kind]
    fields = {k: v for k, v in data.items() if k != "kind"}
    names = [f.name for f in dataclasses.fields(cls)]  # type: ignore[arg-type]
    unknown = [k for k in fields if k not in names]
    if unknown:
        raise ConfigError(f"reference ({kind}): unknown field(s) {sorted(unknown, key=str)}; its fields are "
                          f"{names}")
    try:
        return cls(**fields)
    except TypeError as exc:
        raise ConfigError(f"reference ({kind}): {exc}; its fields are {names}") from exc
