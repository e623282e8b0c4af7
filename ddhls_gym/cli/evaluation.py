"""``ddhls-gym suites``, ``evaluate``, ``compare``, ``leaderboard`` and ``regime-map``: controllers on the benchmark."""

from __future__ import annotations

import argparse
import math
from pathlib import Path
from typing import Any

from ddhls_gym.atomic import write_json
from ddhls_gym.cli.arguments import output_file, plant_toml, positive_int, seed
from ddhls_gym.errors import ConfigError
from ddhls_gym.task.controllers import controller_names
from ddhls_gym.task.tracks import level_names, track_names

__all__ = ["add_parsers"]


def _cmd_suites(args: argparse.Namespace) -> int:
    from ddhls_gym.task.suites import SUITES_VERSION, list_cases, suites_for

    sets = suites_for(args.env_version)
    if args.suite:
        list_cases(args.suite, args.env_version)  # an unknown suite raises ConfigError naming it
    label = {1: "v0", 2: SUITES_VERSION}.get(args.env_version, f"v{args.env_version}")
    print(f"benchmark suites ({label}, run by DDHLS-v{args.env_version})")
    for suite, cases in sets.items():
        if args.suite and suite != args.suite:
            continue
        print(f"\n{suite} ({len(cases)} cases)")
        for case in cases:
            print(f"  {case.name:<48} {case.description}")
    if args.json:
        data = {"suites_version": label, "env_version": args.env_version,
                "suites": {suite: [c.name for c in cases] for suite, cases in sets.items()
                           if not args.suite or suite == args.suite}}
        write_json(args.json, data)
    return 0


def _cmd_evaluate(args: argparse.Namespace) -> int:
    from ddhls_gym.studies.evaluate import NEWEST_VERSION, design_plant, env_id_of, evaluate_cases, summarize
    from ddhls_gym.task.controllers import controller_factory
    from ddhls_gym.task.references import CsvReference
    from ddhls_gym.task.suites import list_cases

    version = args.env_version
    extra = {}
    if args.controller == "residual" and args.model:
        from ddhls_gym.agents.policy import model_env_version

        version = model_env_version(args.model) if version is None else version
        extra["env_id"] = env_id_of(version, residual=True)
    version = NEWEST_VERSION if version is None else version
    plant = design_plant(args.plant, version)
    reference = None
    cases: list[str] = []
    if args.reference:
        if args.score:
            raise ConfigError("--score needs --suite: the bound and the reference run on the suite's cases")
        reference = CsvReference(args.reference)  # validates the file up front
    else:
        cases = [c.name for c in list_cases(args.suite, version)]
    make = controller_factory(args.controller, plant, drive_mode=args.drive_mode, model=args.model, **extra)
    runs = evaluate_cases(make, cases, args.seeds, plant=plant if args.plant else None, drive_mode=args.drive_mode,
                          progress=not args.quiet, reference=reference, version=version)
    result = {"controller": args.controller, "env_version": version, "drive_mode": args.drive_mode,
              "cases": [r.record() for r in runs], "summary": summarize(runs)}
    print(f"{'case':<48} {'seed':>4} {'RMS [nm]':>10} {'max [nm]':>10} {'p95 [nm]':>10} term")
    for rec in result["cases"]:
        print(f"{rec['case']:<48} {rec['seed']:>4} {rec['rms_error_nm']:>10.2f} {rec['max_abs_error_nm']:>10.2f} "
              f"{rec['p95_abs_error_nm']:>10.2f} {'yes' if rec['terminated'] else 'no'}")
    print(f"summary: mean RMS {result['summary']['rms_error_nm']:.2f} nm, "
          f"largest max {result['summary']['max_abs_error_nm']:.2f} nm")
    if args.score:
        result["score"] = _score(args, runs, cases, plant, version)
    if args.json:
        write_json(args.json, result)
    if args.plot:
        from ddhls_gym.studies.plotting import plot_cases

        plot_cases(runs, args.plot)
        print(f"plot written to {args.plot}")
    return 0


