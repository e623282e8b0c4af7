"""PID baseline: pole-placement gains, the documented tuning procedure, sb3-style predict, no gymnasium."""

import numpy as np
import pytest

from baselines.pid import DEFAULT_BANDWIDTH_HZ, PIDController, pole_placement_gains
from baselines.tuning import tune_pid


def test_pole_placement_puts_three_poles_at_minus_bandwidth():
    j, w = 1.4e-3, 2 * np.pi * 40
    kp, ki, kd = pole_placement_gains(j, w)
    poles = np.roots([j, kd, kp, ki])
    np.testing.assert_allclose(poles, -w, rtol=1e-4)


def test_default_bandwidth_is_what_the_documented_procedure_chooses():
    chosen, rows = tune_pid()
    assert chosen == DEFAULT_BANDWIDTH_HZ
    assert any(not r["admissible"] for r in rows)  # the grid reaches instability: the choice is bounded


def test_predict_matches_act_and_resets_on_episode_start():
    obs = np.zeros(23, dtype=np.float32)
    obs[0], obs[21], obs[22] = 1.5, 0.01, 0.05
    a, b = PIDController(), PIDController()
    first = a.act(obs)
    pred, state = b.predict(obs[None, :], episode_start=np.array([True]))
    np.testing.assert_array_equal(first, pred[0])
    assert state is None
    with pytest.raises(ValueError):
        b.predict(np.zeros((2, 23)))


def test_bumpless_start_and_single_drive():
    obs = np.zeros(23, dtype=np.float32)
    obs[21], obs[22] = 0.0066, 0.048
    act = PIDController().act(obs)
    np.testing.assert_allclose(act, obs[21:23], atol=1e-6)  # zero error: exactly the start torques
    assert PIDController(drive_mode="single").act(obs)[1] == 0.0
