"""One step of the model from a given state, with its Jacobians: what a recursive filter needs per sample.

:meth:`tyrefit.model.simulator.Simulator.step` integrates one interval with the fit's own RK4
step (inputs linear between the two samples, the exact sensor updates), so a filter predicts
exactly what the fit simulates.  Alongside the new state it returns

* ``dx_dx`` and ``dx_dp``: the Jacobians of the *discrete* step with respect to the state and
  the parameters (not the continuous ``state_jacobian``: over a 50 ms step of a tread with a
  2 s time constant they differ by a few per cent, which a filter's covariance would inherit);
* ``y``, ``dy_dx`` and ``dy_dp``: the sensor output at the new state and the second sample's
  inputs, with its Jacobians.

The function is generated once per built model and compiled to C through
:func:`tyrefit.codegen.cached_library`, like the simulation loops of :mod:`.compile`; a C
wrapper evaluates step and output in one call with work arrays on its stack, so a call from
Python costs a few microseconds.  Without a compiler the CasADi virtual machine evaluates the
same functions.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import casadi as ca
import numpy as np

from .. import codegen
from ..codegen import DOUBLES

if TYPE_CHECKING:  # pragma: no cover
    from .model import BuiltModel

__all__ = ["Step", "StepKernel", "step_kernel"]


@dataclass(frozen=True)
class Step:
    """One step's result (arrays are copies)."""

    x1: np.ndarray       #: (nx,) the state after the step
    dx_dx: np.ndarray    #: (nx, nx) d x1 / d x
    dx_dp: np.ndarray    #: (nx, np) d x1 / d p
    y: float             #: the sensor output at x1 and the step's second inputs [degC]
    dy_dx: np.ndarray    #: (nx,)
    dy_dp: np.ndarray    #: (np,)


def _functions(model: "BuiltModel") -> tuple[ca.Function, ca.Function]:
    s = model._sym
    x, p, c = s["x"], s["p"], s["c"]
    u0 = ca.SX.sym("u0", model.nu)
    u1 = ca.SX.sym("u1", model.nu)
    dt = ca.SX.sym("dt")
    x1 = model.step(x, u0, u1, p, c, dt)
    jac = ca.Function("tf_live_step", [x, u0, u1, p, c, dt],
                      [x1, ca.densify(ca.jacobian(x1, x)), ca.densify(ca.jacobian(x1, p))])
    y = model.output(x, u1, p, c)
    out = ca.Function("tf_live_output", [x, u1, p, c],
                      [y, ca.densify(ca.jacobian(y, x)), ca.densify(ca.jacobian(y, p))])
    return jac, out


_WRAPPER = r"""
/* in = [x, u0, u1, p, c, dt], out = [x1, A, B, y, H, Hp] (Jacobians column-major): the step from x over dt
   (inputs linear u0 -> u1), then the output at the new state and u1 */
int tf_live(const double* in, double* out) {
  const casadi_real* arg[TF_SZ_ARG]; casadi_real* res[TF_SZ_RES]; casadi_int iw[TF_SZ_IW]; casadi_real w[TF_SZ_W];
  int flag;
  arg[0] = in; arg[1] = in + TF_NX; arg[2] = in + TF_NX + TF_NU; arg[3] = in + TF_NX + 2 * TF_NU;
  arg[4] = arg[3] + TF_NP; arg[5] = arg[4] + TF_NC;
  res[0] = out; res[1] = out + TF_NX; res[2] = res[1] + TF_NX * TF_NX;
  flag = tf_live_step(arg, res, iw, w, 0);
  arg[0] = out; arg[1] = in + TF_NX + TF_NU; arg[2] = in + TF_NX + 2 * TF_NU; arg[3] = arg[2] + TF_NP;
  res[0] = res[2] + TF_NX * TF_NP; res[1] = res[0] + 1; res[2] = res[1] + TF_NX;
  return flag | tf_live_output(arg, res, iw, w, 0);
}
"""


def _layout(model: "BuiltModel") -> tuple[list[int], list[int]]:
    """Sizes of the blocks of the input and output buffers of ``tf_live``."""
    nx, nu, npar, nc = model.nx, model.nu, model.np, len(model.constant_names)
    return [nx, nu, nu, npar, nc, 1], [nx, nx * nx, nx * npar, 1, nx, npar]


