"""Scalar draws from a ``numpy.random.Generator``, equal to its own methods' and cheaper per call.

``Generator.uniform(low, high)`` computes ``low + (high - low) * next_double``, the same double that
``Generator.random()`` returns, so :func:`uniform` gives its value bit for bit and consumes the same
state, at about a third of the call overhead (an environment draws a few of these at every reset).
``tests/envs/test_draws.py`` checks the equality.
"""

from __future__ import annotations

import numpy as np

__all__ = ["uniform"]


def uniform(rng: np.random.Generator, low: float, high: float) -> float:
    """``float(rng.uniform(low, high))`` for finite scalar bounds."""
    return low + (high - low) * rng.random()
