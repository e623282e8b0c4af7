"""Tracking metrics (SI in, nanometres only where the name says so)."""

from __future__ import annotations

import numpy as np
from numba import njit

__all__ = ["METRIC_KEYS", "SETTLE_S", "percentile_linear", "tracking_metrics", "tracking_metrics_windows",
           "velocity_cov"]

#: The settling window [s]: the benchmark's metrics start after it (the environments' default ``settle_s``;
#: the references' smooth starts last up to 0.5 s, and the loop settles from its steady start in that time).
SETTLE_S = 0.5


def percentile_linear(values: np.ndarray, q: float) -> float:
    """``np.percentile(values, q)`` (method ``"linear"``) of a 1-D float array without NaN, bit for bit.

    The same virtual index, neighbours and interpolation as numpy's implementation (compiled, shared with
    :func:`tracking_metrics`), without its general machinery. ``tests/test_metrics.py`` checks equality
    with ``np.percentile`` on many arrays.
    """
    return float(_percentile(np.asarray(values, dtype=np.float64).ravel(), float(q)))


@njit(cache=True)
def _percentile(values: np.ndarray, q: float) -> float:  # pragma: no cover - compiled
    """The linear percentile ``q`` [%] of numpy, of a float array without NaN (``values`` is left as it was).

    Only the two order statistics around the virtual index matter, so one partition (linear time)
    finds them instead of a sort; numpy's interpolation between them follows.
    """
    n = values.size
    virtual = (n - 1) * (q / 100.0)
    if virtual >= n - 1:  # numpy takes the largest value
        return values.max()
    lower = int(np.floor(virtual))
    part = np.partition(values, lower + 1)  # part[lower + 1] in place; everything before it is no larger
    low, high = part[:lower + 1].max(), part[lower + 1]
    gamma = virtual - lower
    diff = high - low
    return high - diff * (1.0 - gamma) if gamma >= 0.5 else low + diff * gamma


@njit(cache=True)
def _block_sum(a: np.ndarray, lo: int, n: int) -> float:  # pragma: no cover - compiled
    """``np.add.reduce`` of at most 128 float64 values: a plain loop below 8, else 8 accumulators and a tree."""
    if n < 8:
        res = 0.0
        for i in range(lo, lo + n):
            res += a[i]
        return res
    r0, r1, r2, r3 = a[lo], a[lo + 1], a[lo + 2], a[lo + 3]
    r4, r5, r6, r7 = a[lo + 4], a[lo + 5], a[lo + 6], a[lo + 7]
    i, whole = 8, n - n % 8
    while i < whole:
        j = lo + i
        r0, r1, r2, r3 = r0 + a[j], r1 + a[j + 1], r2 + a[j + 2], r3 + a[j + 3]
        r4, r5, r6, r7 = r4 + a[j + 4], r5 + a[j + 5], r6 + a[j + 6], r7 + a[j + 7]
        i += 8
    res = ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))
    while i < n:
        res += a[lo + i]
        i += 1
    return res


@njit(cache=True)
def _pairwise_sum(a: np.ndarray) -> float:  # pragma: no cover - compiled
    """The pairwise summation of a float64 array (``np.add.reduce``), operation for operation.

    Blocks of up to 128 values as :func:`_block_sum`; a longer range is split in two at half its
    length rounded down to a multiple of 8 and the halves' sums added, left + right. The recursion
    runs on an explicit stack (numba's cache does not keep recursive functions).
    """
    frame_lo = np.empty(192, np.int64)
    frame_n = np.empty(192, np.int64)
    frame_joined = np.zeros(192, np.bool_)
    sums = np.empty(192)
    top, count = 0, 0
    frame_lo[0], frame_n[0] = 0, a.size
    while top >= 0:
        lo, n = frame_lo[top], frame_n[top]
        if n <= 128:
            sums[count] = _block_sum(a, lo, n)
            count += 1
            top -= 1
        elif frame_joined[top]:
            sums[count - 2] = sums[count - 2] + sums[count - 1]
            count -= 1
            frame_joined[top] = False
            top -= 1
        else:
            frame_joined[top] = True
            half = n // 2
            half -= half % 8
            frame_lo[top + 1], frame_n[top + 1] = lo + half, n - half  # right, summed second
            frame_lo[top + 2], frame_n[top + 2] = lo, half  # left, on top: summed first
            frame_joined[top + 1] = frame_joined[top + 2] = False
            top += 2
    return sums[0]


