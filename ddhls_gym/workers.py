"""Worker processes that stop with the run, and signals that stop a run cleanly.

- :func:`map_in_workers` runs jobs in a process pool whose workers die with their parent, even when the
  parent is killed with SIGKILL (Linux ``PR_SET_PDEATHSIG``), ignore SIGINT (a Ctrl-C reaches the whole
  process group; the parent alone decides), and are terminated when the parent stops for any reason.
- :func:`stop_on_signals` turns SIGTERM into the same :class:`Interrupted` (a ``KeyboardInterrupt``) as
  SIGINT, so every ``finally`` and every staging-directory cleanup runs; a second SIGINT or SIGTERM exits
  at once.

Outputs stay whole through either stop because every writer builds its files beside their targets
(:mod:`ddhls_gym.atomic`).
"""

from __future__ import annotations

import contextlib
import ctypes
import multiprocessing
import os
import signal
import sys
from collections.abc import Callable, Iterable, Iterator
from typing import Any, TypeVar

__all__ = ["Interrupted", "map_in_workers", "stop_on_signals"]

T = TypeVar("T")
R = TypeVar("R")

_PR_SET_PDEATHSIG = 1


class Interrupted(KeyboardInterrupt):
    """The run was stopped by SIGINT or SIGTERM (``signum``)."""

    def __init__(self, signum: int) -> None:
        super().__init__(signal.Signals(signum).name)
        self.signum = signum


def _init_worker(parent: int) -> None:
    """In each worker: die with the parent, leave SIGINT to it, take SIGTERM's default (exit)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    if sys.platform.startswith("linux"):
        with contextlib.suppress(OSError, AttributeError):
            ctypes.CDLL(None, use_errno=True).prctl(_PR_SET_PDEATHSIG, signal.SIGKILL)
    if os.getppid() != parent:  # the parent died before the request above took effect
        os._exit(1)


def map_in_workers(fn: Callable[[T], R], jobs: Iterable[T], workers: int,
                   progress: Callable[[Iterator[R]], Iterator[R]] | None = None) -> list[R]:
    """``[fn(job) for job in jobs]`` in ``workers`` processes (in order), or in this process for ``workers <= 1``.

    ``progress`` wraps the result iterator (for example ``functools.partial(tqdm, total=n)``). On any
    exception here (an interrupt included) the workers are terminated before it propagates.
    """
    jobs = list(jobs)
    wrap = progress or (lambda it: it)
    if workers <= 1 or len(jobs) <= 1:
        return list(wrap(fn(j) for j in jobs))
    with multiprocessing.Pool(min(workers, len(jobs)), initializer=_init_worker, initargs=(os.getpid(),)) as pool:
        try:
            out = list(wrap(pool.imap(fn, jobs)))
        except BaseException:
            pool.terminate()
            raise
        pool.close()
        pool.join()
    return out


@contextlib.contextmanager
def stop_on_signals() -> Iterator[None]:
    """Within the block, SIGINT and SIGTERM raise :class:`Interrupted`; a second one exits at once (128 + signum).

    Only in the main thread (elsewhere the block runs unchanged). The previous handlers are restored.
    """
    import threading

    if threading.current_thread() is not threading.main_thread():
        yield
        return
    state = {"stopping": False}

    def handler(signum: int, frame: Any) -> None:
        del frame
        if state["stopping"]:
            os._exit(128 + signum)
        state["stopping"] = True
        raise Interrupted(signum)

    previous = {s: signal.signal(s, handler) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for s, h in previous.items():
            signal.signal(s, h)
