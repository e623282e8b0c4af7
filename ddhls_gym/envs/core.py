"""The tracking task on a batch of plants: observation, reward, termination (numpy + numba, no gymnasium).

Both the single environment (n = 1) and the batched vector environment run this one core, so their
numbers are identical by construction. Units are SI inside; the observation's layout and scales are
those of :mod:`ddhls_gym.task.observation`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numba import njit, prange, set_num_threads

from ddhls_gym.errors import ConfigError, InvalidActionError
from ddhls_gym.physics import layout as L
from ddhls_gym.physics.bias_schedule import SCHEDULE_SIZE, bias_angle_at, bias_at
from ddhls_gym.physics.compliant import step_range_compliant
from ddhls_gym.physics.kernel import first_bad_input, step_one
from ddhls_gym.physics.params import PlantParams, real_number, show_value
from ddhls_gym.physics.plant import Plant
from ddhls_gym.task.metrics import METRIC_KEYS, SETTLE_S, tracking_metrics_windows
from ddhls_gym.task.observation import (
    ACCEL_SCALE_M_S2,
    ERROR_SCALE_M,
    N_OBS,
    OBS_LOW,
    PREVIEW,
    SPEED_SCALE_M_S,
    TEMPERATURE_OFFSET_C,
    TEMPERATURE_SCALE_K,
    Obs,
)
from ddhls_gym.task.reference_kernel import N_COEFFICIENTS, fill_page, fill_pages
from ddhls_gym.task.references import Reference

__all__ = ["RewardWeights", "TaskBatch", "TaskLimits", "check_action", "episode_steps"]

REWARD_TERMS = ("tracking", "effort", "rate", "termination")
# termination-reason codes
TERMINATION_REASONS = ("", "travel", "overspeed", "tracking_error", "oil_temperature")


#: Largest reward weight: the termination penalty (the worst step reward times the steps left) stays finite.
MAX_REWARD_WEIGHT = 1e12
#: Kinds of numpy dtype an action may have: real numbers (float, signed and unsigned integer).
_REAL_KINDS = "fiu"


def check_action(action: Any, shape: tuple[int, ...], what: str = "action") -> np.ndarray:
    """An environment's action as a float64 array of ``shape``, or `InvalidActionError`.

    Real numbers only: a complex, boolean, string or object array, a ragged sequence or another shape is
    refused, never cast (a complex action would lose its imaginary part). Non-finite values are checked
    where the action is used (the compiled step), also before anything changes.

    Parameters
    ----------
    action : array_like
        The agent's action.
    shape : tuple of int
        The action space's shape.
    what : str
        Its name in the message.

    Returns
    -------
    numpy.ndarray
        ``action`` itself when it is already float64, else a float64 copy.

    Raises
    ------
    InvalidActionError
    """
    if type(action) is np.ndarray:
        a = action
    else:
        try:
            a = np.asarray(action)
        except (TypeError, ValueError) as exc:  # a ragged sequence, an object numpy cannot hold
            raise InvalidActionError(f"{what}: expected an array of real numbers of shape {shape}, got "
                                     f"{show_value(action)}") from exc
    if a.dtype.kind not in _REAL_KINDS:
        raise InvalidActionError(f"{what}: expected real numbers (float or integer) of shape {shape}, got an array of "
                                 f"dtype {a.dtype} ({show_value(action)}); nothing was stepped")
    if a.shape != shape:
        raise InvalidActionError(f"{what}: expected shape {shape}, got {a.shape}; nothing was stepped")
    return a if a.dtype is _FLOAT64 else a.astype(np.float64)


_FLOAT64 = np.dtype(np.float64)


@dataclass(frozen=True)
class TaskLimits:
    """Safety limits that terminate an episode."""

    travel_m: float = 0.05
    max_speed_rad_s: float = 314.0
    max_error_m: float = 20e-6
    max_oil_temperature_c: float = 60.0

    def __post_init__(self) -> None:
        for name in ("travel_m", "max_speed_rad_s", "max_error_m", "max_oil_temperature_c"):
            value = getattr(self, name)
            if not (real_number(value, f"limits.{name}") > 0):
                raise ConfigError(f"limits.{name} = {value!r}: must be finite and > 0")


@dataclass(frozen=True)
class RewardWeights:
    """``r = −min((e/100 nm)², cap) − effort·|a|²/2 − rate·|a − a_prev|²/2``."""

    cap: float = 100.0
    effort: float = 1e-3
    rate: float = 1e-2

    def __post_init__(self) -> None:
        for name in ("cap", "effort", "rate"):
            value = getattr(self, name)
            value = real_number(value, f"reward.{name}")
            if not value >= 0:
                raise ConfigError(f"reward.{name} = {value!r}: must be finite and >= 0")
            if value > MAX_REWARD_WEIGHT:
                raise ConfigError(f"reward.{name} = {value!r}: must be <= {MAX_REWARD_WEIGHT:g} (the termination "
                                  "penalty, the worst step reward times the steps left, must stay finite)")

    @property
    def min_step_reward(self) -> float:
        """The most negative reward of one step (actions in [-1, 1])."""
        return -(self.cap + self.effort + 4.0 * self.rate)


# per-env task row (float64); T_ESCALE: the tracking term's error scale [m] (0: ERROR_SCALE_M); T_SCHED starts the
# packed bias schedule (``physics.bias_schedule``; 0 knots: constant)
(T_STEP, T_EPISODE, T_BIAS, T_PENC_S, T_PENC_N, T_PACT_S, T_PACT_N, T_REWARD, T_R_TRACK, T_R_EFF, T_R_RATE,
 T_R_TERM, T_TERMINATED, T_TRUNCATED, T_REASON, T_ACTIVE, T_ESCALE, T_SCHED) = range(18)
N_TASK = T_SCHED + SCHEDULE_SIZE
# per-env info row (float64), SI units
(I_TIME, I_XREF, I_X, I_ERR, I_ERR_MEAS, I_WS, I_WN, I_TAU_S, I_TAU_N, I_T_NUT, I_T_HB, I_MU_NUT, I_MU_HB,
 I_F_BS, I_F_G, I_F_BN, I_F_NUT, I_F_HB, I_F_MS, I_F_MN, I_T_IN) = range(21)
N_INFO = 21
# constants row: limits then reward weights
(C_TRAVEL, C_SPEED, C_ERROR, C_TEMP, C_CAP, C_EFFORT, C_RATE, C_MIN_STEP) = range(8)


#: Reference rows sampled at reset; later chunks double (see ``TaskBatch.reset_env``).
FIRST_CHUNK = 64
#: Plants per task of the threaded step (a multiple of the lanes' block; the split never changes a number).
_CHUNK = 64
_ALL_FILLED = 1 << 62  # steps left of an env that holds its whole reference


def _compiled_kind(reference: Reference) -> bool:
    """Whether ``reference`` is sampled by the compiled kernel (an analytic kind, neither method overridden)."""
    kind = type(reference)
    return reference.CODE is not None and kind._eval is Reference._eval and kind.sample is Reference.sample


#: The kind code of each reference class met so far (−1: sampled in Python), by :func:`_compiled_kind`.
_COMPILED_KINDS: dict[type, int] = {}


def episode_steps(reference: Reference, dt: float) -> int:
    """Plant steps of an episode on ``reference`` at the plant step ``dt`` (its duration, at least one)."""
    return max(1, round(reference.duration_s / dt))


@njit(cache=True, error_model="numpy", _nrt=False)
def env_step(state, packed, drivetrain, queue, compliant, inputs, actions, keys, outputs, task, refs, obs, info,
             consts) -> int:
    # pragma: no cover - compiled
    """Step every active env: plant kernel, then reward, termination, observation and info rows.

    ``inputs`` holds the actions; with a computation delay (``queue`` of depth d > 0) they join each
    env's queue of commands in flight and the oldest is applied (``actions`` keeps what the agent
    commanded, for the effort and rate terms). ``compliant`` selects the compliant drive train's kernel.
    An inactive env (``task[i, T_ACTIVE] == 0``) does not move: neither its plant nor its queue.
    Returns the plant kernel's code (0, or 1 + index of an env with a non-finite action; nothing moved).
    """
    code = _queue_commands(queue, inputs, actions, task)
    if code == 0:
        code = first_bad_input(inputs)
    if code != 0:
        return code
    _step_plants(state, packed, drivetrain, compliant, inputs, keys, outputs, task, np.int64(0), state.shape[0])
    commanded = actions if queue.shape[1] > 0 else inputs
    for i in range(state.shape[0]):
        _finish_row(i, state, packed, outputs, task, refs, obs, info, consts, commanded)
    return 0


@njit(cache=True, error_model="numpy", parallel=True)
def env_step_threaded(state, packed, drivetrain, queue, compliant, inputs, actions, keys, outputs, task, refs, obs,
                      info, consts) -> int:
    # pragma: no cover - compiled
    """:func:`env_step` with the envs shared among numba's threads, bit for bit the same (envs are independent).

    The queues and the input check run first on the calling thread, so a bad action still moves nothing;
    then the threads step the plants (the same compiled plant step as the serial batch), then the rows.
    """
    code = _queue_commands(queue, inputs, actions, task)
    if code == 0:
        code = first_bad_input(inputs)
    if code != 0:
        return code
    n = state.shape[0]
    for c in prange((n + _CHUNK - 1) // _CHUNK):  # all plants, then all rows (one fused loop measured ~10 % slower)
        lo = c * _CHUNK
        _step_plants(state, packed, drivetrain, compliant, inputs, keys, outputs, task, lo, min(n, lo + _CHUNK))
    commanded = actions if queue.shape[1] > 0 else inputs
    for i in prange(n):  # prange counts in uint64: int64, as the serial step, for one compiled row step
        _finish_row(np.int64(i), state, packed, outputs, task, refs, obs, info, consts, commanded)
    return 0


@njit(cache=True, error_model="numpy", inline="always")
def _step_plants(state, packed, drivetrain, compliant, inputs, keys, outputs, task, lo, hi) -> None:
    # pragma: no cover - compiled
    """Advance the plants of the active envs among ``lo … hi − 1`` one plant step (inputs already checked).

    The compliant kernel takes each run of consecutive active envs as one range; a plant's numbers depend only
    on that plant, so skipping the inactive ones changes no bit of the others.
    """
    if compliant:
        start = lo
        while start < hi:
            if task[start, T_ACTIVE] == 0.0:
                start += 1
                continue
            stop = start + 1
            while stop < hi and task[stop, T_ACTIVE] != 0.0:
                stop += 1
            step_range_compliant(state, packed, drivetrain, inputs, keys, outputs, start, stop)
            start = stop
    else:
        for i in range(lo, hi):
            if task[i, T_ACTIVE] != 0.0:
                step_one(state[i], packed[i], inputs[i], keys[i], outputs[i])


@njit(cache=True, error_model="numpy", inline="always")
def _queue_commands(queue, inputs, actions, task) -> int:  # pragma: no cover - compiled
    """Zero the commands of inactive envs; with a delay queue, push each active env's action and apply the oldest.

    With a queue, every action is checked first (1 + index of the first non-finite one is returned and
    no queue moves); without one the caller checks them. An inactive env's queue does not move.
    """
    n = inputs.shape[0]
    for i in range(n):
        if task[i, T_ACTIVE] == 0.0:
            inputs[i, 0] = 0.0
            inputs[i, 1] = 0.0
    depth = queue.shape[1]
    if depth > 0:  # check everything first: a bad action must leave the queues untouched
        for i in range(n):
            for j in range(3):
                if not math.isfinite(inputs[i, j]):
                    return i + 1
        for i in range(n):
            if task[i, T_ACTIVE] == 0.0:
                continue
            actions[i, 0], actions[i, 1] = inputs[i, 0], inputs[i, 1]
            inputs[i, 0], inputs[i, 1] = queue[i, 0, 0], queue[i, 0, 1]
            for j in range(depth - 1):
                queue[i, j, 0], queue[i, j, 1] = queue[i, j + 1, 0], queue[i, j + 1, 1]
            queue[i, depth - 1, 0], queue[i, depth - 1, 1] = actions[i, 0], actions[i, 1]
    return 0


@njit(cache=True, error_model="numpy", inline="always")
def _finish_row(i, state, packed, outputs, task, refs, obs, info, consts, commanded) -> None:
    # pragma: no cover - compiled
    """Reward, termination, observation and info row of env ``i`` after its plant step (inactive: nothing)."""
    if task[i, T_ACTIVE] == 0.0:
        return
    k = int(task[i, T_STEP]) + 1
    task[i, T_STEP] = k
    x_true = _table_position(state[i], packed[i])
    x_ref = refs[i, k, 0]
    e_true = x_ref - x_true
    refs[i, k, 3] = e_true
    scale = task[i, T_ESCALE]
    z = e_true / (scale if scale > 0.0 else ERROR_SCALE_M)
    r_track = -min(z * z, consts[C_CAP])
    a0 = min(1.0, max(-1.0, commanded[i, 0]))
    a1 = min(1.0, max(-1.0, commanded[i, 1]))
    d0, d1 = a0 - task[i, T_PACT_S], a1 - task[i, T_PACT_N]
    r_eff = -0.5 * consts[C_EFFORT] * (a0 * a0 + a1 * a1)
    r_rate = -0.5 * consts[C_RATE] * (d0 * d0 + d1 * d1)
    w_n = state[i, L.S_OMEGA_N]
    w_s = w_n + state[i, L.S_OMEGA_R]
    reason = 0.0
    if abs(x_true) > consts[C_TRAVEL]:
        reason = 1.0
    elif abs(w_s) > consts[C_SPEED] or abs(w_n) > consts[C_SPEED]:
        reason = 2.0
    elif abs(e_true) > consts[C_ERROR]:
        reason = 3.0
    elif state[i, L.S_T_NUT] > consts[C_TEMP] or state[i, L.S_T_HB] > consts[C_TEMP]:
        reason = 4.0
    r_term = consts[C_MIN_STEP] * (task[i, T_EPISODE] - k) if reason != 0.0 else 0.0
    task[i, T_REASON] = reason
    task[i, T_TERMINATED] = 1.0 if reason != 0.0 else 0.0
    task[i, T_TRUNCATED] = 1.0 if (reason == 0.0 and k >= task[i, T_EPISODE]) else 0.0
    task[i, T_R_TRACK], task[i, T_R_EFF], task[i, T_R_RATE], task[i, T_R_TERM] = r_track, r_eff, r_rate, r_term
    task[i, T_REWARD] = r_track + r_eff + r_rate + r_term
    task[i, T_PACT_S], task[i, T_PACT_N] = a0, a1
    observe(i, state, packed, outputs, task, refs, obs, info)


@njit(cache=True, error_model="numpy", inline="always")
def _table_position(st: np.ndarray, pk: np.ndarray) -> float:  # pragma: no cover - compiled
    """True table position [m]: p φ less the axial deflection plus the screw's thermal growth (both 0 when off)."""
    return (pk[L.P_LEAD] * st[L.S_PHI] - st[L.S_DEFL]) + pk[L.P_GROWTH] * (st[L.S_T_NUT] - pk[L.P_GROWTH_T0])


