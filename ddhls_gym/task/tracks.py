"""The benchmark's tracks: what a learned controller is added to, what it may do, and where it is judged.

A track names one question (``docs/benchmark.md``, "Tracks"): its environment (the residual env of a plant
generation), the registered controller the residual is added to (its **base**), the actions the agent may take,
and the model-based controller it must beat. Every track is scored on the benchmark's one scale (0 = AACA,
1 = AACA's disturbance-free bound: ``ddhls_gym.studies.score``), so a track's headroom is 1 minus its base's score,
and a row of one track can be read against a row of another.

Each track has **levels** of rising difficulty, each a set of cases a model is judged on:

- ``nominal``: the headline suites (low-speed, reversal, thermal) on the plant generation's nominal plant;
- ``robust``: the ``robust`` suite's perturbed plants (friction, oil, motor classes, bearings, load), none of
  them a training draw;
- ``unseen``: the low-speed and reversal references on a plant in no suite (``ddhls_gym/data/unseen_plant.toml``).

A model belongs to a track when its environment configuration matches it (:func:`track_of`): the environment,
the base and whether the agent sets the bias speed, and its residual action being one the track allows. So a
model trained outside ``ddhls-gym train`` (in the safe model format) is placed by its metadata alone.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from importlib import resources
from typing import Any

from ddhls_gym.errors import ConfigError

__all__ = ["LEVELS", "TRACKS", "Level", "Track", "base_of", "get_level", "get_track", "level_names", "track_names",
           "track_of"]


@dataclass(frozen=True)
class Level:
    """A level of a track: the cases a model is judged on.

    Attributes
    ----------
    name : str
    suites : tuple of str
        The suites of the level's cases.
    plant : str or None
        A plant file of the package's data (``ddhls_gym/data``) the cases run on instead of the nominal plant.
    description : str
    """

    name: str
    suites: tuple[str, ...]
    plant: str | None
    description: str

    def plant_path(self) -> str | None:
        """The path of the level's plant file, or None for the nominal plant."""
        if self.plant is None:
            return None
        return str(resources.files("ddhls_gym") / "data" / self.plant)


#: The levels every track is judged at, easiest first.
LEVELS: tuple[Level, ...] = (
    Level("nominal", ("low-speed", "reversal", "thermal"), None,
          "the headline suites on the nominal plant"),
    Level("robust", ("robust",), None,
          "the robust suite's perturbed plants (none of them a training draw)"),
    Level("unseen", ("low-speed", "reversal"), "unseen_plant.toml",
          "the low-speed and reversal references on a plant in no suite"),
)


@dataclass(frozen=True)
class Track:
    """One track of the benchmark.

    Attributes
    ----------
    name : str
        The name ``--track`` takes.
    env_id : str
        The Gymnasium ID of the environment models of the track are trained and evaluated on.
    base_controller : str
        The registered controller the residual is added to (the residual env's ``base_controller``).
    residual_actions : tuple of str
        The residual actions the track allows (the residual env's ``residual_action``).
    bias_action : bool
        Whether the agent also sets the bias speed (the residual env's ``bias_action``).
    judged_against : str
        The registered model-based controller a model of the track must beat (paired, per case).
    description : str
    """

    name: str
    env_id: str
    base_controller: str
    residual_actions: tuple[str, ...]
    bias_action: bool
    judged_against: str
    description: str

    @property
    def env_version(self) -> int:
        """N of the track's ``DDHLSResidual-vN``."""
        return int(self.env_id.rsplit("-v", 1)[1])

    def matches(self, env_id: str, env_kwargs: Mapping[str, Any]) -> bool:
        """Whether a model of environment ``env_id`` with residual-env arguments ``env_kwargs`` belongs here."""
        return (env_id == self.env_id and base_of(env_kwargs) == self.base_controller
                and env_kwargs.get("residual_action", "torque") in self.residual_actions
                and (env_kwargs.get("bias_action") is not None) == self.bias_action)


def base_of(env_kwargs: Mapping[str, Any]) -> str:
    """The registered controller a residual env's arguments put under the residual.

    ``base_controller`` (AACA by default); AACA with its cogging law (``aaca_gains.cogging_compensation``) is the
    registered AACA+CC.
    """
    base = str(env_kwargs.get("base_controller", "aaca"))
    if base == "aaca" and (env_kwargs.get("aaca_gains") or {}).get("cogging_compensation"):
        return "aaca-cc"
    return base


#: The tracks, by name.
TRACKS: dict[str, Track] = {t.name: t for t in (
    Track("on-strongest", "ddhls_gym/DDHLSResidual-v3", "aaca-cc-afc-ef", ("torque", "harmonic_phased"), False,
          "aaca-cc-afc-ef",
          "a residual on the strongest model-based stack (AACA+CC+AFC, error-feedback rounding of the total "
          "command): the headroom is what that stack leaves"),
    Track("on-aaca", "ddhls_gym/DDHLSResidual-v3", "aaca", ("torque", "harmonic", "harmonic_phased"), False,
          "aaca-cc-afc-ef",
          "a residual on AACA, the paper's controller, with torque or harmonic actions"),
)}


def track_names() -> list[str]:
    """The names of the tracks."""
    return list(TRACKS)


def level_names() -> list[str]:
    """The names of the levels, easiest first."""
    return [level.name for level in LEVELS]


def get_track(name: Any) -> Track:
    """The track called ``name`` (``ConfigError`` naming the known ones otherwise)."""
    if not isinstance(name, str) or name not in TRACKS:
        raise ConfigError(f"track = {name!r}: expected one of {track_names()}")
    return TRACKS[name]


def get_level(name: Any) -> Level:
    """The level called ``name`` (``ConfigError`` naming the known ones otherwise)."""
    for level in LEVELS:
        if level.name == name:
            return level
    raise ConfigError(f"level = {name!r}: expected one of {level_names()}")


def track_of(env_id: str, env_kwargs: Mapping[str, Any]) -> str | None:
    """The name of the track a model of ``env_id`` with ``env_kwargs`` belongs to, or None for no track."""
    for track in TRACKS.values():
        if track.matches(env_id, env_kwargs):
            return track.name
    return None
