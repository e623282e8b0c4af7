"""The task core on the optional plant mechanisms: compliant kernel, computation delay, deflection and growth."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from ddhls_gym.envs.core import T_R_EFF, RewardWeights, TaskBatch, TaskLimits
from ddhls_gym.errors import PlantInputError
from ddhls_gym.physics import Plant
from ddhls_gym.physics import layout as L
from ddhls_gym.physics.config import load_plant_params
from ddhls_gym.task.references import ConstantFeed

PLANT_V2 = Path(__file__).resolve().parents[2] / "ddhls_gym" / "data" / "plant_v2.toml"


def _pair(drive_mode: str):
    params = load_plant_params(PLANT_V2).replace(**{"drivetrain.thermal_growth": True})
    core = TaskBatch(1, drive_mode, params, TaskLimits(), RewardWeights())
    ref = ConstantFeed(1e-6, duration_s=1.0, ramp_s=0.2)
    bias = 2 * np.pi if drive_mode == "dual" else 0.0
    core.reset_env(0, ref, params, bias_rad_s=bias, oil_temperature_c=25.0, table_force_n=0.0, noise_key=7)
    plant = Plant(params, drive_mode=drive_mode)
    plant.reset_one(0, omega_screw=bias + ref.evaluate(0.0)[1] / params.lead_ratio, omega_nut=bias,
                    oil_temperature_c=25.0, noise_key=7, params=params)
    return params, core, plant


@pytest.mark.parametrize("drive_mode", ["dual", "single"])
def test_core_steps_the_v2_plant_like_the_plant_itself(drive_mode):
    """Through the core, the compliant, delayed, growing plant moves exactly as ``Plant.step`` moves it."""
    _, core, plant = _pair(drive_mode)
    assert core.plant.compliant and core.plant.delay == 1
    rng = np.random.default_rng(0)
    for _ in range(300):
        action = rng.uniform(-0.05, 0.05, 2)
        core.step(action[None, :])
        plant.step(action)
        assert np.array_equal(core.plant.state[0], plant.state[0])
    x = core.info_dict(0)["table_position_m"]
    assert x == plant.table_position_m[0]
    assert plant.state[0, L.S_DEFL] != 0.0  # the deflection is part of the position the core reports


def test_core_penalises_the_commanded_action_not_the_applied_one():
    """With a delay the effort term is that of the action just given, although the plant applies an older one."""
    _, core, _ = _pair("dual")
    action = np.array([[0.3, -0.4]])
    core.step(action)
    w = RewardWeights()
    assert core.task[0, T_R_EFF] == pytest.approx(-0.5 * w.effort * (0.3**2 + 0.4**2))
    assert np.array_equal(core.plant.command_queue[0, -1], action[0])


def test_core_rejects_a_bad_action_and_keeps_the_queue():
    _, core, _ = _pair("dual")
    core.step(np.array([[0.01, 0.2]]))
    state, queue = core.plant.state.copy(), core.plant.command_queue.copy()
    with pytest.raises(PlantInputError):
        core.step(np.array([[np.nan, 0.0]]))
    assert np.array_equal(core.plant.state, state) and np.array_equal(core.plant.command_queue, queue)
