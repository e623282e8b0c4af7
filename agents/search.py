"""Hyperparameter search of the residual algorithms with Optuna, on the validation set only.

One Optuna study per algorithm (or per base config): a seeded TPE sampler proposes values for the
dimensions of :data:`SPACES`; each trial trains one policy with seed 0 from the base config (the
shipped ``agents/configs/<algo>.yaml`` by default) with the sampled dotted keys overridden, and
scores it by the best mean validation episode reward of sb3's ``EvalCallback`` (the validation set of
:mod:`ddhls_gym.agents.validation`; the benchmark suites are never looked at). After every
evaluation the trial reports the best reward so far; a median pruner stops trials that fall below
the median of the finished ones at the same evaluation. Trial 0 is the base config itself, so the
summary sets the best trial next to the shipped config under the same protocol.

The study lives in ``OUT/study.db`` (SQLite, study name = the config's name, e.g. ``ppo``); Optuna
stores parameters, values and attributes there as JSON, and the search stores nothing pickled: a
study is resumed from that file alone (checked to be an SQLite database first; a file that is not,
or a study that does not read back, is a :class:`~ddhls_gym.errors.ConfigError` naming it). Running
the same command again continues it up to ``--trials`` finished trials; a trial left running by a
killed search is marked failed and its parameters run again first. Every file the search writes
(``config.yaml``, ``error.json``, the summary) is written atomically (:mod:`ddhls_gym.atomic`).
Trial directories are named by the trial's number (``OUT/trials/0007``), never by a value. Backends:

- ``local``: in this process (one worker) or a process pool sharing the study (``--workers N``);
- ``ray``: Ray Tune with :class:`ray.tune.search.optuna.OptunaSearch` on the same study, sampler and
  pruner; with one worker it proposes the same trials in the same order as ``local``.

Output::

    OUT/study.db                 the Optuna study (``optuna.load_study(study_name=..., storage=...)``)
    OUT/trials/<number>/         config.yaml and the training outputs of ``ddhls-gym train``
    OUT/summary.json, summary.md every trial (state, value, parameters), best trial vs. trial 0
    OUT/best_config.yaml         the best trial's full config
    OUT/ray/                     Tune's own records (``ray`` backend)

Run: ``python -m ddhls_gym.agents.search --algo ppo --trials 30 --timesteps 100000 --out search-results/ppo``;
``--summary`` rewrites and prints the summary of an existing study without training;
``python -m ddhls_gym.agents.search --aaca`` prints the zero residual's (AACA's) validation reward.
"""

from __future__ import annotations

import argparse
import contextlib
import copy
import datetime
import itertools
import json
import math
import sys
import traceback
import warnings
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np
import yaml

from ddhls_gym.agents.config import ALGOS, config_from_mapping, default_config_path, read_yaml, set_dotted, show_value
from ddhls_gym.atomic import write_json, write_text
from ddhls_gym.errors import ConfigError

if TYPE_CHECKING:
    import optuna

__all__ = ["METRIC", "SPACES", "TRIAL_SEED", "Dimension", "Runner", "aaca_validation_reward", "baseline_params",
           "build_parser", "main", "make_pruner", "make_sampler", "run", "run_search", "suggest_params", "summarise",
           "train_and_validate", "trial_config"]

#: The objective: best mean validation episode reward (higher is better), as sb3's ``EvalCallback`` records it.
METRIC = "validation_reward"
#: Training seed of every trial, so that trials differ only by their hyperparameters.
TRIAL_SEED = 0


@dataclass(frozen=True)
class Dimension:
    """One searched hyperparameter: an Optuna distribution and the config key it sets.

    Parameters
    ----------
    key : str
        Dotted config key the value overrides (as in sweep files), e.g. ``hyperparams.gamma``.
    low, high : float, optional
        Bounds of a float dimension.
    log : bool
        Sample a float dimension log-uniformly.
    choices : tuple, optional
        Values of a categorical dimension (instead of ``low``/``high``).
    layers : int, optional
        The value is a hidden-layer width; the key is set to ``[value] * layers``.
    why : str
        The reason for the range, in one line (printed in the docs and the summary).
    """

    key: str
    low: float | None = None
    high: float | None = None
    log: bool = False
    choices: tuple[Any, ...] | None = None
    layers: int | None = None
    why: str = ""

    def suggest(self, trial: optuna.trial.BaseTrial, name: str) -> Any:
        """Sample this dimension's value under ``name`` from an Optuna trial."""
        if self.choices is not None:
            return trial.suggest_categorical(name, list(self.choices))
        return trial.suggest_float(name, float(self.low), float(self.high), log=self.log)

    def config_value(self, value: Any) -> Any:
        """The value written at :attr:`key` for the sampled ``value``."""
        return [int(value)] * self.layers if self.layers else value

    def value_in(self, config: Mapping[str, Any]) -> Any:
        """The sampled value that reproduces ``config`` at :attr:`key` (for the baseline trial).

        Raises
        ------
        ConfigError
            The config's value is missing or outside the dimension.
        """
        node: Any = config
        for part in self.key.split("."):
            if not isinstance(node, Mapping) or part not in node:
                raise ConfigError(f"{self.key}: not set in the base config; the search space needs it")
            node = node[part]
        value = node
        if self.layers:
            if not isinstance(value, list) or len(value) != self.layers or len(set(value)) != 1:
                raise ConfigError(f"{self.key} = {value!r}: the search space expects {self.layers} equal widths")
            value = value[0]
        inside = (value in self.choices) if self.choices is not None else (
            isinstance(value, (int, float)) and float(self.low) <= value <= float(self.high))
        if not inside:
            where = list(self.choices) if self.choices is not None else [self.low, self.high]
            raise ConfigError(f"{self.key} = {value!r}: outside the search space {where}")
        return value

    def describe(self) -> str:
        """The distribution in words, e.g. ``log-uniform [3e-05, 0.003]``."""
        if self.choices is not None:
            return "one of " + ", ".join(f"{c:g}" if isinstance(c, float) else str(c) for c in self.choices)
        return f"{'log-uniform' if self.log else 'uniform'} [{self.low:g}, {self.high:g}]"


