"""The lane-vectorised compliant step: agreement with the scalar step, and bits that depend on the plant alone."""

from __future__ import annotations

import os
import subprocess
import sys

import numpy as np
import pytest
from numba import njit

from ddhls_gym.physics import Plant
from ddhls_gym.physics import layout as L
from ddhls_gym.physics.compliant import step_batch_compliant, step_one_compliant, step_range_compliant
from ddhls_gym.physics.lanes import LANES, lane_eligible
from ddhls_gym.physics.presets import plant_preset

BIAS = 2 * np.pi  # 60 rpm


@njit(cache=True)
def _eligible(packed: np.ndarray) -> np.ndarray:
    return np.array([lane_eligible(packed[i]) for i in range(packed.shape[0])])


@njit(cache=True)
def _scalar_batch(state, packed, drivetrain, inputs, keys, out) -> None:
    for i in range(state.shape[0]):
        step_one_compliant(state[i], packed[i], drivetrain[i], inputs[i], keys[i], out[i])


def _v2_plant(n: int, drive_mode: str = "dual", omega: float = BIAS, **extra) -> Plant:
    """``n`` v2 plants with different cogging levels and thermal states, at the bias speed."""
    base = plant_preset("v2").replace(**extra)
    fc, fs = base.guide.coulomb, base.guide.static
    params = [base.replace(**{"screw_motor.cogging_amplitude_n_m": 0.002 + 0.001 * k,
                              "guide.coulomb": fc * (1 + 0.02 * k), "guide.static": fs * (1 + 0.02 * k)})
              for k in range(n)]
    plant = Plant(params, drive_mode=drive_mode)
    plant.reset(omega_screw=omega, omega_nut=omega if drive_mode == "dual" else 0.0)
    plant.state[:, L.S_T_NUT] += np.linspace(0.0, 3.0, n)  # not all at one temperature
    return plant


def _commands(plant: Plant, k: int) -> np.ndarray:
    """Hold torques near the steady ones with a slow, plant-dependent wobble (feeds and reversals)."""
    n = plant.state.shape[0]
    wobble = 0.004 * np.sin(0.05 * k + np.arange(n))
    return np.column_stack([0.02 + wobble, 0.02 - 0.5 * wobble])


def _arrays(plant: Plant) -> tuple[np.ndarray, ...]:
    return plant.state, plant.packed, plant.packed_drivetrain, plant.inputs, plant.keys, plant.outputs


def _concat(*plants: Plant) -> list[np.ndarray]:
    return [np.ascontiguousarray(np.concatenate(parts)) for parts in zip(*(_arrays(p) for p in plants), strict=True)]


def test_the_v2_plant_takes_the_lanes_and_other_configurations_do_not():
    assert _eligible(_v2_plant(3).packed).all()
    assert not _eligible(_v2_plant(2, drive_mode="single").packed).any()
    assert not _eligible(_v2_plant(1, **{"screw_motor.bearing_friction": False}).packed).any()
    assert not _eligible(_v2_plant(1, **{"guide.stribeck_exponent": 2.0}).packed).any()
    assert not _eligible(_v2_plant(1, **{"nut_motor.pole_pairs": 0}).packed).any()


def test_lanes_agree_with_the_scalar_step_to_rounding():
    """Two discretisations of the same equations: ≤ 1e-13 relative after 300 periods, one grating count."""
    a, b = _v2_plant(2 * LANES + 3), _v2_plant(2 * LANES + 3)
    sa, sb = _arrays(a), _arrays(b)
    for k in range(300):
        a.inputs[:, :2] = b.inputs[:, :2] = _commands(a, k)
        _scalar_batch(*sa)
        assert step_batch_compliant(*sb) == 0
    cols = [L.S_THETA_N, L.S_PHI, L.S_OMEGA_N, L.S_OMEGA_R, L.S_Z_G, L.S_F_G, L.S_T_NUT, L.S_TM_S]
    rel = np.abs(a.state[:, cols] - b.state[:, cols]) / np.maximum(np.abs(a.state[:, cols]), 1e-300)
    assert rel.max() < 1e-13
    x_a, x_b = a.state[:, L.S_PHI] * a.packed[:, L.P_LEAD] - a.state[:, L.S_DEFL], \
        b.state[:, L.S_PHI] * b.packed[:, L.P_LEAD] - b.state[:, L.S_DEFL]
    assert np.max(np.abs(x_a - x_b)) < 1e-15  # metres: well below a picometre
    q = a.packed[0, L.P_GRAT_Q]
    assert np.max(np.abs(a.outputs[:, L.O_GRATING] - b.outputs[:, L.O_GRATING])) <= q * (1 + 1e-9)


