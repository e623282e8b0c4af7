"""The base controller inside the residual environments: one controller per (sub-)environment.

:class:`BaseControllers` builds each episode's AACA controller through the controller registry
(:mod:`ddhls_gym.task.controllers`, name ``"aaca"`` with the env's ``aaca_gains``) exactly as
``ddhls-gym evaluate --controller aaca`` does (same starting parameters, the episode's bias speed and
the plant's step: the servo period on a plant with one), so a zero residual reproduces AACA's evaluation bit for
bit. It also validates and combines the residual: ``command = clip(base + residual_scale · clip(residual, −1, 1),
−1, 1)``. On a plant with a servo period the controllers, the error memory and the harmonic law step at every
servo step of an agent step (:meth:`BaseControllers.servo_pass`), the residual held from the agent's action.
"""

from __future__ import annotations

import functools
import inspect
import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
from numba import njit

from ddhls_gym.envs.core import (
    T_ACTIVE,
    T_EPISODE,
    T_REWARD,
    T_STEP,
    T_TERMINATED,
    T_TRUNCATED,
    check_action,
)
from ddhls_gym.envs.residual.harmonic import HARMONIC_KINDS, HarmonicBank, _observe_row, bank_row
from ddhls_gym.envs.residual.reward import reward_terms_row
from ddhls_gym.errors import ConfigError, InvalidActionError
from ddhls_gym.physics.config import plant_params_from
from ddhls_gym.physics.params import PlantParams, show_value
from ddhls_gym.task.command_rounding import CommandRounding
from ddhls_gym.task.controllers import controller_factory, controller_names, controller_spec, load_entry_point
from ddhls_gym.task.observation import (
    BIAS_SPEED_SCALE_RAD_S,
    ERROR_MEMORY_NAMES,
    ERROR_MEMORY_TAU_S,
    RESIDUAL_OBS_NAMES,
    Obs,
)

__all__ = ["BASE_CONTROLLER", "DEFAULT_RESIDUAL_RATE_WEIGHT", "DEFAULT_RESIDUAL_SCALE", "RESIDUAL_ACTIONS",
           "RESIDUAL_OBS_NAMES", "BaseControllers", "base_controller_names", "check_base_controller",
           "check_residual_scale", "check_weight", "null_action"]

#: The registered controller the residual is added to by default (``base_controller``).
BASE_CONTROLLER = "aaca"
#: Its compiled law over several controllers at once, their constants shared where equal (resolved when used, as
#: the registry resolves factories).
_STEP_ROWS = "ddhls_gym.baselines.aaca_kernel:aaca_step_rows_shared"

DEFAULT_RESIDUAL_SCALE = 0.01
"""Residual authority as a fraction of peak torque: 0.04 N·m, about 7× the motors' cogging amplitude
and twice the screw bearings' Coulomb torque (0.02 N·m), small enough that a bad policy cannot throw the
table out of the nanometre regime in one step."""


#: The residual's action kinds, with their action sizes: a torque per motor, or actions on the amplitudes of the
#: motors' harmonics, as their targets or as an adaptive law's angle and gain (:mod:`ddhls_gym.envs.residual.harmonic`).
RESIDUAL_ACTIONS: dict[str, int] = {"torque": 2, "harmonic": 8, "harmonic_adaptation": 8, "harmonic_phased": 8}

DEFAULT_RESIDUAL_RATE_WEIGHT = 0.01
"""Weight of the residual-smoothness term ``−w |r − r_prev|²`` (residual units). A smooth correction at
the 36 Hz cogging frequency with amplitude 0.2 costs about 2e-5 per step; chattering between ±1 at the
Nyquist frequency costs up to 0.08 per step, as much as a 28 nm tracking error: the rigid plant model
has no structural modes that would make a real machine punish such chatter, so the reward does."""



@functools.cache
def _step_rows() -> Any:
    """AACA's compiled batch step, resolved once from its entry point (as the registry resolves factories)."""
    return load_entry_point(_STEP_ROWS)


@njit(cache=True, error_model="numpy", _nrt=False)
def _clip_finite(src: np.ndarray, out: np.ndarray) -> bool:  # pragma: no cover - compiled
    """``out = clip(src, −1, 1)`` (1-D float64); False, with ``out`` partly written, if an entry is not finite."""
    for j in range(src.shape[0]):
        v = src[j]
        if not math.isfinite(v):
            return False
        out[j] = min(1.0, max(-1.0, v))
    return True


#: The code of the torque residual in :func:`_batch_commands` (the harmonic laws have ``HarmonicBank.code``, >= 1).
_TORQUE = 0
_Z, _MEMORY = int(Obs.TABLE_ERROR), int(Obs.SIN_SCREW_COGGING)  # z and the four cogging sines and cosines after it
_EMPTY_1D, _EMPTY_2D = np.zeros(0), np.zeros((0, 0))  # the arguments of a law that has no harmonic bank
#: The law arguments of :func:`_batch_commands` and the bank arguments of :func:`_batch_advance` without a bank.
_NO_LAW = (_TORQUE, _EMPTY_2D, _EMPTY_1D, _EMPTY_2D, _EMPTY_1D, 0.0, _EMPTY_1D, _EMPTY_2D, _EMPTY_2D, _EMPTY_2D,
           _EMPTY_2D, _EMPTY_2D)
