"""``ddhls-gym compare``: AACA, PID and residual policies on the benchmark suites, with statistics.

Every controller runs every case of the chosen suites for every evaluation seed in the same
environment configuration (``DDHLS-vN`` for the baselines, designed for its plant, and
``DDHLSResidual-vN`` with the model's ``residual_scale`` for residual policies; the residual env's
AACA is the AACA baseline, so a zero residual scores exactly AACA). The version N is the one the
models were trained for (all must agree), the newest when there are none. Residual models are
grouped by algorithm; their training seeds are the runs of :func:`ddhls_gym.studies.statistics.aggregate`.
Outputs in ``OUT``: ``results.json``, ``results.md``, ``traces.png`` (error of AACA, PID and each
algorithm's first model on representative cases) and ``learning_curves.png``, built in a directory beside
``OUT`` and swapped in whole when complete: an interrupted comparison leaves an earlier one as it was.

A residual whose zero output is not its base alone (``residual_action="harmonic_phased"``: a zero output is the
loop model's adaptive law at half gain) gets one more member per environment configuration, the *untrained
law* (``"law"``): that configuration with a zero output, what its models start from before any training. The
report lists it beside the trained models, so that what training adds is measured, not assumed.
"""

from __future__ import annotations

import json
import os
from collections.abc import Sequence
from functools import partial
from pathlib import Path
from typing import Any

import numpy as np

from ddhls_gym.atomic import replace_directory, staging_directory, write_json, write_text
from ddhls_gym.envs.residual.base import null_action
from ddhls_gym.errors import ConfigError
from ddhls_gym.studies.score import case_matrix
from ddhls_gym.studies.statistics import aggregate, normalized_score
from ddhls_gym.task.tracks import base_of
from ddhls_gym.workers import map_in_workers

__all__ = ["HEADLINE_SUITES", "MODEL_BASED", "REPORT_FILES", "check_output_directory", "compare_version",
           "evaluate_batched", "evaluate_bound", "evaluate_controller", "pretrained_models", "run_compare",
           "write_report"]

#: The files of a comparison's output directory.
REPORT_FILES = ("results.json", "results.md", "traces.png", "learning_curves.png")
#: The suites of the benchmark's headline question (reported together).
HEADLINE_SUITES = ("low-speed", "reversal", "thermal")
TRACE_CASES = ("low-speed/100nm_s", "reversal/sine_1um_0p5hz", "micro-step/20nm")
#: The registered model-based controllers every comparison runs (AACA first: the reference of every score).
MODEL_BASED = ("aaca", "pid", "aaca-cc", "aaca-afc", "aaca-cc-afc", "aaca-cc-afc-ef")
#: The controller each registered stack builds on (its do-no-harm reference).
BUILT_ON = {"aaca-cc": "aaca", "aaca-afc": "aaca", "aaca-cc-afc": "aaca-cc", "aaca-cc-afc-ef": "aaca-cc"}


def pretrained_models(version: int | None = None) -> list[Path]:
    """The model directories shipped in ``agents/pretrained`` (sorted).

    With ``version``, those trained for ``DDHLSResidual-v<version>`` only (their metadata's ``env_id``).
    """
    from ddhls_gym.agents.policy import model_env_version

    root = Path(__file__).resolve().parent / "pretrained"
    models = sorted(p.parent for p in root.glob("*/metadata.json"))
    return models if version is None else [m for m in models if model_env_version(m) == version]


def model_track(path: str | Path) -> str | None:
    """The track (:mod:`ddhls_gym.task.tracks`) of the model in ``path``, by its metadata; None for none."""
    from ddhls_gym.agents.model_files import read_metadata
    from ddhls_gym.agents.policy import model_env_kwargs
    from ddhls_gym.task.tracks import track_of

    meta = read_metadata(Path(path))
    return track_of(str(meta.get("env_id")), model_env_kwargs(dict(meta.get("env_kwargs") or {})))


