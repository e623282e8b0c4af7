"""References: pieces of a sample equal the whole sample; speed bounds bound the sampled speed."""

import itertools

import numpy as np
import pytest

from ddhls_gym.envs.tasks import BIAS_MARGIN, MIN_BIAS_RAD_S, bias_speed, random_reference
from ddhls_gym.physics import PlantParams
from ddhls_gym.references import reference_from_mapping
from ddhls_gym.suites import SUITES


def _references():
    rng = np.random.default_rng(11)
    cases = [reference_from_mapping(c.reference) for cs in SUITES.values() for c in cs]
    return [random_reference(rng, d) for d in (2.0, 0.3) for _ in range(150)] + cases


@pytest.fixture(scope="module")
def references():
    return _references()


def test_sampling_in_doubling_chunks_equals_one_whole_sample(references):
    for ref in references:
        n = min(4000, max(1, round(ref.duration_s / 1e-3)) + 7)
        whole = ref.sample(1e-3, n)
        edges = [0, 64]
        while edges[-1] < n:
            edges.append(min(n, 2 * edges[-1]))
        for start, stop in itertools.pairwise(edges):
            for full, part in zip(whole, ref.sample_range(1e-3, start, stop), strict=True):
                np.testing.assert_array_equal(full[start:stop], part)


def test_the_speed_bound_bounds_the_sampled_speed_and_the_bias_rule_is_unchanged(references):
    lead = PlantParams().lead_ratio
    for ref in references:
        assert ref.speed_bound() >= ref.max_speed()
        assert bias_speed(ref, lead) == max(MIN_BIAS_RAD_S, BIAS_MARGIN * ref.max_speed() / lead)


def test_the_compiled_page_fill_equals_sample_and_evaluate(references):
    from ddhls_gym.reference_kernel import fill_rows

    for ref in references:
        n = min(3000, max(1, round(ref.duration_s / 1e-3)) + 7)
        page = np.full((n + 5, 4), np.nan)
        fill_rows(ref.CODE, ref.coefficients, 1e-3, 3, n, page)
        x, v, a = ref.sample(1e-3, n)
        np.testing.assert_array_equal(page[3:n, :3], np.stack([x, v, a], axis=1)[3:])
        assert np.all(page[3:n, 3] == 0.0) and np.isnan(page[:3]).all() and np.isnan(page[n:]).all()
        k = n // 2
        assert ref.evaluate(k * 1e-3) == (x[k], v[k], a[k])


def test_velocity_and_acceleration_are_the_derivatives_of_position(references):
    """Central differences of x and v at random times match v and a (kinks allowed at a few points)."""
    rng = np.random.default_rng(5)
    h = 1e-6
    for ref in references:
        t = rng.uniform(h, ref.duration_s - h, 200)
        x_p, v_p, _ = ref.evaluate(t + h)
        x_m, v_m, _ = ref.evaluate(t - h)
        _, v, a = ref.evaluate(t)
        v_scale = np.max(np.abs(ref.sample(1e-3, round(ref.duration_s / 1e-3) + 1)[1])) + 1e-15
        a_scale = np.max(np.abs(ref.sample(1e-3, round(ref.duration_s / 1e-3) + 1)[2])) + 1e-12
        v_ok = np.abs((x_p - x_m) / (2 * h) - v) <= 1e-4 * v_scale
        a_ok = np.abs((v_p - v_m) / (2 * h) - a) <= 1e-3 * a_scale
        assert v_ok.mean() >= 0.98 and a_ok.mean() >= 0.98, (ref, v_ok.mean(), a_ok.mean())
