"""Metrics: the fast percentile equals numpy's, bit for bit."""

import numpy as np
import pytest

from ddhls_gym.task.metrics import METRIC_KEYS, percentile_linear, tracking_metrics, tracking_metrics_windows


@pytest.mark.parametrize("q", [95, 50, 5, 99.9, 0, 100])
def test_percentile_linear_equals_numpy_bit_for_bit(q):
    rng = np.random.default_rng(3)
    for n in [1, 2, 3, 7, 20, 21, 100, 101, 1500, 2001]:
        for _ in range(40):
            values = np.abs(rng.normal(0, 1e-8, n)) * rng.choice([1.0, 0.0], n, p=[0.9, 0.1])
            assert percentile_linear(values, q) == float(np.percentile(values, q)), (n, q)


def test_tracking_metrics_are_in_nanometres():
    err = np.array([1e-9, -2e-9, 3e-9, -4e-9])
    m = tracking_metrics(err)
    assert m["max_abs_error_nm"] == pytest.approx(4.0) and m["mean_abs_error_nm"] == pytest.approx(2.5)
    assert m["rms_error_nm"] == pytest.approx(np.sqrt(7.5)) and m["p95_abs_error_nm"] == pytest.approx(3.85)


def _numpy_metrics(err: np.ndarray) -> dict[str, float]:
    """The metrics as numpy's own calls give them (what the compiled ones must equal)."""
    e = np.abs(err)
    return {"rms_error_nm": float(np.sqrt(np.mean(e**2)) * 1e9), "max_abs_error_nm": float(e.max() * 1e9),
            "mean_abs_error_nm": float(e.mean() * 1e9), "p95_abs_error_nm": float(np.percentile(e, 95)) * 1e9}


@pytest.mark.parametrize("n", [*range(1, 20), 127, 128, 129, 136, 255, 256, 257, 1000, 4099, 60001])
def test_tracking_metrics_equal_numpys_calls_bit_for_bit(n):
    rng = np.random.default_rng(n)
    for scale in (1e-9, 1e-6):
        err = rng.normal(0.0, scale, n) * rng.choice([1.0, 0.0], n, p=[0.9, 0.1])
        assert tracking_metrics(err) == _numpy_metrics(err), n
    page = rng.normal(0.0, 1e-8, (n, 4))  # a strided column, as an environment's reference page gives it
    assert tracking_metrics(page[:, 3]) == _numpy_metrics(page[:, 3])


def test_tracking_metrics_of_no_samples_raise():
    with pytest.raises(ValueError, match="no error samples"):
        tracking_metrics(np.zeros(0))


def test_a_nan_error_gives_nan_metrics_as_numpy_does():
    err = np.array([1e-9, np.nan, 3e-9, 2e-9] * 10)
    ours, numpys = tracking_metrics(err), _numpy_metrics(err)
    assert set(ours) == set(numpys) and all(np.isnan(ours[k]) and np.isnan(numpys[k]) for k in ours)


def test_windows_equal_tracking_metrics_of_each_window_bit_for_bit():
    rng = np.random.default_rng(7)
    pages = rng.normal(0.0, 1e-8, (5, 3000, 4))
    pages[2, 100, 3] = np.nan
    rows = np.array([0, 3, 1, 1, 4, 2])
    starts = np.array([0, 501, 10, 0, 2999, 50])
    stops = np.array([1, 3000, 11, 2048, 3000, 200])
    out = tracking_metrics_windows(pages, rows, starts, stops)
    assert out.shape == (6, 4)
    for j, (i, a, b) in enumerate(zip(rows, starts, stops, strict=True)):
        expected = tracking_metrics(pages[i, a:b, 3])
        got = dict(zip(METRIC_KEYS, out[j].tolist(), strict=True))
        assert got.keys() == expected.keys()
        assert all(got[k] == expected[k] or (np.isnan(got[k]) and np.isnan(expected[k])) for k in got), j


def test_a_window_without_samples_raises():
    with pytest.raises(ValueError, match="without error samples"):
        tracking_metrics_windows(np.zeros((1, 10, 4)), [0], [5], [5])
