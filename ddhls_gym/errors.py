"""Typed errors of ddhls-gym.

Every error subclasses a built-in (python-control pattern), so callers may catch
``ValueError`` and still get a message that names the offending key or value.
"""

from __future__ import annotations

__all__ = ["ConfigError", "DDHLSError", "PlantInputError", "ResetNeededError"]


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


class ResetNeededError(DDHLSError, RuntimeError):
    """``step`` was called after the episode ended (terminated or truncated) without a ``reset``."""