def track_comparison(track: str, level: str | None = None, suites: Sequence[str] | None = None, plant: Any = None,
                     version: int | None = None, models: Sequence[str | Path] | None = None
                     ) -> tuple[list[str], str | None, int, list[Path]]:
    """The suites, plant, environment version and models of a comparison on ``track`` at ``level``.

    The level (``nominal`` by default) sets the suites and the plant; the models are the shipped ones of the
    track unless ``models`` are given, which must all belong to it.

    Raises
    ------
    ConfigError
        An unknown track or level, ``suites`` or ``plant`` given besides the level, another ``version``, or a
        model of another track (named).
    """
    from ddhls_gym.task.tracks import get_level, get_track

    spec, lv = get_track(track), get_level("nominal" if level is None else level)
    if suites:
        raise ConfigError(f"--track {track}: the level sets the suites ({list(lv.suites)} at {lv.name}); give "
                          "--level, not --suite")
    if plant is not None:
        raise ConfigError(f"--track {track}: the level sets the plant; give --level, not --plant")
    if version is not None and version != spec.env_version:
        raise ConfigError(f"--track {track} runs on {spec.env_id}, not environment version {version}")
    if models is None:
        chosen = [m for m in pretrained_models(spec.env_version) if model_track(m) == track]
    else:
        chosen = [Path(m) for m in models]
        for m in chosen:
            found = model_track(m)
            if found != track:
                raise ConfigError(f"--models {m}: a model of {'no track' if found is None else 'track ' + found}, "
                                  f"not of track {track}")
    return list(lv.suites), lv.plant_path(), spec.env_version, chosen


def _evaluate(job: tuple[Any, ...]) -> Any:
    if job[0] == "batch":
        return evaluate_batched(*job[1:])
    if job[0] == "bound":
        return evaluate_bound(*job[1:])
    return evaluate_controller(*job)


def evaluate_bound(cases: list[str], seeds: list[int], drive_mode: str = "dual", plant: Any = None,
                   version: int = 2) -> dict[str, Any]:
    """The reference controller's disturbance-free bound on every (case, seed) (:mod:`ddhls_gym.studies.score`)."""
    from ddhls_gym.studies.score import REFERENCE_CONTROLLER, reference_and_bound

    ref = reference_and_bound(cases, seeds, drive_mode=drive_mode, plant=plant, version=version, base_records=[])
    return {"label": "bound", "kind": "bound", "meta": {"controller": REFERENCE_CONTROLLER,
                                                       "bound_overrides": ref["bound_overrides"]},
            "records": ref["bound"], "traces": {}}


def compare_version(models: Sequence[str | Path], version: int | None = None) -> int:
    """The environment version of a comparison: ``version``, else the models' (all must agree), else the newest.

    Raises
    ------
    ModelMismatchError
        Models trained for different versions, or for another version than ``version``.
    """
    from ddhls_gym.agents.policy import ModelMismatchError, model_env_version
    from ddhls_gym.studies.evaluate import NEWEST_VERSION

    versions = {str(m): model_env_version(m) for m in models}
    found = sorted(set(versions.values()))
    if len(found) > 1:
        raise ModelMismatchError(f"models trained for different environment versions: {versions}")
    if version is None:
        return found[0] if found else NEWEST_VERSION
    if found and found[0] != version:
        raise ModelMismatchError(f"models trained for DDHLSResidual-v{found[0]}, not v{version}: retrain them")
    return version


def evaluate_controller(kind: str, path: str | None, cases: list[str], seeds: list[int], drive_mode: str = "dual",
                        plant: Any = None, version: int = 2) -> dict[str, Any]:
    """One registered controller (:mod:`ddhls_gym.task.controllers`) on every (case, seed) of version ``version``.

    ``kind`` is ``"aaca"``, ``"aaca-cc"``, ``"pid"``, ``"residual"`` with the model directory ``path``, or
    ``"law"``: the untrained law of the model in ``path`` (its environment configuration, zero output).
    Returns its label, metadata, JSON records and the traces of ``TRACE_CASES``.
    """
    from ddhls_gym.studies.evaluate import design_plant, env_id_of, evaluate_cases
    from ddhls_gym.task.controllers import controller_factory
    from ddhls_gym.task.tracks import track_of

    env_id = env_id_of(version, residual=True)
    if kind == "law":
        kwargs = controller_factory("residual", model=path, env_id=env_id)().env_kwargs

        def make() -> _ZeroOutput:
            return _ZeroOutput(env_id, kwargs)
    else:
        extra = {"env_id": env_id} if kind == "residual" else {}
        make = controller_factory(kind, design_plant(plant, version), drive_mode=drive_mode, model=path, **extra)
    label, meta = kind, {}
    if kind == "residual":
        policy = make()
        label, meta = policy.name, {"algo": policy.metadata["algo"], "group": policy.group,
                                    "base": base_of(policy.env_kwargs), "seed": policy.metadata.get("seed"),
                                    "path": str(path), "command": policy.metadata.get("command"),
                                    "track": track_of(env_id, policy.env_kwargs)}
    elif kind == "law":
        label = _law_group(kwargs)
        meta = {"algo": "law", "group": label, "base": base_of(kwargs), "seed": 0, "path": str(path),
                "command": None, "track": track_of(env_id, kwargs)}
    runs = evaluate_cases(make, cases, seeds, plant=plant, drive_mode=drive_mode, version=version)
    traces = {r.case: (r.time_s, r.reference_m, r.error_m) for r in runs
              if r.case in TRACE_CASES and r.seed == seeds[0]}
    return {"label": label, "kind": kind, "meta": meta, "records": [r.record() for r in runs], "traces": traces}


