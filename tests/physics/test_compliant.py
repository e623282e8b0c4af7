"""The compliant drive train: exact linear propagators, axial mode, stiff limit, energy, delay, bad input."""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.linalg
from scipy.optimize import curve_fit

from ddhls_gym.errors import ConfigError, PlantInputError
from ddhls_gym.physics import Plant, PlantParams
from ddhls_gym.physics import layout as L
from ddhls_gym.physics.drivetrain import axial_mode, continuous_system, expm, spring_and_damper
from ddhls_gym.studies.verify import controller, frozen_thermal

BIAS = 2 * np.pi
COMPLIANT = {"drivetrain.model": "compliant"}


def _compliant(**extra) -> PlantParams:
    return PlantParams().replace(**COMPLIANT, **extra)


@pytest.mark.parametrize("stiffness", [2e8, 1e11])
@pytest.mark.parametrize("mode", ["dual", "single"])
def test_expm_matches_scipy_on_the_drive_train_block(stiffness, mode):
    """The balanced Taylor exponential equals scipy's Padé one to a few ulps of each column's scale."""
    params = _compliant(**{"drivetrain.support_bearing_stiffness_n_per_m": stiffness,
                           "drivetrain.nut_film_stiffness_n_per_m": stiffness})
    a, b = continuous_system(params, mode)
    h = 1.25e-4
    block = np.zeros((9, 9))
    block[:6, :6], block[:6, 6:] = a * h, b * h
    ours, ref = expm(block), scipy.linalg.expm(block)
    scale = np.max(np.abs(ref), axis=0)
    assert np.max(np.abs(ours - ref) / scale) < 1e-14


@pytest.mark.parametrize("mode", ["dual", "single"])
def test_discrete_propagator_has_the_analytic_axial_mode(mode):
    """The eigenvalues of the packed sub-step matrix are e^{λh} of the analytic two-mass mode (to 1e-9)."""
    params = _compliant()
    f0, zeta = axial_mode(params, mode)
    row = L.pack_drivetrain(params, mode)
    h = params.integrator.control_period_s / params.integrator.substeps
    lam = np.log(np.linalg.eigvals(row[L.D_PHI:L.D_PHI + 16].reshape(4, 4)).astype(complex)) / h
    osc = lam[np.argmax(np.abs(lam.imag))]
    w0 = abs(osc)
    assert w0 / (2 * np.pi) == pytest.approx(f0, rel=1e-9)
    assert -osc.real / w0 == pytest.approx(zeta, rel=1e-9)
    assert 300 < f0 < 400 and 0.02 < zeta < 0.03  # the defaults: a ≈ 345 Hz mode, ζ ≈ 0.025


def test_simulated_free_vibration_matches_the_two_mass_mode():
    """A deflected table rings at the analytic frequency and damping (1 %) in a nearly frictionless plant."""
    tiny = {f"{c}.{k}": v for c in ("screw_bearings", "guide") for k, v in
            (("coulomb", 1e-9), ("static", 1e-9), ("sigma0", 1.0), ("sigma1", 0.0), ("sigma2", 0.0))}
    params = _compliant(**tiny, **{"oil.reference_viscosity_pa_s": 1e-9, "screw_motor.cogging_amplitude_n_m": 0.0,
                                   "screw_motor.ripple_fraction": 0.0, "integrator.control_period_s": 1e-4,
                                   "integrator.substeps": 2})
    plant = Plant(params, drive_mode="single")
    plant.reset()
    plant.state[0, L.S_DEFL] = 20e-9
    steps = 400  # 40 ms: about 14 periods of the mode
    x = np.empty(steps)
    for k in range(steps):
        plant.step(np.zeros(2))
        x[k] = plant.table_position_m[0]
    t = np.arange(1, steps + 1) * plant.dt
    f0, zeta = axial_mode(params, "single")

    def ring(t, amp, zw, wd, ph, x0, v0):
        return amp * np.exp(-zw * t) * np.cos(wd * t + ph) + x0 + v0 * t

    w_guess = 2 * np.pi * f0
    fit, _ = curve_fit(ring, t, x, p0=[x.max() - x.mean(), zeta * w_guess, w_guess, 0.0, x.mean(), 0.0])
    zw, wd = fit[1], fit[2]
    w0 = math.hypot(zw, wd)
    assert w0 / (2 * np.pi) == pytest.approx(f0, rel=0.01)
    assert zw / w0 == pytest.approx(zeta, rel=0.01)


