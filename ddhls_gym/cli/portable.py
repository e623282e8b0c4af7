"""``ddhls-gym --portable``: the command in a new process whose kernels compile for one common x86-64 target."""

from __future__ import annotations

import sys

__all__ = ["PORTABLE_CPU_NAME", "portable_here", "run_portable"]

PORTABLE_CPU_NAME = "x86-64-v3"


def portable_here() -> bool:
    """Whether this process already compiles for the portable target (numba reads it once, at import)."""
    import numba

    return numba.config.CPU_NAME == PORTABLE_CPU_NAME and numba.config.CPU_FEATURES == ""


def run_portable(argv: list[str]) -> int:
    """Run ``ddhls-gym ARGV`` in a new process whose numba compiles for :data:`PORTABLE_CPU_NAME`."""
    import os
    import subprocess

    env = {**os.environ, "NUMBA_CPU_NAME": PORTABLE_CPU_NAME, "NUMBA_CPU_FEATURES": ""}
    return subprocess.run([sys.executable, "-m", "ddhls_gym.cli", *argv], env=env, check=False).returncode
