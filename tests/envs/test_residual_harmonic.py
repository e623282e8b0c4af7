"""The harmonic residuals (``residual_action="harmonic"``, ``"harmonic_adaptation"`` and ``"harmonic_phased"``):
zero == AACA, the documented laws, no slow torque, no torque without a harmonic error, the loop model's phase,
vector == single envs."""

import gymnasium as gym
import numpy as np
import pytest

import ddhls_gym  # noqa: F401
from ddhls_gym.envs.residual.base import null_action
from ddhls_gym.envs.residual.harmonic import (
    HARMONIC_GAIN_N_M_S,
    HARMONIC_TAU_S,
    PHASE_RANGE_RAD,
    HarmonicBank,
    harmonic_orders,
)
from ddhls_gym.errors import ConfigError, PlantInputError
from ddhls_gym.physics.params import PlantParams
from ddhls_gym.task.observation import HARMONIC_OBS_NAMES, N_RESIDUAL_OBS, Obs

from .rollout import assert_vector_matches_singles

ID = "ddhls_gym/DDHLSResidual-v2"
CASE = "low-speed/1um_s"  # 60 rpm bias: the cogging at 36 Hz and the ripple at 24 Hz per motor
DT = 1e-3


KINDS = ["harmonic", "harmonic_adaptation", "harmonic_phased"]


@pytest.mark.parametrize("kind", KINDS)
def test_zero_action_is_the_base_alone_bit_for_bit(kind):
    env = gym.make(ID, task=CASE, residual_action=kind)
    plain = gym.make(ID, task=CASE)
    assert env.action_space.shape == (8,)
    assert env.observation_space.shape == (N_RESIDUAL_OBS + len(HARMONIC_OBS_NAMES),)
    obs, _ = env.reset(seed=3)
    ref, _ = plain.reset(seed=3)
    np.testing.assert_array_equal(obs[:N_RESIDUAL_OBS], ref)
    null = null_action(kind)
    assert np.all(null == (-np.tile([1.0, 0.0], 4) if kind == "harmonic_phased" else 0.0))
    for _ in range(300):
        obs, r, *_ = env.step(null)
        ref, r_ref, *_ = plain.step(np.zeros(2, dtype=np.float32))
        np.testing.assert_array_equal(obs[:N_RESIDUAL_OBS], ref)
        assert r == r_ref
    assert np.all(obs[N_RESIDUAL_OBS:N_RESIDUAL_OBS + 8] == 0.0)  # no amplitude without an action


def _angles(o):
    return np.array([np.arctan2(np.float64(o[Obs.SIN_SCREW]), np.float64(o[Obs.COS_SCREW])),
                     np.arctan2(np.float64(o[Obs.SIN_NUT]), np.float64(o[Obs.COS_NUT]))])


def _turned(u, speed, orders, loop):
    """``"harmonic_phased"``'s (a, b) per harmonic, from the documented law with complex numbers."""
    out = np.zeros(8)
    for h in range(4):
        m = h // 2
        w = abs(orders[h] * speed[m])
        j, c1, ki, c2, wc, lag, current, w_max = loop[m]
        if w == 0.0 or w > w_max:
            continue
        s = 1j * w
        feedback = j * (c1 * s + ki) + c2 * (s + c1 + ki / s) + wc
        response = 1.0 / ((j * s * s + np.exp(-s * lag) * feedback) * (1.0 + s * current))
        g = -response if m == 0 else response  # z = x_d − x against each motor's torque
        psi = -np.angle(g) + PHASE_RANGE_RAD * u[2 * h + 1]
        out[2 * h:2 * h + 2] = 0.5 * (1.0 + u[2 * h]) * np.array([np.cos(psi), np.sin(psi)])
    return out


