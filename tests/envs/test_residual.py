"""``DDHLSResidual-v2``: API, zero residual == AACA's evaluation, vector == single envs, bad input."""

import pickle

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import ddhls_gym
from ddhls_gym.envs.core import T_EPISODE, T_STEP
from ddhls_gym.errors import ConfigError, PlantInputError, ResetNeededError
from ddhls_gym.studies.evaluate import design_plant, run_case
from ddhls_gym.task.controllers import make_controller
from ddhls_gym.task.observation import BASE_ACTION, N_RESIDUAL_OBS, PREVIOUS_ACTION, PREVIOUS_RESIDUAL, Obs

from .rollout import assert_vector_matches_singles

ID = "ddhls_gym/DDHLSResidual-v2"


def _rollout(env, residual, seed=0):
    obs, _ = env.reset(seed=seed)
    errors, bases = [], []
    while True:
        obs, _, term, trunc, info = env.step(residual(obs))
        errors.append(info["tracking_error_m"])
        bases.append(info["base_action"])
        if term or trunc:
            return np.array(errors), np.array(bases), info["episode_metrics"]


def test_checkers_pass():
    with __import__("warnings").catch_warnings():
        __import__("warnings").simplefilter("error")
        __import__("warnings").filterwarnings("ignore", message=ddhls_gym.V2_NOTICE, category=DeprecationWarning)
        check_env(gym.make(ID).unwrapped, skip_render_check=True)
    from stable_baselines3.common.env_checker import check_env as sb3_check

    sb3_check(gym.make(ID, task="low-speed/1um_s"), warn=True)


@pytest.mark.parametrize(("case", "drive_mode"), [("low-speed/100nm_s", "dual"), ("reversal/sine_1um_0p5hz", "dual"),
                                                   ("robust/1um_s__slotted_motors", "dual"),
                                                   ("low-speed/1um_s", "single")])
def test_zero_residual_reproduces_aaca_evaluation_bit_for_bit(case, drive_mode):
    env = gym.make(ID, task=case, drive_mode=drive_mode)
    _, _, metrics = _rollout(env, lambda o: np.zeros(2, np.float32), seed=3)
    ref = run_case(make_controller("aaca", design_plant(None), drive_mode=drive_mode), case=case,
                   drive_mode=drive_mode, seed=3)
    for key in ("rms_error_nm", "max_abs_error_nm", "p95_abs_error_nm", "steps"):
        assert metrics[key] == ref.metrics[key], key


@pytest.mark.parametrize(("base", "case", "drive_mode"), [
    ("aaca-cc-afc", "low-speed/100nm_s", "dual"), ("pid", "reversal/sine_1um_0p5hz", "dual"),
    ("aaca-cc-afc-ef", "micro-step/20nm", "dual"), ("aaca-cc", "low-speed/1um_s", "dual"),
    ("aaca-cc-afc-ef", "reversal/sine_1um_0p5hz", "single"), ("aaca-cc", "reversal/sine_1um_0p5hz", "single")])
def test_a_zero_residual_on_any_registered_base_reproduces_its_evaluation_bit_for_bit(base, case, drive_mode):
    env = gym.make(ID, task=case, base_controller=base, drive_mode=drive_mode)
    _, _, metrics = _rollout(env, lambda o: np.zeros(2, np.float32), seed=3)
    ref = run_case(make_controller(base, design_plant(None), drive_mode=drive_mode), case=case, seed=3,
                   drive_mode=drive_mode)
    for key in ("rms_error_nm", "max_abs_error_nm", "p95_abs_error_nm", "steps"):
        assert metrics[key] == ref.metrics[key], key


def test_a_registered_base_runs_in_the_vector_env_as_in_single_envs():
    kwargs = {"task": "random", "episode_s": 0.3, "base_controller": "aaca-cc-afc"}
    ends = assert_vector_matches_singles(ID, 3, 2, kwargs, 400, lambda rng, obs_s: rng.uniform(-1, 1, (3, 2)))
    assert ends >= 3


@pytest.mark.parametrize(("kwargs", "match"), [
    ({"base_controller": "residual"}, "base_controller = 'residual'"),
    ({"base_controller": 3}, "base_controller = 3"),
    ({"base_controller": "pid", "aaca_gains": {"cogging_compensation": True}}, "not built on AACA"),
    ({"base_controller": "pid", "residual_action": "harmonic_phased"}, "no loop model"),
    ({"base_controller": "pid", "bias_action": {}, "observe_bias_speed": True}, "cannot follow a bias speed"),
])
def test_a_base_that_cannot_take_the_residual_is_refused_by_name(kwargs, match):
    with pytest.raises(ConfigError, match=match):
        gym.make(ID, **kwargs).reset(seed=0)


