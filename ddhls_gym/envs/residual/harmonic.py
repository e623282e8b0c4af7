"""The harmonic residuals: the agent acts on the amplitudes of the motors' known harmonics, not on a torque.

With ``residual_action="harmonic"`` a residual environment's action is not a torque. Each motor has two
harmonics of its shaft angle whose orders the motor's data give: the cogging (``cogging_periods_per_rev``,
36 per revolution) and the current ripple (``pole_pairs × ripple_electrical_harmonic``, 24). The eight
actions ``u`` are the targets of the in-phase and quadrature amplitudes ``A`` of those four harmonics, which
follow them through a first-order low-pass of time constant ``HARMONIC_TAU_S``,

``A ← A + β (clip(u, −1, 1) − A)``, ``β = 1 − exp(−dt / HARMONIC_TAU_S)``, from ``A = 0`` at each reset,

and the residual torque of motor m (in units of ``residual_scale`` × peak torque, as the torque action) is

``r_m = clip(Σ_h A_sin,h sin(N_h θ̂_m⁺) + A_cos,h cos(N_h θ̂_m⁺), −1, 1)``,

where ``θ̂_m⁺ = θ̂_m + ω̂_m (d + ½) dt`` is the encoder angle carried forward to the middle of the period in which
the torque acts (d the computation delay in periods, ω̂ the encoder's backward-difference speed). A policy can
then only add torque at those harmonics, with a spectrum that the low-pass confines to a few hertz around
each: it cannot inject the slow torque that a torque residual learned on average puts where the base
controller is already good. The observation carries the amplitudes and the table error demodulated at each
harmonic (the low-pass of ``z sin N_h θ̂`` and ``z cos N_h θ̂``, time constant ``ERROR_MEMORY_TAU_S``), what an
adaptive harmonic canceller integrates. A harmonic of order 0 (a motor without ripple), or one left out of
``residual_harmonics``, has zero basis functions and amplitudes, so it adds nothing.

With ``residual_action="harmonic_adaptation"`` the same amplitudes follow an adaptive law instead, and the
actions steer it: with each harmonic's demodulated error ``D = (D_sin, D_cos)`` (as observed) and its two
actions ``(a, b)``,

``A ← clip(A − g [[a, −b], [b, a]] D, −1, 1)``, ``g = HARMONIC_GAIN_N_M_S · dt / (residual_scale · peak torque)``,

so ``(a, b) = gain · (cos ψ, sin ψ)`` sets how fast the harmonic adapts and at which angle ψ (the closed loop's
phase at that harmonic). Without an error at a harmonic its amplitudes do not move, whatever the actions.

With ``harmonic_gate`` the loop-phased law's gain is weighted by the registered canceller's noise gate
(:mod:`ddhls_gym.task.noise_gate`, its state in :attr:`HarmonicBank.gate`): a harmonic adapts only where the
table error has more power at its order than in a band beside it, where no harmonic of the shaft angle lives.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ddhls_gym.errors import ConfigError
from ddhls_gym.physics.params import PlantParams
from ddhls_gym.task.loop_model import angle_response
from ddhls_gym.task.noise_gate import (
    GATE_BANDS,
    GATE_MARGIN,
    GATE_OFFSET_ORDERS,
    GATE_TAU_S,
    GATE_WARMUP_S,
    gate_weight,
)
from ddhls_gym.task.observation import ERROR_MEMORY_TAU_S, HARMONIC_NAMES, Obs

__all__ = ["ADAPTATION", "HARMONIC_GAIN_N_M_S", "HARMONIC_KINDS", "HARMONIC_TAU_S", "PHASED", "PHASE_RANGE_RAD",
           "TARGETS", "HarmonicBank", "bank_row", "bank_torques", "harmonic_orders"]

#: Time constant of the amplitudes' low-pass [s] (3.2 Hz). A policy output that follows a harmonic's phase reaches
#: its amplitude attenuated by ``|1 + j ω_h τ|``: 7.6× for the ripple (24 Hz) and 11× for the cogging (36 Hz) at
#: 60 rpm, more at higher bias speeds; a zero output lets the amplitudes decay to zero.
HARMONIC_TAU_S = 0.05

#: ``"harmonic_phased"``: the largest correction [rad] a policy may add to the loop model's phase. The averaged
#: update is a descent while the angle it is turned by is within 90° of the true phase. On the v2 plant the model's
#: phase is within about 40° of the measured one from 30 to 240 Hz (``docs/examples/loop_phase.py``), so a
#: correction of 30° the wrong way still leaves 20°, and one the right way removes most of the model's error.
PHASE_RANGE_RAD = math.pi / 6

#: Adaptation gain of ``"harmonic_adaptation"`` at full action: the amplitude's rate [N·m/s] per 100 nm of
#: demodulated error.
HARMONIC_GAIN_N_M_S = 0.08

_Z, _SIN, _COS = int(Obs.TABLE_ERROR), int(Obs.SIN_SCREW), int(Obs.COS_SCREW)  # the nut's follow at +2
_EMPTY_2D = np.zeros((0, 0))  # the loop constants of a law without a loop

#: The kinds of harmonic of each motor, in the order of each motor's pair in ``HARMONIC_NAMES``.
HARMONIC_KINDS = ("cogging", "ripple")


def harmonic_orders(params: PlantParams, kinds: tuple[str, ...] = HARMONIC_KINDS) -> np.ndarray:
    """The four harmonic orders [1/rev]: screw cogging, screw ripple, nut cogging, nut ripple.

    A kind not in ``kinds`` gets order 0: that harmonic adds nothing.
    """
    orders = []
    for motor in (params.screw_motor, params.nut_motor):
        orders += [float(motor.cogging_periods_per_rev) if "cogging" in kinds else 0.0,
                   float(motor.pole_pairs * motor.ripple_electrical_harmonic) if "ripple" in kinds else 0.0]
    return np.array(orders)


@njit(cache=True, error_model="numpy", _nrt=False, inline="always")
def _observe_row(i: int, o: np.ndarray, first: bool, orders: np.ndarray, lead: float, alpha: float, dt: float,
                 angle: np.ndarray, speed_out: np.ndarray, demodulated: np.ndarray, amplitudes: np.ndarray,
                 ahead: np.ndarray, basis: np.ndarray, gate_const: np.ndarray,
                 gate: np.ndarray) -> None:  # pragma: no cover - compiled
    """New encoder angles, speeds, demodulated errors and carried-forward bases of env ``i`` (observation ``o``).

    ``ahead[i, h]`` is harmonic h's phase ``N_h θ̂⁺`` at the carried-forward angle, and ``basis[i, 2h:2h+2]`` its
    sine and cosine (0 for an order 0). A harmonic whose amplitudes are both zero gets NaN in ``basis[i, 2h]``
    instead: the torque computes the basis from ``ahead`` if it needs it (:func:`_basis`). With a noise gate
    (``gate_const`` = (β, margin, floor decay, noise order offset), else empty), ``gate[i]`` holds each harmonic's
    ``GATE_BANDS`` numbers, then the accumulated screw and nut angles, the floor, and each harmonic's weight.
    """
    z = np.float64(o[_Z])
    gated = gate_const.size > 0
    g0 = GATE_BANDS * orders.size  # the gate row: bands, accumulated angles (2), floor, weights
    if gated:
        gate[i, g0 + 2] = 1.0 if first else gate[i, g0 + 2] * gate_const[2]
    for m in range(2):
        th = math.atan2(np.float64(o[_SIN + 2 * m]), np.float64(o[_COS + 2 * m]))
        speed = 0.0
        if not first:
            step = th - angle[i, m]
            step -= 2.0 * math.pi * math.floor((step + math.pi) / (2.0 * math.pi))
            speed = step / dt
        angle[i, m] = th
        speed_out[i, m] = speed
        if gated:
            gate[i, g0 + m] += speed * dt  # the accumulated angle, for the noise band (a half order)
        for h in range(2 * m, 2 * m + 2):
            k = orders[h]
            if k == 0.0:  # no harmonic of this order: it adds nothing
                ahead[i, h] = basis[i, 2 * h] = basis[i, 2 * h + 1] = 0.0
                continue
            phase = k * th
            s_h, c_h = math.sin(phase), math.cos(phase)
            demodulated[i, 2 * h] += alpha * (z * s_h - demodulated[i, 2 * h])
            demodulated[i, 2 * h + 1] += alpha * (z * c_h - demodulated[i, 2 * h + 1])
            if gated:  # the weight, floored while the bands settle
                weight = gate_weight(z, s_h, c_h, (k + gate_const[3]) * gate[i, g0 + m], gate_const[0],
                                     gate_const[1], gate[i], GATE_BANDS * h)
                gate[i, g0 + 3 + h] = max(weight, gate[i, g0 + 2])
            carried = phase + k * speed * lead
            ahead[i, h] = carried
            if amplitudes[i, 2 * h] != 0.0 or amplitudes[i, 2 * h + 1] != 0.0:
                basis[i, 2 * h] = math.sin(carried)
                basis[i, 2 * h + 1] = math.cos(carried)
            else:  # most likely still zero at the torque: computed there if not
                basis[i, 2 * h] = math.nan


@njit(cache=True, error_model="numpy", _nrt=False)
def _observe_rows(rows: np.ndarray, observations: np.ndarray, first: bool, orders: np.ndarray, lead: float,
                  alpha: float, dt: float, angle: np.ndarray, speed_out: np.ndarray, demodulated: np.ndarray,
                  amplitudes: np.ndarray, ahead: np.ndarray, basis: np.ndarray, gate_const: np.ndarray,
                  gate: np.ndarray) -> None:  # pragma: no cover - compiled
    """:func:`_observe_row` of each env ``rows[r]`` with its observation ``observations[r]``."""
    for r in range(rows.size):
        _observe_row(rows[r], observations[r], first, orders, lead, alpha, dt, angle, speed_out, demodulated,
                     amplitudes, ahead, basis, gate_const, gate)


@njit(cache=True, error_model="numpy", _nrt=False, inline="always")
def _basis(i: int, h: int, ahead: np.ndarray, basis: np.ndarray) -> tuple[float, float]:  # pragma: no cover
    """Env ``i``'s basis (sin, cos) of harmonic ``h``: :func:`_observe_row`'s, or computed from ``ahead`` (NaN)."""
    s = basis[i, 2 * h]
    if math.isnan(s):
        return math.sin(ahead[i, h]), math.cos(ahead[i, h])
    return s, basis[i, 2 * h + 1]


@njit(cache=True, error_model="numpy", _nrt=False, inline="always")
def _adapted_row(i: int, actions: np.ndarray, gains: np.ndarray, orders: np.ndarray, amplitudes: np.ndarray,
                 demodulated: np.ndarray, ahead: np.ndarray, basis: np.ndarray,
                 out: np.ndarray) -> None:  # pragma: no cover - compiled
    """Adapt env ``i``'s amplitudes by its errors, turned and scaled by its ``actions`` (8,); torques into ``out[i]``.

    A harmonic whose amplitudes are both zero (or of order 0, whose basis is zero) adds ±0 to the sum, which
    never changes it (the sum starts at +0 and is never −0): it is left out, and its basis is not needed.
    """
    for m in range(2):
        g = gains[m]
        total = 0.0
        for h in range(2 * m, 2 * m + 2):
            a, b = actions[2 * h], actions[2 * h + 1]
            ds, dc = 2.0 * demodulated[i, 2 * h], 2.0 * demodulated[i, 2 * h + 1]
            a_s = min(1.0, max(-1.0, amplitudes[i, 2 * h] - g * (a * ds - b * dc)))
            a_c = min(1.0, max(-1.0, amplitudes[i, 2 * h + 1] - g * (b * ds + a * dc)))
            amplitudes[i, 2 * h], amplitudes[i, 2 * h + 1] = a_s, a_c
            if orders[h] != 0.0 and (a_s != 0.0 or a_c != 0.0):
                b_s, b_c = _basis(i, h, ahead, basis)
                total += a_s * b_s + a_c * b_c
        out[i, m] = min(1.0, max(-1.0, total))


@njit(cache=True, error_model="numpy", _nrt=False, inline="always")
def _phased_row(i: int, actions: np.ndarray, speed: np.ndarray, orders: np.ndarray, loop: np.ndarray,
                gate: np.ndarray, out: np.ndarray) -> None:  # pragma: no cover - compiled
    """The adaptive law's (a, b) of env ``i``'s harmonics into ``out`` (8,) from its ``actions`` and the loop's phase.

    Each harmonic's two actions are its gain and the correction of the loop model's angle; with a noise gate
    (``gate`` not empty) the gain is weighted by the harmonic's gate weight.
    """
    g0 = GATE_BANDS * orders.size + 3  # the weights' columns of a gate row
    for m in range(2):
        sign = -1.0 if m == 0 else 1.0  # z = x_d − x falls as the screw turns forward and rises with the nut
        for h in range(2 * m, 2 * m + 2):
            w = abs(orders[h] * speed[i, m])
            gain = 0.5 * (1.0 + min(1.0, max(-1.0, actions[2 * h])))  # -1 holds, 0 the loop model's half gain
            if gate.shape[1] > 0:
                gain *= gate[i, g0 + h]
            if w == 0.0 or w > loop[m, 7]:  # no harmonic, or above the rigid model's range: hold
                gain = 0.0
            if gain == 0.0:  # held: the angle is not needed. 0·(cos ψ, sin ψ) is ±0 for any finite ψ, and
                # A − g·(±0) = A for every amplitude A ≠ −0 (they start at +0 and x − y = −0 needs x = −0)
                out[2 * h] = out[2 * h + 1] = 0.0
                continue
            re, im = angle_response(w if w > 0.0 else 1.0, loop[m, 0], loop[m, 1], loop[m, 2], loop[m, 3],
                                    loop[m, 4], loop[m, 5], loop[m, 6])
            psi = -math.atan2(sign * im, sign * re) + PHASE_RANGE_RAD * min(1.0, max(-1.0, actions[2 * h + 1]))
            out[2 * h] = gain * math.cos(psi)
            out[2 * h + 1] = gain * math.sin(psi)


@njit(cache=True, error_model="numpy", _nrt=False, inline="always")
def _targets_row(i: int, actions: np.ndarray, beta: float, active: np.ndarray, orders: np.ndarray,
                 amplitudes: np.ndarray, ahead: np.ndarray, basis: np.ndarray,
                 out: np.ndarray) -> None:  # pragma: no cover - compiled
    """Filter env ``i``'s ``actions`` (8,) into its amplitudes (unused harmonics' stay 0); torques into ``out[i]``.

    As in :func:`_adapted_row`, the terms (±0) of a harmonic whose amplitudes are both zero are left out, and its
    basis is not needed.
    """
    for m in range(2):
        total = 0.0
        for h in range(2 * m, 2 * m + 2):
            j = 2 * h
            a_s = (amplitudes[i, j] + beta * (actions[j] - amplitudes[i, j])) * active[j]
            a_c = (amplitudes[i, j + 1] + beta * (actions[j + 1] - amplitudes[i, j + 1])) * active[j + 1]
            amplitudes[i, j], amplitudes[i, j + 1] = a_s, a_c
            if orders[h] != 0.0 and (a_s != 0.0 or a_c != 0.0):
                b_s, b_c = _basis(i, h, ahead, basis)
                total += a_s * b_s
                total += a_c * b_c
        out[i, m] = min(1.0, max(-1.0, total))


#: The laws' codes in :func:`bank_row`: amplitude targets (``"harmonic"``), adaptation, loop-phased adaptation.
TARGETS, ADAPTATION, PHASED = 1, 2, 3


@njit(cache=True, error_model="numpy", _nrt=False, inline="always")
def bank_row(code: int, i: int, actions: np.ndarray, speed: np.ndarray, orders: np.ndarray, loop: np.ndarray,
             gains: np.ndarray, beta: float, active: np.ndarray, amplitudes: np.ndarray, demodulated: np.ndarray,
             ahead: np.ndarray, basis: np.ndarray, gate: np.ndarray, turned: np.ndarray,
             out: np.ndarray) -> None:  # pragma: no cover - compiled
    """The law ``code`` on env ``i``'s clipped ``actions`` (8,): its amplitudes updated, its torques into ``out[i]``.

    ``PHASED``: :func:`_phased_row` into ``turned`` (8,, work space), then :func:`_adapted_row` of them;
    ``ADAPTATION``: :func:`_adapted_row`; ``TARGETS``: :func:`_targets_row`. The arrays a law does not use may be
    empty.
    """
    if code == PHASED:
        _phased_row(i, actions, speed, orders, loop, gate, turned)
        _adapted_row(i, turned, gains, orders, amplitudes, demodulated, ahead, basis, out)
    elif code == ADAPTATION:
        _adapted_row(i, actions, gains, orders, amplitudes, demodulated, ahead, basis, out)
    else:
        _targets_row(i, actions, beta, active, orders, amplitudes, ahead, basis, out)


@njit(cache=True, error_model="numpy", _nrt=False)
def bank_torques(code: int, actions: np.ndarray, speed: np.ndarray, orders: np.ndarray, loop: np.ndarray,
                 gains: np.ndarray, beta: float, active: np.ndarray, amplitudes: np.ndarray, demodulated: np.ndarray,
                 ahead: np.ndarray, basis: np.ndarray, gate: np.ndarray, turned: np.ndarray,
                 out: np.ndarray) -> None:  # pragma: no cover - compiled
    """:func:`bank_row` of every env, row i of the clipped ``actions`` (n, 8) its actions (``turned`` (8,))."""
    for i in range(actions.shape[0]):
        bank_row(code, i, actions[i], speed, orders, loop, gains, beta, active, amplitudes, demodulated, ahead,
                 basis, gate, turned, out)


class HarmonicBank:
    """The amplitudes, demodulated errors and phase of the harmonic residual of ``n`` environments.

    Parameters
    ----------
    n : int
        Number of environments.
    params : PlantParams
        The nominal plant (the motors' harmonic orders and the computation delay).
    control_period_s : float
    adaptation : bool
        The actions steer the adaptive law (``"harmonic_adaptation"``) instead of setting amplitude targets.
    loop : ndarray or None
        Each shaft's loop constants (2, 8), columns ``ddhls_gym.task.loop_model.LOOP_FIELDS`` (the base controller's
        ``shaft_loop()``): the actions are then each harmonic's gain and the correction to the loop's phase
        (``"harmonic_phased"``; implies ``adaptation``).
    residual_scale : float
        The residual's authority (fraction of peak torque): the adaptation gain is physical.
    kinds : tuple of str
        The harmonics in use (``HARMONIC_KINDS``); the others add nothing and their entries stay zero.
    gate : bool
        Weight the loop-phased law's gain by a noise gate (:mod:`ddhls_gym.task.noise_gate`, with
        ``GATE_TAU_S`` and ``GATE_MARGIN``; floored by ``exp(−t / GATE_WARMUP_S)`` while its bands settle if that
        constant is above 0, which it is not), as
        the registered canceller ``aaca-afc`` does; only with ``loop``.
    """

    def __init__(self, n: int, params: PlantParams, control_period_s: float, adaptation: bool = False,
                 residual_scale: float = 0.01, kinds: tuple[str, ...] = HARMONIC_KINDS,
                 loop: np.ndarray | None = None, gate: bool = False) -> None:
        self.dt = float(control_period_s)
        self.loop = None if loop is None else np.ascontiguousarray(loop, dtype=np.float64)
        self.adaptation = adaptation or self.loop is not None
        peak = np.array([params.screw_motor.peak_torque_n_m, params.nut_motor.peak_torque_n_m])
        self._gains = HARMONIC_GAIN_N_M_S * self.dt / (residual_scale * peak)
        self.orders = harmonic_orders(params, kinds)
        self._active = np.repeat(self.orders != 0.0, 2).astype(np.float64)  # per amplitude: 1 in use, else 0
        self._lead = (params.integrator.computation_delay_periods + 0.5) * self.dt
        self._beta = 1.0 - math.exp(-self.dt / HARMONIC_TAU_S)
        self._alpha = 1.0 - math.exp(-self.dt / ERROR_MEMORY_TAU_S)
        k = len(HARMONIC_NAMES)
        #: Amplitudes (n, 2k): sin and cos of each harmonic, in residual units.
        self.amplitudes = np.zeros((n, 2 * k))
        #: Filtered ``z sin``, ``z cos`` of each harmonic at the measured angle (n, 2k), units of 100 nm.
        self.demodulated = np.zeros((n, 2 * k))
        self._angle = np.zeros((n, 2))  # the last encoder angles (screw, nut) [rad]
        self._speed = np.zeros((n, 2))  # the encoder speeds of the last step (screw, nut) [rad/s]
        self._ahead = np.zeros((n, k))  # each harmonic's phase at the carried-forward angle
        self._basis = np.zeros((n, 2 * k))  # its sin and cos there (NaN: not computed, see ``_observe_row``)
        if gate and self.loop is None:
            raise ConfigError("harmonic_gate: the noise gate weights the loop-phased law (residual_action "
                              "'harmonic_phased') only")
        #: The noise gate's constants (β, margin, floor decay, noise band's order offset) and state (n, 7k + 3),
        #: both empty without a gate.
        self._gate_const = (np.array([1.0 - math.exp(-self.dt / GATE_TAU_S), GATE_MARGIN,
                                      math.exp(-self.dt / GATE_WARMUP_S) if GATE_WARMUP_S > 0.0 else 0.0,
                                      GATE_OFFSET_ORDERS]) if gate else np.zeros(0))
        self.gate = np.zeros((n, (GATE_BANDS + 1) * k + 3 if gate else 0))

    def start(self, rows: np.ndarray, observations: np.ndarray) -> None:
        """New episodes in ``rows``: zero amplitudes and memory, the first angles (speed taken as 0)."""
        self.amplitudes[rows] = 0.0
        self.demodulated[rows] = 0.0
        self.gate[rows] = 0.0
        self._observe(rows, observations, True)

    def update(self, rows: np.ndarray, observations: np.ndarray) -> None:
        """The envs in ``rows`` stepped: new speeds, demodulated errors and carried-forward phases."""
        self._observe(rows, observations, False)

    @property
    def code(self) -> int:
        """The law's code in :func:`bank_row` (``TARGETS``, ``ADAPTATION`` or ``PHASED``)."""
        return PHASED if self.loop is not None else ADAPTATION if self.adaptation else TARGETS

    def law_arrays(self) -> tuple:
        """The arguments of :func:`bank_row` from ``speed`` to ``gate`` (an unused loop is an empty array)."""
        loop = self.loop if self.loop is not None else _EMPTY_2D
        return (self._speed, self.orders, loop, self._gains, self._beta, self._active, self.amplitudes,
                self.demodulated, self._ahead, self._basis, self.gate)

    def torque(self, actions: np.ndarray) -> np.ndarray:
        """Apply the (clipped) actions (n, 8) to the amplitudes; the residual torques (n, 2), in [-1, 1]."""
        out = np.empty((actions.shape[0], 2))
        u = np.ascontiguousarray(actions, dtype=np.float64)
        bank_torques(self.code, u, *self.law_arrays(), np.empty(u.shape[1]), out)  # one compiled call
        return out

    def observe_arrays(self) -> tuple:
        """The arguments of :func:`_observe_row` from ``orders`` to ``gate``: constants, then state."""
        return (self.orders, self._lead, self._alpha, self.dt, self._angle, self._speed, self.demodulated,
                self.amplitudes, self._ahead, self._basis, self._gate_const, self.gate)

    def observation(self) -> np.ndarray:
        """The observed amplitudes (n, 8) and twice the demodulated errors (n, 8), float32."""
        return np.concatenate([self.amplitudes, 2.0 * self.demodulated], axis=1).astype(np.float32)

    def _observe(self, rows: np.ndarray, observations: np.ndarray, first: bool) -> None:
        _observe_rows(np.asarray(rows, dtype=np.int64), np.ascontiguousarray(observations, dtype=np.float32), first,
                      *self.observe_arrays())