def _law_group(env_kwargs: dict[str, Any]) -> str:
    """The report's name of a configuration's untrained law: ``law``, ``law_cc`` or ``law_<base>``.

    ``law`` on AACA, ``law_cc`` on AACA+CC, ``law_<base>`` on another registered base.
    """
    base = base_of(env_kwargs)
    return {"aaca": "law", "aaca-cc": "law_cc"}.get(base, f"law_{base}")


def _has_law(env_kwargs: dict[str, Any]) -> bool:
    """Whether a configuration's zero output differs from its base alone (an untrained law to report)."""
    return bool(np.any(null_action(env_kwargs.get("residual_action", "torque")) != 0.0))


class _ZeroOutput:
    """A policy whose output is always zero, in the residual env of a configuration: its untrained law."""

    def __init__(self, env_id: str, env_kwargs: dict[str, Any]) -> None:
        self.env_id, self.env_kwargs = env_id, env_kwargs
        self._zero = np.zeros_like(null_action(env_kwargs.get("residual_action", "torque")))

    def reset(self, seed: int | None = None) -> None:
        del seed

    def act(self, observation: np.ndarray) -> np.ndarray:
        return self._zero.copy()

    def act_batch(self, observations: np.ndarray) -> np.ndarray:
        return np.zeros((len(observations), self._zero.size), dtype=np.float32)


class _ZeroResidual:
    """A zero residual in the residual env of a group: the group's base controller alone, stateless.

    ``DDHLSResidual`` with a zero residual reproduces its base controller's ``DDHLS`` evaluation bit for
    bit (``tests/envs/test_residual.py``), so AACA (or AACA+CC) runs as one more member of the residual
    models' batch on its base, with its law compiled over all rows.
    """

    def __init__(self, env_id: str, env_kwargs: dict[str, Any]) -> None:
        self.env_id, self.env_kwargs = env_id, env_kwargs
        self._null = null_action(env_kwargs.get("residual_action", "torque"))  # no residual torque

    def reset(self, seed: int | None = None) -> None:
        del seed

    def act(self, observation: np.ndarray) -> np.ndarray:
        return self._null.copy()

    def act_batch(self, observations: np.ndarray) -> np.ndarray:
        return np.tile(self._null, (len(observations), 1))


#: The residual env's ``aaca_gains`` whose zero residual on AACA (``base_controller="aaca"``) is each baseline.
_ZERO_RESIDUAL_OF = {"aaca": {}, "aaca-cc": {"cogging_compensation": True}}


def _zero_residual_is(kind: str, env_kwargs: dict[str, Any]) -> bool:
    """Whether a zero residual in the residual env of ``env_kwargs`` is the baseline ``kind`` (AACA or AACA+CC)."""
    return (kind in _ZERO_RESIDUAL_OF and env_kwargs.get("base_controller", "aaca") == "aaca"
            and env_kwargs.get("aaca_gains", {}) == _ZERO_RESIDUAL_OF[kind])


