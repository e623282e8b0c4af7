"""Command line of ACRFIM (``python -m baselines.acrfim ...``), the commands behind docs/acrfim.md.

- ``identify``: identify one plant; print the identified-vs-true table, optionally write the JSON,
  the parameter TOML AACA reads and the Stribeck plot.
- ``accuracy``: identify the default plant and the two perturbed plants; print one table.
- ``aaca``: AACA on a suite started from the true, the identified and 30 %-off parameters.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections.abc import Sequence

__all__ = ["main"]


def _parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="python -m baselines.acrfim", description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="command", required=True)
    p = sub.add_parser("identify", help="identify one plant")
    p.add_argument("--plant", help="plant TOML (default: the default plant)")
    p.add_argument("--json", help="write the identified-vs-true JSON here")
    p.add_argument("--params-out", help="write the identified parameters as a plant TOML (AACA's input)")
    p.add_argument("--plot", help="write the measured-vs-fitted Stribeck plot (PNG)")
    p.add_argument("--quick", action="store_true", help="coarser plan (tests)")
    p.add_argument("--seed", type=int, default=0)
    p = sub.add_parser("accuracy", help="identify the default and the two perturbed plants")
    p.add_argument("--quick", action="store_true")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--json", help="write every plant's JSON into one file")
    p = sub.add_parser("aaca", help="AACA from true / identified / 30 %%-off parameters")
    p.add_argument("--suite", default="low-speed")
    p.add_argument("--plant", help="plant TOML to identify and run on (default: the default plant)")
    p.add_argument("--quick", action="store_true", help="identify with the quick plan")
    p.add_argument("--json", help="write the three summaries here")
    return ap


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point; returns the exit code."""
    args = _parser().parse_args(argv)
    from baselines.acrfim.identify import identify
    from ddhls_gym.physics.config import load_plant_params
    from ddhls_gym.physics.params import PlantParams

    if args.command == "identify":
        params = load_plant_params(args.plant) if args.plant else PlantParams()
        t0 = time.perf_counter()
        res = identify(params, seed=args.seed, progress=True, quick=args.quick)
        print(res.markdown_table())
        print(f"\nwall time {time.perf_counter() - t0:.1f} s; {res.info}")
        res.write_outputs(params, args.json, args.params_out, args.plot)
        return 0
    if args.command == "accuracy":
        from baselines.acrfim.report import perturbed_plants

        results = {}
        for name, prm in perturbed_plants().items():
            t0 = time.perf_counter()
            results[name] = identify(prm, seed=args.seed, progress=True, quick=args.quick)
            print(f"{name}: {time.perf_counter() - t0:.1f} s", file=sys.stderr)
        names = list(results)
        first = results[names[0]]
        head = "| parameter | " + " | ".join(f"{n}: true | estimate | error" for n in names) + " |"
        print(head)
        print("|---|" + "---|---|---|" * len(names))
        for pname, est in first.estimates.items():
            cells = []
            for n in names:
                r = results[n]
                t = r.truth[pname] if r.truth else float("nan")
                e = r.estimates[pname].estimate
                cells.append(f"{t:.4g} | {e:.4g} | {100 * (e - t) / t:+.2f} %")
            print(f"| `{pname}` ({est.unit}) | " + " | ".join(cells) + " |")
        if args.json:
            with open(args.json, "w", encoding="utf-8") as fh:
                json.dump({n: r.to_json_dict() for n, r in results.items()}, fh, indent=2)
        return 0
    # aaca
    from baselines.acrfim.report import aaca_comparison, scaled_params

    true = load_plant_params(args.plant) if args.plant else PlantParams()
    res = identify(true, progress=True, quick=args.quick)
    starts = {"true": true, "acrfim": res.to_plant_params(true), "30% off": scaled_params(true, 1.3)}
    summary = aaca_comparison(starts, suite=args.suite, progress=True, plant=true if args.plant else None)
    print("| AACA started from | mean RMS [nm] | max abs [nm] | vs true |")
    print("|---|---|---|---|")
    for name, s in summary.items():
        print(f"| {name} | {s['rms_error_nm']:.2f} | {s['max_abs_error_nm']:.1f} | "
              f"{s['rms_error_nm'] / summary['true']['rms_error_nm']:.3f} |")
    if args.json:
        with open(args.json, "w", encoding="utf-8") as fh:
            json.dump(summary, fh, indent=2)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