def test_very_stiff_compliant_plant_converges_to_the_rigid_one():
    """With the stiffest admissible chain the closed-loop table position stays within 0.1 nm of the rigid plant."""
    stiff = {"drivetrain.support_bearing_stiffness_n_per_m": 1e11, "drivetrain.nut_film_stiffness_n_per_m": 1e11,
             "drivetrain.screw_root_diameter_m": 0.2, "drivetrain.screw_free_length_m": 0.01}
    xs = {}
    for model in ("rigid", "compliant"):
        params = frozen_thermal(PlantParams().replace(**{"drivetrain.model": model}, **stiff))
        plant = Plant(params)
        plant.reset(omega_screw=BIAS, omega_nut=BIAS)
        x = np.empty(2000)
        for k in range(x.size):
            plant.step(controller(plant.state[0], k * plant.dt, 1e-6, params))
            x[k] = plant.table_position_m[0]
        xs[model] = x
    assert spring_and_damper(frozen_thermal(_compliant(**stiff)))[0] > 3e10
    assert np.max(np.abs(xs["compliant"] - xs["rigid"])) < 0.1e-9


@pytest.mark.parametrize("mode", ["dual", "single"])
def test_energy_ledger_closes_and_the_damper_dissipates(mode):
    """Motor + external work = ΔE_kin + ΔE_spring + friction work + damper loss; the loss is 0 at ζ = 0, > 0 else."""
    rng = np.random.default_rng(1)
    losses = {}
    for zeta in (0.0, 0.05):
        params = _compliant(**{"drivetrain.damping_ratio": zeta})
        tr = params.transmission
        k_spring = spring_and_damper(params)[0]
        plant = Plant(params, drive_mode=mode)
        plant.reset(omega_screw=BIAS, omega_nut=BIAS if mode == "dual" else 0.0)

        def energy(plant=plant, tr=tr, k_spring=k_spring):
            st = plant.state[0]
            return 0.5 * (tr.screw_inertia_kg_m2 * plant.screw_speed_rad_s[0] ** 2
                          + tr.nut_inertia_kg_m2 * plant.nut_speed_rad_s[0] ** 2
                          + tr.table_mass_kg * plant.table_velocity_m_s[0] ** 2 + k_spring * st[L.S_DEFL] ** 2)

        e0 = energy()
        work = dissipated = 0.0
        for _ in range(2000):
            out = plant.step(rng.uniform(-0.2, 0.2, 2), table_force_n=rng.uniform(-50, 50))
            work += out[0, L.O_W_MOTOR] + out[0, L.O_W_EXT]
            dissipated += plant.dt * out[0, [L.O_P_BS, L.O_P_G, L.O_P_BN, L.O_P_NUT, L.O_P_HB]].sum()
        losses[zeta] = (work - dissipated - (energy() - e0), abs(work) + dissipated)
    loss0, scale0 = losses[0.0]
    loss, scale = losses[0.05]
    assert abs(loss0) < 1e-9 * scale0
    assert loss > 1e3 * abs(loss0) and loss < 0.1 * scale


def test_bristles_stay_bounded_and_batches_match_single_plants():
    """|z| ≤ g(0)/σ0 under random commands; a batch of compliant plants equals each plant alone, bit for bit."""
    params = _compliant()
    rng = np.random.default_rng(2)
    commands = rng.uniform(-0.1, 0.1, (600, 3, 2))
    batch = Plant(params, n=3)
    batch.reset(omega_screw=[BIAS, 0.0, -BIAS], omega_nut=[BIAS, 0.0, -BIAS])
    for u in commands:
        batch.step(u)
        z = np.abs(batch.state[:, [L.S_Z_BS, L.S_Z_G, L.S_Z_BN]])
        assert np.all(z <= batch.bristle_bounds() * (1 + 1e-12))
    for i, w in enumerate((BIAS, 0.0, -BIAS)):
        one = Plant(params)
        one.reset(omega_screw=w, omega_nut=w, noise_key=i)
        for u in commands:
            one.step(u[i])
        assert np.array_equal(one.state[0], batch.state[i]) and np.array_equal(one.outputs[0], batch.outputs[i])


