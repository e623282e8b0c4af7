"""Plant-level behaviour: hydrostatics, thermal drift, energy ledger, determinism, bad input."""

import math
import pickle

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from ddhls_gym.errors import ConfigError, PlantInputError
from ddhls_gym.physics import Plant, PlantParams
from ddhls_gym.physics import layout as L
from ddhls_gym.physics.viscosity import viscosity

BIAS = 2 * np.pi


def _speed_hold(plant: Plant, target_s: float, target_n: float) -> np.ndarray:
    """Feed-forward of the measured steady torque plus a stiff P on the true speeds (test helper)."""
    st = plant.state[0]
    ws = st[L.S_OMEGA_N] + st[L.S_OMEGA_R]
    u_s = (st[L.S_F_BS] + plant.outputs[0, L.O_F_NUT] + plant.packed[0, L.P_LEAD] * st[L.S_F_G]
           + 2.0 * (target_s - ws)) / 4.0
    u_n = (plant.outputs[0, L.O_F_HB] + st[L.S_F_BN] - plant.outputs[0, L.O_F_NUT]
           - plant.packed[0, L.P_LEAD] * st[L.S_F_G] + 2.0 * (target_n - st[L.S_OMEGA_N])) / 4.0
    return np.array([u_s, u_n])


def test_hydrostatic_torque_is_linear_through_origin():
    """Thread film and nut bearings: T/ω constant over 4 decades of speed and both signs; T(0) = 0."""
    params = PlantParams()
    coeffs = params.viscous_coefficients(params.disturbances.ambient_temperature_c)
    for w_rel in (-1.0, -1e-2, -1e-4, 1e-4, 1e-2, 1.0):
        plant = Plant(params)
        plant.reset(omega_screw=BIAS + w_rel, omega_nut=BIAS)
        for _ in range(100):
            phi0 = plant.state[0, L.S_PHI]
            out = plant.step(_speed_hold(plant, BIAS + w_rel, BIAS))
        w_mean = (plant.state[0, L.S_PHI] - phi0) / plant.dt  # mean relative speed over the period
        assert out[0, L.O_F_NUT] / w_mean == pytest.approx(coeffs["thread_film"], rel=1e-3)
    for w_n in (-3.0, -0.01, 0.01, 3.0):
        plant = Plant(params)
        plant.reset(omega_screw=w_n, omega_nut=w_n)
        for _ in range(100):
            th0 = plant.state[0, L.S_THETA_N]
            out = plant.step(_speed_hold(plant, w_n, w_n))
        w_mean = (plant.state[0, L.S_THETA_N] - th0) / plant.dt
        assert out[0, L.O_F_HB] / w_mean == pytest.approx(coeffs["nut_bearings"], rel=1e-3)
    plant = Plant(params)
    plant.reset()
    out = plant.step([0.0, 0.0])
    assert out[0, L.O_F_NUT] == 0.0 and out[0, L.O_F_HB] == 0.0  # no static friction at rest


def test_no_breakaway_torque_in_hydrostatic_parts():
    """With the rolling parts' friction and cogging removed, a tiny nut torque moves the nut at once."""
    over = {f"{c}.{k}": 1e-12 for c in ("screw_bearings", "guide", "nut_rolling") for k in ("coulomb", "static")}
    over.update({f"{c}.sigma2": 0.0 for c in ("screw_bearings", "guide", "nut_rolling")})
    over.update({f"{m}.{k}": 0.0 for m in ("screw_motor", "nut_motor")
                 for k in ("cogging_amplitude_n_m", "ripple_fraction")})
    params = PlantParams().replace(**over)
    plant = Plant(params)
    plant.reset()
    for _ in range(200):
        plant.step([0.0, 1e-6 / 4.0])  # 1 µN·m on the nut
    assert plant.state[0, L.S_OMEGA_N] > 0.0
    c = params.viscous_coefficients(params.disturbances.ambient_temperature_c)["nut_bearings"]
    assert plant.state[0, L.S_OMEGA_N] <= 1e-6 / c * 1.001  # approaching the viscous terminal speed


