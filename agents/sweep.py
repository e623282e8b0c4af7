"""Benchmark sweeps (``ddhls-gym sweep``): a grid of residual trainings, each evaluated, one report.

A sweep YAML names the grid::

    name: tiny                  # letters, digits, '.', '_', '-' (it names Ray Tune's records)
    algos: [ppo, sac]
    seeds: [0, 1]
    timesteps: 4000
    suites: [micro-step]
    eval_seeds: [0]
    grid:                       # optional: dotted config keys -> values, per algorithm (full product)
      ppo: {hyperparams.learning_rate: [3.0e-4, 1.0e-3]}
    overrides:                  # optional: fixed dotted keys per algorithm
      sac: {hyperparams.learning_starts: 500}
    configs: {}                 # optional: algorithm -> YAML config replacing the shipped one
                                # (a relative path is relative to the working directory)

Every trial's full config (the base config with its overrides and grid point) is validated when the
sweep file is loaded, so a bad value is a :class:`~ddhls_gym.errors.ConfigError` before any training.

Each trial (algorithm × grid point × seed) trains one policy (:func:`ddhls_gym.agents.train.train`) into
``OUT/trials/<name>/`` and evaluates its best model on the suites; it writes ``evaluation.json``
(the records and traces, :class:`TrialEvaluation`) and ``result.json``, or ``error.json`` if it
raised. Every file is written atomically (:mod:`ddhls_gym.atomic`). A trial's name is built from its
algorithm, a slug of its grid values (``[A-Za-z0-9._=-]``, bounded length) with a hash of the exact
values, and its seed, e.g. ``ppo_learning_rate=0.001_ed83702b24_seed0``; no grid value can place a
file outside ``OUT``. Finished trials are never re-run by ``--resume``; a trial whose
``evaluation.json`` is missing or unreadable runs again (an ``evaluation.pkl`` of an earlier format is
never opened). Backends:

- ``local`` (default): a process pool on this machine, nothing extra installed;
- ``ray``: Ray Tune, one trial per grid point with ``{"cpu": 1}``; ``--address`` connects to an
  existing cluster (``ray start --head`` ...), otherwise a local Ray starts; Tune keeps its own
  records (results, errors) in ``OUT/ray/<name>``. The trial function is the same, so identical
  seeds give identical evaluation numbers on both backends.

The report (``results.json``, ``results.md``, plots in ``OUT``) is ``compare``'s, with AACA and PID
evaluated once on the same suites and seeds.
"""

from __future__ import annotations

import copy
import dataclasses
import hashlib
import itertools
import json
import logging
import math
import re
import traceback
from collections.abc import Mapping
from dataclasses import dataclass, field
from functools import partial
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from ddhls_gym.agents.config import (
    ALGOS,
    config_from_mapping,
    default_config_path,
    read_yaml,
    set_dotted,
    show_value,
)
from ddhls_gym.atomic import write_json, write_text
from ddhls_gym.envs.residual.base import base_controller_names
from ddhls_gym.errors import ConfigError
from ddhls_gym.workers import map_in_workers

__all__ = ["EVALUATION_FILE", "EVALUATION_FORMAT", "SweepConfig", "Trial", "TrialEvaluation", "load_sweep",
           "run_sweep", "run_trial", "trial_name"]

_LOG = logging.getLogger(__name__)

_KEYS = {"name", "algos", "seeds", "timesteps", "suites", "eval_seeds", "grid", "overrides", "configs", "workers"}

#: A trial's evaluation (records and traces) in its directory.
EVALUATION_FILE = "evaluation.json"
#: The ``format`` entry of :data:`EVALUATION_FILE`.
EVALUATION_FORMAT = "ddhls-gym sweep evaluation 1"
#: The file name of the earlier, pickled evaluation; never opened.
_LEGACY_EVALUATION = "evaluation.pkl"
#: The largest evaluation file read back (the traces of three cases are a few MiB).
_MAX_EVALUATION_BYTES = 256 * 2**20
_MAX_TRIALS = 10_000
_MAX_TIMESTEPS = 10**10
_SEED_LIMIT = 2**32
_SWEEP_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9._-]{0,63}")
_TRIAL_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9._=-]{0,199}")
_UNSAFE = re.compile(r"[^A-Za-z0-9._=-]+")
_ARRAY_DTYPES = ("float64", "float32", "int64", "int32", "bool")


