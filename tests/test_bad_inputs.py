"""Bad inputs on the public surfaces get a typed error that names the key or value, never a traceback.

Plant parameters (mappings, TOML files), reference CSV files and analytic references, environment
arguments, reset options and actions (single, vector and residual envs). Each case asserts the error
class and that the message names the offending key or value; the property tests assert that any
input either works or raises a :class:`~ddhls_gym.errors.DDHLSError`. A refused reset leaves the
environment bit for bit as it was (twin environments).
"""

from __future__ import annotations

import dataclasses
import math
import os
import tempfile
import warnings

import gymnasium as gym
import numpy as np
import pytest
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

import ddhls_gym  # noqa: F401  (registers the IDs)
from ddhls_gym.envs import DDHLSEnv
from ddhls_gym.envs.episode import MAX_EPISODE_STEPS, RESET_OPTIONS
from ddhls_gym.errors import ConfigError, DDHLSError, InvalidActionError, PlantInputError, ResetNeededError
from ddhls_gym.physics import PlantParams, load_plant_params
from ddhls_gym.physics.config import plant_params_from
from ddhls_gym.physics.layout import pack_drivetrain, pack_params
from ddhls_gym.physics.params import TransmissionParams, section_classes
from ddhls_gym.physics.presets import plant_preset
from ddhls_gym.task import references as refs
from ddhls_gym.task.references import CsvReference, reference_from_mapping

ID = "ddhls_gym/DDHLS-v2"
RESIDUAL = "ddhls_gym/DDHLSResidual-v2"
HUGE = 10**400  # a TOML or JSON integer no float holds


def _write(tmp_path, name, text, encoding="utf-8"):
    path = tmp_path / name
    path.write_text(text, encoding=encoding)
    return path


# ----------------------------------------------------------------------------- 1. plant values
@pytest.mark.parametrize(("plant", "match"), [
    ({"transmission": {"table_mass_kg": HUGE}}, r"transmission\.table_mass_kg = an integer of 401 digits"),
    ({"integrator": {"substeps": HUGE}}, r"integrator\.substeps = an integer of 401 digits: must be <= 1000"),
    ({"transmission": {"table_mass_kg": 1e300}}, r"transmission\.table_mass_kg = 1e\+300: must be <= 100000"),
    ({"transmission": {"screw_inertia_kg_m2": 1e-300, "nut_inertia_kg_m2": 1e-300}},
     r"transmission\.screw_inertia_kg_m2 = 1e-300: must be >= 1e-08"),
    ({"transmission": {"nut_inertia_kg_m2": 1e300}}, r"transmission\.nut_inertia_kg_m2 = 1e\+300"),
    ({"transmission": {"lead_m": 1e-300}}, r"transmission\.lead_m = 1e-300: must be >= 0\.0001"),
    ({"transmission": {"table_mass_kg": True}}, r"transmission\.table_mass_kg = True: must be a number"),
    ({"transmission": {"table_mass_kg": "25"}}, r"transmission\.table_mass_kg = '25': must be a number"),
    ({"transmission": {"table_mass_kg": math.nan}}, r"transmission\.table_mass_kg = nan: must be finite"),
    ({"transmission": {"table_mass_kg": -math.inf}}, r"transmission\.table_mass_kg = -inf: must be finite"),
    ({"transmission": {"table_mass_kg": None}}, r"transmission\.table_mass_kg = None: must be a number"),
    ({"transmission": {"table_mass_kg": {"value": 25.0}}}, r"transmission\.table_mass_kg = \{'value': 25\.0\}"),
    ({"transmission": {"table_mass_kg": [25.0]}}, r"transmission\.table_mass_kg = \(25\.0,\): must be a number"),
    ({"integrator": {"substeps": 8.0}}, r"integrator\.substeps = 8\.0: must be an integer"),
    ({"integrator": {"substeps": True}}, r"integrator\.substeps = True: must be an integer"),
    ({"drivetrain": {"model": ["rigid"]}}, r"drivetrain\.model = \('rigid',\): must be one of"),
    ({"drivetrain": {"thermal_growth": "yes"}}, r"drivetrain\.thermal_growth = 'yes': must be true or false"),
    ({"guide": {"sigma0": 1e300}}, r"guide\.sigma0 = 1e\+300: must be <= 1000000000000\.0 \(N/m\)"),
    ({"guide": {"coulomb": 1e-300, "static": 1e-300}}, r"guide\.coulomb = 1e-300: must be >= 1e-15 \(N\)"),
    ({"screw_bearings": {"stribeck_velocity": 1e-300}}, r"screw_bearings\.stribeck_velocity = 1e-300"),
    ({"thread_film": {"heat_capacity_j_k": 1e300}}, r"thread_film\.heat_capacity_j_k = 1e\+300"),
    ({"sensors": {"grating_resolution_m": 1e-300}}, r"sensors\.grating_resolution_m = 1e-300"),
    ({"oil": {"walther_a": 1e300}}, r"oil\.walther_a = 1e\+300: must be <= 30"),
    ({"oil": {"viscosity_law": "walther", "walther_a": 30.0, "walther_b": 0.1}},
     r"oil\.walther_a = 30\.0, oil\.walther_b = 0\.1: the Walther viscosity at -20 °C"),
    ({"nut_bearings": {"thrust_lands_m": [[0.01, HUGE]]}}, r"nut_bearings\.thrust_lands_m: land"),
    ({"nut_bearings": {"thrust_lands_m": [[0.01, 1e300]]}}, r"nut_bearings\.thrust_lands_m: land \(0\.01, 1e\+300\)"),
    ({"nut_bearings": {"thrust_lands_m": 5}}, r"nut_bearings\.thrust_lands_m = 5"),
    ({"transmission": 5}, r"transmission: expected a table of keys, got int"),
    ({"transmission": {"table_mass": 25.0}}, r"unknown key 'transmission\.table_mass'.*'table_mass_kg'"),
    ({"transmision": {}}, r"unknown section 'transmision'.*'transmission'"),
    ({3: {}}, r"unknown section '3'"),
])
def test_a_bad_plant_value_raises_config_error_naming_the_key(plant, match):
    with pytest.raises(ConfigError, match=match):
        plant_params_from(plant)
    with pytest.raises(ConfigError, match=match):
        gym.make(ID, plant=plant)