@njit(cache=True, error_model="numpy", inline="always")
def _harmonic(s: float, c: float, k: int) -> tuple[float, float]:  # pragma: no cover - compiled
    """(sin kθ, cos kθ) from (sin θ, cos θ) by binary powering of cos θ + i sin θ (error ~ k·ulp)."""
    rs, rc = 0.0, 1.0
    bs, bc = s, c
    while k > 0:
        if k & 1:
            rs, rc = rs * bc + rc * bs, rc * bc - rs * bs
        bs, bc = 2.0 * bs * bc, bc * bc - bs * bs
        k >>= 1
    return rs, rc


@njit(cache=True, error_model="numpy", _nrt=False)
def start_tasks(rows, steps, w0, w_s, dt, schedules, scheduled, state, packed, outputs, task, refs, obs, info
                ) -> None:  # pragma: no cover - compiled
    """:func:`start_task` of row ``rows[j]`` with the j-th entries (``schedules[j]`` if ``scheduled[j]``)."""
    for j in range(rows.shape[0]):
        schedule = schedules[j] if scheduled[j] else schedules[j, :0]
        start_task(rows[j], steps[j], w0[j], w_s[j], dt, schedule, state, packed, outputs, task, refs, obs, info)


#: ``start_task``'s schedule argument for a constant bias speed.
_NO_SCHEDULE = np.zeros(0)


