"""``ddhls-gym tune-pid``, ``tune-aaca`` and ``tune-afc``: the baselines' documented tuning procedures."""

from __future__ import annotations

import argparse
from typing import Any

__all__ = ["add_parsers"]


def _print_tuning(rows: list[dict], key: str, label: str, chosen: float, version: int) -> None:
    from ddhls_gym.baselines.tuned import TUNED

    default = getattr(TUNED[f"v{version}"], key)
    print(f"{label:>14} {'mean RMS [nm]':>14} {'terminated':>10} {'admissible':>10}")
    for r in rows:
        print(f"{r[key]:>14g} {r['mean_rms_error_nm']:>14.2f} {r['terminated']!s:>10} {r['admissible']!s:>10}")
    print(f"chosen: {chosen:g} (the v{version} plant's tuned value in ddhls_gym.baselines.tuned: {default:g})")


def _cmd_tune_pid(args: argparse.Namespace) -> int:
    from ddhls_gym.studies.tuning import tune_pid

    chosen, rows = tune_pid(version=args.env_version)
    _print_tuning(rows, "bandwidth_hz", "bandwidth [Hz]", chosen, args.env_version)
    return 0


def _cmd_tune_aaca(args: argparse.Namespace) -> int:
    from ddhls_gym.studies.tuning import tune_aaca, tune_aaca_cogging

    if args.cogging:
        chosen, rows = tune_aaca_cogging(version=args.env_version)
        _print_tuning(rows, "cogging_rate", "cogging rate [1/s]", chosen, args.env_version)
        return 0
    chosen, rows = tune_aaca(version=args.env_version)
    _print_tuning(rows, "adaptation_rate", "rate [1/s]", chosen, args.env_version)
    return 0


def _cmd_tune_afc(args: argparse.Namespace) -> int:
    from ddhls_gym.studies.tuning import DO_NO_HARM, tune_afc

    chosen, rows = tune_afc(version=args.env_version)
    _print_tuning(rows, "afc_gain", "gain", chosen, args.env_version)
    print(f"slotless plant, worst reference's RMS / AACA's (admissible up to {DO_NO_HARM}): "
          + ", ".join(f"{r['afc_gain']:g}: {r['slotless_ratio_to_aaca']:.3f}" for r in rows))
    return 0


def add_parsers(sub: Any) -> None:
    """Register this group's sub-commands on ``sub`` (the parser's sub-parsers)."""
    tp = sub.add_parser("tune-pid", help="the PID baseline's documented bandwidth-tuning procedure")
    tp.add_argument("--env-version", type=int, choices=(1, 2, 3), default=2,
                    help="tune on the plant of DDHLS-v2 (default), DDHLS-v3 or DDHLS-v1")
    tp.set_defaults(func=_cmd_tune_pid)
    ta = sub.add_parser("tune-aaca", help="AACA's documented adaptation-rate tuning procedure")
    ta.add_argument("--env-version", type=int, choices=(1, 2, 3), default=2,
                    help="tune on the plant of DDHLS-v2 (default), DDHLS-v3 or DDHLS-v1")
    ta.add_argument("--cogging", action="store_true",
                    help="tune AACA+CC's cogging-compensation rate instead of the adaptation rate")
    ta.set_defaults(func=_cmd_tune_aaca)
    tf = sub.add_parser("tune-afc", help="the harmonic canceller's (aaca-afc) documented gain-tuning procedure")
    tf.add_argument("--env-version", type=int, choices=(1, 2, 3), default=2,
                    help="tune on the plant of DDHLS-v2 (default), DDHLS-v3 or DDHLS-v1")
    tf.set_defaults(func=_cmd_tune_afc)