@pytest.mark.parametrize("env_id", [ID, RESIDUAL])
def test_a_huge_table_mass_is_refused_before_the_plant_or_aaca_is_built(env_id):
    with pytest.raises(ConfigError, match=r"transmission\.table_mass_kg = 1e\+300: must be <= 100000\.0 \(kg\): 1 g"):
        gym.make(env_id, plant={"transmission": {"table_mass_kg": 1e300}})
    with pytest.raises(ConfigError, match=r"transmission\.table_mass_kg = 1e\+300"):
        gym.make(RESIDUAL, aaca_params={"transmission": {"table_mass_kg": 1e300}})


@pytest.mark.parametrize(("text", "match"), [
    ("[transmission]\ntable_mass_kg = " + "9" * 400 + "\n", r"transmission\.table_mass_kg = an integer of 400 digits"),
    ("[integrator]\nsubsteps = " + "9" * 5000 + "\n", r"unreadable TOML value"),
    ("[transmission]\ntable_mass_kg = 1e300\n", r"transmission\.table_mass_kg = 1e\+300"),
    ("[transmission]\nscrew_inertia_kg_m2 = 1e-300\n", r"transmission\.screw_inertia_kg_m2 = 1e-300"),
    ("[transmission]\ntable_mass_kg = nan\n", r"transmission\.table_mass_kg = nan: must be finite"),
    ("[transmission]\ntable_mass_kg = true\n", r"transmission\.table_mass_kg = True: must be a number"),
    ("[transmission]\ntable_mass_kg = {a = 1}\n", r"transmission\.table_mass_kg = \{'a': 1\}"),
])
def test_a_bad_plant_file_value_names_the_file_and_key(tmp_path, text, match):
    path = _write(tmp_path, "plant.toml", text)
    with pytest.raises(ConfigError, match=match) as info:
        load_plant_params(path)
    assert str(path) in str(info.value)


def test_a_plant_file_with_a_byte_order_mark_reads_as_without(tmp_path):
    text = "[guide]\ncoulomb = 7.5\n"
    assert load_plant_params(_write(tmp_path, "bom.toml", text, "utf-8-sig")) == \
        load_plant_params(_write(tmp_path, "plain.toml", text))


def test_every_numeric_key_has_a_closed_range_with_a_reason_where_it_is_not_physical():
    for name, cls in section_classes().items():
        for f in dataclasses.fields(cls):
            meta = f.metadata
            if meta.get("choices") or isinstance(f.default, (bool, tuple)):
                continue
            assert meta["low"] is not None and meta["high"] is not None, f"{name}.{f.name} has an open range"


def test_a_singular_mass_matrix_that_still_arises_names_the_transmission_keys():
    params = PlantParams()
    tr = TransmissionParams()
    for key, value in (("screw_inertia_kg_m2", 1e-300), ("nut_inertia_kg_m2", 1e-300)):
        object.__setattr__(tr, key, value)  # past the parameter checks, as no public path can
    object.__setattr__(params, "transmission", tr)
    with pytest.raises(ConfigError, match=r"transmission\.screw_inertia_kg_m2 = 1e-300, "
                                          r"transmission\.nut_inertia_kg_m2 = 1e-300.*mass matrix.*singular"):
        pack_params(params)


def test_the_extreme_admissible_transmission_packs_and_builds_aaca():
    from ddhls_gym.baselines.aaca import make_aaca

    for mass, inertia, lead in ((1e5, 1e-8, 0.1), (1e-3, 100.0, 1e-4), (1e5, 100.0, 0.1), (1e-3, 1e-8, 1e-4)):
        params = plant_preset("v2").replace(**{"transmission.table_mass_kg": mass,
                                              "transmission.screw_inertia_kg_m2": inertia,
                                              "transmission.nut_inertia_kg_m2": inertia, "transmission.lead_m": lead})
        assert np.all(np.isfinite(pack_params(params))) and np.all(np.isfinite(pack_drivetrain(params)))
        make_aaca(params)


