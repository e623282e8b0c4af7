"""ACRFIM: identification from measured signals only, accuracy, output formats, bad inputs.

The default run identifies the default plant with the quick plan (a few seconds) and checks it with
looser-but-meaningful tolerances; the acceptance accuracy on the default and two perturbed plants and
the AACA comparison are ``slow``.
"""

import dataclasses
import json
import math

import numpy as np
import pytest

from ddhls_gym.baselines.aaca import AACAController
from ddhls_gym.baselines.acrfim import (
    Condition,
    IdentificationResult,
    MachineData,
    Readings,
    SimulatedRig,
    identify,
    run_identification,
)
from ddhls_gym.baselines.acrfim.plants import perturbed_plants, scaled_params
from ddhls_gym.errors import ConfigError
from ddhls_gym.physics import PlantParams, dump_plant_params, load_plant_params


class _Poison:
    """Stands in for the plant's parameter list: any use raises."""

    def __getattr__(self, name):
        raise AssertionError(f"identification read the plant's parameters ({name})")

    def __getitem__(self, item):
        raise AssertionError("identification read the plant's parameters")

    def __iter__(self):
        raise AssertionError("identification read the plant's parameters")

    def __len__(self):
        raise AssertionError("identification read the plant's parameters")


def _poison_plant(plant):
    plant.params_list = _Poison()


class _SealedRig:
    """Forwards only the measurement interface (dt, start, step); everything else raises."""

    def __init__(self, rig):
        object.__setattr__(self, "_rig", rig)

    @property
    def dt(self):
        return object.__getattribute__(self, "_rig").dt

    def start(self, conditions, noise_keys):
        object.__getattribute__(self, "_rig").start(conditions, noise_keys)

    def step(self, commands, table_force_n):
        out = object.__getattribute__(self, "_rig").step(commands, table_force_n)
        assert type(out) is Readings
        return out

    def __getattr__(self, name):
        raise AssertionError(f"identification used rig.{name}, outside the measurement interface")


@pytest.fixture(scope="module")
def quick_result():
    return identify(PlantParams(), seed=0, quick=True)


def _errors(result, category):
    rel = result.relative_errors()
    return {n: rel[n] for n, e in result.estimates.items() if e.category == category}


def test_quick_identification_of_the_default_plant(quick_result):
    """Quick plan, default sensor noise: static and viscous within 5 %, dynamic within 25 %, factors 15 %."""
    for cat, tol in (("static", 0.05), ("viscous", 0.05), ("dynamic", 0.25), ("factor", 0.15), ("inertia", 0.25)):
        errs = _errors(quick_result, cat)
        assert errs, cat
        bad = {n: round(100 * e, 2) for n, e in errs.items() if abs(e) > tol}
        assert not bad, (cat, bad)
    for e in quick_result.estimates.values():
        assert math.isfinite(e.std) and e.std >= 0
    # the uncertainty is meaningful: the screw bearings' Coulomb level is known to better than 1 %
    est = quick_result.estimates["screw_bearings.coulomb"]
    assert 0 < est.std < 0.01 * est.estimate


def test_uses_only_measured_signals(quick_result):
    """Same estimates through a sealed rig whose plants' parameter attributes raise on any access."""
    params = PlantParams()
    rig = _SealedRig(SimulatedRig(params, plant_hook=_poison_plant))
    sealed = run_identification(rig, MachineData.from_params(params), seed=0, quick=True)
    assert sealed.truth is None
    for name, est in quick_result.estimates.items():
        assert sealed.estimates[name].estimate == est.estimate, name


def test_machine_data_carries_no_friction_values():
    """MachineData from a plant with very different friction is identical: nothing identified leaks in."""
    other = perturbed_plants()["perturbed-up"]
    assert MachineData.from_params(other) == MachineData.from_params(PlantParams())
    fields = {f.name for f in dataclasses.fields(MachineData)}
    assert not any(k in f for f in fields for k in ("coulomb", "static", "sigma", "stribeck_velocity", "viscosity"))
    assert {f.name for f in dataclasses.fields(Readings)} == {
        "encoder_screw_rad", "encoder_nut_rad", "grating_m", "temp_thread_film_c", "temp_nut_bearings_c",
        "torque_screw_n_m", "torque_nut_n_m"}


def test_json_round_trip_and_fields(quick_result, tmp_path):
    data = quick_result.to_json_dict()
    names = [r["name"] for r in data["parameters"]]
    for name in ("guide.coulomb", "nut_bearings.c_ref", "oil.viscosity_temperature_coefficient"):
        assert name in names
    for row in data["parameters"]:
        assert set(row) >= {"name", "true", "estimate", "relative_error", "std"}
        assert row["relative_error"] == pytest.approx((row["estimate"] - row["true"]) / row["true"])
    path = tmp_path / "acrfim.json"
    quick_result.write_json(path)
    again = IdentificationResult.from_json_dict(json.loads(path.read_text()))
    assert again.to_json_dict()["parameters"] == json.loads(json.dumps(data))["parameters"]
    assert again.to_plant_params() == quick_result.to_plant_params()


