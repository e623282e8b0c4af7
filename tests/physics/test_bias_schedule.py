"""The bias schedule: validation, and ω0, dω0/dt and θ0 = ∫ω0 against their closed forms."""

import numpy as np
import pytest
from scipy.integrate import quad

from ddhls_gym.errors import ConfigError
from ddhls_gym.physics.bias_schedule import (
    MAX_KNOTS,
    bias_angle_at,
    bias_at,
    bias_rate_at,
    check_schedule,
    pack_schedule,
)

KNOTS = ((0.0, 6.0), (2.0, 6.0), (3.0, 60.0), (7.5, 60.0), (8.0, 10.0))


def test_speed_rate_and_angle_follow_the_knots():
    packed = pack_schedule(check_schedule(KNOTS))
    ts = [0.0, 1.0, 2.0, 2.25, 3.0, 5.0, 7.75, 8.0, 12.0]
    expected = [6.0, 6.0, 6.0, 19.5, 60.0, 60.0, 35.0, 10.0, 10.0]
    for t, w in zip(ts, expected, strict=True):
        assert bias_at(packed, t) == pytest.approx(w, rel=1e-15)
        angle, _ = quad(lambda s: bias_at(packed, s), 0.0, t, points=[2.0, 3.0, 7.5, 8.0], epsabs=1e-12, limit=200)
        assert bias_angle_at(packed, t) == pytest.approx(angle, rel=1e-12, abs=1e-12)
    assert bias_rate_at(packed, 2.5) == pytest.approx(54.0)
    assert bias_rate_at(packed, 7.9) == pytest.approx(-100.0)
    assert bias_rate_at(packed, 1.0) == 0.0 and bias_rate_at(packed, 9.0) == 0.0
    # the angle is the integral of the speed: its step differences are trapezoids of it
    t = np.linspace(0.0, 10.0, 10001)
    theta = np.array([bias_angle_at(packed, x) for x in t])
    w = np.array([bias_at(packed, x) for x in t])
    np.testing.assert_allclose(np.diff(theta), 0.5 * (w[1:] + w[:-1]) * np.diff(t), rtol=1e-9, atol=1e-12)


def test_one_knot_is_a_constant_bias_bit_for_bit():
    packed = pack_schedule(check_schedule([[0, 2 * np.pi]]))
    for k in (0, 1, 17, 600_000):
        t = k * 1e-3
        assert bias_at(packed, t) == 2 * np.pi
        assert bias_angle_at(packed, t) == 2 * np.pi * t  # what a constant bias's reference angle is


@pytest.mark.parametrize(("knots", "match"), [
    ([], "1 to"), ("fast", "1 to"), ([[0, 6]] * (MAX_KNOTS + 1), "1 to"), ([[1.0, 6.0]], "time 0"),
    ([[0, 6], [0, 7]], "increase"), ([[0, 6], [1, 0.0]], r"\(0, 300\]"), ([[0, 6], [1, 400]], r"\(0, 300\]"),
    ([[0, float("nan")]], "finite"), ([[0, 6, 1]], "pair"), ([[0, True]], "pair"),
])
def test_bad_schedules_are_config_errors_naming_the_knot(knots, match):
    with pytest.raises(ConfigError, match=match):
        check_schedule(knots)
