"""Every group of residual models in a ``compare`` result, paired against another entry of the same result.

    python docs/examples/paired_against.py RESULTS_DIR_OR_JSON [--against law] [--groups ppo_v3 ...]

``compare`` pairs each group against the strongest model-based controller of each suite; this pairs it against
any entry of the same file, by default each group's untrained law (``law``, ``law_cc``, ``law_<base>``; a group
without one, a torque residual, is paired against its base controller, which is its zero output), with the
statistics ``compare`` uses (``ddhls_gym.studies.statistics.aggregate``: IQM of the per-case RMS ratio over
models × cases, its 95 % stratified-bootstrap CI, the probability of improvement). Prints one line per suite
group and model group.
"""

from __future__ import annotations

import argparse

import numpy as np

from ddhls_gym.agents.compare import _law_group
from ddhls_gym.studies.leaderboard import load_results
from ddhls_gym.studies.score import case_matrix
from ddhls_gym.studies.statistics import aggregate


def _reference_of(data: dict, group: str, against: str) -> str:
    members = [c for c in data["controllers"].values() if c.get("group") == group and c["kind"] == "residual"]
    base = members[0]["base"]
    if against != "law":
        return against
    law = _law_group({"base_controller": base})  # compare's name of the law on that base
    return law if law in data["controllers"] else base


def main() -> None:
    """Print each group's paired comparison against its reference entry, per suite group."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("results")
    parser.add_argument("--against", default="law", help="an entry of the file, or 'law' (default)")
    parser.add_argument("--groups", nargs="+", help="model groups (default: every one)")
    args = parser.parse_args()
    ((_, data),) = load_results([args.results])
    groups = args.groups or sorted({c["group"] for c in data["controllers"].values() if c["kind"] == "residual"})
    for suite in data["aggregates"]:
        cases = list(dict.fromkeys(r["case"] for c in data["controllers"].values() for r in c["cases"]
                                   if r["case"].split("/")[0] in suite.split("+")))
        for group in groups:
            ref = _reference_of(data, group, args.against)
            runs = np.stack([case_matrix(c["cases"], cases) for c in data["controllers"].values()
                             if c.get("group") == group and c["kind"] == "residual"])
            st = aggregate(runs, case_matrix(data["controllers"][ref]["cases"], cases))
            print(f"{suite} | {group} against {ref} | improvement {100 * st['improvement']:+.1f} % "
                  f"[{100 * st['improvement_ci_low']:+.1f}, {100 * st['improvement_ci_high']:+.1f}] | "
                  f"P(beats it) {st['probability_of_improvement']:.2f} | {runs.shape[0]}×{len(cases)}")


if __name__ == "__main__":
    main()
