"""AFC: adaptive feedforward cancellation of the motors' shaft-angle harmonics on top of AACA (``aaca-afc``).

The law is checked on synthetic observations (a stub base controller, shaft angles turning at constant speeds,
a table error made up for the test) and in closed loop on ``DDHLS-v3`` (short ``low-speed`` cases).
"""

import math

import numpy as np
import pytest

from ddhls_gym.baselines.aaca import AACAController, make_aaca
from ddhls_gym.baselines.afc import AFC_KINDS, AFCController, AFCGains, afc_orders
from ddhls_gym.baselines.tuned import TUNED
from ddhls_gym.envs.episode import env_plant
from ddhls_gym.errors import ConfigError
from ddhls_gym.studies.evaluate import design_plant, evaluate_cases, run_case
from ddhls_gym.task.controllers import controller_factory, make_controller
from ddhls_gym.task.noise_gate import GATE_OFFSET_ORDERS, GATE_TAU_S
from ddhls_gym.task.observation import N_OBS, Obs

V3 = env_plant(None, 3)
CASE = "low-speed/100nm_s"  # 3 s
#: The v3 plant without any motor harmonic (no cogging, ripple or current-sensor error on either motor).
SLOTLESS = {m: {"cogging_amplitude_n_m": 0.0, "ripple_fraction": 0.0, "current_offset_fraction": 0.0,
                "current_gain_mismatch": 0.0} for m in ("screw_motor", "nut_motor")}
#: Harmonic index per kind in the rows of ``afc_orders`` and ``AFCController.amplitudes``.
H = {kind: i for i, kind in enumerate(AFC_KINDS)}

SCREW_SPEED = 2.0 * math.pi  # rad/s: the v3 bias speed of the low-speed cases (1 rev/s)
NUT_SPEED = 1.37 * 2.0 * math.pi  # a speed whose harmonics lie apart from the screw's


# --- the orders -------------------------------------------------------------------------------------------------


def test_the_v3_orders_are_the_cogging_the_ripple_and_the_current_sensor_orders():
    orders = afc_orders(V3)
    for m, motor in enumerate((V3.screw_motor, V3.nut_motor)):
        pp = motor.pole_pairs
        expected = [motor.cogging_periods_per_rev, pp * motor.ripple_electrical_harmonic, pp, 2 * pp]
        assert orders[m].tolist() == expected
    assert orders.tolist() == [[36.0, 24.0, 4.0, 8.0], [36.0, 24.0, 4.0, 8.0]]


@pytest.mark.parametrize(("cogging_periods", "screw_row"), [
    (24, [24.0, 0.0, 4.0, 8.0]),  # the cogging order is the ripple's: the ripple's entry goes
    (8, [8.0, 24.0, 4.0, 0.0]),  # ... the current-gain order: that entry goes
    (0, [0.0, 24.0, 4.0, 8.0]),  # no slots: no cogging order
])
def test_a_repeated_or_zero_order_is_left_out_of_that_motors_row_only(cogging_periods, screw_row):
    params = env_plant({"screw_motor": {"cogging_periods_per_rev": cogging_periods}}, 3)
    orders = afc_orders(params)
    assert orders[0].tolist() == screw_row
    assert orders[1].tolist() == [36.0, 24.0, 4.0, 8.0]  # the nut motor keeps its own


def test_kinds_select_the_orders_and_a_duplicate_counts_among_the_selected_only():
    assert afc_orders(V3, ("ripple",)).tolist() == [[0.0, 24.0, 0.0, 0.0]] * 2
    assert afc_orders(V3, ("ripple", "current_offset", "current_gain")).tolist() == [[0.0, 24.0, 4.0, 8.0]] * 2
    params = env_plant({"screw_motor": {"cogging_periods_per_rev": 8}}, 3)
    assert afc_orders(params, ("current_gain",))[0].tolist() == [0.0, 0.0, 0.0, 8.0]  # no cogging kind to repeat


# --- the gains --------------------------------------------------------------------------------------------------