_LR = Dimension("hyperparams.learning_rate", 3e-5, 3e-3, log=True,
                why="two decades around the shipped rates (3e-4 PPO/SAC, 1e-3 TD3)")
_GAMMA_WHY = "return horizon 1/(1-gamma) of {} control steps at 1 kHz (ms), against 1 s episodes"
_WIDTH = Dimension("policy_kwargs.net_arch", choices=(32, 64, 128, 256), layers=2,
                   why="two hidden layers of equal width, around the shipped 64x64")
_BATCH_OFF = Dimension("hyperparams.batch_size", choices=(64, 128, 256, 512),
                       why="replay minibatch around the shipped 256")
_TAU = Dimension("hyperparams.tau", 0.002, 0.05, log=True,
                 why="target-network averaging time 20-500 gradient steps (shipped 0.01 SAC, 0.005 TD3)")

#: The search space per algorithm: Optuna parameter name -> :class:`Dimension`. Every shipped config
#: value lies inside its algorithm's space (trial 0 reproduces the shipped config).
SPACES: dict[str, dict[str, Dimension]] = {
    "ppo": {
        "learning_rate": _LR,
        "gamma": Dimension("hyperparams.gamma", choices=(0.9, 0.95, 0.98, 0.99, 0.995),
                           why=_GAMMA_WHY.format("10-200")),
        "net_width": _WIDTH,
        "log_std_init": Dimension("policy_kwargs.log_std_init", -3.0, 0.0,
                                  why="initial exploration sigma e^x = 0.05-1 residual units (2-40 mN·m at "
                                      "residual_scale 0.01)"),
        "n_steps": Dimension("hyperparams.n_steps", choices=(16, 32, 64, 128),
                             why="rollout of 16-128 ms per env (x256 envs: 4 096-32 768 transitions per update)"),
        "batch_size": Dimension("hyperparams.batch_size", choices=(512, 1024, 2048, 4096),
                                why="minibatches that divide every rollout size"),
        "n_epochs": Dimension("hyperparams.n_epochs", choices=(2, 4, 8), why="passes over each rollout"),
    },
    "sac": {
        "learning_rate": _LR,
        "gamma": Dimension("hyperparams.gamma", choices=(0.8, 0.9, 0.95, 0.98, 0.99),
                           why=_GAMMA_WHY.format("5-100")),
        "net_width": _WIDTH,
        "log_std_init": Dimension("policy_kwargs.log_std_init", -4.0, -1.0,
                                  why="initial sigma 0.02-0.37 residual units (the warm-up acts with it)"),
        "batch_size": _BATCH_OFF,
        "tau": _TAU,
        "target_entropy": Dimension("hyperparams.target_entropy", -8.0, -1.0,
                                    why="entropy target per 2-D action; more negative, less exploration "
                                        "(shipped -4)"),
    },
    "td3": {
        "learning_rate": _LR,
        "gamma": Dimension("hyperparams.gamma", choices=(0.8, 0.9, 0.95, 0.98, 0.99),
                           why=_GAMMA_WHY.format("5-100")),
        "net_width": _WIDTH,
        "action_noise_std": Dimension("action_noise_std", 0.01, 0.3, log=True,
                                      why="Gaussian exploration 0.01-0.3 residual units (0.4-12 mN·m)"),
        "batch_size": _BATCH_OFF,
        "tau": _TAU,
        "policy_delay": Dimension("hyperparams.policy_delay", choices=(1, 2, 4),
                                  why="critic updates per actor update"),
    },
}


class Runner(Protocol):
    """Train one trial and return its score; the search's unit of work.

    ``report(value)`` is called after each validation run with the best mean validation reward so
    far; when it returns True the trial is pruned and the runner must stop training and return.
    """

    def __call__(self, algo: str, config: dict[str, Any], directory: Path, timesteps: int,
                 report: Callable[[float], bool]) -> float:
        """Train from ``config`` in ``directory`` for ``timesteps`` steps; return the best validation reward."""
        ...


def suggest_params(trial: optuna.trial.BaseTrial, space: Mapping[str, Dimension]) -> dict[str, Any]:
    """Sample every dimension of ``space`` from ``trial``, in the space's order."""
    return {name: dim.suggest(trial, name) for name, dim in space.items()}


