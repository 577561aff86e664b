"""Heat-flow terms of the tread/carcass model.

A term is one named heat flow ``Q`` [W] with the balances it feeds: ``into``
maps ``"tread"``/``"carcass"`` to a sign, so that balance ``b`` receives
``sign * Q``.  The paper's model (eqs. 1-14) is five terms::

    m_t c_t dT_tread/dt = Q_frict - Q_cond.TT - Q_conv.TA + Q_cond.TC     (13)
    m_c c_c dT_carc/dt  = Q_defl - Q_cond.TC                               (14)

===================  ==========  =================================================
term                 into        heat flow
===================  ==========  =================================================
``friction``         tread +     p1 u_n (|Fx kappa| + |Fy tan alpha|)        (1)
``convection``       tread -     h_forc A_conv (T_tread - T_amb)          (2-7)
``track_conduction`` tread -     h_tt A_cp (T_tread - T_track)           (8-10)
``tread_carcass``    tread +,    p3 A_tot (T_carc - T_tread)               (11)
                     carcass -
``deflection``       carcass +   p2 u_n Fx^2 / |Fz|                        (12)
===================  ==========  =================================================

Writing a new term
------------------
Subclass :class:`Term`, give it a ``name``, ``into``, its new ``parameters`` and
a :meth:`Term.heat` expression written with the :class:`Context` (states, inputs,
parameters, constants and the shared intermediate quantities)::

    class KerbHeat(Term):
        "Heat from kerb strikes: proportional to the wheel load above a threshold."
        name = "kerb_heat"
        into = {"tread": +1}
        parameters = (Parameter("k_kerb", 0.0, (0, 1), "W N^-1", "heat per newton of load above 6 kN"),)

        def heat(self, x):
            return x.p("k_kerb") * x.smooth_pos(x.u("fz") - 6000.0, 1.0)

Departures from the printed equations
-------------------------------------
``docs/model.md`` lists every one.  Named options (:mod:`tyrefit.model.options`,
default: the paper as printed) are read with :meth:`Context.option`.  Always on,
because they only round a kink within a small eps or act where the printed form
is undefined or unphysical:

* absolute values are ``v^2 / sqrt(v^2 + eps^2)`` (0 at 0, smooth, and
  ``|v| - eps^2/(2|v|)`` away from 0): eps = 1 N for forces*slip, 1e-3 m/s for
  speeds, 1e-4 rad for the slip angle; ``u_n`` enters eqs. 1 and 12 as ``|u_n|``;
* ``Fz`` enters the contact-patch length through a smooth positive part
  ``(Fz + sqrt(Fz^2 + 1))/2`` [N], so an unloaded wheel (kerb, airborne) has a
  vanishing contact patch instead of a complex power; eq. 12 divides by
  ``sqrt(Fz^2 + 50^2)`` [N] (0.014 % from |Fz| at 3 kN), which keeps the
  deflection heat finite at Fz = 0;
* ``tan alpha`` uses the slip angle saturated at 1.2 rad,
  ``alpha / (1 + (alpha/1.2)^8)^(1/8)`` (1e-9 relative change at 0.1 rad), so that
  a standstill slip angle near 90 degrees does not give infinite sliding power;
* ``c_s(alpha)`` (eq. 10) uses ``|alpha|`` and follows the printed line beyond
  alpha_c, capped smoothly at 1 (``smooth_min(c_s, 1, 0.005)``): a share of the
  contact patch cannot exceed 1.  Option ``c_s_beyond_alpha_c=saturate`` holds it
  at c_s2 beyond alpha_c instead;
* ``h_forc`` uses ``sqrt(u^2 + 0.1^2)`` for ``u`` (0.1 m/s floor inside the
  Reynolds power), so it is finite and near zero at standstill or when reversing.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import TYPE_CHECKING, Callable, ClassVar, Mapping

import casadi as ca
import numpy as np

from ..exceptions import ModelError
from .constants import air_polynomials
from .options import C_S_BEYOND_ALPHA_C, CS_SATURATE, ModelOptions
from .parameters import Parameter

if TYPE_CHECKING:  # pragma: no cover
    from .data import DataContext

BALANCES = ("tread", "carcass")

#: eps of the smooth |.| of a force times a slip (eqs. 1 and 12) [N]
EPS_FORCE_SLIP = 1.0
#: eps of the smooth |u_n| [m/s]
EPS_SPEED = 1e-3
#: eps of the smooth |alpha| in eq. 10 [rad]
EPS_ALPHA = 1e-4
#: eps of the smooth positive part of Fz in eq. 5 [N]
EPS_FZ = 1.0
#: floor of |Fz| in eq. 12, ``sqrt(Fz^2 + FZ_FLOOR^2)`` [N]
FZ_FLOOR = 50.0
#: floor of the vehicle speed in the Reynolds power of eq. 6, ``sqrt(u^2 + SPEED_FLOOR^2)`` [m/s]
SPEED_FLOOR = 0.1
#: slip angle at which tan(alpha) is saturated in eq. 1 [rad]
ALPHA_TAN_CAP = 1.2
#: eps of the smooth cap of c_s at 1 in eq. 10 [-]; 0.01 in |alpha|/alpha_c times (c_s2 - c_s1) = 0.5,
#: the same rounding as the c_s2 saturation of option ``c_s_beyond_alpha_c=saturate``
EPS_CS_CAP = 0.005
#: eps of the smooth min(|alpha|/alpha_c, 1) of option ``c_s_beyond_alpha_c=saturate`` [-]
EPS_CS_RATIO = 0.01
#: largest share of the contact patch that does not slide [-]
CS_CAP = 1.0


class Context:
    """What a term's expression may use: states, inputs, parameters, constants, quantities.

    Inputs are canonical channel base names (``speed``, ``wheel_vx``, ``fx``,
    ``fy``, ``fz``, ``slip_angle``, ``slip_ratio``, ``ambient_temp``,
    ``track_temp``, and any other channel of the telemetry schema such as
    ``distance``, ``time`` or ``brake_temp``).  Using an input declares it: the
    model asks the telemetry for every input some term used.
    """

    def __init__(self, states: Mapping[str, ca.SX], inputs: Callable[[str], ca.SX],
                 params: Callable[[str], ca.SX], consts: Callable[[str], ca.SX],
                 options: ModelOptions | None = None) -> None:
        self._states = dict(states)
        self._options = options if options is not None else ModelOptions()
        self._inputs = inputs
        self._params = params
        self._consts = consts
        self._q: dict[str, ca.SX] = {}
        self._flows: dict[str, ca.SX] = {}
        self._flow_fn: Callable[[str], ca.SX] | None = None

    # primary symbols
    @property
    def T_tread(self) -> ca.SX:
        return self._states["tread"]

    @property
    def T_carcass(self) -> ca.SX:
        return self._states["carcass"]

    def state(self, name: str) -> ca.SX:
        return self._states[name]

    def u(self, name: str) -> ca.SX:
        """An input channel (canonical base name)."""
        return self._inputs(name)

    def p(self, name: str) -> ca.SX:
        """A model parameter (baseline p1-p3 or one a term declares)."""
        return self._params(name)

    def c(self, name: str) -> ca.SX:
        """A fixed constant of :class:`~tyrefit.model.constants.TyreConstants`."""
        return self._consts(name)

    def option(self, name: str) -> str:
        """The value of a model option (see :data:`tyrefit.model.options.OPTIONS`)."""
        return self._options[name]

    @property
    def options(self) -> ModelOptions:
        """All model options of the model being built."""
        return self._options

    def q(self, name: str) -> ca.SX:
        """A shared intermediate quantity (see :data:`QUANTITIES`), computed once."""
        if name not in self._q:
            try:
                fn = QUANTITIES[name]
            except KeyError:
                raise ModelError(f"unknown quantity {name!r}; known: {', '.join(sorted(QUANTITIES))}") from None
            self._q[name] = fn(self)
        return self._q[name]

    def flow(self, term: str) -> ca.SX:
        """The heat flow Q [W] of another term of the model (e.g. to scale it)."""
        if self._flow_fn is None:
            raise ModelError("flows of other terms are not available here")
        return self._flow_fn(term)

    # smooth helpers, also for user terms
    @staticmethod
    def smooth_abs(v: ca.SX, eps: float = 1e-6) -> ca.SX:
        """|v| as v^2/sqrt(v^2+eps^2): 0 at 0, smooth, |v| - eps^2/(2|v|) for |v| >> eps."""
        return v * v / ca.sqrt(v * v + eps * eps)

    smooth_pos = staticmethod(lambda v, eps=1e-6: smooth_pos(v, eps))

    @staticmethod
    def smooth_min(a: ca.SX, b: ca.SX, eps: float) -> ca.SX:
        return 0.5 * (a + b - ca.sqrt((a - b) ** 2 + eps * eps))


def smooth_pos(v, eps: float = 1e-6):
    """max(v, 0) as (v + sqrt(v^2 + eps^2)) / 2: ``eps`` is a width in ``v``'s unit (the one convention
    of tyrefit; the paper's footnotes write eps^2).  CasADi or NumPy values."""
    return 0.5 * (v + (ca.sqrt if isinstance(v, (ca.SX, ca.MX, ca.DM)) else np.sqrt)(v * v + eps * eps))


