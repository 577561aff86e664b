"""Evaluate a CasADi function on numpy arrays straight into numpy arrays.

Discovery evaluates hundreds of features at every sample of the fit laps, a few million values per call.
Converting CasADi's ``DM`` result to numpy goes through a Python list of floats and costs more than the
evaluation itself; a function buffer (``Function.buffer``) writes the results into numpy memory instead.
Inputs are given as the function takes them (column-major, ``size1_in x size2_in``) or as a column that
every mapped copy shares; outputs must be dense (:func:`dense_function` makes them so).
"""

from __future__ import annotations

from typing import Sequence

import casadi as ca
import numpy as np

__all__ = ["call", "dense_function"]


def dense_function(name: str, inputs: Sequence[ca.SX], outputs: Sequence[ca.SX], n: int) -> ca.Function:
    """``Function(name, inputs, outputs)`` with dense outputs, mapped over ``n`` samples."""
    return ca.Function(name, list(inputs), [ca.densify(o) for o in outputs]).map(n)


def call(fn: ca.Function, *args: np.ndarray) -> list[np.ndarray]:
    """The outputs of ``fn`` at ``args``, each ``size1_out x size2_out`` (as ``np.asarray(fn(*args)[i])``).

    An argument with one column where ``fn`` takes more (the parameters of a mapped function) is
    repeated for every column."""
    buf, run = fn.buffer()
    held = []
    for i, a in enumerate(args):
        rows, cols = fn.size1_in(i), fn.size2_in(i)
        if rows * cols == 0:
            flat = np.zeros(0)
        else:
            a = np.asarray(a, dtype=float).reshape(rows, -1)
            if a.shape[1] != cols:
                a = np.broadcast_to(a, (rows, cols))
            flat = np.ascontiguousarray(a.T).ravel()
        held.append(flat)
        buf.set_arg(i, memoryview(flat))
    out = []
    for i in range(fn.n_out()):
        if not fn.sparsity_out(i).is_dense():
            raise ValueError(f"output {i} of {fn.name()} is sparse: build it with dense_function")
        res = np.empty(fn.size1_out(i) * fn.size2_out(i))
        buf.set_res(i, memoryview(res))
        out.append(res)
    run()
    return [res.reshape(fn.size2_out(i), fn.size1_out(i)).T for i, res in enumerate(out)]
