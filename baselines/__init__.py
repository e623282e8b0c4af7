"""Baseline controllers of ddhls-gym (numpy only; no gymnasium, torch or stable-baselines3).

- :class:`~baselines.pid.PIDController`: cascaded PID per shaft on the ``DDHLS-v1`` observation,
  pole-placement gains at a bandwidth chosen by the documented procedure in :mod:`baselines.tuning`
  (the procedure itself runs episodes in the environment; the controller needs no gymnasium).
- :class:`~baselines.cascade.FixedGainCascade`: a fixed-gain cascaded PID per shaft on raw plant
  measurements; the reference controller of the physics tests and of ``ddhls-gym simulate``.
- :class:`~baselines.aaca.AACAController`: all-component adaptive friction compensation (first increment;
  `docs/aaca.md`).
"""

from baselines.aaca import AACAController, AACAGains
from baselines.cascade import CascadeGains, FixedGainCascade
from baselines.pid import PIDController

__all__ = ["AACAController", "AACAGains", "CascadeGains", "FixedGainCascade", "PIDController"]