def test_observation_carries_the_base_action_and_residual_moves_the_command():
    env = gym.make(ID, task="low-speed/1um_s", residual_scale=0.05)
    obs, _ = env.reset(seed=0)
    assert obs.shape == (N_RESIDUAL_OBS,) and env.observation_space.contains(obs)
    assert np.all(obs[PREVIOUS_RESIDUAL] == 0.0)
    base0 = obs[BASE_ACTION].copy()
    obs, _, _, _, info = env.step(np.array([1.0, -1.0], np.float32))
    np.testing.assert_array_equal(info["base_action"], base0)
    expected = np.clip(base0.astype(np.float64) + 0.05 * np.array([1.0, -1.0]), -1, 1)
    np.testing.assert_allclose(obs[PREVIOUS_ACTION], expected, rtol=0, atol=1e-7)  # previous applied command
    np.testing.assert_array_equal(obs[PREVIOUS_RESIDUAL], [1.0, -1.0])  # previous residual


def test_residual_rate_term_penalises_chatter_and_terms_sum_to_the_reward():
    env = gym.make(ID, task="low-speed/1um_s", episode_s=0.2)
    env.reset(seed=0)
    total = {"smooth": 0.0, "chatter": 0.0}
    for kind in total:
        env.reset(seed=0)
        for k in range(150):
            r = np.full(2, 0.2 * np.sin(2 * np.pi * 36 * k * 1e-3)) if kind == "smooth" else np.full(2, (-1.0) ** k)
            _, reward, _, _, info = env.step(r)
            terms = info["reward_terms"]
            assert reward == pytest.approx(sum(terms.values()), rel=1e-12, abs=1e-15)
            total[kind] += terms["residual_rate"]
    assert total["chatter"] < -0.08 * 140 * 0.99  # |Δr| = 2 on both shafts: 8w per step
    assert -0.01 < total["smooth"] < 0.0


def test_termination_adds_the_worst_residual_rate_for_the_remaining_steps():
    env = gym.make(ID, task="low-speed/1um_s", limits={"max_error_m": 1e-9}).unwrapped
    env.reset(seed=0)
    while True:
        _, _, term, trunc, info = env.step(np.array([1.0, -1.0]))
        if term or trunc:
            break
    assert term and not trunc
    remaining = env.core.task[0, T_EPISODE] - env.core.task[0, T_STEP]
    assert remaining > 0  # ended early (1 nm error limit): there are remaining steps to charge
    worst = -(100.0 + 0.5e-3 * 2 + 0.5e-2 * 4 + 0.08)
    assert info["reward_terms"]["termination"] <= worst * remaining * (1 - 1e-9)
    # exactly: DDHLS-v2's penalty (its worst step reward) plus the worst residual rate (|Δr| = 2 on both: −8w)
    expected = (env.core.weights.min_step_reward - 8.0 * env.residual_rate_weight) * remaining
    assert info["reward_terms"]["termination"] == pytest.approx(expected, rel=1e-12)


def test_residual_changes_the_tracking():
    zero = _rollout(gym.make(ID, task="low-speed/1um_s", episode_s=0.3), lambda o: np.zeros(2))[0]
    push = _rollout(gym.make(ID, task="low-speed/1um_s", episode_s=0.3), lambda o: np.array([0.5, 0.0]))[0]
    assert np.max(np.abs(push - zero)) > 1e-9


def test_out_of_range_residual_saturates_bit_for_bit():
    a = _rollout(gym.make(ID, task="micro-step/20nm"), lambda o: np.array([7.0, -3.0]))
    b = _rollout(gym.make(ID, task="micro-step/20nm"), lambda o: np.array([1.0, -1.0]))
    np.testing.assert_array_equal(a[0], b[0])


@pytest.mark.parametrize("bad", [[np.nan, 0.0], [0.0, np.inf], [0.0], [[0.0, 0.0]], "x"])
def test_bad_residual_raises_and_changes_nothing(bad):
    env = gym.make(ID, task="low-speed/1um_s").unwrapped
    env.reset(seed=0)
    env.step(np.zeros(2))
    before = pickle.dumps((env.core.plant.state, env.core.task, env.base.base))
    with pytest.raises(PlantInputError):
        env.step(bad)
    assert pickle.dumps((env.core.plant.state, env.core.task, env.base.base)) == before


def test_step_after_end_raises():
    env = gym.make(ID, task="low-speed/1um_s", episode_s=0.01)
    env.reset(seed=0)
    with pytest.raises(ResetNeededError):
        while True:
            env.step(np.zeros(2))


@pytest.mark.parametrize("scale", [0.0, -0.1, 1.5, float("nan"), True])
def test_bad_residual_scale_is_a_config_error(scale):
    with pytest.raises(ConfigError, match="residual_scale"):
        gym.make(ID, residual_scale=scale)


