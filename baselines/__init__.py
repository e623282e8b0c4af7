"""Baseline controllers of ddhls-gym (numpy only; no gymnasium, torch or stable-baselines3).

- :class:`~baselines.cascade.FixedGainCascade`: a fixed-gain cascaded PID per shaft on raw
  plant measurements; the reference controller of the physics tests and of ``ddhls-gym simulate``.

AACA and the tuned PID policies on the environment observation arrive with the baselines issue.
"""

from baselines.cascade import CascadeGains, FixedGainCascade

__all__ = ["CascadeGains", "FixedGainCascade"]
