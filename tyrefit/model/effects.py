"""The library of physical effects the baseline model lacks.

One registry serves the synthetic-telemetry generator (which adds effects to
the truth) and the diagnostics (which rank them as candidate explanations of a
residual): the same names, parameters and units.  Each effect is a heat-flow
:class:`~tyrefit.model.terms.Term` or a :class:`~tyrefit.model.sensor.Sensor`
whose parameters are *neutral* by default (the effect is switched off) and
which states the physically plausible magnitude of its main parameter.

====================  ============  ==========================================  ===========
effect                feeds         form                                         default
====================  ============  ==========================================  ===========
brake_heat            carcass       k_brake * P_brake, P_brake = max(-Fx,0)|u_n| k = 0.01
hysteresis            carcass       k_hyst * Fz * |u_n|  (rolling loss)           k = 0.002
radiation             tread         eps sigma A_tot (T_K^4 - T_amb,K^4)          eps = 0.9
sensor_lag            sensor        tau dy/dt = T_tread - y                      tau = 0.4 s
sensor_offset         sensor        y = T_tread + offset                         offset = 3 K
sensor_gain           sensor        y = (1 + g) T_tread                          g = -0.03
track_temp_offset     tread         G_track * dT_track                           dT = 8 K
track_temp_profile    tread         G_track * (a cos(2 pi s/L) + b sin(2 pi s/L)) a = 6 K
ambient_drift         tread         (G_conv + G_track) * rate * t                rate = 5e-3 K/s
convection_scale      tread         -k_conv * G_conv (T_tread - T_amb)           k = 0.3
====================  ============  ==========================================  ===========

Write ``tyrefit.model.effects.get("name")`` for a fresh instance, ``names()``
for the list, and ``resolve("path/to/file.py:MyTerm")`` for a user's own term.

A new effect is one class decorated with :func:`register` (the built-ins
register the same way).  One that needs something from the data (a lap length)
overrides ``configure(data)`` (:class:`~tyrefit.model.data.DataContext`): the
CLI, the candidate library and the synthetic generator all call it, and it
raises :class:`~tyrefit.model.data.NotApplicable` when the recording lacks what
the effect needs.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, ClassVar

import casadi as ca

from ..exceptions import ModelError
from .data import DataContext, NotApplicable
from .parameters import Parameter
from .sensor import Sensor
from .terms import Context, Term
from .userterms import file_sha256, resolve  # noqa: F401  (the API of user terms)

STEFAN_BOLTZMANN = 5.670374419e-8  # W m^-2 K^-4
KELVIN = 273.15


#: name -> class of every registered effect, in registration order (built-ins first)
_REGISTRY: dict[str, Callable[..., Term | Sensor]] = {}


def register(cls: type) -> type:
    """Add a Term or Sensor class to the library (usable as a decorator)."""
    if not getattr(cls, "name", ""):
        raise ModelError(f"{cls.__name__} needs a `name` to be registered")
    _REGISTRY[cls.name] = cls
    return cls



class Effect:
    """Mixin: metadata every library effect carries."""

    #: the parameter the effect's strength is given by (``--effect NAME=magnitude``)
    primary: ClassVar[str] = ""
    #: a physically plausible magnitude of the primary parameter
    default_magnitude: ClassVar[float] = 0.0
    #: neutral value of the primary parameter (the effect switched off)
    neutral: ClassVar[float] = 0.0
    #: whether a tread-temperature measurement alone can, in principle, separate it
    #: from p1-p3 (the diagnostics measure this on the data; this is the expectation)
    tread_identifiable: ClassVar[bool] = True
    #: when the effect is plausible, in one line
    plausible: ClassVar[str] = ""

    def config(self) -> dict:
        return {}


@register
class BrakeHeat(Effect, Term):
    """Brake heat soaking through the rim into the carcass (or the tread).

    Q = k_brake * P_brake with P_brake = max(-Fx, 0) * |u_n| the power the
    brake of this wheel dissipates.  Plausible on any car with heavy braking:
    the rim carries a small share of several hundred kW into the tyre.  Into the
    carcass, its signature in the tread temperature is slow and largely absorbed
    by p2 (deflection heat also scales with Fx^2 under braking).
    """

    name = "brake_heat"
    symbol = "Q_brake"
    into = {"carcass": +1}
    parameters = (Parameter("k_brake", 0.0, (0.0, 0.2), "1", "share of the brake power reaching the tyre"),)
    primary = "k_brake"
    default_magnitude = 0.01
    tread_identifiable = False
    plausible = "heavy braking, hot brakes, rims close to the bead"

    def __init__(self, into: str = "carcass") -> None:
        if into not in ("carcass", "tread"):
            raise ModelError(f"brake_heat goes into 'carcass' or 'tread', not {into!r}")
        self.into = {into: +1}
        super().__init__()

    def config(self) -> dict:
        return {"into": next(iter(self.into))}

    def heat(self, x: Context) -> ca.SX:
        return x.p("k_brake") * x.q("brake_power")


@register
class Hysteresis(Effect, Term):
    """Rolling-loss (hysteresis) heating of the carcass, Q = k_hyst * Fz * |u_n|.

    k_hyst is the share of a rolling-resistance coefficient that heats the
    carcass (racing tyres: C_rr ~ 0.01-0.02).  Always present physically; the
    paper's model folds it into p2 and p3, which absorb most of it.
    """

    name = "hysteresis"
    symbol = "Q_hyst"
    into = {"carcass": +1}
    parameters = (Parameter("k_hyst", 0.0, (0.0, 0.05), "1", "rolling-loss coefficient heating the carcass"),)
    primary = "k_hyst"
    default_magnitude = 0.002
    tread_identifiable = False
    plausible = "high loads and speeds, low inflation pressure"

    def heat(self, x: Context) -> ca.SX:
        return x.p("k_hyst") * x.q("fz_pos") * x.q("un_abs")


@register
class Radiation(Effect, Term):
    """Thermal radiation of the tread to the surroundings at ambient temperature.

    Q = eps * sigma * A_tot * ((T_tread + 273.15)^4 - (T_amb + 273.15)^4); rubber
    has an emissivity of about 0.9.  A few hundred watts at 100 degC: small
    against convection, plausible when tyres run very hot.
    """

    name = "radiation"
    symbol = "Q_rad"
    into = {"tread": -1}
    parameters = (Parameter("emissivity", 0.0, (0.0, 1.0), "1", "tread emissivity"),)
    primary = "emissivity"
    default_magnitude = 0.9
    tread_identifiable = False
    plausible = "very hot treads; otherwise a small share of the convective loss"

    def heat(self, x: Context) -> ca.SX:
        tk = x.T_tread + KELVIN
        ta = x.u("ambient_temp") + KELVIN
        return x.p("emissivity") * STEFAN_BOLTZMANN * x.q("A_tot") * (tk**4 - ta**4)


@register
class SensorLag(Effect, Sensor):
    """First-order lag of the IR tread sensor: tau dy/dt = T - y.

    IR sensors and their filtering respond in a few tenths of a second; a lagged
    sensor reads low while the tread heats and high while it cools.
    """

    name = "sensor_lag"
    parameters = (Parameter("tau_sensor", 1e-4, (1e-4, 5.0), "s", "sensor time constant"),)
    states = ("y",)
    primary = "tau_sensor"
    default_magnitude = 0.4
    neutral = 1e-4
    plausible = "IR sensors with filtering, low sample rates"

    def derivatives(self, x: Context, signal: ca.SX) -> list[ca.SX]:
        return [(signal - x.state("y")) / x.p("tau_sensor")]

    def discrete_update(self, x: Context, signal0: ca.SX, signal1: ca.SX, dt: ca.SX) -> list[ca.SX]:
        # exact for a signal linear over the step; stable for any tau/dt
        tau = x.p("tau_sensor")
        e = ca.exp(-dt / tau)
        slope_term = (signal1 - signal0) * tau / dt * (1 - e)
        return [signal1 + (x.state("y") - signal0) * e - slope_term]

    def output(self, x: Context, signal: ca.SX) -> ca.SX:
        return x.state("y")


@register
class SensorOffset(Effect, Sensor):
    """Sensor offset: y = T + offset (calibration drift, a dirty lens, a reflection).

    ``SensorOffset(gain=True)`` adds a relative gain error g, y = (1 + g) T + offset;
    the gain is nearly indistinguishable from p1 on tread data (see ``sensor_gain``).
    """

    name = "sensor_offset"
    parameters = (Parameter("sensor_offset", 0.0, (-30.0, 30.0), "K", "sensor offset"),)
    primary = "sensor_offset"
    default_magnitude = 3.0
    plausible = "calibration drift, dirty lens, reflections"

    def __init__(self, gain: bool = False) -> None:
        self.gain = bool(gain)
        if self.gain:
            self.parameters = SensorOffset.parameters + SensorGain.parameters

    def config(self) -> dict:
        return {"gain": True} if self.gain else {}

    def output(self, x: Context, signal: ca.SX) -> ca.SX:
        y = signal + x.p("sensor_offset")
        return y + x.p("sensor_gain") * signal if self.gain else y


@register
class SensorGain(Effect, Sensor):
    """Sensor gain error, y = (1 + g) T (a wrong emissivity setting scales the reading).

    On tread data alone it is almost entirely absorbed by p1 (which also scales
    the temperature excursions); a reference thermocouple reading separates it.
    """

    name = "sensor_gain"
    parameters = (Parameter("sensor_gain", 0.0, (-0.5, 0.5), "1", "relative gain error of the sensor"),)
    primary = "sensor_gain"
    default_magnitude = -0.03
    tread_identifiable = False
    plausible = "emissivity set for another compound or a worn, shiny tread"

    def output(self, x: Context, signal: ca.SX) -> ca.SX:
        return (1.0 + x.p("sensor_gain")) * signal


@register
class TrackTempOffset(Effect, Term):
    """The track under the tyre is hotter (or colder) than the track-temperature channel says.

    Q = G_track * dT_track into the tread, G_track = h_tt A_cp.  Plausible when the
    track sensor sits in the shade, on a different surface, or the rubbered race
    line runs hotter than the track at large.
    """

    name = "track_temp_offset"
    symbol = "Q_dTtrack"
    into = {"tread": +1}
    parameters = (Parameter("dT_track", 0.0, (-40.0, 40.0), "K", "track temperature under the tyre minus the channel"),)
    primary = "dT_track"
    default_magnitude = 8.0
    plausible = "track sensor in the shade or off the racing line"

    def heat(self, x: Context) -> ca.SX:
        return x.q("G_track") * x.p("dT_track")


@register
class TrackTempProfile(Effect, Term):
    """Track temperature varying with position on the lap (sun and shade, surface types).

    dT_track(s) = a cos(2 pi s / L) + b sin(2 pi s / L) with s the distance into the
    lap and L the lap length; Q = G_track * dT_track into the tread.  Plausible on
    tracks with shaded sections or different tarmac.
    """

    name = "track_temp_profile"
    symbol = "Q_Ttrack(s)"
    into = {"tread": +1}
    parameters = (
        Parameter("track_cos", 0.0, (-40.0, 40.0), "K", "track temperature, cosine of lap position"),
        Parameter("track_sin", 0.0, (-40.0, 40.0), "K", "track temperature, sine of lap position"),
    )
    primary = "track_cos"
    default_magnitude = 6.0
    plausible = "shaded sections, mixed surfaces, a hot pit straight"

    def __init__(self, lap_length: float = 4600.0) -> None:
        if not lap_length > 0:
            raise ModelError(f"track_temp_profile needs a positive lap length, got {lap_length}")
        self.lap_length = float(lap_length)
        super().__init__()

    def config(self) -> dict:
        return {"lap_length": self.lap_length}

    def configure(self, data: DataContext) -> "TrackTempProfile":
        data.require(self.name, "distance", "the position on the lap")
        if not (math.isfinite(data.lap_length) and data.lap_length > 0):
            raise NotApplicable(f"{self.name} needs the lap length; the distance channel gives none")
        return TrackTempProfile(lap_length=data.lap_length)

    def heat(self, x: Context) -> ca.SX:
        phase = 2 * ca.pi * x.u("distance") / self.lap_length
        return x.q("G_track") * (x.p("track_cos") * ca.cos(phase) + x.p("track_sin") * ca.sin(phase))


@register
class AmbientDrift(Effect, Term):
    """Air and track temperature drifting linearly in time from the start of the recording.

    dT(t) = rate * t for both; Q = (G_conv + G_track) * rate * t into the tread.
    Plausible over long stints when the sun comes out or sets and the logged
    temperatures are constants from a weather station.
    """

    name = "ambient_drift"
    symbol = "Q_drift"
    into = {"tread": +1}
    parameters = (Parameter("drift_rate", 0.0, (-0.1, 0.1), "K s^-1", "drift of air and track temperature"),)
    primary = "drift_rate"
    default_magnitude = 5e-3
    plausible = "long runs with changing weather, constant logged temperatures"

    def configure(self, data: DataContext) -> "AmbientDrift":
        data.require(self.name, "speed", "the convection it scales")
        return self

    def heat(self, x: Context) -> ca.SX:
        return (x.q("G_conv") + x.q("G_track")) * x.p("drift_rate") * x.u("time")


@register
class ConvectionScale(Effect, Term):
    """More (or less) forced convection than the flat-plate correlation of eq. 6 gives.

    Q = k_conv * G_conv * (T_tread - T_amb) as an extra loss: the convective loss is
    (1 + k_conv) times the model's.  Plausible in the wake of other cars, with
    wheel-rotation effects, brake-duct flow over the tyre.
    """

    name = "convection_scale"
    symbol = "Q_conv+"
    into = {"tread": -1}
    parameters = (Parameter("k_conv", 0.0, (-0.9, 5.0), "1", "extra convection as a share of eq. 6"),)
    primary = "k_conv"
    default_magnitude = 0.3
    plausible = "wake of other cars, rotation-enhanced or brake-duct cooling"

    def heat(self, x: Context) -> ca.SX:
        return x.p("k_conv") * x.q("G_conv") * (x.T_tread - x.u("ambient_temp"))


def names() -> list[str]:
    """Names of the library's effects."""
    return list(_REGISTRY)


