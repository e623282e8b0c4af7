"""The ``ddhls-gym`` command line. Nothing in the package imports this module."""

from __future__ import annotations

import argparse
import importlib.util
import math
import signal
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import NoReturn

import numpy as np

from ddhls_gym.atomic import write_json
from ddhls_gym.controllers import controller_names
from ddhls_gym.errors import DDHLSError
from ddhls_gym.workers import Interrupted, stop_on_signals

FEEDS = {"100nm_s": 100e-9, "200nm_s": 200e-9, "500nm_s": 500e-9, "1um_s": 1e-6, "2um_s": 2e-6, "5um_s": 5e-6,
         "10um_s": 10e-6, "30um_s": 30e-6, "100um_s": 100e-6, "300um_s": 300e-6}


def _parse_feed(text: str) -> float:
    if text in FEEDS:
        return FEEDS[text]
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"feed {text!r}: use m/s (e.g. 1e-7) or one of {list(FEEDS)}") from None
    if not np.isfinite(value) or value <= 0:
        raise argparse.ArgumentTypeError(f"feed {text!r}: must be a positive finite speed in m/s")
    return value


def _cmd_simulate(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from ddhls_gym.baselines import CascadeGains, FixedGainCascade
    from ddhls_gym.metrics import velocity_cov
    from ddhls_gym.physics import Plant
    from ddhls_gym.physics.config import plant_params_from
    from ddhls_gym.references import ConstantFeed
    from ddhls_gym.simulate import run_closed_loop

    params = plant_params_from(args.plant)
    if args.no_cogging:
        params = params.replace(**{f"{m}.{k}": 0.0 for m in ("screw_motor", "nut_motor")
                                   for k in ("cogging_amplitude_n_m", "ripple_fraction")})
    gains = CascadeGains() if args.gains == "default" else CascadeGains(kp=3.0, ki=30.0, kd=0.05)
    modes = ["dual", "single"] if args.drive_mode == "both" else [args.drive_mode]
    rows, traces = [], {}
    jobs = [(feed, mode) for feed in args.feeds for mode in modes]
    for feed, mode in tqdm(jobs, desc="simulate", disable=args.quiet):
        plant = Plant(params, drive_mode=mode)
        bias = args.bias if mode == "dual" else 0.0
        plant.reset(omega_screw=bias, omega_nut=bias)
        ref = ConstantFeed(feed, duration_s=args.duration, ramp_s=0.5)
        ctrl = FixedGainCascade(params, ref, bias_rad_s=bias, drive_mode=mode, screw=gains, nut=gains)
        res = run_closed_loop(plant, ctrl.act, ref)
        mask = res.window(args.settle)
        err = res.error_m[mask]
        rows.append({"feed_m_s": feed, "drive_mode": mode, "rms_error_nm": float(np.sqrt(np.mean(err**2)) * 1e9),
                     "max_abs_error_nm": float(np.max(np.abs(err)) * 1e9),
                     "velocity_cov": velocity_cov(res.time_s[mask], res.position_m[mask], window_s=0.01)})
        traces[(feed, mode)] = res
    print(f"closed loop, fixed-gain cascade ({args.gains} gains: Kp={gains.kp}, Ki={gains.ki}, Kd={gains.kd}), "
          f"bias {args.bias:.3g} rad/s, {args.duration:g} s runs, metrics after {args.settle:g} s"
          + (", cogging off" if args.no_cogging else ""))
    print(f"{'feed':>10} {'drive':>6} {'RMS err [nm]':>13} {'max err [nm]':>13} {'vel. CoV':>9}")
    for r in rows:
        print(f"{r['feed_m_s'] * 1e9:>7.0f}nm/s {r['drive_mode']:>6} {r['rms_error_nm']:>13.2f} "
              f"{r['max_abs_error_nm']:>13.2f} {r['velocity_cov']:>9.3f}")
    if args.json:
        write_json(args.json, {"gains": args.gains, "no_cogging": args.no_cogging, "runs": rows})
    if args.plot:
        from ddhls_gym.plotting import plot_closed_loop

        plot_closed_loop(traces, args.plot)
        print(f"plot written to {args.plot}")
    return 0


def _cmd_bench(args: argparse.Namespace) -> int:
    from ddhls_gym.bench import run_bench, run_plant_bench

    if args.plant is not None:
        from ddhls_gym.physics.config import load_plant_params

        params = load_plant_params(args.plant)
        if args.substeps is not None:
            params = params.replace(**{"integrator.substeps": args.substeps})
        result = run_plant_bench(params, quick=args.quick)
        result["plant"] = str(args.plant)
    else:
        result = run_bench(quick=args.quick, substeps=args.substeps, env_version=args.env_version)
    if args.no_training or args.plant is not None:
        pass
    elif importlib.util.find_spec("stable_baselines3") is None:
        print("(PPO training figures skipped: stable-baselines3 is not installed; pip install -e '.[agents]')")
    else:
        from ddhls_gym.agents.bench_training import ppo_training_rates
        from ddhls_gym.bench import env_ids

        result.update(ppo_training_rates(quick=args.quick, env_id=env_ids(args.env_version)[1]))
    for key, value in result.items():
        print(f"{key:>34}: {value:.4g}" if isinstance(value, float) else f"{key:>34}: {value}")
    if args.json:
        write_json(args.json, result)
    return 0


def _cmd_verify(args: argparse.Namespace) -> int:
    try:
        import scipy  # noqa: F401
    except ImportError:
        print("ddhls-gym verify needs scipy: pip install 'ddhls-gym[dev]'", file=sys.stderr)
        return 2
    from ddhls_gym.verify import accuracy_table, convergence_orders

    params = None
    if args.plant is not None:
        from ddhls_gym.physics.config import load_plant_params

        params = load_plant_params(args.plant)
    model = (params.drivetrain.model if params is not None else "rigid")
    subs = tuple(args.substeps)
    print(f"kernel vs solve_ivp(Radau, rtol={args.rtol:g}), {args.duration:g} s closed loop, ZOH at 1 ms, "
          f"{model} drive train" + (f" ({args.plant})" if args.plant else "")
          + "; thermal nodes frozen, torque resolution off (a quantised command is discontinuous)")
    print(f"{'substeps':>8} {'feed':>10} {'RMS diff [nm]':>14} {'max diff [nm]':>14}")
    rows = accuracy_table(duration=args.duration, substeps=subs, rtol=args.rtol, params=params)
    for row in rows:
        print(f"{row['substeps']:>8} {row['feed_m_s'] * 1e9:>7.0f}nm/s {row['rms_diff_nm']:>14.4f} "
              f"{row['max_diff_nm']:>14.4f}")
    conv_subs = (2, 4, 8)
    errors, orders = convergence_orders(substeps=conv_subs, params=params)
    print("self-convergence at 1 um/s (2, 4, 8 vs 128 sub-steps): RMS errors [nm] "
          + ", ".join(f"{e * 1e9:.4f}" for e in errors) + "; observed orders " + ", ".join(f"{o:.2f}" for o in orders))
    if args.json:
        report = {"plant": args.plant, "drivetrain_model": model, "rtol": args.rtol, "duration_s": args.duration,
                  "cases": rows,
                  "self_convergence": {"feed_m_s": 1e-6, "substeps": list(conv_subs), "reference_substeps": 128,
                                       "rms_error_nm": [e * 1e9 for e in errors], "observed_orders": orders}}
        write_json(args.json, report)
    return 0


def _cmd_mechanisms(args: argparse.Namespace) -> int:
    from ddhls_gym.mechanisms import run_study
    from ddhls_gym.physics.config import plant_params_from

    report = run_study(plant_params_from(args.plant), quick=args.quick)
    print("fixed-gain cascade, pole-placement gains at the bandwidth; RMS error [nm] after 1 s, mean over the "
          "feeds (unstable: error above 10 um)")
    print(f"{'drive train':>16} {'drive':>6} {'best bandwidth':>15} {'its RMS [nm]':>13} {'highest stable':>15}")
    for r in report["achievable_bandwidth"]:
        best = "-" if r["best_bandwidth_hz"] is None else f"{r['best_bandwidth_hz']:.0f} Hz"
        rms = "-" if r["best_mean_rms_error_nm"] is None else f"{r['best_mean_rms_error_nm']:.2f}"
        top = "-" if r["highest_stable_bandwidth_hz"] is None else f"{r['highest_stable_bandwidth_hz']:.0f} Hz"
        print(f"{r['drive_train']:>16} {r['drive_mode']:>6} {best:>15} {rms:>13} {top:>15}")
    print("\nzero crossings: max error of a start from rest and near reversals, RMS of the sinusoid [nm]")
    print(f"{'drive train':>16} {'bandwidth':>9} {'variant':>22} {'drive':>6} {'start max':>10} {'reversal max':>13} "
          f"{'sine RMS':>9}")
    for r in report["zero_crossing"]:
        print(f"{r['drive_train']:>16} {r['bandwidth_hz']:>6.0f} Hz {r['variant']:>22} {r['drive_mode']:>6} "
              f"{r['start_max_abs_error_nm']:>10.1f} {r['reversal_max_abs_error_nm']:>13.1f} "
              f"{r['sinusoid_rms_error_nm']:>9.1f}")
    if args.json:
        write_json(args.json, report)
    return 0


def _cmd_regime_map(args: argparse.Namespace) -> int:
    from ddhls_gym.regime_map import (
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


def _cmd_suites(args: argparse.Namespace) -> int:
    from ddhls_gym.suites import SUITES_VERSION, list_cases, suites_for

    sets = suites_for(args.env_version)
    if args.suite:
        list_cases(args.suite, args.env_version)  # an unknown suite raises ConfigError naming it
    label = SUITES_VERSION if args.env_version == 2 else "v0"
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
    from ddhls_gym.controllers import controller_factory
    from ddhls_gym.evaluate import NEWEST_VERSION, design_plant, env_id_of, evaluate_cases, summarize
    from ddhls_gym.references import CsvReference
    from ddhls_gym.suites import list_cases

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
    if args.json:
        write_json(args.json, result)
    if args.plot:
        from ddhls_gym.plotting import plot_cases

        plot_cases(runs, args.plot)
        print(f"plot written to {args.plot}")
    return 0


def _cmd_train(args: argparse.Namespace) -> int:
    from ddhls_gym.agents.train import train

    train(args.algo, args.timesteps, args.seed, args.out, args.config, progress=not args.quiet)
    return 0


def _cmd_compare(args: argparse.Namespace) -> int:
    from ddhls_gym.agents.compare import pretrained_models, run_compare

    models = args.models if args.models else pretrained_models()
    result = run_compare(args.suite or None, models, args.out, seeds=args.seeds, drive_mode=args.drive_mode,
                         plant=args.plant, workers=args.workers, progress=not args.quiet, version=args.env_version)
    print((__import__("pathlib").Path(args.out) / "results.md").read_text(encoding="utf-8"))
    print(f"results in {args.out}/results.json, results.md, traces.png, learning_curves.png")
    del result
    return 0


def _cmd_search(args: argparse.Namespace) -> int:
    from ddhls_gym.agents.search import run

    return run(args)


def _cmd_sweep(args: argparse.Namespace) -> int:
    from ddhls_gym.agents.sweep import load_sweep, run_sweep

    config = load_sweep(args.config)
    report = run_sweep(config, args.out, backend=args.backend, address=args.address, resume=args.resume,
                       progress=not args.quiet)
    status = report["sweep"]
    print((__import__("pathlib").Path(args.out) / "results.md").read_text(encoding="utf-8"))
    print(f"sweep {status['name']} ({status['backend']}): {len(status['ran'])} trials run, "
          f"{len(status['skipped_finished'])} finished ones kept, {len(status['errors'])} failed")
    for name, err in status["errors"].items():
        print(f"  FAILED {name}: {err}")
    return 1 if status["errors"] else 0


def _cmd_identify(args: argparse.Namespace) -> int:
    from ddhls_gym.physics.config import plant_params_from

    if args.accuracy:
        from ddhls_gym.acrfim_study import accuracy_markdown, identify_perturbed_plants

        if args.plant or args.params_out or args.plot:
            raise DDHLSError("--accuracy runs the three built-in plants; --plant, --params-out and --plot "
                             "are for a single identification")
        results = identify_perturbed_plants(seed=args.seed, quick=args.quick, progress=not args.quiet)
        print(accuracy_markdown(results))
        if args.json:
            write_json(args.json, {n: r.to_json_dict() for n, r in results.items()})
        return 0
    params = plant_params_from(args.plant)
    if args.aaca:
        from ddhls_gym.acrfim_study import aaca_from_identified

        summary = aaca_from_identified(params, suite=args.suite, quick=args.quick, progress=not args.quiet,
                                       plant=params if args.plant else None)
        print("| AACA started from | mean RMS [nm] | max abs [nm] | vs true |")
        print("|---|---|---|---|")
        for name, s in summary.items():
            print(f"| {name} | {s['rms_error_nm']:.2f} | {s['max_abs_error_nm']:.1f} | "
                  f"{s['rms_error_nm'] / summary['true']['rms_error_nm']:.3f} |")
        if args.json:
            write_json(args.json, summary)
        return 0
    from ddhls_gym.baselines.acrfim.identify import identify

    result = identify(params, seed=args.seed, progress=not args.quiet, quick=args.quick)
    print(result.markdown_table())
    result.write_outputs(params, args.json, args.params_out, args.plot)
    if args.params_out:
        print(f"identified parameters written to {args.params_out} (AACA reads them: "
              f"gym.make('ddhls_gym/DDHLSResidual-v2', aaca_params=...) or AACAController(load_plant_params(...)))")
    if args.plot:
        print(f"plot written to {args.plot}")
    return 0


def _print_tuning(rows: list[dict], key: str, label: str, chosen: float, version: int) -> None:
    from ddhls_gym.baselines.tuned import TUNED

    default = getattr(TUNED[f"v{version}"], key)
    print(f"{label:>14} {'mean RMS [nm]':>14} {'terminated':>10} {'admissible':>10}")
    for r in rows:
        print(f"{r[key]:>14g} {r['mean_rms_error_nm']:>14.2f} {r['terminated']!s:>10} {r['admissible']!s:>10}")
    print(f"chosen: {chosen:g} (the v{version} plant's tuned value in ddhls_gym.baselines.tuned: {default:g})")


def _cmd_tune_pid(args: argparse.Namespace) -> int:
    from ddhls_gym.tuning import tune_pid

    chosen, rows = tune_pid(version=args.env_version)
    _print_tuning(rows, "bandwidth_hz", "bandwidth [Hz]", chosen, args.env_version)
    return 0


def _cmd_tune_aaca(args: argparse.Namespace) -> int:
    from ddhls_gym.tuning import tune_aaca, tune_aaca_cogging

    if args.cogging:
        chosen, rows = tune_aaca_cogging(version=args.env_version)
        _print_tuning(rows, "cogging_rate", "cogging rate [1/s]", chosen, args.env_version)
        return 0
    chosen, rows = tune_aaca(version=args.env_version)
    _print_tuning(rows, "adaptation_rate", "rate [1/s]", chosen, args.env_version)
    return 0


def _cmd_params(args: argparse.Namespace) -> int:
    from ddhls_gym.physics.config import dump_plant_params, plant_params_from
    from ddhls_gym.physics.paramdoc import parameter_table_markdown

    params = plant_params_from(args.plant)
    print(parameter_table_markdown(params) if args.markdown else dump_plant_params(params), end="")
    return 0


def _int_type(low: int, high: int | None = None) -> Callable[[str], int]:
    """An argparse type: an integer in ``[low, high]``."""
    what = ("a positive integer" if low == 1 and high is None else
            f"an integer in [{low}, {high}]" if high is not None else f"an integer >= {low}")

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text}: must be {what}") from None
        if value < low or (high is not None and value > high):
            raise argparse.ArgumentTypeError(f"{text}: must be {what}")
        return value

    return parse


def _float_type(low: float | None = None, *, low_open: bool = False) -> Callable[[str], float]:
    """An argparse type: a finite number, ``> low`` (``low_open``) or ``>= low``."""
    what = "a finite number" if low is None else f"a finite number {'>' if low_open else '>='} {low:g}"

    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text}: must be {what}") from None
        if not np.isfinite(value) or (low is not None and (value < low or (low_open and value == low))):
            raise argparse.ArgumentTypeError(f"{text}: must be {what}")
        return value

    return parse


