"""Fast simulation kernels: the model's RK4 step compiled to C, looped in C.

CasADi generates C code for the step and output functions (with and without
forward sensitivities).  A small driver loop is appended and the whole file is
compiled once with the system C compiler into a shared library, cached on disk
under ``$TYREFIT_CACHE`` (default ``~/.cache/tyrefit``) and keyed by a hash of
the generated source, so a model is compiled once per machine.  The library is
called through ctypes, which releases the GIL, so corners simulate in parallel
threads.

Without a C compiler (or with ``compile=False``) the same loops run in the
CasADi virtual machine through ``mapaccum``; this is slower, and a
:class:`~tyrefit.exceptions.TyrefitWarning` says so once.
"""

from __future__ import annotations

import ctypes
import hashlib
import os
import shutil
import subprocess
import tempfile
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import casadi as ca
import numpy as np

from ..exceptions import OutputError, TyrefitWarning

if TYPE_CHECKING:  # pragma: no cover
    from .model import BuiltModel

_DRIVER = r"""
#include <stdlib.h>
#include <string.h>

static int tf_alloc(casadi_int* n_arg, casadi_int* n_res, casadi_int* n_iw, casadi_int* n_w,
                    const casadi_real*** arg, casadi_real*** res, casadi_int** iw, casadi_real** w) {
  casadi_int a, r, i, ww;
  *n_arg = *n_res = *n_iw = *n_w = 0;
#define TF_MAX(fn) fn##_work(&a, &r, &i, &ww); if (a > *n_arg) *n_arg = a; if (r > *n_res) *n_res = r; \
  if (i > *n_iw) *n_iw = i; if (ww > *n_w) *n_w = ww;
  TF_MAX(tf_step) TF_MAX(tf_output) TF_MAX(tf_step_sens) TF_MAX(tf_output_sens)
  *arg = (const casadi_real**) malloc(sizeof(casadi_real*) * (*n_arg + 1));
  *res = (casadi_real**) malloc(sizeof(casadi_real*) * (*n_res + 1));
  *iw = (casadi_int*) malloc(sizeof(casadi_int) * (*n_iw + 1));
  *w = (casadi_real*) malloc(sizeof(casadi_real) * (*n_w + 1));
  return (*arg && *res && *iw && *w) ? 0 : 1;
}

/* Simulate N samples: X[N*NX] (X[0..NX) holds x0 on entry), Y[N]. */
int tf_sim(long long N, const double* U, const double* dt, const double* p, const double* c,
           double* X, double* Y) {
  casadi_int n_arg, n_res, n_iw, n_w; const casadi_real** arg; casadi_real** res; casadi_int* iw; casadi_real* w;
  long long k; int flag = 0;
  if (tf_alloc(&n_arg, &n_res, &n_iw, &n_w, &arg, &res, &iw, &w)) return 1;
  for (k = 0; k < N; ++k) {
    arg[0] = X + k * TF_NX; arg[1] = U + k * TF_NU; arg[2] = p; arg[3] = c; res[0] = Y + k;
    flag |= tf_output(arg, res, iw, w, 0);
    if (k + 1 < N) {
      arg[0] = X + k * TF_NX; arg[1] = U + k * TF_NU; arg[2] = U + (k + 1) * TF_NU; arg[3] = p; arg[4] = c;
      arg[5] = dt + k; res[0] = X + (k + 1) * TF_NX;
      flag |= tf_step(arg, res, iw, w, 0);
    }
  }
  free(arg); free(res); free(iw); free(w);
  return flag;
}

/* With forward sensitivities: S[N*NX*NT] (column-major NX x NT per sample; S[0] holds S0), DY[N*NT]. */
int tf_sim_sens(long long N, const double* U, const double* dt, const double* p, const double* c,
                double* X, double* S, double* Y, double* DY) {
  casadi_int n_arg, n_res, n_iw, n_w; const casadi_real** arg; casadi_real** res; casadi_int* iw; casadi_real* w;
  long long k; int flag = 0;
  if (tf_alloc(&n_arg, &n_res, &n_iw, &n_w, &arg, &res, &iw, &w)) return 1;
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
  free(arg); free(res); free(iw); free(w);
  return flag;
}
"""


