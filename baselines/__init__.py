"""Baseline controllers of ddhls-gym (numpy and numba; no gymnasium, torch or stable-baselines3).

Installed as ``ddhls_gym.baselines`` (the repository folder is ``baselines/``).

- :class:`~ddhls_gym.baselines.pid.PIDController`: cascaded PID per shaft on the ``DDHLS-v2`` observation,
  pole-placement gains at a bandwidth chosen by the documented procedure in :mod:`ddhls_gym.studies.tuning`
  (the procedure runs episodes in the environment; the controller needs no gymnasium).
- :class:`~ddhls_gym.baselines.cascade.FixedGainCascade`: a fixed-gain cascaded PID per shaft on raw plant
  measurements; the reference controller of the physics tests and of ``ddhls-gym simulate``.
- :class:`~ddhls_gym.baselines.aaca.AACAController`: all-component adaptive friction compensation, the
  paper's design, optionally with adaptive cogging compensation (``docs/aaca.md``).
- :mod:`ddhls_gym.baselines.acrfim`: ACRFIM, the identification of every friction component.
- :class:`~ddhls_gym.baselines.bias_rule.BiasRule`: the bias (macro) speed as a decision, the fastest bias
  the oil's temperature limit allows (for the residual environment's ``bias_action``).

The controllers are registered by name in :mod:`ddhls_gym.task.controllers` (``"pid"``, ``"aaca"``,
``"aaca-cc"``).
"""

from ddhls_gym.baselines.aaca import AACAController, AACAGains, make_aaca
from ddhls_gym.baselines.bias_rule import BiasRule
from ddhls_gym.baselines.cascade import CascadeGains, FixedGainCascade
from ddhls_gym.baselines.pid import PIDController, make_pid

__all__ = ["AACAController", "AACAGains", "BiasRule", "CascadeGains", "FixedGainCascade", "PIDController",
           "make_aaca", "make_pid"]