def _source(jac: ca.Function, out: ca.Function, model: "BuiltModel", directory: Path) -> Path:
    cg = ca.CodeGenerator("tyrefit_live.c", {"with_header": False, "casadi_real": "double",
                                              "casadi_int": "long long int"})
    cg.add(jac)
    cg.add(out)
    cg.generate(str(directory) + os.sep)
    sizes = {k: max(getattr(jac, k)(), getattr(out, k)(), 1) for k in ("sz_arg", "sz_res", "sz_iw", "sz_w")}
    sizes.update(nx=model.nx, nu=model.nu, np=model.np, nc=len(model.constant_names))
    defines = "".join(f"#define TF_{k.upper()} {v}\n" for k, v in sizes.items())
    path = directory / "tyrefit_live.c"
    path.write_text(path.read_text() + "\n" + defines + _WRAPPER)
    return path


class StepKernel:
    """Step and output of one built model with Jacobians, evaluated into preallocated arrays.

    :meth:`__call__` returns views of arrays that the next call overwrites (copy what you keep);
    :meth:`tyrefit.model.simulator.Simulator.step` returns copies.  The arguments are copied into
    one buffer and the results come back in another, so a call crosses into C once.
    """

    def __init__(self, model: "BuiltModel") -> None:
        self.model = model
        self._jac, self._out = _functions(model)
        ins, outs = _layout(model)
        self._in = np.zeros(sum(ins))
        self._res = np.zeros(sum(outs))
        self._in_views = np.split(self._in, np.cumsum(ins)[:-1])
        x1, A, B, y, H, Hp = np.split(self._res, np.cumsum(outs)[:-1])
        nx, npar = model.nx, model.np
        self._views = (x1, A.reshape(nx, nx, order="F"), B.reshape(nx, npar, order="F"), y, H, Hp)
        self.lib = None
        cc = codegen.find_compiler() if model._compile_request is not False else None
        if cc is not None:
            lib = codegen.cached_library("live", lambda d: _source(self._jac, self._out, model, d), cc,
                                         ["-O3", "-fPIC", "-shared"], what=f"the live step with {cc}")
            if lib.path is not None:
                self.lib = codegen.load_library(lib.path, tf_live=[DOUBLES] * 2)
                self._ptrs = (codegen.pointer(self._in), codegen.pointer(self._res))

    @property
    def compiled(self) -> bool:
        return self.lib is not None

    def __call__(self, x: np.ndarray, u0: np.ndarray, u1: np.ndarray, p: np.ndarray, c: np.ndarray,
                 dt: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, float, np.ndarray, np.ndarray]:
        """``(x1, dx_dx, dx_dp, y, dy_dx, dy_dp)`` for one step of ``dt`` seconds."""
        vx, vu0, vu1, vp, vc, vdt = self._in_views
        vx[:] = x
        vu0[:] = u0
        vu1[:] = u1
        vp[:] = p
        vc[:] = c
        vdt[0] = dt
        x1, A, B, y, H, Hp = self._views
        if self.lib is not None:
            if self.lib.tf_live(*self._ptrs):
                raise RuntimeError("compiled live step reported an evaluation error")
        else:
            r1, rA, rB = self._jac(vx, vu0, vu1, vp, vc, dt)
            x1[:] = np.asarray(r1).ravel()
            A[:] = np.asarray(rA)
            B[:] = np.asarray(rB)
            ry, rH, rHp = self._out(x1, vu1, vp, vc)
            y[0] = float(ry)
            H[:] = np.asarray(rH).ravel()
            Hp[:] = np.asarray(rHp).ravel()
        return x1, A, B, float(y[0]), H, Hp


_KERNELS: dict[int, StepKernel] = {}


def step_kernel(model: "BuiltModel") -> StepKernel:
    """The model's step kernel, generated and compiled once per built model."""
    key = id(model)
    if key not in _KERNELS or _KERNELS[key].model is not model:
        _KERNELS[key] = StepKernel(model)
    return _KERNELS[key]