def test_oil_temperature_rise_and_viscous_torque_drop():
    """Long constant-speed run: the nut-bearing node follows a first-order rise (documented τ), and the
    hydrostatic torque falls by exp(−λ ΔT)."""
    params = PlantParams().replace(**{"supply.reservoir_heat_capacity_j_k": 1e15,  # supply held at ambient
                                      "integrator.substeps": 2})
    plant = Plant(params)
    w = 30.0  # ≈ 290 rpm: noticeable shear heat
    plant.reset(omega_screw=w, omega_nut=w)
    hb = params.nut_bearings
    rho_cp = params.oil.density_kg_m3 * params.oil.specific_heat_j_kg_k
    tau = hb.heat_capacity_j_k / (rho_cp * hb.flow_m3_s + hb.conductance_w_k)
    t0 = params.disturbances.ambient_temperature_c
    steps = int(3 * tau / plant.dt)
    temps = np.empty(steps)
    torque_ratio = np.empty(steps)
    f0 = None
    for k in range(steps):
        th0, t_hb = plant.state[0, L.S_THETA_N], plant.state[0, L.S_T_HB]
        out = plant.step(_speed_hold(plant, w, w))
        temps[k] = t_hb  # the coefficient of a period uses the temperature at its start
        f = out[0, L.O_F_HB] / ((plant.state[0, L.S_THETA_N] - th0) / plant.dt)
        f0 = f if f0 is None else f0
        torque_ratio[k] = f / f0
    # first-order check: the rise reaches 1 - e^-1 of its 3τ value near t = τ (shear power varies slightly)
    rise = temps - t0  # temperatures at the start of each period
    t_63 = np.argmax(rise >= (1 - np.exp(-1)) * rise[-1] / (1 - np.exp(-3))) * plant.dt
    assert t_63 == pytest.approx(tau, rel=0.1)
    assert rise[-1] > 0.5  # K
    expected = np.exp(-params.oil.viscosity_temperature_coefficient * (temps - temps[0]))
    np.testing.assert_allclose(torque_ratio, expected, rtol=1e-6)


def test_viscosity_laws_match_data():
    oil = PlantParams().oil
    assert viscosity(oil, 30.0) == pytest.approx(0.0186)
    assert viscosity(oil, 33.0) / viscosity(oil, 30.0) == pytest.approx(math.exp(-3 * 0.036))
    walther = PlantParams().replace(**{"oil.viscosity_law": "walther"}).oil
    for temp, mu in ((30.0, 0.0186), (60.0, 0.0063), (100.0, 0.0024)):  # Stachowiak & Batchelor Tab. 2.3
        assert viscosity(walther, temp) == pytest.approx(mu, rel=0.05)


@given(temps=st.lists(st.integers(-200, 1500), min_size=2, max_size=20, unique=True),  # 0.1 K grid
       law=st.sampled_from(["exponential", "walther"]))
def test_viscosity_positive_and_decreasing(temps, law):
    oil = PlantParams().replace(**{"oil.viscosity_law": law}).oil
    temps = np.sort(np.array(temps)) * 0.1
    mu = viscosity(oil, temps)
    assert np.all(mu > 0)
    assert np.all(np.diff(mu) < 0)


def test_energy_ledger_closes():
    """Motor work + external work = ΔE_kin + Σ dissipated friction work, to rounding, under random torques."""
    rng = np.random.default_rng(0)
    for mode in ("dual", "single"):
        params = PlantParams()
        plant = Plant(params, drive_mode=mode)
        plant.reset(omega_screw=BIAS, omega_nut=BIAS if mode == "dual" else 0.0)
        tr = params.transmission
        p = params.lead_ratio
        mass = np.array([[tr.screw_inertia_kg_m2 + tr.table_mass_kg * p * p, -tr.table_mass_kg * p * p],
                         [-tr.table_mass_kg * p * p, tr.nut_inertia_kg_m2 + tr.table_mass_kg * p * p]])

        def kinetic(plant=plant, mass=mass):
            w = np.array([plant.screw_speed_rad_s[0], plant.nut_speed_rad_s[0]])
            return 0.5 * w @ mass @ w

        e0 = kinetic()
        work = dissipated = 0.0
        for _ in range(2000):
            out = plant.step(rng.uniform(-0.2, 0.2, 2), table_force_n=rng.uniform(-50, 50))
            work += out[0, L.O_W_MOTOR] + out[0, L.O_W_EXT]
            dissipated += plant.dt * out[0, [L.O_P_BS, L.O_P_G, L.O_P_BN, L.O_P_NUT, L.O_P_HB]].sum()
        residual = work - dissipated - (kinetic() - e0)
        assert abs(residual) < 1e-9 * (abs(work) + dissipated)


def _run(plant: Plant, steps: int, seed: int, positions: list | None = None) -> np.ndarray:
    """Outputs of ``steps`` seeded random commands; the true table positions go to ``positions`` if given."""
    rng = np.random.default_rng(seed)
    rows = []
    for _ in range(steps):
        rows.append(plant.step(rng.uniform(-0.1, 0.1, (plant.n, 2))).copy())
        if positions is not None:
            positions.append(plant.table_position_m.copy())
    return np.array(rows)


