"""The compiled AACA law against its Python reference, step by step on one environment."""

import numpy as np


def step_in_lockstep(fast, ref, env, obs, steps, perturb=None):
    """Step ``env`` with ``fast.act``'s command for up to ``steps`` periods, asserting each step that
    ``ref.act_reference`` gives the same command bit for bit.

    ``perturb(k)``, if given, is added to the command applied at step k. Returns whether the episode
    terminated (it stops at the episode's end).
    """
    for k in range(steps):
        a, b = fast.act(obs), ref.act_reference(obs)
        np.testing.assert_array_equal(a, b)
        obs, _, term, trunc, _ = env.step(a if perturb is None else a + perturb(k))
        if term or trunc:
            return bool(term)
    return False
