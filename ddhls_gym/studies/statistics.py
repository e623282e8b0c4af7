"""Aggregate statistics of the comparison (rliable's protocol, computed with scipy).

Scores are per-case RMS tracking errors of each training seed, ``X[seed, case]``, and AACA's
per-case RMS ``A[case]`` (AACA is deterministic given the case and evaluation seed). Following
Agarwal et al. (2021, rliable):

- **IQM**: the interquartile mean (``scipy.stats.trim_mean(·, 0.25)``) over all (seed, case) runs;
- **95 % CIs** by the *stratified* bootstrap: each case's runs are resampled independently
  (``scipy.stats.bootstrap`` with one sample per case, which resamples each sample on its own),
  percentile intervals, 2 000 resamples, a fixed seed;
- **improvement over AACA**: ``1 − IQM(X / A)``, the IQM of AACA-normalised errors (so cases of
  different magnitude weigh alike); > 0 means the residual is better;
- **probability of improvement**: ``P(X < A)`` averaged over cases (ties count ½);
- **normalised score** (D4RL's and Atari's convention): ``(B − X) / (B − L)`` per run and case, with ``B`` the
  reference controller's RMS and ``L`` its disturbance-free bound on that case (0 = the reference, 1 = the bound),
  its IQM with a stratified-bootstrap CI; a case where the reference is within ``MIN_HEADROOM_FRACTION`` of its
  bound has no score (its denominator is noise) and is counted apart.

rliable itself is not a dependency: its ``arch`` requirement fails to import with current pandas
(seen here with rliable 1.2.0 and the arch release pip resolved), and the computations above are
a few lines on top of scipy.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable
from typing import Any

import numpy as np
from scipy import stats

__all__ = ["MIN_HEADROOM_FRACTION", "aggregate", "iqm", "normalized_score", "stratified_bootstrap_ci"]

N_RESAMPLES = 2000
CONFIDENCE = 0.95
#: A case is scored when the reference's RMS exceeds its bound by at least this fraction of the reference's RMS.
MIN_HEADROOM_FRACTION = 0.05


def iqm(values: np.ndarray, axis: int = -1) -> np.ndarray:
    """Interquartile mean (25 % trimmed from each end)."""
    return stats.trim_mean(values, 0.25, axis=axis)


def stratified_bootstrap_ci(columns: list[np.ndarray], statistic: Callable[[np.ndarray], np.ndarray],
                            seed: int = 0) -> tuple[float, float]:
    """95 % percentile CI of ``statistic(all runs)`` resampling each case's runs independently.

    ``columns[c]`` holds the runs (training seeds) of case ``c``; ``statistic`` takes the runs
    concatenated along the last axis. With a single run per case the interval is the point value.
    """
    point = float(statistic(np.concatenate(columns)))
    if all(len(c) < 2 for c in columns):
        return point, point

    def stat(*samples: np.ndarray, axis: int = -1) -> np.ndarray:
        return statistic(np.concatenate(samples, axis=axis))

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # degenerate resamples (identical runs) are fine here
        res = stats.bootstrap(tuple(columns), stat, n_resamples=N_RESAMPLES, confidence_level=CONFIDENCE,
                              method="percentile", vectorized=True, rng=np.random.default_rng(seed))
    low, high = float(res.confidence_interval.low), float(res.confidence_interval.high)
    if not np.isfinite(low) or not np.isfinite(high):
        return point, point
    return low, high


def aggregate(scores: np.ndarray, aaca: np.ndarray, seed: int = 0) -> dict[str, float]:
    """Mean, IQM with CI, improvement over AACA with CI, probability of improvement with CI.

    Parameters
    ----------
    scores : array (n_seeds, n_cases)
        RMS errors [nm] of each training seed on each case.
    aaca : array (n_cases,)
        AACA's RMS errors [nm] on the same cases.
    """
    scores = np.asarray(scores, dtype=np.float64)
    aaca = np.asarray(aaca, dtype=np.float64)
    if scores.ndim != 2 or scores.shape[1] != aaca.shape[0]:
        raise ValueError(f"scores {scores.shape} and aaca {aaca.shape} do not match")
    ratio = scores / aaca[None, :]
    wins = (scores < aaca[None, :]) + 0.5 * (scores == aaca[None, :])
    cols = [scores[:, c] for c in range(scores.shape[1])]
    rcols = [ratio[:, c] for c in range(scores.shape[1])]
    wcols = [wins[:, c].astype(np.float64) for c in range(scores.shape[1])]
    iqm_lo, iqm_hi = stratified_bootstrap_ci(cols, iqm, seed)
    r_lo, r_hi = stratified_bootstrap_ci(rcols, iqm, seed)
    p_lo, p_hi = stratified_bootstrap_ci(wcols, lambda x: np.mean(x, axis=-1), seed)
    return {"mean_rms_nm": float(scores.mean()), "iqm_rms_nm": float(iqm(scores.ravel())),
            "iqm_ci_low_nm": iqm_lo, "iqm_ci_high_nm": iqm_hi,
            "improvement": float(1.0 - iqm(ratio.ravel())), "improvement_ci_low": 1.0 - r_hi,
            "improvement_ci_high": 1.0 - r_lo, "probability_of_improvement": float(wins.mean()),
            "probability_ci_low": p_lo, "probability_ci_high": p_hi,
            "worst_case_ratio": float(ratio.max()), "n_seeds": int(scores.shape[0]), "n_cases": int(scores.shape[1])}


def normalized_score(scores: np.ndarray, base: np.ndarray, bound: np.ndarray, seed: int = 0) -> dict[str, Any]:
    """The normalised score ``(B − X) / (B − L)`` (module docstring) with its CI, and the headroom to the bound.

    Parameters
    ----------
    scores : array (n_runs, n_cases)
        RMS errors [nm] of each run (training seed, or evaluation seed of a fixed controller) on each case.
    base : array (n_cases,)
        The reference controller's RMS [nm] on each case.
    bound : array (n_cases,)
        The reference controller's disturbance-free bound [nm] on each case.

    Returns
    -------
    dict
        ``normalized_score`` (IQM over scored runs and cases; None without a scored case),
        ``normalized_score_ci_low``/``_high``, ``normalized_score_mean``, ``headroom_nm`` (mean over runs and
        cases of ``X − L``), ``bound_rms_nm`` and ``base_rms_nm`` (means over cases), ``n_cases_scored`` and
        ``unscored_cases`` (indices).
    """
    scores = np.asarray(scores, dtype=np.float64)
    base = np.asarray(base, dtype=np.float64)
    bound = np.asarray(bound, dtype=np.float64)
    if scores.ndim != 2 or scores.shape[1] != base.shape[0] or bound.shape != base.shape:
        raise ValueError(f"scores {scores.shape}, base {base.shape} and bound {bound.shape} do not match")
    span = base - bound
    scored = span >= MIN_HEADROOM_FRACTION * base
    out: dict[str, Any] = {"headroom_nm": float(np.mean(scores - bound[None, :])),
                           "bound_rms_nm": float(bound.mean()), "base_rms_nm": float(base.mean()),
                           "n_cases_scored": int(scored.sum()),
                           "unscored_cases": [int(i) for i in np.flatnonzero(~scored)]}
    if not scored.any():  # no case to score: None (JSON null)
        return {"normalized_score": None, "normalized_score_ci_low": None, "normalized_score_ci_high": None,
                "normalized_score_mean": None, **out}
    norm = (base[None, scored] - scores[:, scored]) / span[None, scored]
    low, high = stratified_bootstrap_ci([norm[:, c] for c in range(norm.shape[1])], iqm, seed)
    return {"normalized_score": float(iqm(norm.ravel())), "normalized_score_ci_low": low,
            "normalized_score_ci_high": high, "normalized_score_mean": float(norm.mean()), **out}
