"""AACA: all-component adaptive friction compensation (backstepping + integral, adaptive, dual observers).

A reconstruction of the paper's controller (its equations were lost; ``docs/aaca.md`` writes the
laws out and says where this version departs). Per shaft, on the ``DDHLS-v2`` observation (the layout of v1):

- errors: screw ``e1 = (x − x_d)/p`` through the grating (the table loop), nut ``e1 = θ_n − ω0 t``;
  ``χ = ∫e1``; ``e2 = ė1 + c1 e1 + kI χ``; ``dα/dt = ω̇_d − c1 ė1 − kI e1``;
- control: ``τ = Ĵ dα/dt + F̂ − w e1 − c2 e2`` with the all-component friction estimate
  screw ``F̂ = F̂_bs(ω_s) + p F̂_g(v) + ĉ_nut f(T_nut) ω_r + d̂_s``,
  nut ``F̂ = F̂_bn(ω_n) + ĉ_hb f(T_hb) ω_n − ĉ_nut f(T_nut) ω_r − p F̂_g(v) + d̂_n``
  (``f(T) = exp(−λ (T − T_ref))`` from the measured oil temperatures, variable-viscosity regressor);
- LuGre estimates ``F̂ = σ̂0 ẑ0 + σ̂1 (v − a(v) ẑ1) + σ̂2 v`` with two nonlinear observers per rolling
  component (``dẑ0 = v − a ẑ0 − k0 e2``, ``dẑ1 = v − a ẑ1 + k1 a e2``): bearings and guide on the screw
  shaft (four), nut rolling and guide on the nut shaft; integrated exactly over the control period;
- adaptive laws ``dθ̂/dt = −Γ Y e2 − ρ (θ̂ − θ_0)`` for every uncertain parameter (σ-modification,
  ρ = ``leakage_per_s``, for robustness to noise and unmodelled cogging), projected into physical bounds.

The linear part places the rigid closed loop's three poles at −ω_c (``c1 = ω_c``, ``kI = ω_c²/2``,
``c2 = 2Jω_c``, ``w = Jω_c²/2``), the same bandwidth as the PID baseline.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ddhls_gym.baselines import aaca_kernel as K
from ddhls_gym.baselines.base import Controller
from ddhls_gym.baselines.pid import DEFAULT_BANDWIDTH_HZ
from ddhls_gym.baselines.tuned import plant_generation, tuned_constants
from ddhls_gym.errors import ConfigError
from ddhls_gym.physics.bias_schedule import SCHEDULE_SIZE, bias_at, bias_rate_at, check_schedule, pack_schedule
from ddhls_gym.physics.config import plant_params_from
from ddhls_gym.physics.drivetrain import axial_mode
from ddhls_gym.physics.params import LuGreParams, PlantParams, real_number, show_value
from ddhls_gym.physics.presets import plant_preset
from ddhls_gym.task.noise_gate import GATE_BANDS, GATE_TAU_S
from ddhls_gym.task.observation import (
    ACCEL_SCALE_M_S2,
    ERROR_SCALE_M,
    N_OBS,
    SPEED_SCALE_M_S,
    Obs,
    oil_temperature_c,
)

__all__ = ["AACAController", "AACAGains", "make_aaca", "tuned_gains"]



#: AACA+CC (phase-compensated) adapts its cogging estimate only below this fraction of the axial mode.
COGGING_MODE_FRACTION = 0.7
#: The order of the cogging law's noise band above the cogging's (``AACAGains.cogging_gate_offset_orders``).
#: The law adapts from the first period, while the cogging is still whole, so the gate must tell a harmonic from
#: noise within a fraction of a second: the bands' first-order low-pass (τ = ``GATE_TAU_S``) passes
#: ``1 / (1 + (Δω τ)²)`` of the harmonic's power at Δω = offset × ω_shaft, which at 60 rpm is 6 % for the harmonic
#: cancellers' 2½ orders (the gate's weight cannot then pass 1 − 0.06 c) and 0.4 % for 10½ orders; a half order,
#: where no harmonic of the shaft angle lives.
COGGING_GATE_OFFSET_ORDERS = 10.5


def _gate_weight(z: float, s: float, c: float, reference_angle: float, beta: float, margin: float,
                 bands: list[float], j: int) -> float:
    """``ddhls_gym.task.noise_gate.gate_weight`` in plain Python (``act_reference``'s copy, the same arithmetic)."""
    sr, cr = math.sin(reference_angle), math.cos(reference_angle)
    bands[j] += beta * (z * s - bands[j])
    bands[j + 1] += beta * (z * c - bands[j + 1])
    bands[j + 2] += beta * (z * sr - bands[j + 2])
    bands[j + 3] += beta * (z * cr - bands[j + 3])
    bands[j + 4] += beta * (bands[j] * bands[j] + bands[j + 1] * bands[j + 1] - bands[j + 4])
    bands[j + 5] += beta * (bands[j + 2] * bands[j + 2] + bands[j + 3] * bands[j + 3] - bands[j + 5])
    if bands[j + 4] <= 0.0:
        return 0.0
    return max(0.0, 1.0 - margin * bands[j + 5] / bands[j + 4])


def _loop_phase(w: float, j: float, c1: float, ki: float, c2: float, wc: float, tau: float) -> tuple[float, float]:
    """(cos, sin) of the phase of e2 / torque at ``w`` [rad/s] in AACA's linear loop with a lag ``tau`` [s].

    ``E2/T = (s + c1 + ki/s) / (J s² + e^{−sτ} (c2 (s + c1 + ki/s) + wc))`` at ``s = jw`` (rigid shaft of
    inertia J); (1, 0) at ``w = 0``.
    """
    if w == 0.0:
        return 1.0, 0.0
    nr, ni = c1, w - ki / w  # s + c1 + ki/s
    cr, sr = math.cos(w * tau), -math.sin(w * tau)  # e^{-j w tau}
    fr, fi = c2 * nr + wc, c2 * ni  # c2 (s + c1 + ki/s) + wc
    dr = -j * w * w + (cr * fr - sr * fi)
    di = cr * fi + sr * fr
    qr, qi = nr * dr + ni * di, ni * dr - nr * di  # num × conj(den)
    m = math.sqrt(qr * qr + qi * qi)
    return qr / m, qi / m


def _ahead(s: float, c: float, phi: float) -> tuple[float, float]:
    """(sin, cos) of the angle ``phi`` ahead of the one whose (sin, cos) is (s, c); (s, c) itself when ``phi`` is 0."""
    if phi == 0.0:
        return s, c
    cp, sp = math.cos(phi), math.sin(phi)
    return s * cp + c * sp, c * cp - s * sp


#: Largest magnitude of an AACA gain, rate or bound: far beyond any useful value, and the compiled law's
#: arithmetic (squares of the design constants) stays finite.
MAX_GAIN = 1e12
#: Highest design bandwidth [Hz]: far above any feed drive's closed loop (tens of hertz) and its control rate.
MAX_BANDWIDTH_HZ = 1e4
_GAIN_FLAGS = ("identifier", "cogging_compensation", "cogging_phase_compensation")
#: (low, low excluded, high) of the numeric fields that are not >= 0 and <= MAX_GAIN.
_GAIN_RANGES = {
    "bandwidth_hz": (0.0, True, MAX_BANDWIDTH_HZ),
    "identifier_bandwidth_hz": (0.0, True, MAX_BANDWIDTH_HZ),
    "observer_k0": (-MAX_GAIN, False, MAX_GAIN),
    "observer_k1": (-MAX_GAIN, False, MAX_GAIN),
    "reference_error_rad_s": (0.0, True, MAX_GAIN),
    "identifier_forgetting_s": (0.0, True, MAX_GAIN),
    "identifier_noise_n_m": (0.0, True, MAX_GAIN),
    "cogging_gate_offset_orders": (0.0, True, MAX_GAIN),
}


@dataclass(frozen=True)
class AACAGains:
    """Design constants of AACA (fixed before any suite is run; see docs/aaca.md)."""

    bandwidth_hz: float = DEFAULT_BANDWIDTH_HZ
    observer_k0: float = 0.0
    observer_k1: float = 0.0
    adaptation_rate: float = 0.1  # 1/s at the reference error; chosen by `ddhls-gym tune-aaca`
    reference_error_rad_s: float = 1e-3
    leakage_per_s: float = 0.5  # σ-modification: estimates relax toward their starting values (robustness)
    bounds: tuple[float, float] = (0.2, 5.0)  # projection of friction parameters, multiples of nominal
    inertia_bounds: tuple[float, float] = (0.7, 1.5)  # inertias are known from geometry to ±30 %
    disturbance_bound_n_m: float = 0.5
    identifier: bool = True  # screw-shaft identifier for J_s and the thread film (docs/aaca.md, "Identifier")
    identifier_bandwidth_hz: float = 3.0  # its low-pass: 12× below the 36 Hz cogging at the bias speed
    identifier_gate_n_m: float = 1e-3  # learns only where inertia + film torque exceed this [N·m]
    identifier_min_samples: int = 1000  # informative samples before its estimates replace the gradient law's
    identifier_forgetting_s: float = 10.0  # memory of the recursive least squares (bounded-trace forgetting)
    identifier_noise_n_m: float = 2e-5  # residual of the filtered balance (unmodelled cogging and ripple)
    cogging_compensation: bool = False  # not in the paper's AACA: the "AACA+CC" variant (docs/aaca.md)
    cogging_rate: float = 3.0  # 1/s at the reference error, relative to the cogging amplitude; `tune-aaca --cogging`
    # AACA+CC with the loop's phase: the feedforward at the angle the shaft has when the torque acts, the update
    # rotated by the closed loop's phase at the cogging frequency (docs/aaca.md, "Cogging compensation");
    # None: on, except on the v1 plant (its published design)
    cogging_phase_compensation: bool | None = None
    # AACA+CC's noise gate (``ddhls_gym.task.noise_gate``, the harmonic cancellers' gate): a shaft's cogging law
    # adapts only where its e2 holds the cogging order above the noise next to it. The margin c (0: no gate, the
    # v1 plant's design) is chosen by `tune-aaca --cogging-gate`; the noise band lies this many orders above the
    # cogging's (``COGGING_GATE_OFFSET_ORDERS``)
    cogging_gate_margin: float = 0.0
    cogging_gate_offset_orders: float = COGGING_GATE_OFFSET_ORDERS

    def __post_init__(self) -> None:
        """Check every field (`ConfigError` naming ``aaca_gains.<field>``); the bound pairs become tuples."""
        for f in dataclasses.fields(self):
            value, key = getattr(self, f.name), f"aaca_gains.{f.name}"
            if f.name in _GAIN_FLAGS:
                if not isinstance(value, bool) and not (value is None and f.name == "cogging_phase_compensation"):
                    raise ConfigError(f"{key} = {show_value(value)}: must be true or false"
                                      + (" (or None)" if f.name == "cogging_phase_compensation" else ""))
            elif f.name in ("bounds", "inertia_bounds"):
                if isinstance(value, (str, bytes)) or not isinstance(value, Sequence) or len(value) != 2:
                    raise ConfigError(f"{key} = {show_value(value)}: must be a pair [low, high] of multiples of "
                                      "nominal")
                lo, hi = (real_number(v, key) for v in value)
                if not 0.0 < lo <= hi <= MAX_GAIN:
                    raise ConfigError(f"{key} = {show_value(value)}: need 0 < low <= high <= {MAX_GAIN:g}")
                object.__setattr__(self, f.name, (value[0], value[1]))
            elif f.name == "identifier_min_samples":
                if isinstance(value, bool) or not isinstance(value, int) or not 0 <= value <= MAX_GAIN:
                    raise ConfigError(f"{key} = {show_value(value)}: must be an integer in [0, {MAX_GAIN:g}]")
            else:
                number = real_number(value, key)
                low, open_low, high = _GAIN_RANGES.get(f.name, (0.0, False, MAX_GAIN))
                if number > high or number < low or (open_low and number == low):
                    op = ">" if open_low else ">="
                    raise ConfigError(f"{key} = {show_value(value)}: must be {op} {low:g} and <= {high:g} "
                                      "(beyond any useful gain; the compiled law's arithmetic stays finite)")
        if 0.0 < self.cogging_gate_margin < 1.0:
            raise ConfigError(f"aaca_gains.cogging_gate_margin = {show_value(self.cogging_gate_margin)}: must be 0 "
                              "(no gate) or >= 1")


class _Identifier:
    """Constants of the screw-shaft identifier (``aaca_kernel.identify``) and its initial state."""

    def __init__(self, ctrl: AACAController, gains: AACAGains) -> None:
        self.on = gains.identifier
        self.lam = 2.0 * math.pi * gains.identifier_bandwidth_hz
        self.a = math.exp(-self.lam * ctrl.dt)
        self.gate = gains.identifier_gate_n_m
        self.min_samples = float(gains.identifier_min_samples)
        self.settle = float(round(6.0 / (self.lam * ctrl.dt)))  # six filter time constants
        self.r0 = gains.identifier_noise_n_m ** 2
        self.forget = 1.0 - ctrl.dt / gains.identifier_forgetting_s
        lug = ctrl.params.screw_bearings
        self.fc_bs, self.s2_bs = lug.coulomb, lug.sigma2
        bound = gains.disturbance_bound_n_m
        self.theta0 = [ctrl._j_nom[0], ctrl._c_nom[0], 1.0, 0.0, 0.0, 0.0]
        self.scale = [ctrl._j_nom[0], ctrl._c_nom[0], 1.0, 0.01, 0.01, 0.01]
        self.low = [ctrl._j_low[0], ctrl._c_low[0], gains.bounds[0], -bound, -bound, -bound]
        self.high = [ctrl._j_high[0], ctrl._c_high[0], gains.bounds[1], bound, bound, bound]
        self.p0 = [self.scale[i] ** 2 if i == j else 0.0 for i in range(K.N_ID) for j in range(K.N_ID)]

    def fresh_state(self) -> dict:
        """The identifier's state at a reset (plain lists for ``act_reference``)."""
        return {"steps": 0.0, "count": 0.0, "filt": [0.0] * (2 * K.N_ID_SIG), "theta": list(self.theta0),
                "p": list(self.p0)}

    def step(self, st: dict, first: bool, tau: float, w_s: float, yc: float, gf: float, sin_s: float,
             cos_s: float) -> bool:
        """Plain-Python twin of ``aaca_kernel.identify`` (same operations in the same order)."""
        a, lam, filt = self.a, self.lam, st["filt"]

        def lowpass(i: int, u: float) -> tuple[float, float]:
            j = 2 * i
            if first:
                filt[j] = u
                filt[j + 1] = u
            y1 = a * filt[j] + (1.0 - a) * u
            y2 = a * filt[j + 1] + (1.0 - a) * y1
            filt[j] = y1
            filt[j + 1] = y2
            return y2, lam * (y1 - y2)

        n = K.N_ID
        known = self.fc_bs * (1.0 if w_s >= 0.0 else -1.0) + self.s2_bs * w_s
        y, _ = lowpass(0, tau - known)
        phi = [0.0] * n
        _, phi[0] = lowpass(1, w_s)
        phi[1], _ = lowpass(2, yc)
        phi[2], _ = lowpass(3, gf)
        phi[3] = 1.0
        phi[4], _ = lowpass(4, sin_s)
        phi[5], _ = lowpass(5, cos_s)
        st["steps"] += 1.0
        th, pm, scale = st["theta"], st["p"], self.scale
        informative = abs(scale[0] * phi[0]) + abs(scale[1] * phi[1]) > self.gate
        if st["steps"] > self.settle and informative:
            e = y
            for i in range(n):
                e -= phi[i] * th[i]
            pphi = [0.0] * n
            den = self.r0
            for i in range(n):
                acc = 0.0
                for j in range(n):
                    acc += pm[n * i + j] * phi[j]
                pphi[i] = acc
                den += phi[i] * acc
            trace = 0.0
            for i in range(n):
                th[i] = min(self.high[i], max(self.low[i], th[i] + pphi[i] * e / den))
                for j in range(n):
                    pm[n * i + j] -= pphi[i] * pphi[j] / den
                trace += pm[n * i + i] / (scale[i] * scale[i])
            if trace < n:
                for i in range(n * n):
                    pm[i] /= self.forget
            st["count"] += 1.0
        return st["count"] >= self.min_samples


class _LuGreEstimate:
    """Two observers and three adapted parameters of one rolling component (plain floats: speed)."""

    def __init__(self, lug: LuGreParams, v_nom: float, gains: AACAGains, dt: float) -> None:
        self.lug = lug
        self.sigma0_nom = lug.sigma0
        self.theta_nom = np.array([lug.sigma0, lug.sigma1, lug.sigma2])
        lo, hi = gains.bounds
        self.low, self.high = (lo * self.theta_nom).tolist(), (hi * self.theta_nom).tolist()
        z_nom = lug.coulomb / lug.sigma0
        y_nom = np.array([z_nom, max(v_nom, lug.stribeck_velocity), max(v_nom, lug.stribeck_velocity)])
        self.gamma = (gains.adaptation_rate * self.theta_nom / (y_nom * gains.reference_error_rad_s)).tolist()
        self.k0, self.k1 = gains.observer_k0, gains.observer_k1
        self.leak = gains.leakage_per_s
        self.dt = dt
        self._nom = self.theta_nom.tolist()
        self._fc, self._fs = lug.coulomb, lug.static
        self._vs, self._delta = lug.stribeck_velocity, lug.stribeck_exponent
        self.reset()

    @property
    def theta(self) -> np.ndarray:
        """Estimates (σ0, σ1, σ2) of the plain-Python reference law (``act_reference``).

        The compiled ``AACAController.act`` keeps its own state: read it with
        ``AACAController.adapted_parameters()``.
        """
        return np.array(self._theta)

    def reset(self) -> None:
        self._theta = self.theta_nom.tolist()
        self.z0 = self.z1 = 0.0

    def rate(self, v: float) -> float:
        """a(v) = σ0 |v| / g(v) with the nominal Stribeck level."""
        s = (abs(v) / self._vs) ** self._delta
        g = self._fc + (self._fs - self._fc) * math.exp(-s) if s < 700.0 else self._fc
        return self.sigma0_nom * abs(v) / g

    def start(self, v: float) -> None:
        """Observers at the steady offset of the starting speed."""
        a = self.rate(v)
        self.z0 = self.z1 = v / a if a > 0 else 0.0

    def force(self, v: float, a: float | None = None) -> float:
        """The friction estimate at speed ``v`` (``a``: ``rate(v)`` if already computed)."""
        t0, t1, t2 = self._theta
        if a is None:
            a = self.rate(v)
        return t0 * self.z0 + t1 * (v - a * self.z1) + t2 * v

    def update(self, v: float, e2: float, a: float | None = None) -> None:
        """Adaptive law (projected, σ-modified) and exact observer update over one control period."""
        if a is None:
            a = self.rate(v)
        dt, leak = self.dt, self.leak
        th0, th1, th2 = self._theta
        g0, g1, g2 = self.gamma
        n0, n1, n2 = self._nom
        lo0, lo1, lo2 = self.low
        hi0, hi1, hi2 = self.high
        self._theta = [min(hi0, max(lo0, th0 - (g0 * self.z0 * e2 + leak * (th0 - n0)) * dt)),
                       min(hi1, max(lo1, th1 - (g1 * (v - a * self.z1) * e2 + leak * (th1 - n1)) * dt)),
                       min(hi2, max(lo2, th2 - (g2 * v * e2 + leak * (th2 - n2)) * dt))]
        x = a * dt
        phi = dt if x < 1e-12 else -math.expm1(-x) / a
        e = math.exp(-x)
        self.z0 = e * self.z0 + phi * (v - self.k0 * e2)
        self.z1 = e * self.z1 + phi * (v + self.k1 * a * e2)


class AACAController(Controller):
    """All-component adaptive friction compensation; ``act(obs)`` returns normalised torque commands.

    Parameters
    ----------
    params : PlantParams, optional
        The friction and plant parameters the controller starts from (nominal values, or ACRFIM's
        identified ones loaded with ``load_plant_params``).
    gains : AACAGains, optional
        By default :func:`tuned_gains` of ``params`` (the tuned constants of its plant generation).
    drive_mode : {"dual", "single"}
    bias_rad_s : float
        The episode's bias speed ω0 (the env's rule gives 2π rad/s unless the case sets it).
    control_period_s : float
    bias_schedule : sequence of (time_s, bias_rad_s), optional
        The episode's bias schedule when ω0 changes during the run (``ddhls_gym.physics.bias_schedule``;
        its first speed is ``bias_rad_s``). The law then uses ω0 at each period's time (the k-th call of
        ``act`` after ``reset`` is at t = k·dt) and adds its rate dω0/dt to both shafts' desired
        accelerations; the viscous adaptation rate, normalised by ω0, follows it. The friction observers
        start at ``bias_rad_s``.
    """

    def __init__(self, params: PlantParams | None = None, gains: AACAGains | None = None, drive_mode: str = "dual",
                 bias_rad_s: float = 2 * math.pi, control_period_s: float = 1e-3,
                 bias_schedule: Any = None) -> None:
        self.params = params = params or PlantParams()
        self.gains = gains = gains or tuned_gains(params, drive_mode=drive_mode)
        self.dual = drive_mode == "dual"
        self.bias = bias_rad_s if self.dual else 0.0
        self.bias_schedule = None if bias_schedule is None or not self.dual else check_schedule(bias_schedule)
        self._schedule0 = pack_schedule(self.bias_schedule)  # the episode's (zeros: a constant bias)
        self._schedule = self._schedule0.copy()  # the one in use (``follow_bias`` rewrites it)
        self.dt = control_period_s
        tr = params.transmission
        self.p = p = params.lead_ratio
        mp2 = tr.table_mass_kg * p * p
        self.j_nom = np.array([tr.screw_inertia_kg_m2 + mp2, tr.nut_inertia_kg_m2 + mp2])
        self.peak = np.array([params.screw_motor.peak_torque_n_m, params.nut_motor.peak_torque_n_m])
        w = 2 * math.pi * gains.bandwidth_hz
        self.c1, self.ki = w, 0.5 * w * w
        self.c2 = 2.0 * self.j_nom * w
        self.wc = 0.5 * self.j_nom * w * w
        self.bearings = _LuGreEstimate(params.screw_bearings, self.bias, gains, self.dt)
        self.guide = _LuGreEstimate(params.guide, 1e-6, gains, self.dt)
        self.nut_rolling = _LuGreEstimate(params.nut_rolling, self.bias, gains, self.dt)
        c_nom = params.viscous_coefficients()  # at the oil's reference temperature
        self.c_nom = np.array([c_nom["thread_film"], c_nom["nut_bearings"]])
        lo, hi = gains.bounds
        self.c_low, self.c_high = lo * self.c_nom, hi * self.c_nom
        self.gamma_c = gains.adaptation_rate * self.c_nom / (max(self.bias, 1.0) * gains.reference_error_rad_s)
        self.gamma_j = gains.adaptation_rate * self.j_nom / (1.0 * gains.reference_error_rad_s)
        self.gamma_d = gains.adaptation_rate * 0.01 / gains.reference_error_rad_s
        cog = (params.screw_motor.cogging_amplitude_n_m, params.nut_motor.cogging_amplitude_n_m)
        self._gamma_cog = [gains.cogging_rate * max(a, 1e-3) / gains.reference_error_rad_s for a in cog]
        phased = gains.cogging_phase_compensation
        if phased is None:
            phased = plant_generation(params) != "v1"
        delay = params.integrator.computation_delay_periods
        self._cog_n = [float(params.screw_motor.cogging_periods_per_rev),
                       float(params.nut_motor.cogging_periods_per_rev)]
        # the torque acts (d + 1/2) periods after the measurement (delay, then the hold); the loop's lag adds the
        # encoder speed's backward difference (1/2 period)
        lead = delay + 0.5 if phased else 0.0
        self._cog_lead = [n * lead * self.dt for n in self._cog_n]  # regressor rotation per rad/s of shaft speed
        self._cog_tau = (delay + 1.0) * self.dt if phased else -1.0  # < 0: no phase in the update
        # the phase is the rigid model's: near the drive train's axial mode it is wrong by up to 180°, so the
        # cogging law adapts only below COGGING_MODE_FRACTION of that mode (above it the loop filters the cogging)
        self._cog_gate_beta = 1.0 - math.exp(-self.dt / GATE_TAU_S) if gains.cogging_gate_margin > 0.0 else 0.0
        # the bands separate when the noise band lies a band's width away: offset × |ω| × τ ≥ 1; below that speed
        # (the single drive's screw at its feed) the gate cannot tell a harmonic from noise and the law adapts
        # ungated, the cogging then a slow function of position
        self._cog_gate_wsep = 1.0 / (gains.cogging_gate_offset_orders * GATE_TAU_S)
        self._cog_wmax = math.inf
        if phased and params.drivetrain.model == "compliant":
            mode_hz, _ = axial_mode(params, drive_mode)
            self._cog_wmax = 2.0 * math.pi * COGGING_MODE_FRACTION * mode_hz
        self.lam = params.oil.viscosity_temperature_coefficient
        self.t_ref = params.oil.reference_temperature_c
        # plain-float copies for the per-step law (numpy on 2-element arrays costs more than the arithmetic)
        ilo, ihi = gains.inertia_bounds
        self._peak, self._wc, self._c2 = self.peak.tolist(), self.wc.tolist(), self.c2.tolist()
        self._c_nom, self._c_low, self._c_high = self.c_nom.tolist(), self.c_low.tolist(), self.c_high.tolist()
        self._j_nom = self.j_nom.tolist()
        self._j_low, self._j_high = (ilo * self.j_nom).tolist(), (ihi * self.j_nom).tolist()
        self._gamma_c, self._gamma_j = self.gamma_c.tolist(), self.gamma_j.tolist()
        self.identifier = _Identifier(self, gains)
        self._const = K.pack_constants(self)
        self._state = np.zeros(K.N_STATE)
        self._obs = np.zeros(N_OBS, dtype=np.float32)  # the env's dtype: one compiled step for one env and batches
        self._out = np.zeros(2, dtype=np.float32)
        self.reset()

    def shaft_loop(self) -> np.ndarray:
        """Each shaft's linearised loop (2, 8): the columns of ``ddhls_gym.task.loop_model.LOOP_FIELDS``.

        The design inertia, ``c1``, ``ki``, ``c2`` and ``wc`` of each shaft, the loop's lag ``(d + 1) dt``, the
        motor's current-loop time constant and the highest frequency at which the rigid model's phase holds:
        ``COGGING_MODE_FRACTION`` of the drive train's axial mode on a compliant design plant, else infinite
        (``docs/aaca.md``, "The loop's phase").
        """
        lag = (self.params.integrator.computation_delay_periods + 1.0) * self.dt
        w_max = math.inf
        if self.params.drivetrain.model == "compliant":
            mode_hz = axial_mode(self.params, "dual" if self.dual else "single")[0]
            w_max = 2.0 * math.pi * COGGING_MODE_FRACTION * mode_hz
        motors = (self.params.screw_motor, self.params.nut_motor)
        return np.array([[self.j_nom[k], self.c1, self.ki, self.c2[k], self.wc[k], lag,
                          motors[k].current_loop_time_constant_s, w_max] for k in range(2)])

    def follow_bias(self, schedule: np.ndarray) -> None:
        """Follow a packed bias schedule decided during the run, from the next period on.

        ``schedule`` is the environment's (``ddhls_gym.physics.bias_schedule``, rewritten by
        ``ddhls_gym.envs.residual.bias`` when its agent sets the bias speed), so the shaft-speed references
        and their rate follow the same ω0 as the observation. :meth:`reset` returns to the episode's own
        schedule or constant bias.

        Raises
        ------
        ConfigError
            In single-drive mode (no bias speed) or for a schedule of the wrong shape.
        """
        if not self.dual:
            raise ConfigError("follow_bias: the single drive has no bias speed")
        schedule = np.asarray(schedule, dtype=np.float64)
        if schedule.shape != (SCHEDULE_SIZE,):
            raise ConfigError(f"follow_bias: expected a packed schedule of shape ({SCHEDULE_SIZE},), "
                              f"got {schedule.shape}")
        self._schedule[:] = schedule
        self._const[K.C_SCHED:K.C_SCHED + SCHEDULE_SIZE] = schedule

    def match_bias(self, bias_rad_s: float, bias_schedule: Any = None) -> None:
        """Take the episode's bias speed ω0 and schedule (``env.unwrapped.episode``); re-initialise if they differ.

        The env raises ω0 above 2π rad/s for fast references (its rule ``max(2π, 10·max|v_d|/p)``), and
        AACA's shaft speeds ``ω = ω0 + …`` must use the same ω0 (and, when it changes during the run,
        the same schedule). ``ddhls_gym.studies.evaluate.run_case`` calls this after every ``env.reset``.
        """
        target = float(bias_rad_s) if self.dual else 0.0
        schedule = None if bias_schedule is None or not self.dual else check_schedule(bias_schedule)
        if target != self.bias or schedule != self.bias_schedule:
            self.__init__(self.params, self.gains, "dual" if self.dual else "single", bias_rad_s, self.dt,
                          bias_schedule=schedule)

    def reset(self, seed: int | None = None) -> None:
        """Back to the nominal parameters; integrators and observers re-start from the next observation."""
        del seed
        for est in (self.bearings, self.guide, self.nut_rolling):
            est.reset()
        self._c_hat = self.c_nom.tolist()
        self._j_hat = self.j_nom.tolist()
        self._d_hat = [0.0, 0.0]
        self._chi = [0.0, 0.0]
        self._first = True
        st = self._state
        st[:] = 0.0
        st[K.S_C:K.S_C + 2] = self._c_hat
        st[K.S_J:K.S_J + 2] = self._j_hat
        st[K.S_FIRST] = 1.0
        for k, est in enumerate((self.bearings, self.guide, self.nut_rolling)):
            st[K.S_EST + 5 * k:K.S_EST + 5 * k + 3] = est._nom
        self._id = self.identifier.fresh_state()
        st[K.S_ID_THETA:K.S_ID_THETA + K.N_ID] = self._id["theta"]
        st[K.S_ID_P:K.S_ID_P + K.N_ID * K.N_ID] = self._id["p"]
        self._cog = [0.0, 0.0, 0.0, 0.0]
        self._cog_gate = [0.0] * (2 + 2 * GATE_BANDS)  # act_reference's copy of the gate (the kernel's S_CCG)
        self._k = 0  # periods since reset (act_reference's clock of the bias schedule)
        self._schedule[:] = self._schedule0  # the episode's own bias again (``follow_bias`` may have changed it)
        if self.dual:
            self._const[K.C_SCHED:K.C_SCHED + SCHEDULE_SIZE] = self._schedule0

    @property
    def c_hat(self) -> np.ndarray:
        """Adapted viscous coefficients [thread film, nut bearings] at the reference temperature."""
        return self._state[K.S_C:K.S_C + 2].copy()

    @property
    def j_hat(self) -> np.ndarray:
        """Adapted inertias [screw, nut]."""
        return self._state[K.S_J:K.S_J + 2].copy()

    @property
    def d_hat(self) -> np.ndarray:
        """Adapted lumped disturbances [screw, nut] (N·m)."""
        return self._state[K.S_D:K.S_D + 2].copy()

    @property
    def identified(self) -> dict[str, float]:
        """The identifier's estimates and how many informative samples it has used (compiled ``act``)."""
        st = self._state
        th = st[K.S_ID_THETA:K.S_ID_THETA + K.N_ID]
        names = ("screw_inertia", "thread_film", "guide_scale", "offset_n_m", "cogging_sin_n_m", "cogging_cos_n_m")
        return {**dict(zip(names, th.tolist(), strict=True)), "samples": float(st[K.S_ID_COUNT]),
                "in_use": bool(self.identifier.on and st[K.S_ID_COUNT] >= self.identifier.min_samples)}

    def adapted_parameters(self) -> dict[str, np.ndarray]:
        """Current estimates (for inspection and tests): LuGre (σ̂0, σ̂1, σ̂2) per component, viscous, inertia, d̂."""
        st = self._state
        lugre = {name: st[K.S_EST + 5 * k:K.S_EST + 5 * k + 3].copy()
                 for k, name in enumerate(("screw_bearings", "guide", "nut_rolling"))}
        return {**lugre, "viscous": self.c_hat, "inertia": self.j_hat, "disturbance": self.d_hat,
                "cogging": st[K.S_CC:K.S_CC + 4].copy()}

    def act(self, observation: np.ndarray) -> np.ndarray:
        """Normalised torque commands ``[screw, nut]`` (float32) for one observation (compiled law)."""
        obs = self._obs
        obs[:] = observation[:N_OBS]  # read as float32, the observation space's dtype
        K.aaca_step(obs, self._state, self._const, self._out)
        return self._out.copy()

    def act_reference(self, observation: np.ndarray) -> np.ndarray:
        """The same law in plain Python: the reference the compiled ``act`` is tested against.

        Keeps its own state (the estimator objects and lists); do not mix it with ``act`` in one
        episode.
        """
        o = observation.tolist() if isinstance(observation, np.ndarray) else [float(x) for x in observation]
        p, dt = self.p, self.dt
        v_d, a_d = o[Obs.REFERENCE_VELOCITY] * SPEED_SCALE_M_S, o[Obs.REFERENCE_ACCELERATION] * ACCEL_SCALE_M_S2
        e1 = (-o[Obs.TABLE_ERROR] * ERROR_SCALE_M / p, -o[Obs.NUT_ERROR] * ERROR_SCALE_M / p)
        # screw and nut speed errors
        de1 = (-o[Obs.SCREW_SPEED_ERROR] * SPEED_SCALE_M_S / p, -o[Obs.NUT_SPEED_ERROR] * SPEED_SCALE_M_S / p)
        scheduled = self.dual and self._schedule[0] > 0.0
        if scheduled:  # the bias speed and its rate at this period's time
            t = float(self._k) * dt
            bias, alpha0 = bias_at(self._schedule, t), bias_rate_at(self._schedule, t)
        else:
            bias, alpha0 = self.bias, 0.0
        self._k += 1
        w_s = bias + v_d / p + de1[0]
        w_n = bias + de1[1]
        w_r = w_s - w_n
        v = p * w_r
        f_nut = math.exp(-self.lam * (oil_temperature_c(o[Obs.OIL_TEMP_THREAD_FILM]) - self.t_ref))
        f_hb = math.exp(-self.lam * (oil_temperature_c(o[Obs.OIL_TEMP_NUT_BEARINGS]) - self.t_ref))
        first = self._first
        if first:
            self.bearings.start(w_s)
            self.guide.start(v)
            self.nut_rolling.start(w_n)
        c1, ki = self.c1, self.ki
        chi = self._chi
        chi[0] += dt * e1[0]
        chi[1] += dt * e1[1]
        e2 = (de1[0] + c1 * e1[0] + ki * chi[0], de1[1] + c1 * e1[1] + ki * chi[1])
        if scheduled:  # both shafts' desired accelerations carry the bias speed's
            dalpha = ((a_d / p + alpha0) - c1 * de1[0] - ki * e1[0], alpha0 - c1 * de1[1] - ki * e1[1])
        else:
            dalpha = (a_d / p - c1 * de1[0] - ki * e1[0], 0.0 - c1 * de1[1] - ki * e1[1])
        a_bs, a_g, a_bn = self.bearings.rate(w_s), self.guide.rate(v), self.nut_rolling.rate(w_n)
        f_g = self.guide.force(v, a_g)
        c_hat, j_hat, d_hat = self._c_hat, self._j_hat, self._d_hat
        film = c_hat[0] * f_nut * w_r
        friction = (self.bearings.force(w_s, a_bs) + p * f_g + film,
                    self.nut_rolling.force(w_n, a_bn) + c_hat[1] * f_hb * w_n - film - p * f_g)
        cog, dual = self._cog, self.dual
        if self.gains.cogging_compensation:  # cogging as a negative friction linear in its (sin, cos) coefficients
            lead_s = self._cog_lead[0] * (bias + v_d / p)
            rs, rc = _ahead(o[Obs.SIN_SCREW_COGGING], o[Obs.COS_SCREW_COGGING], lead_s)
            rns, rnc = _ahead(o[Obs.SIN_NUT_COGGING], o[Obs.COS_NUT_COGGING], self._cog_lead[1] * bias)
            cog_s = cog[0] * rs + cog[1] * rc
            cog_n = cog[2] * rns + cog[3] * rnc
            friction = (friction[0] + cog_s, friction[1] + cog_n if dual else friction[1])
        bound = self.gains.disturbance_bound_n_m
        if self._first:  # bumpless start: the lumped disturbance absorbs the model's start error
            for k in range(2):
                d_hat[k] = min(bound, max(-bound, o[Obs.PREVIOUS_ACTION_SCREW + k] * self._peak[k] - friction[k]))
            self._first = False
        tau = [j_hat[k] * dalpha[k] + friction[k] + d_hat[k] - self._wc[k] * e1[k] - self._c2[k] * e2[k]
               for k in range(2)]
        # adaptation and observers (after the command: they use this period's errors)
        self.bearings.update(w_s, e2[0], a_bs)
        self.guide.update(v, p * (e2[0] - e2[1]), a_g)
        self.nut_rolling.update(w_n, e2[1], a_bn)
        y_c = (f_nut * w_r * (e2[0] - e2[1]), f_hb * w_n * e2[1])
        leak = self.gains.leakage_per_s
        for k in range(2):
            g_c = self._gamma_c[k]
            if scheduled:  # the rate is normalised by the bias speed (the regressor grows with it): at this period's
                g_c = g_c * (max(self.bias, 1.0) / max(bias, 1.0))
            step_c = (g_c * y_c[k] + leak * (c_hat[k] - self._c_nom[k])) * dt
            c_hat[k] = min(self._c_high[k], max(self._c_low[k], c_hat[k] - step_c))
            step_j = (self._gamma_j[k] * dalpha[k] * e2[k] + leak * (j_hat[k] - self._j_nom[k])) * dt
            j_hat[k] = min(self._j_high[k], max(self._j_low[k], j_hat[k] - step_j))
            d_hat[k] = min(bound, max(-bound, d_hat[k] - self.gamma_d * e2[k] * dt))  # d̂ is the integral: no leakage
        if self.gains.cogging_compensation:
            g0, g1 = self._gamma_cog[0] * e2[0] * dt, self._gamma_cog[1] * e2[1] * dt
            w_cog = (self._cog_n[0] * (bias + v_d / p), self._cog_n[1] * bias)
            if abs(w_cog[0]) > self._cog_wmax:
                g0 = 0.0
            if abs(w_cog[1]) > self._cog_wmax:
                g1 = 0.0
            us, uc = o[Obs.SIN_SCREW_COGGING], o[Obs.COS_SCREW_COGGING]
            # the noise gate: each shaft's law adapts only where its e2 holds the cogging order (a shaft too slow
            # for the bands to separate adapts ungated)
            beta, gate, margin = self._cog_gate_beta, self._cog_gate, self.gains.cogging_gate_margin
            offset, wsep = self.gains.cogging_gate_offset_orders, self._cog_gate_wsep
            if beta > 0.0 and abs(bias + v_d / p) >= wsep:
                gate[0] += w_s * dt
                g0 *= _gate_weight(e2[0], us, uc, (self._cog_n[0] + offset) * gate[0], beta, margin, gate, 2)
            if beta > 0.0 and dual and abs(bias) >= wsep:
                gate[1] += w_n * dt
                g1 *= _gate_weight(e2[1], o[Obs.SIN_NUT_COGGING], o[Obs.COS_NUT_COGGING],
                                   (self._cog_n[1] + offset) * gate[1], beta, margin, gate, 2 + GATE_BANDS)
            if self._cog_tau >= 0.0:  # the regressor advanced by the loop's phase at the cogging frequency
                cp, sp = _loop_phase(w_cog[0], self._j_nom[0], c1, ki, self._c2[0], self._wc[0], self._cog_tau)
                us, uc = us * cp + uc * sp, uc * cp - us * sp
            cog[0] = min(bound, max(-bound, cog[0] - g0 * us))
            cog[1] = min(bound, max(-bound, cog[1] - g0 * uc))
            if dual:
                us, uc = o[Obs.SIN_NUT_COGGING], o[Obs.COS_NUT_COGGING]
                if self._cog_tau >= 0.0:
                    cp, sp = _loop_phase(w_cog[1], self._j_nom[1], c1, ki, self._c2[1], self._wc[1], self._cog_tau)
                    us, uc = us * cp + uc * sp, uc * cp - us * sp
                cog[2] = min(bound, max(-bound, cog[2] - g1 * us))
                cog[3] = min(bound, max(-bound, cog[3] - g1 * uc))
        idf = self.identifier
        if idf.on and idf.step(self._id, first, o[Obs.PREVIOUS_ACTION_SCREW] * self._peak[0], w_s, f_nut * w_r,
                               p * f_g, o[Obs.SIN_SCREW_COGGING], o[Obs.COS_SCREW_COGGING]):
            j_hat[0] = self._id["theta"][0]  # the identified values take over from the gradient law
            c_hat[0] = self._id["theta"][1]
        if not self.dual:
            tau[1] = 0.0
        return np.array([min(1.0, max(-1.0, tau[0] / self._peak[0])), min(1.0, max(-1.0, tau[1] / self._peak[1]))],
                        dtype=np.float32)


def tuned_gains(params: PlantParams, drive_mode: str = "dual", **overrides: Any) -> AACAGains:
    """AACA's gains for a controller designed on ``params``: its plant generation's tuned bandwidth and rates.

    ``drive_mode`` picks the cogging rate tuned on that drive; ``overrides`` are :class:`AACAGains` fields (an
    unknown one or a bad value raises ``ConfigError`` naming it).
    """
    tuned = tuned_constants(params)
    rate = tuned.cogging_rate_single if drive_mode == "single" else tuned.cogging_rate
    base = {"bandwidth_hz": tuned.bandwidth_hz, "adaptation_rate": tuned.adaptation_rate,
            "cogging_rate": rate, "cogging_gate_margin": tuned.cogging_gate_margin}
    names = [f.name for f in dataclasses.fields(AACAGains)]
    unknown = [k for k in overrides if k not in names]
    if unknown:
        raise ConfigError(f"aaca_gains: unknown field(s) {unknown}; AACAGains has {names}")
    return AACAGains(**{**base, **overrides})


def make_aaca(params: PlantParams | Any = None, *, drive_mode: str = "dual",
              gains: AACAGains | Mapping[str, Any] | None = None, bias_rad_s: float = 2 * math.pi,
              control_period_s: float | None = None, bias_schedule: Any = None) -> AACAController:
    """The registry's factory (``"aaca"``, ``"aaca-cc"`` in :mod:`ddhls_gym.task.controllers`).

    ``params`` may be a TOML path or mapping (read onto the newest plant, ``DDHLS-v2``'s), or None
    (that plant); ``gains`` an :class:`AACAGains` (used as it is) or a mapping of its fields over
    :func:`tuned_gains` (an unknown field raises ``ConfigError`` naming it). ``control_period_s`` None
    runs the law at the plant's step (its servo period, or its control period without one).
    """
    params = plant_params_from(params, base=plant_preset("v2"))
    if control_period_s is None:
        control_period_s = params.plant_period_s
    if not isinstance(gains, AACAGains):
        if gains is not None and not isinstance(gains, Mapping):
            raise ConfigError(f"aaca_gains: expected a mapping of AACAGains fields, got {type(gains).__name__}")
        gains = tuned_gains(params, drive_mode=drive_mode, **dict(gains or {}))
    return AACAController(params, gains, drive_mode=drive_mode, bias_rad_s=bias_rad_s,
                          control_period_s=control_period_s, bias_schedule=bias_schedule)
