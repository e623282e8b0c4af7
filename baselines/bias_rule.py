"""A rule for the bias (macro) speed as a decision: the fastest bias the oil's temperature limit allows.

On the dual drive the motors' cogging and ripple sit at 24 and 36 times the bias speed ω0; a faster bias
moves them above the loop's bandwidth, where the shafts' inertia filters them, so the tracking error falls
as ω0 rises, while the hydrostatic films' shear heating grows with ω0². With the residual environment's
``bias_action`` (``ddhls_gym.envs.residual.bias``) the rule therefore raises ω0 while the hotter oil film
has headroom below the limit and lowers it as the headroom runs out, proportionally in a band::

    u_b = clip((oil_limit_c − margin_k − T_hot) / band_k, −1, 1)

``T_hot`` the hotter of the two films' temperatures in the observation. The margin keeps the film below
the limit although it lags the bias by the films' thermal time constants (minutes). The residual part of
the action is the given null action, so the rule runs on top of the base controller alone.
"""

from __future__ import annotations

import math

import numpy as np

from ddhls_gym.errors import ConfigError
from ddhls_gym.task.observation import TEMPERATURE_OFFSET_C, TEMPERATURE_SCALE_K, Obs

__all__ = ["BiasRule"]


class BiasRule:
    """The bias-speed rule above, as a policy of the residual environment with ``bias_action``.

    Parameters
    ----------
    null_action : array_like
        The residual part of the action (``ddhls_gym.envs.residual.base.null_action`` of the env's
        ``residual_action``: the base controller alone).
    oil_limit_c : float
        The heating term's limit [°C] (``bias_action.oil_limit_c``).
    margin_k, band_k : float
        The margin below the limit the rule aims at and the width of its proportional band [K], both > 0.

    Raises
    ------
    ConfigError
        For a non-finite limit or a margin or band that is not a finite positive number.
    """

    def __init__(self, null_action: np.ndarray, oil_limit_c: float = 22.0, margin_k: float = 0.5,
                 band_k: float = 0.5) -> None:
        for name, value in (("oil_limit_c", oil_limit_c), ("margin_k", margin_k), ("band_k", band_k)):
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
                raise ConfigError(f"{name} = {value!r}: must be a finite number")
        for name, value in (("margin_k", margin_k), ("band_k", band_k)):
            if value <= 0:
                raise ConfigError(f"{name} = {value!r}: must be > 0 [K]")
        self.null_action = np.asarray(null_action, dtype=np.float32).ravel()
        self.target_c = float(oil_limit_c) - float(margin_k)
        self.band_k = float(band_k)

    def bias_decision(self, observation: np.ndarray) -> float:
        """``u_b`` for one observation of the residual environment."""
        hot = max(float(observation[Obs.OIL_TEMP_THREAD_FILM]), float(observation[Obs.OIL_TEMP_NUT_BEARINGS]))
        hot_c = hot * TEMPERATURE_SCALE_K + TEMPERATURE_OFFSET_C
        return min(1.0, max(-1.0, (self.target_c - hot_c) / self.band_k))

    def act(self, observation: np.ndarray) -> np.ndarray:
        """The full action (float32): the null residual, then ``u_b``."""
        return np.append(self.null_action, np.float32(self.bias_decision(observation)))