def evaluate_batched(members: list[tuple[str, str | None]], cases: list[str], seeds: list[int],
                     drive_mode: str = "dual", plant: Any = None, version: int = 2) -> list[list[dict[str, Any]]]:
    """Several controllers of one environment configuration on ``cases``, in one batched env per seed.

    ``members`` are ``(kind, path)`` pairs as :func:`evaluate_controller` takes them, all running in the
    same environment: the baselines together (``DDHLS-vN``), or residual models whose ``env_kwargs``
    agree (``DDHLSResidual-vN`` with one base controller and authority), with, optionally, that base
    controller itself (``"aaca"`` or ``"aaca-cc"``, run as a zero residual). Every (member, case) pair is
    a row of :func:`ddhls_gym.studies.evaluate.run_rows_batched`, so each record is the one
    :func:`evaluate_controller` gives, bit for bit, and the plants, base controllers and the policies'
    forward passes of all rows run in a few compiled calls per step. Returns each member's JSON records.

    Raises
    ------
    ValueError
        Residual models with different ``env_kwargs``, or a baseline that is not their base.
    """
    from ddhls_gym.studies.evaluate import design_plant, env_id_of, run_rows_batched
    from ddhls_gym.task.controllers import controller_factory

    design = design_plant(plant, version)
    env_id = env_id_of(version, residual=True)
    policies = {path: controller_factory("residual", model=path, env_id=env_id)()
                for kind, path in members if kind == "residual"}
    env_kwargs = next(iter(policies.values())).env_kwargs if policies else None
    if any(p.env_kwargs != env_kwargs for p in policies.values()):
        raise ValueError(f"{[p.path for p in policies.values()]}: residual models of different env_kwargs")
    controllers: list[Any] = []
    for kind, path in members:
        if kind == "residual":  # one policy acts on all of its rows at once (a recurrent one: a state per row)
            controllers += [policies[path]] * len(cases)
        elif kind == "law" and policies:  # the configuration's untrained law: a zero output in the same env
            controllers += [_ZeroOutput(env_id, env_kwargs)] * len(cases)
        elif policies:  # the group's base controller: a zero residual in the same env
            if env_kwargs is None or not _zero_residual_is(kind, env_kwargs):
                raise ValueError(f"{kind} is not the base controller of residuals with {env_kwargs}")
            controllers += [_ZeroResidual(env_id, env_kwargs)] * len(cases)
        else:  # a baseline in DDHLS-vN: a controller with state per row
            make = controller_factory(kind, design, drive_mode=drive_mode)
            controllers += [make() for _ in cases]
    records: list[list[dict[str, Any]]] = [[] for _ in members]
    for seed in seeds:
        runs = run_rows_batched(controllers, cases * len(members), seed, plant=plant, drive_mode=drive_mode,
                                env_id=env_id if policies else None, env_kwargs=env_kwargs, version=version)
        for i, run in enumerate(runs):
            records[i // len(cases)].append(run.record())
    return records


def _batch_groups(model_kwargs: dict[str, dict[str, Any]]) -> list[list[tuple[str, str | None]]]:
    """Controllers that share one environment configuration, at most ``BATCH_MODELS`` residuals per batch.

    ``model_kwargs`` maps each residual model directory to its ``env_kwargs``. Residual models are grouped
    by them; AACA and AACA+CC join the group they are the base of (as zero residuals), and a group with an
    untrained law (:func:`_has_law`) runs it as one more member; the other baselines run together in ``DDHLS-vN``.
    """
    groups: dict[str, list[tuple[str, str | None]]] = {}
    configs: dict[str, dict[str, Any]] = {}
    laws: dict[str, str] = {}
    for m, kwargs in model_kwargs.items():
        key = json.dumps(kwargs, sort_keys=True)
        groups.setdefault(key, []).append(("residual", m))
        configs[key] = kwargs
        if _has_law(kwargs):
            laws.setdefault(key, m)
    homes = {kind: next((k for k, kw in configs.items() if _zero_residual_is(kind, kw)), None)
             for kind in _ZERO_RESIDUAL_OF}
    plain = [(kind, None) for kind in MODEL_BASED if homes.get(kind) is None]
    out = []
    for key, members in groups.items():
        chunks = [members[i:i + BATCH_MODELS] for i in range(0, len(members), BATCH_MODELS)]
        # each base runs once, in the smallest batch of the first group it is the base of
        chunks[-1] += [(kind, None) for kind, home in homes.items() if home == key]
        if key in laws:
            chunks[-1].append(("law", laws[key]))
        out += chunks
    out.sort(key=len, reverse=True)  # the largest batches first, so that the workers finish together
    return [*out, plain] if plain else out


#: Most residual models in one batched job of the long cases (the two workers share several jobs).
BATCH_MODELS = 8


def _law_models(model_kwargs: dict[str, dict[str, Any]]) -> list[str]:
    """One model directory per environment configuration with an untrained law (the first of each)."""
    first: dict[str, str] = {}
    for m, kwargs in model_kwargs.items():
        if _has_law(kwargs):
            first.setdefault(json.dumps(kwargs, sort_keys=True), m)
    return list(first.values())


def run_compare(suites: Sequence[str] | None, models: Sequence[str | Path], out: str | Path,
                seeds: Sequence[int] = (0,), drive_mode: str = "dual", plant: Any = None, workers: int | None = None,
                progress: bool = True, version: int | None = None, track: str | None = None,
                level: str | None = None) -> dict[str, Any]:
    """Evaluate and write the report; return the ``results.json`` content.

    ``version``: the environment version (:func:`compare_version`: by default the models'). ``track`` and
    ``level``: the track and level the comparison is of (recorded in ``results.json``; :func:`track_comparison`
    gives its suites, plant, version and models).
    """
    from tqdm import tqdm

    from ddhls_gym.agents.model_files import read_learning_curve
    from ddhls_gym.agents.policy import ResidualPolicy
    from ddhls_gym.studies.evaluate import BATCH_MIN_S, case_duration_s, env_id_of
    from ddhls_gym.task.suites import list_cases, suites_for

    version = compare_version(models, version)
    suites = list(suites_for(version)) if suites is None else list(suites)
    out = Path(out)
    check_output_directory(out)
    suite_cases = {s: [c.name for c in list_cases(s, version)] for s in suites}
    cases = [c for s in suites for c in suite_cases[s]]
    # fail fast on a bad model (or learning curve), before any long evaluation
    model_kwargs = {str(m): ResidualPolicy.load(m, env_id=env_id_of(version, residual=True)).env_kwargs
                    for m in models}
    for m in models:
        read_learning_curve(Path(m))
    # the controllers of one environment configuration run together (``evaluate_batched``): the long cases in
    # one batch per group, the short ones in another (so that no row steps on long after its case ended); the
    # cases whose traces are plotted run one job per controller, which also gives each controller's metadata
    long = [c for c in cases if case_duration_s(c, version) >= BATCH_MIN_S]
    traced = [c for c in cases if c in TRACE_CASES and c not in long]
    short = [c for c in cases if c not in long and c not in traced]
    groups = _batch_groups(model_kwargs)
    batches = [(members, part) for part in (long, short) if part for members in groups]
    jobs: list[tuple[Any, ...]] = [("batch", members, part, list(seeds), drive_mode, plant, version)
                                   for members, part in batches]
    jobs.append(("bound", cases, list(seeds), drive_mode, plant, version))  # the reference's bound, every case
    jobs += [(kind, None, traced, list(seeds), drive_mode, plant, version) for kind in MODEL_BASED]
    jobs += [("residual", str(m), traced, list(seeds), drive_mode, plant, version) for m in models]
    jobs += [("law", m, traced, list(seeds), drive_mode, plant, version) for m in _law_models(model_kwargs)]
    workers = workers or min(len(jobs), os.cpu_count() or 1, 2)
    done = map_in_workers(_evaluate, jobs, workers,
                          partial(tqdm, total=len(jobs), desc="compare", disable=not progress))
    results = done[len(batches):]
    by_member = {(r["kind"], r["meta"].get("path")): r for r in results}
    for (members, _), records in zip(batches, done[:len(batches)], strict=True):
        for (kind, path), recs in zip(members, records, strict=True):
            by_member[(kind, path)]["records"] += recs
    order = {(c, s): i for i, (c, s) in enumerate((c, s) for c in cases for s in seeds)}
    for r in results:  # the records in case order, then seed, whichever job ran them
        r["records"].sort(key=lambda rec: order[(rec["case"], rec["seed"])])
    with staging_directory(out) as stage:
        report = write_report(results, list(suites), stage, list(seeds), drive_mode, plant,
                              [str(m) for m in models], version=version, submission=out.resolve().name,
                              track=track, level=level)
        replace_directory(stage, out)
    return report


def check_output_directory(out: Path) -> None:
    """``out`` must be new, empty, or a previous comparison's (it is replaced whole when the new one is done).

    Raises
    ------
    ConfigError
        ``out`` is a file, or a directory holding files that ``compare`` does not write.
    """
    if not out.exists():
        return
    if not out.is_dir():
        raise ConfigError(f"--out {out}: a file, not a directory")
    foreign = sorted(p.name for p in out.iterdir() if p.name not in REPORT_FILES)
    if foreign:
        raise ConfigError(f"--out {out}: holds {', '.join(foreign[:5])}{' …' if len(foreign) > 5 else ''}, which "
                          "compare does not write; the comparison replaces its directory whole, so give a new, "
                          "empty or earlier comparison's directory")


def write_report(results: list[dict[str, Any]], suites: list[str], out: Path, seeds: list[int], drive_mode: str,
                 plant: Any, models: list[str], version: int = 2, submission: str | None = None,
                 track: str | None = None, level: str | None = None) -> dict[str, Any]:
    """Statistics, ``results.json``, ``results.md``, ``leaderboard.md`` and plots from evaluated controllers.

    ``results`` hold AACA's and PID's (:func:`evaluate_controller`), optionally AACA+CC's, and residual
    models; ``models`` are their directories (for learning curves and the cogging analysis). ``submission``: the
    submission's name on the leaderboard (the final output directory's; default ``out``'s). ``track``, ``level``:
    the track and level of the comparison, if it is of one (recorded in ``results.json``).
    """
    from ddhls_gym.task.suites import list_cases

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    suite_cases = {s: [c.name for c in list_cases(s, version)] for s in suites}
    cases = [c for s in suites for c in suite_cases[s]]
    bound = next((r for r in results if r["kind"] == "bound"), None)
    baselines = {r["kind"]: r for r in results if r["kind"] not in ("residual", "law", "bound")}
    aaca = baselines["aaca"]
    residuals = [r for r in results if r["kind"] in ("residual", "law")]
    seen: dict[str, int] = {}
    for r in residuals:  # unique labels (two directories may hold models of the same algo and seed)
        seen[r["label"]] = seen.get(r["label"], 0) + 1
        if seen[r["label"]] > 1:
            r["label"] = f"{r['label']}#{seen[r['label']]}"
    algos: dict[str, list[dict[str, Any]]] = {}
    for r in residuals:  # grouped by training configuration (``name``; the algorithm by default)
        algos.setdefault(r["meta"].get("group", r["meta"]["algo"]), []).append(r)
    groups = {**{s: suite_cases[s] for s in suites}}
    headline = [s for s in HEADLINE_SUITES if s in suites]
    if len(headline) > 1:
        groups["+".join(headline)] = [c for s in headline for c in suite_cases[s]]
    model_based = [k for k in MODEL_BASED if k in baselines]
    table: dict[str, dict[str, Any]] = {}
    against: dict[str, dict[str, Any]] = {}
    strongest: dict[str, str] = {}
    for group, gcases in groups.items():
        a = case_matrix(aaca["records"], gcases)
        lower = case_matrix(bound["records"], gcases) if bound is not None else None
        members = {k: case_matrix(baselines[k]["records"], gcases)[None, :] for k in model_based}
        members.update({algo: np.stack([case_matrix(m["records"], gcases) for m in ms])
                        for algo, ms in algos.items()})
        row: dict[str, Any] = {}
        for name, scores in members.items():
            row[name] = aggregate(scores, a)
            if lower is not None:
                row[name].update(normalized_score(scores, a, lower))
        table[group] = row
        # the learned models against the strongest model-based controller of this group (lowest mean RMS)
        best = min(model_based, key=lambda k: float(members[k].mean()))
        strongest[group] = best
        ref = members[best][0]
        against[group] = {algo: aggregate(members[algo], ref) for algo in algos}
    per_case = {}
    base_scores = {k: case_matrix(baselines[k]["records"], cases) for k in baselines}
    # each model against its own base controller, and each registered stack against the controller it builds on
    stacked = [{"label": k, "meta": {"base": b}, "records": baselines[k]["records"]}
               for k, b in BUILT_ON.items() if k in baselines and b in baselines]
    for r in stacked + residuals:
        base = r["meta"].get("base", "aaca")
        ratio = case_matrix(r["records"], cases) / base_scores[base]
        worst = int(np.argmax(ratio))
        worse = [c for c, q in zip(cases, ratio, strict=True) if q > 1.05]
        per_case[r["label"]] = {"base": base, "worst_case": cases[worst], "worst_ratio_to_aaca": float(ratio[worst]),
                                "cases_worse_than_aaca_by_5pct": worse}
    analysis = {}
    if drive_mode == "dual" and plant is None:
        from ddhls_gym.agents.analysis import cogging_analysis
        from ddhls_gym.agents.policy import ResidualPolicy
        from ddhls_gym.studies.evaluate import env_id_of

        for members in algos.values():  # the first model of each algorithm
            if members[0]["kind"] == "law":
                continue
            policy = ResidualPolicy.load(members[0]["meta"]["path"], env_id=env_id_of(version, residual=True))
            analysis[members[0]["label"]] = cogging_analysis(policy)
    result = {"env_version": version, "suites": list(suites), "seeds": list(seeds), "drive_mode": drive_mode,
              "plant": None if plant is None else str(plant),
              "controllers": {r["label"]: {"kind": r["kind"], **r["meta"], "cases": r["records"]} for r in results},
              "reference_controller": "aaca",
              "bound": None if bound is None else {"controller": bound["meta"]["controller"],
                                                   "description": "the reference controller with every removable "
                                                                  "disturbance removed (ddhls-gym budget's bound)",
                                                   "overrides": bound["meta"]["bound_overrides"],
                                                   "cases": bound["records"]},
              "aggregates": table, "strongest_model_based": strongest, "against_strongest": against,
              "do_no_harm": per_case,
              "cogging_analysis": analysis}
    if track is not None:
        result["track"] = track
    if track is not None or level is not None:
        result["level"] = level or "nominal"
    write_json(out / "results.json", result)
    write_text(out / "results.md", markdown_table(result))
    from ddhls_gym.studies.leaderboard import HEADLINE, build_leaderboard, leaderboard_markdown

    # the leaderboard's headline table of this one submission (named by the output directory), as README shows it
    board = build_leaderboard([(submission or out.name, result)], track=track)
    write_text(out / "leaderboard.md", leaderboard_markdown(board, suites=[HEADLINE] if HEADLINE in table else None))
    from ddhls_gym.agents.report_plots import plot_learning_curves, plot_traces

    shown = [baselines[k] for k in model_based] + [m[0] for m in algos.values()]
    plot_traces({r["label"]: r["traces"] for r in shown}, out / "traces.png")
    plot_learning_curves(models, out / "learning_curves.png")
    return result


_LABELS = {"aaca": "AACA", "aaca-cc": "AACA+CC", "aaca-afc": "AACA+AFC", "aaca-cc-afc": "AACA+CC+AFC",
           "aaca-cc-afc-ef": "AACA+CC+AFC, error-feedback rounding",
           "ppo_cc": "PPO on AACA+CC", "ppo_v3": "PPO on AACA (v3 models)", "law": "untrained law on AACA",
           "law_cc": "untrained law on AACA+CC"}


def _ci(stat: dict[str, float], key: str, low: str, high: str, fmt: str) -> str:
    return f"{stat[key]:{fmt}} [{stat[low]:{fmt}}, {stat[high]:{fmt}}]"


def _score_cell(st: dict[str, Any]) -> str:
    if st.get("normalized_score") is None:
        return "—"
    return _ci(st, "normalized_score", "normalized_score_ci_low", "normalized_score_ci_high", ".3f")


def markdown_table(result: dict[str, Any]) -> str:
    """The report table: per suite and controller, mean, IQM [95 % CI], improvement, P(improvement), score, headroom."""
    bound = result.get("bound")
    lines = [f"Seeds {result['seeds']}, drive mode {result['drive_mode']}. RMS tracking error [nm] after the settling "
             "window. IQM and 95 % stratified-bootstrap CIs over training seeds; improvement = 1 − IQM(RMS / AACA's "
             "RMS); P(impr.) = probability that a run beats AACA on a case. Reference controller: AACA (score 0); "
             "bound: " + ("AACA with every removable disturbance removed (`ddhls-gym budget`'s bound; score 1); "
                         "normalised score = IQM of (RMS_AACA − RMS) / (RMS_AACA − RMS_bound) per case; headroom = "
                         "mean RMS − mean bound." if bound else "none."), "",
             "| suite | controller | runs | mean RMS | IQM RMS [95 % CI] | improvement over AACA [95 % CI] "
             "| P(improvement) [95 % CI] | worst case / AACA | normalised score [95 % CI] | headroom [nm] |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for group, row in result["aggregates"].items():
        for name, st in row.items():
            runs, p2 = f"{st['n_seeds']}×{st['n_cases']}", ".2f"
            room = f"{st['headroom_nm']:.2f}" if "headroom_nm" in st else "—"
            if name == "aaca":
                lines.append(f"| {group} | AACA | {runs} | {st['mean_rms_nm']:.2f} | {st['iqm_rms_nm']:.2f} "
                             f"| — | — | — | {_score_cell(st)} | {room} |")
                continue
            lines.append(f"| {group} | {_LABELS.get(name, name.upper())} | {runs} | {st['mean_rms_nm']:.2f} "
                         f"| {_ci(st, 'iqm_rms_nm', 'iqm_ci_low_nm', 'iqm_ci_high_nm', '.2f')} "
                         f"| {_ci(st, 'improvement', 'improvement_ci_low', 'improvement_ci_high', '+.1%')} "
                         f"| {_ci(st, 'probability_of_improvement', 'probability_ci_low', 'probability_ci_high', p2)} "
                         f"| {st['worst_case_ratio']:.2f} | {_score_cell(st)} | {room} |")
    if bound:
        lines += ["", "The bound per suite (AACA on each case with every removable disturbance removed):", "",
                  "| suite | AACA mean RMS [nm] | bound mean RMS [nm] | cases scored |", "|---|---|---|---|"]
        for group, row in result["aggregates"].items():
            st = row["aaca"]
            lines.append(f"| {group} | {st['base_rms_nm']:.2f} | {st['bound_rms_nm']:.2f} "
                         f"| {st['n_cases_scored']} of {st['n_cases']} |")
    if any(result.get("against_strongest", {}).values()):
        lines += ["", "The learned models against the strongest model-based controller of each suite (lowest mean "
                  "RMS among the registered baselines; improvement = 1 − IQM(RMS / its RMS)):", "",
                  "| suite | strongest model-based | controller | improvement [95 % CI] | P(beats it) [95 % CI] |",
                  "|---|---|---|---|---|"]
        for group, row in result["against_strongest"].items():
            best = _LABELS.get(result["strongest_model_based"][group], result["strongest_model_based"][group])
            for name, st in row.items():
                p_beat = _ci(st, 'probability_of_improvement', 'probability_ci_low', 'probability_ci_high', '.2f')
                lines.append(f"| {group} | {best} | {_LABELS.get(name, name.upper())} "
                             f"| {_ci(st, 'improvement', 'improvement_ci_low', 'improvement_ci_high', '+.1%')} "
                             f"| {p_beat} |")
    lines += ["", "Do no harm (each residual model's and each registered stack's worst case relative to the controller "
              "it builds on):", "",
              "| model | base | worst case | RMS / base's RMS | cases > 1.05 × base |", "|---|---|---|---|---|"]
    for name, d in result["do_no_harm"].items():
        base = _LABELS.get(d.get("base", "aaca"), "AACA")
        lines.append(f"| {name} | {base} | {d['worst_case']} | {d['worst_ratio_to_aaca']:.3f} "
                     f"| {len(d['cases_worse_than_aaca_by_5pct'])} |")
    if result.get("cogging_analysis"):
        lines += ["", "What the residual learned (`ddhls_gym.agents.analysis.cogging_analysis`; torques in N·m, "
                  "error amplitude at the cogging frequency in nm):", "",
                  "| model | case | ρ(τ_r, τ_cog) screw / nut | 36 Hz amplitude: residual / cogging, screw "
                  "| 36 Hz amplitude: residual / cogging, nut | phase to cogging screw / nut "
                  "| residual variance at 36 Hz screw / nut | residual RMS screw / nut "
                  "| error at 36 Hz: base → residual |", "|---|---|---|---|---|---|---|---|---|"]
        for name, a in result["cogging_analysis"].items():
            amp = {sh: f"{a[sh + '_residual_at_cogging_n_m']:.4f} / {a[sh + '_cogging_at_cogging_n_m']:.4f}"
                   for sh in ("screw", "nut")}
            lines.append(f"| {name} | {a['case']} | {a['screw_correlation']:+.2f} / {a['nut_correlation']:+.2f} "
                         f"| {amp['screw']} | {amp['nut']} "
                         f"| {a['screw_phase_to_cogging_deg']:+.0f}° / {a['nut_phase_to_cogging_deg']:+.0f}° "
                         f"| {a['screw_share_at_cogging']:.2f} / {a['nut_share_at_cogging']:.2f} "
                         f"| {a['screw_residual_rms_n_m']:.4f} / {a['nut_residual_rms_n_m']:.4f} "
                         f"| {a['aaca_error_at_cogging_nm']:.1f} → {a['residual_error_at_cogging_nm']:.1f} |")
    return "\n".join(lines) + "\n"