def test_steady_start_is_steady():
    """At a steady start with the steady torques the table holds its position (sub-nanometre over 0.2 s)."""
    params = _compliant(**{"screw_motor.cogging_amplitude_n_m": 0.0, "screw_motor.ripple_fraction": 0.0,
                           "nut_motor.cogging_amplitude_n_m": 0.0, "nut_motor.ripple_fraction": 0.0})
    plant = Plant(frozen_thermal(params))
    plant.reset(omega_screw=BIAS, omega_nut=BIAS, position_m=1e-3)
    assert plant.state[0, L.S_DEFL] == pytest.approx(plant.state[0, L.S_F_G] / spring_and_damper(params)[0])
    u = plant.state[0, [L.S_TM_S, L.S_TM_N]] / params.screw_motor.peak_torque_n_m
    x0 = plant.table_position_m[0]
    assert x0 == pytest.approx(1e-3, abs=1e-15)
    for _ in range(200):
        plant.step(u)
    assert abs(plant.table_position_m[0] - x0) < 1e-9
    assert abs(plant.outputs[0, L.O_GRATING] - plant.table_position_m[0]) < 2e-9


@pytest.mark.parametrize("model", ["rigid", "compliant"])
def test_computation_delay_shifts_the_applied_command_by_whole_periods(model):
    """With a delay of d periods the plant applies the command of d steps before, bit for bit."""
    rng = np.random.default_rng(3)
    commands = rng.uniform(-0.1, 0.1, (300, 2))
    base = PlantParams().replace(**{"drivetrain.model": model})
    delayed = Plant(base.replace(**{"integrator.computation_delay_periods": 2}))
    now = Plant(base)
    for plant in (delayed, now):
        plant.reset(omega_screw=BIAS, omega_nut=BIAS)
    steady = now.state[0, [L.S_TM_S, L.S_TM_N]] / base.screw_motor.peak_torque_n_m
    for _ in range(2):
        now.step(steady)
    for u in commands:
        delayed.step(u)
    for u in commands[:-2]:
        now.step(u)
    assert np.array_equal(delayed.state[0], now.state[0])
    assert np.array_equal(delayed.command_queue[0], commands[-2:])


def test_delayed_plant_rejects_a_bad_command_and_keeps_its_queue():
    plant = Plant(_compliant(**{"integrator.computation_delay_periods": 1}))
    plant.reset(omega_screw=BIAS, omega_nut=BIAS)
    plant.step([0.01, 0.05])
    state, queue = plant.state.copy(), plant.command_queue.copy()
    for bad in ([np.nan, 0.0], [0.0, np.inf]):
        with pytest.raises(PlantInputError, match="non-finite command"):
            plant.step(bad)
    with pytest.raises(PlantInputError, match="non-finite input"):
        plant.step([0.0, 0.0], table_force_n=np.nan)
    with pytest.raises(PlantInputError, match="shape"):
        plant.step([0.0, 0.0, 0.0])
    assert np.array_equal(plant.state, state) and np.array_equal(plant.command_queue, queue)


@pytest.mark.parametrize(("key", "value", "match"), [
    ("drivetrain.model", "springy", r"drivetrain\.model = 'springy': must be one of"),
    ("drivetrain.support_bearing_stiffness_n_per_m", -1.0, r"support_bearing_stiffness_n_per_m = -1\.0: must be >="),
    ("drivetrain.nut_film_stiffness_n_per_m", math.nan, r"nut_film_stiffness_n_per_m = nan: must be finite"),
    ("drivetrain.screw_root_diameter_m", 0.0, r"screw_root_diameter_m = 0\.0: must be >="),
    ("drivetrain.screw_free_length_m", 50.0, r"screw_free_length_m = 50\.0: must be <="),
    ("drivetrain.youngs_modulus_pa", 1e3, r"youngs_modulus_pa = 1000\.0: must be >="),
    ("drivetrain.damping_ratio", -0.1, r"damping_ratio = -0\.1: must be >="),
    ("integrator.computation_delay_periods", 1.5, r"computation_delay_periods = 1\.5: must be an integer"),
    ("integrator.computation_delay_periods", -1, r"computation_delay_periods = -1: must be >="),
])
def test_bad_drivetrain_values_name_the_key(key, value, match):
    with pytest.raises(ConfigError, match=match):
        PlantParams().replace(**{key: value})


def test_a_batch_shares_one_drivetrain_model_and_delay():
    with pytest.raises(ConfigError, match=r"drivetrain\.model: all plants of a batch"):
        Plant([PlantParams(), _compliant()])
    with pytest.raises(ConfigError, match="computation_delay_periods: all plants"):
        Plant([PlantParams(), PlantParams().replace(**{"integrator.computation_delay_periods": 1})])
    plant = Plant(PlantParams(), n=2)
    with pytest.raises(ConfigError, match="the batch runs the 'rigid' model"):
        plant.reset_one(0, params=_compliant())


