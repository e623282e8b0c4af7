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


class EnvMachine(RuleBasedStateMachine):
    def __init__(self):
        super().__init__()
        self.env = DDHLSEnv(episode_s=0.05, randomize=True)
        self.obs = None
        self.done = True

    @rule(seed=st.integers(0, 2**31 - 1), task=st.sampled_from(["random", "low-speed/1um_s", "micro-step/10nm"]))
    def reset(self, seed, task):
        self.obs, _ = self.env.reset(seed=seed, options={"task": task})
        self.done = False

    @precondition(lambda self: not self.done)
    @rule(delta=st.tuples(st.floats(-0.05, 0.05), st.floats(-0.05, 0.05)))
    def step(self, delta):
        action = self.obs[21:23] + np.array(delta, dtype=np.float32)
        self.obs, reward, term, trunc, info = self.env.step(action)
        assert np.isfinite(reward)
        assert reward == sum(info["reward_terms"].values())
        self.done = term or trunc

    @precondition(lambda self: not self.done)
    @rule(scale=st.floats(1.0, 1e6))
    def step_out_of_range(self, scale):
        clone = copy.deepcopy(self.env)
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
        bounds = self.env.core.plant.bristle_bounds()[0]
        z = np.abs(st_row[[L.S_Z_BS, L.S_Z_G, L.S_Z_BN]])
        assert np.all(z <= np.maximum(bounds * 1.5, z.max() * 0 + bounds) * (1 + 1e-9))


EnvMachine.TestCase.settings = settings(max_examples=15, stateful_step_count=30, deadline=None)
TestEnvMachine = EnvMachine.TestCase