# ---------------------------------------------------------------- quantities
def _fz_pos(x: Context) -> ca.SX:
    return x.smooth_pos(x.u("fz"), EPS_FZ)


def _c_l(x: Context) -> ca.SX:  # eq. 5, Fz in kN, a_cp in m/kN^0.7
    return x.c("a_cp") * (x.q("fz_pos") / 1000.0) ** 0.7


def _a_tot(x: Context) -> ca.SX:  # eq. 4
    return ca.pi * x.c("D") * x.c("W")


def _a_conv(x: Context) -> ca.SX:  # eq. 3
    return x.q("A_tot") - x.c("c_w") * x.q("c_l")


def _length(x: Context) -> ca.SX:  # eq. 7
    return 1.0 / (1.0 / x.c("D") + 1.0 / x.c("W"))


def _t_film(x: Context) -> ca.SX:
    return 0.5 * (x.T_tread + x.u("ambient_temp"))


def _k_air(x: Context) -> ca.SX:
    return ca.polyval(ca.DM(air_polynomials()[0]), x.q("T_film"))


def _nu_air(x: Context) -> ca.SX:
    return ca.polyval(ca.DM(air_polynomials()[1]), x.q("T_film"))


def _h_forc(x: Context) -> ca.SX:  # eq. 6
    speed = ca.sqrt(x.u("speed") ** 2 + SPEED_FLOOR ** 2)
    L = x.q("L")
    return x.q("k_air") / L * 0.0239 * (speed * L / x.q("nu_air")) ** 0.805