def _slug(text: str, limit: int) -> str:
    """``text`` reduced to ``[A-Za-z0-9._=-]``: other runs become ``-``, dot runs one dot, no leading dot or dash."""
    slug = re.sub(r"\.{2,}", ".", _UNSAFE.sub("-", text)).strip(".-")[:limit].rstrip(".-")
    return slug or "x"


def _canonical(value: Any) -> str:
    """The exact value as text: JSON with sorted keys (``1``, ``1.0``, ``"1"`` and ``true`` all differ)."""
    return json.dumps(value, sort_keys=True, separators=(",", ":"), ensure_ascii=True, default=repr)


def trial_name(algo: str, point: list[tuple[str, Any]], seed: int) -> str:
    """The directory name of a trial: ``<algo>[_<key>=<value>...]_<hash>_seed<k>`` (``<algo>_seed<k>`` without a grid).

    ``key`` is the last part of each dotted grid key, ``value`` a slug of the value (at most 32
    characters; the whole tag at most 96), ``hash`` the first 10 hex digits of the SHA-256 of the exact
    grid keys and values, so that two distinct grid points never share a name. Only
    ``[A-Za-z0-9._=-]`` occur, and the name never starts with a dot.

    Parameters
    ----------
    algo : str
        One of :data:`~ddhls_gym.agents.config.ALGOS`.
    point : list of (str, object)
        The grid point: dotted key and value, in the grid's order.
    seed : int
        The training seed.
    """
    if not point:
        return f"{_slug(algo, 16)}_seed{int(seed)}"
    tag = "_".join(f"{_slug(key.split('.')[-1], 24)}={_slug(v if isinstance(v, str) else _canonical(v), 32)}"
                   for key, v in point)[:96].rstrip("._=-")
    digest = hashlib.sha256(_canonical([[k, v] for k, v in point]).encode("ascii")).hexdigest()[:10]
    return f"{_slug(algo, 16)}_{tag}_{digest}_seed{int(seed)}"


@dataclass(frozen=True)
class Trial:
    """One grid point: algorithm, seed and config overrides; ``name`` is its directory under ``OUT/trials``."""

    name: str
    algo: str
    seed: int
    overrides: dict[str, Any]
    timesteps: int
    config_path: str | None = None


@dataclass(frozen=True)
class SweepConfig:
    """A validated sweep file."""

    name: str
    algos: list[str]
    seeds: list[int]
    timesteps: int
    suites: list[str]
    eval_seeds: list[int] = field(default_factory=lambda: [0])
    grid: dict[str, dict[str, list[Any]]] = field(default_factory=dict)
    overrides: dict[str, dict[str, Any]] = field(default_factory=dict)
    configs: dict[str, str] = field(default_factory=dict)
    workers: int | None = None

    def points(self, algo: str) -> list[list[tuple[str, Any]]]:
        """The grid points of ``algo`` (each a list of dotted key and value), in a fixed order."""
        grid = self.grid.get(algo, {})
        return [list(zip(grid, values, strict=True)) for values in itertools.product(*grid.values())]

    def trials(self) -> list[Trial]:
        """Every (algorithm, grid point, seed), in a fixed order."""
        out = []
        for algo in self.algos:
            for point in self.points(algo):
                overrides = {**self.overrides.get(algo, {}), **dict(point)}
                for seed in self.seeds:
                    out.append(Trial(trial_name(algo, point, seed), algo, seed, overrides, self.timesteps,
                                     self.configs.get(algo)))
        return out


def _seed_list(source: str, key: str, value: Any) -> list[int]:
    """A non-empty list of distinct seeds in ``[0, 2**32)``."""
    ok = (isinstance(value, list) and value and all(isinstance(v, int) and not isinstance(v, bool)
                                                    and 0 <= v < _SEED_LIMIT for v in value)
          and len(set(value)) == len(value))
    if not ok:
        raise ConfigError(f"{source}: {key} = {show_value(value)}: must be a non-empty list of distinct integers "
                          "in [0, 2**32)")
    return list(value)


def _by_algo(source: str, key: str, value: Any, algos: list[str]) -> dict[str, Any]:
    """``grid``/``overrides``/``configs``: a mapping keyed by algorithms of the sweep."""
    if value is None:
        return {}
    if not isinstance(value, Mapping):
        raise ConfigError(f"{source}: {key} = {show_value(value)}: expected a mapping keyed by algorithm "
                          f"({list(ALGOS)})")
    for algo in value:
        if algo not in ALGOS:
            raise ConfigError(f"{source}: {key}.{algo}: unknown algorithm; expected one of {list(ALGOS)}")
        if algo not in algos:
            _LOG.warning("sweep: %s: %s.%s: %s is not in algos %s; not used", source, key, algo, algo, algos)
    return dict(value)


