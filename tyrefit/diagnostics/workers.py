"""Corners in parallel: one process per corner where the system can fork, one thread of BLAS in each.

Discovery of one corner is a few seconds of small linear algebra and CasADi calls, most of it in
Python; threads would take turns on the interpreter lock.  :func:`map_corners` runs each corner in a
forked worker process instead, so the telemetry, the fitted model and any term a user loaded from a
file are the parent's, never pickled; only the results travel back.  Where ``fork`` is not a start
method (Windows) or not safe by default (macOS), the corners run one after the other.

OpenBLAS starts a thread per core for every matrix product, and discovery's matrices are small: with
two processes on two cores, that only oversubscribes the cores.  Every corner runs with BLAS limited
to one thread (``threadpoolctl``), serial or not.
"""

from __future__ import annotations

import multiprocessing
import os
import sys
from concurrent.futures import ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from typing import Callable, Sequence, TypeVar

from threadpoolctl import threadpool_limits

from ..exceptions import TyrefitError

__all__ = ["default_workers", "map_corners"]

T = TypeVar("T")

#: the job of each running pool, by key: a forked worker finds its callable here (copied with the parent)
_JOBS: dict[int, Callable[[str], object]] = {}


def can_fork() -> bool:
    """Whether corners can run in forked processes here (Linux: fork is the default and safe)."""
    return sys.platform.startswith("linux") and "fork" in multiprocessing.get_all_start_methods()


def default_workers(n_corners: int) -> int:
    """As many workers as corners, at most one per core the process may use."""
    try:
        cores = len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not Linux
        cores = os.cpu_count() or 1
    return max(1, min(n_corners, cores))


def _run(key: int, corner: str):
    with threadpool_limits(limits=1, user_api="blas"):
        return _JOBS[key](corner)


def map_corners(fn: Callable[[str], T], corners: Sequence[str], workers: int) -> dict[str, T]:
    """``{corner: fn(corner)}``, ``workers`` corners at a time in forked processes (1: here, in turn).

    An error of ``fn`` in a worker is raised here as it was raised there.  When a worker dies (killed,
    out of memory), the corners it did not return are run here, in turn.
    """
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise TyrefitError(f"workers {workers!r}: give a whole number of at least 1")
    corners = list(corners)
    n = min(workers, len(corners))
    done: dict[str, T] = {}
    if n > 1 and can_fork():
        key = id(fn)
        _JOBS[key] = fn
        try:
            with ProcessPoolExecutor(n, mp_context=multiprocessing.get_context("fork")) as pool:
                futures = {c: pool.submit(_run, key, c) for c in corners}
                for c, fut in futures.items():
                    try:
                        done[c] = fut.result()
                    except BrokenProcessPool:
                        break
        finally:
            _JOBS.pop(key, None)
    with threadpool_limits(limits=1, user_api="blas"):
        for c in corners:
            if c not in done:
                done[c] = fn(c)
    return {c: done[c] for c in corners}
