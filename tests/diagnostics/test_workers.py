"""Corners in worker processes (tyrefit.diagnostics.workers): same results, errors carried, dead workers survived."""

from __future__ import annotations

import os

import pytest

from tyrefit.diagnostics.workers import can_fork, map_corners
from tyrefit.exceptions import TyrefitError

CORNERS = ["FL", "FR", "RL", "RR"]
needs_fork = pytest.mark.skipif(not can_fork(), reason="corners run in turn where fork is not available")


def _blas_threads() -> int:
    from threadpoolctl import threadpool_info

    return max((d["num_threads"] for d in threadpool_info() if d["user_api"] == "blas"), default=1)


@needs_fork
def test_corners_run_in_other_processes_and_come_back_in_order():
    parent = os.getpid()
    scale = {"FL": 1.0, "FR": 2.0, "RL": 3.0, "RR": 4.0}
    out = map_corners(lambda c: (c, os.getpid(), scale[c] * 10.0, _blas_threads()), CORNERS, workers=2)
    assert list(out) == CORNERS
    assert [v[0] for v in out.values()] == CORNERS
    assert [v[2] for v in out.values()] == [10.0, 20.0, 30.0, 40.0]
    pids = {v[1] for v in out.values()}
    assert parent not in pids and 1 <= len(pids) <= 2
    assert all(v[3] == 1 for v in out.values())


def test_one_worker_runs_here_with_one_blas_thread():
    out = map_corners(lambda c: (os.getpid(), _blas_threads()), CORNERS, workers=1)
    assert {v for v in out.values()} == {(os.getpid(), 1)}


@needs_fork
def test_an_error_in_a_worker_is_raised_as_it_was():
    def fn(c: str) -> str:
        if c == "RL":
            raise TyrefitError(f"corner {c}: no tread samples")
        return c

    with pytest.raises(TyrefitError, match=r"^corner RL: no tread samples$"):
        map_corners(fn, CORNERS, workers=2)


@needs_fork
def test_corners_of_a_dead_worker_are_run_here():
    parent = os.getpid()

    def fn(c: str) -> tuple[str, bool]:
        if c == "FR" and os.getpid() != parent:
            os._exit(3)
        return c, os.getpid() == parent

    out = map_corners(fn, CORNERS, workers=2)
    assert list(out) == CORNERS
    assert out["FR"] == ("FR", True)


@pytest.mark.parametrize("bad", [0, -1, 1.5, True, "2"])
def test_workers_must_be_a_whole_number(bad):
    with pytest.raises(TyrefitError, match=r"^workers .*: give a whole number of at least 1$"):
        map_corners(lambda c: c, CORNERS, workers=bad)