def _cmd_compare(args: argparse.Namespace) -> int:
    from ddhls_gym.agents.compare import pretrained_models, run_compare, track_comparison
    from ddhls_gym.studies.evaluate import NEWEST_VERSION

    if args.baselines_only and args.models:
        raise ConfigError("--baselines-only runs no model: leave out --models")
    if args.level is not None and args.track is None:
        raise ConfigError("--level is a level of a track: give --track too")
    if args.full:
        from ddhls_gym.agents.full_comparison import full_comparison

        given = [flag for flag, value in (("--suite", args.suite), ("--models", args.models), ("--plant", args.plant),
                                          ("--env-version", args.env_version), ("--track", args.track),
                                          ("--baselines-only", args.baselines_only)) if value]
        if given:
            raise ConfigError(f"--full runs every track at every level: leave out {', '.join(given)}")
        boards = full_comparison(args.out, seeds=args.seeds, drive_mode=args.drive_mode, workers=args.workers,
                                 progress=not args.quiet)
        for level, path in boards.items():
            print(f"## {level}\n\n{path.read_text(encoding='utf-8')}")
        print(f"results in {args.out}/<level>/, leaderboards in {args.out}/leaderboard-<level>.md")
        return 0
    suites, plant, version = args.suite or None, args.plant, args.env_version
    if args.track is not None:
        suites, plant, version, models = track_comparison(args.track, args.level, suites, plant, version,
                                                          [] if args.baselines_only else args.models)
    else:
        shipped_version = NEWEST_VERSION if args.env_version is None else args.env_version
        models = [] if args.baselines_only else args.models if args.models else pretrained_models(shipped_version)
    run_compare(suites, models, args.out, seeds=args.seeds, drive_mode=args.drive_mode, plant=plant,
                workers=args.workers, progress=not args.quiet, version=version, track=args.track, level=args.level)
    print((Path(args.out) / "results.md").read_text(encoding="utf-8"))
    print(f"results in {args.out}/results.json, results.md, traces.png, learning_curves.png")
    return 0


def _cmd_leaderboard(args: argparse.Namespace) -> int:
    from ddhls_gym.atomic import write_text
    from ddhls_gym.studies.leaderboard import build_leaderboard, leaderboard_markdown, load_results, plot_profiles

    board = build_leaderboard(load_results(args.results), track=args.track)
    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise ConfigError(f"--out {out}: a file, not a directory")
    out.mkdir(parents=True, exist_ok=True)
    table = leaderboard_markdown(board)
    write_text(out / "leaderboard.md", table)
    write_json(out / "leaderboard.json", board)
    plot_profiles(board, out / "profile.png")
    print(table)
    print(f"leaderboard in {out}/leaderboard.md, leaderboard.json, profile.png")
    return 0


def _cmd_regime_axes(args: argparse.Namespace) -> int:
    from ddhls_gym.studies.regime_axes import VERSION, axis_rows, plot_axes, strongest_controllers, summarize_axes

    strongest = strongest_controllers()
    print(f"strongest registered controller on the validation references: dual {strongest['dual']}, "
          f"single {strongest['single']}")
    rows = axis_rows(strongest, progress=not args.quiet)
    summary = summarize_axes(rows, strongest)
    print(f"dual vs single drive on DDHLS-v{VERSION} (seed 0), one axis at a time from the nominal condition: "
          "RMS error [nm] after the settling window")
    print(f"{'axis':>24} {'level':>44} {'dual':>8} {'single':>8} {'dual/single':>11} {'wins':>6}")
    for r in summary:
        level = f"{r['level']:g}" if isinstance(r["level"], float) else str(r["level"])
        print(f"{r['axis']:>24} {level:>44} {r['dual_rms_error_nm']:>8.2f} {r['single_rms_error_nm']:>8.2f} "
              f"{r['dual_over_single']:>11.3f} {r['winner']:>6}")
    wins = sum(r["winner"] == "dual" for r in summary)
    print(f"dual drive wins {wins} of {len(summary)} conditions")
    if args.json:
        write_json(args.json, {"env_id": f"ddhls_gym/DDHLS-v{VERSION}", "map": "axes", "strongest": strongest,
                               "rows": rows, "summary": summary})
    if args.plot:
        plot_axes(summary, args.plot)
        print(f"plot written to {args.plot}")
    return 0


