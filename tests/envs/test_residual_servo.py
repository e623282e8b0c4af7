"""The residual env's servo loop on ``DDHLSResidual-v3``: one agent step is ``servo_steps`` plant steps.

On the v3 plant (servo period 250 µs inside the 1 ms control period) each servo step runs AACA at the servo period
on the newest observation and adds the residual held from the agent's action (a harmonic law evaluated afresh at
each servo step). The same plant without a servo period, at a 250 µs control period and stepped four times with
the same held action, must therefore move bit for bit alike. Every number is compared as bytes.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

from ddhls_gym.envs.core import T_EPISODE, T_REWARD, T_STEP, T_TERMINATED
from ddhls_gym.errors import ConfigError, ResetNeededError

from .test_residual_vector_fused import policy, run_against_singles, same_bits

ID = "ddhls_gym/DDHLSResidual-v3"
#: The v3 plant without its servo period, its control period the servo period: one env step per servo step.
FLAT = {"drive": {"servo_period_s": 0.0}, "integrator": {"control_period_s": 250e-6}}
N = 4  # servo steps per agent step on the v3 plant




def _pair(**kwargs):
    servo = gym.make(ID, **kwargs).unwrapped
    flat = gym.make(ID, plant=FLAT, **kwargs).unwrapped
    assert servo.servo_steps == N and flat.servo_steps == 1 and servo.core.dt == flat.core.dt == 250e-6
    return servo, flat


def _controller_state(env) -> np.ndarray:
    return env.base.controllers[0]._state.copy()


def _smooth_actions(kind: str, steps: int, seed: int = 0) -> np.ndarray:
    """Slowly varying actions (a random walk, clipped), so the residual moves but does not chatter."""
    size = 2 if kind == "torque" else 8
    rng = np.random.default_rng(seed)
    return np.clip(np.cumsum(rng.normal(0.0, 0.08, (steps, size)), axis=0), -1.0, 1.0).astype(np.float32)


@pytest.mark.parametrize("kind", ["torque", "harmonic"])
def test_an_agent_step_is_four_servo_steps_of_the_flat_plant_bit_for_bit(kind):
    kwargs = {"task": "random", "randomize": True, "episode_s": 0.5, "residual_action": kind,
              "observe_error_memory": True}
    servo, flat = _pair(**kwargs)
    obs_s, _ = servo.reset(seed=3)
    obs_f, _ = flat.reset(seed=3)
    assert same_bits(obs_s, obs_f)
    actions = _smooth_actions(kind, 300)
    for k, a in enumerate(actions):
        obs_s, _, term_s, trunc_s, info_s = servo.step(a)
        for _ in range(N):
            obs_f, _, term_f, trunc_f, info_f = flat.step(a)
        assert not (term_s or term_f or trunc_s or trunc_f)
        # the agent's observation is the flat env's after the fourth servo step
        assert same_bits(obs_s, obs_f), k
        assert same_bits(info_s["base_action"], info_f["base_action"])
        assert same_bits(info_s["residual_action"], info_f["residual_action"])
    assert same_bits(servo.core.plant.state, flat.core.plant.state)
    assert same_bits(servo.core.plant.command_queue, flat.core.plant.command_queue)
    steps = int(servo.core.task[0, T_STEP])
    assert steps == N * len(actions) == int(flat.core.task[0, T_STEP])
    # the true tracking error of every servo step
    assert same_bits(servo.core.refs[0, :steps + 1, 3], flat.core.refs[0, :steps + 1, 3])
    assert same_bits(_controller_state(servo), _controller_state(flat))
    assert same_bits(servo.base.memory, flat.base.memory)
    if kind != "torque":
        assert same_bits(servo.base.harmonic.amplitudes, flat.base.harmonic.amplitudes)
        assert np.abs(servo.base.harmonic.amplitudes).max() > 0.1  # the law moved


def test_the_reward_is_the_mean_of_the_servo_steps_rewards():
    servo, flat = _pair(task="low-speed/1um_s", residual_rate_weight=0.5)
    servo.reset(seed=1)
    flat.reset(seed=1)
    actions = _smooth_actions("torque", 60, seed=4)
    for a in actions:
        _, reward, _, _, info = servo.step(a)
        core_rewards, terms, flat_rates = [], [], []
        for _ in range(N):
            _, _, _, _, info_f = flat.step(a)
            core_rewards.append(float(flat.core.task[0, T_REWARD]))  # the core's reward of this servo step
            terms.append(dict(flat.core.info_dict(0)["reward_terms"]))
            flat_rates.append(info_f["reward_terms"]["residual_rate"])
        rate = info["reward_terms"]["residual_rate"]
        # the smoothness term once per agent step: the flat env's, whose residual moves at the first servo step only
        assert same_bits(np.float64(rate), np.float64(flat_rates[0])) and not any(flat_rates[1:])
        total = core_rewards[0]
        for value in core_rewards[1:]:
            total += value
        assert same_bits(np.float64(reward), np.float64(total / N + rate))
        assert reward == pytest.approx(np.mean(core_rewards) + rate, rel=1e-12)
        for name in ("tracking", "effort", "rate", "termination"):
            assert info["reward_terms"][name] == pytest.approx(np.mean([t[name] for t in terms]), rel=1e-12, abs=0)
        assert reward == pytest.approx(sum(info["reward_terms"].values()), rel=1e-12)


def test_a_termination_inside_an_agent_step_stops_there():
    """A tight error limit ends the episode at a servo step inside an agent step: nothing moves after it."""
    kwargs = {"task": "random", "randomize": True, "episode_s": 0.5, "limits": {"max_error_m": 3e-9},
              "residual_rate_weight": 0.5}
    for seed in range(20):
        servo, flat = _pair(**kwargs)
        servo.reset(seed=seed)
        flat.reset(seed=seed)
        a = np.array([0.6, -0.6], np.float32)
        while True:
            _, reward, term, trunc, info = servo.step(a)
            flat_rewards = []
            for _ in range(N):
                _, _, term_f, trunc_f, _ = flat.step(a)
                flat_rewards.append(float(flat.core.task[0, T_REWARD]))
                if term_f or trunc_f:
                    break
            if term or trunc:
                break
        k = int(servo.core.task[0, T_STEP])
        if term and k % N != 0:
            break
    else:  # pragma: no cover - the seeds above end inside an agent step
        pytest.fail("no episode terminated inside an agent step")
    assert term_f and servo.core.task[0, T_TERMINATED] == 1.0 and int(flat.core.task[0, T_STEP]) == k
    assert same_bits(servo.core.plant.state, flat.core.plant.state)  # stopped at the same servo step
    assert same_bits(servo.core.plant.command_queue, flat.core.plant.command_queue)
    taken = len(flat_rewards)
    assert taken == k % N < N
    total = flat_rewards[0]
    for value in flat_rewards[1:]:
        total += value
    left = servo.core.task[0, T_EPISODE] - k  # servo steps left
    charge = -8.0 * 0.5 * (left // N)  # the smoothness term's charge: the agent steps left
    assert info["reward_terms"]["termination"] == pytest.approx(
        servo.core.weights.min_step_reward * left / N + charge, rel=1e-12)
    rate = info["reward_terms"]["residual_rate"]
    assert same_bits(np.float64(reward), np.float64(total / N + rate + charge))
    assert info["episode_metrics"]["terminated"] and info["episode_metrics"]["steps"] == k
    with pytest.raises(ResetNeededError):
        servo.step(a)


@pytest.mark.parametrize("kind", ["torque", "harmonic_phased"])
def test_the_vector_env_equals_single_envs_on_the_v3_plant_bit_for_bit(kind):
    n = 3
    kwargs = {"randomize": True, "episode_s": 0.04, "residual_action": kind, "observe_error_memory": True,
              "observe_bias_speed": True}
    assert run_against_singles(kwargs, n, 90, policy(kind, np.float32, n), env_id=ID) >= n  # truncations
    # a tight error limit ends most episodes inside an agent step: those sub-envs stop while the others go on
    tight = {**kwargs, "limits": {"max_error_m": 1e-7}, "residual_rate_weight": 0.5}
    assert run_against_singles(tight, n, 60, policy(kind, np.float64, n), env_id=ID) >= n
    assert run_against_singles({**tight, "info_level": "minimal"}, n, 30, policy(kind, np.float32, n), env_id=ID) >= 1


def test_threads_and_same_step_autoresets_change_no_number():
    """Sub-environments that stop inside an agent step stay put in every thread's chunk (70 rows: two chunks)."""
    kwargs = {"randomize": True, "episode_s": 0.02, "residual_action": "harmonic", "limits": {"max_error_m": 1e-7}}
    one = gym.make_vec(ID, num_envs=70, vectorization_mode="vector_entry_point", **kwargs)
    two = gym.make_vec(ID, num_envs=70, vectorization_mode="vector_entry_point", num_threads=2, **kwargs)
    assert same_bits(one.reset(seed=0)[0], two.reset(seed=0)[0])
    rng = np.random.default_rng(0)
    for _ in range(40):
        a = rng.uniform(-1.0, 1.0, (70, 8)).astype(np.float32)
        assert all(same_bits(x, y) for x, y in zip(one.step(a)[:4], two.step(a)[:4], strict=True))
    n = 3
    venv = gym.make_vec(ID, num_envs=n, vectorization_mode="vector_entry_point", autoreset_mode="same_step", **kwargs)
    singles = [gym.make(ID, **kwargs) for _ in range(n)]
    obs_v, _ = venv.reset(seed=5)
    assert same_bits(obs_v, np.stack([env.reset(seed=5 + i)[0] for i, env in enumerate(singles)]))
    ends = 0
    for _ in range(40):
        a = rng.uniform(-1.0, 1.0, (n, 8)).astype(np.float32)
        obs_v, rew_v, term_v, trunc_v, info_v = venv.step(a)
        for i, env in enumerate(singles):
            obs, rew, term, trunc, _ = env.step(a[i])
            assert same_bits(rew_v[i], np.float64(rew)) and term_v[i] == term and trunc_v[i] == trunc
            if term or trunc:
                ends += 1
                assert same_bits(info_v["final_obs"][i], obs)
                obs, _ = env.reset()
            assert same_bits(obs_v[i], obs)
    assert ends >= n


