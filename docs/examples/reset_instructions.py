"""Instructions per single-env reset, counted by valgrind's callgrind: a cost the host's load does not move.

    python docs/examples/reset_instructions.py [resets]

Wall-clock figures (``ddhls-gym bench``'s ``reset_us``) move by a factor of two on a shared machine; the
number of instructions a reset executes does not. This runs a child process twice under
``valgrind --tool=callgrind``: once making ``DDHLS-v2(task="random")`` and resetting it twice (numba
loads a cached kernel at its first call, and the second reset is the first to copy a cached plant
start), once with ``resets`` more resets (default 2 000), and prints the difference per reset of the
calling thread's instructions (the other threads, OpenBLAS's workers, spin idle for a while after a
matrix call at start-up, which counts by time, not by work). Needs ``valgrind`` on the PATH. A warm-up
run of 20 resets comes first: the first run ever under valgrind compiles numba's kernels for
valgrind's CPU model (several minutes); later runs take about three minutes.
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
import tempfile


def child(resets: int) -> None:
    """Make the env, reset it twice (every compiled function of a reset loaded), then ``resets`` more times."""
    import gymnasium as gym

    import ddhls_gym  # noqa: F401  (registers the IDs)

    env = gym.make("ddhls_gym/DDHLS-v2", task="random")
    env.reset(seed=0)
    env.reset()  # the first reset computes its plant's start, later ones copy it: load that path too
    for _ in range(resets):
        env.reset()


def counts(resets: int, out_dir: str) -> int:
    """Instructions of the calling thread in one child run under callgrind."""
    out = os.path.join(out_dir, f"callgrind.{resets}")
    subprocess.run(["valgrind", "--tool=callgrind", "--separate-threads=yes", f"--callgrind-out-file={out}",
                    sys.executable, __file__, "--child", str(resets)], check=True, capture_output=True)
    text = subprocess.run(["callgrind_annotate", f"{out}-01"], check=True, capture_output=True, text=True).stdout
    match = re.search(r"([\d,]+)\s+(\(.*?\)\s+)?PROGRAM TOTALS", text)
    if match is None:
        raise RuntimeError(f"no PROGRAM TOTALS line in callgrind_annotate's output of {out}-01")
    return int(match.group(1).replace(",", ""))


def main(resets: int) -> None:
    """Print the instructions per reset."""
    with tempfile.TemporaryDirectory() as tmp:
        counts(20, tmp)  # a warm-up: compiles numba's kernels (those of later resets too) for valgrind's CPU model
        before, after = counts(0, tmp), counts(resets, tmp)
    print(f"{(after - before) / resets:,.0f} instructions per reset of the calling thread ({resets} resets)")


if __name__ == "__main__":
    if sys.argv[1:2] == ["--child"]:
        child(int(sys.argv[2]))
    else:
        main(int(sys.argv[1]) if len(sys.argv) > 1 else 2000)