_NO_BANK = (False, _EMPTY_1D, 0.0, 0.0, 0.0, _EMPTY_2D, _EMPTY_2D, _EMPTY_2D, _EMPTY_2D, _EMPTY_2D, _EMPTY_2D,
            _EMPTY_1D, _EMPTY_2D)
_FAST_DTYPES = (np.dtype(np.float32), np.dtype(np.float64))  # actions converted exactly, without a check first


@njit(cache=True, error_model="numpy", _nrt=False)
def _batch_commands(actions: np.ndarray, code: int, scale: float, base: np.ndarray, speed: np.ndarray,
                    orders: np.ndarray, loop: np.ndarray, gains: np.ndarray, beta: float, active: np.ndarray,
                    amplitudes: np.ndarray, demodulated: np.ndarray, ahead: np.ndarray, basis: np.ndarray,
                    gate: np.ndarray, u: np.ndarray, turned: np.ndarray, r: np.ndarray,
                    command: np.ndarray) -> bool:  # pragma: no cover - compiled
    """The residual torques ``r`` and the commands ``base + scale · r`` of a batch of ``actions`` (n, k).

    ``actions`` float32 or float64 (converted exactly). False, with nothing written, if an action is not finite.
    Else each env's clipped actions (into ``u`` (k,), work space) give its residual torques: the actions
    themselves for ``code`` ``_TORQUE``, else a harmonic law's (:func:`bank_row`, which updates the amplitudes;
    ``turned`` (k,) its work space).
    """
    n, k = actions.shape
    for i in range(n):
        for j in range(k):
            if not math.isfinite(np.float64(actions[i, j])):
                return False
    for i in range(n):
        _command_row(i, actions, code, scale, base, speed, orders, loop, gains, beta, active, amplitudes, demodulated,
                     ahead, basis, gate, u, turned, r, command)
    return True


@njit(cache=True, error_model="numpy", _nrt=False, inline="always")
def _command_row(i: int, actions: np.ndarray, code: int, scale: float, base: np.ndarray, speed: np.ndarray,
                 orders: np.ndarray, loop: np.ndarray, gains: np.ndarray, beta: float, active: np.ndarray,
                 amplitudes: np.ndarray, demodulated: np.ndarray, ahead: np.ndarray, basis: np.ndarray,
                 gate: np.ndarray, u: np.ndarray, turned: np.ndarray, r: np.ndarray,
                 command: np.ndarray) -> None:  # pragma: no cover - compiled
    """Env ``i``'s residual torques ``r[i]`` from its (finite) ``actions[i]`` and its command ``base + scale · r``."""
    for j in range(actions.shape[1]):
        u[j] = min(1.0, max(-1.0, np.float64(actions[i, j])))
    if code == _TORQUE:
        r[i, 0] = u[0]
        r[i, 1] = u[1]
    else:
        bank_row(code, i, u, speed, orders, loop, gains, beta, active, amplitudes, demodulated, ahead, basis, gate,
                 turned, r)
    for m in range(2):
        command[i, m] = np.float64(base[i, m]) + scale * r[i, m]


@njit(cache=True, error_model="numpy", _nrt=False, inline="always")
def _update_memory_row(i: int, o: np.ndarray, memory_alpha: float, memory: np.ndarray) -> None:
    # pragma: no cover - compiled
    """Filter env ``i``'s observation ``o`` (float32) into its error memory (:meth:`BaseControllers.update_memory`)."""
    z, last = np.float64(o[_Z]), memory.shape[1] - 1
    for j in range(last):
        memory[i, j] += memory_alpha * (z * np.float64(o[_MEMORY + j]) - memory[i, j])
    memory[i, last] += memory_alpha * (z * z - memory[i, last])


@njit(cache=True, error_model="numpy", _nrt=False)
def _servo_pass(first: bool, last: bool, running: np.ndarray, stopped: np.ndarray, task: np.ndarray,
                totals: np.ndarray, actions: np.ndarray, scale: float, base: np.ndarray, applied: np.ndarray,
                obs: np.ndarray, observe_memory: bool, memory_alpha: float, memory: np.ndarray, harmonic: bool,
                orders: np.ndarray, lead: float, alpha: float, dt: float, angle: np.ndarray, speed: np.ndarray,
                demodulated: np.ndarray, amplitudes: np.ndarray, ahead: np.ndarray, basis: np.ndarray,
                gate_const: np.ndarray, gate: np.ndarray, code: int, loop: np.ndarray, gains: np.ndarray, beta: float,
                active: np.ndarray, u: np.ndarray, turned: np.ndarray, r: np.ndarray,
                command: np.ndarray) -> None:  # pragma: no cover - compiled
    """After one servo step of an agent step: its rewards, the envs it ended, and the next servo step's commands.

    For each env i still ``running`` (it took this servo step): its reward and four reward terms (``task`` columns
    ``T_REWARD`` … ``T_R_TERM``) into ``totals[i]`` (set at the ``first`` servo step, added after). An env whose
    episode ended stops: ``running[i]`` False and, unless this is the ``last`` servo step, ``stopped[i]`` True and
    its task row inactive, so that the next servo steps leave it where it ended. Unless ``last``, every other
    running env's error memory and harmonic bank see its new observation (:func:`_batch_advance`'s updates) and
    its next command follows from the held ``actions`` (finite, already checked) and the base command ``base``
    of the new observation (:func:`_command_row`; the harmonic law steps at the servo period); ``applied[i]``
    records that base command.
    """
    for i in range(running.shape[0]):
        if not running[i]:
            continue
        for j in range(5):
            value = task[i, T_REWARD + j]
            totals[i, j] = value if first else totals[i, j] + value
        if task[i, T_TERMINATED] != 0.0 or task[i, T_TRUNCATED] != 0.0:
            running[i] = False
            if not last:
                stopped[i] = True
                task[i, T_ACTIVE] = 0.0
            continue
        if last:
            continue
        o = obs[i]
        if observe_memory:
            _update_memory_row(i, o, memory_alpha, memory)
        if harmonic:
            _observe_row(i, o, False, orders, lead, alpha, dt, angle, speed, demodulated, amplitudes, ahead, basis,
                         gate_const, gate)
        _command_row(i, actions, code, scale, base, speed, orders, loop, gains, beta, active, amplitudes, demodulated,
                     ahead, basis, gate, u, turned, r, command)
        applied[i, 0] = base[i, 0]
        applied[i, 1] = base[i, 1]


