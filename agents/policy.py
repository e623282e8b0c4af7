"""A trained residual policy on disk, loaded from weights and metadata alone (no code in a file runs).

A model directory (:mod:`ddhls_gym.agents.model_files`, ``docs/trust.md``) holds ``metadata.json``
(environment ID and version, observation layout, action size, residual scale, algorithm, seed, config,
the command that produced it, library versions), ``policy.pth`` (tensors, read with
``weights_only=True``) and ``normalization.npz`` (the observation mean and variance of sb3's
``VecNormalize`` at save time, frozen for evaluation; read with ``allow_pickle=False``). sb3's
``model.zip`` may sit beside them for training; it is never unpickled here. :meth:`ResidualPolicy.load`
refuses a model whose environment, observation layout, action size or files differ from what the
installed environment expects, with a message saying which.

A recurrent policy (RecurrentPPO: an LSTM in front of the actor's layers) carries one LSTM state per
row of observations it acts on: :meth:`ResidualPolicy.reset` zeroes it (every row starts an episode),
each :meth:`~ResidualPolicy.act` or :meth:`~ResidualPolicy.act_batch` call advances it by one step.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
from numba import njit

from ddhls_gym.agents.model_files import (
    METADATA_FORMAT,
    ModelFileError,
    actor_spec,
    read_metadata,
    read_normalization,
    read_weights,
    resolve_layers,
    resolve_lstm,
)
from ddhls_gym.task.observation import (
    BIAS_SPEED_NAME,
    ERROR_MEMORY_NAMES,
    HARMONIC_OBS_NAMES,
    OBS_NAMES,
    RESIDUAL_OBS_NAMES,
)

__all__ = [
    "COMPATIBLE_ENVS",
    "DEFAULT_ENV_ID",
    "KNOWN_ENVS",
    "METADATA_FORMAT",
    "ModelFileError",
    "ModelMismatchError",
    "ResidualPolicy",
    "load_residual_policy",
    "lstm_forward",
    "mlp_forward",
    "model_env_kwargs",
    "model_env_version",
    "observation_names",
    "observation_names_of",
    "pack_layers",
    "pack_lstm",
    "save_normalization",
]

#: Env versions whose models load on a newer one: same observation layout (checked separately), action and
#: reward; only the plant kernel changed (``docs/environment.md``, version history).
COMPATIBLE_ENVS: dict[str, tuple[str, ...]] = {
    "ddhls_gym/DDHLSResidual-v1": ("ddhls_gym/DDHLSResidual-v0",),
    "ddhls_gym/DDHLSResidual-v2": (),  # another plant: v0/v1 models must be retrained
    "ddhls_gym/DDHLSResidual-v3": (),  # the servo loop and the drive's mechanisms: v2 models must be retrained
}
#: The environment a model loads for by default (the newest residual env).
DEFAULT_ENV_ID = "ddhls_gym/DDHLSResidual-v2"


#: Every residual env ID a model may name (a newer env loads the older IDs listed in `COMPATIBLE_ENVS`).
KNOWN_ENVS = frozenset([*COMPATIBLE_ENVS, *(v for olds in COMPATIBLE_ENVS.values() for v in olds)])


class ModelMismatchError(ModelFileError):
    """A saved model does not fit the environment it is loaded for (ID, version or observation layout)."""


def model_env_version(path: str | Path) -> int:
    """The residual environment version a model directory was trained for (v0 models count as 1).

    Raises
    ------
    ModelMismatchError
        No or malformed ``metadata.json``, or an env ID that is not a known ``DDHLSResidual`` version.
    """
    meta_path = Path(path) / "metadata.json"
    env_id = read_metadata(Path(path)).get("env_id", "")
    if not isinstance(env_id, str) or env_id not in KNOWN_ENVS:
        raise ModelMismatchError(f"{meta_path}: env_id {env_id!r} is not a known DDHLSResidual version "
                                 f"(one of {sorted(KNOWN_ENVS)})")
    return max(1, int(env_id.rsplit("-v", 1)[1]))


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


def _finite_number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


def _check_env_kwargs(kwargs: Any, where: str) -> dict[str, Any]:
    """The recorded ``env_kwargs`` with the types :attr:`ResidualPolicy.env_kwargs` relies on checked."""
    from ddhls_gym.envs.residual.base import RESIDUAL_ACTIONS

    if not isinstance(kwargs, dict):
        raise ModelMismatchError(f"{where}: env_kwargs = {kwargs!r}: must be a mapping")
    scale = kwargs.get("residual_scale", 0.01)
    if not _finite_number(scale) or not 0 < scale <= 1:
        raise ModelMismatchError(f"{where}: env_kwargs.residual_scale = {scale!r}: must be a number in (0, 1]")
    if "base_warmup_s" in kwargs and kwargs["base_warmup_s"] is not None and (
            not _finite_number(kwargs["base_warmup_s"]) or kwargs["base_warmup_s"] < 0):
        raise ModelMismatchError(f"{where}: env_kwargs.base_warmup_s = {kwargs['base_warmup_s']!r}: "
                                 "must be a non-negative number")
    if "base_controller" in kwargs and not isinstance(kwargs["base_controller"], str):
        raise ModelMismatchError(f"{where}: env_kwargs.base_controller = {kwargs['base_controller']!r}: must be a "
                                 "registered controller's name")
    if kwargs.get("aaca_gains") is not None and not isinstance(kwargs["aaca_gains"], dict):
        raise ModelMismatchError(f"{where}: env_kwargs.aaca_gains = {kwargs['aaca_gains']!r}: must be a mapping")
    action = kwargs.get("residual_action", "torque")
    if action not in RESIDUAL_ACTIONS:
        raise ModelMismatchError(f"{where}: env_kwargs.residual_action = {action!r}: must be one of "
                                 f"{sorted(RESIDUAL_ACTIONS)}")
    harmonics = kwargs.get("residual_harmonics")
    if harmonics is not None and (not isinstance(harmonics, list) or not all(isinstance(h, str) for h in harmonics)):
        raise ModelMismatchError(f"{where}: env_kwargs.residual_harmonics = {harmonics!r}: must be a list of names")
    for flag in ("observe_bias_speed", "observe_error_memory", "harmonic_gate"):
        if flag in kwargs and not isinstance(kwargs[flag], bool):
            raise ModelMismatchError(f"{where}: env_kwargs.{flag} = {kwargs[flag]!r}: must be true or false")
    return kwargs


def save_normalization(vecnormalize: Any, path: Path) -> None:
    """Write ``VecNormalize``'s observation statistics (what evaluation needs, frozen), atomically."""
    from ddhls_gym.atomic import write_with

    rms = vecnormalize.obs_rms
    write_with(path, lambda fh: np.savez(
        fh, mean=rms.mean, var=rms.var, count=np.float64(rms.count), clip_obs=np.float64(vecnormalize.clip_obs),
        epsilon=np.float64(vecnormalize.epsilon), norm_obs=np.bool_(vecnormalize.norm_obs)))