_positive_int = _int_type(1)
_seed = _int_type(0, 2**32 - 1)  # numpy's seed range
_positive_float = _float_type(0.0, low_open=True)
_non_negative_float = _float_type(0.0)
_finite_float = _float_type()


def _plant_toml(text: str) -> str:
    """An argparse type: a plant TOML file that loads (checked before any work); returns the path."""
    from ddhls_gym.physics.config import load_plant_params

    try:
        load_plant_params(text)
    except DDHLSError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None
    return text


def _output_file(text: str) -> str:
    """An argparse type: a file path to write at the end of a run, checked before the run starts."""
    path = Path(text)
    if path.is_dir():
        raise argparse.ArgumentTypeError(f"{text}: is a directory, expected a file path")
    parent = path.parent
    if not parent.is_dir():
        raise argparse.ArgumentTypeError(f"{text}: directory {str(parent)!r} does not exist")
    return text


class _Parser(argparse.ArgumentParser):
    """An argument parser whose usage errors are one line ``ddhls-gym: error: ...`` (exit status 2)."""

    def error(self, message: str) -> NoReturn:
        """Print the one-line error (naming the sub-command and the argument) and exit with status 2."""
        command = self.prog.removeprefix("ddhls-gym").strip()
        where = f"{command}: " if command else ""
        self.exit(2, f"ddhls-gym: error: {where}{_one_line(message)}; see '{self.prog} --help'\n")