@njit(cache=True, error_model="numpy", _nrt=False, inline="always")
def _observation_row(i: int, obs: np.ndarray, base: np.ndarray, previous: np.ndarray, observe_bias: bool,
                     bias_speed: np.ndarray, observe_memory: bool, memory: np.ndarray, amplitudes: np.ndarray,
                     demodulated: np.ndarray, out: np.ndarray) -> None:  # pragma: no cover - compiled
    """Row i of :meth:`BaseControllers.observation` into ``out[i]`` (float32; empty ``amplitudes``: no harmonics)."""
    n_obs, n_memory, n_harmonic = obs.shape[1], memory.shape[1], amplitudes.shape[1]
    for j in range(n_obs):
        out[i, j] = obs[i, j]
    out[i, n_obs] = base[i, 0]
    out[i, n_obs + 1] = base[i, 1]
    out[i, n_obs + 2] = np.float32(previous[i, 0])
    out[i, n_obs + 3] = np.float32(previous[i, 1])
    c = n_obs + 4
    if observe_bias:
        out[i, c] = bias_speed[i, 0]
        c += 1
    if observe_memory:
        for j in range(n_memory - 1):
            out[i, c + j] = np.float32(2.0 * memory[i, j])
        out[i, c + n_memory - 1] = np.float32(math.sqrt(memory[i, n_memory - 1]))
        c += n_memory
    for j in range(n_harmonic):
        out[i, c + j] = np.float32(amplitudes[i, j])
        out[i, c + n_harmonic + j] = np.float32(2.0 * demodulated[i, j])


@njit(cache=True, error_model="numpy", _nrt=False)
def _batch_observation(obs: np.ndarray, base: np.ndarray, previous: np.ndarray, observe_bias: bool,
                       bias_speed: np.ndarray, observe_memory: bool, memory: np.ndarray, amplitudes: np.ndarray,
                       demodulated: np.ndarray, out: np.ndarray) -> None:  # pragma: no cover - compiled
    """:func:`_observation_row` of every env."""
    for i in range(obs.shape[0]):
        _observation_row(i, obs, base, previous, observe_bias, bias_speed, observe_memory, memory, amplitudes,
                         demodulated, out)