def get(name: str, **config) -> Term | Sensor:
    """A fresh instance of a library effect (``config``: e.g. ``lap_length=4655`` for track_temp_profile),
    or a user's own term for ``path/to/file.py:Name`` (which runs that file: :func:`resolve`)."""
    if ":" in name:
        return resolve(name)
    return library(name, **config)


def library(name: str, **config) -> Term | Sensor:
    """A fresh instance of a library effect only: a name that is not in the library is refused, never run."""
    try:
        cls = _REGISTRY[name]
    except KeyError:
        import difflib

        close = difflib.get_close_matches(name, list(_REGISTRY), n=2)
        hint = f"; did you mean {' or '.join(close)}?" if close else ""
        raise ModelError(f"unknown effect {name!r}{hint} Known effects: {', '.join(_REGISTRY)}; "
                         "or give your own as path/to/file.py:Name") from None
    return cls(**config)


def effect_class(name: str) -> type:
    return _REGISTRY[name]


@dataclass(frozen=True)
class EffectInfo:
    name: str
    kind: str
    primary: str
    default_magnitude: float
    unit: str
    tread_identifiable: bool
    summary: str
    plausible: str


def info(name: str) -> EffectInfo:
    cls = _REGISTRY[name]
    unit = next((p.unit for p in cls.parameters if p.name == getattr(cls, "primary", "")), "")
    kind = "sensor" if issubclass(cls, Sensor) else "heat flow into " + "/".join(
        getattr(cls, "into", {}) if not isinstance(getattr(cls, "into", None), property) else ())
    doc = (cls.__doc__ or "").strip().splitlines()[0]
    return EffectInfo(name, kind, getattr(cls, "primary", ""), float(getattr(cls, "default_magnitude", 0.0)),
                      unit, bool(getattr(cls, "tread_identifiable", True)), doc, getattr(cls, "plausible", ""))
