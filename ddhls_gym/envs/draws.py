"""Scalar draws from a ``numpy.random.Generator``, equal to its own methods' and cheaper per call.

An environment draws a few of these at every reset, where the methods' per-call overhead adds up.

- ``Generator.uniform(low, high)`` computes ``low + (high - low) * next_double``, the same double that
  ``Generator.random()`` returns, so :func:`uniform` gives its value and consumes the same state.
- ``Generator.integers(0, n)`` for a range above 2³² draws by Lemire's multiply-and-reject method
  on the bit generator's raw 64-bit outputs (numpy's ``bounded_lemire_uint64``); :func:`integer_below`
  is that method in Python integers.

``tests/envs/test_draws.py`` checks both against numpy's methods, value and generator state.
"""

from __future__ import annotations

import numpy as np

__all__ = ["between", "integer_below", "uniform"]

_MASK64 = (1 << 64) - 1


def between(u: float, low: float, high: float) -> float:
    """The uniform draw in [low, high) of the double ``u`` in [0, 1), as ``Generator.uniform`` forms it."""
    return low + (high - low) * u


def uniform(rng: np.random.Generator, low: float, high: float) -> float:
    """``float(rng.uniform(low, high))`` for finite scalar bounds."""
    return between(rng.random(), low, high)


def integer_below(rng: np.random.Generator, n: int) -> int:
    """``int(rng.integers(0, n))`` for ``2**32 + 1 < n < 2**64`` (Lemire's method, as numpy draws it)."""
    raw = rng.bit_generator.random_raw
    m = raw() * n
    leftover = m & _MASK64
    if leftover < n:
        threshold = ((1 << 64) - n) % n
        while leftover < threshold:
            m = raw() * n
            leftover = m & _MASK64
    return m >> 64
