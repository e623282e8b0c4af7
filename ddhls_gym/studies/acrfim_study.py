"""ACRFIM studies that run the closed loop: identification accuracy on three plants, AACA from identified values.

``ddhls-gym identify --accuracy`` identifies the default plant and the two perturbed plants and prints
one table; ``ddhls-gym identify --aaca`` runs AACA on a suite started from the true, the identified
and 30 %-off parameters (docs/acrfim.md).
"""

from __future__ import annotations

import sys
import time
from collections.abc import Sequence
from typing import Any

from ddhls_gym.baselines.acrfim.identify import identify
from ddhls_gym.baselines.acrfim.plants import perturbed_plants, scaled_params
from ddhls_gym.physics.params import PlantParams

__all__ = ["aaca_comparison", "aaca_from_identified", "accuracy_markdown", "identify_perturbed_plants"]


def identify_perturbed_plants(seed: int = 0, quick: bool = False, progress: bool = True) -> dict[str, Any]:
    """ACRFIM on the default plant and the two perturbed plants: ``{plant name: IdentificationResult}``."""
    results = {}
    for name, prm in perturbed_plants().items():
        t0 = time.perf_counter()
        results[name] = identify(prm, seed=seed, progress=progress, quick=quick)
        if progress:
            print(f"{name}: {time.perf_counter() - t0:.1f} s", file=sys.stderr)
    return results


def accuracy_markdown(results: dict[str, Any]) -> str:
    """One Markdown table: true value, estimate and relative error of every parameter on every plant."""
    names = list(results)
    first = results[names[0]]
    lines = ["| parameter | " + " | ".join(f"{n}: true | estimate | error" for n in names) + " |",
             "|---|" + "---|---|---|" * len(names)]
    for pname, est in first.estimates.items():
        cells = []
        for n in names:
            r = results[n]
            t = r.truth[pname] if r.truth else float("nan")
            e = r.estimates[pname].estimate
            cells.append(f"{t:.4g} | {e:.4g} | {100 * (e - t) / t:+.2f} %")
        lines.append(f"| `{pname}` ({est.unit}) | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def aaca_comparison(starts: dict[str, PlantParams], suite: str = "low-speed", seeds: Sequence[int] = (0,),
                    progress: bool = False, plant: PlantParams | None = None,
                    version: int = 1) -> dict[str, dict[str, float]]:
    """AACA (dual drive) on ``suite`` started from each parameter set; ``summarize`` of each.

    ``plant``: the plant the cases run on (default: the default plant, under each case's condition).
    The study runs on ``DDHLS-v1`` by default: ACRFIM identifies the rigid plant's friction components
    (its experiments drive ``ddhls_gym.physics.Plant`` directly).
    """
    from ddhls_gym.baselines.aaca import AACAController
    from ddhls_gym.studies.evaluate import evaluate_cases, summarize
    from ddhls_gym.task.suites import list_cases

    cases = [c.name for c in list_cases(suite, version)]
    out = {}
    for name, prm in starts.items():
        runs = evaluate_cases(lambda prm=prm: AACAController(prm, drive_mode="dual"), cases, list(seeds),
                              progress=progress, plant=plant, version=version)
        out[name] = {**summarize(runs), "per_case_rms_nm": {r.case: r.metrics["rms_error_nm"] for r in runs}}
    return out


def aaca_from_identified(true: PlantParams, suite: str = "low-speed", quick: bool = False, progress: bool = True,
                         plant: PlantParams | None = None) -> dict[str, dict[str, float]]:
    """Identify ``true`` with ACRFIM, then :func:`aaca_comparison` from true, identified and 30 %-off values."""
    res = identify(true, progress=progress, quick=quick)
    starts = {"true": true, "acrfim": res.to_plant_params(true), "30% off": scaled_params(true, 1.3)}
    return aaca_comparison(starts, suite=suite, progress=progress, plant=plant)