# ----------------------------------------------------------------------------- 2. reference CSV files
CSV = "time_s,position_m\n"


@pytest.mark.parametrize(("text", "match"), [
    (CSV + "0,0\n1e9,1e-6\n", r":3: time_s = 1000000000\.0 beyond 3600 s"),
    (CSV + "0,0\n0.3,1e-8\n", r"lasts 0\.3 s; a reference must last at least 0\.6 s: the metrics start after the "
                              r"0\.5 s settling window"),
    (CSV + "0,0\n0.5,1e-8\n", r"lasts 0\.5 s; a reference must last at least 0\.6 s"),
    (CSV + "0,0\n1,nan\n", r":3: non-finite value \['1', 'nan'\]"),
    (CSV + "0,0\ninf,0\n", r":3: non-finite value"),
    (CSV + "0,0\n1," + "9" * 400 + "\n", r":3: non-finite value .*beyond the float range"),
    (CSV + "0,0\n1,1e300\n", r":3: position_m = 1e\+300: its magnitude must be at most 10 m"),
    (CSV + "0,0\n1,0\n0.5,0\n", r":4: time_s must strictly increase \(0\.5 after 1\.0\)"),
    (CSV + "0,0\n1,0\n1,0\n", r":4: time_s must strictly increase"),
    (CSV + "0,0\n1e-9,0\n1,0\n", r":3: samples 1e-09 s apart; they must be at least 1e-06 s apart"),
    ("", r"the file is empty; expected the header 'time_s,position_m'"),
    (CSV, r"needs at least two samples"),
    (CSV + "0,0,0\n1,0,0\n", r":2: expected 2 columns, got 3"),
    (CSV + "0\n1\n", r":2: expected 2 columns, got 1"),
    ("t,x\n0,0\n1,0\n", r"the header must be exactly 'time_s,position_m', got 't,x'"),
    (CSV + "0,0\n1,a\n", r":3: not a number: \['1', 'a'\]"),
    (CSV + "1,0\n2,0\n", r"time_s must start at 0, starts at 1\.0"),
    (CSV + "0,0\n1,\x00\n", r":3: not a number"),
    (CSV + "0,0\n1," + "1" * 200_000 + "\n", r":3: malformed CSV \(field larger than field limit"),
])
def test_a_bad_reference_csv_raises_config_error_naming_the_file(tmp_path, text, match):
    path = _write(tmp_path, "ref.csv", text)
    with pytest.raises(ConfigError, match=match) as info:
        CsvReference(str(path))
    assert str(info.value).count(str(path)) == 1 and "cannot read" not in str(info.value)
    with pytest.raises(ConfigError, match=match):
        gym.make(ID, reference=str(path))


def test_a_csv_of_undecodable_bytes_or_too_many_rows_is_refused(tmp_path, monkeypatch):
    path = tmp_path / "latin1.csv"
    path.write_bytes(b"time_s,position_m\n0,0\n1,\xff\n")
    with pytest.raises(ConfigError, match="not UTF-8"):
        CsvReference(str(path))
    monkeypatch.setattr(refs, "MAX_CSV_ROWS", 5)  # the documented bound is 4 million rows: the rule, not the size
    rows = "".join(f"{k * 0.2:.1f},0\n" for k in range(10))
    with pytest.raises(ConfigError, match=r":7: more than 5 samples"):
        CsvReference(str(_write(tmp_path, "long.csv", CSV + rows)))


def test_a_csv_with_a_byte_order_mark_reads_as_without(tmp_path):
    text = CSV + "0,0\n0.5,1e-8\n1.0,3e-8\n"
    bom, plain = (CsvReference(str(_write(tmp_path, name, text, enc)))
                  for name, enc in (("bom.csv", "utf-8-sig"), ("plain.csv", "utf-8")))
    assert bom.duration_s == plain.duration_s == 1.0
    assert all(np.array_equal(a, b) for a, b in zip(bom.sample(1e-3, 1001), plain.sample(1e-3, 1001), strict=True))


def test_the_limits_are_the_documented_constants():
    from ddhls_gym.task.metrics import SETTLE_S

    assert refs.MIN_CSV_DURATION_S == SETTLE_S + refs.MIN_SCORED_S == 0.6
    assert refs.MAX_DURATION_S == 3600.0 and refs.MAX_CSV_ROWS >= 3_600_001
    assert round(refs.MAX_DURATION_S / 1e-3) == MAX_EPISODE_STEPS


