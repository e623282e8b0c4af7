"""``ddhls-gym simulate``, ``verify``, ``mechanisms``, ``identify`` and ``params``: the plant and its identification."""

from __future__ import annotations

import argparse
import sys
from typing import Any

import numpy as np

from ddhls_gym.atomic import write_json
from ddhls_gym.cli.arguments import (
    finite_float,
    non_negative_float,
    output_file,
    parse_feed,
    plant_toml,
    positive_float,
    positive_int,
)
from ddhls_gym.errors import DDHLSError

__all__ = ["add_parsers"]


def _cmd_simulate(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from ddhls_gym.baselines import CascadeGains, FixedGainCascade
    from ddhls_gym.physics import Plant
    from ddhls_gym.physics.config import plant_params_from
    from ddhls_gym.studies.simulate import run_closed_loop
    from ddhls_gym.task.metrics import velocity_cov
    from ddhls_gym.task.references import ConstantFeed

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
        from ddhls_gym.studies.plotting import plot_closed_loop

        plot_closed_loop(traces, args.plot)
        print(f"plot written to {args.plot}")
    return 0


def _cmd_verify(args: argparse.Namespace) -> int:
    try:
        import scipy  # noqa: F401
    except ImportError:
        print("ddhls-gym verify needs scipy: pip install 'ddhls-gym[dev]'", file=sys.stderr)
        return 2
    from ddhls_gym.studies.verify import accuracy_table, convergence_orders

    params = None
    if args.plant is not None:
        from ddhls_gym.physics.config import load_plant_params

        params = load_plant_params(args.plant)
    from ddhls_gym.physics import PlantParams

    plant = params if params is not None else PlantParams()
    model = plant.drivetrain.model
    subs = tuple(args.substeps) if args.substeps else (plant.integrator.substeps,)
    print(f"kernel vs solve_ivp(Radau, rtol={args.rtol:g}), {args.duration:g} s closed loop, ZOH at "
          f"{plant.plant_period_s * 1e3:g} ms, "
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
    from ddhls_gym.physics.config import plant_params_from
    from ddhls_gym.studies.mechanisms import run_study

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


def _cmd_identify(args: argparse.Namespace) -> int:
    from ddhls_gym.physics.config import plant_params_from

    if args.accuracy:
        from ddhls_gym.studies.acrfim_study import accuracy_markdown, identify_perturbed_plants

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
        from ddhls_gym.studies.acrfim_study import aaca_from_identified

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


def _cmd_params(args: argparse.Namespace) -> int:
    from ddhls_gym.physics.config import dump_plant_params, plant_params_from
    from ddhls_gym.physics.paramdoc import parameter_table_markdown

    params = plant_params_from(args.plant)
    print(parameter_table_markdown(params) if args.markdown else dump_plant_params(params), end="")
    return 0


def add_parsers(sub: Any) -> None:
    """Register this group's sub-commands on ``sub`` (the parser's sub-parsers)."""
    sim = sub.add_parser("simulate", help="closed-loop runs of the plant under a fixed-gain cascade, "
                         "dual vs single drive")
    sim.add_argument("--feeds", nargs="+", type=parse_feed, default=[100e-9, 1e-6, 10e-6, 100e-6],
                     help="table feeds in m/s or names like 100nm_s (default: 100nm_s 1um_s 10um_s 100um_s)")
    sim.add_argument("--drive-mode", choices=["both", "dual", "single"], default="both")
    sim.add_argument("--gains", choices=["default", "weak"], default="default",
                     help="'weak': velocity damping below the bearings' Stribeck slope (the creep probe)")
    sim.add_argument("--no-cogging", action="store_true", help="switch motor cogging and ripple off")
    sim.add_argument("--bias", type=finite_float, default=2 * np.pi, help="dual-drive bias speed [rad/s]")
    sim.add_argument("--duration", type=positive_float, default=4.0, help="run length [s], > 0")
    sim.add_argument("--settle", type=non_negative_float, default=1.5, help="metrics start [s], >= 0")
    sim.add_argument("--plant", type=plant_toml, help="plant TOML file")
    sim.add_argument("--json", type=output_file, help="write the table as JSON")
    sim.add_argument("--plot", type=output_file, help="write a PNG of position error traces")
    sim.add_argument("--quiet", action="store_true", help="no progress bar")
    sim.set_defaults(func=_cmd_simulate)
    ver = sub.add_parser("verify", help="integrator accuracy against scipy Radau and its convergence order")
    ver.add_argument("--substeps", nargs="+", type=positive_int, default=None,
                     help="sub-step counts per plant step to compare (default: the plant's own)")
    ver.add_argument("--duration", type=positive_float, default=2.0, help="closed-loop run length [s], > 0")
    ver.add_argument("--rtol", type=positive_float, default=1e-9, help="Radau relative tolerance, > 0")
    ver.add_argument("--plant", type=plant_toml,
                     help="plant TOML (e.g. [drivetrain] model = \"compliant\"); default: the default plant")
    ver.add_argument("--json", type=output_file, help="write the table and the convergence orders as JSON")
    ver.set_defaults(func=_cmd_verify)
    mech = sub.add_parser("mechanisms", help="what the drive train's compliance, the computation delay and "
                          "zero-crossing friction do to the single and the dual drive (plant alone, fixed-gain "
                          "cascade)")
    mech.add_argument("--plant", type=plant_toml, help="base plant TOML (default: the default plant)")
    mech.add_argument("--json", type=output_file, help="write every run's figures as JSON")
    mech.add_argument("--quick", action="store_true", help="fewer bandwidths and feeds, shorter runs")
    mech.set_defaults(func=_cmd_mechanisms)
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
    prm = sub.add_parser("params", help="print the plant parameters as TOML, or their reference as Markdown")
    prm.add_argument("--plant", type=plant_toml,
                     help="plant TOML file to validate and show (default: built-in defaults)")
    prm.add_argument("--markdown", action="store_true", help="the documented parameter table")
    prm.set_defaults(func=_cmd_params)
