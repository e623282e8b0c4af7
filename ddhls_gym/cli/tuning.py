"""``ddhls-gym tune-pid``, ``tune-aaca`` and ``tune-afc``: the baselines' documented tuning procedures."""

from __future__ import annotations

import argparse
from typing import Any

from ddhls_gym.errors import ConfigError

__all__ = ["add_parsers"]


def _print_tuning(rows: list[dict], key: str, label: str, chosen: float, version: int,
                  tuned_key: str | None = None) -> None:
    from ddhls_gym.baselines.tuned import TUNED

    default = getattr(TUNED[f"v{version}"], tuned_key or key)
    print(f"{label:>14} {'mean RMS [nm]':>14} {'terminated':>10} {'admissible':>10}")
    for r in rows:
        print(f"{r[key]:>14g} {r['mean_rms_error_nm']:>14.2f} {r['terminated']!s:>10} {r['admissible']!s:>10}")
    print(f"chosen: {chosen:g} (the v{version} plant's tuned value in ddhls_gym.baselines.tuned: {default:g})")


def _print_gate_rows(title: str, rows: list[dict], grid: dict[str, str]) -> None:
    """A noise-gate procedure's table: its grid columns (key: header), then mean RMS, slotless ratio, admissible."""
    print(title)
    print("  " + "  ".join(f"{h:>6}" for h in grid.values()) + "  mean RMS [nm]  slotless ratio  admissible")
    for r in rows:
        cells = "  ".join(f"{r[k]:>{max(6, len(h))}g}" for k, h in grid.items())
        print(f"  {cells}  {r['mean_rms_error_nm']:13.3f}  {r['slotless_ratio_to_aaca']:14.3f}  {r['admissible']}")


def _cmd_tune_pid(args: argparse.Namespace) -> int:
    from ddhls_gym.studies.tuning import tune_pid

    chosen, rows = tune_pid(version=args.env_version)
    _print_tuning(rows, "bandwidth_hz", "bandwidth [Hz]", chosen, args.env_version)
    return 0


def _cmd_tune_aaca(args: argparse.Namespace) -> int:
    from ddhls_gym.studies.tuning import DO_NO_HARM, tune_aaca, tune_aaca_cogging, tune_aaca_cogging_gate

    if args.cogging and args.cogging_gate:
        raise ConfigError("tune-aaca: --cogging and --cogging-gate are separate procedures; give one")
    if args.cogging_gate:
        margin, rows = tune_aaca_cogging_gate(version=args.env_version)
        _print_gate_rows(f"DDHLS-v{args.env_version}: AACA+CC's noise gate, margin c", rows,
                         {"cogging_gate_margin": "margin"})
        half = 1.0 + (DO_NO_HARM - 1.0) / 2.0
        if margin is None:
            print(f"no margin is admissible within {half:g} on the slotless plant")
            return 1
        from ddhls_gym.baselines.tuned import TUNED

        tuned = TUNED[f"v{args.env_version}"].cogging_gate_margin
        print(f"chosen: {margin:g} (lowest mean RMS within {half:g} on the slotless plant; the v{args.env_version} "
              f"plant's tuned value in ddhls_gym.baselines.tuned: {tuned:g})")
        return 0
    if args.drive_mode == "single" and not args.cogging:
        raise ConfigError("tune-aaca: --drive-mode single tunes the cogging rate; add --cogging")
    if args.cogging:
        chosen, rows = tune_aaca_cogging(version=args.env_version, drive_mode=args.drive_mode)
        key = "cogging_rate_single" if args.drive_mode == "single" else "cogging_rate"
        _print_tuning(rows, "cogging_rate", "cogging rate [1/s]", chosen, args.env_version, key)
        return 0
    chosen, rows = tune_aaca(version=args.env_version)
    _print_tuning(rows, "adaptation_rate", "rate [1/s]", chosen, args.env_version)
    return 0


def _cmd_tune_afc(args: argparse.Namespace) -> int:
    from ddhls_gym.studies.tuning import DO_NO_HARM, tune_afc, tune_afc_gate

    if args.gate:
        chosen_gate, rows = tune_afc_gate(version=args.env_version)
        _print_gate_rows(f"DDHLS-v{args.env_version}: the noise gate, margin c and warm-up [s]", rows,
                         {"gate_margin": "margin", "gate_warmup_s": "warm-up [s]"})
        if chosen_gate is None:
            print(f"no pair is admissible (up to {DO_NO_HARM} on the slotless plant)")
            return 1
        print(f"chosen: margin {chosen_gate[0]:g}, warm-up {chosen_gate[1]:g} s (admissible up to {DO_NO_HARM} on the "
              "slotless plant)")
        return 0
    chosen, rows = tune_afc(version=args.env_version)
    _print_tuning(rows, "afc_gain", "gain", chosen, args.env_version)
    print(f"slotless plant, worst reference's RMS / AACA's (admissible up to {DO_NO_HARM}): "
          + ", ".join(f"{r['afc_gain']:g}: {r['slotless_ratio_to_aaca']:.3f}" for r in rows))
    return 0


def add_parsers(sub: Any) -> None:
    """Register this group's sub-commands on ``sub`` (the parser's sub-parsers)."""
    commands = {
        "tune-pid": ("the PID baseline's documented bandwidth-tuning procedure", _cmd_tune_pid, None),
        "tune-aaca": ("AACA's documented adaptation-rate tuning procedure", _cmd_tune_aaca,
                      ("--cogging", "tune AACA+CC's cogging-compensation rate instead of the adaptation rate"),
                      ("--cogging-gate", "choose AACA+CC's noise-gate margin instead of the adaptation rate")),
        "tune-afc": ("the harmonic canceller's (aaca-afc) documented gain-tuning procedure", _cmd_tune_afc,
                     ("--gate", "choose the noise gate's margin and warm-up at the tuned gain instead of the gain")),
    }
    for name, (text, func, *flags) in commands.items():
        p = sub.add_parser(name, help=text)
        p.add_argument("--env-version", type=int, choices=(1, 2, 3), default=2,
                       help="tune on the plant of DDHLS-v2 (default), DDHLS-v3 or DDHLS-v1")
        for flag in flags:
            if flag is not None:
                p.add_argument(flag[0], action="store_true", help=flag[1])
        if name == "tune-aaca":
            p.add_argument("--drive-mode", choices=("dual", "single"), default="dual",
                           help="with --cogging: tune the cogging rate on this drive (default dual)")
        p.set_defaults(func=func)
