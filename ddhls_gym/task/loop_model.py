"""The linear model of one controlled shaft: how its angle answers a torque at a given frequency.

AACA's law, linearised about its reference, is a PID on the shaft angle with gains from its design
bandwidth ``w`` (``c1 = w``, ``ki = w²/2``, ``c2 = 2 J w``, ``wc = J w²/2``; ``docs/aaca.md``): its command is
``J α̇ − c2 e2 − wc e1`` with ``α̇ = a_d − c1 ė1 − ki e1`` and ``e2 = ė1 + c1 e1 + ki ∫e1``, so its feedback on the
angle error is ``C(s) = J (c1 s + ki) + c2 (s + c1 + ki/s) + wc``. With the loop's lag ``τ`` (the computation
delay, the hold and the encoder speed's backward difference, ``(d + 1) dt``) and the motor's current loop (a
first-order lag ``τ_i``) a torque disturbance ``T`` moves the shaft angle by

``Θ / T = 1 / (J s² + e^{−sτ} C(s))``, and a residual torque ``R`` by ``Θ / R = (Θ / T) / (1 + s τ_i)``,

which :func:`angle_response` evaluates at ``s = jω``. An adaptive canceller of a harmonic disturbance needs the
phase of this response at the harmonic's frequency to descend on the error it measures (Bodson, Sacks & Khosla
1994): the harmonic residual ``"harmonic_phased"`` (:mod:`ddhls_gym.envs.residual.harmonic`) turns its update by
it. The model leaves out the friction observers, the adaptive laws, the other shaft and the drive train's
compliance; ``docs/examples/loop_phase.py`` measures how far its phase is from the plant's (within about 40°
from 30 to 240 Hz on the v2 plant). The rigid model fails near the axial mode; a caller limits its use there.
"""

from __future__ import annotations

import math

from numba import njit

__all__ = ["LOOP_FIELDS", "angle_response"]

#: The columns of a shaft's loop constants, as :func:`angle_response` takes them (one row per shaft), then the
#: highest frequency [rad/s] at which the rigid model's phase is used.
LOOP_FIELDS = ("inertia_kg_m2", "c1", "ki", "c2", "wc", "lag_s", "current_loop_s", "max_frequency_rad_s")


@njit(cache=True, error_model="numpy")
def angle_response(w: float, j: float, c1: float, ki: float, c2: float, wc: float, tau: float, tau_i: float
                   ) -> tuple[float, float]:
    """Real and imaginary part of ``Θ/R(jw)`` [rad/(N·m)] for ``w > 0`` [rad/s] (the module's formula)."""
    fr, fi = j * ki + c2 * c1 + wc, j * c1 * w + c2 * (w - ki / w)  # J (c1 s + ki) + c2 (s + c1 + ki/s) + wc
    cr, si = math.cos(w * tau), -math.sin(w * tau)  # e^{-j w tau}
    dr = -j * w * w + (cr * fr - si * fi)  # J s² + e^{-sτ} C(s)
    di = cr * fi + si * fr
    dr, di = dr - di * w * tau_i, di + dr * w * tau_i  # × (1 + s τ_i)
    m = dr * dr + di * di
    return dr / m, -di / m
