"""The noise gate of an adaptive harmonic canceller: adapt a harmonic only where the error has one.

An adaptive feedforward canceller integrates the table error demodulated at a harmonic of the shaft angle. On a
plant with nothing periodic at that order the demodulated error is noise, and the amplitudes follow it: a
random sinusoid is added to the command, which makes the error worse. The gate compares, in narrow bands of
time constant τ, the demodulated power at the harmonic's order N,

``P_h ≈ ⟨(z sin Nθ)⟩² + ⟨(z cos Nθ)⟩²``,

with that at order N + 2½ (``GATE_OFFSET_ORDERS``) of the accumulated (unwrapped) shaft angle, where no
harmonic of the shaft angle lives (``P_n``), and weights the adaptation by

``w = max(0, 1 − c · P_n / P_h)``,

with a margin c ≥ 1: a harmonic must stand c times above the noise floor next to it before it adapts at all,
and adapts at full rate only well above it. Both bands see the same broadband error, so where there is no
harmonic ``P_n / P_h`` scatters around 1 and the weight is mostly 0; a real harmonic raises ``P_h`` alone. The
bands are first-order low-passes (``β = 1 − exp(−dt/τ)``) of the demodulated products, and the powers are
low-passes of the bands' squared magnitudes.

``bands`` holds six numbers per harmonic, from ``offset``: the band at the harmonic (sin, cos), the noise band
(sin, cos), ``P_h`` and ``P_n``. :func:`gate_weight` updates them and returns the weight.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

__all__ = ["GATE_BANDS", "GATE_MARGIN", "GATE_OFFSET_ORDERS", "GATE_TAU_S", "GATE_WARMUP_S", "gate_weight"]

#: Numbers of gate state per harmonic: two bands (sin, cos each) and their two powers.
GATE_BANDS = 6
#: Time constant τ of the bands and powers [s]: a band 0.16 Hz wide around the harmonic.
GATE_TAU_S = 0.25
#: The margin c, chosen by ``ddhls-gym tune-afc --gate`` (``ddhls_gym.studies.tuning.tune_afc_gate``).
GATE_MARGIN = 4.0
#: Time constant [s] of a floor ``exp(−t / GATE_WARMUP_S)`` under the weight at the start of an episode (the
#: canceller's ``gate_warmup_s``); 0: none, chosen by the same procedure (a floor lets the harmonics adapt before
#: the bands can tell them from noise, which on a plant with nothing to cancel leaves noise in the amplitudes).
GATE_WARMUP_S = 0.0
#: The noise band's order above the harmonic's: N + this, a half order where no harmonic of the shaft angle lives,
#: far enough for the two bands to separate within a few tenths of a second at 60 rpm (2.5 Hz apart).
GATE_OFFSET_ORDERS = 2.5


@njit(cache=True, error_model="numpy", _nrt=False, inline="always")
def gate_weight(z: float, s: float, c: float, reference_angle: float, beta: float, margin: float,
                bands: np.ndarray, offset: int) -> float:  # pragma: no cover - compiled
    """Update one harmonic's gate with error ``z`` and return its adaptation weight in [0, 1].

    Parameters
    ----------
    z : float
        The table error this period.
    s, c : float
        sin and cos of the harmonic's phase N θ.
    reference_angle : float
        (N + ½) times the accumulated shaft angle: the phase of the noise band.
    beta : float
        The bands' low-pass coefficient ``1 − exp(−dt/τ)``.
    margin : float
        The margin c of the module docstring.
    bands : ndarray
        The gate state; this harmonic's six numbers start at ``offset``.
    """
    sr, cr = math.sin(reference_angle), math.cos(reference_angle)
    j = offset
    bands[j] += beta * (z * s - bands[j])
    bands[j + 1] += beta * (z * c - bands[j + 1])
    bands[j + 2] += beta * (z * sr - bands[j + 2])
    bands[j + 3] += beta * (z * cr - bands[j + 3])
    bands[j + 4] += beta * (bands[j] ** 2 + bands[j + 1] ** 2 - bands[j + 4])
    bands[j + 5] += beta * (bands[j + 2] ** 2 + bands[j + 3] ** 2 - bands[j + 5])
    if bands[j + 4] <= 0.0:
        return 0.0
    return max(0.0, 1.0 - margin * bands[j + 5] / bands[j + 4])
