"""The base controller inside the residual environments: one controller per (sub-)environment.

:class:`BaseControllers` builds each episode's AACA controller through the controller registry
(:mod:`ddhls_gym.task.controllers`, name ``"aaca"`` with the env's ``aaca_gains``) exactly as
``ddhls-gym evaluate --controller aaca`` does (same starting parameters, the episode's bias speed and
control period), so a zero residual reproduces AACA's evaluation bit for bit. It also validates and
combines the residual: ``command = clip(base + residual_scale · clip(residual, −1, 1), −1, 1)``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
from numba import njit

from ddhls_gym.envs.core import check_action
from ddhls_gym.envs.residual.harmonic import HARMONIC_KINDS, HarmonicBank
from ddhls_gym.errors import ConfigError, InvalidActionError
from ddhls_gym.physics.config import plant_params_from
from ddhls_gym.physics.params import PlantParams, show_value
from ddhls_gym.task.controllers import controller_spec, load_entry_point
from ddhls_gym.task.observation import (
    BIAS_SPEED_SCALE_RAD_S,
    ERROR_MEMORY_NAMES,
    ERROR_MEMORY_TAU_S,
    RESIDUAL_OBS_NAMES,
    Obs,
)

__all__ = ["DEFAULT_RESIDUAL_RATE_WEIGHT", "DEFAULT_RESIDUAL_SCALE", "RESIDUAL_ACTIONS", "RESIDUAL_OBS_NAMES",
           "BaseControllers", "check_residual_scale", "check_weight", "null_action"]

#: The registered controller the residual is added to.
BASE_CONTROLLER = "aaca"
#: Its compiled law over several controllers at once (resolved when used, as the registry resolves factories).
_STEP_ROWS = "ddhls_gym.baselines.aaca_kernel:aaca_step_rows"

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



@njit(cache=True, error_model="numpy", _nrt=False)
def _clip_finite(src: np.ndarray, out: np.ndarray) -> bool:  # pragma: no cover - compiled
    """``out = clip(src, −1, 1)`` (1-D float64); False, with ``out`` partly written, if an entry is not finite."""
    for j in range(src.shape[0]):
        v = src[j]
        if not math.isfinite(v):
            return False
        out[j] = min(1.0, max(-1.0, v))
    return True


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


class BaseControllers:
    """One AACA controller per environment, rebuilt when an episode's bias speed changes.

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
    bias_action : bool
        The action ends with the bias-speed decision (``ddhls_gym.envs.residual.bias``): one more entry,
        0 in the null action (hold the bias).
    """

    def __init__(self, n: int, drive_mode: str, params: PlantParams | Mapping[str, Any] | str | Path | None,
                 gains: Mapping[str, Any] | None, control_period_s: float, observe_bias_speed: bool = False,
                 observe_error_memory: bool = False, residual_action: str = "torque",
                 residual_scale: float = DEFAULT_RESIDUAL_SCALE,
                 residual_harmonics: tuple[str, ...] = HARMONIC_KINDS, bias_action: bool = False) -> None:
        if gains is not None and not isinstance(gains, Mapping):
            raise ConfigError(f"aaca_gains = {show_value(gains)}: expected a mapping of AACAGains fields or None")
        self.params = plant_params_from(params)
        self.drive_mode = drive_mode
        self.dt = float(control_period_s)
        factory = load_entry_point(controller_spec(BASE_CONTROLLER).entry_point)
        # the gains are validated once, here: the factory raises ConfigError for an unknown field
        design = factory(self.params, drive_mode=drive_mode, gains=dict(gains or {}), control_period_s=self.dt)
        self.gains = design.gains
        self._factory = factory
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
            loop = design.shaft_loop() if residual_action == "harmonic_phased" else None
            self.harmonic = HarmonicBank(n, self.params, self.dt, adaptation=residual_action == "harmonic_adaptation",
                                         residual_scale=residual_scale, kinds=tuple(residual_harmonics), loop=loop)
        # the compiled controllers' states and constants side by side, so that one call steps several
        # (each controller's state is a view of its row; see ``advance_rows``)
        self._states: np.ndarray | None = None
        self._consts: np.ndarray | None = None
        self._shared = np.zeros(n, dtype=np.bool_)  # controller i steps row i of ``_states`` (a view)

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
        if ctrl is None or ctrl.bias != (bias_rad_s if dual else 0.0) or ctrl.bias_schedule != schedule:
            ctrl = self._factory(self.params, drive_mode=self.drive_mode, gains=self.gains, bias_rad_s=bias_rad_s,
                                 control_period_s=self.dt, bias_schedule=schedule)
            self.controllers[i] = ctrl
            self._share(i, ctrl)
        else:
            ctrl.reset()
        self.base[i] = ctrl.act(observation)
        self.previous[i] = 0.0
        self.bias_speed[i] = ctrl.bias / BIAS_SPEED_SCALE_RAD_S  # 0 in single-drive mode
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
        self._states[i] = state
        self._consts[i] = const
        ctrl._state = self._states[i]  # views: the controller and the batch step the same state, and see the
        ctrl._const = self._consts[i]  # same constants (``follow_bias`` rewrites the bias schedule in them)
        self._shared[i] = True

    def follow_bias(self, i: int, bias_rad_s: float, schedule: np.ndarray | None) -> None:
        """Env ``i``'s bias speed is decided during the run: observe ``bias_rad_s`` (ω0 now), follow ``schedule``.

        ``schedule``: the env's packed bias schedule when it was rewritten this step, else None.
        """
        self.bias_speed[i] = bias_rad_s / BIAS_SPEED_SCALE_RAD_S
        if schedule is not None:
            self.controllers[i].follow_bias(schedule)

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

    def advance_rows(self, rows: np.ndarray, observations: np.ndarray) -> None:
        """:meth:`advance` of every env in ``rows`` (n, obs) in one compiled call when the controllers allow it.

        Row i gets exactly ``advance(i, observations[i])``: the same compiled step on the same state.
        """
        if rows.size == 0:
            return
        if not self._shared[rows].all():
            for i in rows:
                self.advance(int(i), observations[i])
            return
        n_obs = self.controllers[int(rows[0])]._obs.size
        obs = observations[:, :n_obs].astype(np.float64)  # float32 -> float64 is exact, as in ``act``
        step_rows = load_entry_point(_STEP_ROWS)  # the compiled batch step (a registry-style entry point)
        step_rows(obs, self._states, self._consts, rows.astype(np.int64), self.base)
        if self.observe_error_memory:
            self.update_memory(rows, observations[rows])
        if self.harmonic is not None:
            self.harmonic.update(rows, observations[rows])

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