@pytest.mark.parametrize(("field", "value"), [
    ("gain", -0.1), ("gain", math.nan), ("gain", math.inf), ("gain", True), ("gain", "1"),
    ("authority", 0.0), ("authority", 1.5), ("authority", -0.01), ("authority", math.nan),
    ("leakage_per_s", -1.0), ("gate_tau_s", math.nan), ("gate_tau_s", -1.0),
    ("kinds", ("bogus",)), ("kinds", ("cogging", "bogus")), ("kinds", ()), ("kinds", "rippel"),
])
def test_a_bad_gain_field_raises_config_error_naming_it(field, value):
    with pytest.raises(ConfigError, match=rf"^afc_gains\.{field}:"):
        AFCGains(**{field: value})


def test_kinds_may_be_one_name_or_a_list_and_are_kept_as_a_tuple():
    assert AFCGains(kinds="ripple").kinds == ("ripple",)
    assert AFCGains(kinds=["cogging", "ripple"]).kinds == ("cogging", "ripple")
    assert AFCGains().kinds == AFC_KINDS
    assert AFCGains(authority=1.0, gain=0.0, gate_tau_s=0.0).authority == 1.0  # the closed ends are valid


@pytest.mark.parametrize(("afc", "named"), [
    ({"bogus": 1}, "bogus"),
    ({"gain": -1.0}, "afc_gains.gain"),
    ({"kinds": ["ripple", "nope"]}, "afc_gains.kinds"),
    ([("gain", 1.0)], "afc_gains"),  # not a mapping
])
def test_the_registry_rejects_a_bad_afc_option_naming_it(afc, named):
    with pytest.raises(ConfigError, match=named):
        make_controller("aaca-afc", V3, afc=afc)


# --- the registry -----------------------------------------------------------------------------------------------


def test_aaca_afc_and_aaca_cc_afc_are_aaca_and_aaca_cc_with_a_canceller():
    full = make_controller("aaca-afc", V3)
    cc = make_controller("aaca-cc-afc", V3)
    for ctrl in (full, cc):
        assert isinstance(ctrl, AFCController) and isinstance(ctrl.base, AACAController)
        assert ctrl.dt == ctrl.base.dt == V3.plant_period_s
        np.testing.assert_array_equal(ctrl.loop, ctrl.base.shaft_loop())
    assert not full.base.gains.cogging_compensation
    assert full.gains.kinds == AFC_KINDS and np.all(full.orders[:, H["cogging"]] == 36.0)
    assert cc.base.gains.cogging_compensation  # AACA+CC cancels the cogging by its own law ...
    assert "cogging" not in cc.gains.kinds  # ... so the canceller leaves it out
    assert cc.orders.tolist() == [[0.0, 24.0, 4.0, 8.0]] * 2


def test_the_tuned_gain_is_that_of_the_design_plants_generation_and_an_explicit_one_wins():
    assert TUNED["v2"].afc_gain != TUNED["v3"].afc_gain  # else this test tells nothing
    assert make_controller("aaca-afc").gains.gain == TUNED["v2"].afc_gain  # the default plant is v2's
    assert make_controller("aaca-afc", design_plant(None, 2)).gains.gain == TUNED["v2"].afc_gain
    assert make_controller("aaca-afc", V3).gains.gain == TUNED["v3"].afc_gain
    assert make_controller("aaca-cc-afc", V3).gains.gain == TUNED["v3"].afc_gain
    mine = make_controller("aaca-cc-afc", V3, afc={"gain": 0.25, "leakage_per_s": 0.5})
    assert (mine.gains.gain, mine.gains.leakage_per_s) == (0.25, 0.5)
    assert "cogging" not in mine.gains.kinds  # the registry's kinds survive a mapping of other fields


# --- the law on synthetic observations --------------------------------------------------------------------------


class StubBase:
    """A base controller that commands ``command`` whatever it observes, with a real AACA's loop model."""

    def __init__(self, params=V3, command=(0.0, 0.0), drive_mode="dual"):
        self.aaca = make_aaca(params, drive_mode=drive_mode)
        self.params, self.dt = params, self.aaca.dt
        self.command = np.array(command, dtype=np.float32)
        self.resets = 0

    def shaft_loop(self):
        return self.aaca.shaft_loop()

    def reset(self, seed=None):
        self.resets += 1

    def act(self, observation):
        return self.command.copy()