def _cmd_regime_map(args: argparse.Namespace) -> int:
    if not args.grid:
        if args.quick:
            raise ConfigError("--quick is an option of --grid (the axes map is already short)")
        return _cmd_regime_axes(args)
    from ddhls_gym.studies.regime_map import (
        BIAS_SPEEDS_RPM,
        CONTROLLERS,
        FEEDS_M_S,
        MOTOR_CLASS_NAMES,
        plot_regime_map,
        regime_rows,
        summarize_regimes,
    )

    feeds = FEEDS_M_S if not args.quick else FEEDS_M_S[::3]
    classes = MOTOR_CLASS_NAMES
    biases = BIAS_SPEEDS_RPM if not args.quick else BIAS_SPEEDS_RPM[::2]
    controllers = CONTROLLERS if not args.quick else ("pid", "aaca")
    rows = regime_rows(feeds, classes, biases, controllers, progress=not args.quiet)
    summary = summarize_regimes(rows)
    print("dual vs single drive on DDHLS-v2 (seed 0): RMS error [nm] after the settling window")
    print(f"{'controller':>10} {'motors':>12} {'feed':>9} {'bias':>8} {'dual':>9} {'single':>9} {'dual/single':>11} "
          f"{'wins':>6}")
    for r in summary:
        rpm = r["bias_rad_s"] * 30.0 / math.pi
        print(f"{r['controller']:>10} {r['motor_class']:>12} {r['feed_m_s'] * 1e9:>6.0f}nm/s {rpm:>5.0f}rpm "
              f"{r['dual_rms_error_nm']:>9.2f} {r['single_rms_error_nm']:>9.2f} {r['dual_over_single']:>11.3f} "
              f"{r['winner']:>6}")
    wins = sum(r["winner"] == "dual" for r in summary)
    print(f"dual drive wins {wins} of {len(summary)} conditions")
    if args.json:
        write_json(args.json, {"env_id": "ddhls_gym/DDHLS-v2", "rows": rows, "summary": summary})
    if args.plot:
        plot_regime_map(rows, args.plot)
        print(f"heat map written to {args.plot}")
    return 0


def _score(args: argparse.Namespace, runs: Any, cases: list[str], plant: Any, version: int) -> dict[str, Any]:
    """The normalised score against the reference controller and its bound (``ddhls_gym.studies.score``); printed."""
    import numpy as np

    from ddhls_gym.studies.score import REFERENCE_CONTROLLER, case_matrix, reference_and_bound
    from ddhls_gym.studies.statistics import normalized_score

    records = [r.record() for r in runs]
    own = records if args.controller == REFERENCE_CONTROLLER else None
    ref = reference_and_bound(cases, args.seeds, drive_mode=args.drive_mode, plant=plant if args.plant else None,
                              version=version, base_records=own)
    matrix = np.array([[next(r["rms_error_nm"] for r in records if r["case"] == c and r["seed"] == s)
                        for c in cases] for s in args.seeds])
    score = normalized_score(matrix, case_matrix(ref["base"], cases), case_matrix(ref["bound"], cases))
    score.update({"reference": REFERENCE_CONTROLLER, "bound": f"{REFERENCE_CONTROLLER} with every removable "
                  "disturbance removed", "bound_overrides": ref["bound_overrides"],
                  "unscored_cases": [cases[i] for i in score["unscored_cases"]]})
    value = "none" if score["normalized_score"] is None else (
        f"{score['normalized_score']:.3f} [{score['normalized_score_ci_low']:.3f}, "
        f"{score['normalized_score_ci_high']:.3f}]")
    print(f"normalised score {value} (0 = {REFERENCE_CONTROLLER.upper()} at "
          f"{score['base_rms_nm']:.2f} nm, 1 = its disturbance-free bound at {score['bound_rms_nm']:.2f} nm; "
          f"{score['n_cases_scored']} of {len(cases)} cases scored), headroom {score['headroom_nm']:.2f} nm")
    return score


