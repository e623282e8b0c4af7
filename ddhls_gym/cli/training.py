"""``ddhls-gym train``, ``search`` and ``sweep``: residual policies (stable-baselines3, imported lazily)."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from ddhls_gym.cli.arguments import positive_int, seed

__all__ = ["add_parsers"]


def _cmd_train(args: argparse.Namespace) -> int:
    from ddhls_gym.agents.train import train

    train(args.algo, args.timesteps, args.seed, args.out, args.config, progress=not args.quiet, resume=args.resume,
          n_envs=args.n_envs, track=args.track)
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
    print((Path(args.out) / "results.md").read_text(encoding="utf-8"))
    print(f"sweep {status['name']} ({status['backend']}): {len(status['ran'])} trials run, "
          f"{len(status['skipped_finished'])} finished ones kept, {len(status['errors'])} failed")
    for name, err in status["errors"].items():
        print(f"  FAILED {name}: {err}")
    return 1 if status["errors"] else 0


def add_parsers(sub: Any) -> None:
    """Register this group's sub-commands on ``sub`` (the parser's sub-parsers)."""
    from ddhls_gym.agents.config import ALGOS, TRAIN_ALGOS  # plain data: no training library is imported
    from ddhls_gym.task.tracks import track_names

    tr = sub.add_parser("train", help="train a residual policy on DDHLSResidual-v2 (stable-baselines3, sb3-contrib)")
    tr.add_argument("--algo", choices=list(TRAIN_ALGOS), required=True,
                    help="the algorithm (docs/training.md); its shipped config is "
                    "agents/configs/<algo>.yaml, with recurrent-ppo's in recurrent_ppo.yaml")
    tr.add_argument("--timesteps", type=positive_int, required=True, help="environment steps, > 0")
    tr.add_argument("--seed", type=seed, default=0, help="training seed, >= 0 (default: 0)")
    tr.add_argument("--out", required=True, help="output directory (best/, final/, checkpoints/, tb/)")
    tr.add_argument("--config", help="YAML config (default: the algorithm's shipped config, or the track's)")
    tr.add_argument("--track", choices=track_names(),
                    help="train for a track (docs/benchmark.md, Tracks): its shipped config of the algorithm, "
                         "agents/configs/tracks/<track>/<algo>.yaml, unless --config gives one of the track's")
    tr.add_argument("--n-envs", type=positive_int,
                    help="training environments, replacing the config's n_envs (they step as one batch)")
    tr.add_argument("--resume", action="store_true",
                    help="continue the interrupted run of these settings in --out from its last resumable state "
                    "(the same numbers as an uninterrupted run, on this machine)")
    tr.add_argument("--quiet", action="store_true", help="no progress bar")
    tr.set_defaults(func=_cmd_train)
    se = sub.add_parser("search", help="Optuna hyperparameter search on the validation set (docs/search.md)")
    se.add_argument("--algo", choices=list(ALGOS), help="algorithm to search")
    se.add_argument("--trials", type=positive_int, default=30,
                    help="finished trials the study should hold (default 30)")
    se.add_argument("--timesteps", type=positive_int, help="training steps per trial")
    se.add_argument("--out", help="output directory (study.db, trials/, summary)")
    se.add_argument("--config", help="base config (default agents/configs/ALGO.yaml)")
    se.add_argument("--eval-freq", type=positive_int, help="steps between validation runs (default the config's)")
    se.add_argument("--seed", type=seed, default=0, help="sampler seed (default 0)")
    se.add_argument("--backend", choices=["local", "ray"], default="local")
    se.add_argument("--workers", type=positive_int, default=1, help="trials at once (default 1)")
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
