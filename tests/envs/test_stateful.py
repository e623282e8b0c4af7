"""Hypothesis state machine over the environment: any sequence of resets, steps (in range, out of range,
non-finite), clones and pickles keeps the invariants."""

import copy
import pickle

import numpy as np
from hypothesis import settings
from hypothesis import strategies as st
from hypothesis.stateful import RuleBasedStateMachine, invariant, precondition, rule

from ddhls_gym.envs import DDHLSEnv
from ddhls_gym.errors import PlantInputError, ResetNeededError
from ddhls_gym.physics import layout as L
from ddhls_gym.task.observation import PREVIOUS_ACTION

BRISTLES = [L.S_Z_BS, L.S_Z_G, L.S_Z_BN]
#: Rounding allowance of the bristle bound: the kernel's temperature factor is an inline series (relative
#: error < 3e-14, ``test_kernel_numerics``) where ``bristle_bounds`` uses ``np.exp``, plus a few roundings
#: of order 1e-16 in ``z⁺ = e z + φ₁ h v``; 1e-13 covers both with room, and nothing physical.
ROUNDING = 1e-13


class EnvMachine(RuleBasedStateMachine):
    def __init__(self):
        super().__init__()
        self.env = DDHLSEnv(episode_s=0.05, randomize=True)
        self.obs = None
        self.done = True
        self.z_bound = None

    def _note_bounds(self):
        """Fold the bristle bounds the next step's kernel will use into the running maximum.

        A step bounds the bristles by ``Fs(T, N)/σ0`` at the temperatures at its *start* (the factors are
        held over the control period), and ``z⁺ = e z + (1 − e) sgn(v) g/σ0`` with ``g ≤ Fs`` only relaxes
        towards that bound: a bristle deflected under an earlier, larger bound (cooler component) decays
        towards a smaller one, it does not jump. So since the reset, ``|z| ≤`` the largest bound of any
        step, and no more.
        """
        bounds = self.env.core.plant.bristle_bounds()[0]
        self.z_bound = bounds if self.z_bound is None else np.maximum(self.z_bound, bounds)

    @rule(seed=st.integers(0, 2**31 - 1), task=st.sampled_from(["random", "low-speed/1um_s", "micro-step/10nm"]))
    def reset(self, seed, task):
        self.obs, _ = self.env.reset(seed=seed, options={"task": task})
        self.done = False
        self.z_bound = None
        self._note_bounds()  # the steady start: |z| = g(v)/σ0 at the start temperature, g ≤ Fs

    @precondition(lambda self: not self.done)
    @rule(delta=st.tuples(st.floats(-0.05, 0.05), st.floats(-0.05, 0.05)))
    def step(self, delta):
        action = self.obs[PREVIOUS_ACTION] + np.array(delta, dtype=np.float32)
        self._note_bounds()
        self.obs, reward, term, trunc, info = self.env.step(action)
        assert np.isfinite(reward)
        assert reward == sum(info["reward_terms"].values())
        self.done = term or trunc

    @precondition(lambda self: not self.done)
    @rule(scale=st.floats(1.0, 1e6))
    def step_out_of_range(self, scale):
        clone = copy.deepcopy(self.env)
        self._note_bounds()
        a = self.env.step(np.array([scale, -scale]))
        b = clone.step(np.array([1.0, -1.0]))
        np.testing.assert_array_equal(a[0], b[0])
        self.obs = a[0]
        self.done = a[2] or a[3]

    @precondition(lambda self: not self.done)
    @rule(bad=st.sampled_from([np.nan, np.inf, -np.inf]), index=st.integers(0, 1))
    def step_nonfinite(self, bad, index):
        before = self.env.core.plant.state.copy()
        action = np.zeros(2)
        action[index] = bad
        try:
            self.env.step(action)
        except PlantInputError:
            pass
        else:
            raise AssertionError("a non-finite action was accepted")
        np.testing.assert_array_equal(before, self.env.core.plant.state)

    @precondition(lambda self: self.done and self.obs is not None)
    @rule()
    def step_after_end(self):
        try:
            self.env.step(np.zeros(2))
        except ResetNeededError:
            pass
        else:
            raise AssertionError("step after the end did not raise")

    @precondition(lambda self: not self.done)
    @rule()
    def pickle_round_trip(self):
        self.env = pickle.loads(pickle.dumps(self.env))

    @invariant()
    def observation_in_space_and_state_bounded(self):
        if self.obs is None:
            return
        assert self.obs in self.env.observation_space
        st_row = self.env.core.plant.state[0]
        assert np.all(np.isfinite(st_row))
        z = np.abs(st_row[BRISTLES])
        assert np.all(z <= self.z_bound * (1 + ROUNDING)), (z, self.z_bound)


EnvMachine.TestCase.settings = settings(max_examples=15, stateful_step_count=30, deadline=None)
TestEnvMachine = EnvMachine.TestCase
