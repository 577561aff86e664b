"""Assemble heat-flow terms and a sensor into a CasADi model, then build it once.

Declare a :class:`ThermalModel` (terms + sensor), call :meth:`ThermalModel.build`
to freeze it into a :class:`BuiltModel` holding CasADi functions generated once:

``rhs(x, u, p, c) -> xdot``
    the state derivative; embed it in an optimal-control problem.
``output(x, u, p, c) -> y``
    what the tread sensor reports.
``flows(x, u, p, c) -> Q``
    every term's heat flow [W], in ``term_names`` order.
``step(x, u0, u1, p, c, dt) -> x1``
    one classical Runge-Kutta step with inputs linear between two samples.
``step_sens(x, S, u0, u1, p, c, dt) -> (x1, S1)``
    the same step and its forward sensitivity ``S = dx/d(p, x0)``, exact.

Vectors: ``x`` states (``tread``, ``carcass``, then sensor states, degC);
``u`` inputs (``input_names``, canonical channel base names in SI units);
``p`` parameters (``param_names``); ``c`` the fixed
:class:`~tyrefit.model.constants.TyreConstants` of the corner's axle.  One
built model serves all four corners (front and rear differ only in ``c``).
"""

from __future__ import annotations

import hashlib
from functools import cached_property, lru_cache
from typing import Iterable, Mapping, Sequence

import casadi as ca
import numpy as np

from ..exceptions import ModelError, TyrefitError
from ..io.schema import MODEL_INPUTS
from .constants import DEFAULT_AMBIENT_C, DEFAULT_TRACK_C, TABLE1, TyreConstants, constants_for
from .options import ModelOptions
from .parameters import Parameters
from .sensor import IdentitySensor, Sensor, SensorChain
from .symbols import Symbols
from .terms import BALANCES, Context, Term, baseline_terms

MODEL_NAME = "tread-carcass"
MODEL_VERSION = "2"

#: inputs every model takes, in this order; terms may use more (appended in first-use order)
BASE_INPUTS = ("speed", *MODEL_INPUTS, "ambient_temp", "track_temp")
#: inputs that are not telemetry channels but are still available to terms
EXTRA_INPUTS = ("time",)


