"""``ddhls-gym bench``: the speed of plant, environments and training beside Gymnasium's own environments."""

from __future__ import annotations

import argparse
import importlib.util
from typing import Any

from ddhls_gym.atomic import write_json
from ddhls_gym.cli.arguments import output_file, plant_toml, positive_int

__all__ = ["add_parsers"]


def _cmd_bench(args: argparse.Namespace) -> int:
    from ddhls_gym.studies.bench import run_bench, run_plant_bench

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
        from ddhls_gym.studies.bench import env_ids

        result.update(ppo_training_rates(quick=args.quick, env_id=env_ids(args.env_version)[1]))
    for key, value in result.items():
        print(f"{key:>34}: {value:.4g}" if isinstance(value, float) else f"{key:>34}: {value}")
    if args.json:
        write_json(args.json, result)
    return 0


def add_parsers(sub: Any) -> None:
    """Register this group's sub-commands on ``sub`` (the parser's sub-parsers)."""
    bench = sub.add_parser("bench", help="speed of plant, env and vector env beside Pendulum-v1 and CartPole-v1")
    bench.add_argument("--json", type=output_file, help="write the figures as JSON")
    bench.add_argument("--quick", action="store_true", help="short measurement (CI)")
    bench.add_argument("--plant", type=plant_toml,
                       help="plant TOML: measure that plant's step rates beside the default plant's (plant figures "
                            "only; the environment figures are those of a plain `bench`)")
    bench.add_argument("--no-training", action="store_true", help="skip the PPO training-throughput figures")
    bench.add_argument("--env-version", type=int, choices=(1, 2), default=2,
                       help="the environment version of every env figure (default 2, with DDHLS-v3's figures "
                            "beside it; 1: the deprecated rigid v1)")
    bench.add_argument("--substeps", type=positive_int,
                       help="override the plant's sub-steps per control period (default 8)")
    bench.set_defaults(func=_cmd_bench)
