"""Which exceptions are a user's error (one line, status 2), and their one-line message."""

from __future__ import annotations

import importlib.util
import sys

from ddhls_gym.cli.arguments import one_line
from ddhls_gym.errors import DDHLSError

__all__ = ["describe_user_error", "toml_decode_error", "user_error_types"]


def toml_decode_error() -> type[Exception]:
    """The TOML parser's syntax-error class (``tomllib``, or ``tomli`` before Python 3.11)."""
    if sys.version_info >= (3, 11):
        import tomllib
    else:  # pragma: no cover
        import tomli as tomllib
    return tomllib.TOMLDecodeError


def user_error_types() -> tuple[type[BaseException], ...]:
    """The exception types that report a user error (bad input), not a bug in ddhls-gym."""
    types: list[type[BaseException]] = [DDHLSError, FileNotFoundError, FileExistsError, IsADirectoryError,
                                        NotADirectoryError, PermissionError, toml_decode_error()]
    if importlib.util.find_spec("yaml") is not None:
        import yaml

        types.append(yaml.YAMLError)
    return tuple(types)


def describe_user_error(exc: BaseException) -> str:
    """The one-line message of a user error: it names the file of a file-system or syntax error."""
    if isinstance(exc, OSError) and exc.filename is not None:
        target = f"{exc.filename} -> {exc.filename2}" if exc.filename2 is not None else str(exc.filename)
        return f"{target}: {exc.strerror or exc}"
    mark = getattr(exc, "problem_mark", None)  # a YAML syntax error
    if mark is not None:
        return (f"{mark.name}: YAML syntax error at line {mark.line + 1}, column {mark.column + 1}: "
                f"{one_line(getattr(exc, 'problem', None) or exc)}")
    if isinstance(exc, toml_decode_error()):
        return f"TOML syntax error: {one_line(str(exc))}"
    return one_line(str(exc)) or type(exc).__name__
