"""The interface every baseline controller offers (no gymnasium needed)."""

from __future__ import annotations

from typing import Any

import numpy as np

__all__ = ["Controller"]


class Controller:
    """Base class: ``reset(seed)``, ``act(observation) -> action``, and an sb3-style ``predict``."""

    def reset(self, seed: int | None = None) -> None:
        """Start a new episode."""
        raise NotImplementedError

    def act(self, observation: np.ndarray) -> np.ndarray:
        """Normalised torque commands ``[screw, nut]`` (float32) for one ``DDHLS-v2`` (or v1) observation."""
        raise NotImplementedError

    def predict(self, observation: np.ndarray, state: Any = None, episode_start: Any = None,
                deterministic: bool = True) -> tuple[np.ndarray, Any]:
        """stable-baselines3-style ``predict`` (``evaluate_policy`` compatible) for one observation."""
        del deterministic
        if episode_start is not None and np.any(episode_start):
            self.reset()
        obs = np.asarray(observation)
        if obs.ndim == 2:
            if obs.shape[0] != 1:
                raise ValueError(f"{type(self).__name__}.predict holds one controller state: pass one observation")
            return self.act(obs[0])[None, :], state
        return self.act(obs), state