def test_an_episode_of_a_fraction_of_an_agent_step_is_refused():
    with pytest.raises(ConfigError, match=r"episode_s = 0\.0105"):
        gym.make(ID, episode_s=0.0105)
    with pytest.raises(ConfigError, match="episode_s"):
        gym.make_vec(ID, num_envs=2, vectorization_mode="vector_entry_point", episode_s=0.0105)
    env = gym.make(ID, task="low-speed/1um_s")
    with pytest.raises(ConfigError, match="reference"):
        env.reset(options={"reference": {"kind": "constant", "velocity_m_s": 1e-6, "duration_s": 0.0102}})
    venv = gym.make_vec(ID, num_envs=2, vectorization_mode="vector_entry_point")
    with pytest.raises(ConfigError, match="reference"):
        venv.reset(options={"reference": {"kind": "constant", "velocity_m_s": 1e-6, "duration_s": 0.0102}})


def test_the_warm_up_counts_agent_steps():
    env = gym.make(ID, task="low-speed/1um_s", base_warmup_s=0.01).unwrapped
    env.reset(seed=0)
    assert int(env.core.task[0, T_STEP]) == 10 * N


def test_the_base_env_steps_one_servo_period_and_aaca_evaluates_at_it():
    """``DDHLS-v3`` is the plant at its servo rate; AACA evaluated on it runs at 250 µs, and the residual env with
    a zero residual reproduces that evaluation bit for bit."""
    from ddhls_gym.baselines.aaca import make_aaca
    from ddhls_gym.studies.evaluate import design_plant, evaluate_cases

    env = gym.make("ddhls_gym/DDHLS-v3", task="low-speed/1um_s")
    obs, _ = env.reset(seed=0)
    _, _, _, _, info = env.step(obs[21:23])
    assert env.unwrapped.core.dt == 250e-6 and info["time_s"] == 250e-6

    made = []

    def controller():
        made.append(make_aaca(design_plant(None, 3)))
        return made[-1]

    (run,) = evaluate_cases(controller, ["micro-step/10nm"], [0], version=3)
    assert made[0].dt == 250e-6
    assert np.allclose(np.diff(run.time_s), 250e-6) and run.metrics["steps"] == 12_000
    residual = gym.make(ID, task="micro-step/10nm", info_level="minimal")
    residual.reset(seed=0)
    while True:
        _, _, term, trunc, info = residual.step(np.zeros(2, np.float32))
        if term or trunc:
            break
    assert info["episode_metrics"] == run.metrics
