"""``ddhls-gym budget``: a controller's error budget, the RMS error with each plant mechanism removed."""

from __future__ import annotations

import argparse
from typing import Any

from ddhls_gym.atomic import write_json
from ddhls_gym.cli.arguments import output_file, plant_toml, seed
from ddhls_gym.errors import ConfigError
from ddhls_gym.task.controllers import controller_names

__all__ = ["add_parsers"]


def _cmd_budget(args: argparse.Namespace) -> int:
    from ddhls_gym.studies.budget import error_budget, mechanism_table_markdown, plot_budget

    if args.list_mechanisms:
        print(mechanism_table_markdown(), end="")
        return 0
    missing = [flag for flag, value in (("--controller", args.controller), ("--suite", args.suite)) if value is None]
    if missing:
        raise ConfigError(f"budget: the following arguments are required: {', '.join(missing)}")
    from ddhls_gym.studies.evaluate import NEWEST_VERSION, env_id_of
    from ddhls_gym.task.controllers import controller_factory

    version = NEWEST_VERSION
    extra: dict[str, Any] = {}
    if args.controller == "residual" and args.model:
        from ddhls_gym.agents.policy import model_env_version

        version = model_env_version(args.model)
        extra["env_id"] = env_id_of(version, residual=True)

    def make_factory(params: Any) -> Any:
        return controller_factory(args.controller, params, drive_mode=args.drive_mode, model=args.model, **extra)

    loaded = make_factory(None)  # a bad controller argument is reported before any run

    def factory(params: Any) -> Any:
        # a residual policy's parameters are its environment's (the model is loaded once); a baseline is
        # designed for each variant's plant
        return loaded if args.controller == "residual" else make_factory(params)
    result = error_budget(factory, args.suite, controller=args.controller, plant=args.plant, seeds=args.seeds,
                          mechanisms=args.mechanisms, drive_mode=args.drive_mode, version=version,
                          progress=not args.quiet)
    print(f"error budget of {result['controller']} on {result['suite']} ({result['env_id']}, "
          f"{len(result['cases'])} cases, seeds {result['seeds']}, {result['runs']} runs): mean RMS after the "
          "settling window, each mechanism removed alone")
    print(f"{'mechanism':<26} {'present':>7} {'in bound':>8} {'RMS [nm]':>9} {'share':>8}")
    for row in result["rows"]:
        group = "yes" if row["in_bound"] else "sensor" if row["sensor"] else "no"
        print(f"{row['mechanism']:<26} {'yes' if row['present'] else 'no':>7} {group:>8} {row['rms_nm']:>9.2f} "
              f"{100 * row['variance_share']:>7.1f}%")
    print(f"full: {result['full_rms_nm']:.2f} nm; bound (every disturbance removed): {result['bound_rms_nm']:.2f} nm; "
          f"deterministic (and the sensors): {result['deterministic_rms_nm']:.2f} nm; "
          f"sensor floor: {result['sensor_floor_nm']:.2f} nm")
    if args.json:
        write_json(args.json, result)
    if args.plot:
        plot_budget(result, args.plot)
        print(f"plot written to {args.plot}")
    return 0


def add_parsers(sub: Any) -> None:
    """Register ``budget`` on ``sub`` (the parser's sub-parsers)."""
    bp = sub.add_parser("budget", help="a controller's error budget on a suite: the RMS error with each plant "
                        "mechanism removed, the disturbance-free bound and the sensors' floor")
    bp.add_argument("--controller", choices=controller_names(),
                    help="a baseline, or a residual policy on top of its base controller (with --model); "
                    "required unless --list-mechanisms")
    bp.add_argument("--model", help="residual model directory (e.g. agents/pretrained/ppo_seed0)")
    bp.add_argument("--suite", help="suite name (see `ddhls-gym suites`); required unless --list-mechanisms")
    bp.add_argument("--plant", type=plant_toml, help="plant TOML file, read onto the environment's plant as "
                    "`evaluate --plant` reads it")
    bp.add_argument("--drive-mode", choices=["dual", "single"], default="dual")
    bp.add_argument("--seeds", nargs="+", type=seed, default=[0], help="seeds, >= 0 (default: 0)")
    bp.add_argument("--mechanisms", nargs="+", metavar="NAME",
                    help="only these rows (quote names with spaces; see --list-mechanisms); the bound and the "
                    "deterministic figures always remove every mechanism of their group")
    bp.add_argument("--list-mechanisms", action="store_true",
                    help="print the table of mechanisms (Markdown) and exit")
    bp.add_argument("--json", type=output_file, help="write the budget as JSON")
    bp.add_argument("--plot", type=output_file, help="write a bar chart of the variance shares (PNG)")
    bp.add_argument("--quiet", action="store_true", help="no progress bar")
    bp.set_defaults(func=_cmd_budget)
