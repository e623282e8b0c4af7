"""The residual-smoothness reward of ``ddhls_gym/DDHLSResidual-v1``, for one env and for a batch.

The single env (:class:`~ddhls_gym.envs.residual.env.DDHLSResidualEnv`) calls :func:`residual_reward_terms`; the
vector env's compiled step (:class:`~ddhls_gym.envs.residual.vector.DDHLSResidualVectorEnv`) calls
:func:`reward_terms_row` for each sub-environment, the same operations in the same order, so their rewards agree
bit for bit.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numba import njit

from ddhls_gym.envs.core import T_EPISODE, T_STEP

__all__ = ["MAX_RESIDUAL_RATE", "residual_reward_terms", "reward_terms_row"]

MAX_RESIDUAL_RATE = 8.0
"""The largest ``|r − r_prev|²`` of two residuals clipped to [-1, 1]: each component moves by at most 2,
so ``2² + 2² = 8``, and ``−8 w`` is the worst the smoothness term can cost in one step. A terminated
episode is charged that for every step it leaves, as the base env charges its own worst step, so
ending early never pays."""


def residual_reward_terms(delta0: Any, delta1: Any, weight: float, terminated: bool | np.ndarray,
                          task: np.ndarray, servo_steps: int = 1) -> tuple[Any, Any]:
    """The smoothness term ``−w |r − r_prev|²`` and the termination charge, for one env or a batch.

    Parameters
    ----------
    delta0, delta1 : float or ndarray of shape (n,)
        ``r − r_prev`` of the screw and nut residuals (clipped residuals): floats for one env, arrays
        for a batch.
    weight : float
        ``residual_rate_weight`` w (>= 0).
    terminated : bool or ndarray of bool, shape (n,)
        Whether the step terminated each episode; a ``bool`` for one env.
    task : ndarray, shape (n, N_TASK)
        The task rows of the :class:`~ddhls_gym.envs.core.TaskBatch` after the step (they hold the
        steps left in each episode); a single env's batch holds that one env (n = 1). Read only where
        a step terminated.
    servo_steps : int
        Plant steps per agent step (the plant's servo periods per control period; 1 without a servo
        period): the task rows count plant steps, the charge counts the agent steps left.

    Returns
    -------
    rate : float or ndarray
        ``−w (delta0² + delta1²)``.
    termination : float or ndarray
        ``−MAX_RESIDUAL_RATE · w · (agent steps left)`` where the step terminated, else 0.
    """
    rate = -weight * (delta0 * delta0 + delta1 * delta1)
    if isinstance(terminated, np.ndarray):
        left = (task[:, T_EPISODE] - task[:, T_STEP]) // servo_steps
        return rate, np.where(terminated, -MAX_RESIDUAL_RATE * weight * left, 0.0)
    if not terminated:
        return rate, 0.0
    return rate, -MAX_RESIDUAL_RATE * weight * float((task[0, T_EPISODE] - task[0, T_STEP]) // servo_steps)


@njit(cache=True, error_model="numpy", _nrt=False, inline="always")
def reward_terms_row(delta0: float, delta1: float, weight: float, terminated: bool,
                     steps_left: float) -> tuple[float, float]:  # pragma: no cover - compiled
    """:func:`residual_reward_terms` of one env, compiled: the smoothness term and the termination charge.

    ``steps_left`` is the episode's agent steps left after the step, ``(task[T_EPISODE] − task[T_STEP]) // servo
    steps`` (read only if ``terminated``).
    """
    rate = -weight * (delta0 * delta0 + delta1 * delta1)
    if not terminated:
        return rate, 0.0
    return rate, -MAX_RESIDUAL_RATE * weight * steps_left