@njit(cache=True, error_model="numpy", _nrt=False)
def start_task(i, steps, w0, w_s, dt, schedule, state, packed, outputs, task, refs, obs, info
               ) -> None:  # pragma: no cover - compiled
    """Task row ``i`` at the start of an episode of ``steps`` periods on a freshly reset plant, then its observation.

    The bias speed is ``w0`` (and the packed ``schedule``, or an empty array), the screw's start speed
    ``w_s``; the previous encoder readings are those one period before the start at these speeds, and
    the previous action is the one holding the start's torques.
    """
    t = task[i]
    t[:] = 0.0
    t[T_EPISODE] = steps
    t[T_BIAS] = w0
    t[T_ACTIVE] = 1.0
    for j in range(schedule.shape[0]):
        t[T_SCHED + j] = schedule[j]
    t[T_PENC_S] = outputs[i, L.O_ENC_S] - w_s * dt
    t[T_PENC_N] = outputs[i, L.O_ENC_N] - w0 * dt
    t[T_PACT_S] = state[i, L.S_TM_S] / packed[i, L.P_MOTOR_S + L.M_TPEAK]
    t[T_PACT_N] = state[i, L.S_TM_N] / packed[i, L.P_MOTOR_N + L.M_TPEAK]
    observe(i, state, packed, outputs, task, refs, obs, info)