def test_plant_params_toml_round_trip_and_aaca_reads_it(quick_result, tmp_path):
    base = PlantParams()
    ident = quick_result.to_plant_params(base)
    assert ident.guide.coulomb == quick_result.value("guide.coulomb")
    assert ident.screw_bearings.sigma0 == quick_result.value("screw_bearings.sigma0")
    c = ident.viscous_coefficients()
    assert c["thread_film"] == pytest.approx(quick_result.value("thread_film.c_ref"), rel=1e-12)
    assert c["nut_bearings"] == pytest.approx(quick_result.value("nut_bearings.c_ref"), rel=1e-12)
    assert ident.oil.viscosity_temperature_coefficient == quick_result.value("oil.viscosity_temperature_coefficient")
    assert ident.sensors == base.sensors and ident.transmission.lead_m == base.transmission.lead_m
    path = tmp_path / "identified.toml"
    dump_plant_params(ident, path)
    loaded = load_plant_params(path)
    assert loaded == ident
    ctrl = AACAController(params=loaded, drive_mode="dual")
    np.testing.assert_allclose(ctrl.c_nom, [c["thread_film"], c["nut_bearings"]])
    assert ctrl.guide.theta_nom[0] == loaded.guide.sigma0


def test_plot_writes_a_png(quick_result, tmp_path):
    path = tmp_path / "stribeck.png"
    quick_result.plot(path)
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_bad_inputs_raise_clear_errors(quick_result):
    with pytest.raises(ConfigError, match="PlantParams"):
        identify("plant.toml")  # type: ignore[arg-type]
    with pytest.raises(ConfigError, match="seed"):
        run_identification(SimulatedRig(PlantParams()), MachineData.from_params(PlantParams()), seed=-1)
    with pytest.raises(ConfigError, match="MachineData"):
        run_identification(SimulatedRig(PlantParams()), PlantParams())  # type: ignore[arg-type]
    with pytest.raises(ConfigError, match="PlantParams"):
        SimulatedRig({"guide": {}})  # type: ignore[arg-type]
    with pytest.raises(ConfigError, match="start"):
        SimulatedRig(PlantParams()).step(np.zeros((1, 2)), np.zeros(1))
    with pytest.raises(ConfigError, match="noise key"):
        SimulatedRig(PlantParams()).start([Condition()], [])
    with pytest.raises(ConfigError, match="room_c"):
        Condition(room_c=float("nan"))
    with pytest.raises(ConfigError, match="payload_n"):
        Condition(payload_n=-1.0)
    with pytest.raises(ConfigError, match="unknown identified parameter"):
        quick_result.value("guide.colomb")
    with pytest.raises(ConfigError, match="malformed"):
        IdentificationResult.from_json_dict({"parameters": [{"name": "guide.coulomb"}]})
    with pytest.raises(ConfigError, match="base"):
        quick_result.to_plant_params({"guide": {}})  # type: ignore[arg-type]
    with pytest.raises(ConfigError, match="measurement data"):
        IdentificationResult.from_json_dict(quick_result.to_json_dict()).plot("x.png")


def test_scaled_params_moves_every_friction_value_aaca_reads():
    base = PlantParams()
    off = scaled_params(base, 1.3)
    assert off.guide.sigma0 == pytest.approx(1.3 * base.guide.sigma0)
    assert off.nut_rolling.stribeck_velocity == pytest.approx(1.3 * base.nut_rolling.stribeck_velocity)
    for key in ("thread_film", "nut_bearings"):
        assert off.viscous_coefficients()[key] == pytest.approx(1.3 * base.viscous_coefficients()[key])


# ---------------------------------------------------------------------------------------------- slow
@pytest.mark.slow
@pytest.mark.parametrize("plant", ["default", "perturbed-up", "perturbed-down"])
def test_acceptance_accuracy_full_plan(plant):
    """Issue #5: static and viscous within 5 %, dynamic (σ0, σ1) within 25 %, default sensor noise."""
    result = identify(perturbed_plants()[plant], seed=0)
    for cat, tol in (("static", 0.05), ("viscous", 0.05), ("dynamic", 0.25)):
        bad = {n: round(100 * e, 2) for n, e in _errors(result, cat).items() if abs(e) > tol}
        assert not bad, (plant, cat, bad)


@pytest.mark.slow
def test_aaca_from_acrfim_parameters_is_close_to_aaca_from_the_true_ones():
    """Issue #5: within 10 % of AACA started from the true parameters on the low-speed suite."""
    from ddhls_gym.studies.acrfim_study import aaca_comparison

    true = PlantParams()
    ident = identify(true, seed=0).to_plant_params(true)
    out = aaca_comparison({"true": true, "acrfim": ident}, suite="low-speed")
    assert out["acrfim"]["rms_error_nm"] <= 1.10 * out["true"]["rms_error_nm"]