class ThermalModel:
    """A declared (not yet built) tread/carcass model: heat-flow terms, a sensor and options.

    >>> model = ThermalModel()                  # the reference paper's model, as printed
    >>> model = ThermalModel().add(MyTerm())    # plus a term of your own
    >>> model = ThermalModel(options={"c_s_beyond_alpha_c": "saturate"})  # a named departure
    >>> built = model.build()

    ``options``: named departures from the printed equations
    (:data:`tyrefit.model.options.OPTIONS`); every option defaults to the paper.
    """

    def __init__(self, terms: Iterable[Term] | None = None, sensor: Sensor | None = None,
                 options: ModelOptions | Mapping[str, str] | None = None) -> None:
        self.options: ModelOptions = ModelOptions.coerce(options)
        self.terms: list[Term] = list(baseline_terms() if terms is None else terms)
        names = [t.name for t in self.terms]
        dup = {n for n in names if names.count(n) > 1}
        if dup:
            raise ModelError(f"term(s) {sorted(dup)} appear twice in the model")
        self.sensor: Sensor = sensor if sensor is not None else IdentitySensor()

    # ---------------------------------------------------------- declaration
    def add(self, *terms: Term | Sensor) -> "ThermalModel":
        """A new model with extra terms (heat flows) and/or sensors appended."""
        new_terms = list(self.terms)
        sensor = self.sensor
        for t in terms:
            if isinstance(t, Sensor):
                sensor = SensorChain([sensor, t])
            elif isinstance(t, Term):
                new_terms.append(t)
            else:
                raise TypeError(f"expected a Term or Sensor, got {type(t).__name__}")
        return ThermalModel(new_terms, sensor, self.options)

    def with_options(self, options: ModelOptions | Mapping[str, str]) -> "ThermalModel":
        """The same terms and sensor with the given options (others keep their current value)."""
        return ThermalModel(self.terms, self.sensor, self.options.replace(**dict(options)))

    @property
    def term_names(self) -> list[str]:
        return [t.name for t in self.terms]

    @property
    def sensors(self) -> list[Sensor]:
        return [s for s in self.sensor.components() if not isinstance(s, IdentitySensor)]

    def default_parameters(self, corner: str | None = None) -> Parameters:
        """Parameters with default values; p1-p3 from the paper's Table 1 for ``corner``."""
        declared = [p for t in self.terms for p in t.parameters] + [p for s in self.sensors for p in s.parameters]
        # the paper's p1, p2, p3 first, in that order, then the extension terms' parameters
        order = {"p1": 0, "p2": 1, "p3": 2}
        declared.sort(key=lambda p: order.get(p.name, 3))
        params = Parameters(declared)
        if corner is not None:
            for name, value in TABLE1[corner].items():
                if name in params:
                    params.set(name, value=value)
        return params

    def signature(self) -> str:
        """A key that identifies the model's structure (terms, sensor, their parameters, options)."""
        parts = [MODEL_NAME, MODEL_VERSION, "O:" + repr(sorted(self.options.items()))]
        for t in self.terms:
            parts.append(f"T:{type(t).__module__}.{type(t).__qualname__}:{t.name}:{sorted(t.into.items())}:"
                         + ",".join(p.name for p in t.parameters) + ":" + _source_hash(type(t))
                         + ":" + repr(sorted(t.config().items())))
        for s in self.sensors:
            parts.append(f"S:{type(s).__module__}.{type(s).__qualname__}:{s.name}:" + _source_hash(type(s))
                         + ":" + repr(sorted(s.config().items())))
        return hashlib.sha256("|".join(parts).encode()).hexdigest()[:16]

    def build(self, *, compile: bool | None = None) -> "BuiltModel":
        """Freeze the model into CasADi functions (cached per structure in this process).

        ``compile``: generate C code for the simulation step and compile it with
        the system C compiler (cached on disk); ``None`` compiles when a compiler
        is found.
        """
        key = (self.signature(), compile)
        if key not in _BUILD_CACHE:
            user = [t.name for t in [*self.terms, *self.sensors] if getattr(t, "source", None)]
            try:
                _BUILD_CACHE[key] = BuiltModel(self, compile=compile)
            except TyrefitError:
                raise
            except Exception as exc:  # user code (heat, output, derivatives) runs here: name it
                if not user:
                    raise
                raise ModelError(f"building the model failed: {type(exc).__name__}: {exc}; the model has user "
                                 f"terms {', '.join(user)}: check their heat()/output() "
                                 "(--debug shows the traceback)") from exc
        return _BUILD_CACHE[key]

    def __repr__(self) -> str:
        opts = self.options.non_default()
        tail = f" options={opts}>" if opts else ">"
        return f"<ThermalModel terms={self.term_names} sensor={self.sensor!r}" + tail


_BUILD_CACHE: dict[tuple, "BuiltModel"] = {}


@lru_cache(maxsize=None)
def _source_hash(cls: type) -> str:
    import inspect

    try:
        src = inspect.getsource(cls)
    except (OSError, TypeError):
        src = cls.__qualname__
    return hashlib.sha256(src.encode()).hexdigest()[:8]