@njit(cache=True, error_model="numpy", _nrt=False)
def observe(i, state, packed, outputs, task, refs, obs, info) -> None:  # pragma: no cover - compiled
    """Fill env ``i``'s observation and info rows from its plant row and reference (encoder memory updated)."""
    k = int(task[i, T_STEP])
    dt = packed[i, L.P_DT]
    p = packed[i, L.P_LEAD]
    t = k * dt
    out = outputs[i]
    enc_s, enc_n = out[L.O_ENC_S], out[L.O_ENC_N]
    if task[i, T_SCHED] > 0.0:  # a bias schedule: ω0 and the nut's reference angle at this step's time
        schedule = task[i, T_SCHED:T_SCHED + SCHEDULE_SIZE]
        w0 = bias_at(schedule, t)
        task[i, T_BIAS] = w0
        theta0 = bias_angle_at(schedule, t)
    else:
        w0 = task[i, T_BIAS]
        theta0 = w0 * t
    x_d = refs[i, k, 0]
    v_d = refs[i, k, 1]
    w_s_hat = (enc_s - task[i, T_PENC_S]) / dt
    w_n_hat = (enc_n - task[i, T_PENC_N]) / dt
    task[i, T_PENC_S], task[i, T_PENC_N] = enc_s, enc_n
    inv_e = 1.0 / ERROR_SCALE_M
    inv_v = 1.0 / SPEED_SCALE_M_S
    o = obs[i]
    o[Obs.TABLE_ERROR] = (x_d - out[L.O_GRATING]) * inv_e
    o[Obs.NUT_ERROR] = p * (theta0 - enc_n) * inv_e
    o[Obs.SCREW_SPEED_ERROR] = p * (w0 + v_d / p - w_s_hat) * inv_v
    o[Obs.NUT_SPEED_ERROR] = p * (w0 - w_n_hat) * inv_v
    o[Obs.REFERENCE_VELOCITY] = v_d * inv_v
    o[Obs.REFERENCE_ACCELERATION] = refs[i, k, 2] / ACCEL_SCALE_M_S2
    for j in range(PREVIEW):
        o[Obs.PREVIEW_1 + j] = (refs[i, k + 1 + j, 0] - x_d) * inv_e
    o[Obs.SIN_SCREW], o[Obs.COS_SCREW] = math.sin(enc_s), math.cos(enc_s)
    o[Obs.SIN_NUT], o[Obs.COS_NUT] = math.sin(enc_n), math.cos(enc_n)
    o[Obs.SIN_SCREW_COGGING], o[Obs.COS_SCREW_COGGING] = _harmonic(
        o[Obs.SIN_SCREW], o[Obs.COS_SCREW], int(packed[i, L.P_MOTOR_S + L.M_COG_K]))
    o[Obs.SIN_NUT_COGGING], o[Obs.COS_NUT_COGGING] = _harmonic(
        o[Obs.SIN_NUT], o[Obs.COS_NUT], int(packed[i, L.P_MOTOR_N + L.M_COG_K]))
    o[Obs.OIL_TEMP_THREAD_FILM] = (out[L.O_TEMP_NUT] - TEMPERATURE_OFFSET_C) / TEMPERATURE_SCALE_K
    o[Obs.OIL_TEMP_NUT_BEARINGS] = (out[L.O_TEMP_HB] - TEMPERATURE_OFFSET_C) / TEMPERATURE_SCALE_K
    o[Obs.PREVIOUS_ACTION_SCREW], o[Obs.PREVIOUS_ACTION_NUT] = task[i, T_PACT_S], task[i, T_PACT_N]
    for j in range(o.shape[0]):
        o[j] = min(max(o[j], _OBS_LOW[j]), -_OBS_LOW[j])
    st = state[i]
    f = info[i]
    x = _table_position(st, packed[i])
    f[I_TIME], f[I_XREF], f[I_X], f[I_ERR], f[I_ERR_MEAS] = t, x_d, x, x_d - x, x_d - out[L.O_GRATING]
    f[I_WS], f[I_WN] = st[L.S_OMEGA_N] + st[L.S_OMEGA_R], st[L.S_OMEGA_N]
    f[I_TAU_S], f[I_TAU_N] = out[L.O_TAU_S], out[L.O_TAU_N]
    f[I_T_NUT], f[I_T_HB], f[I_MU_NUT], f[I_MU_HB] = st[L.S_T_NUT], st[L.S_T_HB], out[L.O_MU_NUT], out[L.O_MU_HB]
    f[I_F_BS], f[I_F_G], f[I_F_BN] = out[L.O_F_BS], p * out[L.O_F_G], out[L.O_F_BN]
    f[I_F_NUT], f[I_F_HB] = out[L.O_F_NUT], out[L.O_F_HB]
    f[I_F_MS], f[I_F_MN], f[I_T_IN] = out[L.O_F_MS], out[L.O_F_MN], st[L.S_T_IN]