def baseline_params(config: Mapping[str, Any], space: Mapping[str, Dimension]) -> dict[str, Any]:
    """The parameters that reproduce ``config`` (trial 0 of every study)."""
    return {name: dim.value_in(config) for name, dim in space.items()}


def trial_config(base: Mapping[str, Any], params: Mapping[str, Any], space: Mapping[str, Dimension],
                 protocol: Mapping[str, Any]) -> dict[str, Any]:
    """``base`` with the sampled ``params`` and the search protocol's dotted keys overridden."""
    config = copy.deepcopy(dict(base))
    for name, value in params.items():
        set_dotted(config, space[name].key, space[name].config_value(value))
    for key, value in protocol.items():
        set_dotted(config, key, value)
    return config


def make_sampler(seed: int, startup: int = 8) -> optuna.samplers.TPESampler:
    """The search's sampler: multivariate TPE after ``startup`` finished trials (random ones before), seeded."""
    import optuna

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)  # multivariate TPE
        return optuna.samplers.TPESampler(seed=seed, n_startup_trials=startup, multivariate=True)


def make_pruner(startup: int = 5) -> optuna.pruners.MedianPruner:
    """The search's pruner: median pruning from the second evaluation, once ``startup`` trials are complete.

    A trial stops when its best validation reward so far is below the median of the complete trials'
    at the same evaluation.
    """
    import optuna

    return optuna.pruners.MedianPruner(n_startup_trials=startup, n_warmup_steps=2)


@contextlib.contextmanager
def _reporting_evaluations(report: Callable[[float], bool]) -> Iterator[None]:
    """Make the trainings started inside report each ``EvalCallback`` result (and stop when told to).

    :func:`ddhls_gym.agents.train.train` builds sb3's ``EvalCallback`` itself; inside this context
    that name resolves to a subclass that, after each evaluation, calls ``report(best mean reward so
    far)`` and ends training (sb3's ``return False``) when it returns True.
    """
    from stable_baselines3.common import callbacks

    base = callbacks.EvalCallback

    class ReportingEvalCallback(base):  # type: ignore[misc, valid-type]
        """sb3's ``EvalCallback`` that reports its best mean reward after each evaluation."""

        def _on_step(self) -> bool:
            keep_going = super()._on_step()
            if self.eval_freq > 0 and self.n_calls % self.eval_freq == 0:
                keep_going = not report(float(self.best_mean_reward)) and keep_going
            return keep_going

    callbacks.EvalCallback = ReportingEvalCallback
    try:
        yield
    finally:
        callbacks.EvalCallback = base


def train_and_validate(algo: str, config: dict[str, Any], directory: Path, timesteps: int,
                       report: Callable[[float], bool]) -> float:
    """The default :class:`Runner`: ``ddhls-gym train`` with seed :data:`TRIAL_SEED`, scored on the validation set.

    Writes ``directory/config.yaml`` and the training outputs; returns the best mean validation
    episode reward (``evaluations.npz``).
    """
    from ddhls_gym.agents.train import train

    directory.mkdir(parents=True, exist_ok=True)
    path = directory / "config.yaml"
    write_text(path, yaml.safe_dump(config))
    with _reporting_evaluations(report):
        train(algo, timesteps, TRIAL_SEED, directory, path, progress=False,
              command=f"python -m ddhls_gym.agents.search (trial {directory.name})")
    with np.load(directory / "evaluations.npz", allow_pickle=False) as curve:
        return float(curve["results"].mean(axis=1).max())


def _run_trial(runner: Runner, algo: str, config: dict[str, Any], directory: Path, timesteps: int,
               report: Callable[[float], bool]) -> float:
    """Run ``runner``; on an exception write ``directory/error.json`` and re-raise."""
    directory.mkdir(parents=True, exist_ok=True)
    (directory / "error.json").unlink(missing_ok=True)
    try:
        return float(runner(algo, config, directory, timesteps, report))
    except Exception as exc:
        write_json(directory / "error.json", {"trial": directory.name, "error": repr(exc),
                                              "traceback": traceback.format_exc()})
        raise


@dataclass(frozen=True)
class _Setup:
    """Everything a worker needs to run trials of one study (picklable)."""

    algo: str
    study_name: str
    storage: str
    out: str
    base: dict[str, Any]
    protocol: dict[str, Any]
    timesteps: int
    n_trials: int
    seed: int
    runner: Runner
    sampler_startup: int
    pruner_startup: int

    @property
    def space(self) -> dict[str, Dimension]:
        return SPACES[self.algo]

    def directory(self, number: int) -> Path:
        return Path(self.out) / "trials" / f"{number:04d}"


def _finished(study: optuna.Study) -> int:
    from optuna.trial import TrialState

    return len(study.get_trials(deepcopy=False, states=(TrialState.COMPLETE, TrialState.PRUNED)))


