"""Train one residual policy on ``DDHLSResidual-v2`` (``ddhls-gym train``).

Pipeline: ``n_envs`` training envs (seeded ``seed + i``) of the random training distribution with the
config's domain randomisation, under ``VecNormalize``; the sb3 model with the residual initialisation
(:mod:`ddhls_gym.agents.algorithms`); sb3's ``EvalCallback`` on the validation set
(:mod:`ddhls_gym.agents.validation`, disjoint from the suites) with frozen normalisation, keeping the
best model and its normalisation statistics; ``CheckpointCallback``; TensorBoard logs when
tensorboard is installed; a progress bar.

The training envs and the six validation episodes run on the environment's batched entry point
through :class:`~ddhls_gym.agents.vec_env.BatchedVecEnv` (all sub-environments in one compiled step),
which gives the numbers of sb3's ``make_vec_env`` (a ``DummyVecEnv`` of Monitor-wrapped envs) bit for
bit. Settings the batched entry point does not take (``base_warmup_s``, ``bias_action``) run on
``make_vec_env`` instead.

Output directory::

    OUT/best/      metadata.json, policy.pth, normalization.npz, model.zip   (best validation reward: the policy)
    OUT/final/     the same at the end of training
    OUT/checkpoints/<algo>_seed<k>_<steps>_steps/   the same format, every ``eval.checkpoint_freq`` steps
    OUT/evaluations.npz (the learning curve), OUT/tb/ (TensorBoard)

A run is built in ``OUT/.partial-run.<random>/`` and its entries are swapped into ``OUT`` only when
training has finished: an interrupted run leaves the previous run's results as they were (and its own
partial directory: deleted when it holds nothing to resume, else kept for ``--resume``, which continues
the run from its last resumable state to the same numbers, :mod:`ddhls_gym.agents.resume`). Every model
directory appears whole (built beside its target
and swapped in, :mod:`ddhls_gym.atomic`). ``policy.pth``, ``normalization.npz`` and ``metadata.json``
are the safe model format (:mod:`ddhls_gym.agents.model_files`); ``model.zip`` is sb3's archive, kept
for training and for users who want the sb3 object.
"""

from __future__ import annotations

import importlib.util
import json
import platform
import shlex
import shutil
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from ddhls_gym.agents.config import (
    CONTRIB_ALGOS,
    TrainConfig,
    check_track,
    config_from_mapping,
    load_config,
    show_value,
    track_config_path,
)
from ddhls_gym.agents.model_files import METADATA_FORMAT
from ddhls_gym.agents.policy import observation_names_of, save_normalization
from ddhls_gym.agents.resume import RESUME_DIR, load_state, resume_identity, save_state, saved_timesteps
from ddhls_gym.agents.validation import VALIDATION_CASES
from ddhls_gym.atomic import replace_directory, staging_directory, write_bytes, write_json, write_with
from ddhls_gym.envs.residual.base import RESIDUAL_ACTIONS
from ddhls_gym.errors import ConfigError

__all__ = ["make_training_env", "make_validation_env", "train"]


def batched(config: TrainConfig) -> bool:
    """Whether the config's envs run on the batched entry point (all but ``base_warmup_s`` and ``bias_action``)."""
    import gymnasium as gym

    import ddhls_gym  # noqa: F401  (registers the IDs)

    kwargs = config.env_kwargs
    return (gym.spec(config.env_id).vector_entry_point is not None and not kwargs.get("base_warmup_s")
            and kwargs.get("bias_action") is None)


def make_training_env(config: TrainConfig, seed: int) -> Any:
    """``n_envs`` training envs (sub-env i seeded ``seed + i``) under ``VecNormalize``.

    The batched entry point (:class:`~ddhls_gym.agents.vec_env.BatchedVecEnv`) when :func:`batched`, else
    sb3's ``make_vec_env``; the two give the same numbers.
    """
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import VecNormalize

    from ddhls_gym.agents.vec_env import make_batched_vec_env

    if batched(config):
        venv = make_batched_vec_env(config.env_id, config.n_envs, seed=seed, env_kwargs=config.env_kwargs_resolved())
    else:
        venv = make_vec_env(config.env_id, n_envs=config.n_envs, seed=seed, env_kwargs=config.env_kwargs_resolved())
    norm = dict(config.normalize)
    return VecNormalize(venv, gamma=float(config.hyperparams.get("gamma", 0.99)), **norm)


