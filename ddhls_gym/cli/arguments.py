"""Argument types and the parser class of ``ddhls-gym``: every bad argument is one line naming it."""

from __future__ import annotations

import argparse
from collections.abc import Callable
from pathlib import Path
from typing import NoReturn

import numpy as np

from ddhls_gym.errors import DDHLSError

__all__ = ["FEEDS", "Parser", "finite_float", "float_type", "int_type", "non_negative_float", "one_line", "output_file",
           "parse_feed", "plant_toml", "positive_float", "positive_int", "seed"]

FEEDS = {"100nm_s": 100e-9, "200nm_s": 200e-9, "500nm_s": 500e-9, "1um_s": 1e-6, "2um_s": 2e-6, "5um_s": 5e-6,
         "10um_s": 10e-6, "30um_s": 30e-6, "100um_s": 100e-6, "300um_s": 300e-6}


def parse_feed(text: str) -> float:
    """An argparse type: a table feed in m/s, or one of the names of :data:`FEEDS`."""
    if text in FEEDS:
        return FEEDS[text]
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"feed {text!r}: use m/s (e.g. 1e-7) or one of {list(FEEDS)}") from None
    if not np.isfinite(value) or value <= 0:
        raise argparse.ArgumentTypeError(f"feed {text!r}: must be a positive finite speed in m/s")
    return value


def int_type(low: int, high: int | None = None) -> Callable[[str], int]:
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


def float_type(low: float | None = None, *, low_open: bool = False) -> Callable[[str], float]:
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


positive_int = int_type(1)
seed = int_type(0, 2**32 - 1)  # numpy's seed range
positive_float = float_type(0.0, low_open=True)
non_negative_float = float_type(0.0)
finite_float = float_type()


def plant_toml(text: str) -> str:
    """An argparse type: a plant TOML file that loads (checked before any work); returns the path."""
    from ddhls_gym.physics.config import load_plant_params

    try:
        load_plant_params(text)
    except DDHLSError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None
    return text


def output_file(text: str) -> str:
    """An argparse type: a file path to write at the end of a run, checked before the run starts."""
    path = Path(text)
    if path.is_dir():
        raise argparse.ArgumentTypeError(f"{text}: is a directory, expected a file path")
    parent = path.parent
    if not parent.is_dir():
        raise argparse.ArgumentTypeError(f"{text}: directory {str(parent)!r} does not exist")
    return text


class Parser(argparse.ArgumentParser):
    """An argument parser whose usage errors are one line ``ddhls-gym: error: ...`` (exit status 2)."""

    def error(self, message: str) -> NoReturn:
        """Print the one-line error (naming the sub-command and the argument) and exit with status 2."""
        command = self.prog.removeprefix("ddhls-gym").strip()
        where = f"{command}: " if command else ""
        self.exit(2, f"ddhls-gym: error: {where}{one_line(message)}; see '{self.prog} --help'\n")


def one_line(text: str) -> str:
    """``text`` with its lines joined by ``; `` (an error is reported on a single line)."""
    return "; ".join(line.strip() for line in str(text).splitlines() if line.strip())
