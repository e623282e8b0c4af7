"""The residual vector env's compiled batch step: the same bits as N single ``DDHLSResidual-v2`` envs.

The batch step validates the actions, applies the harmonic law and forms the commands in one compiled pass,
steps the AACA controllers on the float32 observations and the distinct rows of their constants in a second,
and updates the reward terms, previous residuals, error memory and harmonic bank and assembles the observations
in a third; the single env takes the NumPy path. The harmonic laws skip what cannot change a bit (a held
harmonic's angle, a zero amplitude's basis); they are checked against the laws computed in full. Every number is
compared as bytes (``-0.0`` and ``0.0`` differ, as do NaN payloads).
"""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode
from numba import njit

import ddhls_gym
from ddhls_gym.baselines.aaca_kernel import aaca_step_rows, aaca_step_rows_shared
from ddhls_gym.envs.residual.base import RESIDUAL_ACTIONS, null_action
from ddhls_gym.envs.residual.harmonic import PHASE_RANGE_RAD, HarmonicBank
from ddhls_gym.task.loop_model import angle_response

ID = "ddhls_gym/DDHLSResidual-v2"


def same_bits(a, b) -> bool:
    a, b = np.asarray(a), np.asarray(b)
    return a.dtype == b.dtype and a.shape == b.shape and a.tobytes() == b.tobytes()


def policy(kind: str, dtype, n: int):
    """Random actions beyond the bounds (some clip to ±1: a held harmonic gain), some null actions."""
    size = RESIDUAL_ACTIONS[kind]
    null = null_action(kind)

    def act(rng, k):
        a = rng.uniform(-1.3, 1.3, (n, size))
        if k % 7 == 3:
            a[0] = null
        return a.astype(dtype)
    return act


def run_against_singles(kwargs: dict, n: int, steps: int, act, seed: int = 3, env_id: str = ID) -> int:
    """Step the vector entry point (``NEXT_STEP``) and n single envs side by side; every number compared as bytes."""
    venv = gym.make_vec(env_id, num_envs=n, vectorization_mode="vector_entry_point", **kwargs)
    singles = [gym.make(env_id, **kwargs) for _ in range(n)]
    obs_v, _ = venv.reset(seed=seed)
    obs_s = [env.reset(seed=seed + i)[0] for i, env in enumerate(singles)]
    assert same_bits(obs_v, np.stack(obs_s))
    assert obs_v.shape == venv.observation_space.shape and obs_v.dtype == np.float32
    rng = np.random.default_rng(seed)
    pending, ends = [False] * n, 0
    full = kwargs.get("info_level", "full") == "full"
    for k in range(steps):
        actions = act(rng, k)
        obs_v, rew_v, term_v, trunc_v, info_v = venv.step(actions)
        for i, env in enumerate(singles):
            if pending[i]:
                obs, _ = env.reset()
                rew, term, trunc, info = 0.0, False, False, None
                pending[i] = False
            else:
                obs, rew, term, trunc, info = env.step(actions[i])
            assert same_bits(obs_v[i], obs), (k, i)
            assert same_bits(rew_v[i], np.float64(rew)), (k, i, rew_v[i], rew)
            assert term_v[i] == term and trunc_v[i] == trunc
            if full and info is not None:
                terms_v, terms = info_v["reward_terms"], info["reward_terms"]
                assert same_bits(terms_v["residual_rate"][i], np.float64(terms["residual_rate"]))
                assert same_bits(terms_v["termination"][i], np.float64(terms["termination"]))
                assert same_bits(info_v["base_action"][i], info["base_action"])
                assert same_bits(info_v["residual_action"][i], info["residual_action"])
            if term or trunc:
                pending[i], ends = True, ends + 1
            obs_s[i] = obs
    return ends


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
@pytest.mark.parametrize("kind", list(RESIDUAL_ACTIONS))
def test_batch_step_equals_single_envs_bit_for_bit(kind, dtype):
    n = 3
    kwargs = {"randomize": True, "episode_s": 0.1, "residual_action": kind, "observe_bias_speed": kind != "torque",
              "observe_error_memory": kind in ("torque", "harmonic_phased")}
    assert run_against_singles(kwargs, n, 230, policy(kind, dtype, n)) >= n


@pytest.mark.filterwarnings("ignore::DeprecationWarning")
def test_the_v1_batch_step_equals_single_envs_bit_for_bit():
    n = 3
    kwargs = {"randomize": True, "episode_s": 0.1, "residual_action": "harmonic_phased", "observe_error_memory": True}
    assert run_against_singles(kwargs, n, 230, policy("harmonic_phased", np.float32, n),
                               env_id="ddhls_gym/DDHLSResidual-v1") >= n


