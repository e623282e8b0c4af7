"""Named plant presets: the plant each environment version runs by default.

- ``"v1"``: :class:`~ddhls_gym.physics.params.PlantParams` defaults, the rigid drive train without
  computation delay (the plant of ``DDHLS-v1``).
- ``"v2"``: ``ddhls_gym/data/plant_v2.toml`` on those defaults, every optional mechanism on at its
  documented value (compliant drive train, one period of computation delay, screw growth, motors of
  the compensated class with their bearings and current loop, dwell-time stiction, capillary flow
  and the supply chiller; ``docs/physics.md``). The plant of ``DDHLS-v2``.

A user's plant (a TOML path or a mapping) is read *onto* a preset: absent keys keep the preset's
values, so ``plant={"guide": {"coulomb": 9.0}}`` on ``DDHLS-v2`` changes the guide of the v2 plant.
"""

from __future__ import annotations

from functools import cache
from importlib import resources
from pathlib import Path

from ddhls_gym.errors import ConfigError
from ddhls_gym.physics.config import load_plant_params
from ddhls_gym.physics.params import PlantParams

__all__ = ["PLANT_PRESETS", "plant_preset", "preset_path"]

#: Preset name -> its TOML file in the package data (None: the parameter defaults).
PLANT_PRESETS: dict[str, str | None] = {"v1": None, "v2": "plant_v2.toml"}


def preset_path(name: str) -> Path | None:
    """The TOML file of preset ``name`` (None for ``"v1"``, the defaults)."""
    if name not in PLANT_PRESETS:
        raise ConfigError(f"plant preset {name!r}: one of {sorted(PLANT_PRESETS)}")
    file = PLANT_PRESETS[name]
    if file is None:
        return None
    return Path(str(resources.files("ddhls_gym") / "data" / file))


@cache
def plant_preset(name: str) -> PlantParams:
    """The parameters of preset ``name`` (immutable; cached)."""
    path = preset_path(name)
    return PlantParams() if path is None else load_plant_params(path)
