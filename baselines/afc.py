"""Adaptive feedforward cancellation (AFC) of the motors' shaft-angle harmonics, on top of any base controller.

The periodic torques of a servo motor are harmonics of its shaft angle θ whose orders the motor's data give:
the cogging (``cogging_periods_per_rev``), the current ripple (``pole_pairs × ripple_electrical_harmonic``) and
the current sensors' errors, an offset at 1× and a gain mismatch at 2× the electrical angle (``pole_pairs``,
``2 × pole_pairs``). For each such harmonic h of motor m (order N_h) the canceller keeps an in-phase and a
quadrature amplitude ``A = (A_s, A_c)`` and adds to the base controller's command

``r_m = clip(Σ_h A_s,h sin(N_h θ̂⁺) + A_c,h cos(N_h θ̂⁺), −1, 1)`` (units of ``authority`` × peak torque),

with ``θ̂⁺ = θ̂ + ω̂ (d + ½) dt`` the encoder angle carried to the middle of the period in which the torque acts
(d the computation delay in periods). The amplitudes follow Bodson, Sacks & Khosla's (1994) adaptive law, the
table error z demodulated at each harmonic (``D ← D + α (z sin N_h θ̂ − D)``, likewise with cos, α from
``ERROR_MEMORY_TAU_S``) and turned by the closed loop's phase ψ at the harmonic's frequency:

``A ← clip((1 − ρ dt) A − g [[cos ψ, −sin ψ], [sin ψ, cos ψ]] 2D, −1, 1)``,
``g = gain · HARMONIC_GAIN_N_M_S · dt / (authority · peak)``,

where ψ comes from the base loop's linear model (:func:`ddhls_gym.task.loop_model.angle_response` with the base
controller's ``shaft_loop()``), so the update descends on the error whatever the harmonic's frequency. A
harmonic above the model's range (near the axial mode) or at zero speed holds its amplitudes. This is the
residual environment's ``"harmonic_phased"`` law at a zero action (gain 0.5, no phase correction, leakage 0) on
the cogging and the 6th-harmonic ripple, here a controller of its own, with three additions:

- the current-sensor orders, for the harmonics the design model has (:func:`afc_orders` leaves out a kind
  whose amplitude key is 0 there: a slotless motor's cogging, calibrated sensors' offset and mismatch);
- a noise gate (``gate_tau_s``): in narrow bands, the demodulated power ``P_h`` at the harmonic and ``P_n`` at
  order + 2½ of the accumulated angle, where no harmonic lives (:mod:`ddhls_gym.task.noise_gate`); the update
  is weighted by ``max(0, 1 − c P_n / P_h)`` with the margin c (``gate_margin``), optionally floored by
  ``exp(−t / gate_warmup_s)`` at the start of an episode. Without it, on a
  plant with nothing to cancel the amplitudes follow the demodulated noise and add error (``docs/baselines.md``);
- an optional leakage ρ (σ-modification).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
from numba import njit

from ddhls_gym.baselines.base import Controller
from ddhls_gym.errors import ConfigError
from ddhls_gym.physics.params import PlantParams
from ddhls_gym.task.loop_model import angle_response
from ddhls_gym.task.noise_gate import GATE_MARGIN, GATE_OFFSET_ORDERS, GATE_TAU_S, GATE_WARMUP_S, gate_weight
from ddhls_gym.task.observation import ERROR_MEMORY_TAU_S, N_OBS, Obs

__all__ = ["AFC_KINDS", "HARMONIC_GAIN_N_M_S", "AFCController", "AFCGains", "afc_orders", "make_afc"]

#: The harmonics the canceller knows of, in order: cogging, 6th-harmonic current ripple, current-sensor offset
#: (1× electrical), current-sensor gain mismatch (2× electrical).
AFC_KINDS = ("cogging", "ripple", "current_offset", "current_gain")

#: The adaptation gain at ``gain = 1``: the amplitude's rate [N·m/s] per 100 nm of demodulated error (the residual
#: environment's ``HARMONIC_GAIN_N_M_S``).
HARMONIC_GAIN_N_M_S = 0.08
#: Most harmonics per motor.
MAX_HARMONICS = len(AFC_KINDS)

_Z, _SIN, _COS = int(Obs.TABLE_ERROR), int(Obs.SIN_SCREW), int(Obs.COS_SCREW)  # the nut's follow at +2


@dataclass(frozen=True)
class AFCGains:
    """The canceller's constants.

    Attributes
    ----------
    gain : float
        Adaptation gain as a fraction of ``HARMONIC_GAIN_N_M_S`` (0.5: the residual environment's untrained law).
        The tuned value comes from ``ddhls-gym tune-afc``.
    authority : float
        Each motor's cancelling torque bound, as a fraction of its peak torque.
    kinds : tuple of str
        The harmonics cancelled (of ``AFC_KINDS``).
    leakage_per_s : float
        σ-modification ρ [1/s]: the amplitudes decay at this rate where the error does not hold them.
    gate_tau_s : float
        Time constant [s] of the noise gate's narrow bands (0: no gate, every harmonic adapts at full gain).
    gate_margin : float
        The gate's margin c ≥ 1 (:mod:`ddhls_gym.task.noise_gate`): how far the harmonic's power must stand above
        the noise band's before it adapts.
    gate_warmup_s : float
        Time constant [s] of the floor ``exp(−t / gate_warmup_s)`` under the gate's weight: at the start of an
        episode, before the bands can tell a harmonic from noise, the harmonics adapt at full gain (0: no floor).
    """

    gain: float = 0.5
    authority: float = 0.01
    kinds: tuple[str, ...] = AFC_KINDS
    leakage_per_s: float = 0.0
    gate_tau_s: float = GATE_TAU_S
    gate_margin: float = GATE_MARGIN
    gate_warmup_s: float = GATE_WARMUP_S

    def __post_init__(self) -> None:
        for name in ("gain", "authority", "leakage_per_s", "gate_tau_s", "gate_margin", "gate_warmup_s"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) or value < 0:
                raise ConfigError(f"afc_gains.{name}: expected a finite number >= 0, got {value!r}")
        if self.gate_margin < 1.0:
            raise ConfigError(f"afc_gains.gate_margin: expected a number >= 1, got {self.gate_margin}")
        if not 0.0 < self.authority <= 1.0:
            raise ConfigError(f"afc_gains.authority: expected a fraction of peak torque in (0, 1], "
                              f"got {self.authority}")
        if isinstance(self.kinds, str):
            kinds: tuple[Any, ...] = (self.kinds,)
        elif isinstance(self.kinds, (tuple, list)):
            kinds = tuple(self.kinds)
        else:
            raise ConfigError(f"afc_gains.kinds: {self.kinds!r}; expected a non-empty subset of {list(AFC_KINDS)}")
        unknown = [k for k in kinds if k not in AFC_KINDS]
        if unknown or not kinds:
            raise ConfigError(f"afc_gains.kinds: {list(kinds)}; expected a non-empty subset of {list(AFC_KINDS)}")
        object.__setattr__(self, "kinds", kinds)


#: The motor key whose non-zero value says the design model has each kind of harmonic.
_PRESENT_BY = {"cogging": "cogging_amplitude_n_m", "ripple": "ripple_fraction",
               "current_offset": "current_offset_fraction", "current_gain": "current_gain_mismatch"}


def afc_orders(params: PlantParams, kinds: tuple[str, ...] = AFC_KINDS, modelled_only: bool = True) -> np.ndarray:
    """The harmonic orders [1/rev] per motor (2, ``MAX_HARMONICS``): screw row, nut row; 0 where there is none.

    A kind whose order is 0 (no slots, no pole pairs) or repeats an earlier kind's order is left out (0), and, with
    ``modelled_only``, a kind the design model says the motor does not have (its amplitude key is 0: a slotless
    motor's cogging, calibrated current sensors' offset and gain mismatch).
    """
    out = np.zeros((2, MAX_HARMONICS))
    for m, motor in enumerate((params.screw_motor, params.nut_motor)):
        pp = float(motor.pole_pairs)
        order = {"cogging": float(motor.cogging_periods_per_rev), "ripple": pp * motor.ripple_electrical_harmonic,
                 "current_offset": pp, "current_gain": 2.0 * pp}
        seen: set[float] = set()
        for h, kind in enumerate(AFC_KINDS):
            modelled = not modelled_only or float(getattr(motor, _PRESENT_BY[kind])) != 0.0
            n = order[kind] if kind in kinds and modelled else 0.0
            if n > 0.0 and n not in seen:
                out[m, h] = n
                seen.add(n)
    return out


#: Indices of the packed constants.
C_GAIN, C_LEAD, C_ALPHA, C_DT, C_AUTH, C_LEAK, C_DUAL, C_GATE, C_WARM, C_MARGIN, C_OFFSET = range(11)
N_CONST = 11


@njit(cache=True, error_model="numpy")
def afc_step(o: np.ndarray, base: np.ndarray, const: np.ndarray, gains: np.ndarray, orders: np.ndarray,
             loop: np.ndarray, angle: np.ndarray, first: np.ndarray, amp: np.ndarray, dem: np.ndarray,
             out: np.ndarray) -> None:  # pragma: no cover - compiled
    """One period of the canceller: observation ``o``, base command ``base`` (2,), total command into ``out``.

    State: ``angle`` (4,) the last encoder angles, then the accumulated ones; ``first`` (2,): 1 before the first
    call, and the gate's floor ``exp(−t / gate_warmup_s)``; ``amp`` (2, H, 2) the amplitudes (sin, cos) and ``dem``
    (2, H, 8) the demodulated errors (sin, cos), the gate's narrow bands at the harmonic and at its noise order
    (sin, cos each) and their powers, per motor and harmonic.
    """
    z = o[_Z]
    dt, lead, alpha, leak = const[C_DT], const[C_LEAD], const[C_ALPHA], const[C_LEAK]
    motors = 2 if const[C_DUAL] > 0.0 else 1
    out[0], out[1] = base[0], base[1]
    for m in range(motors):
        th = math.atan2(o[_SIN + 2 * m], o[_COS + 2 * m])
        speed = 0.0
        if first[0] == 0.0:
            step = th - angle[m]
            step -= 2.0 * math.pi * math.floor((step + math.pi) / (2.0 * math.pi))
            speed = step / dt
        angle[m] = th
        angle[2 + m] += speed * dt  # the accumulated (unwrapped) angle, for the half orders of the noise bins
        sign = -1.0 if m == 0 else 1.0  # z = x_d − x falls as the screw turns forward and rises with the nut
        g = gains[m]
        total = 0.0
        for h in range(orders.shape[1]):
            k = orders[m, h]
            if k == 0.0:
                continue
            phase = k * th
            sg, cg = math.sin(phase), math.cos(phase)
            dem[m, h, 0] += alpha * (z * sg - dem[m, h, 0])
            dem[m, h, 1] += alpha * (z * cg - dem[m, h, 1])
            weight = 1.0
            if const[C_GATE] > 0.0:  # the harmonic's power over its noise band's, in narrow bands
                weight = gate_weight(z, sg, cg, (k + const[C_OFFSET]) * angle[2 + m], const[C_GATE], const[C_MARGIN],
                                     dem[m, h], 2)
                weight = max(weight, first[1])  # until the narrow bands have settled, adapt at full gain
            if leak > 0.0:  # σ-modification: (1 − ρ dt) A, whether or not the harmonic adapts
                amp[m, h, 0] *= 1.0 - leak * dt
                amp[m, h, 1] *= 1.0 - leak * dt
            w = abs(k * speed)
            if w > 0.0 and w <= loop[m, 7] and weight > 0.0:
                re, im = angle_response(w, loop[m, 0], loop[m, 1], loop[m, 2], loop[m, 3], loop[m, 4], loop[m, 5],
                                        loop[m, 6])
                psi = -math.atan2(sign * im, sign * re)
                gk = const[C_GAIN] * weight
                a, b = gk * math.cos(psi), gk * math.sin(psi)
                ds, dc = 2.0 * dem[m, h, 0], 2.0 * dem[m, h, 1]
                amp[m, h, 0] = min(1.0, max(-1.0, amp[m, h, 0] - g * (a * ds - b * dc)))
                amp[m, h, 1] = min(1.0, max(-1.0, amp[m, h, 1] - g * (b * ds + a * dc)))
            carried = phase + k * speed * lead
            total += amp[m, h, 0] * math.sin(carried) + amp[m, h, 1] * math.cos(carried)
        r = min(1.0, max(-1.0, total))
        out[m] = min(1.0, max(-1.0, base[m] + const[C_AUTH] * r))
    first[0] = 0.0
    first[1] *= const[C_WARM]


class AFCController(Controller):
    """A base controller plus adaptive feedforward cancellation of its motors' harmonics (module docstring).

    Parameters
    ----------
    base : Controller
        The feedback controller (AACA or AACA+CC); it must offer ``shaft_loop()``, ``dt`` and ``params``.
    gains : AFCGains, optional
    drive_mode : {"dual", "single"}
        In single-drive mode the nut does not turn: only the screw motor's harmonics are cancelled.
    """

    def __init__(self, base: Any, gains: AFCGains | None = None, drive_mode: str = "dual") -> None:
        if drive_mode not in ("dual", "single"):
            raise ConfigError(f"drive_mode = {drive_mode!r}: expected 'dual' or 'single'")
        self.base = base
        self.gains = gains = gains or AFCGains()
        params: PlantParams = base.params
        self.params = params
        self.dt = float(base.dt)
        self.orders = afc_orders(params, gains.kinds)
        self.loop = np.ascontiguousarray(base.shaft_loop(), dtype=np.float64)
        peak = np.array([params.screw_motor.peak_torque_n_m, params.nut_motor.peak_torque_n_m])
        self._gains = HARMONIC_GAIN_N_M_S * self.dt / (gains.authority * peak)
        const = np.zeros(N_CONST)
        const[C_GAIN] = gains.gain
        const[C_LEAD] = (params.integrator.computation_delay_periods + 0.5) * self.dt
        const[C_ALPHA] = 1.0 - math.exp(-self.dt / ERROR_MEMORY_TAU_S)
        const[C_DT] = self.dt
        const[C_AUTH] = gains.authority
        const[C_LEAK] = gains.leakage_per_s
        const[C_DUAL] = 1.0 if drive_mode == "dual" else 0.0
        if gains.gate_tau_s > 0.0:
            const[C_GATE] = 1.0 - math.exp(-self.dt / gains.gate_tau_s)
            const[C_WARM] = math.exp(-self.dt / gains.gate_warmup_s) if gains.gate_warmup_s > 0.0 else 0.0
        const[C_MARGIN] = gains.gate_margin
        const[C_OFFSET] = GATE_OFFSET_ORDERS
        self._const = const
        self._angle = np.zeros(4)
        self._first = np.ones(2)
        self.amplitudes = np.zeros((2, MAX_HARMONICS, 2))
        self._dem = np.zeros((2, MAX_HARMONICS, 8))
        self._obs = np.zeros(N_OBS)
        self._base = np.zeros(2)
        self._out = np.zeros(2)

    def match_bias(self, bias_rad_s: float, bias_schedule: Any = None) -> None:
        """Pass the episode's bias speed and schedule to the base controller (as ``evaluate`` gives AACA)."""
        match = getattr(self.base, "match_bias", None)
        if match is not None:
            match(bias_rad_s, bias_schedule)

    def follow_bias(self, schedule: np.ndarray) -> None:
        """The base controller follows a bias speed decided during the run (the canceller reads the encoders)."""
        self.base.follow_bias(schedule)

    def shaft_loop(self) -> np.ndarray:
        """The base controller's loop model (``AACAController.shaft_loop``), which the canceller's phase uses."""
        return self.base.shaft_loop()

    def reset(self, seed: int | None = None) -> None:
        """Zero the amplitudes and the error memory; reset the base controller."""
        self.base.reset(seed)
        self._first[:] = 1.0
        self._angle[:] = 0.0
        self.amplitudes[:] = 0.0
        self._dem[:] = 0.0

    def act(self, observation: np.ndarray) -> np.ndarray:
        """The base controller's command plus the cancelling torques, normalised, clipped to ±1 (float32)."""
        self._base[:] = self.base.act(observation)
        self._obs[:] = observation[:N_OBS]
        afc_step(self._obs, self._base, self._const, self._gains, self.orders, self.loop, self._angle, self._first,
                 self.amplitudes, self._dem, self._out)
        return self._out.astype(np.float32)

    def cancelling_amplitudes_n_m(self) -> np.ndarray:
        """The amplitude √(A_s² + A_c²) [N·m] of each motor's harmonics (2, ``MAX_HARMONICS``)."""
        peak = np.array([self.params.screw_motor.peak_torque_n_m, self.params.nut_motor.peak_torque_n_m])
        return np.hypot(self.amplitudes[..., 0], self.amplitudes[..., 1]) * self.gains.authority * peak[:, None]


def afc_gains(params: PlantParams, afc: AFCGains | Mapping[str, Any] | None = None, **preset: Any) -> AFCGains:
    """The canceller's gains: the tuned gain of ``params``' plant generation, ``preset`` and ``afc`` over it.

    Raises
    ------
    ConfigError
        An unknown field or a bad value, named.
    """
    from ddhls_gym.baselines.tuned import tuned_constants

    if isinstance(afc, AFCGains):
        return afc
    if afc is not None and not isinstance(afc, Mapping):
        raise ConfigError(f"afc_gains: expected a mapping of AFCGains fields, got {type(afc).__name__}")
    fields = {**{"gain": tuned_constants(params).afc_gain}, **preset, **dict(afc or {})}
    names = [f.name for f in dataclasses.fields(AFCGains)]
    unknown = [k for k in fields if k not in names]
    if unknown:
        raise ConfigError(f"afc_gains: unknown field(s) {unknown}; AFCGains has {names}")
    return AFCGains(**fields)


def make_afc(params: PlantParams | Any = None, *, drive_mode: str = "dual", gains: Mapping[str, Any] | None = None,
             afc: AFCGains | Mapping[str, Any] | None = None, kinds: tuple[str, ...] | None = None,
             **kwargs: Any) -> AFCController:
    """The registry's factory of ``"aaca-afc"`` and ``"aaca-cc-afc"``: AACA (``gains``) with the canceller.

    ``kinds`` preset the cancelled harmonics (``aaca-cc-afc`` leaves the cogging to AACA+CC's own law);
    ``afc`` is a mapping of :class:`AFCGains` fields over the tuned ones and the preset, or an :class:`AFCGains`
    used as it is (explicit gains win, the preset's kinds included); ``kwargs`` go to ``make_aaca``.
    """
    from ddhls_gym.baselines.aaca import make_aaca

    base = make_aaca(params, drive_mode=drive_mode, gains=gains, **kwargs)
    preset = {} if kinds is None else {"kinds": tuple(kinds)}
    return AFCController(base, afc_gains(base.params, afc, **preset), drive_mode=drive_mode)