#: An LSTM layer's ``(W_ih, W_hh, b_ih, b_hh)`` (torch's ``nn.LSTM`` tensors of one layer).
LSTMLayer = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]


def model_env_kwargs(env_kwargs: dict[str, Any]) -> dict[str, Any]:
    """The kwargs of a training configuration's or model's ``env_kwargs`` that define the residual it acts through.

    ``residual_scale``; ``base_controller``, ``aaca_gains``, ``base_warmup_s``, ``observe_bias_speed``,
    ``observe_error_memory``, ``residual_action``, ``residual_harmonics`` and ``harmonic_gate`` when they are set
    (e.g. on AACA+CC). The training-only ones (the task, the episode, the reward's weights) are left out.
    """
    kw = env_kwargs
    out: dict[str, Any] = {"residual_scale": float(kw.get("residual_scale", 0.01))}
    if kw.get("base_controller", "aaca") != "aaca":
        out["base_controller"] = kw["base_controller"]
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
        if kw.get("harmonic_gate"):
            out["harmonic_gate"] = True
    return out


class ResidualPolicy:
    """A loaded residual policy: ``act(obs)`` returns the deterministic residual for one observation.

    Offers ``reset(seed)``/``act(obs)``/``act_batch(obs)`` (the interface evaluation drives) and an
    sb3-style ``predict``. It holds the actor's weights as arrays and runs them compiled
    (:func:`mlp_forward`, behind :func:`lstm_forward` for a recurrent actor); no torch module is built.

    A recurrent policy (``lstm`` given) keeps one LSTM state per row: ``reset`` zeroes it, the first
    ``act`` or ``act_batch`` call after it fixes the number of rows (one for ``act``), and each call
    advances every row's state by one step, so row i of ``act_batch`` equals ``act`` on row i's
    observations alone.
    """

    def __init__(self, layers: list[tuple[str, Any, Any]], squash_output: bool, mean: np.ndarray,
                 var: np.ndarray, clip_obs: float, epsilon: float, norm_obs: bool, metadata: dict[str, Any],
                 path: Path | None = None, weights: dict[str, np.ndarray] | None = None,
                 lstm: list[LSTMLayer] | None = None) -> None:
        self.layers = layers
        self.squash_output = squash_output
        self.mean, self.std = mean, np.sqrt(var + epsilon)
        self.clip_obs = clip_obs
        self.norm_obs = norm_obs
        self.metadata = metadata
        self.path = path
        #: Every tensor of the model's ``policy.pth`` (critic included), as arrays.
        self.weights = weights or {}
        self._packed = pack_layers(layers)
        #: The recurrent actor's LSTM layers (None for a feed-forward actor).
        self.lstm = lstm or None
        self._lstm_packed = pack_lstm(self.lstm) if self.lstm else None
        self._state: tuple[np.ndarray, np.ndarray] | None = None
        n_act = next(w.shape[0] for k, w, _ in reversed(layers) if k == "linear")
        self.action_low = np.full(n_act, -1.0, dtype=np.float32)
        self.action_high = np.full(n_act, 1.0, dtype=np.float32)
        #: The environment the policy acts in (evaluation makes this env with :attr:`env_kwargs`).
        self.env_id = DEFAULT_ENV_ID

    @property
    def residual_scale(self) -> float:
        """The residual authority the policy was trained with."""
        return float(self.metadata["env_kwargs"].get("residual_scale", 0.01))

    @property
    def env_kwargs(self) -> dict[str, Any]:
        """``DDHLSResidual`` kwargs that define the policy's base controller and authority.

        :func:`model_env_kwargs` of its recorded ``env_kwargs``; evaluate it with these, as ``evaluate`` and
        ``compare`` do.
        """
        return model_env_kwargs(self.metadata["env_kwargs"])

    @property
    def group(self) -> str:
        """The training configuration's ``name`` (``ppo_cc``, …), or the algorithm for unnamed ones."""
        config = self.metadata.get("config")
        name = config.get("name") if isinstance(config, dict) else None
        return str(name or self.metadata["algo"])

    @property
    def name(self) -> str:
        """``<algo>_seed<k>`` (or the directory name)."""
        return str(self.metadata.get("name") or (self.path.name if self.path else "residual"))

    @classmethod
    def load(cls, path: str | Path, env_id: str = DEFAULT_ENV_ID) -> ResidualPolicy:
        """Load a model directory from its metadata, weights and normalisation statistics alone.

        Nothing in the directory is unpickled beyond tensors (``policy.pth`` with ``weights_only=True``)
        and ``model.zip``'s ``data`` entry is never read, so a file from elsewhere cannot run code.

        Raises
        ------
        ModelMismatchError
            The model was saved for another env, version, observation layout or action size.
        ModelFileError
            A file is missing, malformed, too large, pickles an object, or disagrees with the metadata.
        """
        path = Path(path)
        meta_path = path / "metadata.json"
        meta = read_metadata(path)
        if meta.get("format") != METADATA_FORMAT:
            raise ModelMismatchError(f"{meta_path}: metadata format {meta.get('format')!r}, expected {METADATA_FORMAT}")
        if meta.get("env_id") != env_id and meta.get("env_id") not in COMPATIBLE_ENVS.get(env_id, ()):
            raise ModelMismatchError(f"{path}: trained for env {meta.get('env_id')!r}, not {env_id!r}; "
                                     "retrain it for this environment")
        kwargs = _check_env_kwargs(meta.get("env_kwargs", {}), str(meta_path))
        names = observation_names_of(kwargs)
        if meta.get("observation_names") != names:
            saved = meta.get("observation_names") if isinstance(meta.get("observation_names"), list) else []
            diff = next((i for i, (a, b) in enumerate(zip(saved, names, strict=False)) if a != b),
                        min(len(saved), len(names)))
            raise ModelMismatchError(f"{path}: observation layout differs from the installed {env_id} "
                                     f"({len(saved)} vs {len(names)} entries, first difference at index {diff}); "
                                     "the environment changed since the model was saved: retrain it")
        from ddhls_gym.envs.residual.base import RESIDUAL_ACTIONS

        n_act = RESIDUAL_ACTIONS[kwargs.get("residual_action", "torque")]
        if meta.get("action_dim", n_act) != n_act:
            raise ModelMismatchError(f"{meta_path}: action_dim {meta.get('action_dim')!r}, but the recorded "
                                     f"residual_action takes {n_act}")
        if not isinstance(meta.get("algo"), str):
            raise ModelFileError(f"{meta_path}: algo {meta.get('algo')!r}: must be a name")
        meta = {**meta, "env_kwargs": kwargs}
        weights = read_weights(path)
        spec = actor_spec(meta, weights, str(path))
        lstm = resolve_lstm(spec, weights, len(names), str(path))
        width = len(names) if lstm is None else lstm[-1][1].shape[1]  # the layers take the LSTM's hidden state
        layers = resolve_layers(spec, weights, width, n_act, str(path))
        stats = read_normalization(path, len(names))
        if stats is None:
            raise ModelFileError(f"{path / 'normalization.npz'}: missing (a model directory needs it; "
                                 "write norm_obs = False for a policy without observation normalisation)")
        policy = cls(layers, spec.squash_output, stats["mean"], stats["var"], stats["clip_obs"], stats["epsilon"],
                     stats["norm_obs"], meta, path, weights, lstm)
        policy.env_id = env_id
        return policy

    def normalize(self, obs: np.ndarray) -> np.ndarray:
        """``VecNormalize.normalize_obs`` with the frozen statistics."""
        if not self.norm_obs:
            return obs
        return np.clip((obs - self.mean) / self.std, -self.clip_obs, self.clip_obs).astype(np.float32)

    @property
    def recurrent(self) -> bool:
        """Whether the actor has an LSTM (its output depends on the observations since :meth:`reset`)."""
        return self.lstm is not None

    @property
    def state_shape(self) -> tuple[int, int] | None:
        """``(n_lstm_layers, lstm_hidden_size)`` of a recurrent policy (a state is that per row); None otherwise."""
        if self.lstm is None:
            return None
        return len(self.lstm), int(self.lstm[0][1].shape[1])

    def reset(self, seed: int | None = None) -> None:
        """Start an episode: a recurrent policy zeroes the LSTM state of every row (a feed-forward one has none)."""
        del seed
        self._state = None

    def _to_action(self, raw: np.ndarray) -> np.ndarray:
        """sb3's mapping of the network output to the action: unscale a squashed one, else clip to the bounds."""
        low, high = self.action_low, self.action_high
        if self.squash_output:
            return low + (0.5 * (raw + 1.0) * (high - low))
        return np.clip(raw, low, high)

    def _recurrent_forward(self, obs: np.ndarray, h: np.ndarray, c: np.ndarray) -> np.ndarray:
        """Actions of the float32 rows ``obs``; advances the states ``h``, ``c`` (layers, rows, hidden) in place."""
        z = np.ascontiguousarray(self.normalize(obs), dtype=np.float32)
        assert self._lstm_packed is not None
        latent = lstm_forward(z, h, c, *self._lstm_packed)
        return self._to_action(mlp_forward(latent, self.mean, self.std, self.clip_obs, False, *self._packed))

    def _recurrent_step(self, obs: np.ndarray) -> np.ndarray:
        """One step of the policy's own per-row state (zero after :meth:`reset`)."""
        shape = self.state_shape
        assert shape is not None
        if self._state is None:
            zeros = np.zeros((shape[0], obs.shape[0], shape[1]), dtype=np.float32)
            self._state = (zeros, zeros.copy())
        elif self._state[0].shape[1] != obs.shape[0]:
            raise ValueError(f"{self.name}: a recurrent policy keeps one state per row: it acts on "
                             f"{self._state[0].shape[1]} row(s) since its reset, not {obs.shape[0]}; call "
                             "reset() when the rows change")
        return self._recurrent_forward(obs, *self._state)

    def act(self, observation: np.ndarray) -> np.ndarray:
        """The deterministic residual (in [-1, 1]) for one observation.

        The operations of sb3's ``BasePolicy.predict`` (network forward pass, then unscaling of a
        squashed output or clipping to the action space) without its per-call conversions. The
        forward pass is compiled (:func:`mlp_forward`, float32, on the actor's weights), tens of times
        faster than a torch call for one observation; it equals torch's to float32 rounding
        (``tests/agents/test_policy_forward.py``). A recurrent policy advances its one-row state.
        """
        raw = np.asarray(observation, dtype=np.float32).reshape(1, -1)
        if self.lstm is not None:
            return self._recurrent_step(raw)[0]
        return self._to_action(mlp_forward(raw, self.mean, self.std, self.clip_obs, self.norm_obs, *self._packed)[0])

    def act_batch(self, observations: np.ndarray) -> np.ndarray:
        """:meth:`act` of each row of ``observations`` (n, d), in one compiled call: row i equals ``act(row i)``.

        A recurrent policy advances one state per row (the same rows, in the same order, at every call
        since :meth:`reset`); row i equals what :meth:`act` gives on row i's observations alone.
        """
        obs = np.asarray(observations, dtype=np.float32)
        if self.lstm is not None:
            return self._recurrent_step(np.ascontiguousarray(obs))
        return self._to_action(mlp_forward(obs, self.mean, self.std, self.clip_obs, self.norm_obs, *self._packed))

    def predict(self, observation: np.ndarray, state: Any = None, episode_start: Any = None,
                deterministic: bool = True) -> tuple[np.ndarray, Any]:
        """sb3-style ``predict`` on raw (unnormalised) observations: one row or a batch of rows.

        For a recurrent policy, as sb3-contrib's ``RecurrentPPO.predict``: ``state`` is the ``(h, c)`` pair
        of arrays of shape (layers, rows, hidden) returned by the previous call (None: zeros), and a true
        ``episode_start`` entry zeroes that row's state before the step; returns the actions and the new
        state. The policy's own state (:meth:`act`) is not touched. A feed-forward policy returns
        ``state`` as given.
        """
        if not deterministic:
            raise ValueError("ResidualPolicy.predict: only the deterministic action is available")
        obs = np.asarray(observation, dtype=np.float32)
        if self.lstm is None:
            del episode_start
            return (self.act(obs) if obs.ndim == 1 else self.act_batch(obs)), state
        rows = np.ascontiguousarray(obs.reshape(1, -1) if obs.ndim == 1 else obs)
        layers, hidden = self.state_shape or (0, 0)
        shape = (layers, rows.shape[0], hidden)
        if state is None:
            h, c = np.zeros(shape, dtype=np.float32), np.zeros(shape, dtype=np.float32)
        else:
            h, c = (np.array(s, dtype=np.float32, order="C") for s in state)
            if h.shape != shape or c.shape != shape:
                raise ValueError(f"ResidualPolicy.predict: state of shapes {h.shape}, {c.shape}; {shape} expected "
                                 "(layers, rows, hidden)")
        if episode_start is not None:
            starts = np.asarray(episode_start, dtype=bool).reshape(-1)
            if starts.shape != (rows.shape[0],):
                raise ValueError(f"ResidualPolicy.predict: episode_start of {starts.size} entries for "
                                 f"{rows.shape[0]} row(s)")
            h[:, starts] = 0.0
            c[:, starts] = 0.0
        actions = self._recurrent_forward(rows, h, c)
        return (actions[0] if obs.ndim == 1 else actions), (h, c)


