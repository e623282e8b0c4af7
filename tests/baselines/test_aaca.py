"""AACA: its linear part equals the PID at the same bandwidth, projection bounds hold, deterministic."""
import subprocess
import sys
from functools import partial

import numpy as np
import pytest

from ddhls_gym.baselines.aaca import AACAController, AACAGains
from ddhls_gym.baselines.pid import PIDController
from ddhls_gym.studies.evaluate import run_case as _run_case

from .lockstep import step_in_lockstep

#: These tests check the v1 design (the parameter defaults) on the v1 plant it was published on.
run_case = partial(_run_case, version=1)


def test_linear_part_has_the_pid_gains():
    """With the friction model and adaptation switched off, AACA's effective gains are the PID's."""
    aaca, pid = AACAController(), PIDController()
    j, w = aaca.j_nom, 2 * np.pi * aaca.gains.bandwidth_hz
    kp_eff = aaca.c2 * aaca.c1 + aaca.wc + j * aaca.ki
    kd_eff = aaca.c2 + j * aaca.c1
    ki_eff = aaca.c2 * aaca.ki
    np.testing.assert_allclose(kp_eff, pid.kp, rtol=1e-12)
    np.testing.assert_allclose(kd_eff, pid.kd, rtol=1e-12)
    np.testing.assert_allclose(ki_eff, pid.ki, rtol=1e-12)
    assert np.allclose(pid.kp, 3 * j * w**2)


def test_estimates_stay_within_their_projection_bounds_and_the_run_is_deterministic():
    ctrl = AACAController()
    run = run_case(ctrl, case="reversal/sine_1um_0p5hz")
    lo, hi = ctrl.gains.bounds
    adapted = ctrl.adapted_parameters()
    for name, est in (("screw_bearings", ctrl.bearings), ("guide", ctrl.guide), ("nut_rolling", ctrl.nut_rolling)):
        theta = adapted[name]
        assert np.all(theta >= lo * est.theta_nom) and np.all(theta <= hi * est.theta_nom)
    assert np.all(ctrl.c_hat >= lo * ctrl.c_nom) and np.all(ctrl.c_hat <= hi * ctrl.c_nom)
    assert np.all(np.abs(ctrl.d_hat) <= ctrl.gains.disturbance_bound_n_m)
    again = run_case(AACAController(), case="reversal/sine_1um_0p5hz")
    np.testing.assert_array_equal(run.error_m, again.error_m)
    assert not run.metrics["terminated"] and run.metrics["rms_error_nm"] < 100.0


def test_without_adaptation_aaca_is_close_to_the_pid():
    """Same bandwidth: with frozen nominal friction estimates the two differ by the compensation only."""
    a = run_case(AACAController(gains=AACAGains(adaptation_rate=0.0)), case="low-speed/1um_s")
    p = run_case(PIDController(), case="low-speed/1um_s")
    assert 0.5 < a.metrics["rms_error_nm"] / p.metrics["rms_error_nm"] < 2.0


#: Run in a fresh interpreter: gymnasium is made unimportable *before* anything is imported, so the
#: controller (and everything it pulls in: ddhls_gym, its physics, the observation schema) must import and
#: act without it. The test process itself has gymnasium loaded, so it cannot check this in-process.
NO_GYMNASIUM = """
import sys
sys.modules["gymnasium"] = None  # `import gymnasium` (and any gymnasium.*) now raises ImportError
try:
    import gymnasium  # noqa: F401
except ImportError:
    pass
else:
    raise SystemExit("the gymnasium block did not work")
import numpy as np
from ddhls_gym.baselines.aaca import AACAController
from ddhls_gym.task.observation import N_OBS, Obs
obs = np.zeros(N_OBS, dtype=np.float32)
obs[Obs.PREVIOUS_ACTION_SCREW], obs[Obs.PREVIOUS_ACTION_NUT] = 0.0066, 0.048
act = AACAController().act(obs)
assert act.shape == (2,) and act.dtype == np.float32 and np.all(np.abs(act) <= 1), act
assert sys.modules["gymnasium"] is None
assert not [m for m in sys.modules if m.startswith("gymnasium.")]
print("acted", *act.tolist())
"""