def test_a_plant_gets_the_same_bits_alone_in_a_mixed_batch_and_in_any_split():
    """Eligible plants of two sub-step counts and ineligible single-drive plants, interleaved: every plant
    moves exactly as it does alone, whatever its lane, its block and the split into ranges (threads)."""
    parts = [_v2_plant(LANES + 3), _v2_plant(2, drive_mode="single"), _v2_plant(3, **{"integrator.substeps": 4})]
    batch = _concat(*parts)
    n = batch[0].shape[0]
    # one full block, then partial ones flushed at sub-step changes, with single-drive plants in between
    order = np.r_[np.arange(LANES), [LANES + 3, LANES, LANES + 1, LANES + 5, LANES + 6, LANES + 4, LANES + 2,
                                     LANES + 7]]
    assert sorted(order) == list(range(n))
    batch = [np.ascontiguousarray(x[order]) for x in batch]
    split = [x.copy() for x in batch]
    alone = [[x[i:i + 1].copy() for x in batch] for i in range(n)]
    for k in range(60):
        cmd = 0.02 + 0.004 * np.sin(0.07 * k + np.arange(n))
        for arrs in (batch, split):
            arrs[3][:, 0], arrs[3][:, 1] = cmd, 0.019
        for i, one in enumerate(alone):
            one[3][:, 0], one[3][:, 1] = cmd[i], 0.019
        assert step_batch_compliant(*batch) == 0
        step_range_compliant(*split, 0, 3)
        step_range_compliant(*split, 3, n)
        for one in alone:
            assert step_batch_compliant(*one) == 0
    for i in range(n):
        np.testing.assert_array_equal(batch[0][i], alone[i][0][0])
        np.testing.assert_array_equal(batch[5][i], alone[i][5][0])
    np.testing.assert_array_equal(batch[0], split[0])
    np.testing.assert_array_equal(batch[5], split[5])


@pytest.mark.parametrize("omega", [30.0, -30.0])
def test_a_phase_advancing_0_3_rad_per_sub_step_takes_the_scalar_step(omega):
    """Above the lanes' rotation series (120 ripple periods per rev at 30 rad/s: 0.45 rad per sub-step) the
    plant is stepped by the scalar kernel, bit for bit, while its neighbours stay on the lanes."""
    fast = _v2_plant(1, omega=omega, **{"screw_motor.pole_pairs": 20})
    slow = _v2_plant(LANES)
    assert _eligible(fast.packed).all()  # by its configuration; only its speed sends it to the scalar step
    batch = _concat(slow, fast)
    ref_fast, ref_slow = [x.copy() for x in _arrays(fast)], [x.copy() for x in _arrays(slow)]
    for _ in range(5):
        step_batch_compliant(*batch)
        _scalar_batch(*ref_fast)
        step_batch_compliant(*ref_slow)
    np.testing.assert_array_equal(batch[0][LANES], ref_fast[0][0])
    np.testing.assert_array_equal(batch[5][LANES], ref_fast[5][0])
    np.testing.assert_array_equal(batch[0][:LANES], ref_slow[0])  # the neighbours stayed on the lanes


def test_a_caller_compiled_without_nrt_compiles_the_batch_step(tmp_path):
    """The vector env's step is compiled without NRT; compiling the batch step first from there (a fresh
    process, an empty cache) must work: the lanes' buffers are raw stack pointers, not arrays."""
    code = (
        "import numpy as np\n"
        "from numba import njit\n"
        "from ddhls_gym.physics import Plant\n"
        "from ddhls_gym.physics.compliant import step_batch_compliant\n"
        "from ddhls_gym.physics.presets import plant_preset\n"
        "@njit(_nrt=False)\n"
        "def outer(s, p, d, u, k, o):\n"
        "    return step_batch_compliant(s, p, d, u, k, o)\n"
        "pl = Plant(plant_preset('v2'), n=3)\n"
        "pl.reset(omega_screw=6.283, omega_nut=6.283)\n"
        "print(outer(pl.state, pl.packed, pl.packed_drivetrain, pl.inputs, pl.keys, pl.outputs))\n"
    )
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / "cache")}
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=600)
    assert out.returncode == 0, out.stderr[-2000:]
    assert out.stdout.strip() == "0"