def _dotted_mapping(source: str, key: str, value: Any) -> dict[str, Any]:
    """A mapping of dotted config keys (non-empty names joined by dots) to values."""
    if not isinstance(value, Mapping):
        raise ConfigError(f"{source}: {key} = {show_value(value)}: expected a mapping of dotted config keys to "
                          "values")
    for dotted in value:
        if not dotted or any(not part for part in dotted.split(".")):
            raise ConfigError(f"{source}: {key}: {show_value(dotted)} is not a dotted config key")
    return dict(value)


def _grid(source: str, algo: str, value: Any) -> dict[str, list[Any]]:
    grid = _dotted_mapping(source, f"grid.{algo}", value)
    for dotted, values in grid.items():
        if not isinstance(values, list) or not values:
            raise ConfigError(f"{source}: grid.{algo}.{dotted} = {show_value(values)}: expected a non-empty list "
                              "of values")
        seen: dict[str, int] = {}
        for i, v in enumerate(values):
            text = _canonical(v)
            if text in seen:
                raise ConfigError(f"{source}: grid.{algo}.{dotted}[{i}] = {show_value(v)}: repeats entry "
                                  f"[{seen[text]}]")
            seen[text] = i
    return grid


def _validate_trial_configs(src: str, config: SweepConfig) -> None:
    """Build and validate the config of every (algorithm, grid point) before any trial runs."""
    for algo in config.algos:
        path = config.configs.get(algo)
        base_source = path if path else str(default_config_path(algo))
        base = read_yaml(path if path else default_config_path(algo))
        for point in config.points(algo):
            data = copy.deepcopy(base)
            name = trial_name(algo, point, config.seeds[0]).rsplit("_seed", 1)[0]
            try:
                if not isinstance(data, dict):
                    raise ConfigError(f"{base_source}: expected a mapping at the top level")
                for dotted, value in {**config.overrides.get(algo, {}), **dict(point)}.items():
                    set_dotted(data, dotted, copy.deepcopy(value))
                parsed = config_from_mapping(data, base_source)
            except ConfigError as exc:
                raise ConfigError(f"{src}: trial {name}: {exc}") from None
            if parsed.algo != algo:
                raise ConfigError(f"{src}: configs.{algo} = {show_value(path)}: the file's algo is {parsed.algo!r}")


