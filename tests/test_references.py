"""References: pieces of a sample equal the whole sample; speed bounds bound the sampled speed."""

import itertools
import math

import numpy as np
import pytest

from ddhls_gym.envs.tasks import BIAS_MARGIN, MIN_BIAS_RAD_S, bias_speed, random_reference
from ddhls_gym.physics import PlantParams
from ddhls_gym.task.references import reference_from_mapping
from ddhls_gym.task.suites import SUITES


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
    from ddhls_gym.task.reference_kernel import fill_rows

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


def _documented_draw(rng, episode_s):
    """The training distribution of ``envs.tasks`` drawn with numpy's own methods (choice, uniform).

    The logarithms and exponentials are libm's (``math``), as in ``envs.tasks``: numpy's own ``exp`` and
    ``log`` pick a SIMD variant per CPU (AVX-512 on some) that can differ from libm in the last bit.
    """
    from ddhls_gym.envs.tasks import KIND_PROBABILITIES
    from ddhls_gym.task.references import ConstantFeed, SCurve, Sinusoid, Staircase, Triangle

    def log_uniform(lo, hi):
        return math.exp(rng.uniform(math.log(lo), math.log(hi)))

    kind = int(rng.choice(5, p=KIND_PROBABILITIES))
    sign = 1.0 if rng.random() < 0.5 else -1.0
    if kind == 0:
        return ConstantFeed(sign * log_uniform(100e-9, 10e-6), duration_s=episode_s,
                            ramp_s=float(rng.uniform(0.2, 0.5)))
    if kind == 1:
        return Sinusoid(sign * log_uniform(50e-9, 5e-6), log_uniform(0.2, 2.0), duration_s=episode_s, ramp_s=0.3)
    if kind == 2:
        speed = log_uniform(200e-9, 10e-6)
        return Triangle(max(log_uniform(100e-9, 5e-6), speed * 0.1), speed, duration_s=episode_s, blend_s=0.1)
    if kind == 3:
        return Staircase(sign * float(rng.uniform(10e-9, 100e-9)), float(rng.uniform(0.2, 0.6)),
                         duration_s=episode_s, rise_s=0.05)
    speed = log_uniform(1e-6, 10e-6)
    return SCurve(sign * max(log_uniform(1e-6, 10e-6), speed * 0.35), speed, duration_s=episode_s)


def test_random_references_are_the_documented_draws_with_the_same_generator_state():
    for seed in range(40):
        rng, twin = np.random.default_rng(seed), np.random.default_rng(seed)
        for _ in range(50):
            drawn, documented = random_reference(rng, 2.0), _documented_draw(twin, 2.0)
            assert type(drawn) is type(documented) and drawn == documented
            np.testing.assert_array_equal(drawn.coefficients, documented.coefficients)
        assert rng.bit_generator.state == twin.bit_generator.state


class _Doubles:
    """A stand-in generator whose ``random(4)`` returns the given doubles."""

    def __init__(self, doubles):
        self.doubles = np.array(doubles)

    def random(self, size):
        assert size == 4
        return self.doubles


@pytest.mark.parametrize("u_kind", [0.1, 0.4, 0.6, 0.75, 0.95])
def test_every_draw_at_the_bounds_passes_the_constructor_checks(u_kind):
    """Draws skip the constructor's checks; at each corner of every kind's parameter box they would pass."""
    top = 1.0 - 2.0**-53  # the largest double ``random`` returns
    kinds = set()
    for u_sign, u1, u2 in itertools.product((0.25, 0.75), (0.0, 0.5, top), (0.0, 0.5, top)):
        for duration in (1e-3, 2.0, 3600.0):
            drawn = random_reference(_Doubles([u_kind, u_sign, u1, u2]), duration)
            fields = drawn.to_mapping()
            assert reference_from_mapping(fields) == drawn  # the checked constructor accepts the same fields
            kinds.add(fields["kind"])
    assert len(kinds) == 1


@pytest.mark.parametrize("episode_s", [0.0, -1.0, float("nan"), float("inf"), 4000.0, True, "2"])
def test_a_bad_episode_length_of_a_random_reference_raises(episode_s):
    from ddhls_gym.errors import ConfigError

    with pytest.raises(ConfigError, match="episode_s"):
        random_reference(np.random.default_rng(0), episode_s)


def test_write_coefficients_fills_a_row_and_refuses_another_shape_or_dtype(references):
    pages = np.full((3, 16), np.nan)
    for ref in references[:40]:
        ref.write_coefficients(pages[1])
        np.testing.assert_array_equal(pages[1], ref.coefficients)
        assert np.isnan(pages[[0, 2]]).all()
    ref = references[0]
    for bad in (np.zeros(16, np.float32), np.zeros(15), np.zeros((16, 1))):
        with pytest.raises(ValueError, match="out"):
            ref.write_coefficients(bad)
    with pytest.raises((ValueError, TypeError)):
        ref.write_coefficients(np.zeros(32)[::2])  # not contiguous: numpy refuses the buffer
