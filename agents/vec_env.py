"""A stable-baselines3 ``VecEnv`` over Gymnasium vector environments: training at the batched env's speed.

:class:`BatchedVecEnv` presents a Gymnasium vector environment whose autoreset mode is
``AutoresetMode.SAME_STEP`` as an SB3 ``VecEnv``. With the batched entry points of ``DDHLS-v2`` and
``DDHLSResidual-v2`` (``gym.make_vec(..., vectorization_mode="vector_entry_point",
autoreset_mode="same_step")``) all sub-environments step in one compiled call, where SB3's
``DummyVecEnv`` steps N Python environments one by one. It keeps SB3's conventions exactly:

- an episode's end resets that sub-environment in the same step; the returned observation is the new
  episode's first, and the final one is ``infos[i]["terminal_observation"]``;
- ``infos[i]["TimeLimit.truncated"]`` is ``truncated and not terminated`` at every step;
- rewards are float32 and done flags bool, as ``DummyVecEnv`` returns them;
- ``seed(s)`` makes the next reset seed sub-environment i with ``s + i``; without a seed a reset
  continues each sub-environment's generator (no global random number generator is used);
- ``set_options`` (or the fixed ``reset_options``) passes each sub-environment its own reset options.

Its own additions: ``reset_seeds`` and ``reset_options`` replay a fixed set of episodes at every reset.

So a model trained on it gives the numbers of a model trained on ``make_vec_env``'s ``DummyVecEnv`` of
the same environments and seeds, bit for bit (``tests/agents/test_vec_env.py``), and
``VecNormalize`` and SB3's callbacks work on it unchanged. It keeps the episode statistics of SB3's
``Monitor`` itself (``infos[i]["episode"]``: the return summed in float64 as ``Monitor`` sums it, the
length and the wall time), so ``evaluate_policy`` and the training logs read the same numbers as
with ``make_vec_env``. Sub-environments are not separate objects here: ``get_attr``, ``set_attr`` and
``env_method`` act on the vector environment that holds them.
"""

from __future__ import annotations

import inspect
import time
from collections.abc import Mapping, Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv
from stable_baselines3.common.vec_env import VecEnv, VecEnvWrapper
from stable_baselines3.common.vec_env.base_vec_env import VecEnvIndices, VecEnvObs, VecEnvStepReturn

from ddhls_gym.errors import ConfigError

__all__ = ["BatchedVecEnv", "SeededResets", "make_batched_vec_env", "make_vector_env"]


