"""The residual model directory: files that any trainer can write and that load without running code.

A model directory holds

- ``metadata.json``: the environment ID, observation layout, action size, algorithm, environment kwargs
  and, optionally, an ``actor`` block naming the network's layers (JSON: no code);
- ``policy.pth``: a flat mapping of tensor name to tensor, read with ``torch.load(weights_only=True)``
  (tensors and plain containers only; a pickle that names any other object is refused);
- ``normalization.npz``: the observation mean and variance, ``clip_obs``, ``epsilon`` and ``norm_obs`` of
  sb3's ``VecNormalize`` at save time, read with ``allow_pickle=False`` and checked against the layout;
- optionally ``model.zip``: sb3's own archive, for training and for users who want the sb3 object.
  Opening it runs the pickles in its ``data`` entry, so only :func:`load_sb3_model` with
  ``trust_pickled_code=True`` does; the evaluation path reads at most its ``policy.pth`` member (the
  same weights, by ``weights_only``) when the directory has no ``policy.pth`` of its own.

The actor is rebuilt from the metadata and the tensor names: sb3's PPO/A2C and sb3-contrib's TRPO
(``mlp_extractor.policy_net``, ``action_net``), SAC/TQC (``actor.latent_pi``, ``actor.mu``, tanh squashing),
CrossQ (the same with BatchRenorm layers in ``actor.latent_pi``, applied with their running statistics as
in sb3's evaluation mode), TD3 (``actor.mu``, tanh) and RecurrentPPO (the actor's LSTM ``lstm_actor``, then
PPO's layers) by their sb3 names, and any other MLP (optionally behind an LSTM) by an explicit ``actor``
block (``docs/trust.md``, ``docs/training.md``).
"""

from __future__ import annotations

import io
import json
import math
import re
import zipfile
from pathlib import Path
from typing import Any

import numpy as np

from ddhls_gym.atomic import write_json, write_with
from ddhls_gym.errors import DDHLSError

__all__ = [
    "ACTIVATIONS",
    "BATCH_RENORM_TENSORS",
    "MAX_METADATA_BYTES",
    "MAX_WEIGHTS_BYTES",
    "METADATA_FORMAT",
    "ActorSpec",
    "ModelFileError",
    "actor_spec",
    "export_sb3_model",
    "load_sb3_model",
    "read_learning_curve",
    "read_metadata",
    "read_normalization",
    "read_weights",
    "write_model_directory",
]

#: The version of the ``metadata.json`` layout.
METADATA_FORMAT = 1
#: Largest ``metadata.json`` read (1 MiB; the shipped ones are about 3 kB).
MAX_METADATA_BYTES = 1 << 20
#: Largest ``policy.pth`` (or ``model.zip`` member) read (256 MiB: an MLP of several million parameters).
MAX_WEIGHTS_BYTES = 256 << 20
#: Largest ``normalization.npz`` read (16 MiB).
MAX_NORMALIZATION_BYTES = 16 << 20
#: Activation names of an ``actor`` block and of ``policy_kwargs.activation_fn``.
ACTIVATIONS = ("tanh", "relu")
#: sb3's default activation of each algorithm's MLP (``ActorCriticPolicy``: Tanh; the off-policy actors: ReLU).
_DEFAULT_ACTIVATION = {"ppo": "tanh", "a2c": "tanh", "trpo": "tanh", "recurrent-ppo": "tanh", "sac": "relu",
                       "td3": "relu", "tqc": "relu", "crossq": "relu"}
#: The four tensors of one BatchRenorm layer, by their sb3-contrib names (``BatchRenorm``'s buffers and parameters).
BATCH_RENORM_TENSORS = ("ra_mean", "ra_var", "scale", "bias")
#: sb3-contrib's default ``batch_norm_eps`` of CrossQ's BatchRenorm layers (not stored in the weights).
_CROSSQ_EPS = 0.001


class ModelFileError(DDHLSError, ValueError):
    """A model directory's file is missing, malformed, unsafe to open, or inconsistent with its metadata."""


#: One layer: ``("linear", weight name, bias name)``, ``("tanh", None, None)``, ``("relu", None, None)`` or
#: ``("batch_renorm", (mean, var, scale, bias names), eps)``: ``scale * (x - mean) / sqrt(var + eps) + bias``
#: (sb3-contrib's ``BatchRenorm`` in evaluation mode, its running statistics frozen).
Layer = tuple[str, Any, Any]

