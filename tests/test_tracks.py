"""Tracks: each names a registered base, allowed actions, a controller to beat and levels of existing suites;
models are placed on a track by their environment configuration alone."""

import pytest

from ddhls_gym.envs.residual.base import RESIDUAL_ACTIONS, base_controller_names
from ddhls_gym.errors import ConfigError
from ddhls_gym.physics.config import load_plant_params
from ddhls_gym.task.controllers import controller_names
from ddhls_gym.task.suites import suites_for
from ddhls_gym.task.tracks import LEVELS, TRACKS, get_level, get_track, track_of


@pytest.mark.parametrize("name", list(TRACKS))
def test_every_track_is_built_of_registered_parts(name):
    track = TRACKS[name]
    assert track.name == name
    assert track.base_controller in base_controller_names()
    assert track.judged_against in controller_names()
    assert set(track.residual_actions) <= set(RESIDUAL_ACTIONS)
    assert track.env_version == 3


def test_every_level_is_made_of_suites_of_the_tracks_environment():
    for level in LEVELS:
        assert set(level.suites) <= set(suites_for(3)), level.name
    (unseen,) = [lv for lv in LEVELS if lv.plant is not None]
    load_plant_params(unseen.plant_path())  # shipped with the package, and a valid plant file


@pytest.mark.parametrize(("env_id", "kwargs", "expected"), [
    ("ddhls_gym/DDHLSResidual-v3", {"base_controller": "aaca-cc-afc-ef"}, "on-strongest"),
    ("ddhls_gym/DDHLSResidual-v3", {"base_controller": "aaca-cc-afc-ef", "residual_action": "harmonic_phased"},
     "on-strongest"),
    ("ddhls_gym/DDHLSResidual-v3", {"residual_action": "harmonic_phased"}, "on-aaca"),
    ("ddhls_gym/DDHLSResidual-v3", {}, "on-aaca"),
    # AACA with its cogging law is AACA+CC: a base no track has
    ("ddhls_gym/DDHLSResidual-v3", {"aaca_gains": {"cogging_compensation": True}}, None),
    ("ddhls_gym/DDHLSResidual-v3", {"base_controller": "aaca-cc-afc-ef", "residual_action": "harmonic"}, None),
    ("ddhls_gym/DDHLSResidual-v3", {"bias_action": {}}, None),
    ("ddhls_gym/DDHLSResidual-v2", {}, None),
])
def test_a_model_is_placed_by_its_environment_configuration(env_id, kwargs, expected):
    assert track_of(env_id, kwargs) == expected


def test_unknown_names_are_refused_naming_the_known_ones():
    with pytest.raises(ConfigError, match=r"track = 'nope'.*on-strongest"):
        get_track("nope")
    with pytest.raises(ConfigError, match=r"level = 'hard'.*nominal"):
        get_level("hard")