@pytest.mark.parametrize(("spec", "match"), [
    ({"kind": "constant", "velocity_m_s": 1e-6, "duration_s": 1e9}, r"ConstantFeed\.duration_s = 1000000000\.0: its "
                                                                    r"magnitude must be at most 3600"),
    ({"kind": "constant", "velocity_m_s": 1e-6, "duration_s": -1.0}, r"ConstantFeed\.duration_s = -1\.0: must be > 0"),
    ({"kind": "constant", "velocity_m_s": 1e-6, "duration_s": "4"}, r"ConstantFeed\.duration_s = '4': must be"),
    ({"kind": "constant", "velocity_m_s": True}, r"ConstantFeed\.velocity_m_s = True: must be a number"),
    ({"kind": "constant", "velocity_m_s": HUGE}, r"ConstantFeed\.velocity_m_s = an integer of 401 digits"),
    ({"kind": "constant", "velocity_m_s": 1e300}, r"ConstantFeed\.velocity_m_s = 1e\+300: its magnitude must be at"),
    ({"kind": "sinusoid", "amplitude_m": 1e-6, "frequency_hz": 1e300}, r"Sinusoid\.frequency_hz = 1e\+300"),
    ({"kind": "sinusoid", "amplitude_m": 1e-6, "frequency_hz": 1.0, "ramp_s": 1e-300}, r"Sinusoid\.ramp_s = 1e-300"),
    ({"kind": "staircase", "step_m": 1e-8, "dwell_s": 1e-300, "rise_s": 1e-300}, r"Staircase\.dwell_s = 1e-300"),
    ({"kind": "triangle", "stroke_m": 1e-6, "speed_m_s": 1e-300}, r"Triangle\.speed_m_s = 1e-300"),
    ({"kind": "scurve", "distance_m": 1e-6, "speed_m_s": 1e-6, "start_s": math.inf}, r"SCurve\.start_s = inf"),
    ({"kind": ["constant"]}, r"reference\.kind = \['constant'\]: must be one of"),
    ({"kind": "constant", "velocity": 1e-6}, r"reference \(constant\): unknown field\(s\) \['velocity'\]"),
    ({"kind": "constant"}, r"reference \(constant\): .*velocity_m_s"),
    ({"kind": "csv", "path": 5}, r"CsvReference\.path = 5: must be the path of a CSV file"),
])
def test_a_bad_analytic_reference_names_its_field(spec, match):
    with pytest.raises(ConfigError, match=match):
        reference_from_mapping(spec)
    with pytest.raises(ConfigError, match=match):
        DDHLSEnv().reset(seed=0, options={"reference": spec})


def test_an_episode_longer_than_its_page_allows_is_refused():
    with pytest.raises(ConfigError, match=r"episode_s = 3600.*at most 3600000"):
        DDHLSEnv(episode_s=3600, control_period_s=1e-4)
    env = DDHLSEnv(control_period_s=1e-4)
    with pytest.raises(ConfigError, match=r"reference: 600 s at the plant step 0\.0001 s"):
        env.reset(options={"task": "thermal/hot_start"})


# ----------------------------------------------------------------------------- 3. environment API
def _single():
    return DDHLSEnv(task="low-speed/1um_s")


def _residual():
    return gym.make(RESIDUAL, task="low-speed/1um_s").unwrapped


def _vector(env_id=ID, n=2):
    return gym.make_vec(env_id, num_envs=n, vectorization_mode="vector_entry_point", task="low-speed/1um_s")


BAD_ACTIONS = [
    (np.array([0.1 + 1e-3j, 0.0]), "complex128"),
    (np.array([True, False]), "dtype bool"),
    (np.array(["0.1", "0.2"]), "dtype <U3"),
    (np.array([0.1, 0.2], dtype=object), "dtype object"),
    ([0.1, None], "dtype object"),
    (None, "dtype object"),
    (np.zeros(3), r"expected shape \(2,\), got \(3,\)"),
    (np.zeros((1, 2)), r"expected shape \(2,\), got \(1, 2\)"),
    ([[0.1], [0.2, 0.3]], "expected an array of real numbers"),
    (np.array([np.nan, 0.0]), "non-finite value"),
    (np.array([0.0, np.inf]), "non-finite value"),
]


@pytest.mark.parametrize("make", [_single, _residual], ids=["single", "residual"])
@pytest.mark.parametrize(("action", "match"), BAD_ACTIONS)
def test_a_bad_action_raises_invalid_action_error_and_changes_nothing(make, action, match):
    env = make()
    env.reset(seed=0)
    twin = make()
    twin.reset(seed=0)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no ComplexWarning: nothing is cast
        with pytest.raises(InvalidActionError, match=match) as info:
            env.step(action)
    assert isinstance(info.value, PlantInputError) and isinstance(info.value, ValueError)
    hold = np.zeros(env.action_space.shape, dtype=np.float32)
    assert np.array_equal(env.step(hold)[0], twin.step(hold)[0])


@pytest.mark.parametrize("env_id", [ID, RESIDUAL])
@pytest.mark.parametrize(("actions", "match"), [
    (np.zeros((2, 2)) + 1e-3j, "complex128"),
    (np.zeros((2, 2), dtype=bool), "dtype bool"),
    (np.zeros((2, 2), dtype=str), "dtype <U1"),
    (np.zeros((2, 2), dtype=object), "dtype object"),
    (np.array([[None, 0.0], [0.0, 0.0]], dtype=object), "dtype object"),
    (np.zeros((3, 2)), r"expected shape \(2, 2\), got \(3, 2\)"),
    (np.zeros(2), r"expected shape \(2, 2\), got \(2,\)"),
    ([[0.0, 0.0], [0.0]], "expected an array of real numbers"),
    ("0.0", "dtype <U3"),
])
def test_a_bad_vector_action_raises_invalid_action_error(env_id, actions, match):
    venv = _vector(env_id)
    venv.reset(seed=0)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(InvalidActionError, match=match):
            venv.step(actions)