def _one_line(text: str) -> str:
    """``text`` with its lines joined by ``; `` (an error is reported on a single line)."""
    return "; ".join(line.strip() for line in str(text).splitlines() if line.strip())


def _toml_decode_error() -> type[Exception]:
    if sys.version_info >= (3, 11):
        import tomllib
    else:  # pragma: no cover
        import tomli as tomllib
    return tomllib.TOMLDecodeError


def _user_error_types() -> tuple[type[BaseException], ...]:
    """The exception types that report a user error (bad input), not a bug in ddhls-gym."""
    types: list[type[BaseException]] = [DDHLSError, FileNotFoundError, FileExistsError, IsADirectoryError,
                                        NotADirectoryError, PermissionError, _toml_decode_error()]
    if importlib.util.find_spec("yaml") is not None:
        import yaml

        types.append(yaml.YAMLError)
    return tuple(types)


def _describe_user_error(exc: BaseException) -> str:
    """The one-line message of a user error: it names the file of a file-system or syntax error."""
    if isinstance(exc, OSError) and exc.filename is not None:
        target = f"{exc.filename} -> {exc.filename2}" if exc.filename2 is not None else str(exc.filename)
        return f"{target}: {exc.strerror or exc}"
    mark = getattr(exc, "problem_mark", None)  # a YAML syntax error
    if mark is not None:
        return (f"{mark.name}: YAML syntax error at line {mark.line + 1}, column {mark.column + 1}: "
                f"{_one_line(getattr(exc, 'problem', None) or exc)}")
    if isinstance(exc, _toml_decode_error()):
        return f"TOML syntax error: {_one_line(str(exc))}"
    return _one_line(str(exc)) or type(exc).__name__


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``ddhls-gym``."""
    parser = _Parser(prog="ddhls-gym", description="DDHLS micro-nano feed benchmark")
    parser.add_argument("--portable", action="store_true",
                        help="compile the kernels for x86-64-v3 (AVX2, FMA) instead of this CPU, for the same "
                        "bits on different CPU models (checked on an Intel Xeon and an AMD EPYC; "
                        "docs/reproducibility.md); runs the command in a new process")
    sub = parser.add_subparsers(dest="command", required=True)
    sim = sub.add_parser("simulate", help="closed-loop runs of the plant under a fixed-gain cascade, "
                         "dual vs single drive")
    sim.add_argument("--feeds", nargs="+", type=_parse_feed, default=[100e-9, 1e-6, 10e-6, 100e-6],
                     help="table feeds in m/s or names like 100nm_s (default: 100nm_s 1um_s 10um_s 100um_s)")
    sim.add_argument("--drive-mode", choices=["both", "dual", "single"], default="both")
    sim.add_argument("--gains", choices=["default", "weak"], default="default",
                     help="'weak': velocity damping below the bearings' Stribeck slope (the creep probe)")
    sim.add_argument("--no-cogging", action="store_true", help="switch motor cogging and ripple off")
    sim.add_argument("--bias", type=_finite_float, default=2 * np.pi, help="dual-drive bias speed [rad/s]")
    sim.add_argument("--duration", type=_positive_float, default=4.0, help="run length [s], > 0")
    sim.add_argument("--settle", type=_non_negative_float, default=1.5, help="metrics start [s], >= 0")
    sim.add_argument("--plant", type=_plant_toml, help="plant TOML file")
    sim.add_argument("--json", type=_output_file, help="write the table as JSON")
    sim.add_argument("--plot", type=_output_file, help="write a PNG of position error traces")
    sim.add_argument("--quiet", action="store_true", help="no progress bar")
    sim.set_defaults(func=_cmd_simulate)
    bench = sub.add_parser("bench", help="speed of plant, env and vector env beside Pendulum-v1 and CartPole-v1")
    bench.add_argument("--json", type=_output_file, help="write the figures as JSON")
    bench.add_argument("--quick", action="store_true", help="short measurement (CI)")
    bench.add_argument("--plant", type=_plant_toml,
                       help="plant TOML: measure that plant's step rates beside the default plant's (plant figures "
                            "only; the environment figures are those of a plain `bench`)")
    bench.add_argument("--no-training", action="store_true", help="skip the PPO training-throughput figures")
    bench.add_argument("--env-version", type=int, choices=(1, 2), default=2,
                       help="the environment version of every env figure (default 2; 1: the deprecated rigid v1)")
    bench.add_argument("--substeps", type=_positive_int,
                       help="override the plant's sub-steps per control period (default 8)")
    bench.set_defaults(func=_cmd_bench)
    ver = sub.add_parser("verify", help="integrator accuracy against scipy Radau and its convergence order")
    ver.add_argument("--substeps", nargs="+", type=_positive_int, default=[8], help="sub-step counts to compare")
    ver.add_argument("--duration", type=_positive_float, default=2.0, help="closed-loop run length [s], > 0")
    ver.add_argument("--rtol", type=_positive_float, default=1e-9, help="Radau relative tolerance, > 0")
    ver.add_argument("--plant", type=_plant_toml,
                     help="plant TOML (e.g. [drivetrain] model = \"compliant\"); default: the default plant")
    ver.add_argument("--json", type=_output_file, help="write the table and the convergence orders as JSON")
    ver.set_defaults(func=_cmd_verify)
    mech = sub.add_parser("mechanisms", help="what the drive train's compliance, the computation delay and "
                          "zero-crossing friction do to the single and the dual drive (plant alone, fixed-gain "
                          "cascade)")
    mech.add_argument("--plant", type=_plant_toml, help="base plant TOML (default: the default plant)")
    mech.add_argument("--json", type=_output_file, help="write every run's figures as JSON")
    mech.add_argument("--quick", action="store_true", help="fewer bandwidths and feeds, shorter runs")
    mech.set_defaults(func=_cmd_mechanisms)
    rm = sub.add_parser("regime-map", help="single vs dual drive across motor class, feed, bias speed and "
                        "controller on DDHLS-v2 (JSON and a heat map)")
    rm.add_argument("--json", type=_output_file, help="write the rows and the dual/single summary as JSON")
    rm.add_argument("--plot", type=_output_file, help="write the heat map (PNG)")
    rm.add_argument("--quick", action="store_true", help="two feeds, two bias speeds, PID and AACA only")
    rm.add_argument("--quiet", action="store_true", help="no progress bar")
    rm.set_defaults(func=_cmd_regime_map)
    sts = sub.add_parser("suites", help="list the benchmark suites and their cases")
    sts.add_argument("--suite", help="only this suite")
    sts.add_argument("--env-version", type=int, choices=(1, 2), default=2,
                     help="the suites of DDHLS-v2 (default) or of the deprecated DDHLS-v1")
    sts.add_argument("--json", type=_output_file, help='write {"suites": {suite: [case, ...]}} as JSON')
    sts.set_defaults(func=_cmd_suites)
    ev = sub.add_parser("evaluate", help="evaluate a controller on a suite or a reference CSV")
    ev.add_argument("--controller", choices=controller_names(), required=True,
                    help="a baseline (aaca-cc: AACA with adaptive cogging compensation, not in the paper), "
                         "or a residual policy on top of AACA (with --model)")
    ev.add_argument("--model", help="residual model directory (e.g. agents/pretrained/ppo_seed0)")
    src = ev.add_mutually_exclusive_group(required=True)
    src.add_argument("--suite", help="suite name (see `ddhls-gym suites`)")
    src.add_argument("--reference", help="reference CSV with header time_s,position_m")
    ev.add_argument("--plant", type=_plant_toml, help="plant TOML file (applied under each case's plant condition)")
    ev.add_argument("--drive-mode", choices=["dual", "single"], default="dual")
    ev.add_argument("--env-version", type=int, choices=(1, 2),
                    help="environment version (default: 2; a residual model's own version); "
                         "1 runs the deprecated DDHLS-v1 and its suites")
    ev.add_argument("--seeds", nargs="+", type=_seed, default=[0], help="seeds, >= 0 (default: 0)")
    ev.add_argument("--json", type=_output_file, help="write results as JSON")
    ev.add_argument("--plot", type=_output_file, help="write a PNG of reference, position and error per case")
    ev.add_argument("--quiet", action="store_true", help="no progress bar")
    ev.set_defaults(func=_cmd_evaluate)
    idf = sub.add_parser("identify", help="ACRFIM: identify every friction component from simulated experiments")
    idf.add_argument("--plant", help="plant TOML to run the experiments on (default: the default plant)")
    idf.add_argument("--json", help="write parameters with true value, estimate, relative error, std")
    idf.add_argument("--params-out", help="write the identified parameters as a plant TOML (AACA's input)")
    idf.add_argument("--plot", help="write the measured-vs-fitted Stribeck curves (PNG)")
    idf.add_argument("--quick", action="store_true", help="coarser experiment plan (about 4 s)")
    idf.add_argument("--seed", type=int, default=0, help="sensor-noise seed")
    study = idf.add_mutually_exclusive_group()
    study.add_argument("--accuracy", action="store_true",
                       help="identify the default plant and the two perturbed plants; one accuracy table")
    study.add_argument("--aaca", action="store_true",
                       help="AACA on --suite started from the true, the identified and 30 %%-off parameters")
    idf.add_argument("--suite", default="low-speed", help="suite of --aaca (default: low-speed)")
    idf.add_argument("--quiet", action="store_true", help="no progress bar")
    idf.set_defaults(func=_cmd_identify)
    tr = sub.add_parser("train", help="train a residual policy on DDHLSResidual-v2 (stable-baselines3)")
    tr.add_argument("--algo", choices=["ppo", "sac", "td3"], required=True)
    tr.add_argument("--timesteps", type=_positive_int, required=True, help="environment steps, > 0")
    tr.add_argument("--seed", type=_seed, default=0, help="training seed, >= 0 (default: 0)")
    tr.add_argument("--out", required=True, help="output directory (best/, final/, checkpoints/, tb/)")
    tr.add_argument("--config", help="YAML config (default: agents/configs/<algo>.yaml)")
    tr.add_argument("--quiet", action="store_true", help="no progress bar")
    tr.set_defaults(func=_cmd_train)
    cmp_ = sub.add_parser("compare", help="AACA, PID and residual models on the suites: JSON, Markdown, plots")
    cmp_.add_argument("--suite", nargs="+", help="suites (default: every suite of the environment version)")
    cmp_.add_argument("--models", nargs="+", help="model directories (default: the shipped agents/pretrained/*)")
    cmp_.add_argument("--out", default="compare-results", help="output directory")
    cmp_.add_argument("--seeds", nargs="+", type=_seed, default=[0], help="evaluation seeds, >= 0 (default: 0)")
    cmp_.add_argument("--drive-mode", choices=["dual", "single"], default="dual")
    cmp_.add_argument("--plant", type=_plant_toml, help="plant TOML file")
    cmp_.add_argument("--workers", type=_positive_int, help="processes (default: min(2, cores))")
    cmp_.add_argument("--env-version", type=int, choices=(1, 2),
                      help="environment version (default: the models'; 2 without models)")
    cmp_.add_argument("--quiet", action="store_true", help="no progress bar")
    cmp_.set_defaults(func=_cmd_compare)
    se = sub.add_parser("search", help="Optuna hyperparameter search on the validation set (docs/search.md)")
    se.add_argument("--algo", choices=["ppo", "sac", "td3"], help="algorithm to search")
    se.add_argument("--trials", type=_positive_int, default=30,
                    help="finished trials the study should hold (default 30)")
    se.add_argument("--timesteps", type=_positive_int, help="training steps per trial")
    se.add_argument("--out", help="output directory (study.db, trials/, summary)")
    se.add_argument("--config", help="base config (default agents/configs/ALGO.yaml)")
    se.add_argument("--eval-freq", type=_positive_int, help="steps between validation runs (default the config's)")
    se.add_argument("--seed", type=_seed, default=0, help="sampler seed (default 0)")
    se.add_argument("--backend", choices=["local", "ray"], default="local")
    se.add_argument("--workers", type=_positive_int, default=1, help="trials at once (default 1)")
    se.add_argument("--address", help="Ray cluster address (ray backend)")
    se.add_argument("--summary", action="store_true", help="rewrite and print the summary of --out, no training")
    se.add_argument("--aaca", action="store_true", help="print AACA's (zero residual's) validation reward")
    se.set_defaults(func=_cmd_search)
    sw = sub.add_parser("sweep", help="a grid of residual trainings, each evaluated, on a process pool or Ray Tune")
    sw.add_argument("--config", required=True, help="sweep YAML (docs/sweeps.md)")
    sw.add_argument("--backend", choices=["local", "ray"], default="local")
    sw.add_argument("--address", help="Ray cluster address (ray backend; default: start a local Ray)")
    sw.add_argument("--resume", action="store_true", help="keep finished trials, run only the missing ones")
    sw.add_argument("--out", default="sweep-results", help="output directory")
    sw.add_argument("--quiet", action="store_true", help="no progress bar")
    sw.set_defaults(func=_cmd_sweep)
    tp = sub.add_parser("tune-pid", help="the PID baseline's documented bandwidth-tuning procedure")
    tp.add_argument("--env-version", type=int, choices=(1, 2), default=2,
                    help="tune on the plant of DDHLS-v2 (default) or DDHLS-v1")
    tp.set_defaults(func=_cmd_tune_pid)
    ta = sub.add_parser("tune-aaca", help="AACA's documented adaptation-rate tuning procedure")
    ta.add_argument("--env-version", type=int, choices=(1, 2), default=2,
                    help="tune on the plant of DDHLS-v2 (default) or DDHLS-v1")
    ta.add_argument("--cogging", action="store_true",
                    help="tune AACA+CC's cogging-compensation rate instead of the adaptation rate")
    ta.set_defaults(func=_cmd_tune_aaca)
    prm = sub.add_parser("params", help="print the plant parameters as TOML, or their reference as Markdown")
    prm.add_argument("--plant", type=_plant_toml,
                     help="plant TOML file to validate and show (default: built-in defaults)")
    prm.add_argument("--markdown", action="store_true", help="the documented parameter table")
    prm.set_defaults(func=_cmd_params)
    return parser


#: The code-generation target of ``--portable`` (numba's ``NUMBA_CPU_NAME``, with no extra features).
PORTABLE_CPU_NAME = "x86-64-v3"


def _portable_here() -> bool:
    """Whether this process already compiles for the portable target (numba reads it once, at import)."""
    import numba

    return numba.config.CPU_NAME == PORTABLE_CPU_NAME and numba.config.CPU_FEATURES == ""


def _run_portable(argv: list[str]) -> int:
    """Run ``ddhls-gym ARGV`` in a new process whose numba compiles for :data:`PORTABLE_CPU_NAME`."""
    import os
    import subprocess

    env = {**os.environ, "NUMBA_CPU_NAME": PORTABLE_CPU_NAME, "NUMBA_CPU_FEATURES": ""}
    return subprocess.run([sys.executable, "-m", "ddhls_gym.cli", *argv], env=env, check=False).returncode


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``ddhls-gym`` console script; returns the exit status.

    A user error (a bad argument, a malformed or out-of-range config or plant value, an unknown key,
    a missing or unreadable file, a bad model directory) prints one line ``ddhls-gym: error: ...``
    naming the key, value or file on stderr and returns 2. SIGINT or SIGTERM stops the command and its
    worker processes, keeps every complete earlier output, and returns 128 + the signal number (a
    second signal exits at once). Any other exception propagates with its traceback.
    """
    try:
        args = build_parser().parse_args(argv)
    except SystemExit as exc:  # a usage error (status 2, already reported) or --help (status 0)
        return exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 2)
    if args.portable and not _portable_here():
        return _run_portable(list(sys.argv[1:] if argv is None else argv))
    try:
        with stop_on_signals():
            return int(args.func(args))
    except _user_error_types() as exc:
        print(f"ddhls-gym: error: {_describe_user_error(exc)}", file=sys.stderr)
        return 2
    except KeyboardInterrupt as exc:  # SIGINT or SIGTERM: workers are stopped, no output is half-written
        signum = exc.signum if isinstance(exc, Interrupted) else signal.SIGINT
        print(f"ddhls-gym: stopped by {signal.Signals(signum).name}; complete earlier outputs are kept",
              file=sys.stderr)
        return 128 + signum


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
