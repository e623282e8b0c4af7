"""The friction models ACRFIM fits (the plant model's structure, written from the model equations).

Rolling component (LuGre with temperature and load factors)::

    g(v)  = f_T f_N [Fc + (Fs − Fc) exp(−(|v|/vs)^δ)],   f_T = exp(−κ_T (T − T0)),
    f_N   = (N + N_pre)/(N0 + N_pre),                      σ2(T) = σ2 exp(−λ_g (T − T0))
    F_ss  = sgn(v) g(v) + σ2(T) v                           (steady sliding, the Stribeck curve)
    dz/dt = v − σ0 |v| z / g(v),   F = σ0 z + σ1 dz/dt + σ2(T) v      (dynamic, pre-sliding)

Hydrostatic component: ``T = c(T) ω`` with ``c(T) = c_ref exp(−λ (T − T_ref))``.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

__all__ = ["hydrostatic_coefficient", "lugre_response", "stribeck_force", "stribeck_level"]


def stribeck_level(v: np.ndarray, fc: float, fs: float, vs: float, delta: float, kappa: float, t0: float,
                   npre: float, n0: float, temp: np.ndarray | float, load: np.ndarray | float) -> np.ndarray:
    """g(v, T, N) of a rolling component (≥ 0)."""
    r = np.abs(np.asarray(v, float)) / vs
    scale = np.exp(-kappa * (np.asarray(temp, float) - t0)) * (np.asarray(load, float) + npre) / (n0 + npre)
    return scale * (fc + (fs - fc) * np.exp(-(r**delta)))


def stribeck_force(v: np.ndarray, fc: float, fs: float, vs: float, delta: float, sigma2: float, kappa: float,
                   lam_g: float, t0: float, npre: float, n0: float, temp: np.ndarray | float,
                   load: np.ndarray | float) -> np.ndarray:
    """Steady-state friction F_ss(v) = sgn(v) g(v, T, N) + σ2 exp(−λ_g (T − T0)) v."""
    v = np.asarray(v, float)
    g = stribeck_level(v, fc, fs, vs, delta, kappa, t0, npre, n0, temp, load)
    return np.sign(v) * g + sigma2 * np.exp(-lam_g * (np.asarray(temp, float) - t0)) * v


def hydrostatic_coefficient(c_ref: float, lam: float, t_ref: float, temp: np.ndarray | float) -> np.ndarray:
    """Viscous coefficient c(T) = c_ref exp(−λ (T − T_ref)) of a hydrostatic film."""
    return c_ref * np.exp(-lam * (np.asarray(temp, float) - t_ref))


@njit(cache=True)
def _lugre(q: np.ndarray, dt: float, sig0: float, sig1: float, sig2: float, fc: float, fs: float, vs: float,
           delta: float, z0: float) -> np.ndarray:  # pragma: no cover - compiled
    n = q.shape[0] - 1
    out = np.empty(n)
    z = z0
    for k in range(n):
        v = (q[k + 1] - q[k]) / dt  # the interval's mean velocity, held over the interval
        g = fc + (fs - fc) * math.exp(-((abs(v) / vs) ** delta))
        x = sig0 * abs(v) / g * dt
        if x < 1e-6:
            phi1 = 1.0 - 0.5 * x
            phi2 = 0.5 - x / 6.0
        else:
            e = math.exp(-x)
            phi1 = (1.0 - e) / x
            phi2 = (1.0 - phi1) / x
        z1 = (1.0 - x * phi1) * z + dt * phi1 * v
        zbar = phi1 * z + dt * phi2 * v
        out[k] = sig0 * zbar + sig1 * (z1 - z) / dt + sig2 * v
        z = z1
    return out


def lugre_response(q: np.ndarray, dt: float, sigma0: float, sigma1: float, sigma2: float, fc: float, fs: float,
                   vs: float, delta: float, z0: float = 0.0) -> np.ndarray:
    """Mean LuGre friction over each interval of a sampled position trajectory ``q`` (length ``len(q) − 1``).

    The bristles start at ``z0`` at the first sample; over each interval the velocity is held at the
    interval's mean and the bristle ODE is solved exactly (as the plant's integrator does per sub-step).
    ``fc``/``fs`` are the levels with the temperature and load factors already applied and ``sigma2``
    the viscous coefficient at the run's temperature.
    """
    return _lugre(np.ascontiguousarray(q, dtype=np.float64), float(dt), float(sigma0), float(sigma1),
                  float(sigma2), float(fc), float(fs), float(vs), float(delta), float(z0))