def load_sweep(path: str | Path) -> SweepConfig:
    """Read and validate a sweep YAML, and the config of every trial it makes.

    Parameters
    ----------
    path : path
        The sweep file.

    Returns
    -------
    SweepConfig
        The validated sweep.

    Raises
    ------
    ConfigError
        Naming the file, the key and the value: an unreadable or malformed file, an unknown or
        missing key, a bad value, or a trial whose config (base config, overrides and grid point)
        does not validate.
    """
    from ddhls_gym.task.suites import SUITES

    path = Path(path)
    data = read_yaml(path)
    src = str(path)
    if data is None:
        raise ConfigError(f"{src}: empty; expected a mapping with the keys name, algos, seeds, timesteps, suites")
    if not isinstance(data, Mapping):
        raise ConfigError(f"{src}: expected a mapping at the top level")
    unknown = sorted(set(data) - _KEYS)
    if unknown:
        raise ConfigError(f"{src}: unknown key(s) {show_value(unknown, 200)}; allowed: {sorted(_KEYS)}")
    for key in ("name", "algos", "seeds", "timesteps", "suites"):
        if key not in data:
            raise ConfigError(f"{src}: missing key {key!r}")
    name = data["name"]
    if not isinstance(name, str) or not _SWEEP_NAME.fullmatch(name):
        raise ConfigError(f"{src}: name = {show_value(name)}: must be 1-64 letters, digits, '.', '_' or '-', "
                          "starting with a letter or digit")
    algos = data["algos"]
    if (not isinstance(algos, list) or not algos or any(not isinstance(a, str) or a not in ALGOS for a in algos)
            or len(set(algos)) != len(algos)):
        raise ConfigError(f"{src}: algos = {show_value(algos)}: a non-empty list of distinct algorithms of "
                          f"{list(ALGOS)}")
    timesteps = data["timesteps"]
    if isinstance(timesteps, bool) or not isinstance(timesteps, int) or not 1 <= timesteps <= _MAX_TIMESTEPS:
        raise ConfigError(f"{src}: timesteps = {show_value(timesteps)}: must be an integer in [1, {_MAX_TIMESTEPS}]")
    suites = data["suites"]
    if (not isinstance(suites, list) or not suites or any(not isinstance(s, str) or s not in SUITES for s in suites)
            or len(set(suites)) != len(suites)):
        raise ConfigError(f"{src}: suites = {show_value(suites)}: a non-empty list of distinct suites of "
                          f"{sorted(SUITES)}")
    seeds = _seed_list(src, "seeds", data["seeds"])
    eval_seeds = _seed_list(src, "eval_seeds", data.get("eval_seeds", [0]))
    grid = {a: _grid(src, a, v) for a, v in _by_algo(src, "grid", data.get("grid"), algos).items()}
    overrides = {a: _dotted_mapping(src, f"overrides.{a}", v)
                 for a, v in _by_algo(src, "overrides", data.get("overrides"), algos).items()}
    for algo, fixed in overrides.items():
        both = sorted(set(fixed) & set(grid.get(algo, {})))
        if both:
            raise ConfigError(f"{src}: overrides.{algo} and grid.{algo} both set {both}; set each key in one")
    configs = _by_algo(src, "configs", data.get("configs"), algos)
    for algo, config_path in configs.items():
        if not isinstance(config_path, str) or not config_path:
            raise ConfigError(f"{src}: configs.{algo} = {show_value(config_path)}: must be the path of a YAML "
                              "config")
    workers = data.get("workers")
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int)
                                or not 1 <= workers <= 1024):
        raise ConfigError(f"{src}: workers = {show_value(workers)}: must be an integer in [1, 1024]")
    count = sum(math.prod(len(v) for v in grid.get(a, {}).values()) for a in algos) * len(seeds)
    if count > _MAX_TRIALS:
        raise ConfigError(f"{src}: grid: {count} trials; a sweep has at most {_MAX_TRIALS}")
    config = SweepConfig(name=name, algos=list(algos), seeds=seeds, timesteps=timesteps, suites=list(suites),
                         eval_seeds=eval_seeds, grid=grid, overrides=overrides, configs=dict(configs),
                         workers=workers)
    names = [t.name for t in config.trials()]
    if len(set(names)) != len(names):  # pragma: no cover - distinct values have distinct hashes
        raise ConfigError(f"{src}: two trials share a name; change a grid value")
    _validate_trial_configs(src, config)
    return config


def _array_to_json(value: Any) -> dict[str, Any]:
    array = np.asarray(value)
    if array.dtype.name not in _ARRAY_DTYPES:
        raise ConfigError(f"an array of dtype {array.dtype.name}: the evaluation file stores {list(_ARRAY_DTYPES)}")
    return {"dtype": array.dtype.name, "shape": list(array.shape), "data": array.ravel().tolist()}


def _array_from_json(data: Any, where: str) -> np.ndarray:
    if not isinstance(data, Mapping) or set(data) != {"dtype", "shape", "data"}:
        raise ConfigError(f"{where}: expected {{dtype, shape, data}}")
    dtype, shape, values = data["dtype"], data["shape"], data["data"]
    if dtype not in _ARRAY_DTYPES:
        raise ConfigError(f"{where}.dtype = {show_value(dtype)}: must be one of {list(_ARRAY_DTYPES)}")
    if (not isinstance(shape, list) or len(shape) > 4
            or not all(isinstance(n, int) and not isinstance(n, bool) and 0 <= n <= 10**8 for n in shape)):
        raise ConfigError(f"{where}.shape = {show_value(shape)}: must be a list of at most 4 sizes")
    numeric = (bool,) if dtype == "bool" else (int,) if dtype.startswith("int") else (int, float)
    if (not isinstance(values, list) or len(values) != math.prod(shape)
            or not all(isinstance(v, numeric) and (dtype == "bool" or not isinstance(v, bool)) for v in values)):
        raise ConfigError(f"{where}.data: must be {math.prod(shape)} values of dtype {dtype}")
    try:
        return np.asarray(values, dtype=dtype).reshape(shape)
    except (OverflowError, ValueError) as exc:
        raise ConfigError(f"{where}.data: {exc}") from None


