"""Fast simulation kernels: the model's RK4 step compiled to C, looped in C.

CasADi generates C code for the step and output functions (with and without
forward sensitivities).  A small driver loop is appended and the whole file is
compiled once with the system C compiler into a shared library, cached on disk
under ``$TYREFIT_CACHE`` (default ``~/.cache/tyrefit``) and keyed by a hash of
the generated source, so a model is compiled once per machine (the compiler,
the cache and the loading are :mod:`tyrefit.codegen`'s).  The library is called
through ctypes, which releases the GIL, so corners simulate in parallel threads.

Without a C compiler (or with ``compile=False``) the same loops run in the
CasADi virtual machine through ``mapaccum``; this is slower, and a
:class:`~tyrefit.exceptions.TyrefitWarning` says so once.
"""

from __future__ import annotations

import ctypes
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import casadi as ca
import numpy as np

from .. import codegen
from ..codegen import DOUBLES, LONG, pointer
from ..exceptions import ModelError

if TYPE_CHECKING:  # pragma: no cover
    from .model import BuiltModel

#: the driver loops over the samples; ``tf_alloc``/``tf_free`` come from :func:`tyrefit.codegen.work_arrays_c`
_DRIVER = codegen.work_arrays_c("tf_step", "tf_output", "tf_step_sens", "tf_output_sens") + r"""
/* Simulate N samples: X[N*NX] (X[0..NX) holds x0 on entry), Y[N]. */
int tf_sim(long long N, const double* U, const double* dt, const double* p, const double* c,
           double* X, double* Y) {
  const casadi_real** arg; casadi_real** res; casadi_int* iw; casadi_real* w;
  long long k; int flag = 0;
  if (tf_alloc(&arg, &res, &iw, &w)) return 1;
  for (k = 0; k < N; ++k) {
    arg[0] = X + k * TF_NX; arg[1] = U + k * TF_NU; arg[2] = p; arg[3] = c; res[0] = Y + k;
    flag |= tf_output(arg, res, iw, w, 0);
    if (k + 1 < N) {
      arg[0] = X + k * TF_NX; arg[1] = U + k * TF_NU; arg[2] = U + (k + 1) * TF_NU; arg[3] = p; arg[4] = c;
      arg[5] = dt + k; res[0] = X + (k + 1) * TF_NX;
      flag |= tf_step(arg, res, iw, w, 0);
    }
  }
  tf_free(arg, res, iw, w);
  return flag;
}

/* With forward sensitivities: S[N*NX*NT] (column-major NX x NT per sample; S[0] holds S0), DY[N*NT]. */
int tf_sim_sens(long long N, const double* U, const double* dt, const double* p, const double* c,
                double* X, double* S, double* Y, double* DY) {
  const casadi_real** arg; casadi_real** res; casadi_int* iw; casadi_real* w;
  long long k; int flag = 0;
  if (tf_alloc(&arg, &res, &iw, &w)) return 1;
  for (k = 0; k < N; ++k) {
    arg[0] = X + k * TF_NX; arg[1] = S + k * TF_NX * TF_NT; arg[2] = U + k * TF_NU; arg[3] = p; arg[4] = c;
    res[0] = Y + k; res[1] = DY + k * TF_NT;
    flag |= tf_output_sens(arg, res, iw, w, 0);
    if (k + 1 < N) {
      arg[0] = X + k * TF_NX; arg[1] = S + k * TF_NX * TF_NT; arg[2] = U + k * TF_NU; arg[3] = U + (k + 1) * TF_NU;
      arg[4] = p; arg[5] = c; arg[6] = dt + k;
      res[0] = X + (k + 1) * TF_NX; res[1] = S + (k + 1) * TF_NX * TF_NT;
      flag |= tf_step_sens(arg, res, iw, w, 0);
    }
  }
  tf_free(arg, res, iw, w);
  return flag;
}
"""