def test_batch_step_equals_single_envs_with_terminations_and_minimal_infos():
    n = 3  # a tight error limit ends episodes early: the termination charge of the smoothness term
    kwargs = {"randomize": True, "episode_s": 0.2, "residual_action": "harmonic_phased", "observe_bias_speed": True,
              "limits": {"max_error_m": 2e-8}, "residual_rate_weight": 0.5}
    assert run_against_singles(kwargs, n, 150, policy("harmonic_phased", np.float32, n)) >= n
    assert run_against_singles({**kwargs, "info_level": "minimal"}, n, 150,
                               policy("harmonic_phased", np.float32, n)) >= n


def test_other_action_types_take_the_checked_path():
    """Actions that are not C-ordered float32/float64 arrays go through ``check_action``: the same numbers."""
    n = 2
    kwargs = {"residual_action": "harmonic_phased"}
    fast = gym.make_vec(ID, num_envs=n, vectorization_mode="vector_entry_point", **kwargs)
    slow = gym.make_vec(ID, num_envs=n, vectorization_mode="vector_entry_point", **kwargs)
    fast.reset(seed=0)
    slow.reset(seed=0)
    rng = np.random.default_rng(1)
    for k in range(20):  # a list, a Fortran-ordered array, an int array: checked and converted as before
        a = rng.uniform(-1, 1, (n, 8)) if k % 3 else rng.integers(-1, 2, (n, 8)).astype(np.float64)
        out_f = fast.step(a)
        out_s = slow.step(a.tolist() if k % 3 == 1 else np.asfortranarray(a) if k % 3 else a.astype(np.int64))
        for x, y in zip(out_f[:4], out_s[:4], strict=True):
            assert same_bits(x, y)


def test_a_non_finite_action_changes_nothing():
    n = 2
    venv = gym.make_vec(ID, num_envs=n, vectorization_mode="vector_entry_point", residual_action="harmonic_phased")
    venv.reset(seed=0)
    venv.step(np.zeros((n, 8), dtype=np.float32))
    bank = venv.unwrapped.base.harmonic
    before = bank.amplitudes.copy(), bank._speed.copy(), venv.unwrapped.core.obs.copy()
    bad = np.zeros((n, 8), dtype=np.float32)
    bad[1, 5] = np.nan
    with pytest.raises(ddhls_gym.errors.InvalidActionError, match="non-finite"):
        venv.step(bad)
    assert all(same_bits(x, y) for x, y in zip(before, (bank.amplitudes, bank._speed, venv.unwrapped.core.obs),
                                                 strict=True))


def test_same_step_autoreset_equals_single_envs_bit_for_bit():
    """``SAME_STEP``: the final observation in ``info["final_obs"]``, the next episode's first one returned."""
    n = 3
    kwargs = {"randomize": True, "episode_s": 0.05, "residual_action": "harmonic_phased", "observe_bias_speed": True}
    venv = gym.make_vec(ID, num_envs=n, vectorization_mode="vector_entry_point", autoreset_mode="same_step", **kwargs)
    assert venv.metadata["autoreset_mode"] is AutoresetMode.SAME_STEP
    singles = [gym.make(ID, **kwargs) for _ in range(n)]
    obs_v, _ = venv.reset(seed=5)
    assert same_bits(obs_v, np.stack([env.reset(seed=5 + i)[0] for i, env in enumerate(singles)]))
    act = policy("harmonic_phased", np.float32, n)
    rng = np.random.default_rng(0)
    ends = 0
    for k in range(160):
        a = act(rng, k)
        obs_v, rew_v, term_v, trunc_v, info_v = venv.step(a)
        for i, env in enumerate(singles):
            obs, rew, term, trunc, _ = env.step(a[i])
            assert same_bits(rew_v[i], np.float64(rew)) and term_v[i] == term and trunc_v[i] == trunc
            if term or trunc:
                ends += 1
                assert info_v["_final_obs"][i] and same_bits(info_v["final_obs"][i], obs)
                obs, _ = env.reset()
            else:
                assert "_final_obs" not in info_v or not info_v["_final_obs"][i]
            assert same_bits(obs_v[i], obs), (k, i)
    assert ends >= 2 * n


