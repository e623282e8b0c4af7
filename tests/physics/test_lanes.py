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
from ddhls_gym.physics.kernel import _dwell_static, _lugre_factors
from ddhls_gym.physics.lanes import (
    LANES,
    W_LU,
    _fill_lane,
    _lugre_levels,
    lane_eligible,
    stack_buffer,
)
from ddhls_gym.physics.presets import plant_preset
from tests.nrt_probe import NRT_PROBE_KEY

BIAS = 2 * np.pi  # 60 rpm


@njit(cache=True)
def _eligible(packed: np.ndarray) -> np.ndarray:
    return np.array([lane_eligible(packed[i]) for i in range(packed.shape[0])])


@njit(cache=True)
def _scalar_batch(state, packed, drivetrain, inputs, keys, out) -> None:
    for i in range(state.shape[0]):
        step_one_compliant(state[i], packed[i], drivetrain[i], inputs[i], keys[i], out[i])


@njit(cache=True)
def _lane_levels(state, packed, drivetrain, inputs, keys, rows, out) -> None:
    """The lanes' (Fc, Fs, σ2) of the five LuGre components of the plants ``rows`` (one block)."""
    wb, xb, fb, index = stack_buffer(760), stack_buffer(432), stack_buffer(120), stack_buffer(8)
    for ln in range(rows.size):
        index[ln] = rows[ln]
        _fill_lane(state, packed, drivetrain, inputs, keys[rows[ln]], rows[ln], wb, xb, fb, ln)
    _lugre_levels(state, packed, index, wb, fb, rows.size)
    for ln in range(rows.size):
        for c in range(5):
            for j in range(3):
                out[ln, c, j] = wb[(W_LU + 6 * c + j) * LANES + ln]


@njit(cache=True)
def _kernel_levels(state, packed, inputs, out) -> None:
    """The scalar kernel's (Fc, Fs, σ2) of each plant: ``_lugre_factors``, then the contact ages' rise of Fs."""
    offsets = (L.P_LUGRE_BS, L.P_LUGRE_G, L.P_LUGRE_BN, L.P_LUGRE_MS, L.P_LUGRE_MN)
    for i in range(state.shape[0]):
        st, prm = state[i], packed[i]
        temps = (st[L.S_T_BS], st[L.S_T_G], st[L.S_T_BN], st[L.S_T_MS], st[L.S_T_MN])
        ages = (st[L.S_AGE_BS], st[L.S_AGE_G], st[L.S_AGE_BN], 0.0, 0.0)
        loads = (abs(inputs[i, L.U_FORCE]), prm[L.P_NORMAL_LOAD], 0.0, 0.0, 0.0)
        for c in range(5):
            fc, fs, s2 = _lugre_factors(prm, offsets[c], temps[c], loads[c])
            if c < 3 and prm[L.P_DWELL] != 0.0:
                fs = _dwell_static(prm, offsets[c], fs, ages[c])
            out[i, c, 0], out[i, c, 1], out[i, c, 2] = fc, fs, s2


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


def test_the_lanes_friction_levels_are_the_kernels_bits_in_and_beyond_the_inline_exponentials_range():
    """Fc, Fs and σ2 at the temperature, load and contact-age factors, computed side by side on the lanes,
    equal the scalar kernel's bit for bit; a lane whose exponent passes |κ ΔT| or |λ ΔT| = 8 takes the
    kernel's own function (libm's exp), its neighbours stay on the inline one."""
    plant = _v2_plant(LANES)
    plant.inputs[:, 2] = np.linspace(-40.0, 40.0, LANES)  # table force: the screw bearings' load factor
    plant.state[:, L.S_AGE_G] = np.linspace(0.0, 2.0, LANES)
    plant.state[2, L.S_T_BS] += 9.0 / plant.packed[2, L.P_LUGRE_BS + L.L_KAPPA]  # κ ΔT = 9: exp(−9)
    plant.state[5, L.S_T_G] -= 9.0 / plant.packed[5, L.P_LUGRE_G + L.L_LAMG]  # λ ΔT = −9: exp(9)
    plant.state[6, L.S_T_MN] += 300.0  # κ ΔT = 3, λ ΔT = 10.8
    lanes, kernel = np.zeros((LANES, 5, 3)), np.zeros((LANES, 5, 3))
    _lane_levels(plant.state, plant.packed, plant.packed_drivetrain, plant.inputs, plant.keys, np.arange(LANES), lanes)
    _kernel_levels(plant.state, plant.packed, plant.inputs, kernel)
    np.testing.assert_array_equal(lanes, kernel)
    assert lanes[5, 1, 2] > 1e3 * lanes[4, 1, 2]  # the beyond-range lanes really left the inline range


def test_the_lanes_sensor_noise_is_the_kernels_in_the_tails_too():
    """With the sensors' quantisation made negligible, every reading of the lanes equals the scalar step's
    to the states' rounding in every period: the same normal on each channel, central or tail (Acklam's
    tails, about one sample in twenty, take the kernel's own sampler)."""
    fine = {"sensors.grating_resolution_m": 1e-18, "sensors.temperature_resolution_k": 1e-15}
    a, b = _v2_plant(LANES + 3, **fine), _v2_plant(LANES + 3, **fine)
    sa, sb = _arrays(a), _arrays(b)
    channels = {L.O_GRATING: 0.3e-9, L.O_TORQUE_S: 1e-3, L.O_TORQUE_N: 1e-3, L.O_TEMP_NUT: 0.005,
                L.O_TEMP_HB: 0.005}
    for k in range(200):
        a.inputs[:, :2] = b.inputs[:, :2] = _commands(a, k)
        _scalar_batch(*sa)
        assert step_batch_compliant(*sb) == 0
        for col, sigma in channels.items():
            assert np.max(np.abs(a.outputs[:, col] - b.outputs[:, col])) < 1e-6 * sigma, (k, col)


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


#: A fresh process compiling the batch step into an empty cache, first from a caller compiled without NRT.
NRT_PROBE = (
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


def start_nrt_probe(cache_dir: str) -> subprocess.Popen:
    """Start :data:`NRT_PROBE` (about a minute of compiling). ``tests/conftest.py`` starts it when the suite
    begins, so that it compiles on the second core while the other tests run."""
    env = {**os.environ, "NUMBA_CACHE_DIR": cache_dir}
    return subprocess.Popen([sys.executable, "-c", NRT_PROBE], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, env=env)


def test_a_caller_compiled_without_nrt_compiles_the_batch_step(request, tmp_path):
    """The vector env's step is compiled without NRT; compiling the batch step first from there (a fresh
    process, an empty cache) must work: the lanes' buffers are raw stack pointers, not arrays."""
    proc = request.config.stash.get(NRT_PROBE_KEY, None) or start_nrt_probe(str(tmp_path / "cache"))
    out, err = proc.communicate(timeout=900)
    assert proc.returncode == 0, err[-2000:]
    assert out.strip() == "0"