def drive(ctrl, error, seconds, screw_speed=SCREW_SPEED, nut_speed=NUT_SPEED, trace=False):
    """Feed ``ctrl`` observations with the shafts at constant speeds and the table error ``error(θ_s, t)`` [nm].

    Returns the commands (steps, 2) and, with ``trace``, the amplitudes after every step (steps, 2, H, 2).
    """
    obs = np.zeros(N_OBS, dtype=np.float32)
    steps = round(seconds / ctrl.dt)
    commands = np.zeros((steps, 2), dtype=np.float32)
    amps = np.zeros((steps, *ctrl.amplitudes.shape)) if trace else None
    for i in range(steps):
        t = i * ctrl.dt
        screw, nut = 0.3 + screw_speed * t, -1.1 + nut_speed * t
        obs[Obs.TABLE_ERROR] = 0.01 * error(screw, t)  # units of 100 nm
        obs[Obs.SIN_SCREW], obs[Obs.COS_SCREW] = math.sin(screw), math.cos(screw)
        obs[Obs.SIN_NUT], obs[Obs.COS_NUT] = math.sin(nut), math.cos(nut)
        commands[i] = ctrl.act(obs)
        if trace:
            amps[i] = ctrl.amplitudes
    return commands, amps


def magnitudes(ctrl):
    """|A| of each motor's harmonics (2, H), in units of the authority."""
    return np.hypot(ctrl.amplitudes[..., 0], ctrl.amplitudes[..., 1])


def late_swing(amps, dt, after_s=2.0, motor=0, harmonic=H["ripple"]):
    """The largest peak-to-peak of one harmonic's (sin, cos) amplitudes after ``after_s`` (past the gate's warm-up)."""
    late = amps[round(after_s / dt):, motor, harmonic]
    return float(np.ptp(late, axis=0).max())


def test_without_error_the_amplitudes_stay_zero_and_the_command_is_the_bases():
    base = StubBase(command=(0.25, -0.125))
    ctrl = AFCController(base, AFCGains(gain=2.0))
    ctrl.reset(0)
    commands, _ = drive(ctrl, lambda th, t: 0.0, 0.5)
    assert np.all(ctrl.amplitudes == 0.0)
    assert np.all(commands == base.command)  # bit for bit: nothing added
    assert commands.dtype == np.float32


@pytest.mark.parametrize("kind", AFC_KINDS)
def test_an_error_at_a_harmonic_of_the_screw_angle_adapts_that_amplitude_alone(kind):
    ctrl = AFCController(StubBase(), AFCGains(gain=2.0))  # the gate on, as tuned
    ctrl.reset(0)
    order = afc_orders(V3)[0, H[kind]]
    drive(ctrl, lambda th, t: 5.0 * math.sin(order * th + 0.4), 2.0)
    mags = magnitudes(ctrl)
    target = mags[0, H[kind]]
    assert target > 0.1, mags  # measured 0.3 to 0.5 after 2 s
    others = np.delete(mags.ravel(), H[kind])
    assert np.all(others < 0.1 * target), mags  # measured at most 6 % (the nut's order 4 near the screw's)
    np.testing.assert_allclose(ctrl.cancelling_amplitudes_n_m(),
                               mags * ctrl.gains.authority * V3.screw_motor.peak_torque_n_m, rtol=1e-12)


def test_the_cancelling_command_is_the_amplitudes_harmonic_within_the_authority():
    ctrl = AFCController(StubBase(command=(0.5, 0.0)), AFCGains(gain=2.0, authority=0.02))
    ctrl.reset(0)
    commands, _ = drive(ctrl, lambda th, t: 20.0 * math.sin(24.0 * th), 1.0)
    added = commands[:, 0].astype(np.float64) - 0.5
    assert np.abs(added).max() <= 0.02 + 1e-7  # never beyond the authority
    assert np.abs(added[-400:]).max() > 0.5 * 0.02 * magnitudes(ctrl)[0, H["ripple"]]  # and it is commanded


