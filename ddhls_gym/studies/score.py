"""The reference controller, its disturbance-free bound, and the normalised score of a result.

Every score names two figures per case: the **reference** controller's RMS (``REFERENCE_CONTROLLER``, AACA, the
paper's design: score 0) and its **bound**, the same controller on the same case with every removable
disturbance removed (the ``bound`` of ``ddhls-gym budget``: cogging, ripple, the torque command's quantum and
noise, the current loop's errors, dwell stiction, motor-bearing friction, thermal growth, floor vibration and the
room's drift; score 1). The bound's overrides are set after the case's own plant condition (the reset option
``plant_overrides``), so a case that perturbs a disturbance is bounded without it. A controller's normalised score
on a case is ``(B − X) / (B − L)``; :func:`ddhls_gym.studies.statistics.normalized_score` aggregates it.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from ddhls_gym.physics.params import PlantParams
from ddhls_gym.studies.evaluate import NEWEST_VERSION, design_plant, evaluate_cases

__all__ = ["REFERENCE_CONTROLLER", "bound_overrides", "case_matrix", "reference_and_bound"]

#: The controller every normalised score is relative to (score 0), and whose bound is score 1.
REFERENCE_CONTROLLER = "aaca"


def bound_overrides(params: PlantParams) -> dict[str, Any]:
    """The dotted overrides that remove every removable disturbance of ``params`` (``budget``'s bound)."""
    from ddhls_gym.studies.budget import MECHANISMS, _merge

    return _merge([m.overrides(params) for m in MECHANISMS if m.in_bound])


def case_matrix(records: Sequence[dict[str, Any]], cases: Sequence[str]) -> np.ndarray:
    """Per-case RMS [nm] averaged over evaluation seeds, in the order of ``cases``."""
    by_case: dict[str, list[float]] = {}
    for rec in records:
        by_case.setdefault(rec["case"], []).append(float(rec["rms_error_nm"]))
    return np.array([np.mean(by_case[c]) for c in cases])


def reference_and_bound(cases: Sequence[str], seeds: Sequence[int], *, drive_mode: str = "dual", plant: Any = None,
                        version: int = NEWEST_VERSION, controller: str = REFERENCE_CONTROLLER,
                        base_records: Sequence[dict[str, Any]] | None = None) -> dict[str, Any]:
    """The reference controller's records on ``cases`` and those of its bound.

    ``base_records`` (the reference's own records, when the caller has them) are used instead of running it
    again. The bound's controller is designed for the bound's plant, as ``budget`` designs it, so a case without
    a plant condition gets ``budget``'s bound run bit for bit.

    Returns
    -------
    dict
        ``controller``, ``bound_overrides``, ``base`` and ``bound`` (JSON records, case order then seed).
    """
    from ddhls_gym.task.controllers import controller_factory

    cases, seeds = list(cases), list(seeds)
    params = design_plant(plant, version)
    overrides = bound_overrides(params)
    if base_records is None:
        make = controller_factory(controller, params, drive_mode=drive_mode)
        base_records = [r.record() for r in evaluate_cases(make, cases, seeds, plant=plant, drive_mode=drive_mode,
                                                           version=version)]
    make_bound = controller_factory(controller, params.replace(**overrides) if overrides else params,
                                    drive_mode=drive_mode)
    bound = evaluate_cases(make_bound, cases, seeds, plant=plant, drive_mode=drive_mode, version=version,
                           plant_overrides=overrides)
    return {"controller": controller, "bound_overrides": overrides, "base": list(base_records),
            "bound": [r.record() for r in bound]}
