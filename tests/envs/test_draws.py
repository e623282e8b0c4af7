"""The environments' scalar draws equal numpy's own methods, value and generator state."""

import math

import numpy as np
import pytest

from ddhls_gym.envs.draws import integer_below, uniform


@pytest.mark.parametrize("low, high", [(0.2, 0.5), (math.log(100e-9), math.log(10e-6)), (10e-9, 100e-9),
                                       (0.0, 2 * math.pi), (-20.0, 20.0), (0.8, 1.2), (3.0, 3.0)])
def test_uniform_equals_generator_uniform_bit_for_bit(low, high):
    ours, numpys = np.random.default_rng(7), np.random.default_rng(7)
    for _ in range(2000):
        assert uniform(ours, low, high) == float(numpys.uniform(low, high))
    assert ours.random() == numpys.random()  # the same state consumed


@pytest.mark.parametrize("n", [2**63 - 1, 2**33 + 7, 3 * 2**62 + 1, 2**64 - 1])
def test_integer_below_equals_generator_integers_bit_for_bit(n):
    for seed in range(20):
        ours, numpys = np.random.default_rng(seed), np.random.default_rng(seed)
        for _ in range(500):
            dtype = np.int64 if n < 2**63 else np.uint64  # (the int64 default draws the same way)
            assert integer_below(ours, n) == int(numpys.integers(0, n, dtype=dtype))
        assert ours.random() == numpys.random()