def test_unknown_aaca_gain_is_a_config_error():
    with pytest.raises(ConfigError, match="aaca_gains"):
        gym.make(ID, aaca_gains={"bandwith_hz": 10.0})


def test_pickle_mid_episode_continues_identically():
    env = gym.make(ID, task="reversal/sine_1um_0p5hz").unwrapped
    env.reset(seed=1)
    rng = np.random.default_rng(0)
    for _ in range(50):
        env.step(rng.uniform(-1, 1, 2))
    clone = pickle.loads(pickle.dumps(env))
    for _ in range(50):
        act = rng.uniform(-1, 1, 2)
        a, b = env.step(act), clone.step(act)
        np.testing.assert_array_equal(a[0], b[0])


@pytest.mark.parametrize("drive_mode", ["dual", "single"])
def test_vector_entry_point_matches_single_envs_through_autoresets(drive_mode):
    def check(i, info_v, info, ended):
        np.testing.assert_array_equal(info_v["base_action"][i], info["base_action"])

    n = 4
    kwargs = {"randomize": True, "episode_s": 0.12, "drive_mode": drive_mode}
    ends = assert_vector_matches_singles(ID, n, 5, kwargs, 300, lambda rng, obs_s: rng.uniform(-1, 1, (n, 2)), check)
    assert ends >= n


def test_vector_bad_residual_raises():
    venv = gym.make_vec(ID, num_envs=2, vectorization_mode="vector_entry_point")
    venv.reset(seed=0)
    with pytest.raises(PlantInputError):
        venv.step(np.array([[0.0, np.nan], [0.0, 0.0]]))
    with pytest.raises(PlantInputError):
        venv.step(np.zeros((3, 2)))


def test_base_warmup_runs_the_base_alone_and_a_zero_residual_still_scores_its_evaluation():
    """With a warm-up the agent's first observation comes after it; the scored window is unchanged."""
    gains = {"cogging_compensation": True}
    env = gym.make(ID, task="reversal/sine_1um_0p5hz", aaca_gains=gains, base_warmup_s=0.5)
    obs, info = env.reset(seed=1)
    assert info["time_s"] == pytest.approx(0.5) and obs.shape == (N_RESIDUAL_OBS,)
    errors, _, metrics = _rollout(env, lambda o: np.zeros(2, np.float32), seed=1)
    ref = run_case(make_controller("aaca", design_plant(None), gains=gains), case="reversal/sine_1um_0p5hz", seed=1)
    assert metrics["rms_error_nm"] == ref.metrics["rms_error_nm"]
    assert errors.size == ref.metrics["steps"] - 500


@pytest.mark.parametrize("bad", [-0.1, float("nan"), 5.0, "0.5"])
def test_bad_base_warmup_is_a_config_error(bad):
    with pytest.raises(ConfigError, match="base_warmup_s"):
        gym.make(ID, base_warmup_s=bad)


def test_vector_entry_point_rejects_a_warmup():
    with pytest.raises(ConfigError, match="base_warmup_s"):
        gym.make_vec(ID, num_envs=2, vectorization_mode="vector_entry_point", base_warmup_s=0.5)


def test_observe_bias_speed_appends_the_episode_bias_and_changes_no_number():
    from ddhls_gym.task.observation import BIAS_SPEED_SCALE_RAD_S

    plain = gym.make(ID, task="macro-speed/1um_s_300rpm")
    env = gym.make(ID, task="macro-speed/1um_s_300rpm", observe_bias_speed=True)
    assert env.observation_space.shape == (N_RESIDUAL_OBS + 1,)
    obs, _ = env.reset(seed=2)
    ref, _ = plain.reset(seed=2)
    assert obs[-1] == np.float32(10 * np.pi / BIAS_SPEED_SCALE_RAD_S) and env.observation_space.contains(obs)
    rng = np.random.default_rng(0)
    for _ in range(50):
        act = rng.uniform(-1, 1, 2).astype(np.float32)
        obs, r, *_ = env.step(act)
        ref, r_ref, *_ = plain.step(act)
        np.testing.assert_array_equal(obs[:-1], ref)
        assert r == r_ref and obs[-1] == np.float32(0.5)
    single = gym.make(ID, task="low-speed/1um_s", observe_bias_speed=True, drive_mode="single")
    assert single.reset(seed=0)[0][-1] == 0.0  # no bias speed in single-drive mode
    with pytest.raises(ConfigError, match="observe_bias_speed"):
        gym.make(ID, observe_bias_speed="yes")


def test_vector_entry_point_observes_the_bias_speed_as_single_envs_do():
    kwargs = {"randomize": True, "episode_s": 0.12, "observe_bias_speed": True}
    ends = assert_vector_matches_singles(ID, 3, 1, kwargs, 250, lambda rng, obs_s: rng.uniform(-1, 1, (3, 2)),
                                         lambda *a: None)
    assert ends >= 3