def cache_dir() -> Path:
    """The folder of compiled libraries, created if needed (:class:`OutputError` if it cannot be)."""
    env = os.environ.get("TYREFIT_CACHE")
    root = Path(env or os.path.join(os.path.expanduser("~"), ".cache", "tyrefit"))
    what = f"TYREFIT_CACHE={env}" if env else f"the cache folder {root}"
    for folder in (root, root / "kernels"):
        if folder.exists() and not folder.is_dir():
            raise OutputError(f"{what}: {folder} is a file, not a folder; point TYREFIT_CACHE at a folder")
        try:
            folder.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise OutputError(f"{what}: {folder} cannot be created ({exc.strerror or exc}); "
                              "point TYREFIT_CACHE at a writable folder") from None
    if not os.access(root / "kernels", os.W_OK | os.X_OK):
        raise OutputError(f"{what}: {root / 'kernels'} is not writable; point TYREFIT_CACHE at a writable folder")
    return root / "kernels"


def find_compiler() -> str | None:
    for cc in (os.environ.get("CC"), "cc", "gcc", "clang"):
        if cc and shutil.which(cc):
            return shutil.which(cc)
    return None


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
            flag = self.lib.tf_sim(ctypes.c_longlong(N), _ptr(U), _ptr(dt), _ptr(p), _ptr(c), _ptr(X), _ptr(Y))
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
            flag = self.lib.tf_sim_sens(ctypes.c_longlong(N), _ptr(U), _ptr(dt), _ptr(p), _ptr(c),
                                        _ptr(X), _ptr(S), _ptr(Y), _ptr(DY))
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


def _ptr(a: np.ndarray):
    if not (a.flags["C_CONTIGUOUS"] and a.dtype == np.float64):
        raise ValueError("kernel arrays must be C-contiguous float64")
    return a.ctypes.data_as(ctypes.POINTER(ctypes.c_double))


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


def compiled_kernels(model: "BuiltModel", request: bool | None) -> Kernels:
    import time

    cc = find_compiler() if request is not False else None
    if cc is None:
        if request is True:
            from ..exceptions import ModelError

            raise ModelError("compile=True but no C compiler (cc, gcc or clang) was found on PATH; "
                             "install one or use compile=None to fall back to the CasADi VM")
        if request is None and not _WARNED["vm"]:
            _WARNED["vm"] = True
            warnings.warn("no C compiler found: tyrefit simulates in the CasADi virtual machine, "
                          "about 10-50x slower; install gcc or clang for speed", TyrefitWarning, stacklevel=3)
        return Kernels(model, compiled=False)
    with tempfile.TemporaryDirectory(prefix="tyrefit-gen-") as tmp:
        src = _generate_source(model, Path(tmp))
    flags = ["-O3", "-fPIC", "-shared"]
    key = hashlib.sha256((src + ca.__version__ + cc + " ".join(flags)).encode()).hexdigest()[:20]
    target = cache_dir() / f"tyrefit_{key}.so"
    t0 = time.perf_counter()
    seconds = 0.0
    if not target.exists():
        target.parent.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryDirectory(prefix="tyrefit-cc-", dir=target.parent) as tmp:
            c_file = Path(tmp) / "kernel.c"
            c_file.write_text(src)
            so_tmp = Path(tmp) / "kernel.so"
            proc = subprocess.run([cc, *flags, "-o", str(so_tmp), str(c_file), "-lm"],
                                  capture_output=True, text=True)
            if proc.returncode != 0:
                warnings.warn(f"compiling the model with {cc} failed, using the CasADi VM instead: "
                              f"{proc.stderr.strip()[:300]}", TyrefitWarning, stacklevel=3)
                return Kernels(model, compiled=False)
            os.replace(so_tmp, target)
        seconds = time.perf_counter() - t0
    lib = ctypes.CDLL(str(target))
    dp = ctypes.POINTER(ctypes.c_double)
    lib.tf_sim.argtypes = [ctypes.c_longlong, dp, dp, dp, dp, dp, dp]
    lib.tf_sim.restype = ctypes.c_int
    lib.tf_sim_sens.argtypes = [ctypes.c_longlong, dp, dp, dp, dp, dp, dp, dp, dp]
    lib.tf_sim_sens.restype = ctypes.c_int
    return Kernels(model, compiled=True, lib=lib, compile_seconds=seconds, library_path=str(target))