def _plain(value: Any, where: str) -> Any:
    """``value`` as JSON data (numpy scalars to Python numbers); anything else is a `ConfigError`."""
    if isinstance(value, np.generic):
        value = value.item()
    if value is None or isinstance(value, (bool, int, float, str)):
        return value
    if isinstance(value, (list, tuple)):
        return [_plain(v, f"{where}[{i}]") for i, v in enumerate(value)]
    if isinstance(value, Mapping) and all(isinstance(k, str) for k in value):
        return {k: _plain(v, f"{where}.{k}") for k, v in value.items()}
    raise ConfigError(f"{where} = {show_value(value)}: not JSON data")


def _number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


@dataclass(frozen=True)
class TrialEvaluation:
    """A trial's evaluation: what :func:`ddhls_gym.agents.compare.evaluate_controller` returns, as JSON.

    ``meta["path"]`` (the evaluated model directory) is stored relative to the trial directory, so
    that a sweep's output directory can be moved and resumed; :meth:`from_json` resolves it again
    and refuses a path outside the trial directory.
    """

    label: str
    kind: str
    meta: dict[str, Any]
    records: list[dict[str, Any]]
    traces: dict[str, tuple[np.ndarray, np.ndarray, np.ndarray]]

    @classmethod
    def from_evaluation(cls, evaluation: Mapping[str, Any]) -> TrialEvaluation:
        """From the mapping of ``evaluate_controller`` (``label``, ``kind``, ``meta``, ``records``, ``traces``)."""
        traces = {str(case): tuple(np.asarray(a) for a in arrays) for case, arrays in evaluation["traces"].items()}
        return cls(label=str(evaluation["label"]), kind=str(evaluation["kind"]),
                   meta=_plain(dict(evaluation["meta"]), "meta"),
                   records=_plain(list(evaluation["records"]), "records"), traces=traces)  # type: ignore[arg-type]

    def to_evaluation(self) -> dict[str, Any]:
        """The mapping ``compare.write_report`` takes (fresh copies)."""
        return {"label": self.label, "kind": self.kind, "meta": copy.deepcopy(self.meta),
                "records": copy.deepcopy(self.records),
                "traces": {c: tuple(a.copy() for a in arrays) for c, arrays in self.traces.items()}}

    def to_json_dict(self, directory: str | Path | None = None) -> dict[str, Any]:
        """JSON data; with ``directory``, ``meta.path`` is written relative to it (it must lie inside)."""
        meta = copy.deepcopy(self.meta)
        if directory is not None and isinstance(meta.get("path"), str):
            model, base = Path(meta["path"]).resolve(), Path(directory).resolve()
            if not model.is_relative_to(base):
                raise ConfigError(f"meta.path = {show_value(meta['path'])}: not inside {base}")
            meta["path"] = model.relative_to(base).as_posix()
        return {"format": EVALUATION_FORMAT, "label": self.label, "kind": self.kind, "meta": meta,
                "records": copy.deepcopy(self.records),
                "traces": {case: [_array_to_json(a) for a in arrays] for case, arrays in self.traces.items()}}

    @classmethod
    def from_json(cls, data: Any, directory: str | Path | None = None, source: str = "evaluation") -> TrialEvaluation:
        """Rebuild from :meth:`to_json_dict` output, checking every entry the report uses.

        Parameters
        ----------
        data : object
            Parsed JSON.
        directory : path, optional
            The trial directory ``meta.path`` is relative to; it must stay inside it.
        source : str
            How messages name the file.

        Raises
        ------
        ConfigError
            A missing or malformed entry, another format, or a model path outside ``directory``.
        """
        if not isinstance(data, Mapping):
            raise ConfigError(f"{source}: expected a JSON object")
        if data.get("format") != EVALUATION_FORMAT:
            raise ConfigError(f"{source}: format = {show_value(data.get('format'))}: expected {EVALUATION_FORMAT!r}")
        missing = sorted({"label", "kind", "meta", "records", "traces"} - set(data))
        if missing:
            raise ConfigError(f"{source}: missing {missing}")
        label, kind, meta, records, traces = (data[k] for k in ("label", "kind", "meta", "records", "traces"))
        if not isinstance(label, str) or kind != "residual":
            raise ConfigError(f"{source}: label and kind must be a string and 'residual'")
        if not (isinstance(meta, Mapping) and isinstance(meta.get("path"), str) and isinstance(meta.get("algo"), str)
                and isinstance(meta.get("group", ""), str) and meta.get("base", "aaca") in base_controller_names()):
            raise ConfigError(f"{source}: meta: needs path and algo (strings), group a string, base a registered "
                              f"controller {base_controller_names()}")
        meta = dict(meta)
        if directory is not None:
            base = Path(directory).resolve()
            model = (base / meta["path"]).resolve()
            if Path(meta["path"]).is_absolute() or not model.is_relative_to(base):
                raise ConfigError(f"{source}: meta.path = {show_value(meta['path'])}: must lie inside {base}")
            meta["path"] = str(model)
        if not isinstance(records, list) or not records:
            raise ConfigError(f"{source}: records: expected a non-empty list")
        for i, r in enumerate(records):
            if not (isinstance(r, Mapping) and isinstance(r.get("case"), str) and isinstance(r.get("seed"), int)
                    and not isinstance(r.get("seed"), bool)
                    and all(_number(r.get(k)) for k in ("rms_error_nm", "max_abs_error_nm"))):
                raise ConfigError(f"{source}: records[{i}]: needs case, seed, rms_error_nm and max_abs_error_nm")
        if not isinstance(traces, Mapping):
            raise ConfigError(f"{source}: traces: expected a mapping of case to three arrays")
        arrays = {}
        for case, entry in traces.items():
            if not isinstance(entry, list) or len(entry) != 3:
                raise ConfigError(f"{source}: traces.{case}: expected three arrays (time, reference, error)")
            arrays[case] = tuple(_array_from_json(a, f"{source}: traces.{case}[{i}]") for i, a in enumerate(entry))
        return cls(label=label, kind=kind, meta=meta, records=[dict(r) for r in records],
                   traces=arrays)  # type: ignore[arg-type]

    def write(self, path: str | Path) -> None:
        """Write :meth:`to_json_dict` (``meta.path`` relative to the file's directory) atomically."""
        path = Path(path)
        write_json(path, self.to_json_dict(path.parent), indent=1)

    @classmethod
    def read(cls, path: str | Path) -> TrialEvaluation:
        """Read a file :meth:`write` wrote; a missing, oversized or malformed file is a `ConfigError` naming it."""
        path = Path(path)
        try:
            if path.stat().st_size > _MAX_EVALUATION_BYTES:
                raise ConfigError(f"{path}: larger than {_MAX_EVALUATION_BYTES // 2**20} MiB")
            data = json.loads(path.read_text(encoding="utf-8"))
        except OSError as exc:
            raise ConfigError(f"{path}: cannot read ({exc.strerror or exc})") from None
        except UnicodeDecodeError:
            raise ConfigError(f"{path}: not UTF-8 text") from None
        except (ValueError, RecursionError) as exc:  # JSONDecodeError is a ValueError
            raise ConfigError(f"{path}: not valid JSON ({' '.join(str(exc).split())[:120]})") from None
        return cls.from_json(data, path.parent, str(path))


