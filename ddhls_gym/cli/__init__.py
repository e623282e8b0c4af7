"""The ``ddhls-gym`` command line: one module per group of sub-commands. Nothing in the package imports it.

``plant`` (simulate, verify, mechanisms, identify, params), ``speed`` (bench), ``evaluation`` (suites,
evaluate, compare, regime-map), ``budget`` (budget), ``training`` (train, search, sweep) and ``tuning``
(tune-pid, tune-aaca);
``arguments`` holds the argument types, ``errors`` the user-error rule, ``portable`` ``--portable``.
"""

from __future__ import annotations

import argparse
import signal
import sys
from collections.abc import Sequence

from ddhls_gym.cli import budget, evaluation, plant, speed, training, tuning
from ddhls_gym.cli.arguments import Parser
from ddhls_gym.cli.errors import describe_user_error, user_error_types
from ddhls_gym.cli.portable import portable_here, run_portable
from ddhls_gym.workers import Interrupted, stop_on_signals

__all__ = ["build_parser", "main"]

#: The groups of sub-commands, in the order ``--help`` lists them.
GROUPS = (plant, speed, evaluation, budget, training, tuning)


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``ddhls-gym``."""
    parser = Parser(prog="ddhls-gym", description="DDHLS micro-nano feed benchmark")
    parser.add_argument("--portable", action="store_true",
                        help="compile the kernels for x86-64-v3 (AVX2, FMA) instead of this CPU, for the same "
                        "bits on different CPU models (checked on an Intel Xeon and an AMD EPYC; "
                        "docs/reproducibility.md); runs the command in a new process")
    sub = parser.add_subparsers(dest="command", required=True)
    for group in GROUPS:
        group.add_parsers(sub)
    return parser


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
    if args.portable and not portable_here():
        return run_portable(list(sys.argv[1:] if argv is None else argv))
    try:
        with stop_on_signals():
            return int(args.func(args))
    except user_error_types() as exc:
        print(f"ddhls-gym: error: {describe_user_error(exc)}", file=sys.stderr)
        return 2
    except KeyboardInterrupt as exc:  # SIGINT or SIGTERM: workers are stopped, no output is half-written
        signum = exc.signum if isinstance(exc, Interrupted) else signal.SIGINT
        print(f"ddhls-gym: stopped by {signal.Signals(signum).name}; complete earlier outputs are kept",
              file=sys.stderr)
        return 128 + signum
