"""Rolling-bearing friction from the bearing's load: SKF's constant-coefficient frictional moment.

SKF's rolling bearings catalogue estimates a bearing's frictional moment, under normal operating
conditions and a load P ≈ 0.1 C, as ``M = 0.5 μ P d``: P the equivalent dynamic bearing load [N], d the
bore diameter [m], μ a constant friction coefficient of the bearing type (single-row angular-contact ball
bearings 0.0020, double-row and four-point 0.0024; Koyo lists 0.0012–0.0020 for angular-contact ball
bearings). The moment at start-up is higher, up to twice the running one. A preloaded pair of
angular-contact bearings supporting a screw carries its axial preload in each bearing, so the pair's
running moment is ``2 · 0.5 μ F_pre d``.

:func:`support_bearing_friction` gives the LuGre levels of the ``screw_bearings`` component from the
preload the model carries (``screw_bearings.preload_n``, also the load factor's N_pre): the Coulomb level
is the running moment, the static level that times the start-up ratio. The v3 plant preset's
screw-bearing levels are this function's values at its preload (docs/physics.md, section 14).
"""

from __future__ import annotations

from dataclasses import dataclass

from ddhls_gym.errors import ConfigError
from ddhls_gym.physics.params import real_number

__all__ = ["ANGULAR_CONTACT_MU", "SupportBearings", "frictional_moment_n_m", "support_bearing_friction"]

#: SKF's constant friction coefficient μ of single-row angular-contact ball bearings.
ANGULAR_CONTACT_MU = 0.0020


def frictional_moment_n_m(load_n: float, bore_m: float, mu: float = ANGULAR_CONTACT_MU) -> float:
    """SKF's running frictional moment ``M = 0.5 μ P d`` [N·m] of one bearing.

    Parameters
    ----------
    load_n : float
        Equivalent dynamic bearing load P [N] (> 0).
    bore_m : float
        Bore diameter d [m] (> 0).
    mu : float
        Constant friction coefficient of the bearing type (> 0).

    Raises
    ------
    ConfigError
        A value that is not a positive finite number, named.
    """
    values = {"load_n": load_n, "bore_m": bore_m, "mu": mu}
    for name, value in values.items():
        if not real_number(value, name) > 0.0:
            raise ConfigError(f"{name} = {value!r}: must be > 0")
    return 0.5 * float(mu) * float(load_n) * float(bore_m)


@dataclass(frozen=True)
class SupportBearings:
    """A screw's fixed-end support: ``count`` preloaded angular-contact bearings on a journal of ``bore_m``.

    The defaults are a pair on the 25 mm journal of a 35 mm screw, preloaded to 2.5 kN (the 2–3 kN of the
    catalogue range for this size), with the start-up moment 1.5 times the running one (SKF: up to twice).
    """

    preload_n: float = 2500.0
    bore_m: float = 0.025
    count: int = 2
    mu: float = ANGULAR_CONTACT_MU
    startup_ratio: float = 1.5

    def __post_init__(self) -> None:
        if isinstance(self.count, bool) or not isinstance(self.count, int) or self.count < 1:
            raise ConfigError(f"count = {self.count!r}: must be an integer >= 1")
        ratio = real_number(self.startup_ratio, "startup_ratio")
        if not 1.0 <= ratio <= 3.0:
            raise ConfigError(f"startup_ratio = {self.startup_ratio!r}: must be in [1, 3] (SKF: start-up up to 2×)")
        frictional_moment_n_m(self.preload_n, self.bore_m, self.mu)  # checks the other fields

    def running_n_m(self) -> float:
        """The set's running frictional moment [N·m]: ``count · 0.5 μ F_pre d``."""
        return self.count * frictional_moment_n_m(self.preload_n, self.bore_m, self.mu)

    def startup_n_m(self) -> float:
        """The set's break-away moment [N·m]: the running moment times the start-up ratio."""
        return self.startup_ratio * self.running_n_m()


def support_bearing_friction(bearings: SupportBearings | None = None) -> dict[str, float]:
    """Dotted plant overrides giving ``screw_bearings`` the catalogue friction of ``bearings``.

    Returns
    -------
    dict
        ``screw_bearings.preload_n``, ``.coulomb`` (the running moment) and ``.static`` (the start-up one).
    """
    b = bearings or SupportBearings()
    return {"screw_bearings.preload_n": float(b.preload_n), "screw_bearings.coulomb": b.running_n_m(),
            "screw_bearings.static": b.startup_n_m()}
