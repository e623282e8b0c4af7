"""The JSON Schema of ``compare``'s ``results.json`` (shipped as ``ddhls_gym/data/results.schema.json``).

Results from other machines, other libraries or models trained elsewhere can be checked against it before they
are collected (``validate_results``). Validation needs the ``jsonschema`` package (a development dependency);
the schema itself is plain JSON Schema 2020-12 that any validator reads.
"""

from __future__ import annotations

import json
from importlib import resources
from typing import Any

from ddhls_gym.errors import ConfigError

__all__ = ["load_results_schema", "validate_results"]


def load_results_schema() -> dict[str, Any]:
    """The schema, as a mapping."""
    return json.loads((resources.files("ddhls_gym") / "data" / "results.schema.json").read_text(encoding="utf-8"))


def validate_results(data: Any, what: str = "results.json") -> None:
    """Check ``data`` (a parsed ``results.json``) against the schema.

    Raises
    ------
    ConfigError
        ``data`` does not validate (the message names the failing path), or ``jsonschema`` is not installed.
    """
    try:
        import jsonschema
    except ImportError:  # pragma: no cover - a development dependency
        raise ConfigError("validating results needs the jsonschema package: pip install jsonschema") from None
    validator = jsonschema.Draft202012Validator(load_results_schema())
    error = jsonschema.exceptions.best_match(validator.iter_errors(data))
    if error is not None:
        path = "/".join(str(p) for p in error.absolute_path) or "(top level)"
        raise ConfigError(f"{what}: {path}: {error.message}")