def test_compiled_controllers_step_shared_constants_bit_for_bit():
    """AACA's batch step on the distinct rows of constants equals the step on each controller's own constants, bit
    for bit (both on the env's float32 observations, as every AACA step is)."""
    n = 8
    venv = gym.make_vec(ID, num_envs=n, vectorization_mode="vector_entry_point", task="random", randomize=True,
                        episode_s=0.05, aaca_gains={"cogging_compensation": True})
    venv.reset(seed=11)
    env = venv.unwrapped
    base = env.base
    rng = np.random.default_rng(2)
    rows = np.arange(n, dtype=np.int64)
    for _ in range(150):
        obs = env.core.obs
        base._distinct.update(base._consts, base._shared)
        s32, s64 = base._states.copy(), base._states.copy()
        out32, out64 = np.empty((n, 2), np.float32), np.empty((n, 2), np.float32)
        aaca_step_rows_shared(obs, s32, base._distinct.table, base._distinct.rows, rows, out32)
        aaca_step_rows(obs, s64, base._consts, rows, out64)
        assert same_bits(s32, s64) and same_bits(out32, out64)
        venv.step(rng.uniform(-1, 1, (n, 2)))


def test_controllers_with_the_same_constants_share_a_row():
    """One row of constants per distinct controller; the table follows new episodes' biases and is rebuilt when full."""
    n = 4
    venv = gym.make_vec(ID, num_envs=n, vectorization_mode="vector_entry_point", task="low-speed/1um_s",
                        episode_s=0.05)
    venv.reset(seed=0)
    base = venv.unwrapped.base
    base._distinct.update(base._consts, base._shared)
    assert len(set(base._distinct.rows.tolist())) == 1  # one case, one bias: one row for all
    venv = gym.make_vec(ID, num_envs=n, vectorization_mode="vector_entry_point", task="random", randomize=True,
                        episode_s=0.03)
    venv.reset(seed=0)
    base = venv.unwrapped.base
    biases = set()
    for _ in range(400):  # many episodes, each with its bias: the table fills up and is rebuilt
        venv.step(np.zeros((n, 2)))
        biases.update(c.bias for c in base.controllers)
        base._distinct.update(base._consts, base._shared)
        for i in range(n):
            assert same_bits(base._distinct.table[base._distinct.rows[i]], base._consts[i])
    assert len(biases) > 2 * n


# ---------------------------------------------------------------- the harmonic laws as first written
# The bank's laws computed in full: every harmonic's angle and basis (sin, cos at the carried-forward angle) at
# every step, whether its gain is held or its amplitudes are zero. The bank skips those (their terms are ±0).


@njit(cache=False, error_model="numpy")
def _observe_full(rows, observations, first, orders, lead, alpha, dt, angle, speed_out, demodulated, basis):
    for r in range(rows.size):
        i = rows[r]
        o = observations[r]
        z = np.float64(o[0])
        for m in range(2):
            th = math.atan2(np.float64(o[11 + 2 * m]), np.float64(o[12 + 2 * m]))
            speed = 0.0
            if not first:
                step = th - angle[i, m]
                step -= 2.0 * math.pi * math.floor((step + math.pi) / (2.0 * math.pi))
                speed = step / dt
            angle[i, m] = th
            speed_out[i, m] = speed
            for h in range(2 * m, 2 * m + 2):
                k = orders[h]
                if k == 0.0:
                    basis[i, 2 * h] = basis[i, 2 * h + 1] = 0.0
                    continue
                phase = k * th
                demodulated[i, 2 * h] += alpha * (z * math.sin(phase) - demodulated[i, 2 * h])
                demodulated[i, 2 * h + 1] += alpha * (z * math.cos(phase) - demodulated[i, 2 * h + 1])
                ahead = phase + k * speed * lead
                basis[i, 2 * h] = math.sin(ahead)
                basis[i, 2 * h + 1] = math.cos(ahead)


@njit(cache=False, error_model="numpy")
def _adapted_full(actions, gains, amplitudes, demodulated, basis, out):
    for i in range(actions.shape[0]):
        for m in range(2):
            g = gains[m]
            total = 0.0
            for h in range(2 * m, 2 * m + 2):
                a, b = actions[i, 2 * h], actions[i, 2 * h + 1]
                ds, dc = 2.0 * demodulated[i, 2 * h], 2.0 * demodulated[i, 2 * h + 1]
                a_s = min(1.0, max(-1.0, amplitudes[i, 2 * h] - g * (a * ds - b * dc)))
                a_c = min(1.0, max(-1.0, amplitudes[i, 2 * h + 1] - g * (b * ds + a * dc)))
                amplitudes[i, 2 * h], amplitudes[i, 2 * h + 1] = a_s, a_c
                total += a_s * basis[i, 2 * h] + a_c * basis[i, 2 * h + 1]
            out[i, m] = min(1.0, max(-1.0, total))