def test_batch_matches_single_plants_bit_for_bit():
    params = [PlantParams(), PlantParams().replace(**{"guide.coulomb": 9.0}), PlantParams()]
    batch = Plant(params)
    batch.reset(omega_screw=[BIAS, BIAS, 3.0], omega_nut=[BIAS, BIAS, 3.0], noise_key=[1, 2, 3])
    singles = [Plant(p) for p in params]
    for k, (s, w) in enumerate(zip(singles, [BIAS, BIAS, 3.0], strict=True)):
        s.reset(omega_screw=w, omega_nut=w, noise_key=k + 1)
    rng = np.random.default_rng(5)
    for _ in range(300):
        u = rng.uniform(-0.1, 0.1, (3, 2))
        out = batch.step(u)
        for k, s in enumerate(singles):
            np.testing.assert_array_equal(s.step(u[k]), out[k:k + 1])
            np.testing.assert_array_equal(s.state, batch.state[k:k + 1])


def test_determinism_and_noise_key():
    a, b, c = Plant(), Plant(), Plant()
    for plant, key in ((a, 7), (b, 7), (c, 8)):
        plant.reset(omega_screw=BIAS, omega_nut=BIAS, noise_key=key)
    x_true: list[np.ndarray] = []
    ra, rb, rc = _run(a, 200, 0, positions=x_true), _run(b, 200, 0), _run(c, 200, 0)
    np.testing.assert_array_equal(ra, rb)
    assert not np.array_equal(ra[:, 0, L.O_GRATING], rc[:, 0, L.O_GRATING])  # anti-test: another key differs
    # the grating reads the true position plus noise, quantised to its resolution (1 nm)
    q, sigma = a.packed[0, L.P_GRAT_Q], a.packed[0, L.P_GRAT_NOISE]
    assert q == PlantParams().sensors.grating_resolution_m == 1e-9
    reading = ra[:, 0, L.O_GRATING]
    counts = reading / q
    np.testing.assert_allclose(counts, np.round(counts), rtol=0.0, atol=1e-6)  # whole counts
    error = reading - np.array(x_true)[:, 0]
    assert np.max(np.abs(error)) <= q / 2 + 5 * sigma  # rounding plus noise, 5σ for this fixed key (200 draws)
    assert abs(np.mean(error)) < 0.15 * q  # round to nearest, zero-mean noise: unbiased (mean's σ ≈ 0.03 nm)
    # the table moved over many counts, and the error is the dithered quantisation: its spread is
    # sqrt(q²/12 + σ²) ≈ 0.42 nm (a noise-free grating would give ≈ 0.29 nm, a coarser one more)
    assert np.ptp(reading) > 20 * q
    assert np.std(error) == pytest.approx(np.sqrt(q**2 / 12 + sigma**2), rel=0.2)


def test_pickle_round_trip_mid_run():
    plant = Plant()
    plant.reset(omega_screw=BIAS, omega_nut=BIAS, noise_key=3)
    _run(plant, 50, 1)
    clone = pickle.loads(pickle.dumps(plant))
    np.testing.assert_array_equal(_run(plant, 50, 2), _run(clone, 50, 2))


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
@pytest.mark.parametrize("index", [0, 1])
def test_nonfinite_command_raises_and_state_unchanged(bad, index):
    plant = Plant(n=2)
    plant.reset(omega_screw=BIAS, omega_nut=BIAS)
    plant.step(np.zeros((2, 2)))
    before = plant.state.copy()
    u = np.zeros((2, 2))
    u[1, index] = bad
    with pytest.raises(PlantInputError, match="plant 1"):
        plant.step(u)
    np.testing.assert_array_equal(plant.state, before)
    with pytest.raises(PlantInputError, match="table_force_n"):
        plant.step(np.zeros((2, 2)), table_force_n=[np.nan, 0.0])
    np.testing.assert_array_equal(plant.state, before)


@pytest.mark.parametrize("bad", [np.zeros(3), np.zeros((2, 3)), "fast", [[0, 0], [0, 0], [0, 0]]])
def test_misshaped_command_raises(bad):
    plant = Plant(n=2)
    with pytest.raises(PlantInputError, match="commands"):
        plant.step(bad)


def test_out_of_range_commands_saturate_like_a_drive():
    a, b = Plant(), Plant()
    a.reset(omega_screw=BIAS, omega_nut=BIAS)
    b.reset(omega_screw=BIAS, omega_nut=BIAS)
    for _ in range(20):
        np.testing.assert_array_equal(a.step([5.0, -7.0]), b.step([1.0, -1.0]))


def test_single_drive_locks_the_nut():
    plant = Plant(drive_mode="single")
    plant.reset(omega_screw=0.01, omega_nut=5.0)
    for _ in range(100):
        plant.step([0.01, 1.0])  # the nut command is ignored
    assert plant.state[0, L.S_OMEGA_N] == 0.0 and plant.state[0, L.S_THETA_N] == 0.0
    assert plant.table_position_m[0] != 0.0


