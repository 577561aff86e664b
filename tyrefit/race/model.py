"""The race model: car + fitted thermal model + wear + grip, as one smooth function of distance.

States (per node, SI units and degC), in the order of :class:`~tyrefit.race.layout.RaceLayout`::

    v [m/s], t [s], T_tread FL..RR [degC], T_carcass FL..RR [degC], w FL..RR [mm]

(the wear states are left out when wear is switched off).  Control: the total
longitudinal tyre force ``F`` [N] (> 0 drive, < 0 brake).  The independent
variable is the distance ``s`` along the race line [m]; every time derivative
is divided by the speed::

    dv/ds = (F - drag(v)) / (m v)
    dt/ds = 1 / v
    dT/ds = rhs_thermal(T, inputs(v, F, kappa), p_corner, c_corner)[:2] / v
    dw/ds = wear_rate(T_tread, Q_frict) / v

``rhs_thermal`` is the thermal model of the parameter file (``pf.model``):
the same terms, effects and fitted parameters the fitter used.  Sensor states
a model may carry are fed the tread temperature and their derivatives are
ignored (they only shape what a sensor reports).  Its inputs are built from
:class:`~tyrefit.race.vehicle.SmoothCar` (loads, forces, slips, wheel speeds),
the ambient and track temperatures of the race, the distance into the lap
(``distance``), the race time (``time``) and the lap number (``lap``); a model
term needing any other channel (e.g. ``brake_temp``) cannot be used in the
optimiser and raises :class:`RaceError`.

Path constraints ``h``: the declared :class:`~tyrefit.race.constraints.NodeConstraint` objects
(built in: the share of each wheel's friction circle minus 1, the circle radius being
``grip(T_tread, w) mu(Fz) Fz``, and the power ``F v / P - 1``, both ``<= 0``; a user's own are
added with ``RaceModel(..., constraints=...)``).

Node parameters ``q`` (known at every node, not optimised):
:data:`~tyrefit.race.layout.NODE_PARAMS`.

Scaling: the optimiser works on ``x / scale`` and ``F / F_SCALE`` (the scales of the layout's
blocks, all of order 1) and on ``d(x/scale)/ds`` per metre.
"""

from __future__ import annotations

import math
import os
import tempfile
from functools import cached_property
from pathlib import Path

import casadi as ca
import numpy as np

from .. import codegen
from ..io.schema import CORNERS
from ..fitting import FittedModel
from ..model.constants import DEFAULT_AMBIENT_C, DEFAULT_TRACK_C
from ..vehicle import Car
from .constraints import BUILTIN, NodeConstraint, NodeValues, path_bounds, stack_constraints
from .compiled import FLAGS
from .errors import RaceError
from .grip import Compound
from .layout import CONTROL, WHEEL_OUTPUTS, RaceLayout
from .car_choice import race_car
from .vehicle import SmoothCar

__all__ = ["RaceModel", "F_SCALE"]

F_SCALE = CONTROL.scale  # N

#: inputs of a thermal model the race model can supply (per node or per wheel)
SUPPLIED_INPUTS = ("speed", "wheel_vx", "fx", "fy", "fz", "slip_angle", "slip_ratio",
                   "ambient_temp", "track_temp", "distance", "time", "lap")