def _objective(setup: _Setup) -> Callable[[optuna.Trial], float]:
    import optuna

    def objective(trial: optuna.Trial) -> float:
        params = suggest_params(trial, setup.space)
        steps = itertools.count(1)
        pruned = []

        def report(value: float) -> bool:
            step = next(steps)
            trial.report(value, step)
            if trial.should_prune():
                pruned.append(step)
                return True
            return False

        config = trial_config(setup.base, params, setup.space, setup.protocol)
        value = _run_trial(setup.runner, setup.algo, config, setup.directory(trial.number), setup.timesteps,
                           report)
        if pruned:
            raise optuna.TrialPruned(f"below the median at evaluation {pruned[0]}")
        return value

    return objective


def _local_worker(args: tuple[_Setup, int, int | None]) -> None:
    """Run trials of the study until it holds ``n_trials`` finished ones, at most ``limit`` (pool entry point)."""
    import optuna
    from optuna.trial import TrialState

    setup, worker, limit = args
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    study = optuna.load_study(study_name=setup.study_name, storage=setup.storage,
                              sampler=make_sampler(setup.seed + worker, setup.sampler_startup),
                              pruner=make_pruner(setup.pruner_startup))
    remaining = setup.n_trials - _finished(study)
    if limit is not None:
        remaining = min(remaining, limit)
    if remaining > 0:
        stop = optuna.study.MaxTrialsCallback(setup.n_trials, states=(TrialState.COMPLETE, TrialState.PRUNED))
        study.optimize(_objective(setup), n_trials=remaining, callbacks=[stop], catch=(Exception,))


def _local_backend(setup: _Setup, workers: int) -> None:
    if workers <= 1:
        _local_worker((setup, 0, None))
        return
    import optuna
    from optuna.trial import TrialState

    # The enqueued trials (trial 0, interrupted ones) run here first: over SQLite, several processes
    # popping the same waiting trial could each claim it.
    study = optuna.load_study(study_name=setup.study_name, storage=setup.storage)
    waiting = len(study.get_trials(deepcopy=False, states=(TrialState.WAITING,)))
    if waiting:
        _local_worker((setup, 0, waiting))
    from ddhls_gym.workers import map_in_workers

    map_in_workers(_local_worker, [(setup, w, None) for w in range(workers)], workers)


@dataclass(frozen=True)
class _DefineByRun:
    """``OptunaSearch``'s space: :func:`suggest_params`, plus the Optuna trial number for the trial's directory."""

    algo: str

    def __call__(self, trial: optuna.Trial) -> dict[str, Any]:
        suggest_params(trial, SPACES[self.algo])
        return {"trial_number": trial.number}


def _ray_backend(setup: _Setup, workers: int, address: str | None) -> None:
    """Ray Tune with ``OptunaSearch`` on the study; pruning by the same pruner, decided in the driver."""
    import optuna
    import ray
    from ray import tune
    from ray.air.constants import TRAINING_ITERATION
    from ray.tune.schedulers import FIFOScheduler, TrialScheduler
    from ray.tune.search.optuna import OptunaSearch

    study = optuna.load_study(study_name=setup.study_name, storage=setup.storage)
    remaining = setup.n_trials - _finished(study)
    if remaining <= 0:
        return

    class PruningOptunaSearch(OptunaSearch):
        """``OptunaSearch`` whose study prunes with :func:`make_pruner`; pruned trials are told PRUNED."""

        def __init__(self, *args: Any, **kwargs: Any) -> None:
            super().__init__(*args, **kwargs)
            self.pruned: set[str] = set()

        def _setup_study(self, mode: str | list[str]) -> None:
            super()._setup_study(mode)
            self._ot_study.pruner = make_pruner(setup.pruner_startup)

        def report_and_prune(self, trial_id: str, value: float, step: int) -> bool:
            """Report one intermediate value; True if the trial should be pruned."""
            trial = self._ot_trials[trial_id]
            trial.report(value, step)
            if trial.should_prune():
                self.pruned.add(trial_id)
                return True
            return False

        def on_trial_result(self, trial_id: str, result: dict[str, Any]) -> None:
            """Intermediate values are reported by :class:`PruningScheduler` (before any stop decision)."""

        def on_trial_complete(self, trial_id: str, result: dict[str, Any] | None = None, error: bool = False) -> None:
            if trial_id in self.pruned and trial_id not in self._completed_trials:
                self._ot_study.tell(self._ot_trials[trial_id], state=optuna.trial.TrialState.PRUNED)
                self._completed_trials.add(trial_id)
                return
            super().on_trial_complete(trial_id, result, error)

    class PruningScheduler(FIFOScheduler):
        """Stops a trial when the searcher's pruner says so, after each reported evaluation."""

        def __init__(self, searcher: PruningOptunaSearch) -> None:
            super().__init__()
            self.searcher = searcher

        def on_trial_result(self, tune_controller: Any, trial: Any, result: dict[str, Any]) -> str:
            if self.searcher.report_and_prune(trial.trial_id, float(result[METRIC]), int(result[TRAINING_ITERATION])):
                return TrialScheduler.STOP
            return TrialScheduler.CONTINUE

    def trainable(config: dict[str, Any]) -> None:
        params = {name: config[name] for name in setup.space}
        reported = []

        def report(value: float) -> bool:
            reported.append(value)
            tune.report({METRIC: value})
            return False  # the driver stops a pruned trial

        value = _run_trial(setup.runner, setup.algo, trial_config(setup.base, params, setup.space, setup.protocol),
                           setup.directory(int(config["trial_number"])), setup.timesteps, report)
        if not reported:
            tune.report({METRIC: value})

    if not ray.is_initialized():
        ray.init(address=address, include_dashboard=False, log_to_driver=False,
                 **({} if address else {"num_cpus": workers}))
    searcher = PruningOptunaSearch(_DefineByRun(setup.algo), metric=METRIC, mode="max",
                                   sampler=make_sampler(setup.seed, setup.sampler_startup),
                                   study_name=setup.study_name, storage=optuna.storages.RDBStorage(setup.storage))
    records = Path(setup.out) / "ray"
    run = sum(1 for p in records.glob(f"{setup.study_name}-*") if p.is_dir()) if records.is_dir() else 0
    tuner = tune.Tuner(tune.with_resources(trainable, {"cpu": 1}),
                       tune_config=tune.TuneConfig(search_alg=searcher, scheduler=PruningScheduler(searcher),
                                                   num_samples=remaining, max_concurrent_trials=workers,
                                                   reuse_actors=False),  # a fresh process per trial
                       run_config=tune.RunConfig(name=f"{setup.study_name}-{run}", storage_path=str(records),
                                                 failure_config=tune.FailureConfig(max_failures=0), verbose=0))
    tuner.fit()