def add_parsers(sub: Any) -> None:
    """Register this group's sub-commands on ``sub`` (the parser's sub-parsers)."""
    sts = sub.add_parser("suites", help="list the benchmark suites and their cases")
    sts.add_argument("--suite", help="only this suite")
    sts.add_argument("--env-version", type=int, choices=(1, 2, 3), default=2,
                     help="the suites of DDHLS-v2 (default), of DDHLS-v3 (the v2 suites) or of the deprecated "
                          "DDHLS-v1")
    sts.add_argument("--json", type=output_file, help='write {"suites": {suite: [case, ...]}} as JSON')
    sts.set_defaults(func=_cmd_suites)
    ev = sub.add_parser("evaluate", help="evaluate a controller on a suite or a reference CSV")
    ev.add_argument("--controller", choices=controller_names(), required=True,
                    help="a baseline (aaca-cc: AACA with adaptive cogging compensation, not in the paper; "
                         "aaca-afc, aaca-cc-afc: with adaptive feedforward cancellation of the motor harmonics), "
                         "or a residual policy on top of AACA (with --model)")
    ev.add_argument("--model", help="residual model directory (e.g. agents/pretrained/ppo_seed0)")
    src = ev.add_mutually_exclusive_group(required=True)
    src.add_argument("--suite", help="suite name (see `ddhls-gym suites`)")
    src.add_argument("--reference", help="reference CSV with header time_s,position_m")
    ev.add_argument("--plant", type=plant_toml, help="plant TOML file (applied under each case's plant condition)")
    ev.add_argument("--drive-mode", choices=["dual", "single"], default="dual")
    ev.add_argument("--env-version", type=int, choices=(1, 2, 3),
                    help="environment version (default: 2; a residual model's own version); 3 runs DDHLS-v3 "
                         "(4 kHz servo loop, the drive's mechanisms); 1 the deprecated DDHLS-v1 and its suites")
    ev.add_argument("--seeds", nargs="+", type=seed, default=[0], help="seeds, >= 0 (default: 0)")
    ev.add_argument("--json", type=output_file, help="write results as JSON")
    ev.add_argument("--plot", type=output_file, help="write a PNG of reference, position and error per case")
    ev.add_argument("--score", action="store_true",
                    help="also run AACA and its disturbance-free bound on the suite and report the normalised score "
                         "(0 = AACA, 1 = the bound) with its 95 %% CI over seeds and cases, and the headroom in nm")
    ev.add_argument("--quiet", action="store_true", help="no progress bar")
    ev.set_defaults(func=_cmd_evaluate)
    cmp_ = sub.add_parser("compare", help="AACA, PID and residual models on the suites: JSON, Markdown, plots")
    cmp_.add_argument("--suite", nargs="+", help="suites (default: every suite of the environment version)")
    cmp_.add_argument("--models", nargs="+",
                      help="model directories (default: the shipped agents/pretrained/* of the environment version)")
    cmp_.add_argument("--out", default="compare-results", help="output directory")
    cmp_.add_argument("--seeds", nargs="+", type=seed, default=[0], help="evaluation seeds, >= 0 (default: 0)")
    cmp_.add_argument("--drive-mode", choices=["dual", "single"], default="dual")
    cmp_.add_argument("--plant", type=plant_toml, help="plant TOML file")
    cmp_.add_argument("--workers", type=positive_int, help="processes (default: min(2, cores))")
    cmp_.add_argument("--env-version", type=int, choices=(1, 2, 3),
                      help="environment version (default: the models'; 2 without models); the shipped models run "
                           "on v2, so v3 takes --baselines-only or models trained for DDHLSResidual-v3")
    cmp_.add_argument("--baselines-only", action="store_true",
                      help="the registered model-based controllers and the bound only, no residual model")
    cmp_.add_argument("--track", choices=track_names(),
                      help="compare the models of one track (docs/benchmark.md, Tracks) at one of its levels: the "
                           "level sets the suites and the plant, the track the environment version and, without "
                           "--models, the shipped models of the track")
    cmp_.add_argument("--level", choices=level_names(), help="the track's level (default: nominal)")
    cmp_.add_argument("--full", action="store_true",
                      help="the whole leaderboard: every track's shipped models at every level, one comparison "
                           "per level into --out/<level>/ and its leaderboard --out/leaderboard-<level>.md; "
                           "finished levels are kept")
    cmp_.add_argument("--quiet", action="store_true", help="no progress bar")
    cmp_.set_defaults(func=_cmd_compare)
    lb = sub.add_parser("leaderboard", help="one table and a performance profile from compare's results.json files "
                        "(from any machine; validated against the shipped schema)")
    lb.add_argument("--results", nargs="+", required=True, help="results.json files, or directories holding one")
    lb.add_argument("--out", required=True, help="output directory: leaderboard.md, leaderboard.json, profile.png")
    lb.add_argument("--track", choices=track_names(),
                    help="only the entries of this track and the registered (model-based) controllers")
    lb.set_defaults(func=_cmd_leaderboard)
    rm = sub.add_parser("regime-map", help="single vs dual drive, each with its strongest controller, on DDHLS-v3 "
                        "along reference, feed, motor class, screw-support friction, servo rate, torque interface "
                        "and bias speed (JSON and a plot); --grid: the motor class x feed x bias grid on DDHLS-v2")
    rm.add_argument("--json", type=output_file, help="write the rows and the dual/single summary as JSON")
    rm.add_argument("--plot", type=output_file, help="write the plot (PNG)")
    rm.add_argument("--grid", action="store_true",
                    help="the grid of motor class, feed, bias speed and controller (PID, AACA, AACA+CC) on DDHLS-v2")
    rm.add_argument("--quick", action="store_true", help="with --grid: two feeds, two bias speeds, PID and AACA only")
    rm.add_argument("--quiet", action="store_true", help="no progress bar")
    rm.set_defaults(func=_cmd_regime_map)