@pytest.mark.parametrize("env_id", [ID, RESIDUAL])
def test_a_vector_step_before_reset_raises_reset_needed_error(env_id):
    venv = _vector(env_id)
    with pytest.raises(ResetNeededError, match=r"step\(\) called before reset\(\)") as info:
        venv.step(np.zeros((2, 2)))
    assert isinstance(info.value, RuntimeError)


@pytest.mark.parametrize("make", [_single, _residual, _vector, lambda: _vector(RESIDUAL)],
                         ids=["single", "residual", "vector", "residual-vector"])
@pytest.mark.parametrize(("options", "match"), [
    ("str", r"reset options = 'str': expected a mapping \(dict\) with keys from \['reference', 'plant', 'task', "
            r"'oil_temperature_c', 'plant_overrides'\], or None"),
    ([("task", "random")], r"reset options = \[\('task', 'random'\)\]: expected a mapping"),
    ({"refrence": "x.csv"}, r"unknown key\(s\) \['refrence'\]; allowed: \['reference'"),
    ({1: 2}, r"unknown key\(s\) \[1\]"),
    ({"task": 5}, r"task = 5: expected 'random' or a case name"),
    ({"task": "nope/none"}, r"unknown case 'nope/none'"),
    ({"plant": {"transmission": {"table_mass_kg": 1e300}}}, r"transmission\.table_mass_kg = 1e\+300"),
    ({"oil_temperature_c": "hot"}, r"oil_temperature_c = 'hot'"),
])
def test_a_bad_reset_option_raises_config_error(make, options, match):
    with pytest.raises(ConfigError, match=match):
        make().reset(seed=0, options=options)


@pytest.mark.parametrize("seed", [-1, 1.5, "0", True])
def test_a_bad_seed_raises_config_error(seed):
    with pytest.raises(ConfigError, match=r"seed = .*non-negative integer"):
        _single().reset(seed=seed)
    with pytest.raises(ConfigError, match=r"seed"):
        _vector().reset(seed=seed)
    with pytest.raises(ConfigError, match=r"seed: expected 2 seeds, got 1"):
        _vector().reset(seed=[0])
    with pytest.raises(ConfigError, match=r"reset_each: expected 2 seeds and 2 options"):
        _vector().reset_each([0], [None])


def _bad_csv():
    path = os.path.join(tempfile.mkdtemp(), "short.csv")
    with open(path, "w", encoding="utf-8") as handle:
        handle.write(CSV + "0,0\n0.2,1e-8\n")
    return path


#: Options refused when they are checked, before the generator is touched.
REFUSED = ["str", {"foo": 1}, {"plant": {"transmission": {"table_mass_kg": 1e300}}}, {"task": "nope"},
           {"reference": {"kind": "constant", "velocity_m_s": 1e-6, "duration_s": 1e9}}]


def _roll(env, n=5):
    hold = np.zeros(env.action_space.shape, dtype=np.float32)
    return np.stack([env.step(hold)[0] for _ in range(n)])


@pytest.mark.parametrize("bad", [*REFUSED, "csv"], ids=lambda b: str(b)[:30])
@pytest.mark.parametrize("make", [_single, _residual], ids=["single", "residual"])
def test_a_refused_reset_leaves_the_env_bit_for_bit_as_its_twin(make, bad):
    bad = {"reference": _bad_csv()} if bad == "csv" else bad
    env, twin = make(), make()
    env.reset(seed=0)
    twin.reset(seed=0)
    _roll(env, 3)
    _roll(twin, 3)
    with pytest.raises(ConfigError):
        env.reset(seed=5, options=bad)
    assert np.array_equal(_roll(env), _roll(twin))  # the episode goes on as if nothing was asked
    assert np.array_equal(env.reset()[0], twin.reset()[0])  # the generator was not reseeded
    assert np.array_equal(_roll(env), _roll(twin))
    assert np.array_equal(env.reset(seed=5)[0], twin.reset(seed=5)[0])


@pytest.mark.parametrize("env_id", [ID, RESIDUAL])
def test_a_refused_vector_reset_leaves_the_batch_bit_for_bit_as_its_twin(env_id):
    venv, twin = _vector(env_id), _vector(env_id)
    venv.reset(seed=0)
    twin.reset(seed=0)
    hold = np.zeros((2, 2), dtype=np.float32)
    for bad in REFUSED:
        with pytest.raises(ConfigError):
            venv.reset(seed=5, options=bad)
        with pytest.raises(ConfigError):
            venv.reset_each([5, 6], [None, bad])
        assert np.array_equal(venv.step(hold)[0], twin.step(hold)[0])
    assert np.array_equal(venv.reset()[0], twin.reset()[0])
    assert np.array_equal(venv.step(hold)[0], twin.step(hold)[0])