def test_a_harmonic_holds_at_zero_speed_and_above_the_loop_models_range():
    still = AFCController(StubBase(), AFCGains(gain=2.0))
    still.reset(0)
    drive(still, lambda th, t: 5.0 + 5.0 * math.sin(30.0 * t), 0.5, screw_speed=0.0, nut_speed=0.0)
    assert np.all(still.amplitudes == 0.0)  # no speed, no frequency: nothing adapts

    ctrl = AFCController(StubBase(), AFCGains(gain=2.0))
    ctrl.reset(0)
    w_max = ctrl.loop[0, 7]
    speed = 1.1 * w_max / 36.0  # the cogging's frequency above the range, the ripple's (24/36 of it) inside
    drive(ctrl, lambda th, t: 5.0 * math.sin(36.0 * th) + 5.0 * math.sin(24.0 * th), 1.0, screw_speed=speed)
    assert np.all(ctrl.amplitudes[0, H["cogging"]] == 0.0)
    assert magnitudes(ctrl)[0, H["ripple"]] > 0.05


def gate_swings(error):
    """The late-window amplitude swing with the gate (1: ``GATE_TAU_S``) and without (0), for a table error."""
    swing = {}
    for gated in (1.0, 0.0):
        tau = GATE_TAU_S * gated
        ctrl = AFCController(StubBase(), AFCGains(gain=2.0, gate_tau_s=tau))
        ctrl.reset(0)
        _, amps = drive(ctrl, error, 5.0, trace=True)
        swing[gated] = late_swing(amps, ctrl.dt)
    return swing


def test_the_gate_holds_back_an_error_in_the_noise_band():
    """Error at order 24 + ``GATE_OFFSET_ORDERS`` of the screw angle only (the ripple's noise band): once the narrow
    bands have settled, the gated ripple amplitude moves far less than the ungated one."""
    def noise(th, t):
        return 2.0 * math.sin((24.0 + GATE_OFFSET_ORDERS) * th)

    swing = gate_swings(noise)
    assert swing[0.0] > 0.003  # the ungated law follows the error (measured 0.0055)
    assert swing[1.0] < 0.1 * swing[0.0], swing  # measured 0: the gate stays shut


def test_the_gate_holds_back_broadband_noise():
    rng = np.random.default_rng(0)
    noise = rng.standard_normal(round(5.0 / V3.plant_period_s))
    swing = gate_swings(lambda th, t: 5.0 * noise[round(t / V3.plant_period_s)])
    assert swing[0.0] > 0.005  # measured 0.016
    assert swing[1.0] < 0.35 * swing[0.0], swing  # measured 0: the gate stays shut


def test_the_gate_passes_a_clean_harmonic_at_nearly_full_rate_and_stops_the_noise_beside_it():
    def rates(error):
        swing = gate_swings(error)
        return swing[1.0] / swing[0.0]

    assert rates(lambda th, t: 2.0 * math.sin(24.0 * th + 0.4)) > 0.7  # measured 0.76
    assert rates(lambda th, t: 2.0 * math.sin((24.0 + GATE_OFFSET_ORDERS) * th)) < 0.15


@pytest.mark.parametrize("gate_tau_s", [1.0, 0.0])
def test_leakage_decays_the_amplitudes_once_the_error_has_gone(gate_tau_s):
    def build(leak):
        ctrl = AFCController(StubBase(), AFCGains(gain=2.0, leakage_per_s=leak, gate_tau_s=gate_tau_s))
        ctrl.reset(0)
        drive(ctrl, lambda th, t: 2.0 * math.sin(24.0 * th + 0.4), 1.5)
        return ctrl

    held, leaky = build(0.0), build(5.0)
    for ctrl in (held, leaky):
        ctrl.amplitudes[:] = 0.0
        ctrl.amplitudes[0, H["ripple"]] = (0.05, 0.05)  # the same start for both
        drive(ctrl, lambda th, t: 0.0, 2.0)  # the error has gone (its memory decays in 0.1 s)
    kept = magnitudes(held)[0, H["ripple"]]
    assert kept > 0.05  # without leakage the amplitude is held
    assert magnitudes(leaky)[0, H["ripple"]] < 0.2 * kept


