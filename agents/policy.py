"""A trained residual policy on disk: model, frozen observation statistics, metadata checked on load.

A model directory holds ``model.zip`` (sb3), ``normalization.npz`` (the observation mean and
variance of sb3's ``VecNormalize`` at save time, frozen for evaluation) and ``metadata.json``
(environment ID and version, observation layout, residual scale, algorithm, seed, config, the
command that produced it, library versions). :meth:`ResidualPolicy.load` refuses a model whose
environment or observation layout differs from the installed one, with a message saying which.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np
from numba import njit

from ddhls_gym.errors import DDHLSError
from ddhls_gym.observation import (
    BIAS_SPEED_NAME,
    ERROR_MEMORY_NAMES,
    HARMONIC_OBS_NAMES,
    OBS_NAMES,
    RESIDUAL_OBS_NAMES,
)

__all__ = [
    "COMPATIBLE_ENVS",
    "DEFAULT_ENV_ID",
    "METADATA_FORMAT",
    "ModelMismatchError",
    "ResidualPolicy",
    "actor_layers",
    "load_residual_policy",
    "mlp_forward",
    "model_env_version",
    "observation_names",
    "observation_names_of",
    "pack_layers",
    "save_normalization",
]

METADATA_FORMAT = 1
#: Env versions whose models load on a newer one: same observation layout (checked separately), action and
#: reward; only the plant kernel changed (``docs/environment.md``, version history).
COMPATIBLE_ENVS: dict[str, tuple[str, ...]] = {
    "ddhls_gym/DDHLSResidual-v1": ("ddhls_gym/DDHLSResidual-v0",),
    "ddhls_gym/DDHLSResidual-v2": (),  # another plant: v0/v1 models must be retrained
}
#: The environment a model loads for by default (the newest residual env).
DEFAULT_ENV_ID = "ddhls_gym/DDHLSResidual-v2"


def model_env_version(path: str | Path) -> int:
    """The residual environment version a model directory was trained for (v0 models count as 1).

    Raises
    ------
    ModelMismatchError
        No or malformed ``metadata.json``, or an env ID that is not a ``DDHLSResidual`` version.
    """
    meta_path = Path(path) / "metadata.json"
    try:
        env_id = json.loads(meta_path.read_text(encoding="utf-8")).get("env_id", "")
    except (OSError, json.JSONDecodeError, AttributeError) as exc:
        raise ModelMismatchError(f"{meta_path}: no readable metadata ({exc})") from None
    prefix = "ddhls_gym/DDHLSResidual-v"
    if not isinstance(env_id, str) or not env_id.startswith(prefix) or not env_id[len(prefix):].isdigit():
        raise ModelMismatchError(f"{meta_path}: env_id {env_id!r} is not a DDHLSResidual version")
    return max(1, int(env_id[len(prefix):]))


class ModelMismatchError(DDHLSError, ValueError):
    """A saved model does not fit the environment it is loaded for (ID, version or observation layout)."""


def observation_names(observe_bias_speed: bool = False, observe_error_memory: bool = False,
                      harmonic: bool = False) -> list[str]:
    """The installed ``DDHLSResidual`` observation layout (the same in v1 and v2), with the optional entries.

    ``harmonic``: the harmonic residuals' entries (a ``residual_action`` other than ``"torque"``).
    """
    return [*OBS_NAMES, *RESIDUAL_OBS_NAMES, *([BIAS_SPEED_NAME] if observe_bias_speed else []),
            *(ERROR_MEMORY_NAMES if observe_error_memory else ()), *(HARMONIC_OBS_NAMES if harmonic else ())]


def observation_names_of(env_kwargs: dict[str, Any]) -> list[str]:
    """The observation layout of a ``DDHLSResidual`` made with ``env_kwargs`` (a model's recorded kwargs)."""
    return observation_names(bool(env_kwargs.get("observe_bias_speed", False)),
                             bool(env_kwargs.get("observe_error_memory", False)),
                             env_kwargs.get("residual_action", "torque") != "torque")


def save_normalization(vecnormalize: Any, path: Path) -> None:
    """Write ``VecNormalize``'s observation statistics (what evaluation needs, frozen)."""
    rms = vecnormalize.obs_rms
    np.savez(path, mean=rms.mean, var=rms.var, count=np.float64(rms.count), clip_obs=np.float64(vecnormalize.clip_obs),
             epsilon=np.float64(vecnormalize.epsilon), norm_obs=np.bool_(vecnormalize.norm_obs))


class ResidualPolicy:
    """A loaded residual policy: ``act(obs)`` returns the deterministic residual for one observation.

    Offers ``reset(seed)``/``act(obs)`` (the baselines' interface) and an sb3-style ``predict``.
    """

    def __init__(self, model: Any, mean: np.ndarray, var: np.ndarray, clip_obs: float, epsilon: float,
                 norm_obs: bool, metadata: dict[str, Any], path: Path | None = None) -> None:
        self.model = model
        self.mean, self.std = mean, np.sqrt(var + epsilon)
        self.clip_obs = clip_obs
        self.norm_obs = norm_obs
        self.metadata = metadata
        self.path = path
        self._layers: list[tuple[str, Any, Any]] | None = None  # the actor as numpy layers, built on first use
        self._packed: tuple[np.ndarray, ...] | None = None  # the same, packed for mlp_forward
        #: The environment the policy acts in (evaluation makes this env with :attr:`env_kwargs`).
        self.env_id = DEFAULT_ENV_ID

    @property
    def residual_scale(self) -> float:
        """The residual authority the policy was trained with."""
        return float(self.metadata["env_kwargs"].get("residual_scale", 0.01))

    @property
    def env_kwargs(self) -> dict[str, Any]:
        """``DDHLSResidual`` kwargs that define the policy's base controller and authority.

        ``residual_scale``; ``aaca_gains``, ``base_warmup_s``, ``observe_bias_speed``,
        ``observe_error_memory``, ``residual_action`` and ``residual_harmonics`` when it was trained with
        them (e.g. on AACA+CC).
        Evaluate it with these, as ``evaluate`` and ``compare`` do.
        """
        kw = self.metadata["env_kwargs"]
        out: dict[str, Any] = {"residual_scale": self.residual_scale}
        if kw.get("aaca_gains"):
            out["aaca_gains"] = dict(kw["aaca_gains"])
        if kw.get("base_warmup_s"):
            out["base_warmup_s"] = float(kw["base_warmup_s"])
        for flag in ("observe_bias_speed", "observe_error_memory"):
            if kw.get(flag):
                out[flag] = True
        if kw.get("residual_action", "torque") != "torque":
            out["residual_action"] = kw["residual_action"]
            if "residual_harmonics" in kw:
                out["residual_harmonics"] = list(kw["residual_harmonics"])
        return out

    @property
    def group(self) -> str:
        """The training configuration's ``name`` (``ppo_cc``, …), or the algorithm for unnamed ones."""
        return str(self.metadata.get("config", {}).get("name") or self.metadata["algo"])

    @property
    def name(self) -> str:
        """``<algo>_seed<k>`` (or the directory name)."""
        return str(self.metadata.get("name") or (self.path.name if self.path else "residual"))

    @classmethod
    def load(cls, path: str | Path, env_id: str = DEFAULT_ENV_ID) -> ResidualPolicy:
        """Load a model directory; raise `ModelMismatchError` if it was saved for another env or layout."""
        import torch

        from ddhls_gym.agents.algorithms import ALGORITHM_CLASSES

        path = Path(path)
        meta_path = path / "metadata.json"
        if not meta_path.is_file():
            raise ModelMismatchError(f"{path}: not a residual model directory (no metadata.json)")
        try:
            meta = json.loads(meta_path.read_text(encoding="utf-8"))
        except json.JSONDecodeError as exc:
            raise ModelMismatchError(f"{meta_path}: malformed metadata ({exc})") from None
        if meta.get("format") != METADATA_FORMAT:
            raise ModelMismatchError(f"{meta_path}: metadata format {meta.get('format')!r}, expected {METADATA_FORMAT}")
        if meta.get("env_id") != env_id and meta.get("env_id") not in COMPATIBLE_ENVS.get(env_id, ()):
            raise ModelMismatchError(f"{path}: trained for env {meta.get('env_id')!r}, not {env_id!r}; "
                                     "retrain it for this environment")
        kwargs = meta.get("env_kwargs") if isinstance(meta.get("env_kwargs"), dict) else {}
        names = observation_names_of(kwargs)
        if meta.get("observation_names") != names:
            saved = meta.get("observation_names") or []
            diff = next((i for i, (a, b) in enumerate(zip(saved, names, strict=False)) if a != b),
                        min(len(saved), len(names)))
            raise ModelMismatchError(f"{path}: observation layout differs from the installed {env_id} "
                                     f"({len(saved)} vs {len(names)} entries, first difference at index {diff}); "
                                     "the environment changed since the model was saved: retrain it")
        algo = meta.get("algo")
        if algo not in ALGORITHM_CLASSES:
            raise ModelMismatchError(f"{meta_path}: unknown algo {algo!r}")
        torch.set_num_threads(1)  # deterministic, and no oversubscription beside the env
        model = ALGORITHM_CLASSES[algo].load(path / "model.zip", device="cpu")
        stats = np.load(path / "normalization.npz")
        policy = cls(model, stats["mean"], stats["var"], float(stats["clip_obs"]), float(stats["epsilon"]),
                     bool(stats["norm_obs"]), meta, path)
        policy.env_id = env_id
        return policy

    def normalize(self, obs: np.ndarray) -> np.ndarray:
        """``VecNormalize.normalize_obs`` with the frozen statistics."""
        if not self.norm_obs:
            return obs
        return np.clip((obs - self.mean) / self.std, -self.clip_obs, self.clip_obs).astype(np.float32)

    def reset(self, seed: int | None = None) -> None:
        """Memoryless policy: nothing to reset."""
        del seed

    def act(self, observation: np.ndarray) -> np.ndarray:
        """The deterministic residual (in [-1, 1]) for one observation.

        The operations of sb3's ``BasePolicy.predict`` (network forward pass, then unscaling of a
        squashed output or clipping to the action space) without its per-call conversions. The
        forward pass is compiled (:func:`mlp_forward`, float32, on the actor's weights from
        :func:`actor_layers`), tens of times faster than a torch call for one observation; it equals
        torch's to float32 rounding (``tests/agents/test_policy_forward.py``). A network of another
        shape runs in torch.
        """
        policy = self.model.policy
        if self._layers is None:
            self._layers = actor_layers(policy) or []
            self._packed = pack_layers(self._layers) if self._layers else None
        if self._packed is not None:
            raw = np.asarray(observation, dtype=np.float32).reshape(1, -1)
            action = mlp_forward(raw, self.mean, self.std, self.clip_obs, self.norm_obs, *self._packed)[0]
        else:  # pragma: no cover - networks other than sb3's MLP actors
            import torch

            obs = self.normalize(np.asarray(observation, dtype=np.float32))
            with torch.no_grad():
                action = policy._predict(torch.as_tensor(obs[None]), deterministic=True).numpy()[0]
        low, high = policy.action_space.low, policy.action_space.high
        if policy.squash_output:
            return low + (0.5 * (action + 1.0) * (high - low))
        return np.clip(action, low, high)

    def act_batch(self, observations: np.ndarray) -> np.ndarray:
        """:meth:`act` of each row of ``observations`` (n, d), in one compiled call: row i equals ``act(row i)``.

        Falls back to one :meth:`act` per row for a network that runs in torch.
        """
        obs = np.asarray(observations, dtype=np.float32)
        if self._layers is None:
            self.act(obs[0])  # builds the packed layers
        if self._packed is None:  # pragma: no cover - networks other than sb3's MLP actors
            return np.stack([self.act(row) for row in obs])
        action = mlp_forward(obs, self.mean, self.std, self.clip_obs, self.norm_obs, *self._packed)
        space = self.model.policy.action_space
        low, high = space.low, space.high
        if self.model.policy.squash_output:
            return low + (0.5 * (action + 1.0) * (high - low))
        return np.clip(action, low, high)

    def predict(self, observation: np.ndarray, state: Any = None, episode_start: Any = None,
                deterministic: bool = True) -> tuple[np.ndarray, Any]:
        """sb3-style ``predict`` on raw (unnormalised) observations."""
        del episode_start
        action, _ = self.model.predict(self.normalize(np.asarray(observation)), deterministic=deterministic)
        return action, state


_KINDS = {"linear": 0, "tanh": 1, "relu": 2}


def pack_layers(layers: list[tuple[str, Any, Any]]) -> tuple[np.ndarray, ...]:
    """(kinds, offsets, shapes, weights) of :func:`actor_layers`' layers for :func:`mlp_forward`."""
    kinds = np.array([_KINDS[k] for k, _, _ in layers], dtype=np.int64)
    offsets, shapes, chunks, at = [], [], [], 0
    for kind, w, b in layers:
        offsets.append(at)
        if kind == "linear":
            shapes.append(w.shape)
            chunks += [np.ascontiguousarray(w.T).ravel(), b]  # column-major: the inner loop runs over outputs
            at += w.size + b.size
        else:
            shapes.append((0, 0))
    weights = np.concatenate(chunks).astype(np.float32) if chunks else np.zeros(0, np.float32)
    return kinds, np.array(offsets, dtype=np.int64), np.array(shapes, dtype=np.int64), weights


@njit(cache=True)
def _linear(x, wt, b, out):  # pragma: no cover - compiled
    """``out = W x + b`` with ``wt`` = Wᵀ (inputs × outputs); each output sums its terms in input order."""
    rows = wt.shape[1]
    for o in range(rows):
        out[o] = np.float32(0.0)
    for i in range(wt.shape[0]):
        xi = x[i]
        for o in range(rows):
            out[o] += wt[i, o] * xi
    for o in range(rows):
        out[o] += b[o]


@njit(cache=True)
def _tanh(x):  # pragma: no cover - compiled
    """float32 tanh through float64 ``exp``.

    Correctly rounded on a test of 8 960 values (libm's ``tanhf`` was within 1.9 ulp) and about twice as fast,
    which matters in batched evaluation.
    """
    v = np.float64(x)
    e = math.exp(-2.0 * abs(v))
    r = (1.0 - e) / (1.0 + e)
    return np.float32(r if v >= 0.0 else -r)


@njit(cache=True)
def mlp_forward(x, mean, std, clip, norm, kinds, offsets, shapes, weights):  # pragma: no cover - compiled
    """Rows of raw observations ``x`` (float32, (n, d)), normalised, through the packed layers.

    The normalisation is :meth:`ResidualPolicy.normalize`'s (float64, clipped, then float32); the layers
    run in float32 with loops in a fixed order. Each row is computed alone with the same operations
    whatever ``n`` is, so a batch equals its rows one at a time bit for bit.
    """
    n = x.shape[0]
    width = x.shape[1]
    for j in range(kinds.shape[0]):
        if kinds[j] == 0:
            width = max(width, shapes[j, 0])
    out = np.empty((n, width), dtype=np.float32)
    buf = np.empty(width, dtype=np.float32)
    for r in range(n):
        cur = np.empty(width, dtype=np.float32)
        size = x.shape[1]
        for i in range(size):
            if norm:
                z = (np.float64(x[r, i]) - mean[i]) / std[i]
                cur[i] = np.float32(min(max(z, -clip), clip))
            else:
                cur[i] = x[r, i]
        for j in range(kinds.shape[0]):
            if kinds[j] == 0:
                rows, cols, at = shapes[j, 0], shapes[j, 1], offsets[j]
                _linear(cur, weights[at:at + rows * cols].reshape(cols, rows), weights[at + rows * cols:], buf)
                for o in range(rows):
                    cur[o] = buf[o]
                size = rows
            elif kinds[j] == 1:
                for i in range(size):
                    cur[i] = _tanh(cur[i])
            else:
                for i in range(size):
                    cur[i] = max(cur[i], np.float32(0.0))
        for i in range(size):
            out[r, i] = cur[i]
    return out[:, :size]


def actor_layers(policy: Any) -> list[tuple[str, Any, Any]] | None:
    """The deterministic actor of an sb3 MLP policy as numpy layers, or None for another network.

    PPO/A2C (``ActorCriticPolicy`` without a shared trunk): ``mlp_extractor.policy_net`` then
    ``action_net``; SAC: ``actor.latent_pi``, ``actor.mu`` and the tanh squashing of the deterministic
    action; TD3: ``actor.mu`` (ending in tanh). Each layer is ``("linear", W, b)`` (float32),
    ``("tanh", None, None)`` or ``("relu", None, None)``; the observation must be the flat float32 vector.
    """
    import torch.nn as nn

    def layers(modules: Any) -> list[tuple[str, Any, Any]] | None:
        out: list[tuple[str, Any, Any]] = []
        for m in modules:
            if isinstance(m, nn.Linear):
                out.append(("linear", m.weight.detach().numpy().astype(np.float32).copy(),
                            m.bias.detach().numpy().astype(np.float32).copy()))
            elif isinstance(m, nn.Tanh):
                out.append(("tanh", None, None))
            elif isinstance(m, nn.ReLU):
                out.append(("relu", None, None))
            elif not isinstance(m, (nn.Flatten, nn.Identity)):
                return None
        return out

    extractor = getattr(policy, "features_extractor", None)
    if extractor is not None and type(extractor).__name__ != "FlattenExtractor":
        return None
    if hasattr(policy, "mlp_extractor") and hasattr(policy, "action_net"):  # PPO, A2C
        if getattr(policy.mlp_extractor, "shared_net", None) is not None and len(policy.mlp_extractor.shared_net):
            return None
        trunk, head = layers(policy.mlp_extractor.policy_net), layers([policy.action_net])
        return None if trunk is None or head is None else trunk + head
    actor = getattr(policy, "actor", None)
    if actor is not None and hasattr(actor, "latent_pi") and hasattr(actor, "mu"):  # SAC
        if getattr(actor, "use_sde", False):
            return None
        trunk, head = layers(actor.latent_pi), layers([actor.mu])
        return None if trunk is None or head is None else trunk + head + [("tanh", None, None)]
    if actor is not None and isinstance(getattr(actor, "mu", None), nn.Sequential):  # TD3
        return layers(actor.mu)
    return None


def load_residual_policy(params: Any = None, *, drive_mode: str = "dual", model: str | Path,
                         env_id: str = DEFAULT_ENV_ID) -> ResidualPolicy:
    """The registry's factory (``"residual"`` in :mod:`ddhls_gym.controllers`): the policy in ``model``.

    ``params`` and ``drive_mode`` belong to the environment, not to the policy: its base controller
    starts from the environment's plant (or the model's recorded ``aaca_params``). ``env_id`` is the
    environment it is loaded for (a model trained for another version raises `ModelMismatchError`).
    """
    del params, drive_mode
    return ResidualPolicy.load(model, env_id=env_id)
