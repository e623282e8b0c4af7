"""Typed errors of ddhls-gym.

Every error subclasses a built-in (python-control pattern), so callers may catch
``ValueError`` and still get a message that names the offending key or value.
"""

from __future__ import annotations

__all__ = ["ConfigError", "DDHLSError", "InvalidActionError", "PlantInputError", "ResetNeededError"]


class DDHLSError(Exception):
    """Base class of every error raised on purpose by ddhls-gym."""


class ConfigError(DDHLSError, ValueError):
    """A parameter, configuration file or option is malformed or non-physical.

    The message names the dotted key (e.g. ``guide.sigma0``), the bad value and
    the allowed range.
    """


class PlantInputError(DDHLSError, ValueError):
    """An input to the plant (torque command, disturbance) is non-finite or mis-shaped.

    Raised before any state changes: a step is all-or-nothing.
    """


class InvalidActionError(PlantInputError):
    """An environment's action is not an array of real numbers of the action space's shape, or is non-finite.

    Complex, boolean, string and object arrays, ragged sequences, a wrong shape, NaN and ±inf are refused
    (nothing is cast or dropped). Raised before any state changes. A `PlantInputError`, so a ``ValueError``.
    """


class ResetNeededError(DDHLSError, RuntimeError):
    """``step`` was called before the first ``reset``, or after the episode ended (terminated or truncated)."""