@njit(cache=False, error_model="numpy")
def _phased_full(actions, speed, orders, loop, out):
    for i in range(actions.shape[0]):
        for m in range(2):
            sign = -1.0 if m == 0 else 1.0
            for h in range(2 * m, 2 * m + 2):
                w = abs(orders[h] * speed[i, m])
                gain = 0.5 * (1.0 + min(1.0, max(-1.0, actions[i, 2 * h])))
                if w == 0.0 or w > loop[m, 7]:
                    gain = 0.0
                re, im = angle_response(w if w > 0.0 else 1.0, loop[m, 0], loop[m, 1], loop[m, 2], loop[m, 3],
                                        loop[m, 4], loop[m, 5], loop[m, 6])
                psi = -math.atan2(sign * im, sign * re) + PHASE_RANGE_RAD * min(1.0, max(-1.0, actions[i, 2 * h + 1]))
                out[i, 2 * h] = gain * math.cos(psi)
                out[i, 2 * h + 1] = gain * math.sin(psi)


@njit(cache=False, error_model="numpy")
def _targets_full(actions, beta, active, amplitudes, basis, out):
    for i in range(actions.shape[0]):
        for m in range(2):
            total = 0.0
            for j in range(4 * m, 4 * m + 4):
                a = (amplitudes[i, j] + beta * (actions[i, j] - amplitudes[i, j])) * active[j]
                amplitudes[i, j] = a
                total += a * basis[i, j]
            out[i, m] = min(1.0, max(-1.0, total))


@pytest.mark.parametrize("harmonics", [("cogging", "ripple"), ("ripple",)])
@pytest.mark.parametrize("task", ["low-speed/1um_s", "thermal/fast_bias"])
@pytest.mark.parametrize("kind", ["harmonic", "harmonic_adaptation", "harmonic_phased"])
def test_the_bank_equals_the_full_law_bit_for_bit(kind, task, harmonics):
    """Held gains, zero amplitudes and order-0 harmonics skip their angles and bases and change no bit."""
    n = 5
    venv = gym.make_vec(ID, num_envs=n, vectorization_mode="vector_entry_point", task=task, randomize=True,
                        episode_s=0.25, residual_action=kind, residual_harmonics=list(harmonics))
    venv.reset(seed=4)
    env = venv.unwrapped
    own = env.base.harmonic  # a bank beside the env's, fed its observations and the test's actions
    bank = HarmonicBank(n, env.base.params, env.core.dt, adaptation=own.adaptation, residual_scale=env.residual_scale,
                        kinds=harmonics, loop=own.loop)
    rows = np.arange(n, dtype=np.int64)
    amplitudes, demodulated = bank.amplitudes.copy(), bank.demodulated.copy()
    angle, speed, basis = np.zeros((n, 2)), np.zeros((n, 2)), np.zeros((n, 8))
    bank.start(rows, env.core.obs)
    _observe_full(rows, env.core.obs.copy(), True, bank.orders, bank._lead, bank._alpha, bank.dt, angle, speed,
                  demodulated, basis)
    rng = np.random.default_rng(6)
    skipped = 0
    for k in range(160):
        u = np.clip(rng.uniform(-1.6, 1.6, (n, 8)), -1.0, 1.0) * rng.choice([1.0, 1e-3, 1e-6], (n, 1))
        u[rng.random((n, 8)) < 0.2] = -1.0
        if k < 40 or k % 9 == 0:  # zero amplitudes and null actions
            u[: n // 2] = null_action(kind)
        out_ref = np.empty((n, 2))
        if kind == "harmonic":
            _targets_full(u, bank._beta, bank._active, amplitudes, basis, out_ref)
        else:
            turned = u
            if kind == "harmonic_phased":
                turned = np.empty_like(u)
                _phased_full(u, speed, bank.orders, bank.loop, turned)
            _adapted_full(turned, bank._gains, amplitudes, demodulated, basis, out_ref)
        skipped += int((amplitudes == 0.0).sum())
        out = bank.torque(u)
        assert same_bits(out, out_ref) and same_bits(bank.amplitudes, amplitudes), k
        venv.step(np.tile(null_action(kind), (n, 1)))
        _observe_full(rows, env.core.obs.copy(), False, bank.orders, bank._lead, bank._alpha, bank.dt, angle, speed,
                      demodulated, basis)
        bank.update(rows, env.core.obs)
        for mine, ref in ((bank.demodulated, demodulated), (bank._speed, speed), (bank._angle, angle)):
            assert same_bits(mine, ref), k
    assert skipped > 0