class RaceModel:
    """Smooth race dynamics for one compound, from a parameter file and a car.

    ``wear=False`` drops the wear states and evaluates the grip at the peak of
    the compound's wear curve (the paper's "no wear" case).  ``constraints``: node constraints
    added to the built-in ones (:mod:`tyrefit.race.constraints`).
    """

    def __init__(self, pf: FittedModel, compound: Compound, *, car: Car | None = None, wear: bool = True,
                 ambient_temp: float = DEFAULT_AMBIENT_C, track_temp: float = DEFAULT_TRACK_C, wear_scale: float = 1.0,
                 constraints: tuple[NodeConstraint, ...] = ()) -> None:
        self.pf = pf
        self.constraints = (*BUILTIN, *constraints)
        self.compound = compound
        #: total factor on the wear rate (the compound's own ``wear_scale`` times this); it enters
        #: the problem as a node parameter, so changing it does not rebuild the compiled problem
        self.wear_scale = float(wear_scale) * compound.wear.wear_scale
        self._unit_wear = compound.wear.scaled(1.0)
        self._jit: dict = {}
        self.car, self.car_info = race_car(pf, car, warn=False)
        self.smooth_car = SmoothCar(self.car)
        self.wear = bool(wear)
        self.layout = RaceLayout(self.wear)
        self.ambient_temp = float(ambient_temp)
        self.track_temp = float(track_temp)
        self.built = pf.build()
        missing = [c for c in CORNERS if c not in pf.corners]
        if missing:
            raise RaceError(f"{pf.source}: the race needs parameters for all four corners; "
                            f"missing {', '.join(missing)} (fit them, or copy a neighbour's block)")
        for c in CORNERS:
            params = pf.parameters(c)
            for par in (params[n] for n in params):
                lo, hi = par.bounds
                if not (math.isfinite(par.value) and lo <= par.value <= hi):
                    raise RaceError(f"{pf.source}: corners.{c}.parameters.{par.name} = {par.value:g} is outside its "
                                    f"bounds [{lo:g}, {hi:g}] {par.unit}; the race needs parameters a fit can give")
        unknown = [n for n in self.built.input_names if n not in SUPPLIED_INPUTS]
        if unknown:
            raise RaceError(f"{pf.source}: the thermal model uses input(s) {unknown} that the race optimiser "
                            f"cannot compute (it supplies {', '.join(SUPPLIED_INPUTS)})")
        if "friction" not in self.built.term_names:
            raise RaceError(f"{pf.source}: the thermal model has no 'friction' term; the wear model needs Q_frict")
        self.friction_index = self.built.term_names.index("friction")
        self.params = {c: self.built.param_vector(pf.parameters(c)) for c in CORNERS}
        self.constants = {c: self.built.constants(c) for c in CORNERS}

    # ------------------------------------------------------------------ layout
    @property
    def state_names(self) -> list[str]:
        return self.layout.state_names

    @property
    def nx(self) -> int:
        return self.layout.nx

    @property
    def x_scale(self) -> np.ndarray:
        return self.layout.x_scale

    def index(self, name: str) -> int:
        return self.layout.index(name)

    @property
    def nh(self) -> int:
        """Rows of the path constraints ``h`` at a node."""
        return sum(self._constraint_sizes)

    def path_bounds(self, grid, midpoints: bool = False) -> tuple[np.ndarray, np.ndarray]:
        """Lower and upper bounds of ``h`` at the nodes of ``grid`` ``(nh, K+1)`` (``midpoints``: between them)."""
        return path_bounds(self.constraints, self._constraint_sizes, grid, midpoints)

    @property
    def _constraint_sizes(self) -> list[int]:
        return self._node[1]

    # ------------------------------------------------------------------ symbolic
    def _expressions(self, x, F, q):
        """Unscaled: state x (nx), force F, node params q -> (dx/ds, h, per-wheel outputs, rows of each constraint)."""
        lay = self.layout
        xb = lay.split(x)
        v, t, tread, carc = xb["v"], xb["t"], xb["tread"], xb["carcass"]
        wear = xb["wear"] if self.wear else [None] * lay.nw
        qb = lay.params(q)
        kappa, dist, lap, wear_scale = qb["kappa"], qb["distance"], qb["lap"], qb["wear_scale"]
        g = self.compound.grip
        grip = [g.factor(tread[i], wear[i]) if self.wear else g.peak * g.temperature_factor(tread[i])
                for i in range(lay.nw)]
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
        dxds = ca.vertcat(*lay.stack({"v": dv, "t": 1.0 / v, "tread": dtread, "carcass": dcarc, "wear": dwear}))
        wheels = {"grip": grip, "q_frict": qfr, **wh}
        rows, sizes = stack_constraints(self.constraints, NodeValues(xb, F, qb, wheels, self.car))
        return dxds, ca.vertcat(*rows), wheels, sizes

    def _symbols(self) -> tuple[ca.SX, ca.SX, ca.SX]:
        """Symbols of one node: scaled states (nx), scaled control, node parameters (nq)."""
        return ca.SX.sym("xs", self.nx), ca.SX.sym("us"), ca.SX.sym("q", self.layout.nq)

    @cached_property
    def _node(self) -> tuple[ca.Function, list[int]]:
        xs, us, q = self._symbols()
        dx, h, _, sizes = self._expressions(xs * ca.DM(self.x_scale), us * F_SCALE, q)
        fn = ca.Function("node", [xs, us, q], [dx / ca.DM(self.x_scale), h], ["xs", "us", "q"], ["fs", "h"])
        return fn, sizes

    @property
    def node_function(self) -> ca.Function:
        """Scaled node function ``(xs, us, q) -> (dxs/ds, h)``, SX."""
        return self._node[0]

    def compiled_node_function(self, opt_level: str = "-O1", *, second_derivatives: bool = False) -> ca.Function:
        """The node function, compiled, for large problems where compiling the whole NLP would take
        long (see :mod:`.compiled`).

        Without ``second_derivatives`` (the convexified Hessian needs none, see :mod:`.hessian`):
        the node function and its Jacobian as one C library, cached on disk under a fingerprint of
        the serialised node function and loaded as a CasADi ``external`` (CasADi derives the NLP's
        constraint Jacobian from ``jac_node``), compiled once per model instead of just in time on
        every run.  With ``second_derivatives`` (the exact Hessian): compiled just in time, its
        derivatives too when CasADi asks for them.  Falls back to the CasADi virtual machine, with a
        warning, when the compiler fails (compile times: docs/race.md)."""
        key = ("node", opt_level, second_derivatives)
        if key in self._jit:
            return self._jit[key]
        f = self.node_function
        if second_derivatives:
            xs, us, q = self._symbols()
            fs, h = f(xs, us, q)
            self._jit[key] = ca.Function("node_jit", [xs, us, q], [fs, h], ["xs", "us", "q"], ["fs", "h"],
                                         {"jit": True, "compiler": "shell",
                                          "jit_options": {"flags": [opt_level], "verbose": False,
                                                          # scratch files in the temp folder, not the cwd
                                                          "directory": tempfile.gettempdir() + os.sep}})
            return self._jit[key]
        def write(tmp: Path) -> Path:
            gen = ca.CodeGenerator("race_node.c", {"with_header": False})
            gen.add(f)
            gen.add(f.jacobian())  # "jac_node": what ca.external looks for
            gen.generate(str(tmp) + os.sep)
            return tmp / "race_node.c"

        what = "the race model's node function"
        cc = codegen.find_compiler()
        if cc is None:
            codegen.warn_fallback(what, "no C compiler found", stacklevel=2)
            lib = None
        else:
            lib = codegen.cached_library("race_node", write, cc, [opt_level, *FLAGS],
                                         key="node+jac " + f.serialize(), what=what, stacklevel=2).path
        self._jit[key] = f if lib is None else ca.external(f.name(), str(lib))
        return self._jit[key]

    def node_hessian(self, opt_level: str | None = "-O1", threads: int = 1):
        """``(kernel, S)``: the node blocks of the Lagrangian's Hessian and their variables
        (:func:`tyrefit.race.hessian.node_hessian_function`), evaluated by a cached compiled loop
        (``opt_level=None``: in the CasADi virtual machine; see :class:`tyrefit.race.hessian.NodeBlocks`)."""
        key = ("hess", opt_level, threads)
        if key not in self._jit:
            from .hessian import NodeBlocks, node_hessian_function

            f, S = node_hessian_function(self)
            self._jit[key] = (NodeBlocks(f, S, self.nx, self.nh, self.layout.nq, opt_level=opt_level,
                                         threads=threads), S)
        return self._jit[key]

    @cached_property
    def path_function(self) -> ca.Function:
        """Scaled ``(xs, us, q) -> h`` only (for the extra check between nodes)."""
        xs, us, q = self._symbols()
        return ca.Function("path", [xs, us, q], [self.node_function(xs, us, q)[1]], ["xs", "us", "q"], ["h"])

    @cached_property
    def diagnostics_function(self) -> ca.Function:
        """Unscaled ``(x, F, q) -> (per-wheel outputs, dx/ds)``: the outputs of
        :data:`~tyrefit.race.layout.WHEEL_OUTPUTS` stacked, one row per corner each (see
        :meth:`RaceLayout.unstack_wheels <tyrefit.race.layout.RaceLayout.unstack_wheels>`)."""
        x, F, q = ca.SX.sym("x", self.nx), ca.SX.sym("F"), ca.SX.sym("q", self.layout.nq)
        dx, _, wheels, _ = self._expressions(x, F, q)
        rows = [ca.vertcat(*wheels[k]) for k in WHEEL_OUTPUTS]
        return ca.Function("diag", [x, F, q], [ca.vertcat(*rows), dx])

    def wheels(self, x: np.ndarray, force: np.ndarray, q: np.ndarray) -> dict:
        """Per-wheel outputs ``{name: (corners, nodes)}`` at unscaled states ``x`` (nx, n), forces
        (n,) and node parameters ``q`` (nq, n)."""
        rows, _ = self.diagnostics_function.map(x.shape[1])(x, np.asarray(force)[None, :], q)
        return self.layout.unstack_wheels(rows)
