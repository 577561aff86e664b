"""Compile the NLP's functions to C once and cache the shared library on disk.

(Races of several laps -- and laps of more than ``IpoptSettings.node_jit_above``
nodes -- compile only the node function and its Jacobian instead, into a library
cached the same way (:meth:`RaceModel.compiled_node_function`): the whole NLP's C
source grows with the number of nodes, about 15 kB per node for its sparsity
patterns (gcc needs about 85 s for 15 laps at 5 m, against about 1 s for the node
function and its Jacobian, once per model), and every number of laps would be
compiled anew.)

IPOPT spends nearly all its time evaluating the constraint Jacobian and the
Hessian of the Lagrangian; in the CasADi virtual machine that is about 0.3 ms
per node and iteration.  :func:`nlp_solver` generates C code for all NLP
functions (``solver.generate_dependencies``), compiles it with the system C
compiler and loads it back into ``nlpsol`` -- 10-30x faster.  The node
function is mapped over the nodes, so the code is the node function's
derivatives and a loop: its size does not grow with the number of laps.

The library is cached under ``$TYREFIT_CACHE`` (default ``~/.cache/tyrefit``,
the same folder as the thermal model's kernels), keyed by a hash of the
generated source, so a problem of the same model, compound and size compiles
once per machine.  Without a C compiler the problem is solved in the virtual
machine (slower; a warning says so).
"""

from __future__ import annotations

import hashlib
import os
import subprocess
import tempfile
import warnings
from pathlib import Path

import casadi as ca

from ..exceptions import TyrefitWarning
from ..model.compile import cache_dir, find_compiler

__all__ = ["nlp_solver"]

_FLAGS = ["-fPIC", "-shared"]


def _cached_library(write_source, stem: str, cc: str, flags: list[str], key: str | None = None) -> tuple[Path | None, str]:
    """Compile the C file that ``write_source(folder) -> path`` writes into the cache, keyed by a
    hash of its text -- or of ``key``, a cheaper fingerprint of everything the source depends on
    (then the source is not even generated when the library exists); returns ``(library, "")``,
    or ``(None, compiler errors)``."""
    folder = cache_dir()
    folder.mkdir(parents=True, exist_ok=True)
    tag = ca.__version__ + cc + " ".join(flags)
    if key is not None:
        target = folder / f"tyrefit_{stem}_k{hashlib.sha256((key + tag).encode()).hexdigest()[:20]}.so"
        if target.exists():
            return target, ""
    with tempfile.TemporaryDirectory(prefix="tyrefit-race-", dir=folder) as tmp:
        c_file = write_source(Path(tmp))
        if key is None:
            target = folder / f"tyrefit_{stem}_{hashlib.sha256((c_file.read_text() + tag).encode()).hexdigest()[:20]}.so"
        if not target.exists():
            so_tmp = Path(tmp, f"{stem}.so")
            proc = subprocess.run([cc, *flags, "-o", str(so_tmp), str(c_file), "-lm"], capture_output=True, text=True)
            if proc.returncode != 0:
                return None, proc.stderr.strip()[:300] or f"{cc} exited with status {proc.returncode}"
            os.replace(so_tmp, target)  # atomic: a concurrent run sees the whole library or none
    return target, ""


def nlp_solver(nlp: dict, opts: dict, *, compile: bool = True, opt_level: str = "-O1",
               key: str | None = None) -> tuple[ca.Function, bool]:
    """An IPOPT ``nlpsol`` for ``nlp`` (x, p, f, g), compiled when a C compiler is available.

    ``opt_level``: the compiler's optimisation flag; ``-O0`` compiles about 4x faster
    and runs about 1.3x slower than ``-O1`` (the test suite uses it).  ``key``: a fingerprint
    of everything the NLP's expressions depend on; with it a cached library is found without
    generating the C source (about 1.5 s for a lap at 5 m).
    Returns ``(solver, compiled)``.
    """
    flags = [opt_level, *_FLAGS]
    cc = find_compiler() if compile else None
    if cc is None:
        if compile:
            warnings.warn("no C compiler found: the race problem is evaluated in the CasADi virtual machine, "
                          "about 10-30x slower; install gcc or clang", TyrefitWarning, stacklevel=3)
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

    target, err = _cached_library(write, "race", cc, flags, key)
    if target is None:
        warnings.warn(f"compiling the race problem with {cc} failed, using the CasADi VM instead: {err}",
                      TyrefitWarning, stacklevel=3)
        return ca.nlpsol("race", "ipopt", nlp, opts), False
    return ca.nlpsol("race", "ipopt", str(target), opts), True
