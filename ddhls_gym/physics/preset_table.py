"""The named plant presets and their TOML files in the package data (no loading: see ``presets``)."""

from __future__ import annotations

from importlib import resources
from pathlib import Path

from ddhls_gym.errors import ConfigError

__all__ = ["PLANT_PRESETS", "preset_path"]

#: Preset name -> its TOML file in the package data (None: the parameter defaults).
PLANT_PRESETS: dict[str, str | None] = {"v1": None, "v2": "plant_v2.toml", "v3": "plant_v3.toml"}


def preset_path(name: str) -> Path | None:
    """The TOML file of preset ``name`` (None for ``"v1"``, the defaults)."""
    if not isinstance(name, str) or name not in PLANT_PRESETS:
        raise ConfigError(f"plant preset {name!r}: one of {sorted(PLANT_PRESETS)}")
    file = PLANT_PRESETS[name]
    if file is None:
        return None
    return Path(str(resources.files("ddhls_gym") / "data" / file))
