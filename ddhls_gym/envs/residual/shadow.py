"""The base controller alone on a copy of an episode: the scale of a reward relative to the base.

With ``relative_reward=True`` a residual environment runs, at every reset, its base controller alone
(a zero residual) through a copy of the new episode: same reference, plant draw, bias speed or
schedule, sensor-noise key and start. The RMS error of that run after the settling window becomes
the episode's error scale, so the tracking term is ``−min((e / RMS_base)², cap)`` instead of
``−min((e / 100 nm)², cap)``. A residual then earns the same for halving the base's error on an easy
episode (a fast bias, a few nanometres) as on a hard one (cogging at 60 rpm, tens of nanometres),
and pays the same for doubling it: the benchmark's own measure, the RMS relative to the base.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ddhls_gym.envs.core import T_TERMINATED, T_TRUNCATED

__all__ = ["MIN_ERROR_SCALE_M", "BaseShadow"]

#: Floor of the error scale [m]: a base run that tracks to better than this is scored against it.
MIN_ERROR_SCALE_M = 1e-9


class BaseShadow:
    """A one-env core and base controller that replay an episode with a zero residual.

    Parameters
    ----------
    settings : ResidualEnvSettings
        The environment's settings (plant, limits, base controller).
    control_period_s : float
    """

    def __init__(self, settings: Any, control_period_s: float) -> None:
        self.core = settings.task_batch(1)
        self.base = settings.base_controllers(1, control_period_s, plain=True)

    def error_scale(self, episode: Any) -> float:
        """The base controller's RMS error [m] on ``episode`` alone (at least ``MIN_ERROR_SCALE_M``)."""
        core, base = self.core, self.base
        core.reset_env(0, episode.reference, episode.params, bias_rad_s=episode.bias_rad_s,
                       oil_temperature_c=episode.oil_temperature_c, table_force_n=episode.table_force_n,
                       noise_key=episode.noise_key, bias_schedule=episode.packed_schedule)
        base.start(0, episode.bias_rad_s, core.obs[0], episode.bias_schedule)
        task = core.task[0]
        command = np.zeros(2)
        while True:
            command[:] = base.base[0]  # the residual env's command with a zero residual
            core.step(base.output(0, command))
            if task[T_TERMINATED] != 0.0 or task[T_TRUNCATED] != 0.0:
                break
            base.advance(0, core.obs[0])
        return max(core.episode_metrics(0)["rms_error_nm"] * 1e-9, MIN_ERROR_SCALE_M)
