"""A training run's resumable state: everything ``train --resume`` needs to continue with the same numbers.

At the start of every rollout (after the previous update, :class:`ResumePoints`) once per
``eval.checkpoint_freq`` steps, the run writes ``resume/`` in its partial directory: the algorithm's
attributes (policy and optimizer, counters, last observations, replay buffer), the training and
validation environments mid-episode (with their generators), the observation statistics, the
callbacks' counters and the torch, numpy and Python generator states. Restored at the same point of
the loop, the run continues bit for bit as if it had not stopped (on the same machine).

The state is a pickle, which can run code when read. It is therefore signed with an HMAC-SHA256 key
kept on this machine (``~/.config/ddhls-gym/resume.key``, created on first use, readable by its owner
only; ``DDHLS_GYM_RESUME_KEY`` names another file): a state is unpickled only after its signature
verifies, so a state written elsewhere, or altered, is refused without being read.
"""

from __future__ import annotations

import hashlib
import hmac
import json
import os
import pickle
import random
from pathlib import Path
from typing import Any

import numpy as np

from ddhls_gym.atomic import replace_directory, staging_directory, write_bytes, write_json
from ddhls_gym.errors import ConfigError

__all__ = ["RESUME_DIR", "load_state", "resume_identity", "save_state", "saved_timesteps"]

#: The resumable state's folder inside a run's partial directory.
RESUME_DIR = "resume"
_STATE, _INDEX = "state.pkl", "state.json"
#: Algorithm attributes not saved: rebuilt by the resumed run (the environments are saved on their own).
_NOT_SAVED = frozenset({"env", "_vec_normalize_env", "_logger", "_custom_logger"})


def _key_path() -> Path:
    override = os.environ.get("DDHLS_GYM_RESUME_KEY")
    if override:
        return Path(override)
    base = os.environ.get("XDG_CONFIG_HOME") or str(Path.home() / ".config")
    return Path(base) / "ddhls-gym" / "resume.key"


def _key() -> bytes:
    """The signing key of this machine, created (32 random bytes, mode 0600) on first use."""
    path = _key_path()
    if not path.exists():
        path.parent.mkdir(parents=True, exist_ok=True)
        try:
            fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
        except FileExistsError:  # another run created it meanwhile
            pass
        else:
            with os.fdopen(fd, "wb") as fh:
                fh.write(os.urandom(32))
    key = path.read_bytes()
    if len(key) < 32:
        raise ConfigError(f"{path}: the resume signing key is shorter than 32 bytes; delete it to make a new one")
    return key


def _sign(data: bytes) -> str:
    return hmac.new(_key(), data, hashlib.sha256).hexdigest()


def resume_identity(algo: str, timesteps: int, seed: int, config: dict[str, Any]) -> dict[str, Any]:
    """What a resumed run must share with the interrupted one: algorithm, budget, seed and the config."""
    return {"algo": algo, "timesteps": timesteps, "seed": seed,
            "config_sha256": hashlib.sha256(json.dumps(config, sort_keys=True).encode()).hexdigest()}


def save_state(stage: Path, model: Any, venv: Any, eval_env: Any, callbacks: list[Any],
               identity: dict[str, Any]) -> None:
    """Write the resumable state of a run (training at ``model.num_timesteps``) into ``stage/resume``, whole."""
    import torch

    state = {
        "model": {k: v for k, v in model.__dict__.items() if k not in _NOT_SAVED},
        "venv": _wrapper_state(venv), "eval_env": _wrapper_state(eval_env),
        "callbacks": [{"n_calls": c.n_calls, **{k: getattr(c, k) for k in _CALLBACK_FIELDS if hasattr(c, k)}}
                      for c in callbacks],
        # sb3 draws from numpy's global generator: its state is part of the run's
        "rng": {"torch": torch.get_rng_state(), "numpy": np.random.get_state(),  # noqa: NPY002
                "python": random.getstate()},
    }
    data = pickle.dumps(state, protocol=pickle.HIGHEST_PROTOCOL)
    with staging_directory(stage / RESUME_DIR) as tmp:
        write_bytes(tmp / _STATE, data)
        write_json(tmp / _INDEX, {**identity, "num_timesteps": int(model.num_timesteps),
                                  "hmac_sha256": _sign(data)})
        replace_directory(tmp, stage / RESUME_DIR)


#: Callback attributes carried over (``EvalCallback``'s record of its evaluations and best reward).
_CALLBACK_FIELDS = ("best_mean_reward", "last_mean_reward", "evaluations_results", "evaluations_timesteps",
                    "evaluations_length", "evaluations_successes", "_is_success_buffer")


def _wrapper_state(vecnormalize: Any) -> dict[str, Any]:
    """A ``VecNormalize``'s attributes with its wrapped env, but not its class attributes (rebuilt with it)."""
    return {k: v for k, v in vecnormalize.__dict__.items() if k != "class_attributes"}


def saved_timesteps(stage: Path, identity: dict[str, Any]) -> int | None:
    """The step count of ``stage``'s resumable state if it belongs to a run of ``identity``, else None."""
    index = stage / RESUME_DIR / _INDEX
    try:
        meta = json.loads(index.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    if not isinstance(meta, dict) or any(meta.get(k) != v for k, v in identity.items()):
        return None
    steps = meta.get("num_timesteps")
    return steps if isinstance(steps, int) and not isinstance(steps, bool) else None


def load_state(stage: Path, model: Any, venv: Any, eval_env: Any, callbacks: list[Any]) -> int:
    """Restore ``stage``'s verified state into a freshly built run; return its step count.

    Raises
    ------
    ConfigError
        The state's signature does not verify with this machine's key (written elsewhere or altered):
        nothing of it is unpickled.
    """
    import torch

    index = json.loads((stage / RESUME_DIR / _INDEX).read_text(encoding="utf-8"))
    data = (stage / RESUME_DIR / _STATE).read_bytes()
    if not hmac.compare_digest(str(index.get("hmac_sha256", "")), _sign(data)):
        raise ConfigError(f"{stage / RESUME_DIR}: the resumable state is not signed by this machine's key "
                          f"({_key_path()}); it was written elsewhere or altered, and is not opened")
    state = pickle.loads(data)  # verified above: written by a run on this machine
    model.__dict__.update(state["model"])
    venv.__dict__.update(state["venv"])
    eval_env.__dict__.update(state["eval_env"])
    model.env = venv
    model._vec_normalize_env = venv
    for callback, saved in zip(callbacks, state["callbacks"], strict=True):
        for k, v in saved.items():
            setattr(callback, k, v)
    torch.set_rng_state(state["rng"]["torch"])
    np.random.set_state(state["rng"]["numpy"])  # noqa: NPY002 (sb3 draws from numpy's global generator)
    random.setstate(state["rng"]["python"])
    return int(model.num_timesteps)