_BATCH_RENORM_KEYS = {"mean", "var", "scale", "bias", "eps"}


def _eps(value: Any) -> float | None:
    """``value`` as a finite float >= 0 (a BatchRenorm ``eps``), or None."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return None
    try:
        eps = float(value)
    except OverflowError:
        return None
    return eps if math.isfinite(eps) and eps >= 0 else None


def _batch_renorm_entry(entry: Any) -> Layer | None:
    """The layer of a ``{"batch_renorm": {...}}`` entry of an ``actor`` block, or None if malformed."""
    if not (isinstance(entry, dict) and set(entry) == {"batch_renorm"} and isinstance(entry["batch_renorm"], dict)):
        return None
    spec = entry["batch_renorm"]
    eps = _eps(spec.get("eps"))
    if (set(spec) != _BATCH_RENORM_KEYS or not all(isinstance(spec[k], str) for k in ("mean", "var", "scale", "bias"))
            or eps is None):
        return None
    return ("batch_renorm", (spec["mean"], spec["var"], spec["scale"], spec["bias"]), eps)


class ActorSpec:
    """The deterministic actor of a model: its layers by tensor name and how its output maps to an action.

    Parameters
    ----------
    layers : list of Layer
        From the (normalised) observation, or from the LSTM's output when ``lstm`` is set, to the action.
    squash_output : bool
        Map the last output from [-1, 1] onto the action bounds (else clip it to them).
    lstm : str, optional
        The name prefix of a ``torch.nn.LSTM``'s tensors (``<lstm>.weight_ih_l0``, ...) that runs in front
        of ``layers``, its state carried from step to step (a recurrent actor).
    """

    def __init__(self, layers: list[Layer], squash_output: bool, lstm: str | None = None) -> None:
        self.layers = layers
        self.squash_output = squash_output
        self.lstm = lstm

    def to_json_dict(self) -> dict[str, Any]:
        """The ``actor`` block of ``metadata.json``."""
        out: list[Any] = []
        for kind, w, b in self.layers:
            if kind == "linear":
                out.append({"linear": {"weight": w, "bias": b}})
            elif kind == "batch_renorm":
                out.append({"batch_renorm": {**dict(zip(("mean", "var", "scale", "bias"), w, strict=True)),
                                             "eps": b}})
            else:
                out.append(kind)
        block: dict[str, Any] = {"layers": out, "squash_output": self.squash_output}
        if self.lstm is not None:
            block["lstm"] = self.lstm
        return block

    @classmethod
    def from_json_dict(cls, block: Any, where: str) -> ActorSpec:
        """Parse an ``actor`` block; `ModelFileError` naming ``where`` on any malformed entry."""
        if not isinstance(block, dict) or not isinstance(block.get("layers"), list) or not block["layers"]:
            raise ModelFileError(f"{where}: 'actor' must be a mapping with a non-empty list 'layers'")
        squash = block.get("squash_output", False)
        if not isinstance(squash, bool):
            raise ModelFileError(f"{where}: actor.squash_output = {squash!r}: must be true or false")
        lstm = block.get("lstm")
        if lstm is not None and (not isinstance(lstm, str) or not lstm):
            raise ModelFileError(f"{where}: actor.lstm = {lstm!r}: must be the name prefix of an LSTM's tensors")
        layers: list[Layer] = []
        for i, entry in enumerate(block["layers"]):
            renorm = _batch_renorm_entry(entry)
            if isinstance(entry, str) and entry in ACTIVATIONS:
                layers.append((entry, None, None))
            elif (isinstance(entry, dict) and set(entry) == {"linear"} and isinstance(entry["linear"], dict)
                  and set(entry["linear"]) == {"weight", "bias"}
                  and all(isinstance(v, str) for v in entry["linear"].values())):
                layers.append(("linear", entry["linear"]["weight"], entry["linear"]["bias"]))
            elif renorm is not None:
                layers.append(renorm)
            else:
                raise ModelFileError(f"{where}: actor.layers[{i}] = {entry!r}: must be one of {list(ACTIVATIONS)}, "
                                     "{'linear': {'weight': NAME, 'bias': NAME}} or {'batch_renorm': {'mean': NAME, "
                                     "'var': NAME, 'scale': NAME, 'bias': NAME, 'eps': NUMBER >= 0}}")
        return cls(layers, squash, lstm)


def _read_capped(path: Path, limit: int) -> bytes:
    if not path.is_file():
        raise ModelFileError(f"{path}: missing (a model directory needs it)")
    size = path.stat().st_size
    if size > limit:
        raise ModelFileError(f"{path}: {size} bytes, more than the {limit} this loader reads")
    return path.read_bytes()


def read_metadata(directory: Path) -> dict[str, Any]:
    """``metadata.json`` of ``directory`` as a mapping; `ModelFileError` if absent, too large or not a JSON object."""
    path = directory / "metadata.json"
    if not path.is_file():
        raise ModelFileError(f"{directory}: not a residual model directory (no metadata.json)")
    try:
        meta = json.loads(_read_capped(path, MAX_METADATA_BYTES).decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError, RecursionError) as exc:
        raise ModelFileError(f"{path}: malformed metadata ({type(exc).__name__}: {exc})") from None
    if not isinstance(meta, dict):
        raise ModelFileError(f"{path}: malformed metadata (a JSON object expected, got {type(meta).__name__})")
    return meta


def _torch_load_weights(data: bytes, where: str) -> dict[str, np.ndarray]:
    import pickle

    import torch

    try:
        obj = torch.load(io.BytesIO(data), map_location="cpu", weights_only=True)
    except (pickle.UnpicklingError, RuntimeError, EOFError, ValueError, TypeError, AttributeError,
            ImportError, zipfile.BadZipFile, OSError, IndexError, KeyError) as exc:
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else ""
        raise ModelFileError(f"{where}: not a weights-only tensor file ({type(exc).__name__}: {first[:200]})") from None
    if not isinstance(obj, dict) or not obj:
        raise ModelFileError(f"{where}: expected a non-empty mapping of tensor names to tensors")
    out = {}
    for name, value in obj.items():
        if not isinstance(name, str) or not isinstance(value, torch.Tensor):
            raise ModelFileError(f"{where}: entry {name!r} is not a named tensor")
        integer = not value.is_floating_point() and not value.is_complex() and value.dtype != torch.bool
        if not value.is_floating_point() and not integer:
            raise ModelFileError(f"{where}: tensor {name!r} has dtype {value.dtype}, a floating-point one expected "
                                 "(or an integer counter)")
        array = value.detach().cpu().numpy()
        if not integer and not np.isfinite(array).all():
            raise ModelFileError(f"{where}: tensor {name!r} has non-finite values")
        out[name] = array
    return out


def read_weights(directory: Path) -> dict[str, np.ndarray]:
    """The named tensors of ``policy.pth`` (or of ``model.zip``'s ``policy.pth`` member) as numpy arrays.

    Floating-point tensors must be finite; integer tensors (counters such as a BatchRenorm layer's
    ``steps``) are read as they are and used by no actor.

    Never opens ``model.zip``'s ``data`` entry. `ModelFileError` for a missing, oversized, non-tensor or
    pickled-object file.
    """
    own = directory / "policy.pth"
    if own.exists():
        return _torch_load_weights(_read_capped(own, MAX_WEIGHTS_BYTES), str(own))
    archive = directory / "model.zip"
    if not archive.is_file():
        raise ModelFileError(f"{directory}: no policy.pth (and no model.zip holding one)")
    where = f"{archive}:policy.pth"
    try:
        with zipfile.ZipFile(archive) as zf:
            info = zf.getinfo("policy.pth")
            if info.file_size > MAX_WEIGHTS_BYTES:
                raise ModelFileError(f"{where}: {info.file_size} bytes, more than the {MAX_WEIGHTS_BYTES} read")
            data = zf.read(info)
    except KeyError:
        raise ModelFileError(f"{archive}: no policy.pth member (not an sb3 model archive)") from None
    except (zipfile.BadZipFile, OSError, EOFError, ValueError, NotImplementedError) as exc:
        raise ModelFileError(f"{archive}: unreadable archive ({type(exc).__name__}: {exc})") from None
    return _torch_load_weights(data, where)


def _read_npz(path: Path) -> dict[str, np.ndarray] | None:
    """Every array of the ``.npz`` at ``path`` (at most 16 MiB, ``allow_pickle=False``); None where there is none."""
    if not path.exists():
        return None
    data = _read_capped(path, MAX_NORMALIZATION_BYTES)
    try:
        with np.load(io.BytesIO(data), allow_pickle=False) as npz:
            return {k: npz[k] for k in npz.files}
    except (ValueError, OSError, EOFError, zipfile.BadZipFile, KeyError) as exc:
        raise ModelFileError(f"{path}: unreadable ({type(exc).__name__}: {exc})") from None


def read_normalization(directory: Path, n_obs: int) -> dict[str, Any] | None:
    """``normalization.npz`` checked against an observation of ``n_obs`` entries; None where there is none.

    Returns ``mean``, ``var`` (float64, shape ``(n_obs,)``), ``clip_obs``, ``epsilon`` (floats) and
    ``norm_obs`` (bool). `ModelFileError` naming the entry on a missing key, wrong shape, negative
    variance, non-finite value or pickled object.
    """
    path = directory / "normalization.npz"
    entries = _read_npz(path)
    if entries is None:
        return None
    for key in ("mean", "var", "clip_obs", "epsilon", "norm_obs"):
        if key not in entries:
            raise ModelFileError(f"{path}: no '{key}' entry")
    out: dict[str, Any] = {}
    for key in ("mean", "var"):
        a = entries[key]
        if a.dtype.kind not in "fi" or a.shape != (n_obs,):
            raise ModelFileError(f"{path}: '{key}' has dtype {a.dtype} and shape {a.shape}; a float array of shape "
                                 f"({n_obs},) expected (one entry per observation name)")
        if not np.isfinite(a).all():
            raise ModelFileError(f"{path}: '{key}' has non-finite values")
        out[key] = a.astype(np.float64)
    if (out["var"] < 0).any():
        raise ModelFileError(f"{path}: 'var' has negative entries")
    for key, low in (("clip_obs", 0.0), ("epsilon", 0.0)):
        a = entries[key]
        if a.shape != () or a.dtype.kind not in "fi" or not math.isfinite(float(a)) or not float(a) >= low:
            raise ModelFileError(f"{path}: '{key}' = {a!r}: a finite scalar ≥ {low} expected")
        out[key] = float(a)
    if out["clip_obs"] <= 0:
        raise ModelFileError(f"{path}: 'clip_obs' = {out['clip_obs']}: must be positive")
    norm = entries["norm_obs"]
    if norm.shape != () or norm.dtype.kind != "b":
        raise ModelFileError(f"{path}: 'norm_obs' = {norm!r}: a boolean scalar expected")
    out["norm_obs"] = bool(norm)
    if out["norm_obs"] and (out["var"] + out["epsilon"] <= 0).any():
        raise ModelFileError(f"{path}: 'var' + 'epsilon' must be positive to normalise")
    return out


def read_learning_curve(directory: Path) -> tuple[np.ndarray, np.ndarray] | None:
    """``(timesteps, results)`` of sb3's ``evaluations.npz`` in ``directory`` (None where there is none).

    Read with ``allow_pickle=False``; `ModelFileError` for an unreadable file, a missing entry or
    entries of the wrong kind (``timesteps`` 1-D, ``results`` 2-D with one row per evaluation).
    """
    path = directory / "evaluations.npz"
    entries = _read_npz(path)
    if entries is None:
        return None
    for key in ("timesteps", "results"):
        if key not in entries:
            raise ModelFileError(f"{path}: no '{key}' entry (not a learning curve)")
    timesteps, results = entries["timesteps"], entries["results"]
    if (timesteps.ndim != 1 or results.ndim != 2 or results.shape[0] != timesteps.shape[0]
            or timesteps.dtype.kind not in "iuf" or results.dtype.kind not in "iuf"):
        raise ModelFileError(f"{path}: 'timesteps' {timesteps.shape} and 'results' {results.shape}: a numeric 1-D "
                             "array and a 2-D array with one row per evaluation expected")
    return timesteps, results


def _indexed(weights: dict[str, np.ndarray], prefix: str) -> list[int]:
    pattern = re.compile(re.escape(prefix) + r"\.(\d+)\.weight$")
    return sorted(int(m.group(1)) for k in weights if (m := pattern.match(k)))


def _mlp(prefix: str, indices: list[int], activation: str, last_activation: bool) -> list[Layer]:
    layers: list[Layer] = []
    for n, i in enumerate(indices):
        layers.append(("linear", f"{prefix}.{i}.weight", f"{prefix}.{i}.bias"))
        if n < len(indices) - 1 or last_activation:
            layers.append((activation, None, None))
    return layers


def _module_indices(weights: dict[str, np.ndarray], prefix: str, suffix: str) -> list[int]:
    pattern = re.compile(re.escape(prefix) + r"\.(\d+)\." + re.escape(suffix) + "$")
    return sorted(int(m.group(1)) for k in weights if (m := pattern.match(k)))


def _renorm_mlp(prefix: str, weights: dict[str, np.ndarray], activation: str, eps: float) -> list[Layer]:
    """The layers of an sb3 ``create_mlp`` with BatchRenorm ``pre_linear_modules`` (CrossQ's ``latent_pi``).

    In module order: each BatchRenorm layer (``<i>.ra_mean``) and each linear layer (``<i>.weight``), the
    activation after every linear one (the hidden layers of ``create_mlp``).
    """
    linear = set(_module_indices(weights, prefix, "weight"))
    renorm = set(_module_indices(weights, prefix, "ra_mean"))
    layers: list[Layer] = []
    for i in sorted(linear | renorm):
        if i in renorm:
            layers.append(("batch_renorm", tuple(f"{prefix}.{i}.{t}" for t in BATCH_RENORM_TENSORS), eps))
        else:
            layers += [("linear", f"{prefix}.{i}.weight", f"{prefix}.{i}.bias"), (activation, None, None)]
    return layers


def actor_spec(meta: dict[str, Any], weights: dict[str, np.ndarray], where: str) -> ActorSpec:
    """The actor of a model: the metadata's ``actor`` block, or sb3's layout of its ``algo`` by tensor names.

    Parameters
    ----------
    meta : dict
        The model's metadata; ``config.policy_kwargs`` gives the activation (and CrossQ's ``batch_norm_eps``,
        RecurrentPPO's ``squash_output``) where the config recorded them, else sb3's defaults apply.
    weights : dict
        The model's tensors by name (:func:`read_weights`).
    where : str
        How messages name the model.

    Raises
    ------
    ModelFileError
        No ``actor`` block and an ``algo`` without a known layout, an unsupported activation or a shared trunk.
    """
    if "actor" in meta:
        return ActorSpec.from_json_dict(meta["actor"], where)
    algo = meta.get("algo")
    config = meta.get("config") if isinstance(meta.get("config"), dict) else {}
    policy_kwargs = config.get("policy_kwargs") if isinstance(config.get("policy_kwargs"), dict) else {}
    activation = policy_kwargs.get("activation_fn", _DEFAULT_ACTIVATION.get(str(algo), "relu"))
    if activation not in ACTIVATIONS:
        raise ModelFileError(f"{where}: config.policy_kwargs.activation_fn = {activation!r}: the rebuilt actor "
                             f"supports {list(ACTIVATIONS)}; give an explicit 'actor' block")
    if algo in ("ppo", "a2c", "trpo", "recurrent-ppo"):
        if any(k.startswith("mlp_extractor.shared_net.") for k in weights):
            raise ModelFileError(f"{where}: a shared actor-critic trunk is not supported; give an 'actor' block")
        hidden = _mlp("mlp_extractor.policy_net", _indexed(weights, "mlp_extractor.policy_net"), activation, True)
        squash = policy_kwargs.get("squash_output") is True  # gSDE's squashed mean: tanh, then the bounds
        return ActorSpec([*hidden, ("linear", "action_net.weight", "action_net.bias"),
                          *([("tanh", None, None)] if squash else [])], squash_output=squash,
                         lstm="lstm_actor" if algo == "recurrent-ppo" else None)
    if algo in ("sac", "tqc"):
        hidden = _mlp("actor.latent_pi", _indexed(weights, "actor.latent_pi"), activation, True)
        return ActorSpec([*hidden, ("linear", "actor.mu.weight", "actor.mu.bias"), ("tanh", None, None)],
                         squash_output=True)
    if algo == "crossq":
        eps = _eps(policy_kwargs.get("batch_norm_eps", _CROSSQ_EPS))
        if eps is None:
            raise ModelFileError(f"{where}: config.policy_kwargs.batch_norm_eps = "
                                 f"{str(policy_kwargs.get('batch_norm_eps'))[:40]}: must be a number >= 0")
        hidden = _renorm_mlp("actor.latent_pi", weights, activation, eps)
        return ActorSpec([*hidden, ("linear", "actor.mu.weight", "actor.mu.bias"), ("tanh", None, None)],
                         squash_output=True)
    if algo == "td3":
        return ActorSpec([*_mlp("actor.mu", _indexed(weights, "actor.mu"), activation, False), ("tanh", None, None)],
                         squash_output=True)
    raise ModelFileError(f"{where}: algo {algo!r} has no known sb3 actor layout; give an explicit 'actor' block "
                         "in metadata.json (docs/trust.md)")


def resolve_layers(spec: ActorSpec, weights: dict[str, np.ndarray], n_obs: int, n_act: int,
                   where: str) -> list[tuple[str, Any, Any]]:
    """The actor's layers as float32 arrays, with every shape checked from input to output.

    ``("linear", W, b)``; ``("batch_renorm", P, None)`` with ``P`` the rows mean, ``sqrt(var + eps)``
    (in float32, as torch computes it), scale and bias; ``(activation, None, None)``. ``n_obs`` is the
    width of the layers' input (the LSTM's hidden size for a recurrent actor).
    """
    layers: list[tuple[str, Any, Any]] = []
    width = n_obs
    for kind, w_name, b_name in spec.layers:
        if kind == "batch_renorm":
            layers.append(("batch_renorm", _renorm_parameters(weights, w_name, b_name, width, where), None))
            continue
        if kind != "linear":
            layers.append((kind, None, None))
            continue
        for name in (w_name, b_name):
            if name not in weights:
                raise ModelFileError(f"{where}: the actor needs tensor {name!r}, which the weights lack")
        w, b = weights[str(w_name)], weights[str(b_name)]
        if w.dtype.kind != "f" or b.dtype.kind != "f":
            raise ModelFileError(f"{where}: {w_name} ({w.dtype}) and {b_name} ({b.dtype}): a linear layer's "
                                 "tensors must be floating-point")
        if w.ndim != 2 or w.shape[1] != width or b.shape != (w.shape[0],):
            raise ModelFileError(f"{where}: {w_name} has shape {w.shape} and {b_name} {b.shape}; "
                                 f"a ({w.shape[0] if w.ndim == 2 else '?'}, {width}) weight and its bias expected")
        layers.append(("linear", w.astype(np.float32).copy(), b.astype(np.float32).copy()))
        width = w.shape[0]
    if not any(k == "linear" for k, _, _ in layers):
        raise ModelFileError(f"{where}: the actor has no linear layer")
    if width != n_act:
        raise ModelFileError(f"{where}: the actor outputs {width} values; the metadata's action_dim is {n_act}")
    return layers


def _renorm_parameters(weights: dict[str, np.ndarray], names: tuple[str, ...], eps: float, width: int,
                       where: str) -> np.ndarray:
    """The (4, width) float32 rows mean, ``sqrt(var + eps)``, scale, bias of a BatchRenorm layer, checked."""
    rows = []
    for name in names:
        if name not in weights:
            raise ModelFileError(f"{where}: the actor needs tensor {name!r}, which the weights lack")
        a = weights[name]
        if a.shape != (width,) or a.dtype.kind != "f":
            raise ModelFileError(f"{where}: {name} has dtype {a.dtype} and shape {a.shape}; a float vector of "
                                 f"{width} entries expected (the layer's input width)")
        rows.append(a.astype(np.float32))
    mean, var, scale, bias = rows
    shifted = var + np.float32(eps)
    if not (shifted > 0).all():
        raise ModelFileError(f"{where}: {names[1]} + eps ({eps}) must be positive")
    return np.stack([mean, np.sqrt(shifted), scale, bias]).astype(np.float32)


_LSTM_TENSOR = re.compile(r"(weight_ih|weight_hh|bias_ih|bias_hh)_l(\d+)$")


def resolve_lstm(spec: ActorSpec, weights: dict[str, np.ndarray], n_obs: int,
                 where: str) -> list[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]] | None:
    """The recurrent actor's LSTM layers ``(W_ih, W_hh, b_ih, b_hh)`` as float32 arrays (None without an LSTM).

    A ``torch.nn.LSTM`` of one direction, with biases and without projection: layer ``l`` has
    ``<prefix>.weight_ih_l<l>`` (4H, input), ``weight_hh_l<l>`` (4H, H), ``bias_ih_l<l>`` and ``bias_hh_l<l>``
    (4H), its gates in torch's order (input, forget, cell, output); the first layer's input is the
    observation (``n_obs`` entries), each further one's the layer below's hidden state.

    Raises
    ------
    ModelFileError
        No tensor of the prefix, one the layout does not have (a reverse direction, a projection), a
        missing one, or a shape that does not chain.
    """
    if spec.lstm is None:
        return None
    prefix = spec.lstm + "."
    found: dict[int, dict[str, np.ndarray]] = {}
    for name, value in weights.items():
        if not name.startswith(prefix):
            continue
        m = _LSTM_TENSOR.fullmatch(name[len(prefix):])
        if m is None:
            raise ModelFileError(f"{where}: tensor {name!r}: the rebuilt LSTM supports one direction with biases "
                                 "and no projection (weight_ih_l<k>, weight_hh_l<k>, bias_ih_l<k>, bias_hh_l<k>)")
        found.setdefault(int(m.group(2)), {})[m.group(1)] = value
    if not found:
        raise ModelFileError(f"{where}: the actor's LSTM needs tensors {spec.lstm}.weight_ih_l0, ..., which the "
                             "weights lack")
    layers = []
    width = n_obs
    hidden = None
    for k in range(max(found) + 1):
        parts = found.get(k, {})
        for part in ("weight_ih", "weight_hh", "bias_ih", "bias_hh"):
            if part not in parts:
                raise ModelFileError(f"{where}: the actor's LSTM needs tensor {spec.lstm}.{part}_l{k}, which the "
                                     "weights lack")
        w_ih, w_hh, b_ih, b_hh = (parts[p] for p in ("weight_ih", "weight_hh", "bias_ih", "bias_hh"))
        hidden = w_hh.shape[1] if w_hh.ndim == 2 else -1
        expected = {"weight_ih": (4 * hidden, width), "weight_hh": (4 * hidden, hidden), "bias_ih": (4 * hidden,),
                    "bias_hh": (4 * hidden,)}
        for part, shape in expected.items():
            if hidden < 1 or parts[part].shape != shape or parts[part].dtype.kind != "f":
                raise ModelFileError(f"{where}: {spec.lstm}.{part}_l{k} has dtype {parts[part].dtype} and shape "
                                     f"{parts[part].shape}; a float array of shape {shape} expected")
        layers.append(tuple(a.astype(np.float32).copy() for a in (w_ih, w_hh, b_ih, b_hh)))
        width = hidden
    return layers  # type: ignore[return-value]


def write_model_directory(directory: Path, weights: dict[str, Any], normalization: dict[str, Any] | None,
                          metadata: dict[str, Any]) -> None:
    """Write ``policy.pth``, ``normalization.npz`` and ``metadata.json`` into ``directory`` (each atomically).

    ``weights`` maps tensor names to torch tensors or arrays; ``normalization`` has the keys
    :func:`read_normalization` returns (``count`` too, optionally). A whole directory that appears at
    once is the caller's (:func:`ddhls_gym.atomic.staging_directory`).
    """
    import torch

    directory.mkdir(parents=True, exist_ok=True)
    tensors = {k: (v.detach().cpu() if isinstance(v, torch.Tensor) else torch.as_tensor(np.asarray(v)))
               for k, v in weights.items()}
    write_with(directory / "policy.pth", lambda fh: torch.save(tensors, fh))
    if normalization is not None:
        write_with(directory / "normalization.npz", lambda fh: np.savez(fh, **normalization))
    write_json(directory / "metadata.json", metadata)


def export_sb3_model(model: Any, directory: str | Path, metadata: dict[str, Any], vecnormalize: Any = None) -> Path:
    """Write an sb3 model (and its ``VecNormalize`` statistics) as a safe model directory.

    ``metadata`` needs at least ``env_id``, ``observation_names``, ``action_dim``, ``algo`` and
    ``env_kwargs`` (``docs/trust.md``); ``format`` is filled in. The actor of the known sb3 layouts is
    found by tensor name on load; for another network, put an ``actor`` block in ``metadata``. An actor
    with BatchRenorm layers (CrossQ), whose ``eps`` is no tensor, gets an ``actor`` block written from its
    modules when ``metadata`` has none.
    """
    directory = Path(directory)
    metadata = dict(metadata)
    if "actor" not in metadata:
        block = _renorm_actor_block(model)
        if block is not None:
            metadata["actor"] = block
    normalization = None
    if vecnormalize is not None:
        rms = vecnormalize.obs_rms
        normalization = {"mean": rms.mean, "var": rms.var, "count": np.float64(rms.count),
                         "clip_obs": np.float64(vecnormalize.clip_obs), "epsilon": np.float64(vecnormalize.epsilon),
                         "norm_obs": np.bool_(vecnormalize.norm_obs)}
    write_model_directory(directory, model.policy.state_dict(), normalization,
                          {"format": METADATA_FORMAT, **metadata})
    return directory


def _renorm_actor_block(model: Any) -> dict[str, Any] | None:
    """The ``actor`` block of an sb3-contrib actor ``latent_pi`` → ``mu`` with BatchRenorm layers, from its modules.

    None when the policy's actor has no BatchRenorm layer or a module the block cannot state.
    """
    actor = getattr(getattr(model, "policy", None), "actor", None)
    latent, mu = getattr(actor, "latent_pi", None), getattr(actor, "mu", None)
    if latent is None or mu is None or not hasattr(latent, "named_children"):
        return None
    layers: list[Layer] = []
    for index, module in latent.named_children():
        kind = type(module).__name__
        at = f"actor.latent_pi.{index}"
        if kind == "Linear":
            layers.append(("linear", f"{at}.weight", f"{at}.bias"))
        elif kind in ("ReLU", "Tanh"):
            layers.append((kind.lower(), None, None))
        elif kind in ("BatchRenorm", "BatchRenorm1d") and getattr(module, "affine", False):
            layers.append(("batch_renorm", tuple(f"{at}.{t}" for t in BATCH_RENORM_TENSORS), float(module.eps)))
        else:
            return None
    if not any(k == "batch_renorm" for k, _, _ in layers) or type(mu).__name__ != "Linear":
        return None
    spec = ActorSpec([*layers, ("linear", "actor.mu.weight", "actor.mu.bias"), ("tanh", None, None)],
                     squash_output=True)
    return spec.to_json_dict()


def load_sb3_model(directory: str | Path, *, trust_pickled_code: bool = False, device: str = "cpu") -> Any:
    """sb3's own model object from ``directory/model.zip``: this runs the pickled code in the archive.

    sb3's ``load`` unpickles the archive's ``data`` entry (spaces, schedules, classes) with cloudpickle,
    so a planted archive runs whatever it carries. Call this only on a model you trained yourself or
    otherwise trust, with ``trust_pickled_code=True``; evaluation never needs it
    (:class:`~ddhls_gym.agents.policy.ResidualPolicy` loads weights and metadata alone).
    """
    if trust_pickled_code is not True:
        raise ModelFileError(f"{directory}: loading model.zip runs pickled code from the file; pass "
                             "trust_pickled_code=True only for a model you trust (evaluation does not need it)")
    from ddhls_gym.agents.algorithms import ALGORITHM_CLASSES
    from ddhls_gym.agents.config import CONTRIB_ALGOS

    directory = Path(directory)
    meta = read_metadata(directory)
    algo = meta.get("algo")
    if isinstance(algo, str) and algo in CONTRIB_ALGOS and algo not in ALGORITHM_CLASSES:
        raise ModelFileError(f"{directory / 'metadata.json'}: algo {algo!r} needs sb3-contrib to load model.zip "
                             "(pip install sb3-contrib); ResidualPolicy.load needs only the weights")
    if algo not in ALGORITHM_CLASSES:
        raise ModelFileError(f"{directory / 'metadata.json'}: unknown algo {algo!r}")
    archive = directory / "model.zip"
    if not archive.is_file():
        raise ModelFileError(f"{directory}: no model.zip")
    algorithm = ALGORITHM_CLASSES[algo]
    return algorithm.load(archive, device=device)
