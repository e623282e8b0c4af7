"""Closed-loop evaluation of a controller on benchmark cases or a reference CSV (``ddhls-gym evaluate``).

A controller is any object with ``reset(seed)`` and ``act(observation) -> action`` (the baselines'
interface; :mod:`ddhls_gym.task.controllers` makes them by name). Each case runs in ``DDHLS-v2`` (or the
version asked for) with the case's reference and plant condition, or in the environment the
controller names with its ``env_id``/``env_kwargs`` attributes (a residual policy: the
``DDHLSResidual`` version it was trained for, with its residual scale and base-controller gains);
the metrics are the env's ``episode_metrics`` (true error after the settling window). A baseline is
designed for the environment's plant (:func:`design_plant`).
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

__all__ = ["BATCH_MIN_S", "DEFAULT_ENV_ID", "NEWEST_VERSION", "CaseRun", "case_duration_s", "design_plant",
           "env_id_of", "evaluate_cases", "match_episode", "run_case", "run_cases_batched", "run_rows_batched",
           "summarize"]

METRIC_KEYS = ("rms_error_nm", "max_abs_error_nm", "mean_abs_error_nm", "p95_abs_error_nm")


@dataclass
class CaseRun:
    """One evaluated episode: metrics and the traces for plotting."""

    case: str
    seed: int
    metrics: dict[str, Any]
    time_s: np.ndarray
    reference_m: np.ndarray
    error_m: np.ndarray

    def record(self) -> dict[str, Any]:
        """The JSON record of this case (interfaces note, section 6)."""
        return {"case": self.case, "seed": self.seed, **{k: self.metrics[k] for k in METRIC_KEYS},
                "terminated": bool(self.metrics["terminated"])}


DEFAULT_ENV_ID = "ddhls_gym/DDHLS-v2"
#: The newest environment version (``DEFAULT_ENV_ID``'s).
NEWEST_VERSION = 2


def env_id_of(version: int, residual: bool = False) -> str:
    """The Gymnasium ID of environment version ``version`` (the residual env's with ``residual``)."""
    return f"ddhls_gym/DDHLS{'Residual' if residual else ''}-v{version}"


def design_plant(plant: Any, version: int = NEWEST_VERSION) -> Any:
    """The plant a baseline is designed for when evaluated on version ``version``: the env's plant.

    ``plant`` (TOML path, mapping or None) is read onto the version's plant preset, as the environment
    reads its ``plant`` argument.
    """
    from ddhls_gym.envs.episode import env_plant

    return env_plant(plant, version)


def match_episode(controller: Any, episode: Any) -> None:
    """Give a controller that asks for it (``match_bias``, as AACA) the episode's bias speed and schedule.

    ``episode`` is the env's ``unwrapped.episode`` after ``reset``; call this before the controller's
    ``reset`` (``run_case`` does).
    """
    match_bias = getattr(controller, "match_bias", None)
    if match_bias is None:
        return
    if episode.bias_schedule is None:
        match_bias(episode.bias_rad_s)
    else:  # AACA's shaft speeds follow the schedule
        match_bias(episode.bias_rad_s, episode.bias_schedule)


def run_case(controller: Any, *, case: str | None = None, reference: Any = None, plant: Any = None,
             drive_mode: str = "dual", seed: int = 0, env_id: str | None = None,
             env_kwargs: dict[str, Any] | None = None, version: int = NEWEST_VERSION,
             plant_overrides: dict[str, Any] | None = None) -> CaseRun:
    """Run ``controller`` on one case (by name) or one reference (CSV path or mapping).

    ``env_id``/``env_kwargs`` select the environment; by default the controller's own ``env_id`` and
    ``env_kwargs`` attributes, else ``DDHLS-v<version>`` (the newest by default). ``plant_overrides``
    (dotted plant keys) are set after the case's plant condition (the reset option of that name).
    """
    import gymnasium as gym

    import ddhls_gym  # noqa: F401

    if env_id is None:
        env_id = getattr(controller, "env_id", env_id_of(version))
        env_kwargs = getattr(controller, "env_kwargs", None) if env_kwargs is None else env_kwargs
    kwargs: dict[str, Any] = {"drive_mode": drive_mode, "plant": plant, **(env_kwargs or {})}
    if reference is not None:
        kwargs["reference"] = reference
    else:
        kwargs["task"] = case
    env = gym.make(env_id, **kwargs)
    obs, info = env.reset(seed=seed, options={"plant_overrides": plant_overrides} if plant_overrides else None)
    match_episode(controller, env.unwrapped.episode)
    controller.reset(seed)
    while True:
        obs, _, terminated, truncated, info = env.step(controller.act(obs))
        if terminated or truncated:
            break
    core = env.unwrapped.core
    k = int(info["episode_metrics"]["steps"])
    refs = core.refs[0, :k + 1]
    env.close()
    return CaseRun(case or str(reference), seed, info["episode_metrics"], np.arange(k + 1) * core.dt,
                   refs[:, 0].copy(), refs[:, 3].copy())


#: Cases at least this long [s] run together, one batched vector env per controller and seed
#: (:func:`run_cases_batched`); each gives exactly the numbers of its own :func:`run_case`.
BATCH_MIN_S = 60.0


def case_duration_s(case: str, version: int = NEWEST_VERSION) -> float:
    """The reference duration [s] of suite case ``case`` of environment version ``version``."""
    from ddhls_gym.task.suites import get_case

    return float(get_case(case, version).reference.get("duration_s", 0.0))


def run_cases_batched(make_controller: Callable[[], Any], cases: Sequence[str], seed: int, *, plant: Any = None,
                      drive_mode: str = "dual", env_id: str | None = None, env_kwargs: dict[str, Any] | None = None,
                      version: int = NEWEST_VERSION, plant_overrides: dict[str, Any] | None = None) -> list[CaseRun]:
    """Run several cases at once in one batched vector env: case i in sub-env i with a controller of its own.

    Sub-env i starts as ``run_case``'s single env does (``reset_each`` with seed ``seed`` and the case)
    and the vector env steps each sub-env exactly as the single env would, so every case gives
    ``run_case``'s numbers bit for bit (``tests/test_evaluate.py``), in a fraction of the time for long
    cases: the plants step in one compiled call. A residual policy's warm-up (``base_warmup_s``) is run
    as null residuals for its steps (the base alone), which is what the single env's warm-up does.
    """
    return run_rows_batched([make_controller() for _ in cases], cases, seed, plant=plant, drive_mode=drive_mode,
                            env_id=env_id, env_kwargs=env_kwargs, version=version, plant_overrides=plant_overrides)


def _acting_groups(controllers: Sequence[Any]) -> tuple[list[tuple[Any, np.ndarray]], list[int]]:
    """Rows of each batch policy (one call per step), and the rows acting one at a time."""
    rows: dict[int, list[int]] = {}
    for i, ctrl in enumerate(controllers):
        rows.setdefault(id(ctrl), []).append(i)
    groups, single = [], []
    for members in rows.values():
        ctrl = controllers[members[0]]
        if hasattr(ctrl, "act_batch"):
            groups.append((ctrl, np.array(members)))
        elif len(members) > 1:
            raise ValueError(f"rows {members} share one {type(ctrl).__name__}: a controller with state "
                             "needs an object per row (only a policy with act_batch, one state per row, may be shared)")
        else:
            single.append(members[0])
    return groups, single


def run_rows_batched(controllers: Sequence[Any], cases: Sequence[str], seed: int, *, plant: Any = None,
                     drive_mode: str = "dual", env_id: str | None = None, env_kwargs: dict[str, Any] | None = None,
                     version: int = NEWEST_VERSION, plant_overrides: dict[str, Any] | None = None) -> list[CaseRun]:
    """Row i runs ``cases[i]`` with ``controllers[i]``, all rows in one batched vector env.

    As :func:`run_cases_batched` (each row gives ``run_case``'s numbers bit for bit), for rows that may
    belong to different controllers of one environment configuration: the environment is the first
    controller's (``env_id``/``env_kwargs`` attributes) unless given, and every controller must run in
    it. A policy with ``act_batch`` (a residual policy) may fill several rows and acts on all of them in
    one call per step (row i equals ``act(obs[i])``); a recurrent one keeps one state per row, which its
    ``reset`` (called once, as every row starts its episode) zeroes. Any other controller needs an
    object per row. ``compare`` runs every residual model of one base on the long cases this way.

    Raises
    ------
    ValueError
        A controller without ``act_batch`` in several rows, or ``cases`` and ``controllers`` of
        different lengths.
    """
    import gymnasium as gym

    import ddhls_gym  # noqa: F401

    if len(cases) != len(controllers) or not cases:
        raise ValueError(f"{len(controllers)} controllers for {len(cases)} cases: one per row, at least one row")
    groups, single = _acting_groups(controllers)
    first = controllers[0]
    if env_id is None:
        env_id = getattr(first, "env_id", env_id_of(version))
        env_kwargs = getattr(first, "env_kwargs", None) if env_kwargs is None else env_kwargs
    kwargs: dict[str, Any] = {"drive_mode": drive_mode, "plant": plant, "info_level": "minimal",
                              **(env_kwargs or {})}  # the metrics come from the core; info changes no number
    warmup_s = float(kwargs.pop("base_warmup_s", 0.0))
    n = len(cases)
    venv = gym.make_vec(env_id, num_envs=n, vectorization_mode="vector_entry_point", **kwargs)
    inner = venv.unwrapped
    extra = {"plant_overrides": plant_overrides} if plant_overrides else {}
    obs, _ = inner.reset_each([seed] * n, [{"task": c, **extra} for c in cases])
    core = inner.core
    for i, ctrl in enumerate(controllers):
        match_episode(ctrl, inner.episodes[i])
    for ctrl in {id(c): c for c in controllers}.values():
        ctrl.reset(seed)
    warmup = round(warmup_s / (core.dt * getattr(inner, "servo_steps", 1)))  # agent steps (servo loops inside)
    runs: list[CaseRun | None] = [None] * n
    # float64 holds a float32 or float64 command exactly, as the single env gets it; the warm-up steps the residual
    # env's null action (its base alone), as the single env's reset does
    null = getattr(getattr(inner, "base", None), "null_action", None)
    actions = np.zeros((n, inner.single_action_space.shape[0]))
    if null is not None:
        actions[:] = null
    step = 0
    while any(r is None for r in runs):
        if step >= warmup:
            for ctrl, rows in groups:  # row i equals ctrl.act(obs[i]) bit for bit
                actions[rows] = ctrl.act_batch(obs[rows])
            for i in single:
                actions[i] = 0.0 if runs[i] is not None else controllers[i].act(obs[i])
        obs, _, terminated, truncated, _ = venv.step(actions)
        step += 1
        for i in np.flatnonzero(terminated | truncated):
            if runs[i] is None:
                metrics = core.episode_metrics(int(i))
                k = int(metrics["steps"])
                refs = core.refs[i, :k + 1]
                runs[i] = CaseRun(cases[i], seed, metrics, np.arange(k + 1) * core.dt, refs[:, 0].copy(),
                                  refs[:, 3].copy())
    venv.close()
    return [r for r in runs if r is not None]


def evaluate_cases(make_controller: Callable[[], Any], cases: Iterable[str], seeds: Sequence[int],
                   plant: Any = None, drive_mode: str = "dual", progress: bool = False,
                   reference: Any = None, env_id: str | None = None,
                   env_kwargs: dict[str, Any] | None = None, desc: str = "evaluate",
                   version: int = NEWEST_VERSION, plant_overrides: dict[str, Any] | None = None) -> list[CaseRun]:
    """Every (case, seed) pair, a fresh controller each; ``reference`` replaces the cases by one file.

    The cases are those of environment version ``version``, which runs them (unless the controller
    names its own environment, as a residual policy does, or ``env_id`` is given). ``plant_overrides``
    (dotted plant keys) are set after each case's plant condition.
    """
    from tqdm import tqdm

    cases = list(cases)
    jobs = [(None, s) for s in seeds] if reference is not None else [(c, s) for c in cases for s in seeds]
    long = [] if reference is not None else [c for c in cases if case_duration_s(c, version) >= BATCH_MIN_S]
    done: dict[tuple[str | None, int], CaseRun] = {}
    with tqdm(total=len(jobs), desc=desc, disable=not progress) as bar:
        for seed in seeds if long else ():  # the long cases of each seed in one batch
            for run in run_cases_batched(make_controller, long, seed, plant=plant, drive_mode=drive_mode,
                                         env_id=env_id, env_kwargs=env_kwargs, version=version,
                                         plant_overrides=plant_overrides):
                done[(run.case, seed)] = run
            bar.update(len(long))
        for case, seed in jobs:
            if (case, seed) not in done:
                done[(case, seed)] = run_case(make_controller(), case=case, reference=reference, plant=plant,
                                              drive_mode=drive_mode, seed=seed, env_id=env_id,
                                              env_kwargs=env_kwargs, version=version,
                                              plant_overrides=plant_overrides)
                bar.update(1)
    return [done[job] for job in jobs]


def summarize(runs: Sequence[CaseRun]) -> dict[str, float]:
    """``rms_error_nm``: mean over cases of the per-case RMS; ``max_abs_error_nm``: the largest maximum."""
    return {"rms_error_nm": float(np.mean([r.metrics["rms_error_nm"] for r in runs])),
            "max_abs_error_nm": float(np.max([r.metrics["max_abs_error_nm"] for r in runs]))}
