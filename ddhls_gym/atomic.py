"""Outputs that are never half-written: every file goes to a temporary name beside its target, then is renamed.

A reader sees the previous complete file or the new complete one, never a truncated or interleaved one:
``os.replace`` within one directory is atomic on POSIX and on Windows. A multi-file output (a model
directory, a comparison folder) is built in a temporary directory beside its target and swapped in whole
(:func:`replace_directory`); the previous complete version is removed only after the new one is in place.

Every writer of the package (JSON, Markdown, TOML, NPZ, PNG, model directories) goes through this module.
"""

from __future__ import annotations

import contextlib
import ctypes
import errno
import json
import os
import shutil
import sys
import tempfile
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import IO, Any

__all__ = ["atomic_open", "replace_directory", "save_figure", "staging_directory", "write_bytes", "write_json",
           "write_text", "write_with"]

_STAGING_PREFIX = ".partial-"


def _umask() -> int:
    """The process's file-mode creation mask (read by setting it and putting it back)."""
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


@contextlib.contextmanager
def atomic_open(path: str | Path, mode: str = "w", encoding: str | None = "utf-8") -> Iterator[IO[Any]]:
    """Open a temporary file beside ``path``; on a clean exit, flush, fsync and rename it onto ``path``.

    On an exception (a ``KeyboardInterrupt`` included) the temporary file is removed and ``path`` keeps its
    previous content.

    Parameters
    ----------
    path : path
        The target; its directory must exist.
    mode : {"w", "wb"}
        Text or binary.
    encoding : str, optional
        Text encoding (ignored in binary mode).
    """
    if mode not in ("w", "wb"):
        raise ValueError(f"mode {mode!r}: atomic_open writes ('w' or 'wb')")
    target = Path(path)
    if not target.parent.is_dir():
        raise FileNotFoundError(errno.ENOENT, "no such directory to write into", str(target.parent))
    if target.is_dir():
        raise IsADirectoryError(errno.EISDIR, "a directory, not a file", str(target))
    fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=target.parent)
    try:
        with os.fdopen(fd, mode, encoding=None if "b" in mode else encoding) as fh:
            yield fh
            fh.flush()
            os.fsync(fh.fileno())
        os.chmod(tmp, 0o666 & ~_umask())  # what open() would have given (mkstemp makes 0600)
        os.replace(tmp, target)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise


def write_text(path: str | Path, text: str) -> None:
    """Write ``text`` (UTF-8) to ``path`` atomically."""
    with atomic_open(path, "w") as fh:
        fh.write(text)


def write_bytes(path: str | Path, data: bytes) -> None:
    """Write ``data`` to ``path`` atomically."""
    with atomic_open(path, "wb") as fh:
        fh.write(data)


def write_json(path: str | Path, obj: Any, indent: int = 2) -> None:
    """Write ``obj`` as JSON (with a final newline) to ``path`` atomically."""
    write_text(path, json.dumps(obj, indent=indent) + "\n")


def write_with(path: str | Path, writer: Callable[[IO[bytes]], None]) -> None:
    """Call ``writer`` on a binary file object and move what it wrote onto ``path`` atomically.

    For library writers that take a file object: ``np.savez``, ``fig.savefig`` (pass ``format=``, the
    temporary name has no suffix to guess it from), ``torch.save``.
    """
    with atomic_open(path, "wb") as fh:
        writer(fh)


def save_figure(fig: Any, path: str | Path, **savefig_kwargs: Any) -> None:
    """``fig.savefig(path, **savefig_kwargs)`` atomically, the format taken from the suffix (PNG without one)."""
    fmt = Path(path).suffix.lstrip(".").lower() or "png"
    write_with(path, lambda fh: fig.savefig(fh, format=fmt, **savefig_kwargs))


@contextlib.contextmanager
def staging_directory(target: str | Path) -> Iterator[Path]:
    """A fresh temporary directory beside ``target`` to build a multi-file output in; removed on failure.

    Hand it to :func:`replace_directory` to put it in place; a staging directory left over by a killed
    process starts with ``.partial-`` and is never taken for a result.
    """
    target = Path(target)
    target.parent.mkdir(parents=True, exist_ok=True)
    staging = Path(tempfile.mkdtemp(prefix=f"{_STAGING_PREFIX}{target.name}.", dir=target.parent))
    os.chmod(staging, 0o777 & ~_umask())  # what mkdir() would have given (mkdtemp makes 0700)
    try:
        yield staging
    except BaseException:
        shutil.rmtree(staging, ignore_errors=True)
        raise
    if staging.exists():  # not moved into place by the caller
        shutil.rmtree(staging, ignore_errors=True)


def _exchange(a: Path, b: Path) -> bool:
    """Swap two existing paths in one atomic step (Linux ``renameat2(RENAME_EXCHANGE)``); False where unsupported."""
    if not sys.platform.startswith("linux"):
        return False
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        renameat2 = libc.renameat2
    except (OSError, AttributeError):
        return False
    at_fdcwd, rename_exchange = -100, 2
    renameat2.argtypes = [ctypes.c_int, ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p, ctypes.c_uint]
    if renameat2(at_fdcwd, os.fsencode(a), at_fdcwd, os.fsencode(b), rename_exchange) == 0:
        return True
    err = ctypes.get_errno()
    if err in (errno.ENOSYS, errno.EINVAL, errno.ENOTSUP):  # kernel or file system without the flag
        return False
    raise OSError(err, os.strerror(err), str(b))


def replace_directory(staging: str | Path, target: str | Path) -> None:
    """Swap the complete directory (or file) ``staging`` in for ``target`` (which may exist), then remove the old one.

    A file is renamed onto ``target`` in one atomic step (``os.replace``).

    On Linux the two are exchanged in one atomic step, so ``target`` always names a complete version.
    Elsewhere the previous ``target`` is renamed aside first (to a ``.partial-`` name, kept until the new
    one is in place), so a kill between the two renames leaves both complete versions on disk.
    """
    staging, target = Path(staging), Path(target)
    if not target.exists() or not staging.is_dir():
        os.replace(staging, target)
        return
    if _exchange(staging, target):
        shutil.rmtree(staging, ignore_errors=True)  # now holds the previous version
        return
    old = Path(tempfile.mkdtemp(prefix=f"{_STAGING_PREFIX}{target.name}.old.", dir=target.parent))
    os.rmdir(old)
    os.replace(target, old)
    try:
        os.replace(staging, target)
    except BaseException:
        os.replace(old, target)
        raise
    shutil.rmtree(old, ignore_errors=True)
