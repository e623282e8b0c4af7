"""PID baseline: pole-placement gains, the documented tuning procedure, sb3-style predict, no gymnasium."""

import subprocess
import sys

import numpy as np
import pytest

from ddhls_gym.baselines.pid import DEFAULT_BANDWIDTH_HZ, PIDController, make_pid, pole_placement_gains
from ddhls_gym.baselines.tuned import TUNED, plant_generation
from ddhls_gym.physics.presets import plant_preset
from ddhls_gym.studies.tuning import tune_pid
from ddhls_gym.task.observation import N_OBS, PREVIOUS_ACTION, Obs


def test_pole_placement_puts_three_poles_at_minus_bandwidth():
    j, w = 1.4e-3, 2 * np.pi * 40
    kp, ki, kd = pole_placement_gains(j, w)
    poles = np.roots([j, kd, kp, ki])
    np.testing.assert_allclose(poles, -w, rtol=1e-4)


@pytest.mark.parametrize("version", [1, 2, pytest.param(3, marks=pytest.mark.slow)])
def test_tuned_bandwidth_is_what_the_documented_procedure_chooses(version):
    chosen, rows = tune_pid(version=version)
    assert chosen == TUNED[f"v{version}"].bandwidth_hz
    assert any(not r["admissible"] for r in rows)  # the grid reaches instability: the choice is bounded
    assert TUNED["v1"].bandwidth_hz == DEFAULT_BANDWIDTH_HZ


def test_a_controller_takes_its_plant_generations_bandwidth():
    assert PIDController().bandwidth_hz == TUNED["v1"].bandwidth_hz  # the parameter defaults: the v1 plant
    assert make_pid().bandwidth_hz == TUNED["v2"].bandwidth_hz  # the factory designs for the newest plant
    assert make_pid(bandwidth_hz=12.0).bandwidth_hz == 12.0
    assert plant_generation(plant_preset("v2")) == "v2" and plant_generation(plant_preset("v1")) == "v1"


def test_predict_matches_act_and_resets_on_episode_start():
    obs = np.zeros(N_OBS, dtype=np.float32)
    obs[Obs.TABLE_ERROR], obs[Obs.PREVIOUS_ACTION_SCREW], obs[Obs.PREVIOUS_ACTION_NUT] = 1.5, 0.01, 0.05
    a, b = PIDController(), PIDController()
    first = a.act(obs)
    pred, state = b.predict(obs[None, :], episode_start=np.array([True]))
    np.testing.assert_array_equal(first, pred[0])
    assert state is None
    with pytest.raises(ValueError):
        b.predict(np.zeros((2, N_OBS)))


def test_bumpless_start_and_single_drive():
    obs = np.zeros(N_OBS, dtype=np.float32)
    obs[Obs.PREVIOUS_ACTION_SCREW], obs[Obs.PREVIOUS_ACTION_NUT] = 0.0066, 0.048
    act = PIDController().act(obs)
    np.testing.assert_allclose(act, obs[PREVIOUS_ACTION], atol=1e-6)  # zero error: exactly the start torques
    assert PIDController(drive_mode="single").act(obs)[1] == 0.0


def test_needs_no_gymnasium_to_act():
    """In a fresh interpreter with gymnasium made unimportable before any import, the PID imports and acts."""
    code = """
import sys
sys.modules["gymnasium"] = None  # `import gymnasium` now raises ImportError
import numpy as np
from ddhls_gym.baselines.pid import PIDController
from ddhls_gym.task.observation import N_OBS, Obs
obs = np.zeros(N_OBS, dtype=np.float32)
obs[Obs.PREVIOUS_ACTION_SCREW], obs[Obs.PREVIOUS_ACTION_NUT] = 0.0066, 0.048
act = PIDController().act(obs)
assert act.shape == (2,) and act.dtype == np.float32, act
np.testing.assert_allclose(act, [0.0066, 0.048], atol=1e-6)
assert sys.modules["gymnasium"] is None and not [m for m in sys.modules if m.startswith("gymnasium.")]
print("acted")
"""
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert done.returncode == 0 and done.stdout.strip() == "acted", done.stderr
