"""Error-feedback rounding: commands on the drive's grid, the rounding error carried, and the closed-loop gain."""

import math

import numpy as np
import pytest

from ddhls_gym.baselines.rounding import ErrorFeedbackRounding, command_steps_n_m
from ddhls_gym.envs.episode import env_plant
from ddhls_gym.errors import ConfigError
from ddhls_gym.studies.evaluate import design_plant, evaluate_cases
from ddhls_gym.task.controllers import controller_factory, make_controller

V2 = env_plant(None, 2)


class Fixed:
    """A base controller that sends a given sequence of normalised commands."""

    def __init__(self, commands, params=V2):
        self.commands, self.params, self.k, self.resets = np.asarray(commands, dtype=np.float64), params, 0, 0

    def reset(self, seed=None):
        self.k, self.resets = 0, self.resets + 1

    def act(self, observation):
        u = self.commands[self.k]
        self.k += 1
        return np.array([u, -u], dtype=np.float32)


def sent_n_m(wrapper, n):
    return np.array([wrapper.act(np.zeros(23, dtype=np.float32)).astype(np.float64) for _ in range(n)]) * wrapper.peak


def test_the_steps_are_each_motors_resolution():
    assert command_steps_n_m(V2).tolist() == [0.001, 0.001]
    v3 = env_plant(None, 3)
    assert command_steps_n_m(v3)[0] == pytest.approx(2 * v3.screw_motor.peak_torque_n_m / 2 ** 16)


def test_commands_land_on_the_grid_and_their_running_sum_tracks_the_wanted_one():
    rng = np.random.default_rng(0)
    wanted = rng.uniform(-0.01, 0.01, 500)  # normalised, up to ±40 mN·m against a 1 mN·m step
    ctrl = ErrorFeedbackRounding(Fixed(wanted))
    ctrl.reset(0)
    sent = sent_n_m(ctrl, len(wanted))
    q = ctrl.steps[0]
    # every command is a multiple of the step, up to float32's rounding of the normalised value
    assert np.max(np.abs(sent / q - np.round(sent / q))) < 1e-3
    # the realised torque's error is a difference of bounded errors: its running sum never leaves ±q/2 (plain
    # rounding's would random-walk)
    err = np.cumsum(sent[:, 0] - wanted * ctrl.peak[0])
    assert np.max(np.abs(err)) <= 0.5 * q * (1 + 1e-3)
    plain = np.cumsum(q * np.floor(wanted * ctrl.peak[0] / q + 0.5) - wanted * ctrl.peak[0])
    assert np.max(np.abs(plain)) > 5 * q


def test_a_constant_command_between_two_levels_alternates_to_its_mean():
    ctrl = ErrorFeedbackRounding(Fixed(np.full(1000, 0.3e-3 / V2.screw_motor.peak_torque_n_m)))
    ctrl.reset(0)
    sent = sent_n_m(ctrl, 1000)[:, 0]
    assert set(np.round(sent / 1e-3).astype(int)) == {0, 1}
    assert sent.mean() == pytest.approx(0.3e-3, abs=1e-6)


def test_reset_clears_the_carried_error_and_resets_the_base():
    base = Fixed(np.full(20, 0.4e-3 / V2.screw_motor.peak_torque_n_m))
    ctrl = ErrorFeedbackRounding(base)
    ctrl.reset(0)
    first = sent_n_m(ctrl, 7)
    ctrl.reset(0)
    assert np.array_equal(sent_n_m(ctrl, 7), first) and base.resets == 2


def test_without_a_step_the_command_passes_unchanged():
    params = V2.replace(**{"screw_motor.torque_resolution_n_m": 0.0, "nut_motor.torque_resolution_n_m": 0.0})
    wanted = np.linspace(-0.3, 0.3, 9)
    ctrl = ErrorFeedbackRounding(Fixed(wanted, params))
    ctrl.reset(0)
    out = np.array([ctrl.act(np.zeros(23, dtype=np.float32)) for _ in wanted])
    assert np.array_equal(out[:, 0], wanted.astype(np.float32))


def test_every_baseline_takes_the_option_and_a_bad_one_is_refused():
    for name in ("pid", "aaca", "aaca-cc", "aaca-afc"):
        ctrl = make_controller(name, V2, command_rounding="error_feedback")
        assert isinstance(ctrl, ErrorFeedbackRounding), name
        assert hasattr(ctrl, "match_bias") == hasattr(ctrl.base, "match_bias")
    assert isinstance(make_controller("aaca-cc-afc-ef", V2), ErrorFeedbackRounding)
    with pytest.raises(ConfigError, match="command_rounding = 'dither'"):
        make_controller("aaca", V2, command_rounding="dither")
    with pytest.raises(ConfigError, match="command_rounding: controller 'residual'"):
        controller_factory("residual", model="agents/pretrained/ppo_seed0", command_rounding="error_feedback")


def test_in_the_loop_it_lowers_the_v2_drives_quantisation_floor():
    """On the v2 plant's 1 mN·m step the stack's error falls by about a third (measured 3.17 to 2.20 nm here)."""
    case = ["low-speed/100nm_s"]
    plain, shaped = (evaluate_cases(controller_factory(name, design_plant(None)), case, [0])[0].metrics["rms_error_nm"]
                     for name in ("aaca-cc-afc", "aaca-cc-afc-ef"))
    assert shaped < 0.85 * plain, (plain, shaped)
    assert math.isfinite(shaped)