class BuiltModel:
    """A frozen model: CasADi functions generated once.  Create with :meth:`ThermalModel.build`."""

    def __init__(self, model: ThermalModel, *, compile: bool | None = None) -> None:
        self.model = model
        self.terms = list(model.terms)
        self.term_names = [t.name for t in self.terms]
        self.sensors = model.sensors
        self.options = model.options
        self.constant_names = TyreConstants.names()
        self.param_names: list[str] = list(model.default_parameters().keys())
        self.state_names = ["tread", "carcass"] + [f"{s.name}.{st}" for s in self.sensors for st in s.states]
        self._compile_request = compile
        self._build_symbolic()

    # ------------------------------------------------------------ symbolic
    def _build_symbolic(self) -> None:
        sym = Symbols(self.state_names, self.param_names, self.constant_names, BASE_INPUTS, EXTRA_INPUTS)
        ctx = Context(sym.states, sym.inp, sym.par, sym.con, self.options)
        heats = self._heat_flows(ctx)
        xdot, y = self._derivatives(sym, heats)
        self.input_names = list(sym.inputs)
        u = sym.u()
        x, p, c = sym.x, sym.p, sym.c
        self._sym = dict(x=x, u=u, p=p, c=c)
        self.rhs = ca.Function("rhs", [x, u, p, c], [xdot], ["x", "u", "p", "c"], ["xdot"])
        self.output = ca.Function("output", [x, u, p, c], [y], ["x", "u", "p", "c"], ["y"])
        Q = ca.vertcat(*[heats[t.name] for t in self.terms])
        self.flows = ca.Function("flows", [x, u, p, c], [Q], ["x", "u", "p", "c"], ["Q"])
        # quantities for tables/diagnostics; G_tread: the tread's total conductance to air, track
        # and carcass [W/K] (eqs. 9-11: G_conv + G_track + p3 A_tot)
        qnames = ["h_forc", "A_tot", "A_conv", "A_cp", "c_l", "G_conv", "G_track", "sliding_power", "brake_power"]
        g_tread = ctx.q("G_conv") + ctx.q("G_track") + (sym.par("p3") * ctx.q("A_tot") if sym.has_param("p3") else 0)
        self.quantity_names = qnames + ["G_tread"]
        self.quantities = ca.Function("quantities", [x, u, p, c], [ca.vertcat(*[ctx.q(n) for n in qnames], g_tread)])
        self._build_step(sym, u, y)
        self._build_tread0(sym, u)

    def _heat_flows(self, ctx: Context) -> dict[str, ca.SX]:
        """Every term's heat flow, built once each, in dependency order (``ctx.flow`` reaches another)."""
        heats: dict[str, ca.SX] = {}
        building: set[str] = set()
        by_name = {t.name: t for t in self.terms}

        def flow(name: str) -> ca.SX:
            if name not in by_name:
                raise ModelError(f"term {name!r} is not in the model; terms: {', '.join(by_name)}")
            if name not in heats:
                if name in building:
                    raise ModelError(f"term {name!r} depends on itself through ctx.flow()")
                building.add(name)
                heats[name] = by_name[name].heat(ctx)
            return heats[name]

        ctx._flow_fn = flow
        for t in self.terms:
            flow(t.name)
        return heats

    def _derivatives(self, sym: Symbols, heats: Mapping[str, ca.SX]) -> tuple[ca.SX, ca.SX]:
        """The state derivative (tread and carcass heat balances, then the sensors' states) and the
        sensor chain's output."""
        balance = {b: ca.SX(0) for b in BALANCES}
        for t in self.terms:
            for b, sign in t.into.items():
                balance[b] = balance[b] + sign * heats[t.name]
        xdot = [balance["tread"] / (sym.con("m_t") * sym.con("c_t")),
                balance["carcass"] / (sym.con("m_c") * sym.con("c_c"))]
        states = sym.states
        signal = states["tread"]
        k = len(BALANCES)
        for s in self.sensors:
            sub = {st: sym.x[k + i] for i, st in enumerate(s.states)}
            sctx = Context({**states, **sub}, sym.inp, sym.par, sym.con, self.options)
            xdot.extend(s.derivatives(sctx, signal))
            signal = s.output(sctx, signal)
            k += len(s.states)
        return ca.vertcat(*xdot), signal

    def _build_step(self, sym: Symbols, u: ca.SX, y: ca.SX) -> None:
        """One RK4 step with inputs linear between the two samples, and its forward sensitivity."""
        x, p, c = sym.x, sym.p, sym.c
        nx = x.shape[0]
        u0 = ca.SX.sym("u0", u.shape[0])
        u1 = ca.SX.sym("u1", u.shape[0])
        dt = ca.SX.sym("dt")
        um = 0.5 * (u0 + u1)
        f = self.rhs
        k1 = f(x, u0, p, c)
        k2 = f(x + 0.5 * dt * k1, um, p, c)
        k3 = f(x + 0.5 * dt * k2, um, p, c)
        k4 = f(x + dt * k3, u1, p, c)
        x1 = x + dt / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
        x1 = self._sensor_updates(x, x1, u, u0, u1, p, c, dt, sym.inp, sym.par, sym.con)
        self.step = ca.Function("step", [x, u0, u1, p, c, dt], [x1],
                                ["x", "u0", "u1", "p", "c", "dt"], ["x1"])
        # forward sensitivity wrt theta = (p, x0)
        ntheta = len(self.param_names) + nx
        S = ca.SX.sym("S", nx, ntheta)
        S1 = ca.mtimes(ca.jacobian(x1, x), S) + ca.horzcat(ca.jacobian(x1, p), ca.SX.zeros(nx, nx))
        self.step_sens = ca.Function("step_sens", [x, ca.vec(S), u0, u1, p, c, dt], [x1, ca.vec(S1)],
                                     ["x", "S", "u0", "u1", "p", "c", "dt"], ["x1", "S1"])
        dy = ca.mtimes(ca.jacobian(y, x), S) + ca.horzcat(ca.jacobian(y, p), ca.SX.zeros(1, nx))
        self.output_sens = ca.Function("output_sens", [x, ca.vec(S), u, p, c], [y, dy],
                                       ["x", "S", "u", "p", "c"], ["y", "dy"])
        self.ntheta = ntheta

    def _build_tread0(self, sym: Symbols, u: ca.SX) -> None:
        """The initial tread temperature consistent with a first sensor reading y0: the sensor is affine
        in the tread temperature at t0 (sensor states start at the tread), y = a T + b."""
        x, p, c = sym.x, sym.p, sym.c
        nx = x.shape[0]
        y0 = ca.SX.sym("y0")
        carcass0 = x[self.state_names.index("carcass")]
        x_at = lambda T: ca.vertcat(T, carcass0, *([T] * (nx - 2)))  # noqa: E731
        b = self.output(x_at(0.0), u, p, c)
        a = self.output(x_at(1.0), u, p, c) - b
        T0 = (y0 - b) / a
        self.tread0_from_reading = ca.Function(
            "tread0_from_reading", [y0, carcass0, u, p, c], [T0, ca.jacobian(T0, p), ca.jacobian(T0, carcass0)],
            ["y0", "carcass0", "u", "p", "c"], ["T0", "dT0_dp", "dT0_dcarcass0"])

    def _sensor_updates(self, x, x1, u, u0, u1, p, c, dt, inp, par, con):
        """Replace the RK4 update of sensor states that have an exact discrete update.

        A first-order sensor lag is stiff when its time constant is far below the
        sample interval; its exact update for a signal linear over the step is
        stable for any time constant (see ``Sensor.discrete_update``).
        """
        if not self.sensors:
            return x1
        out = [x1[i] for i in range(x1.shape[0])]
        sig0, sig1 = x[0], x1[0]
        k = 2
        base0 = {n: x[i] for i, n in enumerate(["tread", "carcass"])}
        for s in self.sensors:
            n = len(s.states)
            ctx0 = Context({**base0, **{st: x[k + i] for i, st in enumerate(s.states)}}, inp, par, con,
                           self.options)
            upd = s.discrete_update(ctx0, sig0, sig1, dt) if n else None
            if upd is not None:
                for i, e in enumerate(upd):
                    out[k + i] = ca.substitute(e, u, u0)
            x1_now = ca.vertcat(*out)
            ctx1 = Context({"tread": x1_now[0], "carcass": x1_now[1],
                            **{st: x1_now[k + i] for i, st in enumerate(s.states)}}, inp, par, con,
                           self.options)
            sig0 = ca.substitute(s.output(ctx0, sig0), u, u0)
            sig1 = ca.substitute(s.output(ctx1, sig1), u, u1)
            k += n
        return ca.vertcat(*out)

    # ------------------------------------------------------------ helpers
    @property
    def nx(self) -> int:
        return len(self.state_names)

    @property
    def nu(self) -> int:
        return len(self.input_names)

    @property
    def np(self) -> int:
        return len(self.param_names)

    def constants(self, corner: str) -> np.ndarray:
        return constants_for(corner).vector()

    def default_parameters(self, corner: str | None = None) -> Parameters:
        return self.model.default_parameters(corner)

    def tread_heat_capacity(self, corner: str) -> float:
        """m_t c_t of one corner's tread [J/K]."""
        cvec = self.constants(corner)
        return float(cvec[self.constant_names.index("m_t")] * cvec[self.constant_names.index("c_t")])

    def param_vector(self, params: Parameters | dict | Sequence[float] | np.ndarray) -> np.ndarray:
        """Parameter values in ``param_names`` order (from Parameters, a dict, or a vector)."""
        if isinstance(params, (Parameters, dict)):
            values = params.valuesdict() if isinstance(params, Parameters) else dict(params)
            missing = [n for n in self.param_names if n not in values]
            if missing:
                raise ModelError(f"missing value(s) for parameter(s) {missing}")
            return np.array([float(values[n]) for n in self.param_names])
        vec = np.asarray(params, dtype=float).ravel()
        if vec.size != self.np:
            raise ModelError(f"expected {self.np} parameter values ({self.param_names}), got {vec.size}")
        return vec

    def initial_state(self, tread: float, carcass: float) -> np.ndarray:
        """Initial state vector; sensor states start at the tread temperature."""
        return np.array([tread, carcass] + [tread] * (self.nx - 2), dtype=float)

    @cached_property
    def kernels(self):
        """The compiled simulation loops (:class:`~tyrefit.model.compile.Kernels`), built on first use."""
        from .compile import compiled_kernels

        return compiled_kernels(self, self._compile_request)

    @property
    def compiled(self) -> bool:
        return self.kernels.compiled

    def __repr__(self) -> str:
        return (f"<BuiltModel {MODEL_NAME} v{MODEL_VERSION}: terms={self.term_names}, "
                f"sensors={[s.name for s in self.sensors]}, options={self.options.non_default()}, "
                f"params={self.param_names}, "
                f"inputs={self.input_names}>")

    @cached_property
    def state_jacobian(self) -> ca.Function:
        """``d xdot / d x (x, u, p, c)``: the linearised model, built once."""
        s = self._sym
        return ca.Function("dxdot_dx", [s["x"], s["u"], s["p"], s["c"]],
                           [ca.jacobian(self.rhs(s["x"], s["u"], s["p"], s["c"]), s["x"])])

    def time_constants(self, corner: str, inputs: dict[str, float], params=None,
                       state: Sequence[float] | None = None) -> np.ndarray:
        """Time constants [s] of the linearised model at an operating point, slowest first.

        ``inputs`` maps input names to values (missing ones: ambient/track
        temperature 25/35 degC, everything else 0).  The carcass mode through the
        tread to air and track is minutes, the tread mode seconds.
        """
        defaults = {"ambient_temp": DEFAULT_AMBIENT_C, "track_temp": DEFAULT_TRACK_C}
        unknown = set(inputs) - set(self.input_names)
        if unknown:
            raise ModelError(f"unknown input(s) {sorted(unknown)}; inputs: {self.input_names}")
        u = np.array([float(inputs.get(n, defaults.get(n, 0.0))) for n in self.input_names])
        p = self.param_vector(params if params is not None else self.default_parameters(corner))
        x = np.asarray(state if state is not None else self.initial_state(80.0, 80.0), dtype=float)
        eig = np.linalg.eigvals(np.asarray(self.state_jacobian(x, u, p, self.constants(corner))))
        return np.sort(-1.0 / eig.real)[::-1]

    def equations(self) -> str:
        """The balances in words, with each term's name and symbol."""
        lines = []
        for b in BALANCES:
            parts = [("+ " if t.into[b] > 0 else "- ") + (t.symbol or t.name) for t in self.terms if b in t.into]
            lhs = "m_t c_t dT_tread/dt" if b == "tread" else "m_c c_c dT_carc/dt"
            lines.append(f"{lhs} = " + " ".join(parts).lstrip("+ "))
        for s in self.sensors:
            lines.append(f"sensor: {s.name} ({(type(s).__doc__ or '').strip().splitlines()[0] if type(s).__doc__ else ''})")
        return "\n".join(lines)


def default_model() -> BuiltModel:
    """The reference paper's model, built."""
    return ThermalModel().build()