_OBS_LOW = OBS_LOW.astype(np.float64)


class TaskBatch:
    """N tracking tasks on a batched plant; reset individually, stepped together.

    Parameters
    ----------
    n : int
        Number of environments.
    drive_mode : {"dual", "single"}
    base_params : PlantParams
        Plant parameters before randomisation.
    limits, weights : TaskLimits, RewardWeights
    settle_s : float
        Start of the metrics window after each reset [s].
    version : int
        The environment's version: 1 keeps ``DDHLS-v1``'s ``info`` keys (torques ``_nm``); 2 names
        torques ``_n_m`` and adds the motors' bearing friction and the supply temperature.
    """

    def __init__(self, n: int, drive_mode: str, base_params: PlantParams, limits: TaskLimits,
                 weights: RewardWeights, settle_s: float = SETTLE_S, version: int = 2) -> None:
        self.n = n
        self.version = version
        self.drive_mode = drive_mode
        self.limits = limits
        self.weights = weights
        self.plant = Plant(base_params, n=n, drive_mode=drive_mode)
        #: numba threads that share the envs in :meth:`step` (1: the calling thread alone; same bits either way)
        self.threads = 1
        self.dt = self.plant.dt
        self.settle_steps = max(0, round(settle_s / self.dt))
        self.capacity = 0
        # per env and step: reference x, v, a and the logged true error (one page per env and step)
        self.refs = np.zeros((n, 0, 4))
        self.task = np.zeros((n, N_TASK))
        self.obs = np.zeros((n, N_OBS), dtype=np.float32)
        # row-major, as every other batch array: one compiled variant of the step for one env and for many
        # (``info_batch`` copies it column-major to hand out each key's column)
        self.info = np.zeros((n, N_INFO))
        self._actions = np.zeros((n, 2))  # what the agent commanded, when a computation delay holds it back
        self.references: list[Reference | None] = [None] * n
        # each page's kind code and coefficients for the compiled evaluation (code −1: sampled in Python)
        self._codes = np.full(n, -1, dtype=np.int64)
        self._coefficients = np.zeros((n, N_COEFFICIENTS))
        # reference samples are filled lazily, in chunks that double: rows valid, rows needed per env
        self.filled = np.zeros(n, dtype=np.int64)
        self.needed = np.zeros(n, dtype=np.int64)
        self._countdown = 0  # steps every active env can take before one needs more samples
        self.consts = np.array([limits.travel_m, limits.max_speed_rad_s, limits.max_error_m,
                                limits.max_oil_temperature_c, weights.cap, weights.effort, weights.rate,
                                weights.min_step_reward])

    def _ensure_capacity(self, length: int) -> None:
        if length <= self.capacity:
            return
        new = max(length, int(self.capacity * 1.5))
        refs = np.zeros((self.n, new, 4))
        refs[:, :self.capacity] = self.refs
        self.refs, self.capacity = refs, new

    def reset_env(self, i: int, reference: Reference, params: PlantParams, *, bias_rad_s: float,
                  oil_temperature_c: float | None, table_force_n: float, noise_key: int,
                  bias_schedule: np.ndarray | None = None) -> None:
        """Start env ``i`` on ``reference`` with plant ``params`` at its bias speed.

        ``bias_schedule`` (packed, ``physics.bias_schedule``; dual drive only) makes the bias speed follow
        it from ``bias_rad_s``, its value at t = 0.

        The reference is sampled lazily: the first ``FIRST_CHUNK`` plant steps now, more (in
        chunks that double) as the episode reaches them, so an episode that ends early never pays for
        the rest. A chunk holds exactly the values of one ``reference.sample`` of the whole episode.
        """
        dt = self.dt
        steps = episode_steps(reference, dt)
        needed = steps + 2 + PREVIEW  # the last step's preview reads row steps + 1 + PREVIEW
        if needed > self.capacity:
            self._ensure_capacity(needed)
        w0 = bias_rad_s if self.drive_mode == "dual" else 0.0
        filled = self._open_page(i, reference, steps, fill_compiled=True)
        w_s = w0 + float(self.refs[i, 0, 1]) / params.lead_ratio
        plant = self.plant
        plant.reset_one(i, omega_screw=w_s, omega_nut=w0, position_m=0.0, oil_temperature_c=oil_temperature_c,
                        steady=True, noise_key=noise_key, params=params)
        plant.inputs[i, L.U_FORCE] = table_force_n
        schedule = bias_schedule if bias_schedule is not None and self.drive_mode == "dual" else _NO_SCHEDULE
        start_task(i, float(steps), w0, w_s, dt, schedule, plant.state, plant.packed, plant.outputs, self.task,
                   self.refs, self.obs, self.info)
        left = _ALL_FILLED if filled >= needed else filled - PREVIEW - 1  # ``_steps_left_rows`` at step 0
        if left < self._countdown:
            self._countdown = left

    def _open_page(self, i: int, reference: Reference, steps: int, fill_compiled: bool) -> int:
        """Give env ``i`` the reference of an episode of ``steps`` periods and sample its first chunk.

        Its kind code is the compiled kind's (its coefficients written to the page's row), or −1 for a
        reference sampled in Python. A compiled kind's first chunk is left to the caller unless
        ``fill_compiled`` (``reset_envs`` samples them all in one call). Returns the number of valid rows.
        """
        needed = steps + 2 + PREVIEW
        self.references[i] = reference
        self.needed[i] = needed
        kind = type(reference)
        code = _COMPILED_KINDS.get(kind)
        if code is None:
            code = _COMPILED_KINDS[kind] = reference.CODE if _compiled_kind(reference) else -1
        self._codes[i] = code
        if code < 0:
            self.filled[i] = 0
            return self._fill(i, FIRST_CHUNK)
        reference.write_coefficients(self._coefficients[i])
        if fill_compiled:
            return self._fill_analytic(i, code, 0, needed, FIRST_CHUNK)
        self.filled[i] = 0
        return 0

    def reset_envs(self, rows: Sequence[int], references: Sequence[Reference], params: Sequence[PlantParams], *,
                   bias_rad_s: Sequence[float], oil_temperature_c: Sequence[float | None],
                   table_force_n: Sequence[float], noise_key: Sequence[int],
                   bias_schedule: Sequence[np.ndarray | None]) -> None:
        """:meth:`reset_env` of each env in ``rows``, with the arguments at the same position of each sequence.

        The plants start in one :meth:`Plant.reset_rows`, and the task rows and first observations are
        set in one compiled call: the same numbers as one ``reset_env`` per env.
        """
        dt, dual = self.dt, self.drive_mode == "dual"
        steps = [episode_steps(reference, dt) for reference in references]
        self._ensure_capacity(max(steps) + 2 + PREVIEW)
        count = len(rows)
        rows_arr = np.fromiter(rows, np.int64, count)
        # the pages: the first chunks of the analytic kinds in one compiled call, the others one by one
        for j, i in enumerate(rows):
            self._open_page(i, references[j], steps[j], fill_compiled=False)
        self._fill_compiled(rows_arr[self._codes[rows_arr] >= 0], FIRST_CHUNK)
        w0 = np.array(bias_rad_s, dtype=np.float64) if dual else np.zeros(count)
        w_s = w0 + self.refs[rows_arr, 0, 1] / np.array([prm.lead_ratio for prm in params])
        schedules = np.zeros((count, SCHEDULE_SIZE))
        scheduled = np.zeros(count, dtype=np.bool_)
        for j, schedule in enumerate(bias_schedule):
            if dual and schedule is not None:
                schedules[j], scheduled[j] = schedule, True
        plant = self.plant
        plant.reset_rows(rows, omega_screw=w_s.tolist(), omega_nut=w0.tolist(), position_m=[0.0] * count,
                         oil_temperature_c=oil_temperature_c, steady=True, noise_keys=noise_key, params=params)
        plant.inputs[rows_arr, L.U_FORCE] = table_force_n
        start_tasks(rows_arr, np.array(steps, dtype=np.float64), w0, w_s, dt, schedules, scheduled, plant.state,
                    plant.packed, plant.outputs, self.task, self.refs, self.obs, self.info)
        self._countdown = min(self._countdown, int(self._steps_left_rows(rows_arr).min()))

    def _fill(self, i: int, rows: int) -> int:
        """Make at least ``rows`` reference rows of env ``i`` valid (all of them for a ``sample`` override).

        Returns the number of valid rows.
        """
        code, start, n = int(self._codes[i]), int(self.filled[i]), int(self.needed[i])
        if code >= 0:
            return self._fill_analytic(i, code, start, n, rows)
        reference = self.references[i]
        own_sample = type(reference).sample is not Reference.sample
        stop = n if own_sample else min(n, max(rows, 2 * start))
        if stop <= start:
            return start
        if own_sample:  # samples that depend on their neighbours (a CSV's differences): the whole episode
            x, v, a = reference.sample(self.dt, n)
        else:
            x, v, a = reference.sample_range(self.dt, start, stop)
        block = self.refs[i, start:stop]
        block[:, 0], block[:, 1], block[:, 2] = x[-(stop - start):], v[-(stop - start):], a[-(stop - start):]
        block[:, 3] = 0.0
        self.filled[i] = stop
        return stop

    def _fill_analytic(self, i: int, code: int, start: int, n: int, rows: int) -> int:
        """:meth:`_fill` of an analytic kind (code ``code``, ``start`` rows valid of ``n``): compiled, into the page."""
        stop = min(n, max(rows, 2 * start))
        if stop > start:
            fill_page(i, code, self._coefficients, self.dt, start, stop, self.refs)
            self.filled[i] = stop
        return max(start, stop)

    def _fill_compiled(self, rows: np.ndarray, minimum: int) -> None:
        """:meth:`_fill` ``(i, minimum)`` of every env in ``rows`` (analytic kinds only) in one compiled call."""
        if rows.size == 0:
            return
        starts = self.filled[rows]
        stops = np.minimum(self.needed[rows], np.maximum(minimum, 2 * starts))
        fill_pages(rows, self._codes[rows], self._coefficients[rows], self.dt, starts, stops, self.refs)
        self.filled[rows] = stops

    def _steps_left_rows(self, rows: np.ndarray) -> np.ndarray:
        """Steps each env in ``rows`` can take before it needs more reference rows (a large number when it has all)."""
        left = self.filled[rows] - self.task[rows, T_STEP].astype(np.int64) - (PREVIEW + 1)
        return np.where(self.filled[rows] >= self.needed[rows], _ALL_FILLED, left)

    def _refill(self) -> None:
        """Extend every active env within ``FIRST_CHUNK`` steps of its last reference row; reset the countdown.

        Extending early changes no value (a chunk holds the rows one whole sample would), and extending
        all envs near their end at once keeps refills rare when the envs' episodes are out of phase.
        """
        left = self._steps_left_rows(np.arange(self.n))
        left[self.task[:, T_ACTIVE] == 0.0] = _ALL_FILLED
        due = np.flatnonzero(left < FIRST_CHUNK)
        if due.size:
            self._fill_compiled(due[self._codes[due] >= 0], 0)  # the analytic kinds: their next chunks
            for i in due[self._codes[due] < 0]:
                self._fill(int(i), 0)
            left[due] = self._steps_left_rows(due)
        self._countdown = int(left.min())

    def step(self, actions: np.ndarray) -> None:
        """Advance every active env one plant step: the servo period, or the control period without one.

        Inactive rows do not move (their commands are zeroed and neither plant nor delay queue steps).
        """
        if self._countdown <= 0:
            self._refill()
        plant = self.plant
        plant.inputs[:, :2] = actions  # (no cached view: views do not survive pickling)
        step = env_step
        if self.threads > 1:
            set_num_threads(self.threads)
            step = env_step_threaded
        code = step(plant.state, plant.packed, plant.packed_drivetrain, plant.command_queue, plant.compliant,
                    plant.inputs, self._actions, plant.keys, plant.outputs, self.task, self.refs, self.obs, self.info,
                    self.consts)
        if code:
            raise InvalidActionError(f"action of env {code - 1}: non-finite value "
                                  f"{plant.inputs[code - 1, :2].tolist()}; no env was stepped")
        self._countdown -= 1

    # ------------------------------------------------------------------ reporting
    def episode_metrics(self, i: int) -> dict[str, Any]:
        """Section-5 metrics of env ``i``'s episode so far (true error after the settling window)."""
        metrics, terminated, reasons, steps = self.episode_metrics_rows(np.array([i]))
        return {**dict(zip(METRIC_KEYS, metrics[0].tolist(), strict=True)), "terminated": bool(terminated[0]),
                "termination_reason": TERMINATION_REASONS[int(reasons[0])], "steps": int(steps[0])}

    def episode_metrics_rows(self, rows: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """:meth:`episode_metrics` of the envs in ``rows`` at once, as arrays (the metrics in one compiled call).

        Returns the (m, 4) tracking metrics [nm] (columns as ``metrics.METRIC_KEYS``; each equal bit for bit
        to ``tracking_metrics`` of the env's true error from the step after the settling window on), whether
        each env terminated, its termination reason's index in ``TERMINATION_REASONS`` and its step count.
        """
        task = self.task[rows]
        k = task[:, T_STEP].astype(np.int64)
        metrics = tracking_metrics_windows(self.refs, rows, np.minimum(self.settle_steps + 1, k), k + 1)
        return metrics, task[:, T_TERMINATED] != 0.0, task[:, T_REASON].astype(np.int64), k

    def info_dict(self, i: int) -> dict[str, Any]:
        """The documented ``info`` of env ``i`` (Python floats, SI units)."""
        (t, x_ref, x, err, err_m, w_s, w_n, tau_s, tau_n, t_nut, t_hb, mu_nut, mu_hb,
         f_bs, f_g, f_bn, f_nut, f_hb, f_ms, f_mn, t_in) = self.info[i].tolist()
        r_track, r_eff, r_rate, r_term = self.task[i, T_R_TRACK:T_R_TERM + 1].tolist()
        friction = {"screw_bearings": f_bs, "guide": f_g, "nut_rolling": f_bn, "thread_film": f_nut,
                    "nut_bearings": f_hb}
        out = {
            "time_s": t, "reference_position_m": x_ref, "table_position_m": x, "tracking_error_m": err,
            "measured_tracking_error_m": err_m, "screw_speed_rad_s": w_s, "nut_speed_rad_s": w_n,
            "oil_temperature_c": {"thread_film": t_nut, "nut_bearings": t_hb},
            "oil_viscosity_pa_s": {"thread_film": mu_nut, "nut_bearings": mu_hb},
            "reward_terms": {"tracking": r_track, "effort": r_eff, "rate": r_rate, "termination": r_term},
        }
        if self.version == 1:
            out["motor_torque_nm"], out["friction_torque_nm"] = np.array([tau_s, tau_n]), friction
        else:
            friction["screw_motor_bearings"], friction["nut_motor_bearings"] = f_ms, f_mn
            out["motor_torque_n_m"], out["friction_torque_n_m"] = np.array([tau_s, tau_n]), friction
            out["oil_temperature_c"]["supply"] = t_in
        return out

    def info_minimal(self, i: int) -> dict[str, Any]:
        """``info_level="minimal"``: time and true tracking error only (cheap to copy in training)."""
        return {"time_s": float(self.info[i, I_TIME]), "tracking_error_m": float(self.info[i, I_ERR])}

    def info_batch(self) -> dict[str, Any]:
        """The documented ``info`` of every env as arrays (for the vector env)."""
        # one copy of the column-major rows, handed out as column views (each contiguous, none aliasing the batch)
        f, tk = self.info.copy(order="F"), self.task
        col = lambda j: f[:, j]  # noqa: E731
        friction = {"screw_bearings": col(I_F_BS), "guide": col(I_F_G), "nut_rolling": col(I_F_BN),
                    "thread_film": col(I_F_NUT), "nut_bearings": col(I_F_HB)}
        out = {
            "time_s": col(I_TIME), "reference_position_m": col(I_XREF), "table_position_m": col(I_X),
            "tracking_error_m": col(I_ERR), "measured_tracking_error_m": col(I_ERR_MEAS),
            "screw_speed_rad_s": col(I_WS), "nut_speed_rad_s": col(I_WN),
            "oil_temperature_c": {"thread_film": col(I_T_NUT), "nut_bearings": col(I_T_HB)},
            "oil_viscosity_pa_s": {"thread_film": col(I_MU_NUT), "nut_bearings": col(I_MU_HB)},
            "reward_terms": {name: tk[:, T_R_TRACK + j].copy() for j, name in enumerate(REWARD_TERMS)},
        }
        if self.version == 1:
            out["motor_torque_nm"], out["friction_torque_nm"] = f[:, I_TAU_S:I_TAU_N + 1], friction
        else:
            friction.update(screw_motor_bearings=col(I_F_MS), nut_motor_bearings=col(I_F_MN))
            out["motor_torque_n_m"], out["friction_torque_n_m"] = f[:, I_TAU_S:I_TAU_N + 1], friction
            out["oil_temperature_c"]["supply"] = col(I_T_IN)
        return out