def test_a_draw_refused_at_reset_puts_the_generator_back():
    """A randomised plant outside its range is found when drawn: the draws are undone."""
    spec = {"transmission.table_mass_kg": {"scale": [1.5, 2.0]}, "guide.coulomb": {"scale": [0.9, 1.0]}}
    heavy = {"plant": {"transmission": {"table_mass_kg": 9e4}}}  # admissible; its draws (above 1e5 kg) are not
    env, twin = DDHLSEnv(randomize=spec), DDHLSEnv(randomize=spec)
    env.reset(seed=0)
    twin.reset(seed=0)
    for seed in (None, 3):
        with pytest.raises(ConfigError, match=r"transmission\.table_mass_kg = 1[0-9.e+]*: must be <= 100000"):
            env.reset(seed=seed, options=heavy)
    assert np.array_equal(env.reset()[0], twin.reset()[0])
    assert np.array_equal(_roll(env), _roll(twin))


def test_after_a_reset_refused_half_way_only_a_reset_may_follow():
    env = _single()
    env.reset(seed=0)
    with pytest.raises(ConfigError, match="steady start"):  # admissible, but no steady start within peak torque
        env.reset(options={"reference": {"kind": "constant", "velocity_m_s": 5.0}})
    with pytest.raises(ResetNeededError):
        env.step(np.zeros(2, dtype=np.float32))
    assert np.array_equal(env.reset(seed=1)[0], _single().reset(seed=1)[0])


# ----------------------------------------------------------------------------- 4. other arguments
@pytest.mark.parametrize(("env_id", "kwargs", "match"), [
    (ID, {"task": 5}, r"task = 5"),
    (ID, {"task": "random/none"}, r"unknown case 'random/none'"),
    (ID, {"drive_mode": ["dual"]}, r"drive_mode = \['dual'\]: must be one of \['dual', 'single'\]"),
    (ID, {"drive_mode": "triple"}, r"drive_mode = 'triple'"),
    (ID, {"randomize": "yes"}, r"randomize: expected False, True or a mapping, got 'yes'"),
    (ID, {"randomize": {5: {"scale": [0.9, 1.1]}}}, r"randomize: key 5 must be a dotted plant key"),
    (ID, {"randomize": {"guide.coulomb": {"scale": [True, 1.1]}}}, r"randomize\['guide\.coulomb'\]\.scale = True"),
    (ID, {"randomize": {"guide.coulomb": {"scale": ["0.9", 1.1]}}}, r"randomize\['guide\.coulomb'\]\.scale = '0\.9'"),
    (ID, {"randomize": {"guide.coulomb": {"scale": [0.9, HUGE]}}}, r"randomize\['guide\.coulomb'\]\.scale = an int"),
    (ID, {"randomize": {"guide.coulomb": {"scale": [0.9]}}}, r"randomize\['guide\.coulomb'\]\.scale = \[0\.9\]"),
    (ID, {"randomize": {"oil.viscosity_law": {"uniform": [0, 1]}}}, r"randomize\['oil\.viscosity_law'\]: only numeric"),
    (ID, {"randomize": {"transmission.table_mass_kg": {"uniform": [1, 1e300]}}},
     r"randomize\['transmission\.table_mass_kg'\].*draws reach 1e\+300"),
    (ID, {"episode_s": -1.0}, r"episode_s = -1\.0: must be in \(0, 3600\] s"),
    (ID, {"episode_s": HUGE}, r"episode_s = an integer of 401 digits"),
    (ID, {"episode_s": "2"}, r"episode_s = '2'"),
    (ID, {"bias_rad_s": True}, r"bias_rad_s = True: must be a number"),
    (ID, {"bias_rad_s": HUGE}, r"bias_rad_s = an integer of 401 digits"),
    (ID, {"bias_rad_s": -1.0}, r"bias_rad_s = -1\.0: must be in \(0, 300\] rad/s"),
    (ID, {"bias_schedule": [[0, HUGE]]}, r"bias_schedule\[0\] = .*must be a pair of finite numbers"),
    (ID, {"settle_s": 1e300}, r"settle_s = 1e\+300: must be a time in \[0, 3600\] s"),
    (ID, {"settle_s": HUGE}, r"settle_s = an integer"),
    (ID, {"control_period_s": True}, r"control_period_s = True: must be a number"),
    (ID, {"control_period_s": HUGE}, r"control_period_s = an integer of 401 digits"),
    (ID, {"control_period_s": 1e308}, r"integrator\.control_period_s = 1e\+308: must be <= 0\.01"),
    (ID, {"limits": {"travel_m": HUGE}}, r"limits\.travel_m = an integer"),
    (ID, {"reward": {"cap": 1e300}}, r"reward\.cap = 1e\+300: must be <= 1e\+12"),
    (ID, {"reward": {"cap": HUGE}}, r"reward\.cap = an integer"),
    (RESIDUAL, {"residual_scale": HUGE}, r"residual_scale = an integer of 401 digits"),
    (RESIDUAL, {"residual_scale": "0.01"}, r"residual_scale = '0\.01'"),
    (RESIDUAL, {"residual_scale": -0.01}, r"residual_scale = -0\.01"),
    (RESIDUAL, {"residual_scale": 1e300}, r"residual_scale = 1e\+300"),
    (RESIDUAL, {"residual_rate_weight": HUGE}, r"residual_rate_weight = an integer"),
    (RESIDUAL, {"base_warmup_s": HUGE}, r"base_warmup_s = an integer"),
    (RESIDUAL, {"residual_harmonics": [[]]}, r"residual_harmonics = \[\[\]\]"),
    (RESIDUAL, {"aaca_gains": 5}, r"aaca_gains = 5: expected a mapping"),
    (RESIDUAL, {"aaca_gains": {"bandwidth_hz": "20"}}, r"aaca_gains\.bandwidth_hz = '20': must be a number"),
    (RESIDUAL, {"aaca_gains": {"bandwidth_hz": 1e300}}, r"aaca_gains\.bandwidth_hz = 1e\+300: must be > 0"),
    (RESIDUAL, {"aaca_gains": {"bandwidth_hz": HUGE}}, r"aaca_gains\.bandwidth_hz = an integer"),
    (RESIDUAL, {"aaca_gains": {"bounds": 5}}, r"aaca_gains\.bounds = 5: must be a pair"),
    (RESIDUAL, {"aaca_gains": {"identifier": "yes"}}, r"aaca_gains\.identifier = 'yes': must be true or false"),
    (RESIDUAL, {"aaca_gains": {"leakage_per_s": math.nan}}, r"aaca_gains\.leakage_per_s = nan: must be finite"),
    (RESIDUAL, {"bias_action": {"rate_rad_s2": HUGE}, "observe_bias_speed": True}, r"bias_action\.rate_rad_s2"),
    (RESIDUAL, {"bias_action": {"heating_weight": 1e300}, "observe_bias_speed": True},
     r"bias_action\.heating_weight = 1e\+300"),
])
def test_a_bad_environment_argument_raises_config_error_naming_it(env_id, kwargs, match):
    with pytest.raises(ConfigError, match=match):
        gym.make(env_id, **kwargs)


