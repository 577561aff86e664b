"""The race model: car + fitted thermal model + wear + grip, as one smooth function of distance.

States (per node, SI units and degC), in this order::

    v [m/s], t [s], T_tread FL..RR [degC], T_carcass FL..RR [degC], w FL..RR [mm]

(the wear states are left out when wear is switched off).  Control: the total
longitudinal tyre force ``F`` [N] (> 0 drive, < 0 brake).  The independent
variable is the distance ``s`` along the race line [m]; every time derivative
is divided by the speed::

    dv/ds = (F - drag(v)) / (m v)
    dt/ds = 1 / v
    dT/ds = rhs_thermal(T, inputs(v, F, kappa), p_corner, c_corner)[:2] / v
    dw/ds = wear_rate(T_tread, Q_frict) / v

``rhs_thermal`` is the thermal model of the parameter file (``pf.model()``):
the same terms, effects and fitted parameters the fitter used.  Sensor states
a model may carry are fed the tread temperature and their derivatives are
ignored (they only shape what a sensor reports).  Its inputs are built from
:class:`~tyrefit.race.vehicle.SmoothCar` (loads, forces, slips, wheel speeds),
the ambient and track temperatures of the race, the distance into the lap
(``distance``), the race time (``time``) and the lap number (``lap``); a model
term needing any other channel (e.g. ``brake_temp``) cannot be used in the
optimiser and raises :class:`RaceError`.

Path constraints (``h <= 0``): the share of each wheel's friction circle
minus 1 (the circle radius is ``grip(T_tread, w) mu(Fz) Fz``) and the power
``F v / P - 1``.

Node parameters ``q`` (known at every node, not optimised): curvature [1/m],
distance into the lap [m], lap number, and the factor on the wear rate (a
parameter, so that one compiled problem serves every wear scale).

Scaling: the optimiser works on ``x / X_SCALE`` and ``F / F_SCALE`` (all of
order 1) and on ``d(x/X_SCALE)/ds`` per metre.
"""

from __future__ import annotations

import math
import os
import tempfile
import warnings
from functools import cached_property
from pathlib import Path

import casadi as ca
import numpy as np

from ..exceptions import TyrefitWarning
from ..io.schema import CORNERS
from ..model.grip import Compound
from ..params import ParamsFile
from ..synth.vehicle import Car
from .errors import RaceError
from .vehicle import SmoothCar

__all__ = ["RaceModel", "F_SCALE"]

F_SCALE = 1.0e4  # N
V_SCALE = 50.0  # m/s
T_SCALE = 100.0  # degC
TIME_SCALE = 100.0  # s
W_SCALE = 1.0  # mm

#: inputs of a thermal model the race model can supply (per node or per wheel)
SUPPLIED_INPUTS = ("speed", "wheel_vx", "fx", "fy", "fz", "slip_angle", "slip_ratio",
                   "ambient_temp", "track_temp", "distance", "time", "lap")