class BatchedVecEnv(VecEnv):
    """SB3 ``VecEnv`` over a Gymnasium vector environment in ``AutoresetMode.SAME_STEP``.

    Parameters
    ----------
    venv : VectorEnv
        The vector environment; it must autoreset in the same step (``metadata["autoreset_mode"]`` is
        ``SAME_STEP``: :func:`make_vector_env` makes one).
    reset_options : sequence of mapping or None, optional
        One reset-option mapping (or None) per sub-environment, used at every reset: a fixed set of
        episodes. ``set_options`` replaces them for the next reset only.
    reset_seeds : sequence of int or None, optional
        One seed per sub-environment, used at every reset that :meth:`seed` did not seed: the same episodes
        at every reset (with ``reset_options``, an evaluation set replayed on identical noise).
    monitor : bool
        Keep ``Monitor``'s episode statistics (``env_is_wrapped(Monitor)`` is then True).

    Raises
    ------
    ConfigError
        A vector environment not in ``SAME_STEP`` autoreset mode, or ``reset_options`` or ``reset_seeds``
        not one per sub-environment.
    """

    def __init__(self, venv: VectorEnv, reset_options: Sequence[Mapping[str, Any] | None] | None = None,
                 reset_seeds: Sequence[int | None] | None = None, monitor: bool = True) -> None:
        if not isinstance(venv, VectorEnv):
            raise ConfigError(f"venv = {venv!r}: expected a gymnasium VectorEnv")
        mode = getattr(venv, "metadata", {}).get("autoreset_mode")
        if mode is not AutoresetMode.SAME_STEP:
            raise ConfigError(f"venv: autoreset mode {mode!r}; BatchedVecEnv needs AutoresetMode.SAME_STEP (create "
                              "it with autoreset_mode='same_step', or vector_kwargs={'autoreset_mode': "
                              "AutoresetMode.SAME_STEP} for a sync vector env: make_vector_env does)")
        self.venv = venv
        n = venv.num_envs
        for name, given in (("reset_options", reset_options), ("reset_seeds", reset_seeds)):
            if given is not None and (isinstance(given, (str, bytes, Mapping)) or len(given) != n):
                raise ConfigError(f"{name}: expected {n} entries (or None), one per sub-environment")
        self.reset_options = None if reset_options is None else [dict(o or {}) for o in reset_options]
        self.reset_seeds = None if reset_seeds is None else [None if x is None else int(x) for x in reset_seeds]
        self._actions: np.ndarray | None = None
        self.monitor = bool(monitor)
        self._returns = np.zeros(n)  # float64, summed step by step as Monitor sums its list of rewards
        self._lengths = np.zeros(n, dtype=np.int64)
        self._t_start = time.time()
        super().__init__(n, venv.single_observation_space, venv.single_action_space)
        self._seeds = [None] * n

    def seed(self, seed: int | Sequence[int | None] | None = None) -> Sequence[int | None]:
        """Seed sub-environment i with ``seed + i`` at the next reset (None: each continues its generator).

        A sequence gives each sub-environment its own seed (or None).
        """
        if seed is None:
            self._seeds = [None] * self.num_envs
        elif isinstance(seed, Sequence) and not isinstance(seed, (str, bytes)):
            if len(seed) != self.num_envs:
                raise ConfigError(f"seed: expected {self.num_envs} seeds, got {len(seed)}")
            self._seeds = [None if s is None else int(s) for s in seed]
        else:
            self._seeds = [int(seed) + i for i in range(self.num_envs)]
        return self._seeds

    def reset(self) -> VecEnvObs:
        """Reset every sub-environment.

        Seeds of :meth:`seed` (else ``reset_seeds``), options of ``set_options`` (else ``reset_options``).
        """
        seeds = list(self._seeds)
        if self.reset_seeds is not None and all(x is None for x in seeds):
            seeds = list(self.reset_seeds)
        options = [dict(o) for o in (self._options if any(self._options) or self.reset_options is None
                                     else self.reset_options)]
        venv = self.venv
        if all(o == options[0] for o in options) and (
                all(x is None for x in seeds) or all(x is not None and x == seeds[0] + i for i, x in enumerate(seeds))):
            obs, _ = venv.reset(seed=seeds[0], options=options[0] or None)
        elif hasattr(venv, "reset_each"):  # the batched entry points: a seed and options for each sub-env
            obs, _ = venv.reset_each(seeds, [o or None for o in options])
        elif all(o == options[0] for o in options) and all(x is not None for x in seeds):
            obs, _ = venv.reset(seed=seeds, options=options[0] or None)
        else:
            raise ConfigError(f"{type(venv).__name__} takes one set of reset options for all its sub-environments "
                              "and either every seed or none; got different options or some seeds missing")
        self.reset_infos = [{} for _ in range(self.num_envs)]
        self._returns[:] = 0.0
        self._lengths[:] = 0
        self._seeds = [None] * self.num_envs
        self._reset_options()
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        """Remember the actions of the next :meth:`step_wait` (all sub-environments)."""
        self._actions = actions

    def step_wait(self) -> VecEnvStepReturn:
        """Step every sub-environment on the actions of :meth:`step_async`."""
        if self._actions is None:
            raise RuntimeError("step_wait() called without step_async()")
        actions, self._actions = self._actions, None
        obs, rewards, terminated, truncated, info = self.venv.step(actions)
        done = np.logical_or(terminated, truncated)
        infos: list[dict[str, Any]] = [{"TimeLimit.truncated": False} for _ in range(self.num_envs)]
        if self.monitor:
            self._returns += rewards
            self._lengths += 1
        if done.any():
            final_obs = info["final_obs"]
            metrics = info.get("episode_metrics")
            for i in np.flatnonzero(done).tolist():
                entry = infos[i]
                entry["terminal_observation"] = np.array(final_obs[i], copy=True)
                entry["TimeLimit.truncated"] = bool(truncated[i] and not terminated[i])
                if metrics is not None:
                    entry["episode_metrics"] = {key: values[i].item() for key, values in metrics.items()}
                if self.monitor:
                    entry["episode"] = {"r": round(float(self._returns[i]), 6), "l": int(self._lengths[i]),
                                        "t": round(time.time() - self._t_start, 6)}
                    self._returns[i] = 0.0
                    self._lengths[i] = 0
        return obs, np.asarray(rewards, dtype=np.float32), done, infos

    def close(self) -> None:
        """Close the vector environment."""
        self.venv.close()

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        """The vector environment's attribute, once per index (its sub-environments share it)."""
        value = getattr(self.venv, attr_name)
        return [value for _ in self._get_indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        """Set an attribute of the vector environment (shared by all its sub-environments)."""
        setattr(self.venv, attr_name, value)

    def env_method(self, method_name: str, *method_args: Any, indices: VecEnvIndices = None,
                   **method_kwargs: Any) -> list[Any]:
        """Call a method of the vector environment once; its result once per index."""
        result = getattr(self.venv, method_name)(*method_args, **method_kwargs)
        return [result for _ in self._get_indices(indices)]

    def env_is_wrapped(self, wrapper_class: type[gym.Wrapper], indices: VecEnvIndices = None) -> list[bool]:
        """True only for SB3's ``Monitor`` when its statistics are kept: the sub-envs are rows of a batch."""
        from stable_baselines3.common.monitor import Monitor

        wrapped = self.monitor and issubclass(wrapper_class, Monitor)
        return [wrapped for _ in self._get_indices(indices)]

    def get_images(self) -> Sequence[np.ndarray | None]:
        """Not available: the batched environments do not render."""
        raise NotImplementedError("BatchedVecEnv does not render; use make_vec_env's DummyVecEnv for video")


class SeededResets(VecEnvWrapper):
    """Seed sub-env i with ``seed + i`` at every reset of ``venv``: the same episodes every time.

    For a ``DummyVecEnv`` what ``BatchedVecEnv(reset_seeds=...)`` does itself.
    """

    def __init__(self, venv: VecEnv, seed: int) -> None:
        super().__init__(venv)
        self.replay_seed = int(seed)

    def __getstate__(self) -> dict[str, Any]:
        """Picklable (a resumable training state holds it): without the class's members, rebuilt on load."""
        return {k: v for k, v in self.__dict__.items() if k != "class_attributes"}

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)
        self.class_attributes = dict(inspect.getmembers(self.__class__))

    def reset(self) -> VecEnvObs:
        """Seed, then reset."""
        self.venv.seed(self.replay_seed)
        return self.venv.reset()

    def step_wait(self) -> VecEnvStepReturn:
        """The wrapped env's step."""
        return self.venv.step_wait()