def _memory_of(observations, alpha):
    """The documented error-memory filter, recomputed from the plain observations (from 0 at the start)."""
    m = np.zeros(5)
    out = []
    for o in observations:
        z = float(o[Obs.TABLE_ERROR])
        products = [z * float(o[k]) for k in (Obs.SIN_SCREW_COGGING, Obs.COS_SCREW_COGGING,
                                              Obs.SIN_NUT_COGGING, Obs.COS_NUT_COGGING)] + [z * z]
        m = m + alpha * (np.array(products) - m)
        out.append(np.concatenate([2.0 * m[:4], np.sqrt(m[4:])]).astype(np.float32))
    return out


def test_observe_error_memory_appends_the_filtered_error_and_changes_no_number():
    from ddhls_gym.task.observation import ERROR_MEMORY_NAMES, ERROR_MEMORY_TAU_S

    case = "low-speed/1um_s"
    plain = gym.make(ID, task=case)
    env = gym.make(ID, task=case, observe_error_memory=True)
    n_mem = len(ERROR_MEMORY_NAMES)
    assert env.observation_space.shape == (N_RESIDUAL_OBS + n_mem,)
    obs, _ = env.reset(seed=4)
    ref, _ = plain.reset(seed=4)
    seen, memories = [ref], [obs[-n_mem:]]
    rng = np.random.default_rng(2)
    for _ in range(400):
        act = rng.uniform(-1, 1, 2).astype(np.float32)
        obs, r, *_ = env.step(act)
        ref, r_ref, *_ = plain.step(act)
        np.testing.assert_array_equal(obs[:-n_mem], ref)
        assert r == r_ref and env.observation_space.contains(obs)
        seen.append(ref)
        memories.append(obs[-n_mem:])
    expected = _memory_of(seen, 1.0 - np.exp(-1e-3 / ERROR_MEMORY_TAU_S))
    np.testing.assert_allclose(np.array(memories), np.array(expected), rtol=1e-6, atol=1e-7)
    # the RMS entry follows the error: after 0.4 s of 60 rpm cogging it is tens of nanometres (0.1 = 10 nm)
    assert memories[-1][-1] > 0.1
    obs, _ = env.reset(seed=4)  # the memory starts again from zero
    np.testing.assert_array_equal(obs[-n_mem:], memories[0])
    both = gym.make(ID, task=case, observe_bias_speed=True, observe_error_memory=True)
    assert both.observation_space.shape == (N_RESIDUAL_OBS + 1 + n_mem,)
    with pytest.raises(ConfigError, match="observe_error_memory"):
        gym.make(ID, observe_error_memory=1)


def test_vector_entry_point_keeps_the_error_memory_as_single_envs_do():
    kwargs = {"randomize": True, "episode_s": 0.12, "observe_bias_speed": True, "observe_error_memory": True}
    ends = assert_vector_matches_singles(ID, 3, 5, kwargs, 250, lambda rng, obs_s: rng.uniform(-1, 1, (3, 2)),
                                         lambda *a: None)
    assert ends >= 3


def test_relative_reward_scales_tracking_by_the_base_run_alone_on_the_same_episode():
    from ddhls_gym.envs.core import T_ESCALE

    case = "macro-speed/1um_s_600rpm"
    env = gym.make(ID, task=case, relative_reward=True)
    plain = gym.make(ID, task=case)
    obs, _ = env.reset(seed=3)
    ref, _ = plain.reset(seed=3)
    np.testing.assert_array_equal(obs, ref)
    base_rms = run_case(make_controller("aaca", design_plant(None)), case=case, seed=3).metrics["rms_error_nm"]
    scale = env.unwrapped.core.task[0, T_ESCALE]
    assert scale == base_rms * 1e-9  # AACA's evaluation on this episode, replayed at reset
    rng = np.random.default_rng(1)
    for _ in range(100):
        act = rng.uniform(-1, 1, 2).astype(np.float32)
        obs, _, _, _, info = env.step(act)
        ref, _, _, _, info_ref = plain.step(act)
        np.testing.assert_array_equal(obs, ref)  # the dynamics do not change, only the tracking term's scale
        e = info["tracking_error_m"]
        assert info["reward_terms"]["tracking"] == pytest.approx(-min((e / scale) ** 2, 100.0), rel=1e-12)
        assert info_ref["reward_terms"]["tracking"] == pytest.approx(-min((e / 1e-7) ** 2, 100.0), rel=1e-12)
    venv = gym.make_vec(ID, num_envs=2, vectorization_mode="vector_entry_point", task=case, relative_reward=True)
    venv.reset(seed=3)
    assert venv.unwrapped.core.task[0, T_ESCALE] == scale