# ----------------------------------------------------------------------------- properties
_NUMERIC_KEYS = sorted(
    f"{name}.{f.name}" for name, cls in section_classes().items() for f in dataclasses.fields(cls)
    if not f.metadata.get("choices") and not isinstance(f.default, (bool, tuple)))
_TOML_VALUES = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True).map(repr),  # TOML writes nan, inf, -inf as Python does
    st.floats(min_value=1e-320, max_value=1e-250).map(repr),
    st.floats(min_value=1e250, max_value=1.7e308).map(repr),
    st.integers(min_value=-(10**500), max_value=10**500).map(str),
    st.sampled_from(["true", "false", '"25"', "[1.0, 2.0]", "{a = 1}", "0", "-0.0", "1e-15", "1e12"]),
)


@settings(max_examples=40, suppress_health_check=[HealthCheck.too_slow])
@given(key=st.sampled_from(_NUMERIC_KEYS), value=_TOML_VALUES)
def test_any_plant_toml_value_loads_or_raises_a_typed_error(key, value):
    section, _, name = key.partition(".")
    with tempfile.TemporaryDirectory() as tmp:
        path = os.path.join(tmp, "plant.toml")
        with open(path, "w", encoding="utf-8") as handle:
            handle.write(f"[{section}]\n{name} = {value}\n")
        try:
            params = load_plant_params(path, base=plant_preset("v2"))
        except DDHLSError:
            event("refused")
            return
    event("loaded")
    # what loads packs finite rows and builds the AACA design (no overflow downstream)
    from ddhls_gym.baselines.aaca import make_aaca

    assert np.all(np.isfinite(pack_params(params))) and np.all(np.isfinite(pack_drivetrain(params)))
    make_aaca(params)


def _log_between(lo, hi):
    return st.floats(math.log10(lo), math.log10(hi)).map(lambda e: 10.0**e)


@settings(max_examples=30, suppress_health_check=[HealthCheck.too_slow])
@given(mass=_log_between(1e-3, 1e5), screw=_log_between(1e-8, 100.0), nut=_log_between(1e-8, 100.0),
       lead=_log_between(1e-4, 0.1), compliant=st.booleans())
def test_every_admissible_transmission_packs_finite_rows_and_builds_aaca(mass, screw, nut, lead, compliant):
    """Within the admissible ranges the mass matrix is never singular and nothing overflows downstream."""
    from ddhls_gym.baselines.aaca import make_aaca

    base = plant_preset("v2") if compliant else PlantParams()  # the compliant v2 plant, the rigid defaults
    params = base.replace(**{
        "transmission.table_mass_kg": min(mass, 1e5), "transmission.screw_inertia_kg_m2": min(screw, 100.0),
        "transmission.nut_inertia_kg_m2": min(nut, 100.0), "transmission.lead_m": min(lead, 0.1)})
    assert np.all(np.isfinite(pack_params(params))) and np.all(np.isfinite(pack_drivetrain(params)))
    make_aaca(params)