@dataclass
class Kernels:
    """Simulation loops for one built model (compiled C or CasADi VM)."""

    model: "BuiltModel"
    compiled: bool
    lib: ctypes.CDLL | None = None
    compile_seconds: float = 0.0
    library_path: str = ""
    _vm: dict = field(default_factory=dict)

    # -- plain simulation
    def simulate(self, U: np.ndarray, dt: np.ndarray, p: np.ndarray, c: np.ndarray, x0: np.ndarray):
        """U: (N, nu) C-contiguous; dt: (N-1,); returns X (N, nx), Y (N,)."""
        m = self.model
        N = U.shape[0]
        X = np.zeros((N, m.nx))
        X[0] = x0
        Y = np.zeros(N)
        if self.compiled:
            flag = self.lib.tf_sim(LONG(N), pointer(U), pointer(dt), pointer(p), pointer(c), pointer(X), pointer(Y))
            if flag:
                raise RuntimeError("compiled simulation kernel reported an evaluation error")
            return X, Y
        if N > 1:
            F = self._vm_fn("sim", N)
            Xs = F(ca.DM(x0), U[:-1].T, U[1:].T, ca.DM(p), ca.DM(c), dt.reshape(1, -1))
            X[1:] = np.asarray(Xs).T
        G = self._vm_fn("out", N)
        Y[:] = np.asarray(G(X.T, U.T, ca.DM(p), ca.DM(c))).ravel()
        return X, Y

    # -- with forward sensitivities wrt theta = (p, x0)
    def simulate_sens(self, U, dt, p, c, x0, S0):
        """Also forward sensitivities; S0 (nx, ntheta) = dx0/dtheta.  Returns X, S (N, nx, nt), Y, DY (N, nt)."""
        m = self.model
        N = U.shape[0]
        nt = m.ntheta
        X = np.zeros((N, m.nx))
        X[0] = x0
        S = np.zeros((N, nt, m.nx))  # per sample: column-major NX x NT == row-major NT x NX
        S[0] = np.asarray(S0, dtype=float).reshape(m.nx, nt).T  # S0: (nx, ntheta)
        Y = np.zeros(N)
        DY = np.zeros((N, nt))
        if self.compiled:
            flag = self.lib.tf_sim_sens(LONG(N), pointer(U), pointer(dt), pointer(p), pointer(c),
                                        pointer(X), pointer(S), pointer(Y), pointer(DY))
            if flag:
                raise RuntimeError("compiled simulation kernel reported an evaluation error")
        else:
            if N > 1:
                F = self._vm_fn("sim_sens", N)
                Xs, Ss = F(ca.DM(x0), ca.DM(S[0].ravel()), U[:-1].T, U[1:].T, ca.DM(p), ca.DM(c), dt.reshape(1, -1))
                X[1:] = np.asarray(Xs).T
                S[1:] = np.asarray(Ss).T.reshape(N - 1, nt, m.nx)
            G = self._vm_fn("out_sens", N)
            y, dy = G(X.T, S.reshape(N, -1).T, U.T, ca.DM(p), ca.DM(c))
            Y[:] = np.asarray(y).ravel()
            DY[:] = np.asarray(dy).reshape(N, nt)
        # return S as (N, nx, nt)
        return X, np.ascontiguousarray(S.transpose(0, 2, 1)), Y, DY

    def _vm_fn(self, kind: str, N: int):
        key = (kind, N)
        if key not in self._vm:
            m = self.model
            if kind == "sim":
                self._vm[key] = m.step.mapaccum("sim", N - 1)
            elif kind == "sim_sens":
                self._vm[key] = m.step_sens.mapaccum("sim_sens", N - 1, 2)
            elif kind == "out":
                self._vm[key] = m.output.map(N)
            else:
                self._vm[key] = m.output_sens.map(N)
        return self._vm[key]


_WARNED = {"vm": False}


def _generate_source(model: "BuiltModel", directory: Path) -> str:
    fns = {
        "tf_step": model.step, "tf_output": model.output,
        "tf_step_sens": model.step_sens, "tf_output_sens": model.output_sens,
    }
    cg = ca.CodeGenerator("tyrefit_kernel.c", {"with_header": False, "casadi_real": "double",
                                                "casadi_int": "long long int"})
    for name, fn in fns.items():
        cg.add(_renamed(fn, name))
    cg.generate(str(directory) + os.sep)
    src = (directory / "tyrefit_kernel.c").read_text()
    defines = f"\n#define TF_NX {model.nx}\n#define TF_NU {model.nu}\n#define TF_NT {model.ntheta}\n"
    return src + defines + _DRIVER


def _renamed(fn: ca.Function, name: str) -> ca.Function:
    """The same SX function under another C name."""
    sx_in = fn.sx_in()
    return ca.Function(name, sx_in, fn.call(sx_in), fn.name_in(), fn.name_out())


#: compiler flags of the simulation kernels
_FLAGS = ["-O3", "-fPIC", "-shared"]


def compiled_kernels(model: "BuiltModel", request: bool | None) -> Kernels:
    """The model's kernels: compiled (``request`` True or None) when a C compiler is found, else in the
    CasADi VM -- with a warning once for ``None``, a :class:`ModelError` for ``True``."""
    cc = codegen.find_compiler() if request is not False else None
    if cc is None:
        if request is True:
            raise ModelError("compile=True but no C compiler (cc, gcc or clang) was found on PATH; "
                             "install one or use compile=None to fall back to the CasADi VM")
        if request is None and not _WARNED["vm"]:
            _WARNED["vm"] = True
            codegen.warn_no_compiler("tyrefit simulates in the CasADi virtual machine, about 10-50x slower; "
                                     "install gcc or clang for speed", stacklevel=3)
        return Kernels(model, compiled=False)

    def write(tmp: Path) -> Path:
        c_file = tmp / "tyrefit_kernel.c"
        c_file.write_text(_generate_source(model, tmp))
        return c_file

    lib = codegen.cached_library("", write, cc, _FLAGS, what=f"the model with {cc}", stacklevel=3)
    if lib.path is None:
        return Kernels(model, compiled=False)
    loaded = codegen.load_library(lib.path, tf_sim=[LONG] + [DOUBLES] * 6, tf_sim_sens=[LONG] + [DOUBLES] * 8)
    return Kernels(model, compiled=True, lib=loaded, compile_seconds=lib.seconds, library_path=str(lib.path))
