"""Batched vector environment of ``ddhls_gym/DDHLS-v2`` and ``-v1`` (``make_vec(..., "vector_entry_point")``).

One :class:`~ddhls_gym.envs.core.TaskBatch` steps all N plants in one numba call. Sub-environment i
owns its generator, seeded ``seed + i`` on a seeded reset (Gymnasium's convention for vector envs),
and draws its episodes exactly as a single ``DDHLSEnv`` with that seed does, so the vector env
reproduces N single envs bit for bit. ``num_threads`` shares the step among numba's threads; the
sub-environments are independent, so the numbers are the same for any thread count.

Autoreset follows ``autoreset_mode``:

- ``AutoresetMode.NEXT_STEP`` (default): the step after an episode ends resets that sub-environment
  (its action is ignored; reward 0, both flags False);
- ``AutoresetMode.SAME_STEP``: the step that ends an episode also resets the sub-environment and
  returns the new episode's first observation; the final observation is in ``info["final_obs"]`` and the
  final step's info in ``info["final_info"]`` (rows flagged by ``info["_final_obs"]``). This is the
  convention of stable-baselines3's ``VecEnv`` (:class:`ddhls_gym.agents.vec_env.BatchedVecEnv`) and no
  step is spent on a reset.

Both modes draw the same episodes from each sub-environment's generator, so the numbers of every
episode are the same in either mode.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numba
import numpy as np
from gymnasium import spaces
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from ddhls_gym.envs.core import (
    I_ERR,
    I_TIME,
    T_ACTIVE,
    T_REWARD,
    T_TERMINATED,
    T_TRUNCATED,
    TERMINATION_REASONS,
    check_action,
)
from ddhls_gym.envs.episode import EpisodeOptions, check_seed, draw_episode, prepare_options
from ddhls_gym.envs.settings import EnvSettings
from ddhls_gym.errors import ConfigError, ResetNeededError
from ddhls_gym.physics.params import show_value
from ddhls_gym.task.metrics import METRIC_KEYS
from ddhls_gym.task.observation import OBS_HIGH, OBS_LOW

__all__ = ["DDHLSVectorEnv", "DDHLSVectorEnvV1", "DDHLSVectorEnvV3", "resolve_autoreset_mode", "resolve_threads"]


def resolve_threads(num_threads: Any) -> int:
    """The numba threads a vector env's step uses for ``num_threads`` (0: all that numba launches).

    Raises
    ------
    ConfigError
        ``num_threads`` is not an integer in ``0 … numba.config.NUMBA_NUM_THREADS``.
    """
    top = numba.config.NUMBA_NUM_THREADS
    if isinstance(num_threads, bool) or not isinstance(num_threads, (int, np.integer)) or not 0 <= num_threads <= top:
        raise ConfigError(f"num_threads = {num_threads!r}: must be an integer from 0 (every thread) to {top} "
                          "(numba.config.NUMBA_NUM_THREADS, set by the NUMBA_NUM_THREADS environment variable)")
    return top if num_threads == 0 else int(num_threads)


def resolve_autoreset_mode(mode: Any) -> AutoresetMode:
    """The autoreset mode of ``autoreset_mode``: ``AutoresetMode.NEXT_STEP`` or ``SAME_STEP``.

    Also accepted: their values (``"NextStep"``, ``"SameStep"``) and names in either case (``"same_step"``).

    Raises
    ------
    ConfigError
        Any other value (``AutoresetMode.DISABLED`` included: a batch of episodes of different lengths
        needs an autoreset).
    """
    for m in (AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP):
        if mode is m or (isinstance(mode, str) and mode in (m.value, m.name, m.name.lower())):
            return m
    raise ConfigError(f"autoreset_mode = {show_value(mode)}: must be AutoresetMode.NEXT_STEP or SAME_STEP "
                      "(or 'next_step', 'same_step')")


def _no_seed(i: int) -> int:
    """A seed may not be None inside a sequence of seeds (each sub-env needs one)."""
    raise ConfigError(f"seed[{i}] = None: a sequence of seeds needs a non-negative integer for every sub-environment")


class DDHLSVectorEnv(VectorEnv):
    """N independent ``DDHLS-v2`` (or ``-v1``) environments stepped by one batched kernel.

    Accepts the keyword arguments of :class:`~ddhls_gym.envs.ddhls_env.DDHLSEnv` (shared by all
    sub-environments) plus ``num_envs`` and ``num_threads``. ``reset(seed=s)`` seeds sub-env i with
    ``s + i`` (or takes a list of N seeds); ``options`` apply to every sub-env being reset.

    ``num_threads`` (default 1: the calling thread alone) shares each step's plants and rows among
    numba's threads, 0 taking all of them (``numba.config.NUMBA_NUM_THREADS``); the results are bit for
    bit those of one thread. It pays only for large batches on a free core (``docs/environment.md``,
    "Speed"; with 8 sub-environments one thread is faster). With more than one thread
    numba's OpenMP layer (Linux) is not fork-safe: create such an env after forking worker processes, or
    start them with ``spawn``.

    ``autoreset_mode`` (``AutoresetMode.NEXT_STEP``, the default, or ``SAME_STEP``, or their string values)
    chooses when a sub-environment whose episode ended starts its next one (module docstring).

    ``step`` before ``reset`` raises ``ResetNeededError`` (a ``RuntimeError``); actions that are not an
    (N, 2) array of real numbers, or hold NaN/±inf, raise ``InvalidActionError`` before anything moves. A
    reset checks its seed and options before it reseeds: a refused one (``ConfigError``) changes nothing.
    """

    metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP, "render_modes": []}
    #: The environment version (as :attr:`DDHLSEnv.version`).
    version = 2

    def __init__(self, num_envs: int = 1, *, num_threads: int = 1,
                 autoreset_mode: AutoresetMode | str = AutoresetMode.NEXT_STEP, **kwargs: Any) -> None:
        threads = resolve_threads(num_threads)
        mode = resolve_autoreset_mode(autoreset_mode)
        self._configure(num_envs, EnvSettings.from_kwargs(kwargs, self.version))
        self.core.threads = threads
        self._set_autoreset_mode(mode)

    def _set_autoreset_mode(self, mode: AutoresetMode) -> None:
        """Record the autoreset mode (the instance's ``metadata["autoreset_mode"]``)."""
        self.autoreset_mode = mode
        self.metadata = {**type(self).metadata, "autoreset_mode": mode}

    def _configure(self, num_envs: int, settings: EnvSettings) -> None:
        """Build the batch from its validated settings (a subclass with more arguments extends this)."""
        if not isinstance(num_envs, int) or num_envs < 1:
            raise ConfigError(f"num_envs = {num_envs!r}: must be a positive integer")
        if settings.render_mode is not None:
            raise ConfigError(f"render_mode = {settings.render_mode!r}: the batched vector env does not render; "
                              "use vectorization_mode='sync' to render")
        self.settings = settings
        self.info_level = settings.info_level
        self.num_envs = num_envs
        self.config = settings.episode
        self.core = settings.task_batch(num_envs)
        self.single_action_space = spaces.Box(-1.0, 1.0, (2,), np.float32)
        self.single_observation_space = spaces.Box(OBS_LOW, OBS_HIGH, dtype=np.float32)
        self.action_space = batch_space(self.single_action_space, num_envs)
        self.observation_space = batch_space(self.single_observation_space, num_envs)
        self.render_mode = None
        self._generators: list[np.random.Generator] = [seeding.np_random(None)[0] for _ in range(num_envs)]
        self._autoreset = np.zeros(num_envs, dtype=np.bool_)
        self._was_reset = False
        self.episodes: list[Any] = [None] * num_envs  # the draws of each sub-env's current episode

    @property
    def np_random_list(self) -> list[np.random.Generator]:
        """The generator of each sub-environment."""
        return self._generators

    def _reset_rows(self, rows: Sequence[int],
                    options: Sequence[EpisodeOptions | Mapping[str, Any] | None]) -> None:
        """Draw the next episode of each sub-env in ``rows`` (``options[j]`` for ``rows[j]``) and start them all.

        Every draw comes first, from each sub-env's own generator, so an invalid option resets none.
        """
        self._start_rows(rows, self._draw_rows(rows, options))

    def _draw_rows(self, rows: Sequence[int], options: Sequence[EpisodeOptions | Mapping[str, Any] | None]
                   ) -> list[Any]:
        """The next episode of each sub-env in ``rows``, drawn from its own generator (nothing else changes)."""
        return [draw_episode(self.config, self._generators[i], options[j]) for j, i in enumerate(rows)]

    def _start_rows(self, rows: Sequence[int], episodes: Sequence[Any]) -> None:
        """Start the sub-envs in ``rows`` on their drawn ``episodes`` (a subclass also starts what it adds)."""
        for i, episode in zip(rows, episodes, strict=True):
            self.episodes[i] = episode
        self.core.reset_envs(rows, [e.reference for e in episodes], [e.params for e in episodes],
                             bias_rad_s=[e.bias_rad_s for e in episodes],
                             oil_temperature_c=[e.oil_temperature_c for e in episodes],
                             table_force_n=[e.table_force_n for e in episodes],
                             noise_key=[e.noise_key for e in episodes],
                             bias_schedule=[e.packed_schedule for e in episodes])

    def _check_options(self, prepared: EpisodeOptions) -> None:
        """Refuse (``ConfigError``) a reset's prepared options before anything changes; a subclass adds its rules."""

    def _seeds(self, seed: Any) -> list[int] | None:
        """The sub-environments' seeds of ``reset(seed=...)``: ``seed + i``, or a sequence of N; ConfigError else."""
        if seed is None:
            return None
        if isinstance(seed, np.ndarray) and seed.ndim == 1 and seed.dtype.kind in "iu":
            seed = seed.tolist()
        if isinstance(seed, (bool, np.bool_)) or not isinstance(seed, (int, np.integer, Sequence)) or isinstance(
                seed, (str, bytes)):
            raise ConfigError(f"seed = {show_value(seed)}: must be None, a non-negative integer or a sequence of "
                              f"{self.num_envs} of them")
        if isinstance(seed, Sequence):
            if len(seed) != self.num_envs:
                raise ConfigError(f"seed: expected {self.num_envs} seeds, got {len(seed)}")
            return [check_seed(s, f"seed[{i}]") if s is not None else _no_seed(i) for i, s in enumerate(seed)]
        first = check_seed(seed)
        return [first + i for i in range(self.num_envs)]

    def _restart(self, seeds: Sequence[int | None] | None, options: Sequence[EpisodeOptions]) -> None:
        """Reseed and reset every sub-env; a refused draw or start puts the generators back.

        ``seeds``: None (every sub-env continues its generator) or one per sub-env, None continuing that
        sub-env's generator. A refused draw (e.g. a randomised plant outside its range) changes nothing; a
        refused start may leave the batch half-started, so only a reset may follow it.
        """
        saved = list(self._generators)
        states = [g.bit_generator.state for g in saved]
        if seeds is not None:
            self._generators = [g if s is None else seeding.np_random(s)[0]
                                for g, s in zip(saved, seeds, strict=True)]
        rows = range(self.num_envs)
        started = False
        try:
            episodes = self._draw_rows(rows, options)
            started = True
            self._start_rows(rows, episodes)
        except BaseException:
            self._generators = saved
            for g, state in zip(saved, states, strict=True):
                g.bit_generator.state = state
            if started:
                self._was_reset = False
            raise
        self._autoreset[:] = False
        self._was_reset = True

    def reset(self, *, seed: int | Sequence[int] | None = None, options: dict[str, Any] | None = None
              ) -> tuple[np.ndarray, dict[str, Any]]:
        """Reset every sub-environment.

        The seed and the options are checked before anything changes: a reset refused for either
        (``ConfigError``) leaves the sub-environments and their generators as they were.
        """
        prepared = prepare_options(self.config, options)
        self._check_options(prepared)
        self._restart(self._seeds(seed), [prepared] * self.num_envs)
        return self.core.obs.copy(), self._infos()

    def reset_each(self, seeds: Sequence[int | None], options: Sequence[Mapping[str, Any] | None]
                   ) -> tuple[np.ndarray, dict[str, Any]]:
        """Reset sub-env i with the generator seed ``seeds[i]`` and the reset options ``options[i]``.

        Sub-env i then starts exactly as a single env after ``reset(seed=seeds[i], options=options[i])``
        (a different benchmark case in each, for example: evaluation runs long cases in one batch). A seed of
        None continues that sub-env's generator, as a single env's ``reset(seed=None)`` does.
        """
        if (isinstance(seeds, (str, bytes)) or not isinstance(seeds, Sequence) or not isinstance(options, Sequence)
                or isinstance(options, (str, bytes)) or len(seeds) != self.num_envs or len(options) != self.num_envs):
            raise ConfigError(f"reset_each: expected {self.num_envs} seeds and {self.num_envs} options, got "
                              f"{show_value(seeds)} and {show_value(options)}")
        checked = [check_seed(s, f"seeds[{i}]") for i, s in enumerate(seeds)]
        prepared = [prepare_options(self.config, o) for o in options]
        for p in prepared:
            self._check_options(p)
        self._restart(checked, prepared)
        return self.core.obs.copy(), self._infos()

    def _episode_metrics(self, ended: np.ndarray) -> dict[str, np.ndarray]:
        """``info["episode_metrics"]``: per key an array over sub-envs, 0 (or "") where none ended.

        Each array has the dtype ``np.array`` gives the list of all sub-envs' entries.
        """
        metrics, terminated, reasons, steps = self.core.episode_metrics_rows(ended)
        out: dict[str, np.ndarray] = {}
        for j, key in enumerate(METRIC_KEYS):  # floats: float64 with or without the zeros
            column = np.zeros(self.num_envs)
            column[ended] = metrics[:, j]
            out[key] = column
        some_running = ended.size < self.num_envs
        for key, values, default in (("terminated", terminated.tolist(), 0),
                                     ("termination_reason", [TERMINATION_REASONS[r] for r in reasons.tolist()], ""),
                                     ("steps", steps.tolist(), 0)):
            dtype = np.array([*values, default] if some_running else values).dtype
            column = np.full(self.num_envs, default, dtype=dtype)
            column[ended] = values
            out[key] = column
        return out

    def _infos(self) -> dict[str, Any]:
        if self.info_level == "full":
            return self.core.info_batch()
        return {"time_s": self.core.info[:, I_TIME].copy(), "tracking_error_m": self.core.info[:, I_ERR].copy()}

    def step(self, actions: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        """Step all sub-environments (with ``NEXT_STEP``, those that ended last step are reset instead)."""
        if not self._was_reset:
            raise ResetNeededError("step() called before reset() (or after a refused reset); call reset() first")
        a = check_action(actions, (self.num_envs, 2), "actions")
        rewards, terminated, truncated, infos, _ = self._step_batch(a)
        return self._finish_step(rewards, terminated, truncated, infos)

    def _step_batch(self, a: np.ndarray, advance: Callable[[np.ndarray, np.ndarray], tuple[np.ndarray, Any]] | None
                    = None) -> tuple[np.ndarray, np.ndarray, np.ndarray, dict[str, Any], np.ndarray]:
        """Step the batch on the validated commands ``a`` (N, 2).

        Returns rewards, terminated, truncated, infos and the mask of the sub-envs that were reset
        instead of stepped (``NEXT_STEP`` only). The observations are left in ``self.core.obs``; the
        sub-envs whose episode ended are not yet reset (:meth:`_finish_step` does that).

        ``advance(a, resetting)``, if given, steps the plants instead of one ``core.step(a)`` (the residual env's
        servo steps) and returns the rewards (N,) and the ``info["reward_terms"]`` arrays (or None: the core's).
        """
        core = self.core
        resetting = self._autoreset.copy()
        rows = np.flatnonzero(resetting)
        if rows.size:
            core.task[rows, T_ACTIVE] = 0.0
            a = a.copy()
            a[rows] = 0.0  # ignored actions of sub-envs that reset now
        terms = None
        if advance is None:
            core.step(a)
            rewards = core.task[:, T_REWARD].copy()
        else:
            rewards, terms = advance(a, resetting)
        if rows.size:
            self._reset_rows(rows.tolist(), [None] * rows.size)
        task = core.task
        terminated = task[:, T_TERMINATED] != 0.0
        truncated = task[:, T_TRUNCATED] != 0.0
        if rows.size:
            terminated[rows] = truncated[rows] = False
            rewards[rows] = 0.0
        infos = self._infos()
        if terms is not None and self.info_level == "full":
            infos["reward_terms"] = terms
        done = terminated | truncated
        if done.any():
            infos["episode_metrics"] = self._episode_metrics(np.flatnonzero(done))
            infos["_episode_metrics"] = done.copy()
        return rewards, terminated, truncated, infos, resetting

    def _observation(self, obs: np.ndarray) -> np.ndarray:
        """The agent's observations of the plants' observations ``obs`` (N, N_OBS): a copy of them here."""
        return obs.copy()

    def _finish_step(self, rewards: np.ndarray, terminated: np.ndarray, truncated: np.ndarray,
                     infos: dict[str, Any], obs: np.ndarray | None = None
                     ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        """The step's return: observations, and the autoreset of the sub-envs whose episode ended.

        ``obs``: the step's observations if the caller assembled them already (else :meth:`_observation` of
        the plants'). ``NEXT_STEP``: the ended sub-envs are marked to reset at the next step. ``SAME_STEP``:
        they reset now, their final observation and step info going to ``info["final_obs"]`` and
        ``info["final_info"]``.
        """
        done = terminated | truncated
        if obs is None:
            obs = self._observation(self.core.obs)
        if self.autoreset_mode is AutoresetMode.NEXT_STEP or not done.any():
            self._autoreset = done
            return obs, rewards, terminated, truncated, infos
        rows = np.flatnonzero(done)
        self._reset_rows(rows.tolist(), [None] * rows.size)
        new = self._infos()
        for key in ("episode_metrics", "_episode_metrics"):
            new[key] = infos[key]
        new["final_obs"], new["_final_obs"] = obs, done.copy()
        new["final_info"], new["_final_info"] = infos, done.copy()
        obs = self._observation(self.core.obs)
        return obs, rewards, terminated, truncated, new


class DDHLSVectorEnvV1(DDHLSVectorEnv):
    """The batched ``ddhls_gym/DDHLS-v1`` (deprecated; see :class:`~ddhls_gym.envs.ddhls_env.DDHLSEnvV1`)."""

    version = 1


class DDHLSVectorEnvV3(DDHLSVectorEnv):
    """The batched ``ddhls_gym/DDHLS-v3`` (:class:`~ddhls_gym.envs.ddhls_env.DDHLSEnvV3`): one servo period a step."""

    version = 3