@pytest.mark.parametrize("kind", KINDS)
def test_torque_follows_the_documented_law_recomputed_from_the_observations(kind):
    env = gym.make(ID, task=CASE, residual_action=kind)
    loop = env.unwrapped.base.harmonic.loop
    orders = harmonic_orders(env.unwrapped.base.params)
    lead = (env.unwrapped.base.params.integrator.computation_delay_periods + 0.5) * DT
    obs, _ = env.reset(seed=1)
    prev_angle, speed = _angles(obs), np.zeros(2)
    amp, demod = np.zeros(8), np.zeros(8)
    alpha = 1.0 - np.exp(-DT / 0.1)
    rng = np.random.default_rng(0)
    motor = [0, 0, 1, 1]
    for k in range(400):
        angle = _angles(obs)
        if k > 0:
            speed = (np.remainder(angle - prev_angle + np.pi, 2 * np.pi) - np.pi) / DT
        prev_angle = angle
        z = float(obs[Obs.TABLE_ERROR])
        basis = np.zeros(8)
        for h in range(4):
            phase = orders[h] * angle[motor[h]]
            demod[2 * h] += alpha * (z * np.sin(phase) - demod[2 * h])
            demod[2 * h + 1] += alpha * (z * np.cos(phase) - demod[2 * h + 1])
            ahead = phase + orders[h] * speed[motor[h]] * lead
            basis[2 * h:2 * h + 2] = np.sin(ahead), np.cos(ahead)
        np.testing.assert_allclose(obs[N_RESIDUAL_OBS + 8:], 2.0 * demod, rtol=1e-5, atol=1e-6)
        action = rng.uniform(-1.5, 1.5, 8).astype(np.float32)
        u = np.clip(action.astype(np.float64), -1, 1)
        if kind == "harmonic":
            amp = amp + (1.0 - np.exp(-DT / HARMONIC_TAU_S)) * (u - amp)
        else:  # each harmonic's amplitudes move against its demodulated error, turned and scaled by the action
            if kind == "harmonic_phased":
                u = _turned(u, speed, orders, loop)
            gain = HARMONIC_GAIN_N_M_S * DT / (0.01 * 4.0)
            d = 2.0 * demod
            for h in range(4):
                a, b = u[2 * h], u[2 * h + 1]
                ds, dc = d[2 * h], d[2 * h + 1]
                amp[2 * h:2 * h + 2] = np.clip(amp[2 * h:2 * h + 2] - gain * np.array([a * ds - b * dc,
                                                                                     b * ds + a * dc]), -1, 1)
        expected = np.clip([amp[:4] @ basis[:4], amp[4:] @ basis[4:]], -1, 1)
        obs, _, term, trunc, info = env.step(action)
        np.testing.assert_allclose(info["residual_action"], expected, rtol=1e-7, atol=1e-10)
        np.testing.assert_allclose(obs[N_RESIDUAL_OBS:N_RESIDUAL_OBS + 8], amp, rtol=1e-6, atol=1e-7)
        assert env.observation_space.contains(obs)
        assert not (term or trunc)


def test_a_phase_locked_action_cannot_inject_slow_torque():
    """A torque residual holds a mean torque of its full authority with a constant action. The harmonic residual's
    mean needs amplitudes that follow the harmonic's phase; its low-pass passes that at most as 1 / (2 |1 + j ω_h τ|),
    about 0.044 of the authority at 36 per revolution and 60 rpm."""
    env = gym.make(ID, task=CASE, residual_action="harmonic")
    obs, _ = env.reset(seed=0)
    torques = []
    for _ in range(900):
        action = np.zeros(8, dtype=np.float32)
        action[1] = float(obs[Obs.SIN_SCREW_COGGING])  # the low-pass turns it by about 90°: A_cos follows cos Nθ
        obs, _, term, trunc, info = env.step(action)
        torques.append(info["residual_action"][0])
        assert not (term or trunc)
    bound = 0.5 / np.hypot(1.0, 36 * 2 * np.pi * HARMONIC_TAU_S)  # at 1 rev/s
    assert 0.8 * bound < abs(np.mean(torques[100:])) < 1.1 * bound


def test_a_constant_action_puts_the_torque_at_its_harmonic():
    env = gym.make(ID, task=CASE, residual_action="harmonic")
    env.reset(seed=0)
    action = np.zeros(8, dtype=np.float32)
    action[0] = 1.0  # the screw cogging's sin amplitude rises to 1 (time constant 0.05 s) and stays
    torques = [env.step(action)[4]["residual_action"][0] for _ in range(1000)]
    r = np.array(torques[200:])
    spectrum = np.abs(np.fft.rfft(r)) ** 2
    freq = np.fft.rfftfreq(r.size, DT)
    assert spectrum[freq < 10.0].sum() < 0.01 * spectrum.sum()
    assert abs(freq[np.argmax(spectrum)] - 36.0) < 2.0
    assert np.isclose(np.max(np.abs(r)), 1.0, atol=0.02)


def test_a_fixed_adaptation_cancels_the_cogging_and_ripple():
    """The adaptation space holds a strong policy: one constant action (gain 0.5, the loop's phase at 60 rpm)."""
    rms = {}
    for kind, action in (("torque", np.zeros(2)), ("harmonic_adaptation", np.tile([0.0, -0.5], 4))):
        env = gym.make(ID, task=CASE, residual_action=kind)
        env.reset(seed=0)
        while True:
            *_, term, trunc, info = env.step(action.astype(np.float32))
            if term or trunc:
                break
        rms[kind] = info["episode_metrics"]["rms_error_nm"]
    assert rms["harmonic_adaptation"] < 0.2 * rms["torque"]  # 67.8 -> 4.6 nm