def _trial_directory(out: str | Path, name: str) -> Path:
    """``OUT/trials/<name>``, checked to be a safe name that stays inside ``OUT/trials``."""
    trials = Path(out) / "trials"
    if not isinstance(name, str) or not _TRIAL_NAME.fullmatch(name):
        raise ConfigError(f"trial name {show_value(name)}: must be a name of [A-Za-z0-9._=-] (see trial_name)")
    directory = trials / name
    if not directory.resolve().is_relative_to(trials.resolve()):  # pragma: no cover - excluded by the pattern
        raise ConfigError(f"trial name {name!r}: leaves {trials}")
    return directory


def run_trial(trial: Trial, out: str | Path, suites: list[str], eval_seeds: list[int]) -> dict[str, Any]:
    """Train and evaluate one trial; write ``result.json`` and ``evaluation.json`` (or ``error.json``).

    Every file is written atomically; the outputs of an earlier run of the trial are removed first.

    Raises whatever training or evaluation raised, after recording it.
    """
    from ddhls_gym.agents.compare import evaluate_controller
    from ddhls_gym.task.suites import list_cases

    directory = _trial_directory(out, trial.name)
    directory.mkdir(parents=True, exist_ok=True)
    for stale in ("error.json", "result.json", EVALUATION_FILE, _LEGACY_EVALUATION):
        (directory / stale).unlink(missing_ok=True)
    try:
        source = Path(trial.config_path) if trial.config_path else default_config_path(trial.algo)
        config = read_yaml(source)
        for key, value in trial.overrides.items():
            set_dotted(config, key, copy.deepcopy(value))
        write_text(directory / "config.yaml", yaml.safe_dump(config))
        best = train_trial(trial, directory)
        cases = [c.name for s in suites for c in list_cases(s)]
        evaluation = evaluate_controller("residual", str(best), cases, list(eval_seeds))
        evaluation["label"] = trial.name
        TrialEvaluation.from_evaluation(evaluation).write(directory / EVALUATION_FILE)
    except Exception as exc:
        write_json(directory / "error.json", {"trial": trial.name, "error": repr(exc),
                                              "traceback": traceback.format_exc()})
        raise
    rms = [r["rms_error_nm"] for r in evaluation["records"]]
    summary = {"trial": trial.name, "algo": trial.algo, "seed": trial.seed, "overrides": trial.overrides,
               "model": str(best), "mean_rms_error_nm": sum(rms) / len(rms),
               "cases": _plain(evaluation["records"], "records")}
    write_json(directory / "result.json", summary)
    return summary