@njit(cache=True)
def _abs_error_stats(error_m: np.ndarray) -> tuple[float, float, float, float]:  # pragma: no cover - compiled
    """RMS, max, mean and 95th percentile (linear) of |e| [m], each equal to numpy's expression bit for bit.

    The percentile is :func:`_percentile`'s (a partition, no sort). A NaN makes the max and the p95
    NaN, as numpy.
    """
    n = error_m.size
    err = np.abs(error_m)
    rms = np.sqrt(_pairwise_sum(err * err) / n)
    mean = _pairwise_sum(err) / n
    peak = err[0]
    for v in err:
        if np.isnan(v):
            return rms, np.nan, mean, np.nan
        peak = max(peak, v)
    return rms, peak, mean, _percentile(err, 95.0)


def tracking_metrics(error_m: np.ndarray) -> dict[str, float]:
    """RMS, max, mean and 95th-percentile absolute tracking error in nanometres.

    Compiled, and equal bit for bit to ``np.sqrt(np.mean(e**2))``, ``np.max``, ``np.mean`` and
    ``np.percentile(·, 95)`` of ``|e|`` (``tests/test_metrics.py``): the metrics are computed at every
    episode end, so their per-call overhead counts in the reset-dominated regime of a failing policy.
    """
    err = np.ascontiguousarray(error_m, dtype=np.float64).ravel()
    if err.size == 0:
        raise ValueError("tracking_metrics: no error samples")
    rms, peak, mean, p95 = _abs_error_stats(err)
    return {"rms_error_nm": float(rms * 1e9), "max_abs_error_nm": float(peak * 1e9),
            "mean_abs_error_nm": float(mean * 1e9), "p95_abs_error_nm": float(p95 * 1e9)}


#: The keys of :func:`tracking_metrics`, in order: the columns of :func:`tracking_metrics_windows`.
METRIC_KEYS = ("rms_error_nm", "max_abs_error_nm", "mean_abs_error_nm", "p95_abs_error_nm")


@njit(cache=True)
def _window_stats(pages: np.ndarray, rows: np.ndarray, starts: np.ndarray, stops: np.ndarray, column: int,
                  out: np.ndarray) -> None:  # pragma: no cover - compiled
    """``out[j] = _abs_error_stats`` of a contiguous copy of ``pages[rows[j], starts[j]:stops[j], column]``."""
    for j in range(rows.shape[0]):
        err = np.empty(stops[j] - starts[j])
        err[:] = pages[rows[j], starts[j]:stops[j], column]
        out[j, 0], out[j, 1], out[j, 2], out[j, 3] = _abs_error_stats(err)


def tracking_metrics_windows(pages: np.ndarray, rows: np.ndarray, starts: np.ndarray, stops: np.ndarray,
                             column: int = 3) -> np.ndarray:
    """:func:`tracking_metrics` of several windows in one compiled call, as an (m, 4) array [nm].

    Row j holds the metrics of ``pages[rows[j], starts[j]:stops[j], column]`` in the order of
    :data:`METRIC_KEYS`, each equal bit for bit to the value :func:`tracking_metrics` gives for that
    window (the same compiled statistics on the same contiguous values, scaled by 1e9 alike).
    """
    rows = np.asarray(rows, dtype=np.int64)
    starts = np.asarray(starts, dtype=np.int64)
    stops = np.asarray(stops, dtype=np.int64)
    if np.any(stops <= starts):
        raise ValueError("tracking_metrics_windows: a window without error samples")
    out = np.empty((rows.size, 4))
    _window_stats(pages, rows, starts, stops, int(column), out)
    return out * 1e9


def velocity_cov(time_s: np.ndarray, position_m: np.ndarray, window_s: float = 0.01) -> float:
    """Coefficient of variation (std / |mean|) of the table velocity averaged over ``window_s`` windows.

    Stick-slip shows as CoV > 0.5 (velocity alternating between ~0 and several times the mean);
    smooth feed as CoV well below 0.05.
    """
    dt = float(np.median(np.diff(time_s)))
    k = max(1, round(window_s / dt))
    vel = (position_m[k:] - position_m[:-k]) / (k * dt)
    mean = float(np.mean(vel))
    return float(np.std(vel) / abs(mean)) if mean != 0.0 else float("inf")