def make_vector_env(env_id: str, n_envs: int, env_kwargs: Mapping[str, Any] | None = None,
                    num_threads: int = 1) -> VectorEnv:
    """A Gymnasium vector env of ``env_id`` in ``SAME_STEP`` autoreset mode.

    The environment's batched entry point when it has one (``DDHLS-v2``, ``DDHLSResidual-v2``:
    ``num_threads`` numba threads), else Gymnasium's ``SyncVectorEnv`` of ``n_envs`` copies (Pendulum-v1,
    for example).
    """
    import ddhls_gym  # noqa: F401  (registers the IDs)

    kwargs = dict(env_kwargs or {})
    if gym.spec(env_id).vector_entry_point is not None:
        return gym.make_vec(env_id, num_envs=n_envs, vectorization_mode="vector_entry_point",
                            autoreset_mode=AutoresetMode.SAME_STEP, num_threads=num_threads, **kwargs)
    return gym.make_vec(env_id, num_envs=n_envs, vectorization_mode="sync",
                        vector_kwargs={"autoreset_mode": AutoresetMode.SAME_STEP}, **kwargs)


def make_batched_vec_env(env_id: str, n_envs: int, seed: int | None = None,
                         env_kwargs: Mapping[str, Any] | None = None, num_threads: int = 1,
                         monitor: bool = True) -> BatchedVecEnv:
    """SB3's ``make_vec_env`` on a batched vector env: ``n_envs`` sub-envs seeded ``seed + i`` at the first reset.

    Parameters
    ----------
    env_id : str
        A registered environment (its batched entry point if it has one, :func:`make_vector_env`).
    n_envs : int
    seed : int, optional
        Sub-environment i is seeded ``seed + i`` at the first reset (as ``make_vec_env`` does).
    env_kwargs : mapping, optional
        The environment's keyword arguments, shared by all sub-environments.
    num_threads : int
        numba threads of the batched step (the numbers do not depend on it).
    monitor : bool
        Keep ``Monitor``'s episode statistics (``infos[i]["episode"]``), as ``make_vec_env`` does.
    """
    venv = BatchedVecEnv(make_vector_env(env_id, n_envs, env_kwargs, num_threads), monitor=monitor)
    if seed is not None:
        venv.seed(seed)
    return venv
