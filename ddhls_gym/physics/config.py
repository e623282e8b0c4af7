"""Plant TOML files: strict loading (unknown keys and bad values name the key) and dumping."""

from __future__ import annotations

import sys
from collections.abc import Mapping
from functools import cache
from pathlib import Path
from typing import Any

from ddhls_gym.atomic import write_text
from ddhls_gym.errors import ConfigError
from ddhls_gym.physics.params import PlantParams
from ddhls_gym.physics.preset_table import preset_path

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

__all__ = ["dump_plant_params", "load_plant_params", "plant_params_from", "preset_params"]


def load_plant_params(path: str | Path, *, base: PlantParams | None = None) -> PlantParams:
    """Read a plant TOML file: one table per component, SI keys; absent keys keep ``base`` values.

    The file is UTF-8 text; a leading byte-order mark is skipped. A top-level ``preset = "v3"`` (a name of
    :data:`~ddhls_gym.physics.presets.PLANT_PRESETS`) reads the file onto that preset instead of ``base``.

    Raises
    ------
    ConfigError
        Unreadable file, TOML syntax error, unknown section or key, wrong type,
        non-finite, out-of-range or inconsistent value. The message names the
        file and the dotted key.
    """
    try:
        path = Path(path)
    except TypeError as exc:
        raise ConfigError(f"plant: expected a TOML path, got {type(path).__name__}") from exc
    try:
        text = path.read_text(encoding="utf-8-sig")  # a byte-order mark (some Windows editors write one) is skipped
    except OSError as exc:
        raise ConfigError(f"{path}: cannot read plant file ({exc.strerror or exc})") from exc
    except UnicodeDecodeError as exc:
        raise ConfigError(f"{path}: cannot read plant file (not UTF-8 text: {exc.reason} at byte "
                          f"{exc.start})") from exc
    except ValueError as exc:  # e.g. a NUL character in the path
        raise ConfigError(f"{path!r}: cannot read plant file ({exc})") from exc
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{path}: TOML syntax error: {exc}") from exc
    except (ValueError, RecursionError) as exc:  # e.g. an integer of more digits than Python converts
        raise ConfigError(f"{path}: unreadable TOML value: {exc}") from exc
    try:
        if "preset" in data:  # the file is read onto a named preset instead of ``base``
            data = dict(data)
            name = data.pop("preset")
            if not isinstance(name, str):
                raise ConfigError(f"preset = {name!r}: must be a preset name (a string)")
            base = preset_params(name)
        return PlantParams.from_mapping(data, base=base)
    except ConfigError as exc:
        raise ConfigError(f"{path}: {exc}") from exc


@cache
def preset_params(name: str) -> PlantParams:
    """The parameters of the named preset (``ddhls_gym.physics.preset_table``; immutable, cached)."""
    path = preset_path(name)
    return PlantParams() if path is None else load_plant_params(path)


def plant_params_from(spec: PlantParams | Mapping[str, Any] | str | Path | None, *,
                      base: PlantParams | None = None) -> PlantParams:
    """Parameters from ``None``, a `PlantParams`, a nested mapping or a TOML path.

    ``None`` gives ``base`` (the defaults when ``base`` is None); a mapping or a file is read onto
    ``base`` (absent keys keep its values); a `PlantParams` is taken as it is.
    """
    if spec is None:
        return PlantParams() if base is None else base
    if isinstance(spec, PlantParams):
        return spec
    if isinstance(spec, Mapping):
        return PlantParams.from_mapping(spec, base=base)
    if isinstance(spec, (str, Path)):
        return load_plant_params(spec, base=base)
    raise ConfigError(f"plant: expected a TOML path, a mapping or PlantParams, got {type(spec).__name__}")


def dump_plant_params(params: PlantParams, path: str | Path | None = None) -> str:
    """Write (and return) ``params`` as TOML; ``load_plant_params`` reads it back identically."""
    import tomli_w

    text = tomli_w.dumps(params.to_mapping())
    if path is not None:
        write_text(path, text)
    return text