def _alpha_abs(x: Context) -> ca.SX:
    return x.smooth_abs(x.u("slip_angle"), EPS_ALPHA)


def _c_s(x: Context) -> ca.SX:
    """Eq. 10 with |alpha|: the printed line capped smoothly at 1, or held at c_s2 beyond alpha_c."""
    ratio = x.q("alpha_abs") / x.c("alpha_c")
    if x.option(C_S_BEYOND_ALPHA_C) == CS_SATURATE:
        return x.c("c_s1") + (x.c("c_s2") - x.c("c_s1")) * x.smooth_min(ratio, 1.0, EPS_CS_RATIO)
    line = x.c("c_s1") + (x.c("c_s2") - x.c("c_s1")) * ratio
    return x.smooth_min(line, CS_CAP, EPS_CS_CAP)


def _a_cp(x: Context) -> ca.SX:  # eq. 9
    return x.c("c_w") * x.q("c_s") * x.q("c_l")


def _un_abs(x: Context) -> ca.SX:
    return x.smooth_abs(x.u("wheel_vx"), EPS_SPEED)


def _g_conv(x: Context) -> ca.SX:
    return x.q("h_forc") * x.q("A_conv")


def _g_track(x: Context) -> ca.SX:
    return x.c("h_tt") * x.q("A_cp")


def _sliding_power(x: Context) -> ca.SX:
    alpha = x.u("slip_angle")
    alpha_sat = alpha / (1.0 + (alpha * alpha / ALPHA_TAN_CAP ** 2) ** 4) ** 0.125
    return x.q("un_abs") * (x.smooth_abs(x.u("fx") * x.u("slip_ratio"), EPS_FORCE_SLIP)
                            + x.smooth_abs(x.u("fy") * ca.tan(alpha_sat), EPS_FORCE_SLIP))


def _brake_power(x: Context) -> ca.SX:
    """Power dissipated by the brake of this wheel [W], from braking force and wheel speed."""
    return x.smooth_pos(-x.u("fx"), EPS_FORCE_SLIP) * x.q("un_abs")


#: shared intermediate quantities, by name (units: m, m^2, W/(m^2 K), W/K, W)
QUANTITIES: dict[str, Callable[[Context], ca.SX]] = {
    "fz_pos": _fz_pos,            # N, smooth positive part of Fz
    "c_l": _c_l,                  # m, contact-patch length (eq. 5)
    "A_tot": _a_tot,              # m^2, tread surface (eq. 4)
    "A_conv": _a_conv,            # m^2, tread surface in air (eq. 3)
    "L": _length,                 # m, characteristic length (eq. 7)
    "T_film": _t_film,            # degC, mean of tread and ambient
    "k_air": _k_air,              # W/(m K)
    "nu_air": _nu_air,            # m^2/s
    "h_forc": _h_forc,            # W/(m^2 K) (eq. 6)
    "alpha_abs": _alpha_abs,      # rad
    "c_s": _c_s,                  # 1 (eq. 10)
    "A_cp": _a_cp,                # m^2, non-sliding contact area (eq. 9)
    "un_abs": _un_abs,            # m/s
    "G_conv": _g_conv,            # W/K, tread-air conductance
    "G_track": _g_track,          # W/K, tread-track conductance
    "sliding_power": _sliding_power,  # W, u_n (|Fx kappa| + |Fy tan alpha|)
    "brake_power": _brake_power,  # W
}