@njit(cache=True, error_model="numpy", _nrt=False)
def _batch_advance(resetting: np.ndarray, terminated: np.ndarray, r: np.ndarray, weight: float, task: np.ndarray,
                   servo_steps: int, rewards: np.ndarray, rate: np.ndarray, extra: np.ndarray, obs: np.ndarray,
                   base: np.ndarray, previous: np.ndarray, observe_bias: bool, bias_speed: np.ndarray,
                   observe_memory: bool, memory_alpha: float, memory: np.ndarray, harmonic: bool, orders: np.ndarray,
                   lead: float, alpha: float, dt: float, angle: np.ndarray, speed: np.ndarray,
                   demodulated: np.ndarray, amplitudes: np.ndarray, ahead: np.ndarray, basis: np.ndarray,
                   gate_const: np.ndarray, gate: np.ndarray, out: np.ndarray) -> None:  # pragma: no cover - compiled
    """After a batch step: the residual reward terms, every stepped env's residual state, and the observations.

    For each env i not in ``resetting`` (those were started afresh): ``rate[i]``, ``extra[i]`` of
    :func:`reward_terms_row` added to ``rewards[i]`` (the agent steps left: the task rows' plant steps left over
    ``servo_steps``), the previous residual set to ``r[i]``, the error memory (``observe_memory``) and the
    harmonic bank (``harmonic``; else its arrays are empty) updated from ``obs[i]`` (float32). The resetting envs
    get 0 for both terms. Then every env's observation (:func:`_observation_row`, with the base commands ``base``
    of the new observations) into ``out``.
    """
    for i in range(resetting.shape[0]):
        rate_i = extra_i = 0.0
        if not resetting[i]:
            rate_i, extra_i = reward_terms_row(r[i, 0] - previous[i, 0], r[i, 1] - previous[i, 1], weight,
                                               terminated[i], (task[i, T_EPISODE] - task[i, T_STEP]) // servo_steps)
            previous[i, 0] = r[i, 0]
            previous[i, 1] = r[i, 1]
            o = obs[i]
            if observe_memory:
                _update_memory_row(i, o, memory_alpha, memory)
            if harmonic:
                _observe_row(i, o, False, orders, lead, alpha, dt, angle, speed, demodulated, amplitudes, ahead,
                             basis, gate_const, gate)
        rate[i] = rate_i
        extra[i] = extra_i
        rewards[i] = rewards[i] + rate_i + extra_i
        _observation_row(i, obs, base, previous, observe_bias, bias_speed, observe_memory, memory, amplitudes,
                         demodulated, out)


def null_action(residual_action: str) -> np.ndarray:
    """The action of ``residual_action`` that adds no residual torque: its base controller alone, bit for bit.

    Zero for every kind but ``"harmonic_phased"``, whose gain actions are then −1 (hold the amplitudes at zero;
    its zero action is the loop model's adaptation at half gain).
    """
    action = np.zeros(RESIDUAL_ACTIONS[residual_action], dtype=np.float32)
    if residual_action == "harmonic_phased":
        action[0::2] = -1.0
    return action


def _finite(value: Any) -> bool:
    """Whether ``value`` is an int or float (not a bool) with a finite float value."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return False
    try:
        return math.isfinite(value)
    except OverflowError:  # an integer beyond the float range
        return False


#: Largest reward weight (as ``envs.core.MAX_REWARD_WEIGHT``): the termination charge stays finite.
MAX_WEIGHT = 1e12


def check_weight(value: Any, key: str) -> float:
    """A reward weight: finite, >= 0 and at most ``MAX_WEIGHT``."""
    if not _finite(value) or not 0 <= value <= MAX_WEIGHT:
        raise ConfigError(f"{key} = {show_value(value)}: must be a finite weight in [0, {MAX_WEIGHT:g}]")
    return float(value)


def check_warmup(value: Any, episode_s: Any) -> float:
    """``base_warmup_s``: finite, >= 0 and below the episode length."""
    if not _finite(value) or value < 0:
        raise ConfigError(f"base_warmup_s = {show_value(value)}: must be a finite time >= 0 [s]")
    if isinstance(episode_s, (int, float)) and value >= episode_s:
        raise ConfigError(f"base_warmup_s = {value!r}: must be below episode_s = {episode_s!r}")
    return float(value)


def check_residual_scale(value: Any) -> float:
    """``residual_scale`` must be a finite fraction of peak torque in (0, 1]."""
    if not _finite(value) or not (0.0 < value <= 1.0):
        raise ConfigError(f"residual_scale = {show_value(value)}: must be a fraction of peak torque in (0, 1]")
    return float(value)


class _DistinctRows:
    """The distinct rows of an (n, size) array, and the row among them of each of its rows.

    Kept for the controllers' constants: controllers built for the same plant, gains and bias share one row of
    :attr:`table`, so the batch step reads a few rows of constants instead of n. :meth:`mark` a row whose values
    may have changed; :meth:`update` brings the table up to date before it is read.
    """

    def __init__(self, n: int, size: int) -> None:
        self.table = np.zeros((n, size))
        #: Row i's row in :attr:`table`.
        self.rows = np.zeros(n, dtype=np.int64)
        self._index: dict[bytes, int] = {}  # a distinct row's bytes -> its row in ``table``
        self._stale: set[int] = set()

    def mark(self, i: int) -> None:
        """Row ``i`` may have changed."""
        self._stale.add(i)

    def update(self, values: np.ndarray, used: np.ndarray) -> None:
        """Point the marked rows of ``values`` (n, size) at their distinct rows; ``used``: the rows that count.

        A full table is rebuilt from every used row (the rows no row points at any more are dropped).
        """
        if not self._stale:
            return
        stale, self._stale = sorted(self._stale), set()
        for i in stale:
            key = values[i].tobytes()
            j = self._index.get(key)
            if j is None:
                j = len(self._index)
                if j == self.table.shape[0]:
                    self._rebuild(values, used)
                    return
                self._index[key] = j
                self.table[j] = values[i]
            self.rows[i] = j

    def _rebuild(self, values: np.ndarray, used: np.ndarray) -> None:
        self._index.clear()
        for i in np.flatnonzero(used).tolist():
            key = values[i].tobytes()
            j = self._index.setdefault(key, len(self._index))
            self.table[j] = values[i]
            self.rows[i] = j


def base_controller_names() -> list[str]:
    """The registered controllers a residual can be added to: every one that needs no model."""
    return [name for name in controller_names() if not controller_spec(name).needs_model]


def check_base_controller(value: Any) -> str:
    """``base_controller``: a registered controller that needs no model (``ConfigError`` naming the others)."""
    if not isinstance(value, str) or value not in base_controller_names():
        raise ConfigError(f"base_controller = {show_value(value)}: must be one of {base_controller_names()}")
    return value


def _compiled_aaca(name: str) -> bool:
    """Whether ``name`` is built by AACA's own factory (its controllers step in one compiled batch call)."""
    spec = controller_spec(name)
    return spec.entry_point == controller_spec(BASE_CONTROLLER).entry_point and "command_rounding" not in spec.kwargs


class BaseControllers:
    """One base controller per environment (AACA by default), rebuilt when an episode's bias speed changes.

    Parameters
    ----------
    n : int
        Number of environments.
    drive_mode : {"dual", "single"}
    params : PlantParams, mapping, TOML path or None
        The parameters AACA starts from (the env's configured plant by default, as ``evaluate`` does;
        ACRFIM's identified file to start from identified values).
    gains : mapping or None
        ``AACAGains`` fields.
    control_period_s : float
    observe_bias_speed : bool
        Append each episode's bias speed (in ``BIAS_SPEED_SCALE_RAD_S``) to the observation.
    observe_error_memory : bool
        Append each env's error memory (:meth:`update_memory`) to the observation.
    residual_action : {"torque", "harmonic", "harmonic_adaptation", "harmonic_phased"}
        What the agent's action is (:data:`RESIDUAL_ACTIONS`); a harmonic one keeps a
        :class:`~ddhls_gym.envs.residual.harmonic.HarmonicBank` on the nominal plant's motor harmonics.
    residual_scale : float
        The residual's authority (the harmonic adaptation's gain is physical).
    residual_harmonics : tuple of str
        The harmonics a harmonic residual uses (``HARMONIC_KINDS``).
    harmonic_gate : bool
        The loop-phased law's noise gate (``HarmonicBank``'s ``gate``).
    bias_action : bool
        The action ends with the bias-speed decision (``ddhls_gym.envs.residual.bias``): one more entry,
        0 in the null action (hold the bias).
    base_controller : str
        The registered controller the residual is added to (:func:`base_controller_names`), with its registered
        arguments; ``gains`` go over its AACA gains (a base without AACA takes none). AACA and AACA+CC step in
        one compiled call for all environments; the others step one by one through their ``act``, started as
        ``evaluate`` starts them (the episode's bias speed and schedule, then ``reset``).
    """

    def __init__(self, n: int, drive_mode: str, params: PlantParams | Mapping[str, Any] | str | Path | None,
                 gains: Mapping[str, Any] | None, control_period_s: float, observe_bias_speed: bool = False,
                 observe_error_memory: bool = False, residual_action: str = "torque",
                 residual_scale: float = DEFAULT_RESIDUAL_SCALE,
                 residual_harmonics: tuple[str, ...] = HARMONIC_KINDS, harmonic_gate: bool = False,
                 bias_action: bool = False, base_controller: str = BASE_CONTROLLER) -> None:
        if gains is not None and not isinstance(gains, Mapping):
            raise ConfigError(f"aaca_gains = {show_value(gains)}: expected a mapping of AACAGains fields or None")
        self.params = plant_params_from(params)
        self.drive_mode = drive_mode
        self.dt = float(control_period_s)
        #: The registered controller under the residual.
        self.base_controller = check_base_controller(base_controller)
        spec = controller_spec(base_controller)
        self._compiled = _compiled_aaca(base_controller)
        if self._compiled:
            factory = load_entry_point(spec.entry_point)
            preset = dict(spec.kwargs.get("gains") or {})
            # the gains are validated once, here: the factory raises ConfigError for an unknown field
            design = factory(self.params, drive_mode=drive_mode, gains={**preset, **dict(gains or {})},
                             control_period_s=self.dt)
            self._factory = factory
        else:
            takes_gains = "gains" in inspect.signature(load_entry_point(spec.entry_point)).parameters
            if gains and not takes_gains:
                raise ConfigError(f"aaca_gains: base_controller = {base_controller!r} is not built on AACA; it takes "
                                  "no AACA gains")
            extra = {"gains": dict(gains)} if gains else {}
            if spec.kwargs.get("command_rounding") is not None:  # the output stage, applied to the total command
                extra["command_rounding"] = None
            self._make = controller_factory(base_controller, self.params, drive_mode=drive_mode,
                                            control_period_s=self.dt, **extra)
            design = self._make()
            if bias_action and not hasattr(design, "follow_bias"):
                raise ConfigError(f"bias_action: base_controller = {base_controller!r} cannot follow a bias speed "
                                  "decided during the run")
        self.gains = getattr(design, "gains", None)
        #: The base's output stage, rounding each env's total command (base plus residual) to the drive's torque
        #: step by error feedback: a base registered with ``command_rounding="error_feedback"``; else None.
        self.rounding = (CommandRounding(self.params, n)
                         if spec.kwargs.get("command_rounding") == "error_feedback" else None)
        self._rows = np.arange(n, dtype=np.int64)  # row i's index as the rounding takes it: self._rows[i:i + 1]
        self.controllers: list[Any] = [None] * n
        self.base = np.zeros((n, 2), dtype=np.float32)
        self.previous = np.zeros((n, 2))  # the previous residual of each env (clipped, float64)
        self.observe_bias_speed = bool(observe_bias_speed)
        self.bias_speed = np.zeros((n, 1), dtype=np.float32)  # each episode's bias speed, observed units
        self.observe_error_memory = bool(observe_error_memory)
        #: Each env's filtered products of the table error (float64; see :meth:`update_memory`).
        self.memory = np.zeros((n, len(ERROR_MEMORY_NAMES)))
        self._alpha = 1.0 - math.exp(-self.dt / ERROR_MEMORY_TAU_S)
        #: The size of the residual part of the agent's action.
        self.residual_size = RESIDUAL_ACTIONS[residual_action]
        #: Whether the action ends with the bias-speed decision.
        self.bias_action = bool(bias_action)
        #: The size of the agent's action.
        self.action_size = self.residual_size + (1 if self.bias_action else 0)
        #: The action that adds no residual (:func:`null_action`; a bias decision of 0 holds the bias).
        self.null_action = null_action(residual_action)
        if self.bias_action:
            self.null_action = np.append(self.null_action, np.float32(0.0))
        #: The harmonic residual's state (a harmonic ``residual_action``), else None.
        self.harmonic = None
        if residual_action != "torque":
            if residual_action == "harmonic_phased" and not hasattr(design, "shaft_loop"):
                raise ConfigError(f"residual_action = 'harmonic_phased': base_controller = {base_controller!r} has "
                                  "no loop model (shaft_loop) to phase the law by")
            loop = design.shaft_loop() if residual_action == "harmonic_phased" else None
            self.harmonic = HarmonicBank(n, self.params, self.dt, adaptation=residual_action == "harmonic_adaptation",
                                         residual_scale=residual_scale, kinds=tuple(residual_harmonics), loop=loop,
                                         gate=harmonic_gate)
        # the compiled controllers' states and constants side by side, so that one call steps several
        # (each controller's state is a view of its row; see ``advance_batch``)
        self._states: np.ndarray | None = None
        self._consts: np.ndarray | None = None
        self._shared = np.zeros(n, dtype=np.bool_)  # controller i steps row i of ``_states`` (a view)
        self._distinct: _DistinctRows | None = None  # the distinct rows of ``_consts``, which the batch step reads

    def __setstate__(self, state: dict[str, Any]) -> None:
        """A copy (pickle, deepcopy) gives each controller its own state array again: rows are no longer shared."""
        self.__dict__.update(state)
        self._shared[:] = False

    def start(self, i: int, bias_rad_s: float, observation: np.ndarray, bias_schedule: Any = None) -> None:
        """New episode of env ``i``: a fresh (or reset) controller and its first command.

        ``bias_schedule``: the episode's, when its bias speed changes during the run (validated knots).
        """
        ctrl = self.controllers[i]
        dual = self.drive_mode == "dual"
        schedule = bias_schedule if dual else None
        if not self._compiled:  # a registered stack, started as ``evaluate`` starts it
            if ctrl is None:
                ctrl = self.controllers[i] = self._make()
            match = getattr(ctrl, "match_bias", None)
            if match is not None:
                match(bias_rad_s, bias_schedule)
            ctrl.reset()
            self._started(i, bias_rad_s if dual else 0.0, ctrl.act(observation), observation)
            return
        if ctrl is None or ctrl.bias != (bias_rad_s if dual else 0.0) or ctrl.bias_schedule != schedule:
            ctrl = self._factory(self.params, drive_mode=self.drive_mode, gains=self.gains, bias_rad_s=bias_rad_s,
                                 control_period_s=self.dt, bias_schedule=schedule)
            self.controllers[i] = ctrl
            self._share(i, ctrl)
        else:
            ctrl.reset()  # (rewrites the bias schedule in its constants)
            if self._distinct is not None:
                self._distinct.mark(i)
        self._started(i, ctrl.bias, ctrl.act(observation), observation)

    def _started(self, i: int, bias_rad_s: float, command: np.ndarray, observation: np.ndarray) -> None:
        """Env ``i``'s first base command and the residual state of a new episode (bias speed 0 single-drive)."""
        self.base[i] = command
        if self.rounding is not None:
            self.rounding.reset(i)
        self.previous[i] = 0.0
        self.bias_speed[i] = bias_rad_s / BIAS_SPEED_SCALE_RAD_S
        if self.observe_error_memory:
            self.memory[i] = 0.0
            self.update_memory(np.array([i]), observation[None])
        if self.harmonic is not None:
            self.harmonic.start(np.array([i]), observation[None])

    def _share(self, i: int, ctrl: Any) -> None:
        """Put a compiled controller's state and constants into row ``i`` of the shared arrays."""
        state, const = getattr(ctrl, "_state", None), getattr(ctrl, "_const", None)
        if state is None or const is None:
            return
        if self._states is None:
            n = len(self.controllers)
            self._states, self._consts = np.zeros((n, state.size)), np.zeros((n, const.size))
            self._distinct = _DistinctRows(n, const.size)
        self._states[i] = state
        self._consts[i] = const
        ctrl._state = self._states[i]  # views: the controller and the batch step the same state, and see the
        ctrl._const = self._consts[i]  # same constants (``follow_bias`` rewrites the bias schedule in them)
        self._shared[i] = True
        self._distinct.mark(i)

    def follow_bias(self, i: int, bias_rad_s: float, schedule: np.ndarray | None) -> None:
        """Env ``i``'s bias speed is decided during the run: observe ``bias_rad_s`` (ω0 now), follow ``schedule``.

        ``schedule``: the env's packed bias schedule when it was rewritten this step, else None.
        """
        self.bias_speed[i] = bias_rad_s / BIAS_SPEED_SCALE_RAD_S
        if schedule is not None:
            self.controllers[i].follow_bias(schedule)
            if self._distinct is not None:
                self._distinct.mark(i)

    def advance(self, i: int, observation: np.ndarray) -> None:
        """Env ``i`` stepped: its controller's command for the new observation."""
        self.base[i] = self.controllers[i].act(observation)
        if self.observe_error_memory:
            self.update_memory(np.array([i]), observation[None])
        if self.harmonic is not None:
            self.harmonic.update(np.array([i]), observation[None])

    def update_memory(self, rows: np.ndarray, observations: np.ndarray) -> None:
        """Filter the new observations into the error memory of the envs in ``rows``.

        With the table error z (``Obs.TABLE_ERROR``, units of 100 nm) and the cogging harmonics'
        sines and cosines of both encoder angles, each entry m of the five products
        ``z sin Nθ_s, z cos Nθ_s, z sin Nθ_n, z cos Nθ_n, z²`` follows the first-order low-pass
        ``m ← m + α (product − m)``, ``α = 1 − exp(−dt / ERROR_MEMORY_TAU_S)``, from 0 at each start.
        Elementwise float64 arithmetic: a row's values do not depend on the other rows.
        """
        z = observations[:, Obs.TABLE_ERROR, None].astype(np.float64)
        harmonics = observations[:, Obs.SIN_SCREW_COGGING:Obs.COS_NUT_COGGING + 1].astype(np.float64)
        products = np.concatenate([z * harmonics, z * z], axis=1)
        memory = self.memory[rows]
        memory += self._alpha * (products - memory)
        self.memory[rows] = memory

    def memory_observation(self) -> np.ndarray:
        """The observed error memory (n, 5), float32.

        Twice each filtered harmonic product (the error's in-phase and quadrature amplitude at each
        motor's cogging harmonic), then the square root of the filtered z² (the recent RMS error).
        """
        out = np.empty(self.memory.shape, dtype=np.float32)
        out[:, :-1] = 2.0 * self.memory[:, :-1]
        out[:, -1] = np.sqrt(self.memory[:, -1])
        return out

    def observation(self, obs: np.ndarray) -> np.ndarray:
        """The env's observations (n, N_OBS) with the base action and previous residual appended.

        With ``observe_bias_speed`` the episode's bias speed follows, then with ``observe_error_memory``
        the error memory (:meth:`memory_observation`), then the harmonic residual's amplitudes and demodulated
        errors (:meth:`HarmonicBank.observation`).
        """
        parts = [obs, self.base, self.previous.astype(np.float32)]
        if self.observe_bias_speed:
            parts.append(self.bias_speed)
        if self.observe_error_memory:
            parts.append(self.memory_observation())
        if self.harmonic is not None:
            parts.append(self.harmonic.observation())
        return np.concatenate(parts, axis=1)

    # ------------------------------------------------------------------ the batch step (vector env)
    def batch_commands(self, actions: Any, residual_scale: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The residual torques ``r`` (n, 2) of a batch of actions (n, action_size), and the commands (n, 2).

        One compiled pass validates and clips the actions, applies the harmonic law (a harmonic
        ``residual_action``) and forms ``base + residual_scale · r``: the numbers of :meth:`residual`, then
        :meth:`residual_torque`, then ``self.base.astype(np.float64) + residual_scale * r``, bit for bit.
        Also returns the actions as the compiled passes take them (checked, finite; :meth:`servo_pass` holds them
        through the later servo steps of the agent step).

        Raises
        ------
        InvalidActionError
            Before anything changes.
        """
        shape = (self.base.shape[0], self.action_size)
        if type(actions) is np.ndarray and actions.shape == shape and actions.dtype in _FAST_DTYPES:
            a = np.ascontiguousarray(actions, dtype=np.float64)  # exact; one compiled variant of the passes
        else:
            a = np.ascontiguousarray(check_action(actions, shape, "residual action"), dtype=np.float64)
        r, command = np.empty((shape[0], 2)), np.empty((shape[0], 2))
        bank = self.harmonic
        law = _NO_LAW if bank is None else (bank.code, *bank.law_arrays())
        if not _batch_commands(a, law[0], residual_scale, self.base, *law[1:], np.empty(shape[1]),
                               np.empty(shape[1]), r, command):
            raise InvalidActionError(f"residual action: non-finite value {np.asarray(a, dtype=np.float64).tolist()}; "
                                     "nothing was stepped")
        if self.rounding is not None:
            self.rounding.apply(command)
        return r, command, a

    def step_controllers(self, rows: np.ndarray, observations: np.ndarray) -> None:
        """The base commands of the envs in ``rows`` (int64 indices) for their new ``observations`` (n, N_OBS).

        One compiled controller step for all of them when the controllers allow it (float32 observations,
        converted exactly), else each controller's ``act``: the numbers of :meth:`advance`'s controller step.
        """
        if rows.size and self._states is not None and (self._shared.all() or self._shared[rows].all()):
            distinct = self._distinct
            distinct.update(self._consts, self._shared)
            _step_rows()(observations, self._states, distinct.table, distinct.rows, rows, self.base)
        else:
            for i in rows.tolist():
                self.base[i] = self.controllers[i].act(observations[i])

    def advance_batch(self, resetting: np.ndarray, terminated: np.ndarray, r: np.ndarray, weight: float,
                      task: np.ndarray, rewards: np.ndarray, observations: np.ndarray
                      ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The envs not in ``resetting`` stepped on the residual torques ``r``: their state, reward terms, observations.

        ``observations`` (n, N_OBS) float32 are the plants' new ones, ``task`` the batch's task rows after the
        step. The controllers, previous residuals, error memory and harmonic bank of the envs not in ``resetting``
        (those were started afresh) see their new observations, with the numbers of :meth:`advance` of each
        (:meth:`step_controllers`, then one compiled pass for the rest). Adds to ``rewards`` (n,) the smoothness
        term and the termination charge of ``residual_reward_terms`` (0 for the resetting envs) and returns both
        (n,), then the :meth:`observation` (n, ·) of every env.
        """
        n = resetting.shape[0]
        self.step_controllers(np.flatnonzero(~resetting) if resetting.any() else np.arange(n), observations)
        return self.finish_batch(resetting, terminated, r, weight, task, rewards, observations)

    def finish_batch(self, resetting: np.ndarray, terminated: np.ndarray, r: np.ndarray, weight: float,
                     task: np.ndarray, rewards: np.ndarray, observations: np.ndarray, servo_steps: int = 1
                     ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """:meth:`advance_batch` after the controllers have stepped: reward terms, residual state, observations.

        ``servo_steps``: the plant steps of one agent step (the termination charge counts agent steps).
        """
        n = resetting.shape[0]
        rate, extra, out = np.empty(n), np.empty(n), np.empty((n, self._observation_size(observations)), np.float32)
        harmonic = _NO_BANK if self.harmonic is None else (True, *self.harmonic.observe_arrays())
        _batch_advance(resetting, terminated, r, weight, task, servo_steps, rewards, rate, extra, observations,
                       self.base, self.previous, self.observe_bias_speed, self.bias_speed, self.observe_error_memory,
                       self._alpha, self.memory, *harmonic, out)
        return rate, extra, out

    def servo_pass(self, first: bool, last: bool, running: np.ndarray, stopped: np.ndarray, task: np.ndarray,
                   totals: np.ndarray, actions: np.ndarray, residual_scale: float, applied: np.ndarray,
                   observations: np.ndarray, r: np.ndarray, command: np.ndarray) -> None:
        """After one servo step inside an agent step: rewards so far, ended envs, the next servo step's commands.

        ``running`` (n,) bool: the envs that took this servo step (updated: the ones whose episode ended drop
        out, and are marked in ``stopped`` unless ``last``); ``totals`` (n, 5): each env's sums of the core's
        reward and its four terms over the servo steps so far; ``actions``: the agent's held actions as
        :meth:`batch_commands` returned them; ``applied`` (n, 2) float32: the base command of each env's latest
        servo step; ``r``, ``command`` (n, 2): the residual torques and commands, rewritten for the next servo
        step (the harmonic law steps once more at the servo period). The controllers have stepped on the new
        ``observations`` already (:meth:`step_controllers`). One compiled pass (:func:`_servo_pass`).
        """
        bank = self.harmonic
        observe = _NO_BANK if bank is None else (True, *bank.observe_arrays())
        law = _NO_LAW if bank is None else (bank.code, *bank.law_arrays())
        k = actions.shape[1]
        _servo_pass(first, last, running, stopped, task, totals, actions, residual_scale, self.base, applied,
                    observations, self.observe_error_memory, self._alpha, self.memory, *observe, law[0], law[3],
                    law[4], law[5], law[6], np.empty(k), np.empty(k), r, command)  # the law's gate is observe's
        if self.rounding is not None and not last:  # the next servo step's commands of the envs still running
            self.rounding.apply(command, np.flatnonzero(running))

    def _observation_size(self, obs: np.ndarray) -> int:
        """The size of an observation of :meth:`observation` on the plants' observations ``obs`` (n, N_OBS)."""
        size = obs.shape[1] + 4 + self.observe_bias_speed + (self.memory.shape[1] if self.observe_error_memory else 0)
        return size + (0 if self.harmonic is None else 2 * self.harmonic.amplitudes.shape[1])

    def batch_observation(self, obs: np.ndarray) -> np.ndarray:
        """:meth:`observation` of the plants' observations ``obs`` (n, N_OBS) float32, in one compiled pass."""
        bank = self.harmonic
        amplitudes, demodulated = (bank.amplitudes, bank.demodulated) if bank is not None else (_EMPTY_2D, _EMPTY_2D)
        out = np.empty((obs.shape[0], self._observation_size(obs)), dtype=np.float32)
        _batch_observation(obs, self.base, self.previous, self.observe_bias_speed, self.bias_speed,
                           self.observe_error_memory, self.memory, amplitudes, demodulated, out)
        return out

    def output(self, i: int, command: np.ndarray) -> np.ndarray:
        """Env ``i``'s total command (2,) float64 as the drive gets it: through :attr:`rounding`, if any."""
        if self.rounding is None:
            return command
        rows = command[None]
        self.rounding.apply(rows, self._rows[i:i + 1])
        return rows[0]

    def residual_torque(self, residual: np.ndarray) -> np.ndarray:
        """The residual torques, (2,) or (n, 2), of validated actions, (action_size,) or (n, action_size).

        For a torque residual, the actions themselves; for a harmonic one, the harmonic bank's torques (its
        amplitudes follow the actions).
        """
        if self.harmonic is None:
            return residual
        if residual.ndim == 1:  # one env
            return self.harmonic.torque(residual[None])[0]
        return self.harmonic.torque(residual)

    @staticmethod
    def residual(action: Any, shape: tuple[int, ...]) -> np.ndarray:
        """Validated residual as float64: real numbers (``check_action``), finite, of ``shape``, clipped to [-1, 1].

        Raises
        ------
        InvalidActionError
            Before anything changes.
        """
        if shape == (2,) and type(action) is np.ndarray and action.shape == (2,) and action.dtype.kind == "f":
            r0, r1 = float(action[0]), float(action[1])  # fast path of the single env (plain floats)
            if not (math.isfinite(r0) and math.isfinite(r1)):
                raise InvalidActionError(f"residual action: non-finite value {[r0, r1]}; nothing was stepped")
            return np.array([min(1.0, max(-1.0, r0)), min(1.0, max(-1.0, r1))])
        r = check_action(action, shape, "residual action")
        out = np.empty(shape)
        if not _clip_finite(np.ascontiguousarray(r).reshape(-1), out.reshape(-1)):  # one compiled pass: check, clip
            raise InvalidActionError(f"residual action: non-finite value {r.tolist()}; nothing was stepped")
        return out
