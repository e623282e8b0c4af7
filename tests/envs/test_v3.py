"""``DDHLS-v3`` and ``DDHLSResidual-v3``: registered beside v2 on the v3 plant, with a golden rollout.

Regenerate the golden file with ``python -m tests.envs.test_v3`` only when bumping the v3 environment (as
``tests/envs/test_determinism.py`` does for v1 and v2). The rollout runs four times v2's steps at a stride four
times as long: the same 0.6 s of simulated time at the 250 µs servo period, across two episode ends.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

from ddhls_gym.physics.presets import plant_preset
from ddhls_gym.studies.evaluate import DEFAULT_ENV_ID, NEWEST_VERSION
from ddhls_gym.task.observation import N_OBS, OBS_HIGH, OBS_LOW
from ddhls_gym.task.suites import list_cases

from .rollout import obs_digest, rollout

ID = "ddhls_gym/DDHLS-v3"
GOLDEN = Path(__file__).resolve().parents[1] / "data" / "golden_DDHLS-v3.json"
SEED, STEPS, STRIDE = 11, 2400, 100




def test_matches_the_golden_trajectory_of_v3():
    """As ``test_determinism``'s golden test: strided rows to a tolerance, every observation's bits by digest."""
    golden = json.loads(GOLDEN.read_text())
    assert golden["env"] == ID
    data = rollout(golden["seed"], steps=golden["steps"], env_id=ID)
    assert sum(bool(f[0] or f[1]) for f in data["flags"]) >= 2  # crossed episode ends
    np.testing.assert_allclose(data["obs"][:: golden["stride"]], np.array(golden["obs"], dtype=np.float32),
                               rtol=1e-6, atol=1e-6)
    np.testing.assert_allclose(data["reward"][:: golden["stride"]], golden["reward"], rtol=1e-9, atol=1e-12)
    assert data["obs"].dtype == np.float32 and data["obs"].shape[1] == N_OBS
    assert obs_digest(data) == golden["obs_sha256"]


def test_v3_runs_the_v3_plant_with_its_suites_and_v2_stays_the_default():
    env = gym.make(ID).unwrapped
    residual = gym.make("ddhls_gym/DDHLSResidual-v3").unwrapped
    v3 = plant_preset("v3")
    assert env.settings.episode.plant == v3 and residual.settings.episode.plant == v3
    assert env.core.dt == v3.plant_period_s == 250e-6 and residual.servo_steps == v3.servo_steps == 4
    # the v2 suites, but for the robust plants, which perturb the v3 plant's own screw bearings
    v2_cases = {c.name: c for c in list_cases(version=2)}
    v3_cases = {c.name: c for c in list_cases(version=3)}
    assert {n: c for n, c in v3_cases.items() if not n.startswith("robust/")} == {
        n: c for n, c in v2_cases.items() if not n.startswith("robust/")}
    assert set(v3_cases) - set(v2_cases) == {f"robust/{b}__bearings_plus50_stiff" for b in ("1um_s", "sine_1um_0p5hz",
                                                                                           "50nm")}
    for case in (c for n, c in v3_cases.items() if "__bearings_" in n):
        plant = v3.replace(**{f"screw_bearings.{k}": x for k, x in case.plant["screw_bearings"].items()})
        ratio = plant.screw_bearings.coulomb / v3.screw_bearings.coulomb
        assert ratio in (0.8, 1.5)  # a level relative to the v3 bearings, and the bristles follow it
        assert plant.screw_bearings.static / v3.screw_bearings.static == pytest.approx(ratio)
        assert plant.screw_bearings.sigma0 / v3.screw_bearings.sigma0 == pytest.approx(ratio)
    assert env.observation_space == gym.spaces.Box(OBS_LOW, OBS_HIGH, dtype=np.float32)  # v2's
    assert DEFAULT_ENV_ID == "ddhls_gym/DDHLS-v2" and NEWEST_VERSION == 2
    # the v3 plant's keys read onto it, the randomisation and the cases as v2's
    changed = gym.make(ID, plant={"guide": {"coulomb": 9.0}}, randomize=True, task="robust/1um_s__slotted_motors")
    obs, _ = changed.reset(seed=0)
    assert changed.unwrapped.settings.episode.plant.guide.coulomb == 9.0
    assert changed.unwrapped.episode.params.drive.servo_period_s == 250e-6 and np.isfinite(obs).all()


def test_importing_the_package_registers_v3_and_v2_stays_without_a_notice():
    """v3 is registered on import; Gymnasium's "out of date" notice on v2 is filtered, v1's still shows."""
    import subprocess

    code = ("import gymnasium as gym, ddhls_gym\n"
            "assert 'ddhls_gym/DDHLS-v3' in gym.registry and 'ddhls_gym/DDHLSResidual-v3' in gym.registry\n"
            "gym.make('ddhls_gym/DDHLS-v2'); gym.make('ddhls_gym/DDHLSResidual-v2')\n"
            "print('v2 made')\n"
            "gym.make('ddhls_gym/DDHLS-v1')\n")
    out = subprocess.run([sys.executable, "-W", "default::DeprecationWarning", "-c", code], capture_output=True,
                         text=True, timeout=120, check=True)
    assert "v2 made" in out.stdout
    assert "DDHLS-v2 is out of date" not in out.stderr and "DDHLSResidual-v2 is out of date" not in out.stderr
    assert "DDHLS-v1 is out of date" in out.stderr


def _write_golden() -> None:
    data = rollout(SEED, steps=STEPS, env_id=ID)
    GOLDEN.write_text(json.dumps({"env": ID, "seed": SEED, "steps": STEPS, "stride": STRIDE,
                                  "obs": data["obs"][::STRIDE].tolist(),
                                  "reward": data["reward"][::STRIDE].tolist(), "obs_sha256": obs_digest(data)},
                                 indent=1))


if __name__ == "__main__":
    _write_golden()
    sys.exit(0)