def test_needs_no_gymnasium_to_act():
    done = subprocess.run([sys.executable, "-c", NO_GYMNASIUM], capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    assert done.stdout.split()[0] == "acted" and len(done.stdout.split()) == 3, done.stdout


def test_robust_suite_stays_bounded():
    """Every perturbed-plant case: no termination and no divergence (RMS below 100 nm)."""
    from ddhls_gym.task.suites import list_cases

    for case in list_cases("robust", version=1):
        run = run_case(AACAController(), case=case.name)
        assert not run.metrics["terminated"], case.name
        assert run.metrics["rms_error_nm"] < 100.0, (case.name, run.metrics["rms_error_nm"])


def test_v2_robust_suite_stays_bounded():
    """AACA designed for the v2 plant on every v2 perturbed-plant case (motor classes, a light screw shaft)."""
    from ddhls_gym.studies.evaluate import design_plant, evaluate_cases
    from ddhls_gym.task.controllers import controller_factory
    from ddhls_gym.task.suites import list_cases

    make = controller_factory("aaca", design_plant(None))
    for run in evaluate_cases(make, [c.name for c in list_cases("robust")], [0]):
        assert not run.metrics["terminated"], run.case
        assert run.metrics["rms_error_nm"] < 500.0, (run.case, run.metrics["rms_error_nm"])


@pytest.mark.parametrize(("case", "drive_mode", "plant"), [
    ("reversal/sine_5um_1hz", "dual", None), ("thermal/cold_start", "dual", None),
    ("low-speed/1um_s", "single", None), ("micro-step/50nm", "dual", {"guide": {"coulomb": 11.0, "static": 14.0}})])
def test_compiled_law_equals_the_python_reference_bit_for_bit(case, drive_mode, plant):
    import gymnasium as gym

    from ddhls_gym.physics.params import PlantParams

    params = PlantParams.from_mapping(plant) if plant else None
    fast, ref = AACAController(params, drive_mode=drive_mode), AACAController(params, drive_mode=drive_mode)
    env = gym.make("ddhls_gym/DDHLS-v1", task=case, drive_mode=drive_mode, plant=plant, episode_s=2.0)
    obs, _ = env.reset(seed=4)
    rng = np.random.default_rng(0)
    step_in_lockstep(fast, ref, env, obs, 1500, perturb=lambda k: rng.normal(0, 1e-4, 2) * (k % 7 == 0))
    np.testing.assert_array_equal(fast.c_hat, ref._c_hat)
    np.testing.assert_array_equal(fast.j_hat, ref._j_hat)
    np.testing.assert_array_equal(fast.d_hat, ref._d_hat)
    np.testing.assert_array_equal(fast.adapted_parameters()["guide"], ref.guide.theta)


@pytest.mark.parametrize("gains", [{}, {"cogging_compensation": True}])
def test_compiled_law_equals_the_python_reference_through_a_bias_schedule(gains):
    import gymnasium as gym

    from ddhls_gym.baselines.aaca import make_aaca

    schedule = [[0.0, 2 * np.pi], [0.3, 2 * np.pi], [0.8, 8 * np.pi], [1.2, 8 * np.pi], [1.5, 4 * np.pi]]
    env = gym.make("ddhls_gym/DDHLS-v2", reference={"kind": "constant", "velocity_m_s": 1e-6, "duration_s": 1.8,
                                                    "ramp_s": 0.5}, bias_schedule=schedule)
    obs, _ = env.reset(seed=2)
    fast, ref = make_aaca(gains=gains), make_aaca(gains=gains)
    for ctrl in (fast, ref):
        ctrl.match_bias(env.unwrapped.episode.bias_rad_s, env.unwrapped.episode.bias_schedule)
        ctrl.reset()
    assert fast.bias_schedule == tuple(map(tuple, schedule))
    assert not step_in_lockstep(fast, ref, env, obs, 10**6)  # to the episode's end, not terminated
    np.testing.assert_array_equal(fast.c_hat, ref._c_hat)
    np.testing.assert_array_equal(fast.adapted_parameters()["cogging"], ref._cog)