def train_trial(trial: Trial, directory: Path) -> Path:
    """Train the trial's policy from its written config; return the best model's directory."""
    from ddhls_gym.agents.train import train

    return train(trial.algo, trial.timesteps, trial.seed, directory, directory / "config.yaml", progress=False,
                 command=f"ddhls-gym sweep (trial {trial.name})")


def _local_job(args: tuple[Trial, str, list[str], list[int]]) -> dict[str, Any]:
    trial, out, suites, eval_seeds = args
    try:
        return run_trial(trial, out, suites, eval_seeds)
    except Exception as exc:
        return {"trial": trial.name, "error": repr(exc)}


def _ray_backend(config: SweepConfig, trials: list[Trial], out: Path, address: str | None) -> list[dict[str, Any]]:
    import ray
    from ray import tune

    by_name = {t.name: t for t in trials}
    if not ray.is_initialized():
        ray.init(address=address, include_dashboard=False, log_to_driver=False,
                 **({} if address else {"num_cpus": config.workers or 2}))

    root = str(out.resolve())  # Tune runs each trial in a working directory of its own

    def trainable(space: dict[str, Any]) -> None:
        summary = run_trial(by_name[space["trial"]], root, config.suites, config.eval_seeds)
        tune.report({"mean_rms_error_nm": summary["mean_rms_error_nm"]},
                    checkpoint=tune.Checkpoint.from_directory(summary["model"]))  # Tune keeps a copy

    tuner = tune.Tuner(tune.with_resources(trainable, {"cpu": 1}),
                       param_space={"trial": tune.grid_search(sorted(by_name))},
                       run_config=tune.RunConfig(name=config.name, storage_path=str(out.resolve() / "ray"),
                                                 failure_config=tune.FailureConfig(max_failures=0), verbose=0))
    grid = tuner.fit()
    rows = []
    for res in grid:
        name = res.config["trial"] if res.config else "?"
        rows.append({"trial": name, "error": repr(res.error)} if res.error is not None else {"trial": name})
    return rows


def _finished(trial: Trial, out: Path, expected: set[tuple[str, int]], resuming: bool) -> TrialEvaluation | None:
    """The trial's evaluation if its directory holds a complete, readable result; else None (it runs again).

    Only JSON is read: ``evaluation.json`` (checked entry by entry, its records exactly the sweep's
    cases and seeds) and ``result.json``. An ``evaluation.pkl`` of an earlier format is never opened.
    """
    directory = _trial_directory(out, trial.name)
    legacy = (directory / _LEGACY_EVALUATION).exists()
    if not (directory / EVALUATION_FILE).exists() and not (directory / "result.json").exists():
        if legacy and resuming:
            _LOG.warning("sweep: trial %s: %s is a pickle, a format no longer read; running the trial again",
                         trial.name, _LEGACY_EVALUATION)
        return None
    try:
        if not (directory / EVALUATION_FILE).exists():
            raise ConfigError(f"{directory / EVALUATION_FILE}: missing"
                              + (f" ({_LEGACY_EVALUATION}, a pickle, is no longer read)" if legacy else ""))
        evaluation = TrialEvaluation.read(directory / EVALUATION_FILE)
        result_path = directory / "result.json"
        try:
            result = json.loads(result_path.read_text(encoding="utf-8"))
        except (OSError, UnicodeDecodeError, ValueError, RecursionError):
            raise ConfigError(f"{result_path}: missing or not valid JSON") from None
        if not isinstance(result, Mapping) or result.get("trial") != trial.name:
            raise ConfigError(f"{result_path}: not the result of trial {trial.name}")
        if evaluation.label != trial.name:
            raise ConfigError(f"{directory / EVALUATION_FILE}: label {show_value(evaluation.label)}, not "
                              f"{trial.name}")
        got = [(r["case"], r["seed"]) for r in evaluation.records]
        if len(got) != len(expected) or set(got) != expected:
            raise ConfigError(f"{directory / EVALUATION_FILE}: its records are not the sweep's cases and seeds")
    except ConfigError as exc:
        if resuming:
            _LOG.warning("sweep: trial %s: %s; running the trial again", trial.name, exc)
        else:
            raise
        return None
    return evaluation


