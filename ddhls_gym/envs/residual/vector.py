"""Batched vector environment of ``ddhls_gym/DDHLSResidual-v1`` (``vector_entry_point``).

The plants of all sub-environments step in one numba call (:class:`~ddhls_gym.envs.vector.DDHLSVectorEnv`).
Compiled passes over the whole batch do the rest of a step
(:class:`~ddhls_gym.envs.residual.base.BaseControllers`): before the plants, one validates and clips the
actions, applies the harmonic law and forms the commands; after them, one steps all AACA controllers
(``aaca_step_rows_shared``, on the float32 observations, controllers with equal constants reading one row of
them), and one adds the residual's reward terms, updates every sub-environment's previous residual, error memory
and harmonic bank and assembles the observations. AACA's law and the harmonic bank's angles still cost about half
as much as the plant per sub-environment with the null action, and about as much with actions that move every
harmonic, so this env's env-steps per second stay below ``DDHLS-v2``'s (``ddhls-gym bench`` measures both). It
reproduces N single ``DDHLSResidual-v2`` envs bit for bit, autoresets included.

On a plant with a servo period (``DDHLSResidual-v3``) an agent step is ``servo_steps`` servo steps: each steps the
plants, then AACA, then one compiled pass (``BaseControllers.servo_pass``) that adds the servo step's rewards, stops
the sub-environments whose episode ended and forms the next servo step's commands from the held actions; the last
servo step ends with the pass above. A Python loop over the servo steps costs about 11 µs per servo step, a few per
cent of a servo step of 256 sub-environments.
"""

from __future__ import annotations

import functools
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode
from gymnasium.vector.utils import batch_space

from ddhls_gym.envs.core import REWARD_TERMS, T_ACTIVE, T_ESCALE
from ddhls_gym.envs.residual.shadow import BaseShadow
from ddhls_gym.envs.settings import ResidualEnvSettings
from ddhls_gym.envs.vector import DDHLSVectorEnv, resolve_autoreset_mode, resolve_threads
from ddhls_gym.errors import ConfigError, ResetNeededError
from ddhls_gym.task.observation import residual_bounds

__all__ = ["DDHLSResidualVectorEnv", "DDHLSResidualVectorEnvV1", "DDHLSResidualVectorEnvV3"]