_KINDS = {"linear": 0, "tanh": 1, "relu": 2, "batch_renorm": 3}


def pack_layers(layers: list[tuple[str, Any, Any]]) -> tuple[np.ndarray, ...]:
    """(kinds, offsets, shapes, weights) of ``(kind, W, b)`` layers for :func:`mlp_forward`.

    A ``("batch_renorm", P, None)`` layer packs its rows mean, ``sqrt(var + eps)``, scale and bias
    (:func:`~ddhls_gym.agents.model_files.resolve_layers`).
    """
    kinds = np.array([_KINDS[k] for k, _, _ in layers], dtype=np.int64)
    offsets, shapes, chunks, at = [], [], [], 0
    for kind, w, b in layers:
        offsets.append(at)
        if kind == "linear":
            shapes.append(w.shape)
            chunks += [np.ascontiguousarray(w.T).ravel(), b]  # column-major: the inner loop runs over outputs
            at += w.size + b.size
        elif kind == "batch_renorm":
            shapes.append((w.shape[1], 4))
            chunks.append(np.ascontiguousarray(w, dtype=np.float32).ravel())
            at += w.size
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
            elif kinds[j] == 2:
                for i in range(size):
                    cur[i] = max(cur[i], np.float32(0.0))
            else:  # BatchRenorm in evaluation mode: torch's operations in its order, float32
                at = offsets[j]
                for i in range(size):
                    z = (cur[i] - weights[at + i]) / weights[at + size + i]
                    cur[i] = weights[at + 2 * size + i] * z + weights[at + 3 * size + i]
        for i in range(size):
            out[r, i] = cur[i]
    return out[:, :size]