def test_the_v1_environment_refuses_a_compliant_or_delayed_plant():
    import gymnasium as gym

    import ddhls_gym  # noqa: F401

    with pytest.raises(ConfigError, match=r"drivetrain\.model = 'compliant'"):
        gym.make("ddhls_gym/DDHLS-v1", plant={"drivetrain": {"model": "compliant"}})
    with pytest.raises(ConfigError, match="computation_delay_periods = 1"):
        gym.make("ddhls_gym/DDHLS-v1", plant={"integrator": {"computation_delay_periods": 1}})


MOTOR_BEARINGS = {"screw_motor.bearing_friction": True, "nut_motor.bearing_friction": True}


def test_motor_bearing_friction_adds_its_stribeck_torque_and_keeps_the_start_steady():
    """Each motor's own bearings add their steady LuGre torque to the start's torque, and the start stays steady."""
    from ddhls_gym.physics.friction import lugre_steady_state_force

    plain, with_mb = _compliant(), _compliant(**MOTOR_BEARINGS)
    torques = {}
    for name, params in (("plain", plain), ("motor bearings", with_mb)):
        plant = Plant(frozen_thermal(params))
        plant.reset(omega_screw=BIAS, omega_nut=BIAS)
        torques[name] = plant.state[0, [L.S_TM_S, L.S_TM_N]].copy()
        u = torques[name] / params.screw_motor.peak_torque_n_m
        w0 = plant.screw_speed_rad_s[0]
        for _ in range(300):
            plant.step(u)
        assert abs(plant.screw_speed_rad_s[0] - w0) < 0.05  # cogging wiggles it; nothing drifts
    lug = with_mb.screw_motor_bearings
    extra = float(lugre_steady_state_force(lug, BIAS, with_mb.disturbances.ambient_temperature_c))
    assert torques["motor bearings"] - torques["plain"] == pytest.approx([extra, extra], rel=1e-9)


def test_energy_ledger_closes_with_the_motor_bearings():
    rng = np.random.default_rng(5)
    params = _compliant(**MOTOR_BEARINGS, **{"drivetrain.damping_ratio": 0.0})
    tr = params.transmission
    k_spring = spring_and_damper(params)[0]
    plant = Plant(params)
    plant.reset(omega_screw=BIAS, omega_nut=BIAS)

    def energy():
        return 0.5 * (tr.screw_inertia_kg_m2 * plant.screw_speed_rad_s[0] ** 2
                      + tr.nut_inertia_kg_m2 * plant.nut_speed_rad_s[0] ** 2
                      + tr.table_mass_kg * plant.table_velocity_m_s[0] ** 2 + k_spring * plant.state[0, L.S_DEFL] ** 2)

    e0 = energy()
    work = dissipated = motor_bearings = 0.0
    for _ in range(2000):
        out = plant.step(rng.uniform(-0.2, 0.2, 2))
        work += out[0, L.O_W_MOTOR] + out[0, L.O_W_EXT]
        powers = out[0, [L.O_P_BS, L.O_P_G, L.O_P_BN, L.O_P_NUT, L.O_P_HB, L.O_P_MS, L.O_P_MN]]
        dissipated += plant.dt * powers.sum()
        motor_bearings += plant.dt * powers[-2:].sum()
    assert motor_bearings > 0.01 * dissipated
    assert abs(work - dissipated - (energy() - e0)) < 1e-9 * (abs(work) + dissipated)


@pytest.mark.parametrize(("overrides", "match"), [
    ({"screw_motor.bearing_friction": True}, r"screw_motor\.bearing_friction = true: .*compliant"),
    ({"drivetrain.model": "compliant", "nut_motor_bearings.dwell_static_ratio": 1.2},
     r"nut_motor_bearings\.dwell_static_ratio = 1\.2"),
    ({"screw_motor_bearings.coulomb": 0.0}, r"screw_motor_bearings\.coulomb = 0\.0: must be >= 1e-15"),
])
def test_bad_motor_bearing_settings_name_the_key(overrides, match):
    with pytest.raises(ConfigError, match=match):
        PlantParams().replace(**overrides)


def test_every_mechanism_together_agrees_with_radau():
    """ddhls_gym/data/plant_v2.toml (delay, dead zone, dwell, motor bearings, ripple harmonic, ...) within 0.1 nm."""
    from pathlib import Path

    from ddhls_gym.physics.config import load_plant_params
    from ddhls_gym.studies.verify import accuracy_table

    params = load_plant_params(Path(__file__).resolve().parents[2] / "ddhls_gym" / "data" / "plant_v2.toml")
    assert params.integrator.computation_delay_periods == 1 and params.guide.dwell_static_ratio > 1
    (row,) = accuracy_table(feeds=(100e-9,), duration=0.3, params=params)
    assert row["rms_diff_nm"] < 0.1