def test_no_harmonic_error_no_adaptation():
    """Without a table error the adapted amplitudes stay zero whatever the actions: the torque needs an error to
    follow."""
    bank = HarmonicBank(2, PlantParams(), DT, adaptation=True)
    obs = np.zeros((2, 23), dtype=np.float32)
    rng = np.random.default_rng(0)
    theta = 0.0
    for k in range(200):
        theta += 2 * np.pi * DT
        obs[:, Obs.SIN_SCREW], obs[:, Obs.COS_SCREW] = np.sin(theta), np.cos(theta)
        obs[:, Obs.SIN_NUT], obs[:, Obs.COS_NUT] = np.sin(theta), np.cos(theta)
        if k == 0:
            bank.start(np.array([0, 1]), obs)
        else:
            bank.update(np.array([0, 1]), obs)
        out = bank.torque(rng.uniform(-1, 1, (2, 8)))
        assert np.all(out == 0.0) and np.all(bank.amplitudes == 0.0)


def test_order_zero_adds_nothing():
    params = PlantParams().replace(**{"screw_motor.pole_pairs": 0})
    assert harmonic_orders(params)[1] == 0.0
    bank = HarmonicBank(1, params, DT)
    obs = np.zeros((1, 23), dtype=np.float32)
    obs[0, Obs.COS_SCREW] = obs[0, Obs.COS_NUT] = 1.0
    bank.start(np.array([0]), obs)
    action = np.zeros((1, 8))
    action[0, 2:4] = 1.0  # the screw ripple's amplitudes, of order 0
    for _ in range(20):
        out = bank.torque(action)
        bank.update(np.array([0]), obs)
        assert out[0, 0] == 0.0


@pytest.mark.parametrize("kind", KINDS)
def test_vector_entry_point_matches_single_envs(kind):
    n = 3
    kwargs = {"randomize": True, "episode_s": 0.12, "residual_action": kind, "observe_bias_speed": True}

    def check(i, info_v, info, ended):
        np.testing.assert_array_equal(info_v["residual_action"][i], info["residual_action"])

    ends = assert_vector_matches_singles(ID, n, 2, kwargs, 280, lambda rng, obs_s: rng.uniform(-1.2, 1.2, (n, 8)),
                                         check)
    assert ends >= n


@pytest.mark.parametrize("bad", [np.zeros(2), np.full(8, np.nan), "x"])
def test_bad_action_raises(bad):
    env = gym.make(ID, task=CASE, residual_action="harmonic")
    env.reset(seed=0)
    with pytest.raises(PlantInputError):
        env.step(bad)


def test_unknown_residual_action_is_a_config_error():
    with pytest.raises(ConfigError, match="residual_action"):
        gym.make(ID, residual_action="amplitude")


def test_residual_harmonics_leave_out_the_others():
    env = gym.make(ID, task=CASE, residual_action="harmonic", residual_harmonics=["ripple"])
    env.reset(seed=0)
    action = np.ones(8, dtype=np.float32)
    torques = []
    for _ in range(1000):
        obs, _, _, _, info = env.step(action)
        torques.append(info["residual_action"][0])
    cogging = [0, 1, 4, 5]  # the cogging harmonics' sin and cos, screw then nut
    extra = obs[N_RESIDUAL_OBS:]
    assert np.all(extra[cogging] == 0.0) and np.all(extra[8:][cogging] == 0.0)
    assert np.all(extra[[2, 3, 6, 7]] > 0.9)
    r = np.array(torques[300:])
    freq = np.fft.rfftfreq(r.size, DT)
    assert abs(freq[np.argmax(np.abs(np.fft.rfft(r)))] - 24.0) < 2.0  # the ripple, 24 per revolution at 1 rev/s


@pytest.mark.parametrize("bad", [[], ["ripple", "ripple"], ["teeth"], "ripple", [1]])
def test_bad_residual_harmonics_are_a_config_error(bad):
    with pytest.raises(ConfigError, match="residual_harmonics"):
        gym.make(ID, residual_action="harmonic", residual_harmonics=bad)


def test_the_loop_constants_are_aacas_design():
    env = gym.make(ID, task=CASE, residual_action="harmonic_phased")
    loop = env.unwrapped.base.harmonic.loop
    aaca = env.unwrapped.base._factory(env.unwrapped.base.params, drive_mode="dual", control_period_s=DT)
    w = aaca.c1
    assert loop.shape == (2, 8)
    np.testing.assert_allclose(loop[:, 0], aaca.j_nom)
    np.testing.assert_allclose(loop[:, 1:5], [[w, w * w / 2, 2 * j * w, j * w * w / 2] for j in aaca.j_nom])
    assert np.all(loop[:, 5] == 2 * DT)  # one period of delay, the hold and the speed's backward difference
    assert np.all(loop[:, 6] == 3e-4)  # the motors' current loop
    assert 2 * np.pi * 200 < loop[0, 7] < 2 * np.pi * 300  # 0.7 of the compliant drive train's axial mode