class DDHLSResidualVectorEnv(DDHLSVectorEnv):
    """N ``DDHLSResidual-v2`` (or ``-v1``) environments stepped by one batched kernel.

    Arguments as ``DDHLSResidualEnv`` plus ``num_envs``, ``num_threads`` and ``autoreset_mode`` (as
    :class:`~ddhls_gym.envs.vector.DDHLSVectorEnv`).
    """

    def __init__(self, num_envs: int = 1, *, num_threads: int = 1,
                 autoreset_mode: AutoresetMode | str = AutoresetMode.NEXT_STEP, **kwargs: Any) -> None:
        threads = resolve_threads(num_threads)
        mode = resolve_autoreset_mode(autoreset_mode)
        warmup = kwargs.get("base_warmup_s", 0.0)
        if warmup != 0.0:
            raise ConfigError(f"base_warmup_s = {warmup!r}: the vector entry point has no warm-up; "
                              "use gymnasium.make (one env) or make_vec with vectorization_mode='sync'")
        if kwargs.get("bias_action") is not None:
            raise ConfigError("bias_action: the vector entry point does not decide the bias speed; "
                              "use gymnasium.make (one env) or make_vec with vectorization_mode='sync'")
        self._configure(num_envs, ResidualEnvSettings.from_kwargs(kwargs, self.version))
        self.core.threads = threads
        self._set_autoreset_mode(mode)

    def _configure(self, num_envs: int, settings: ResidualEnvSettings) -> None:  # type: ignore[override]
        """Build the batch and its base controllers from the validated settings."""
        super()._configure(num_envs, settings)
        self.residual_scale = settings.residual_scale
        self.residual_rate_weight = settings.residual_rate_weight
        #: Plant steps (servo periods) per agent step; the base controllers run at every one of them.
        self.servo_steps = settings.servo_steps
        self.base = settings.base_controllers(num_envs, self.core.dt)
        self.shadow = BaseShadow(settings, self.core.dt) if settings.relative_reward else None
        low, high = residual_bounds(settings.observe_bias_speed, settings.observe_error_memory,
                                    settings.residual_action != "torque")
        self.single_observation_space = spaces.Box(low, high, dtype=np.float32)
        self.observation_space = batch_space(self.single_observation_space, num_envs)
        self.single_action_space = spaces.Box(-1.0, 1.0, (self.base.action_size,), dtype=np.float32)
        self.action_space = batch_space(self.single_action_space, num_envs)

    def _start_rows(self, rows: Sequence[int], episodes: Sequence[Any]) -> None:
        """Start the sub-envs in ``rows`` on their ``episodes``, and their AACA controllers."""
        super()._start_rows(rows, episodes)
        for i in rows:
            if self.shadow is not None:  # the tracking term's scale: AACA's own RMS on this episode
                self.core.task[i, T_ESCALE] = self.shadow.error_scale(self.episodes[i])
            self.base.start(i, self.episodes[i].bias_rad_s, self.core.obs[i], self.episodes[i].bias_schedule)

    def _check_options(self, prepared: Any) -> None:
        """A reset's episode must last whole agent steps (``ConfigError`` otherwise, before anything changes)."""
        self.settings.check_agent_steps(prepared)

    def _observation(self, obs: np.ndarray) -> np.ndarray:
        return self.base.batch_observation(obs)

    def reset(self, *, seed: int | Sequence[int] | None = None, options: dict[str, Any] | None = None
              ) -> tuple[np.ndarray, dict[str, Any]]:
        """Reset every sub-environment and its AACA controller."""
        obs, infos = super().reset(seed=seed, options=options)
        return self._observation(obs), infos

    def reset_each(self, seeds: Sequence[int], options: Sequence[Mapping[str, Any] | None]
                   ) -> tuple[np.ndarray, dict[str, Any]]:
        """As :meth:`DDHLSVectorEnv.reset_each`, with each sub-environment's AACA controller."""
        obs, infos = super().reset_each(seeds, options)
        return self._observation(obs), infos

    def step(self, actions: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        """AACA's commands plus the scaled residuals for every sub-environment, for one agent step each."""
        if not self._was_reset:
            raise ResetNeededError("step() called before reset() (or after a refused reset); call reset() first")
        controllers = self.base
        full = self.info_level == "full"
        steps = self.servo_steps
        # the base commands of this step (the resets rewrite them); with servo steps, of each env's latest one
        base = controllers.base.copy() if full or steps > 1 else None
        r, command, held = controllers.batch_commands(actions, self.residual_scale)
        core = self.core
        if steps == 1:
            rewards, terminated, truncated, infos, resetting = self._step_batch(command)
            # the resetting ones got their first command in _reset_rows
            rate, extra, obs = controllers.advance_batch(resetting, terminated, r, self.residual_rate_weight,
                                                         core.task, rewards, core.obs)
        else:
            servo = functools.partial(self._servo_steps, r, held, base)
            rewards, terminated, truncated, infos, resetting = self._step_batch(command, servo)
            rate, extra, obs = controllers.finish_batch(resetting, terminated, r, self.residual_rate_weight,
                                                        core.task, rewards, core.obs, steps)
        if full:
            infos["reward_terms"]["residual_rate"] = rate
            infos["reward_terms"]["termination"] = infos["reward_terms"]["termination"] + extra
            infos["base_action"] = base
            infos["residual_action"] = r
        return self._finish_step(rewards, terminated, truncated, infos, obs)  # obs: assembled by the pass above

    def _servo_steps(self, r: np.ndarray, held: np.ndarray, applied: np.ndarray, command: np.ndarray,
                     resetting: np.ndarray) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        """The ``servo_steps`` plant steps of one agent step: the mean rewards and reward terms of each env.

        Each servo step steps the plants (one core step), then the controllers of the envs that took it on their
        new observations, then one compiled pass (:meth:`BaseControllers.servo_pass`) that adds the step's rewards
        and forms the next servo step's commands from the held actions ``held``. An env whose episode ends stops
        there (its task row is inactive until the agent step is over); ``r`` and ``applied`` end as the residual
        torques and base commands of each env's last servo step, and the controllers have stepped on each env's
        last observation (what :meth:`BaseControllers.advance_batch` would do next).
        """
        core, controllers, steps = self.core, self.base, self.servo_steps
        running = ~resetting
        stopped = np.zeros(self.num_envs, dtype=np.bool_)
        totals = np.zeros((self.num_envs, 1 + len(REWARD_TERMS)))
        for s in range(steps):
            core.step(command)
            controllers.step_controllers(np.flatnonzero(running), core.obs)
            controllers.servo_pass(s == 0, s == steps - 1, running, stopped, core.task, totals, held,
                                   self.residual_scale, applied, core.obs, r, command)
        if stopped.any():
            core.task[stopped, T_ACTIVE] = 1.0
        means = (totals / steps).T.copy()  # one contiguous row per term
        return means[0], {name: means[1 + j] for j, name in enumerate(REWARD_TERMS)}


class DDHLSResidualVectorEnvV1(DDHLSResidualVectorEnv):
    """The batched ``ddhls_gym/DDHLSResidual-v1`` (deprecated)."""

    version = 1


class DDHLSResidualVectorEnvV3(DDHLSResidualVectorEnv):
    """The batched ``ddhls_gym/DDHLSResidual-v3`` (see :class:`~ddhls_gym.envs.residual.env.DDHLSResidualEnvV3`)."""

    version = 3