def _validation_kwargs(config: TrainConfig) -> dict[str, Any]:
    return {k: v for k, v in config.env_kwargs.items() if k not in ("task", "episode_s", "randomize")}


def make_validation_env(config: TrainConfig, seed: int = 12345) -> Any:
    """One env per validation case, case i seeded ``seed + i`` at every reset; normalisation frozen.

    Every validation run replays the same six episodes (same references, plants and noise), so the
    checkpoints of a run are compared on identical episodes. The cases differ in plant and bias speed,
    which are environment arguments, so they run as a ``DummyVecEnv`` of single envs: six single envs
    step faster than six rows of batched envs split by plant and bias. The observation statistics are
    synced from training.
    """
    import gymnasium as gym
    from stable_baselines3.common.monitor import Monitor
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    import ddhls_gym  # noqa: F401
    from ddhls_gym.agents.vec_env import SeededResets

    base = _validation_kwargs(config)

    def factory(reference: dict, plant: dict | None, bias: float | None):
        extra = {} if bias is None else {"bias_rad_s": bias}
        return lambda: Monitor(gym.make(config.env_id, reference=reference, plant=plant, **base, **extra))

    venv = SeededResets(DummyVecEnv([factory(ref, plant, bias) for _, ref, plant, bias in VALIDATION_CASES]), seed)
    return VecNormalize(venv, training=False, norm_reward=False, **{k: v for k, v in config.normalize.items()
                                                                    if k in ("norm_obs", "clip_obs")})


def _metadata(config: TrainConfig, seed: int, timesteps: int, command: str, extra: dict[str, Any]) -> dict[str, Any]:
    import stable_baselines3
    import torch

    import ddhls_gym

    names = observation_names_of(config.env_kwargs)
    versions = {"ddhls_gym": ddhls_gym.__version__, "stable_baselines3": stable_baselines3.__version__,
                "torch": torch.__version__, "python": platform.python_version()}
    if config.algo in CONTRIB_ALGOS:
        import sb3_contrib

        versions["sb3_contrib"] = sb3_contrib.__version__
    return {"format": METADATA_FORMAT, "name": f"{config.group}_seed{seed}", "env_id": config.env_id,
            "env_version": config.env_id.rsplit("-", 1)[-1], "observation_names": names,
            "action_dim": RESIDUAL_ACTIONS[config.env_kwargs.get("residual_action", "torque")],
            "algo": config.algo, "seed": seed, "timesteps": timesteps, "n_envs": config.n_envs,
            "vec_env": "BatchedVecEnv" if batched(config) else "DummyVecEnv",
            "env_kwargs": config.env_kwargs, "config": config.to_mapping(), "command": command,
            "versions": versions, **extra}


def _save(model: Any, venv: Any, directory: Path, meta: dict[str, Any], curve: Path | None = None) -> None:
    """Write a whole model directory (and the learning curve ``curve`` if given), swapped in at once."""
    import torch

    with staging_directory(directory) as stage:
        model.save(stage / "model.zip", exclude=["replay_buffer"])
        state = {k: v.detach().cpu() for k, v in model.policy.state_dict().items()}
        write_with(stage / "policy.pth", lambda fh: torch.save(state, fh))
        save_normalization(venv, stage / "normalization.npz")
        write_json(stage / "metadata.json", meta)
        if curve is not None and curve.exists():
            write_bytes(stage / "evaluations.npz", curve.read_bytes())
        replace_directory(stage, directory)


def _check_arguments(timesteps: Any, seed: Any) -> None:
    """Reject a non-positive step count and a seed outside numpy's ``[0, 2**32)``."""
    if isinstance(timesteps, bool) or not isinstance(timesteps, int) or timesteps < 1:
        raise ConfigError(f"timesteps = {timesteps!r}: must be a positive integer")
    if isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed < 2**32:
        raise ConfigError(f"seed = {seed!r}: must be an integer in [0, 2**32)")