def _rms(task, action, bias_rpm=None, **kwargs):
    extra = {} if bias_rpm is None else {"bias_rad_s": bias_rpm / 60 * 2 * np.pi}
    env = gym.make(ID, task=task, residual_action="harmonic_phased", **extra, **kwargs)
    env.reset(seed=0)
    while True:
        *_, term, trunc, info = env.step(np.asarray(action, dtype=np.float32))
        if term or trunc:
            return info["episode_metrics"]["rms_error_nm"]


@pytest.mark.parametrize("rpm", [60, 120, 200])
def test_the_loop_phase_cancels_the_cogging_at_every_bias_speed(rpm):
    """One constant action (gain 0.3, no correction) at 60, 120 and 200 rpm with slotted motors: the cogging's 36 Hz,
    72 Hz and 120 Hz lie on both sides of the 20 Hz loop, where a fixed angle (``"harmonic_adaptation"``) fails
    (``docs/benchmark.md``). Measured: 0.032, 0.066 and 0.169 of AACA's RMS."""
    task = "robust/1um_s__slotted_motors"
    alone = _rms(task, null_action("harmonic_phased"), rpm)
    assert _rms(task, np.tile([-0.4, 0.0], 4), rpm) < 0.7 * alone  # gain 0.5 (1 - 0.4) = 0.3


def test_the_null_gain_and_high_harmonics_do_not_adapt():
    env = gym.make(ID, task="macro-speed/1um_s_600rpm", residual_action="harmonic_phased")
    env.reset(seed=0)
    action = np.tile([1.0, 0.0], 4).astype(np.float32)
    action[2:4] = action[6:8] = (-1.0, 1.0)  # the ripple harmonics: the lowest gain action holds them
    for _ in range(500):
        obs, *_ = env.step(action)
    amplitudes = obs[N_RESIDUAL_OBS:N_RESIDUAL_OBS + 8]
    # 600 rpm: the cogging's 360 Hz lies above 0.7 of the axial mode, where the rigid model's phase is not used
    assert np.all(amplitudes == 0.0)


# --- the loop-phased law's noise gate (``harmonic_gate``) ----------------------------------------------------------


@pytest.mark.parametrize("kind", ["torque", "harmonic", "harmonic_adaptation"])
def test_the_gate_is_for_the_phased_law_only(kind):
    with pytest.raises(ConfigError, match="harmonic_gate"):
        gym.make(ID, residual_action=kind, harmonic_gate=True)


@pytest.mark.parametrize("bad", [1, "yes", None])
def test_a_non_boolean_gate_is_a_config_error(bad):
    with pytest.raises(ConfigError, match="harmonic_gate"):
        gym.make(ID, residual_action="harmonic_phased", harmonic_gate=bad)


def _law_rms(task, seed, gate):
    """RMS [nm] of the untrained phased law (zero action) with or without the gate, and of the base alone."""
    env = gym.make(ID, task=task, residual_action="harmonic_phased", harmonic_gate=gate)
    out = []
    for action in (np.zeros(8, dtype=np.float32), null_action("harmonic_phased")):
        env.reset(seed=seed)
        while True:
            *_, term, trunc, info = env.step(action)
            if term or trunc:
                out.append(info["episode_metrics"]["rms_error_nm"])
                break
    return out


def test_the_gated_law_does_no_harm_where_there_is_nothing_to_cancel():
    """Slotless motors, no ripple, calibrated current sensors: the ungated law follows the demodulated noise
    (measured up to 1.14x the base), the gated one stays within 5 % of the base on every seed."""
    task = "robust/1um_s__slotless_calibrated"
    for seed in (0, 1, 2):
        gated, alone = _law_rms(task, seed, True)
        assert gated <= 1.05 * alone, (seed, gated, alone)


def test_the_gated_law_still_cancels_the_cogging():
    gated, alone = _law_rms(CASE, 0, True)
    ungated, _ = _law_rms(CASE, 0, False)
    assert gated < 0.3 * alone, (gated, alone)
    assert gated < 2.5 * ungated, (gated, ungated)


def test_the_gated_vector_env_matches_single_envs():
    n = 3
    kwargs = {"randomize": True, "episode_s": 0.12, "residual_action": "harmonic_phased", "observe_bias_speed": True,
              "harmonic_gate": True}

    def check(i, info_v, info, ended):
        np.testing.assert_array_equal(info_v["residual_action"][i], info["residual_action"])

    ends = assert_vector_matches_singles(ID, n, 2, kwargs, 280, lambda rng, obs_s: rng.uniform(-1.2, 1.2, (n, 8)),
                                         check)
    assert ends >= n
