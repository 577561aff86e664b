"""The race NLP's functions compiled to C once and the shared library cached on disk.

IPOPT spends nearly all its time evaluating the constraint Jacobian and the Hessian of the
Lagrangian.  :func:`nlp_solver` generates C code for all NLP functions
(``solver.generate_dependencies``), compiles it into the cache of :mod:`tyrefit.codegen` and loads
it back into ``nlpsol``.  The node function is mapped over the nodes, so the code is the node
function's derivatives and a loop.  Races of several laps (and laps of more than
``IpoptSettings.node_jit_above`` nodes) compile only the node function and its Jacobian instead
(:meth:`RaceModel.compiled_node_function`), because the whole NLP's C source grows with the number
of nodes and every number of laps would be compiled anew.  What each costs and gains: docs/race.md
("Compiled code").  Without a C compiler the problem is solved in the virtual machine (a warning
says so).
"""

from __future__ import annotations

import os
from pathlib import Path

import casadi as ca

from .. import codegen

__all__ = ["nlp_solver"]

#: compiler flags after the optimisation level, for every compiled piece of the race problem
FLAGS = ["-fPIC", "-shared"]


def nlp_solver(nlp: dict, opts: dict, *, compile: bool = True, opt_level: str = "-O1",
               key: str | None = None) -> tuple[ca.Function, bool]:
    """An IPOPT ``nlpsol`` for ``nlp`` (x, p, f, g), compiled when a C compiler is available.

    ``opt_level``: the compiler's optimisation flag (the test suite uses ``-O0``, which compiles
    faster and runs slower).  ``key``: a fingerprint of everything the NLP's expressions depend on;
    with it a cached library is found without generating the C source.
    Returns ``(solver, compiled)``.
    """
    cc = codegen.find_compiler() if compile else None
    if cc is None:
        if compile:
            codegen.warn_no_compiler("the race problem is evaluated in the CasADi virtual machine, "
                                     "about 10-30x slower; install gcc or clang", stacklevel=3)
        return ca.nlpsol("race", "ipopt", nlp, opts), False
    plain = ca.nlpsol("race", "ipopt", nlp, {"ipopt.print_level": 0, "print_time": False, "ipopt.sb": "yes"})

    def write(tmp: Path) -> Path:
        cwd = os.getcwd()
        try:
            os.chdir(tmp)
            plain.generate_dependencies("race_nlp.c")
        finally:
            os.chdir(cwd)
        return tmp / "race_nlp.c"

    lib = codegen.cached_library("race", write, cc, [opt_level, *FLAGS], key=key,
                                 what=f"the race problem with {cc}", stacklevel=3)
    if lib.path is None:
        return ca.nlpsol("race", "ipopt", nlp, opts), False
    return ca.nlpsol("race", "ipopt", str(lib.path), opts), True