def pack_lstm(layers: list[LSTMLayer]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(offsets, inputs, weights) of LSTM layers ``(W_ih, W_hh, b_ih, b_hh)`` for :func:`lstm_forward`.

    ``offsets[l]`` locates layer l's ``W_ihᵀ``, ``W_hhᵀ``, ``b_ih`` and ``b_hh`` in ``weights`` (float32);
    ``inputs[l]`` is its input width.
    """
    offsets, inputs, chunks, at = [], [], [], 0
    for w_ih, w_hh, b_ih, b_hh in layers:
        parts = [np.ascontiguousarray(w_ih.T).ravel(), np.ascontiguousarray(w_hh.T).ravel(), b_ih, b_hh]
        row = []
        for part in parts:
            row.append(at)
            at += part.size
        offsets.append(row)
        inputs.append(w_ih.shape[1])
        chunks += parts
    return (np.array(offsets, dtype=np.int64).reshape(-1, 4), np.array(inputs, dtype=np.int64),
            np.concatenate(chunks).astype(np.float32))


@njit(cache=True)
def _sigmoid(x):  # pragma: no cover - compiled
    """float32 logistic function through float64 ``exp`` (as :func:`_tanh`)."""
    return np.float32(1.0 / (1.0 + math.exp(-np.float64(x))))


@njit(cache=True)
def lstm_forward(z, h, c, offsets, inputs, weights):  # pragma: no cover - compiled
    """One step of a stacked LSTM for each row of ``z`` (float32, (n, d), normalised observations).

    ``h`` and ``c`` (float32, (layers, n, hidden)) are the rows' hidden and cell states, advanced in
    place; returns the last layer's new hidden states (n, hidden). The cell is torch's ``nn.LSTM``:
    gates ``W_ih x + b_ih + W_hh h + b_hh`` in the order input, forget, cell, output;
    ``c' = f c + i g``, ``h' = o tanh(c')``. Each row is computed alone with the same operations
    whatever ``n`` is, so a batch equals its rows one at a time bit for bit.
    """
    n = z.shape[0]
    hidden = h.shape[2]
    g4 = 4 * hidden
    width = max(z.shape[1], hidden)
    x = np.empty(width, dtype=np.float32)
    gi = np.empty(g4, dtype=np.float32)
    gh = np.empty(g4, dtype=np.float32)
    out = np.empty((n, hidden), dtype=np.float32)
    for r in range(n):
        for i in range(z.shape[1]):
            x[i] = z[r, i]
        for layer in range(offsets.shape[0]):
            size = inputs[layer]
            a, b = offsets[layer, 0], offsets[layer, 1]
            _linear(x[:size], weights[a:a + size * g4].reshape(size, g4), weights[offsets[layer, 2]:], gi)
            _linear(h[layer, r], weights[b:b + hidden * g4].reshape(hidden, g4), weights[offsets[layer, 3]:], gh)
            for k in range(hidden):
                i_gate = _sigmoid(gi[k] + gh[k])
                f_gate = _sigmoid(gi[hidden + k] + gh[hidden + k])
                g_gate = _tanh(gi[2 * hidden + k] + gh[2 * hidden + k])
                o_gate = _sigmoid(gi[3 * hidden + k] + gh[3 * hidden + k])
                cell = f_gate * c[layer, r, k] + i_gate * g_gate
                c[layer, r, k] = cell
                h[layer, r, k] = o_gate * _tanh(cell)
            for k in range(hidden):
                x[k] = h[layer, r, k]
        for k in range(hidden):
            out[r, k] = h[offsets.shape[0] - 1, r, k]
    return out


def load_residual_policy(params: Any = None, *, drive_mode: str = "dual", model: str | Path,
                         env_id: str = DEFAULT_ENV_ID) -> ResidualPolicy:
    """The registry's factory (``"residual"`` in :mod:`ddhls_gym.task.controllers`): the policy in ``model``.

    ``params`` and ``drive_mode`` belong to the environment, not to the policy: its base controller
    starts from the environment's plant (or the model's recorded ``aaca_params``). ``env_id`` is the
    environment it is loaded for (a model trained for another version raises `ModelMismatchError`).
    """
    del params, drive_mode
    return ResidualPolicy.load(model, env_id=env_id)