#: Study attributes a continued search must share with the study it continues.
_PROTOCOL_KEYS = ("algo", "timesteps", "eval_freq", "trial_seed", "base_config", "space")


def _prepare_study(setup: _Setup, meta: dict[str, Any]) -> optuna.Study:
    """Create or reopen the study; enqueue the baseline on a new one; fail and re-enqueue interrupted trials."""
    import optuna
    from optuna.trial import TrialState

    storage = optuna.storages.RDBStorage(setup.storage)
    study = optuna.create_study(study_name=setup.study_name, storage=storage, direction="maximize",
                                load_if_exists=True)
    if not study.trials:
        for key, value in meta.items():
            study.set_user_attr(key, value)
        study.enqueue_trial(baseline_params(setup.base, setup.space), user_attrs={"baseline": True})
        return study
    for key in _PROTOCOL_KEYS:
        stored, asked = study.user_attrs.get(key), meta[key]
        if key == "space":
            stored = ([{k: d.get(k) for k in ("name", "key", "distribution")} for d in stored]
                      if isinstance(stored, list) and all(isinstance(d, Mapping) for d in stored) else stored)
            asked = [{k: d[k] for k in ("name", "key", "distribution")} for d in asked]
        if json.dumps(stored, sort_keys=True) != json.dumps(asked, sort_keys=True):
            what = (f"another {key}" if key in ("base_config", "space")
                    else f"{key} = {show_value(stored)}, not {asked!r}")
            raise ConfigError(f"{setup.storage}: study {setup.study_name!r} was run with {what}; use another "
                              "--out to search with a different protocol")
    study_id = storage.get_study_id_from_name(setup.study_name)
    for trial in study.get_trials(deepcopy=False, states=(TrialState.RUNNING,)):
        trial_id = storage.get_trial_id_from_study_id_trial_number(study_id, trial.number)
        storage.set_trial_user_attr(trial_id, "interrupted", True)
        storage.set_trial_state_values(trial_id, TrialState.FAIL)
        study.enqueue_trial(trial.params, user_attrs={**trial.user_attrs, "retry_of": trial.number})
    return study