@given(u=st.lists(st.tuples(st.floats(-3, 3), st.floats(-3, 3)), min_size=1, max_size=30),
       w_s=st.floats(-300, 300), w_n=st.floats(-300, 300), force=st.floats(-2000, 2000),
       temp=st.floats(0, 80), mode=st.sampled_from(["dual", "single"]))
def test_no_nan_or_inf_from_admissible_states_and_inputs(u, w_s, w_n, force, temp, mode):
    plant = Plant(drive_mode=mode)
    plant.reset(omega_screw=w_s, omega_nut=w_n, oil_temperature_c=temp, steady=False)
    bounds = plant.bristle_bounds()[0]
    for cmd in u:
        out = plant.step(cmd, table_force_n=force)
        assert np.all(np.isfinite(out)) and np.all(np.isfinite(plant.state))
        z = plant.state[0, [L.S_Z_BS, L.S_Z_G, L.S_Z_BN]]
        assert np.all(np.abs(z) <= np.maximum(bounds, plant.bristle_bounds()[0]) * (1 + 1e-9))


def _rows(plant: Plant) -> tuple[np.ndarray, ...]:
    return plant.state.copy(), plant.outputs.copy(), plant.command_queue.copy(), plant.keys.copy(), plant.inputs.copy()


def test_a_repeated_start_is_copied_with_the_numbers_it_was_computed_with():
    """reset_rows reuses a start computed before; every row equals a fresh plant's own reset, bit for bit."""
    from ddhls_gym.physics.presets import plant_preset

    params = plant_preset("v2")
    # starts that differ in one argument each: speeds, temperature, position
    starts = [(6.3, 6.2, 0.0, None), (6.3, 6.2, 0.0, None), (12.0, 11.9, 0.0, None), (6.3, 6.2, 0.0, 25.0),
              (6.3, 6.2, 1e-6, None)]
    n = len(starts)
    batch = Plant(params, n=n)
    for _ in range(2):  # the second time every start comes from the cache
        batch.step(np.full((n, 2), 0.01), table_force_n=3.0)  # inputs that the reset must clear
        batch.reset_rows(range(n), omega_screw=[s[0] for s in starts], omega_nut=[s[1] for s in starts],
                         position_m=[s[2] for s in starts], oil_temperature_c=[s[3] for s in starts],
                         noise_keys=list(range(5, 5 + n)), params=[params] * n)
        for k, (ws, wn, x0, temp) in enumerate(starts):
            fresh = Plant(params, n=1)
            fresh.reset_one(0, omega_screw=ws, omega_nut=wn, position_m=x0, oil_temperature_c=temp,
                            noise_key=5 + k)
            for got, want in zip(_rows(batch), _rows(fresh), strict=True):
                np.testing.assert_array_equal(got[k], want[0])


def test_a_start_from_the_cache_of_reset_one_equals_a_fresh_plants():
    """reset_one's second start of the same arguments is copied from its cache: rows (inputs cleared) as computed."""
    from ddhls_gym.physics.presets import plant_preset

    params = plant_preset("v2")
    plant, fresh = Plant(params, n=2), Plant(params, n=1)
    fresh.reset_one(0, omega_screw=6.3, omega_nut=6.2, noise_key=9)
    for _ in range(2):
        plant.step(np.full((2, 2), 0.01), table_force_n=3.0)
        plant.reset_one(1, omega_screw=6.3, omega_nut=6.2, noise_key=9)
        for got, want in zip(_rows(plant), _rows(fresh), strict=True):
            np.testing.assert_array_equal(got[1], want[0])


@pytest.mark.parametrize("field, value", [("omega_screw", math.nan), ("oil_temperature_c", math.inf),
                                          ("index", 7)])
def test_a_bad_row_leaves_every_plant_of_reset_rows_as_it_was(field, value):
    batch = Plant(PlantParams(), n=3)
    batch.step(np.full((3, 2), 0.02))
    before = _rows(batch)
    args = {"omega_screw": [6.3, 6.3, 6.3], "omega_nut": [6.2, 6.2, 6.2], "position_m": [0.0] * 3,
            "oil_temperature_c": [None] * 3, "noise_keys": [1, 2, 3], "params": [None] * 3}
    rows = [0, 1, 2]
    if field == "index":
        rows[2] = value
    else:
        args[field] = [*args[field][:2], value]
    with pytest.raises(ConfigError, match="index" if field == "index" else field):
        batch.reset_rows(rows, **args)
    for got, want in zip(_rows(batch), before, strict=True):
        np.testing.assert_array_equal(got, want)
