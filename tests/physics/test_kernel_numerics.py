"""The kernel's own numerics: inline exponential, phase rotation with its mid-angle sine, batched noise."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from ddhls_gym.physics.kernel import _advance, _exp_moderate, _sensor_normals, counter_normal


@given(x=st.floats(-12.0, 12.0))
def test_inline_exponential_matches_libm(x):
    """Below |x| = 8 the series is used (relative error < 3e-14); beyond it, libm itself."""
    assert _exp_moderate(x) == pytest.approx(math.exp(x), rel=3e-14, abs=0.0)


def test_inline_exponential_on_a_dense_grid():
    xs = np.linspace(-8.0, 8.0, 40001)
    worst = max(abs(_exp_moderate(float(x)) / math.exp(x) - 1.0) for x in xs)
    assert worst < 3e-14


@given(psi=st.floats(-50.0, 50.0), d=st.floats(-1.0, 1.0))
def test_advance_rotates_and_gives_the_mid_angle_sine(psi, d):
    """All three branches (|d| < 0.03, < 0.3, beyond): the rotation and sin(ψ + d/2) to 1e-13."""
    s1, c1, s_mid = _advance(math.sin(psi), math.cos(psi), d)
    assert s1 == pytest.approx(math.sin(psi + d), abs=1e-13)
    assert c1 == pytest.approx(math.cos(psi + d), abs=1e-13)
    assert s_mid == pytest.approx(math.sin(psi + 0.5 * d), abs=1e-13)


@pytest.mark.parametrize("d", [0.0299999, 0.03, 0.2999999, 0.3, -0.03, -0.3])
def test_advance_is_continuous_across_its_branches(d):
    psi = 0.7
    s1, c1, s_mid = _advance(math.sin(psi), math.cos(psi), d)
    assert (s1, c1, s_mid) == pytest.approx((math.sin(psi + d), math.cos(psi + d), math.sin(psi + d / 2)),
                                            abs=1e-14)


@given(key=st.integers(0, 2**64 - 1), counter=st.integers(0, 2**40))
def test_sensor_normals_are_the_counter_normals_of_channels_0_to_4(key, counter):
    """The per-step batch of five samples is bit-identical to five ``counter_normal`` calls."""
    k, c = np.uint64(key), np.uint64(counter)
    batch = _sensor_normals(k, c)
    single = tuple(counter_normal(k, c, np.uint64(ch)) for ch in range(5))
    assert batch == single