def run_search(algo: str, n_trials: int, timesteps: int, out: str | Path, *, config_path: str | Path | None = None,
               eval_freq: int | None = None, seed: int = 0, backend: str = "local", workers: int = 1,
               address: str | None = None, sampler_startup: int = 8, pruner_startup: int = 5,
               runner: Runner = train_and_validate, aaca_reference: bool = True) -> dict[str, Any]:
    """Run (or continue) the study of ``algo`` until it holds ``n_trials`` finished trials; write the summary.

    Parameters
    ----------
    algo : {"ppo", "sac", "td3"}
    n_trials : int
        Finished (complete or pruned) trials the study should hold, trial 0 (the base config) included.
    timesteps : int
        Training steps of every trial.
    out : path
        Output directory: ``study.db``, ``trials/``, the summary.
    config_path : path, optional
        Base config; default the shipped ``agents/configs/<algo>.yaml``. It names the study.
    eval_freq : int, optional
        Environment steps between validation runs (the pruning points); default the config's
        ``eval.freq``. Must not exceed ``timesteps``.
    seed : int
        Sampler seed (worker ``i`` of a local pool uses ``seed + i``). Trials always train with seed
        :data:`TRIAL_SEED`.
    backend : {"local", "ray"}
    workers : int
        Trials run at once (local: processes; ray: concurrent Tune trials).
    address : str, optional
        Ray cluster address (``ray`` backend); default a local Ray with ``workers`` CPUs.
    sampler_startup : int
        Finished trials before TPE takes over from random sampling (:func:`make_sampler`).
    pruner_startup : int
        Complete trials before pruning starts (:func:`make_pruner`).
    runner : Runner
        What a trial does; default :func:`train_and_validate`.
    aaca_reference : bool
        Compute AACA's (the zero residual's) validation reward once per study for the summary.

    Returns
    -------
    dict
        The summary (:func:`summarise`).

    Raises
    ------
    ConfigError
        A bad argument (each bounded: ``n_trials`` and the start-up counts up to 100 000,
        ``timesteps`` up to 10**10, ``seed`` in ``[0, 2**32 - 1024]``), a malformed base config or one
        outside the search space, a ``study.db`` in ``out`` that is not a readable Optuna study, or an
        existing study run with a different protocol (timesteps, evaluation frequency, base config, space).
    """
    import optuna

    if algo not in ALGOS:
        raise ConfigError(f"algo = {show_value(algo)}: must be one of {list(ALGOS)}")
    for name, value, low, high in (("n_trials", n_trials, 1, _MAX_TRIALS), ("timesteps", timesteps, 1, _MAX_STEPS),
                                   ("workers", workers, 1, 1024), ("sampler_startup", sampler_startup, 0, _MAX_TRIALS),
                                   ("pruner_startup", pruner_startup, 0, _MAX_TRIALS),
                                   ("seed", seed, 0, 2**32 - 1024)):
        if isinstance(value, bool) or not isinstance(value, int) or not low <= value <= high:
            raise ConfigError(f"{name} = {show_value(value)}: must be an integer in [{low}, {high}]")
    if backend not in ("local", "ray"):
        raise ConfigError(f"backend = {backend!r}: must be 'local' or 'ray'")
    source = Path(config_path).resolve() if config_path else default_config_path(algo)
    base = read_yaml(source)
    parsed = config_from_mapping(base, str(source))
    if parsed.algo != algo:
        raise ConfigError(f"{source}: algo = {parsed.algo!r} but {algo!r} was asked for")
    eval_freq = int(parsed.eval.get("freq", 20000)) if eval_freq is None else eval_freq
    if isinstance(eval_freq, bool) or not isinstance(eval_freq, int) or not 1 <= eval_freq <= timesteps:
        raise ConfigError(f"eval_freq = {show_value(eval_freq)}: must be a positive integer <= timesteps "
                          f"({timesteps})")
    protocol = {"eval.freq": eval_freq, "eval.checkpoint_freq": timesteps}
    space = SPACES[algo]
    baseline_params(base, space)  # the base config must lie inside the space
    out = Path(out).resolve()
    out.mkdir(parents=True, exist_ok=True)
    _check_study_file(out / "study.db")
    setup = _Setup(algo=algo, study_name=parsed.group, storage=f"sqlite:///{out / 'study.db'}", out=str(out),
                   base=base, protocol=protocol, timesteps=timesteps, n_trials=n_trials, seed=seed, runner=runner,
                   sampler_startup=sampler_startup, pruner_startup=pruner_startup)
    meta = {"algo": algo, "timesteps": timesteps, "eval_freq": eval_freq, "trial_seed": TRIAL_SEED,
            "base_config": base, "base_config_path": str(source), "space": _space_table(space)}
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    with _study_errors(out / "study.db"):
        study = _prepare_study(setup, meta)
    if aaca_reference and "aaca_validation_reward" not in study.user_attrs:
        study.set_user_attr("aaca_validation_reward", aaca_validation_reward(source))
    if backend == "local":
        _local_backend(setup, workers)
    else:
        _ray_backend(setup, workers, address)
    return summarise(out, setup.study_name)


_MAX_TRIALS = 100_000
_MAX_STEPS = 10**10
_SQLITE_HEADER = b"SQLite format 3\x00"
_MAX_ERROR_BYTES = 1 << 20


def _check_study_file(db: Path) -> None:
    """An existing ``study.db`` must be an SQLite database (Optuna's storage), checked by its header."""
    if not db.exists():
        return
    try:
        with open(db, "rb") as fh:
            header = fh.read(len(_SQLITE_HEADER))
    except OSError as exc:
        raise ConfigError(f"{db}: cannot read ({exc.strerror or exc})") from None
    if header != _SQLITE_HEADER:
        raise ConfigError(f"{db}: not an SQLite database (an Optuna study); move it away or use another --out")


@contextlib.contextmanager
def _study_errors(db: Path) -> Iterator[None]:
    """Turn the storage's errors on a damaged or foreign ``study.db`` into a `ConfigError` naming it."""
    from sqlalchemy.exc import SQLAlchemyError

    try:
        yield
    except ConfigError:
        raise
    except (SQLAlchemyError, RuntimeError, ValueError, KeyError, TypeError, AttributeError) as exc:
        raise ConfigError(f"{db}: not a readable Optuna study of this search ({type(exc).__name__}: "
                          f"{' '.join(str(exc).split())[:200]})") from None


def _error_of(path: Path) -> str | None:
    """The ``error`` entry of a trial's ``error.json``; None if missing, oversized or malformed."""
    try:
        if path.stat().st_size > _MAX_ERROR_BYTES:
            return None
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError, RecursionError):  # UnicodeDecodeError and JSONDecodeError are ValueErrors
        return None
    error = data.get("error") if isinstance(data, dict) else None
    return error if isinstance(error, str) else None