def test_in_single_drive_only_the_screw_motor_is_cancelled():
    base = StubBase(command=(0.0, 0.125), drive_mode="single")
    ctrl = AFCController(base, AFCGains(gain=2.0), drive_mode="single")
    ctrl.reset(0)
    nut_order = afc_orders(V3)[1, H["ripple"]]
    commands, _ = drive(ctrl, lambda th, t: 5.0 * math.sin(24.0 * th) + 5.0 * math.sin(nut_order * NUT_SPEED * t),
                        1.0)
    assert np.all(ctrl.amplitudes[1] == 0.0)
    assert np.all(commands[:, 1] == np.float32(0.125))  # the nut gets the base's command, bit for bit
    assert magnitudes(ctrl)[0, H["ripple"]] > 0.05


def test_reset_zeroes_the_state_and_resets_the_base():
    base = StubBase()
    ctrl = AFCController(base, AFCGains(gain=2.0))
    ctrl.reset(0)

    def error(th, t):
        return 5.0 * math.sin(24.0 * th)

    first, _ = drive(ctrl, error, 0.5)
    assert np.any(ctrl.amplitudes != 0.0)
    ctrl.reset(0)
    assert np.all(ctrl.amplitudes == 0.0) and base.resets == 2
    again, _ = drive(ctrl, error, 0.5)
    np.testing.assert_array_equal(again, first)


# --- closed loop on DDHLS-v3 ------------------------------------------------------------------------------------


def rms(name, cases=(CASE,), plant=None, drive_mode="dual"):
    """Per-case RMS [nm] of controller ``name`` designed for (and run on) the v3 plant ``plant``, seed 0."""
    make = controller_factory(name, design_plant(plant, 3), drive_mode=drive_mode)
    runs = evaluate_cases(make, list(cases), [0], plant=plant, drive_mode=drive_mode, version=3)
    return np.array([r.metrics["rms_error_nm"] for r in runs])


def test_on_v3_low_speed_the_canceller_removes_most_of_the_harmonic_error():
    aaca, afc = rms("aaca")[0], rms("aaca-afc")[0]
    assert afc < 0.2 * aaca, (aaca, afc)  # measured 16.6 nm -> 0.99 nm
    cc, cc_afc = rms("aaca-cc")[0], rms("aaca-cc-afc")[0]
    assert cc_afc < 0.5 * cc, (cc, cc_afc)  # measured 2.8 nm -> 0.80 nm (the ripple and the current sensors)


def test_on_a_plant_without_motor_harmonics_the_canceller_does_no_harm():
    cases = ("low-speed/100nm_s", "low-speed/1um_s")
    aaca, afc = rms("aaca", cases, plant=SLOTLESS), rms("aaca-afc", cases, plant=SLOTLESS)
    np.testing.assert_array_less(np.abs(afc / aaca - 1.0), 0.05)  # measured within 1.5 %


def test_a_case_gives_the_same_numbers_twice_and_reset_restarts_the_controller():
    make = controller_factory("aaca-afc", V3)
    one, two = (run_case(make(), case=CASE, version=3) for _ in range(2))
    assert one.metrics == two.metrics
    np.testing.assert_array_equal(one.error_m, two.error_m)
    reused = make()
    first = run_case(reused, case=CASE, version=3)  # run_case resets the controller before the episode
    adapted = reused.amplitudes.copy()
    assert np.any(adapted != 0.0)
    second = run_case(reused, case=CASE, version=3)
    assert second.metrics == first.metrics == one.metrics
    np.testing.assert_array_equal(reused.amplitudes, adapted)


def test_a_single_drive_episode_adapts_no_nut_harmonic():
    ctrl = make_controller("aaca-afc", V3, drive_mode="single")
    result = run_case(ctrl, case="low-speed/1um_s", drive_mode="single", version=3)
    assert math.isfinite(result.metrics["rms_error_nm"]) and not result.metrics["terminated"]
    assert np.all(ctrl.amplitudes[1] == 0.0)  # the screw's adaptation: test_in_single_drive_only_the_screw_motor_...