def run_sweep(config: SweepConfig, out: str | Path, backend: str = "local", address: str | None = None,
              resume: bool = False, progress: bool = True) -> dict[str, Any]:
    """Run the missing trials of the sweep on ``backend``, then write the ``compare``-style report.

    Parameters
    ----------
    config : SweepConfig
        The sweep (:func:`load_sweep`).
    out : path
        Output directory; a relative path (and each relative ``configs`` path) is taken relative to
        the caller's working directory on both backends.
    backend : {"local", "ray"}
    address : str, optional
        Ray cluster address (``ray`` backend); default: start a local Ray.
    resume : bool
        Keep trials whose ``evaluation.json`` and ``result.json`` are complete and readable; run the
        others (a one-line warning names each trial that runs again for an unreadable file, and each
        with only an ``evaluation.pkl``, a pickle this version never opens).
    progress : bool
        Show a progress bar (``local`` backend).

    Returns
    -------
    dict
        The report of :func:`ddhls_gym.agents.compare.write_report` with a ``sweep`` entry (trials
        run, kept and failed).

    Raises
    ------
    ConfigError
        An unknown backend, or a trial whose name is not a safe directory name.
    """
    from tqdm import tqdm

    from ddhls_gym.agents.compare import evaluate_controller, write_report
    from ddhls_gym.task.suites import list_cases

    if backend not in ("local", "ray"):
        raise ConfigError(f"backend = {show_value(backend)}: must be 'local' or 'ray'")
    # Workers (pool processes, Ray Tune trials in their own working directories) get absolute paths
    # only: relative ones mean the caller's working directory.
    out = Path(out).resolve()
    config = dataclasses.replace(config, configs={a: str(Path(p).resolve()) for a, p in config.configs.items()})
    out.mkdir(parents=True, exist_ok=True)
    trials = config.trials()
    cases = [c.name for s in config.suites for c in list_cases(s)]
    expected = {(c, s) for c in cases for s in config.eval_seeds}
    kept: dict[str, TrialEvaluation] = {}
    if resume:
        for t in trials:
            evaluation = _finished(t, out, expected, resuming=True)
            if evaluation is not None:
                kept[t.name] = evaluation
    missing = [t for t in trials if t.name not in kept]
    if backend == "local":
        jobs = [(t, str(out), config.suites, config.eval_seeds) for t in missing]
        workers = min(config.workers or 2, max(1, len(jobs)))
        rows = map_in_workers(_local_job, jobs, workers,
                              partial(tqdm, total=len(jobs), desc="sweep", disable=not progress))
    else:
        rows = _ray_backend(config, missing, out, address) if missing else []
    errors = {r["trial"]: r["error"] for r in rows if "error" in r}
    results = []
    for t in trials:
        if t.name in kept:
            results.append(kept[t.name].to_evaluation())
        elif t.name not in errors:
            try:
                evaluation = _finished(t, out, expected, resuming=False)
            except ConfigError as exc:
                errors[t.name] = str(exc)
                continue
            if evaluation is None:
                errors[t.name] = f"trial {t.name}: no {EVALUATION_FILE} written"
                continue
            results.append(evaluation.to_evaluation())
    baselines = [evaluate_controller(kind, None, cases, config.eval_seeds) for kind in ("aaca", "pid", "aaca-cc")]
    models = [r["meta"]["path"] for r in results]
    report = write_report(baselines + results, config.suites, out, config.eval_seeds, "dual", None, models)
    status = {"name": config.name, "backend": backend, "trials": [t.name for t in trials],
              "skipped_finished": sorted(kept), "ran": [t.name for t in missing], "errors": errors}
    write_json(out / "sweep.json", status)
    report["sweep"] = status
    return report
