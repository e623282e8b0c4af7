"""Plant parameters and TOML files: strict, typed errors that name the key; lossless round trip."""

import contextlib
import dataclasses
import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from ddhls_gym.errors import ConfigError
from ddhls_gym.physics import PlantParams, dump_plant_params, load_plant_params
from ddhls_gym.physics.config import plant_params_from
from ddhls_gym.physics.params import section_classes


def _write(tmp_path, text):
    path = tmp_path / "plant.toml"
    path.write_text(text, encoding="utf-8")
    return path


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("[guide]\nsigma_0 = 1e7\n", r"guide\.sigma_0.*did you mean 'sigma0'"),
        ("[gide]\nsigma0 = 1e7\n", r"unknown section 'gide'.*'guide'"),
        ("[guide]\nsigma0 = -1.0\n", r"guide\.sigma0 = -1\.0: must be > 0"),
        ("[guide]\nsigma0 = nan\n", r"guide\.sigma0 = nan: must be finite"),
        ("[guide]\nsigma0 = inf\n", r"guide\.sigma0 = inf: must be finite"),
        ("[guide]\nstatic = 5.0\n", r"guide\.static = 5\.0: must be >= guide\.coulomb"),
        ("[transmission]\ntable_mass_kg = \"heavy\"\n", r"transmission\.table_mass_kg = 'heavy': must be a number"),
        ("[integrator]\nsubsteps = 2.5\n", r"integrator\.substeps = 2\.5: must be an integer"),
        ("[integrator]\ncontrol_period_s = 0.5\n", r"integrator\.control_period_s = 0\.5: must be <= 0\.01"),
        ("[oil]\nviscosity_law = \"vogel\"\n", r"oil\.viscosity_law = 'vogel': must be one of"),
        ("[nut_bearings]\nthrust_lands_m = [[0.05, 0.04]]\n", r"nut_bearings\.thrust_lands_m"),
        ("[thread_film]\nheat_capacity_j_k = 1e-3\n", r"thread_film\.heat_capacity_j_k.*thermal time constant"),
        ("[screw_motor]\nrated_torque_n_m = 9.0\n", r"screw_motor\.rated_torque_n_m = 9\.0: must be <= peak"),
        ("[screw_motor]\npeak_torque_nm = 4.0\n", r"peak_torque_nm': renamed to 'screw_motor\.peak_torque_n_m'"),
        ("[sensors]\ntorque_noise_nm = 0.0\n", r"sensors\.torque_noise_nm': renamed to 'sensors\.torque_noise_n_m'"),
        ("guide = 3\n", r"guide: expected a table"),
        ("[guide\nsigma0 = 1\n", r"TOML syntax error"),
    ],
)
def test_bad_plant_file_names_the_key(tmp_path, text, match):
    path = _write(tmp_path, text)
    with pytest.raises(ConfigError, match=match) as info:
        load_plant_params(path)
    assert str(path) in str(info.value)


def test_missing_file_is_a_config_error(tmp_path):
    with pytest.raises(ConfigError, match="cannot read"):
        load_plant_params(tmp_path / "absent.toml")


def test_partial_file_overrides_defaults_only_where_given(tmp_path):
    params = load_plant_params(_write(tmp_path, "[guide]\ncoulomb = 7.5\n"))
    assert params.guide.coulomb == 7.5
    assert params.guide.static == PlantParams().guide.static
    assert params.screw_bearings == PlantParams().screw_bearings


def test_round_trip_is_lossless(tmp_path):
    params = PlantParams().replace(**{"guide.coulomb": 7.25, "oil.viscosity_law": "walther",
                                      "integrator.substeps": 3})
    path = tmp_path / "out.toml"
    dump_plant_params(params, path)
    assert load_plant_params(path) == params
    assert plant_params_from(str(path)) == params
    assert plant_params_from(params.to_mapping()) == params


def test_every_field_has_unit_doc_and_provenance():
    for name, cls in section_classes().items():
        for f in dataclasses.fields(cls):
            assert f.metadata.get("unit"), f"{name}.{f.name} has no unit"
            assert f.metadata.get("doc"), f"{name}.{f.name} has no doc"
            assert f.metadata.get("provenance"), f"{name}.{f.name} has no provenance"


def test_generated_parameter_doc_is_current():
    """docs/parameters.md is the output of ``ddhls-gym params --markdown``; regenerate it when this fails."""
    from pathlib import Path

    from ddhls_gym.physics.paramdoc import parameter_table_markdown

    doc = Path(__file__).resolve().parents[1] / "docs" / "parameters.md"
    assert doc.read_text(encoding="utf-8") == parameter_table_markdown()


def test_replace_rejects_unknown_and_undotted_keys():
    with pytest.raises(ConfigError, match=r"guide\.sigma9"):
        PlantParams().replace(**{"guide.sigma9": 1.0})
    with pytest.raises(ConfigError, match="dotted"):
        PlantParams().replace(guide=1.0)


@given(st.recursive(st.none() | st.booleans() | st.floats() | st.text(max_size=5) | st.integers(),
                    lambda children: st.lists(children, max_size=3)
                    | st.dictionaries(st.text(max_size=8), children, max_size=3), max_leaves=10))
def test_loader_fuzz_raises_only_config_error(data):
    with contextlib.suppress(ConfigError):  # any other exception type fails the test
        plant_params_from(data if isinstance(data, dict) else {"guide": data})


@given(section=st.sampled_from(list(section_classes())), value=st.sampled_from([math.nan, math.inf, -1e30, "x"]))
def test_every_numeric_key_rejects_nonsense(section, value):
    cls = section_classes()[section]
    for f in dataclasses.fields(cls):
        if isinstance(f.default, bool) or not isinstance(f.default, (int, float)):
            continue
        if value == -1e30 and f.metadata.get("low") is None:
            continue
        with pytest.raises(ConfigError, match=f"{section}.{f.name}"):
            PlantParams.from_mapping({section: {f.name: value}})


def test_a_plant_file_naming_a_preset_is_read_onto_that_preset(tmp_path):
    from ddhls_gym.physics.presets import plant_preset

    path = tmp_path / "per_mille.toml"
    path.write_text('preset = "v3"\n[drive]\ntorque_interface = "per_mille"\n')
    params = load_plant_params(path, base=plant_preset("v2"))
    assert params == plant_preset("v3").replace(**{"drive.torque_interface": "per_mille"})
    for text, match in (('preset = "v9"\n', "v9"), ("preset = 3\n", "preset = 3")):
        path.write_text(text)
        with pytest.raises(ConfigError, match=match):
            load_plant_params(path)


def test_every_example_plant_file_loads():
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    files = [*sorted((root / "docs" / "examples").glob("*.toml")), root / "ddhls_gym" / "data" / "unseen_plant.toml"]
    assert len(files) >= 8
    for path in files:
        load_plant_params(path)