def train(algo: str, timesteps: int, seed: int, out: str | Path, config_path: str | Path | None = None,
          progress: bool = True, command: str | None = None, resume: bool = False,
          n_envs: int | None = None, track: str | None = None) -> Path:
    """Train one residual policy; return the directory of the best (validation) model.

    Parameters
    ----------
    algo : str
        One of :data:`~ddhls_gym.agents.config.TRAIN_ALGOS` (sb3's ppo, sac, td3; sb3-contrib's tqc,
        recurrent-ppo, crossq, trpo).
    timesteps : int
        Environment steps of training.
    seed : int
        Seeds sb3 (torch, numpy inside sb3) and the training envs (``seed + i``).
    out : path
        Output directory (created). A previous run's ``best``, ``final``, ``checkpoints``, learning curve
        and logs there are replaced only once this run has finished.
    config_path : path, optional
        A YAML config; default ``default_config_path(algo)`` (``agents/configs/<algo>.yaml``, recurrent-ppo:
        ``recurrent_ppo.yaml``).
    n_envs : int, optional
        Training environments, replacing the config's ``n_envs`` (the whole config is validated again with it).
    track : str, optional
        A track (:mod:`ddhls_gym.task.tracks`): the default config is the track's shipped one
        (:func:`~ddhls_gym.agents.config.track_config_path`), and the config's environment must be the track's.
    resume : bool
        Continue the interrupted run of the same algorithm, budget, seed and config in ``out`` from its
        last resumable state (:mod:`ddhls_gym.agents.resume`): the result equals an uninterrupted run's,
        bit for bit, on the same machine.

    Raises
    ------
    ConfigError
        A non-positive ``timesteps``, a ``seed`` outside ``[0, 2**32)`` or a bad config (before any
        training starts); with ``resume``, no interrupted run of these settings in ``out``, or a state
        not signed on this machine.
    """
    import torch

    from ddhls_gym.agents.algorithms import build_model

    _check_arguments(timesteps, seed)
    given = config_path  # the command records the config the user gave
    if track is not None and config_path is None:
        config_path = track_config_path(track, algo)
    config = load_config(config_path, algo)
    if track is not None:
        check_track(config, track, str(config_path))
    if n_envs is not None:
        mapping = config.to_mapping()
        mapping["n_envs"] = n_envs
        config = config_from_mapping(mapping, f"{config_path or algo} with --n-envs {show_value(n_envs)}")
    torch.set_num_threads(1)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    command = command or shlex.join(["ddhls-gym", "train", "--algo", algo, "--timesteps", str(timesteps),
                                     "--seed", str(seed), "--out", str(out)]
                                    + (["--track", track] if track is not None else [])
                                    + (["--config", str(given)] if given else [])
                                    + (["--n-envs", str(n_envs)] if n_envs is not None else []))
    identity = resume_identity(algo, timesteps, seed, config.to_mapping())
    stage = _resumable_run(out, identity) if resume else Path(tempfile.mkdtemp(prefix=".partial-run.", dir=out))
    try:
        elapsed = _train_into(stage, config, algo, timesteps, seed, command, progress, build_model, identity,
                              resume)
    except BaseException:
        if not (stage / RESUME_DIR).is_dir():  # nothing to resume from: leave nothing behind
            shutil.rmtree(stage, ignore_errors=True)
        raise
    for name in ("checkpoints", "tb", "evaluations.npz", "final", "best"):  # the policy last
        if (stage / name).exists():
            replace_directory(stage / name, out / name)
    shutil.rmtree(stage, ignore_errors=True)
    best_dir = out / "best"
    print(f"trained {algo} seed {seed}: {timesteps} steps in {elapsed:.0f} s "
          f"({timesteps / elapsed:.0f} steps/s); best model in {best_dir}", file=sys.stderr)
    return best_dir


def _resumable_run(out: Path, identity: dict[str, Any]) -> Path:
    """The partial directory in ``out`` of an interrupted run of ``identity`` with the most steps done."""
    found = [(steps, p) for p in out.glob(".partial-run.*") if (steps := saved_timesteps(p, identity)) is not None]
    if not found:
        raise ConfigError(f"--resume: {out} holds no interrupted run of these settings ({identity['algo']}, "
                          f"{identity['timesteps']} steps, seed {identity['seed']}, this config) with a resumable "
                          "state; start it without --resume")
    return max(found, key=lambda f: f[0])[1]