_TIMES = st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.floats(0.0, 4.0),
                   st.sampled_from([1e9, 1e-300, 3600.0, 3600.5, -1.0]))
_POSITIONS = st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.floats(-1e-5, 1e-5),
                       st.sampled_from([1e300, 10.0, 10.5, 1e-300]))


def _timeline(steps):
    """Rows at increasing times from (0, 0): each step a (time increment, position)."""
    t, rows = 0.0, [(0.0, 0.0)]
    for dt, x in steps:
        t += dt
        rows.append((t, x))
    return rows


#: Files that mostly load (increasing times from 0), beside rows of anything.
_ROWS = st.one_of(
    st.lists(st.tuples(st.floats(0.2, 0.6), st.floats(-1e-5, 1e-5)), min_size=3, max_size=8).map(_timeline),
    st.lists(st.tuples(st.floats(1e-7, 0.6), _POSITIONS), min_size=1, max_size=8).map(_timeline),
    st.lists(st.tuples(_TIMES, _POSITIONS), max_size=8))


@settings(max_examples=40, suppress_health_check=[HealthCheck.too_slow])
@given(rows=_ROWS, bom=st.booleans(), extra=st.sampled_from(["", "", "", "\n", ",\n", "x,y\n", "1\n",
                                                              "9" * 400 + ",0\n", "1e9,0\n"]))
def test_any_reference_csv_loads_or_raises_a_typed_error(rows, bom, extra):
    text = CSV + "".join(f"{t!r},{x!r}\n" for t, x in rows) + extra
    with tempfile.TemporaryDirectory() as tmp:
        path = os.path.join(tmp, "ref.csv")
        with open(path, "w", encoding="utf-8-sig" if bom else "utf-8") as handle:
            handle.write(text)
        try:
            ref = CsvReference(path)
        except DDHLSError:
            event("refused")
            return
    event("loaded")
    assert refs.MIN_CSV_DURATION_S <= ref.duration_s <= refs.MAX_DURATION_S
    x, v, a = ref.sample(1e-3, 50)
    assert np.all(np.isfinite(x)) and np.all(np.isfinite(v)) and np.all(np.isfinite(a))


_SCALARS = st.one_of(st.none(), st.booleans(), st.integers(-(10**30), 10**30), st.floats(), st.text(max_size=6))
_OPTION_VALUES = st.one_of(
    _SCALARS, st.sampled_from(["low-speed/1um_s", "random", "micro-step/20nm", "nope"]),
    st.fixed_dictionaries({"kind": st.sampled_from(["constant", "sinusoid", "spiral"]),
                           "velocity_m_s": _SCALARS, "duration_s": _SCALARS}),
    st.dictionaries(st.sampled_from(["guide", "transmission", "nope"]),
                    st.dictionaries(st.sampled_from(["coulomb", "table_mass_kg", "static"]), _SCALARS, max_size=2),
                    max_size=2),
)
_OPTIONS = st.one_of(
    st.none(), st.text(max_size=5), st.lists(_SCALARS, max_size=2),
    st.dictionaries(st.one_of(st.sampled_from(RESET_OPTIONS), st.text(max_size=4)), _OPTION_VALUES, max_size=3))


@pytest.fixture(scope="module")
def shared_envs():
    return DDHLSEnv(), _vector(ID)


@settings(max_examples=25, suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])
@given(options=_OPTIONS, seed=st.one_of(st.none(), st.integers(-2, 2**64), st.floats(), st.text(max_size=2)))
def test_any_reset_options_reset_or_raise_a_typed_error(shared_envs, options, seed):
    for env in shared_envs:
        try:
            env.reset(seed=seed, options=options)
        except DDHLSError:
            event("refused")
            continue
        event("reset")


_ACTIONS = st.one_of(
    st.lists(st.floats(-2.0, 2.0), min_size=2, max_size=2),
    st.lists(st.floats(-2.0, 2.0), min_size=2, max_size=2).map(lambda a: np.array(a, dtype=np.float32)),
    st.lists(st.one_of(st.floats(), st.integers(-(10**30), 10**30), st.booleans(), st.none(), st.text(max_size=2),
                       st.complex_numbers()), max_size=4),
    st.sampled_from([np.zeros(2, bool), np.zeros(2, complex), np.zeros((2, 2)), np.zeros(2, object), "ab", 3.0]),
)


@settings(max_examples=30, suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])
@given(action=_ACTIONS)
def test_any_action_steps_or_raises_a_typed_error(shared_envs, action):
    env, venv = shared_envs
    for target, act in ((env, action), (venv, [action, action])):
        target.reset(seed=0)
        with warnings.catch_warnings():
            warnings.simplefilter("error")  # nothing silently cast (ComplexWarning, overflow)
            try:
                target.step(act)
            except DDHLSError:
                event("refused")
                continue
            event("stepped")