class RaceModel:
    """Smooth race dynamics for one compound, from a parameter file and a car.

    ``wear=False`` drops the wear states and evaluates the grip at the peak of
    the compound's wear curve (the paper's "no wear" case).
    """

    def __init__(self, pf: ParamsFile, compound: Compound, *, car: Car | None = None, wear: bool = True,
                 ambient_temp: float = 25.0, track_temp: float = 35.0, wear_scale: float = 1.0) -> None:
        self.pf = pf
        self.compound = compound
        #: total factor on the wear rate (the compound's own ``wear_scale`` times this); it enters
        #: the problem as a node parameter, so changing it does not rebuild the compiled problem
        self.wear_scale = float(wear_scale) * compound.wear.wear_scale
        self._unit_wear = compound.wear.scaled(1.0)
        self._jit: dict = {}
        self.car = car if car is not None else Car()
        self.smooth_car = SmoothCar(self.car)
        self.wear = bool(wear)
        self.ambient_temp = float(ambient_temp)
        self.track_temp = float(track_temp)
        self.built = pf.build()
        missing = [c for c in CORNERS if c not in pf.corners]
        if missing:
            raise RaceError(f"{pf.path}: the race needs parameters for all four corners; "
                            f"missing {', '.join(missing)} (fit them, or copy a neighbour's block)")
        for c in CORNERS:
            params = pf.parameters(c)
            for par in (params[n] for n in params):
                lo, hi = par.bounds
                if not (math.isfinite(par.value) and lo <= par.value <= hi):
                    raise RaceError(f"{pf.path}: corners.{c}.parameters.{par.name} = {par.value:g} is outside its "
                                    f"bounds [{lo:g}, {hi:g}] {par.unit}; the race needs parameters a fit can give")
        unknown = [n for n in self.built.input_names if n not in SUPPLIED_INPUTS]
        if unknown:
            raise RaceError(f"{pf.path}: the thermal model uses input(s) {unknown} that the race optimiser "
                            f"cannot compute (it supplies {', '.join(SUPPLIED_INPUTS)})")
        if "friction" not in self.built.term_names:
            raise RaceError(f"{pf.path}: the thermal model has no 'friction' term; the wear model needs Q_frict")
        self.friction_index = self.built.term_names.index("friction")
        self.params = {c: self.built.param_vector(pf.parameters(c)) for c in CORNERS}
        self.constants = {c: self.built.constants(c) for c in CORNERS}

    # ------------------------------------------------------------------ layout
    @property
    def state_names(self) -> list[str]:
        names = ["v", "t"] + [f"tread_{c}" for c in CORNERS] + [f"carcass_{c}" for c in CORNERS]
        if self.wear:
            names += [f"wear_{c}" for c in CORNERS]
        return names

    @property
    def nx(self) -> int:
        return len(self.state_names)

    @cached_property
    def x_scale(self) -> np.ndarray:
        s = [V_SCALE, TIME_SCALE] + [T_SCALE] * 8 + ([W_SCALE] * 4 if self.wear else [])
        return np.array(s, dtype=float)

    def index(self, name: str) -> int:
        return self.state_names.index(name)

    # ------------------------------------------------------------------ symbolic
    def _expressions(self, x, F, q):
        """Unscaled: state x (nx), force F, node params q -> (dx/ds, h, extras dict)."""
        v, t = x[0], x[1]
        tread = [x[2 + i] for i in range(4)]
        carc = [x[6 + i] for i in range(4)]
        wear = [x[10 + i] for i in range(4)] if self.wear else [None] * 4
        kappa, dist, lap, wear_scale = q[0], q[1], q[2], q[3]
        g = self.compound.grip
        grip = [g.factor(tread[i], wear[i]) if self.wear else g.peak * g.temperature_factor(tread[i])
                for i in range(4)]
        wh = self.smooth_car.wheels(v, F, kappa, grip)
        nxm = self.built.nx
        dtread, dcarc, dwear, qfr = [], [], [], []
        for i, c in enumerate(CORNERS):
            values = {"speed": v, "wheel_vx": wh["wheel_vx"][i], "fx": wh["fx"][i], "fy": wh["fy"][i],
                      "fz": wh["fz"][i], "slip_angle": wh["slip_angle"][i], "slip_ratio": wh["slip_ratio"][i],
                      "ambient_temp": self.ambient_temp, "track_temp": self.track_temp, "distance": dist,
                      "time": t, "lap": lap}
            u = ca.vertcat(*[values[n] for n in self.built.input_names])
            xm = ca.vertcat(tread[i], carc[i], *([tread[i]] * (nxm - 2)))
            xdot = self.built.rhs(xm, u, self.params[c], self.constants[c])
            dtread.append(xdot[0] / v)
            dcarc.append(xdot[1] / v)
            q_frict = self.built.flows(xm, u, self.params[c], self.constants[c])[self.friction_index]
            qfr.append(q_frict)
            if self.wear:
                dwear.append(wear_scale * self._unit_wear.rate(tread[i], q_frict) / v)
        drag = self.smooth_car.drag(v)
        dv = (F - drag) / (self.car.mass * v)
        dxds = ca.vertcat(dv, 1.0 / v, *dtread, *dcarc, *dwear)
        h = ca.vertcat(*[s - 1.0 for s in wh["share"]], F * v / self.car.power - 1.0)
        extras = {"grip": grip, "q_frict": qfr, **wh}
        return dxds, h, extras

    @cached_property
    def node_function(self) -> ca.Function:
        """Scaled node function ``(xs, us, q) -> (dxs/ds, h)``, SX."""
        xs = ca.SX.sym("xs", self.nx)
        us = ca.SX.sym("us")
        q = ca.SX.sym("q", 4)
        dx, h, _ = self._expressions(xs * ca.DM(self.x_scale), us * F_SCALE, q)
        return ca.Function("node", [xs, us, q], [dx / ca.DM(self.x_scale), h], ["xs", "us", "q"], ["fs", "h"])

    def compiled_node_function(self, opt_level: str = "-O1", *, second_derivatives: bool = False) -> ca.Function:
        """The node function, compiled, for large problems where compiling the whole NLP would take
        long (see :mod:`.compiled`).

        Without ``second_derivatives`` (the convexified Hessian needs none, see :mod:`.hessian`):
        the node function and its Jacobian as one C library, cached on disk under a fingerprint of
        the serialised node function and loaded as a CasADi ``external`` (CasADi derives the NLP's
        constraint Jacobian from ``jac_node``).  About 1 s of gcc once per model, 0.3 s to load
        afterwards, against 3-6 s of just-in-time compiling on every run.  With
        ``second_derivatives`` (the exact Hessian): compiled just in time, its derivatives too when
        CasADi asks for them (their C code is about 7x larger: 15 s of gcc).  Falls back to the
        CasADi virtual machine, with a warning, when the compiler fails."""
        key = ("node", opt_level, second_derivatives)
        if key in self._jit:
            return self._jit[key]
        f = self.node_function
        if second_derivatives:
            xs, us, q = ca.SX.sym("xs", self.nx), ca.SX.sym("us"), ca.SX.sym("q", 4)
            fs, h = f(xs, us, q)
            self._jit[key] = ca.Function("node_jit", [xs, us, q], [fs, h], ["xs", "us", "q"], ["fs", "h"],
                                         {"jit": True, "compiler": "shell",
                                          "jit_options": {"flags": [opt_level], "verbose": False,
                                                          # scratch files in the temp folder, not the cwd
                                                          "directory": tempfile.gettempdir() + os.sep}})
            return self._jit[key]
        from ..model.compile import find_compiler
        from .compiled import _FLAGS, _cached_library

        def write(tmp: Path) -> Path:
            gen = ca.CodeGenerator("race_node.c", {"with_header": False})
            gen.add(f)
            gen.add(f.jacobian())  # "jac_node": what ca.external looks for
            gen.generate(str(tmp) + os.sep)
            return tmp / "race_node.c"

        cc = find_compiler()
        target, err = (None, "no C compiler found") if cc is None else _cached_library(
            write, "race_node", cc, [opt_level, *_FLAGS], key="node+jac " + f.serialize())
        if target is None:
            warnings.warn(f"compiling the race model's node function failed, using the CasADi VM instead: {err}",
                          TyrefitWarning, stacklevel=2)
            self._jit[key] = f
        else:
            self._jit[key] = ca.external(f.name(), str(target))
        return self._jit[key]

    def node_hessian(self, opt_level: str | None = "-O1", threads: int = 1):
        """``(kernel, S)``: the node blocks of the Lagrangian's Hessian and their variables
        (:func:`tyrefit.race.hessian.node_hessian_function`), evaluated by a cached compiled loop
        (``opt_level=None``: in the CasADi virtual machine; see :class:`tyrefit.race.hessian.NodeBlocks`)."""
        key = ("hess", opt_level, threads)
        if key not in self._jit:
            from .hessian import NodeBlocks, node_hessian_function

            f, S = node_hessian_function(self)
            nh = self.path_function.size1_out(0)
            self._jit[key] = (NodeBlocks(f, S, self.nx, nh, opt_level=opt_level, threads=threads), S)
        return self._jit[key]

    @cached_property
    def path_function(self) -> ca.Function:
        """Scaled ``(xs, us, q) -> h`` only (for the extra check between nodes)."""
        xs = ca.SX.sym("xs", self.nx)
        us = ca.SX.sym("us")
        q = ca.SX.sym("q", 4)
        _, h, _ = self._expressions(xs * ca.DM(self.x_scale), us * F_SCALE, q)
        return ca.Function("path", [xs, us, q], [h], ["xs", "us", "q"], ["h"])

    @cached_property
    def diagnostics_function(self) -> ca.Function:
        """Unscaled ``(x, F, q) -> per-wheel quantities`` (rows: fz, fx, fy, slip_angle, slip_ratio,
        wheel_vx, share, grip, q_frict; 4 columns each, stacked) and dx/ds."""
        x = ca.SX.sym("x", self.nx)
        F = ca.SX.sym("F")
        q = ca.SX.sym("q", 4)
        dx, h, ex = self._expressions(x, F, q)
        rows = [ca.vertcat(*ex[k]) for k in self.diagnostic_names]
        return ca.Function("diag", [x, F, q], [ca.vertcat(*rows), dx])

    diagnostic_names = ("fz", "fx", "fy", "slip_angle", "slip_ratio", "wheel_vx", "share", "grip", "q_frict")