def _space_table(space: Mapping[str, Dimension]) -> list[dict[str, str]]:
    return [{"name": n, "key": d.key, "distribution": d.describe(), "why": d.why} for n, d in space.items()]


def _jsonable(value: Any) -> Any:
    return None if isinstance(value, float) and not math.isfinite(value) else value


def summarise(out: str | Path, study_name: str | None = None) -> dict[str, Any]:
    """Write ``summary.json``, ``summary.md`` and ``best_config.yaml`` of the study in ``out``; return the summary.

    Parameters
    ----------
    out : path
        A search's output directory (holding ``study.db``).
    study_name : str, optional
        Default: the only study in ``study.db``.
    """
    import optuna
    from optuna.trial import TrialState

    out = Path(out)
    db = out / "study.db"
    if not db.is_file():
        raise ConfigError(f"{db}: no study here")
    _check_study_file(db)
    storage = f"sqlite:///{db.resolve()}"
    with _study_errors(db):
        if study_name is None:
            names = optuna.get_all_study_names(storage)
            if len(names) != 1:
                raise ConfigError(f"{db}: holds studies {show_value(names)}; name one")
            study_name = names[0]
        study = optuna.load_study(study_name=study_name, storage=storage)
        attrs = study.user_attrs
        trials = study.get_trials(deepcopy=False)
    if attrs.get("algo") not in SPACES:
        raise ConfigError(f"{db}: study {study_name!r}: algo = {show_value(attrs.get('algo'))}: not a study of "
                          f"this search (one of {list(SPACES)})")
    space = SPACES[attrs["algo"]]
    rows = []
    for t in trials:
        error = _error_of(out / "trials" / f"{t.number:04d}" / "error.json") if t.state == TrialState.FAIL else None
        rows.append({"number": t.number, "state": t.state.name, "value": _jsonable(t.value), "params": t.params,
                     "evaluations": len(t.intermediate_values), "baseline": bool(t.user_attrs.get("baseline")),
                     "seconds": t.duration.total_seconds() if t.duration else None,
                     **({"retry_of": t.user_attrs["retry_of"]} if "retry_of" in t.user_attrs else {}),
                     **({"error": error} if error is not None else {})})
    complete = [r for r in rows if r["state"] == "COMPLETE" and r["value"] is not None]
    best = max(complete, key=lambda r: r["value"]) if complete else None
    baseline = next((r for r in complete if r["baseline"]), None)
    counts = {s: sum(r["state"] == s for r in rows) for s in ("COMPLETE", "PRUNED", "FAIL", "RUNNING", "WAITING")}
    aaca = attrs.get("aaca_validation_reward")
    summary = {"study": study_name, "storage": storage, "algo": attrs.get("algo"), "timesteps": attrs.get("timesteps"),
               "eval_freq": attrs.get("eval_freq"), "trial_seed": attrs.get("trial_seed"),
               "base_config_path": attrs.get("base_config_path"), "space": _space_table(space),
               "aaca_validation_reward": _jsonable(aaca) if isinstance(aaca, (int, float)) else None,
               "counts": counts, "best": best, "baseline": baseline, "trials": rows,
               "written": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds")}
    with _study_errors(db):
        best_config = _best_config(db, attrs, best, space) if best is not None else None
    write_json(out / "summary.json", summary)
    write_text(out / "summary.md", _markdown(summary))
    if best_config is not None:
        write_text(out / "best_config.yaml", yaml.safe_dump(best_config))
    return summary


def _best_config(db: Path, attrs: Mapping[str, Any], best: Mapping[str, Any],
                 space: Mapping[str, Dimension]) -> dict[str, Any] | None:
    """The best trial's full config from the study's base config and protocol; None without a base config."""
    base = attrs.get("base_config")
    if base is None:
        return None
    steps, freq = attrs.get("timesteps"), attrs.get("eval_freq")
    if (not isinstance(base, dict) or not set(best["params"]) <= set(space)
            or not all(isinstance(v, int) and not isinstance(v, bool) for v in (steps, freq))):
        raise ConfigError(f"{db}: the study's base config, protocol or best parameters do not fit this search")
    return trial_config(base, best["params"], space, {"eval.freq": freq, "eval.checkpoint_freq": steps})


def _fmt(value: Any) -> str:
    if isinstance(value, float):
        return f"{value:.4g}"
    return "—" if value is None else str(value)


def _markdown(s: dict[str, Any]) -> str:
    names = [d["name"] for d in s["space"] or []] or sorted({k for r in s["trials"] for k in r["params"]})
    lines = [f"# Hyperparameter search: {s['study']}", "",
             f"{s['algo']}, {s['timesteps']} steps per trial, validation every {s['eval_freq']} steps, "
             f"training seed {s['trial_seed']}; base config `{s['base_config_path']}`.", "",
             "Trials: " + ", ".join(f"{n} {k.lower()}" for k, n in s["counts"].items() if n) + ".", ""]
    for label, row in (("best trial", s["best"]), ("base config (trial 0)", s["baseline"])):
        if row is not None:
            lines.append(f"- {label}: #{row['number']}, validation reward {row['value']:.3f}")
    if s["aaca_validation_reward"] is not None:
        lines.append(f"- AACA (zero residual): {s['aaca_validation_reward']:.3f}")
    lines += ["", "| # | state | validation reward | evals | " + " | ".join(names) + " |",
              "|---|---|---|---|" + "---|" * len(names)]
    for r in s["trials"]:
        tag = " (base)" if r["baseline"] else ""
        lines.append(f"| {r['number']}{tag} | {r['state']} | {_fmt(r['value'])} | {r['evaluations']} | "
                     + " | ".join(_fmt(r["params"].get(n)) for n in names) + " |")
    if s["space"]:
        lines += ["", "Space:", ""] + [f"- `{d['name']}` (`{d['key']}`): {d['distribution']} — {d['why']}"
                                       for d in s["space"]]
    return "\n".join(lines) + "\n"


def _print_summary(summary: dict[str, Any]) -> None:
    c = summary["counts"]
    print(f"study {summary['study']}: {c['COMPLETE']} complete, {c['PRUNED']} pruned, {c['FAIL']} failed "
          f"({summary['timesteps']} steps per trial)")
    best, base = summary["best"], summary["baseline"]
    if best is not None:
        line = f"best trial #{best['number']}: validation reward {best['value']:.3f}"
        if base is not None:
            line += f"   shipped config (trial #{base['number']}): {base['value']:.3f}"
        if summary["aaca_validation_reward"] is not None:
            line += f"   AACA: {summary['aaca_validation_reward']:.3f}"
        print(line)
        print("best parameters: " + ", ".join(f"{k}={_fmt(v)}" for k, v in best["params"].items()))


def aaca_validation_reward(config_path: str | Path | None = None) -> float:
    """Mean validation episode reward of the null residual (the base controller alone): the reference level.

    Parameters
    ----------
    config_path : path, optional
        The config whose environment settings (base controller, warm-up, reward weights) apply;
        default the shipped PPO config (AACA).
    """
    from ddhls_gym.agents.config import load_config
    from ddhls_gym.agents.train import make_validation_env
    from ddhls_gym.envs.residual.base import null_action

    config = load_config(config_path, algo=None if config_path else "ppo")
    env = make_validation_env(config)
    env.reset()
    n = env.num_envs
    null = np.tile(null_action(config.env_kwargs.get("residual_action", "torque")), (n, 1))
    total, done = np.zeros(n), np.zeros(n, dtype=bool)
    while not done.all():
        _, reward, dones, _ = env.step(null)
        total += np.where(done, 0.0, reward)
        done |= dones
    return float(total.mean())


def build_parser() -> argparse.ArgumentParser:
    """The command line's arguments (``python -m ddhls_gym.agents.search --help``)."""
    parser = argparse.ArgumentParser(prog="python -m ddhls_gym.agents.search", description=__doc__.splitlines()[0])
    parser.add_argument("--algo", choices=ALGOS, help="algorithm to search")
    parser.add_argument("--trials", type=int, default=30, help="finished trials the study should hold (default 30)")
    parser.add_argument("--timesteps", type=int, help="training steps per trial")
    parser.add_argument("--out", help="output directory (study.db, trials/, summary)")
    parser.add_argument("--config", help="base config (default agents/configs/ALGO.yaml)")
    parser.add_argument("--eval-freq", type=int, help="steps between validation runs (default the config's)")
    parser.add_argument("--seed", type=int, default=0, help="sampler seed (default 0)")
    parser.add_argument("--backend", choices=("local", "ray"), default="local")
    parser.add_argument("--workers", type=int, default=1, help="trials at once (default 1)")
    parser.add_argument("--address", help="Ray cluster address (ray backend)")
    parser.add_argument("--summary", action="store_true", help="rewrite and print the summary of --out, no training")
    parser.add_argument("--aaca", action="store_true", help="print AACA's (zero residual's) validation reward")
    return parser


def run(args: argparse.Namespace) -> int:
    """Run the command for arguments parsed by :func:`build_parser`; returns the exit status.

    Raises
    ------
    ConfigError
        A user error: missing arguments, a bad value, a base config outside the space, a study run
        with another protocol.
    """
    if args.aaca:
        print(f"AACA (zero residual) mean validation episode reward: {aaca_validation_reward():.3f}")
        return 0
    if args.summary:
        if not args.out:
            raise ConfigError("--summary needs --out")
        _print_summary(summarise(args.out))
        return 0
    if not (args.algo and args.timesteps and args.out):
        raise ConfigError("--algo, --timesteps and --out are required (or --summary, or --aaca)")
    summary = run_search(args.algo, args.trials, args.timesteps, args.out, config_path=args.config,
                         eval_freq=args.eval_freq, seed=args.seed, backend=args.backend, workers=args.workers,
                         address=args.address)
    _print_summary(summary)
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """Command-line entry point (``python -m ddhls_gym.agents.search``); returns the exit status.

    A user error prints one line ``ddhls-gym: error: ...`` on stderr and returns 2.
    """
    args = build_parser().parse_args(argv)
    try:
        return run(args)
    except ConfigError as exc:
        print(f"ddhls-gym: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