# ---------------------------------------------------------------------- terms
class Term(ABC):
    """One heat flow of the model: a name, its balances, its parameters, its expression."""

    #: unique name, used in tables, parameter files and the CLI (``--add NAME``)
    name: ClassVar[str] = ""
    #: balance -> sign of this heat flow in it (``{"tread": +1}``)
    into: ClassVar[Mapping[str, int]] = {}
    #: parameters this term adds to the model (their names must be unique in the model)
    parameters: ClassVar[tuple[Parameter, ...]] = ()
    #: symbol in printed equations
    symbol: ClassVar[str] = ""

    def __init__(self) -> None:
        if not self.name:
            raise ModelError(f"{type(self).__name__} needs a class attribute `name`")
        bad = set(self.into) - set(BALANCES)
        if bad or not self.into:
            raise ModelError(f"term {self.name!r}: `into` must map some of {BALANCES} to +1/-1, got {dict(self.into)}")

    @abstractmethod
    def heat(self, x: Context) -> ca.SX:
        """Heat flow Q [W]; balance b receives ``into[b] * Q``."""

    def config(self) -> dict:
        """Constructor options that change the expression (part of the model's identity)."""
        return {}

    def configure(self, data: "DataContext") -> "Term":
        """This term set up for a recording (e.g. its lap length); raise ``NotApplicable`` if it cannot be.

        The default needs nothing from the data and returns the term itself.
        """
        return self

    def describe(self) -> str:
        doc = (type(self).__doc__ or "").strip().splitlines()
        return doc[0] if doc else self.name

    def __repr__(self) -> str:
        return f"<Term {self.name} into {dict(self.into)}>"


class Friction(Term):
    """Frictional heating of the tread, Q_frict = p1 u_n (|Fx kappa| + |Fy tan alpha|) (eq. 1)."""

    name = "friction"
    symbol = "Q_frict"
    into = {"tread": +1}
    parameters = (Parameter("p1", 0.6, (0.0, 1.0), "1", "share of the frictional power that heats the tread"),)

    def heat(self, x: Context) -> ca.SX:
        return x.p("p1") * x.q("sliding_power")


class Convection(Term):
    """Forced convection tread to air, Q_conv.TA = h_forc A_conv (T_tread - T_amb) (eqs. 2-7)."""

    name = "convection"
    symbol = "Q_conv.TA"
    into = {"tread": -1}

    def heat(self, x: Context) -> ca.SX:
        return x.q("G_conv") * (x.T_tread - x.u("ambient_temp"))


class TrackConduction(Term):
    """Conduction tread to track through the non-sliding contact area, h_tt A_cp (T_tread - T_track) (eqs. 8-10)."""

    name = "track_conduction"
    symbol = "Q_cond.TT"
    into = {"tread": -1}

    def heat(self, x: Context) -> ca.SX:
        return x.q("G_track") * (x.T_tread - x.u("track_temp"))


class TreadCarcass(Term):
    """Conduction carcass to tread, Q_cond.TC = p3 A_tot (T_carc - T_tread) (eq. 11)."""

    name = "tread_carcass"
    symbol = "Q_cond.TC"
    into = {"tread": +1, "carcass": -1}
    parameters = (Parameter("p3", 250.0, (1.0, 5000.0), "W m^-2 K^-1",
                            "tread-carcass heat transfer coefficient"),)

    def heat(self, x: Context) -> ca.SX:
        return x.p("p3") * x.q("A_tot") * (x.T_carcass - x.T_tread)


class Deflection(Term):
    """Carcass heating by deflection, Q_defl = p2 u_n Fx^2 / |Fz| (eq. 12)."""

    name = "deflection"
    symbol = "Q_defl"
    into = {"carcass": +1}
    parameters = (Parameter("p2", 0.005, (0.0, 1.0), "1", "carcass deflection heat coefficient"),)

    def heat(self, x: Context) -> ca.SX:
        fz = x.u("fz")
        return x.p("p2") * x.q("un_abs") * x.u("fx") ** 2 / ca.sqrt(fz * fz + FZ_FLOOR ** 2)


def baseline_terms() -> list[Term]:
    """The reference paper's five heat flows."""
    return [Friction(), Convection(), TrackConduction(), TreadCarcass(), Deflection()]


BASELINE_TERM_NAMES = ("friction", "convection", "track_conduction", "tread_carcass", "deflection")