def _train_into(stage: Path, config: TrainConfig, algo: str, timesteps: int, seed: int, command: str,
                progress: bool, build_model: Any, identity: dict[str, Any], resume: bool) -> float:
    """Train with every output under ``stage`` (continuing its resumable state); return the wall time [s]."""
    from stable_baselines3.common.callbacks import BaseCallback, CallbackList, CheckpointCallback, EvalCallback

    venv = make_training_env(config, seed)
    eval_env = make_validation_env(config)
    tb = str(stage / "tb") if importlib.util.find_spec("tensorboard") else None
    model = build_model(config, venv, seed, tensorboard_log=tb)
    started = time.perf_counter()
    best_dir = stage / "best"

    class ResumePoints(BaseCallback):
        """At a rollout's start (the update before it done), every ``every`` steps: the resumable state."""

        def __init__(self, stage: Path, every: int, eval_env: Any, identity: dict[str, Any]) -> None:
            super().__init__()
            self.stage, self.every, self.eval_env, self.identity = stage, every, eval_env, identity
            self.last = 0

        def _on_rollout_start(self) -> None:
            steps = int(self.model.num_timesteps)
            if steps >= self.last + self.every:
                save_state(self.stage, self.model, venv, self.eval_env, carried, self.identity)
                self.last = steps

        def _on_step(self) -> bool:
            return True

    class SaveBest(BaseCallback):
        """On a new best validation reward: save model, normalisation statistics and metadata."""

        def _on_step(self) -> bool:
            parent = self.parent
            _save(self.model, venv, best_dir, _metadata(config, seed, int(self.num_timesteps), command, {
                "validation_mean_reward": float(parent.best_mean_reward)}))
            return True

    n = config.n_envs
    freq = max(1, int(config.eval.get("freq", 20000)) // n)
    evaluation = EvalCallback(eval_env, n_eval_episodes=len(VALIDATION_CASES), eval_freq=freq,
                              log_path=str(stage), best_model_save_path=None, deterministic=True,
                              callback_on_new_best=SaveBest(), verbose=0)

    class Checkpoints(CheckpointCallback):
        """sb3's checkpoint schedule, each saved as a model directory (metadata and normalisation included)."""

        def _on_step(self) -> bool:
            if self.n_calls % self.save_freq == 0:
                _save(self.model, venv, Path(self.save_path) / f"{self.name_prefix}_{self.num_timesteps}_steps",
                      _metadata(config, seed, int(self.num_timesteps), command, {}))
            return True

    checkpoint_freq = max(1, int(config.eval.get("checkpoint_freq", 50000)))
    checkpoints = Checkpoints(max(1, checkpoint_freq // n), str(stage / "checkpoints"),
                              name_prefix=f"{algo}_seed{seed}")
    save_best = evaluation.callback_on_new_best
    points = ResumePoints(stage, checkpoint_freq, eval_env, identity)
    carried = [evaluation, save_best, checkpoints, points]
    done = load_state(stage, model, venv, eval_env, carried) if resume else 0
    points.last = done
    model.learn(total_timesteps=timesteps - done, callback=CallbackList([evaluation, checkpoints, points]),
                progress_bar=progress and importlib.util.find_spec("rich") is not None,
                tb_log_name=f"{algo}_seed{seed}", reset_num_timesteps=not resume)
    elapsed = time.perf_counter() - started
    final_meta = _metadata(config, seed, timesteps, command, {"train_seconds": elapsed,
                                                              "train_steps_per_s": timesteps / elapsed})
    curve = stage / "evaluations.npz"
    _save(model, venv, stage / "final", final_meta)
    if not (best_dir / "metadata.json").exists():  # no validation run happened (very short training)
        _save(model, venv, best_dir, final_meta, curve)
    else:
        meta = json.loads((best_dir / "metadata.json").read_text(encoding="utf-8"))
        meta.update({"train_seconds": elapsed, "train_steps_per_s": timesteps / elapsed,
                     "timesteps_total": timesteps})
        write_json(best_dir / "metadata.json", meta)
        if curve.exists():
            write_bytes(best_dir / "evaluations.npz", curve.read_bytes())
    venv.close()
    eval_env.close()
    return elapsed
