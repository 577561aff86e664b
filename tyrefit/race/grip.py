"""Tyre grip as a smooth surface mu(T_tread, wear), and tyre compounds loaded from YAML.

The paper (West & Limebeer 2020, section 2.3, Figs. 3-5) gives only the shapes;
the functions and their parameters here are our choice.  The grip factor
multiplies the friction coefficient of the car's tyre (the friction circle
radius ``factor * mu(Fz) * Fz``)::

    factor(T, w) = peak * f_T(T) * f_w(w)

Temperature (Fig. 3): a window of maximum grip ``[T_lo, T_hi]`` with Gaussian
fall-offs of different widths on the cold and the hot side, above a floor::

    f_T(T) = floor + (1 - floor) * exp(-(pos(T_lo - T) / cold_width)^2
                                       - (pos(T - T_hi) / hot_width)^2)

with the smooth ``pos(d) = (d + sqrt(d^2 + eps)) / 2`` (eps in degC^2), so f_T
is 1 to within 1e-5 inside the window and 2e-4 at its edges and infinitely differentiable.

Wear (Fig. 4): new tyres are not fully cured, grip first rises with wear to a
peak, then falls at a roughly constant rate, and faster towards the end of the
tyre's life::

    g(w)   = 1 - cure_drop exp(-w / cure_mm) - slope_per_mm w - end_drop (w / life_mm)^end_power
    f_w(w) = smax(g(w) / max_w g, wear_floor)

normalised so that its peak is exactly 1 (the peak and its wear ``w_peak`` are
computed once when the compound is made) and bounded below by ``wear_floor``
(a worn-out tyre keeps some grip; ``smax(a, b) = (a + b + sqrt((a - b)^2 +
0.01^2)) / 2``, so the grip never turns negative however far the optimiser's
iterates wear the tyre).  Wear ``w`` is in mm of tread lost
(see :mod:`tyrefit.race.wear`); negative wear is clamped smoothly to 0 in the
power term.

The surface (Fig. 5) is the product: slices at constant wear are Fig. 3 scaled,
slices at constant temperature Fig. 4 scaled.

Compounds
---------
A :class:`Compound` bundles a :class:`GripModel` and a
:class:`~tyrefit.race.wear.WearModel`.  Bundled compounds live in
``tyrefit/data/compounds/<name>.yaml`` (``supersoft``, ``medium``);
:func:`load_compound` takes a bundled name or a path to a YAML file of the same
layout (see the bundled files).  :func:`compound_figure` draws Figs. 3-5 for a
compound.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields
from functools import cached_property
from importlib import resources
from pathlib import Path
from typing import Any, Mapping

import casadi as ca
import numpy as np
import yaml

from ..exceptions import TyrefitError
from ..model.terms import smooth_pos
from ..yamlfile import parse_yaml, read_yaml_file
from .wear import WearModel

__all__ = ["GripModel", "Compound", "CompoundError", "load_compound", "compound_names", "compound_figure"]


class CompoundError(TyrefitError):
    """A compound name is unknown or a compound file is malformed."""


def _is_casadi(*values: Any) -> bool:
    return any(isinstance(v, (ca.SX, ca.MX, ca.DM)) for v in values)


def _exp(x):
    return ca.exp(x) if _is_casadi(x) else np.exp(x)


def _sqrt(x):
    return ca.sqrt(x) if _is_casadi(x) else np.sqrt(x)


@dataclass(frozen=True)
class GripModel:
    """Parameters of the grip surface (see the module docstring for the formulas).

    Attributes
    ----------
    peak [-]:
        grip factor at the best temperature and wear (relative to the car's tyre).
    t_lo, t_hi [degC]:
        window of maximum grip.
    cold_width, hot_width [degC]:
        Gaussian widths of the fall-off below ``t_lo`` and above ``t_hi``.
    floor [-]:
        share of the grip left far outside the window.
    eps [degC^2]:
        smoothing of ``pos``.
    cure_drop [-], cure_mm [mm]:
        grip deficit of a new tyre and the wear over which it cures.
    slope_per_mm [1/mm]:
        steady loss of grip with wear.
    end_drop [-], life_mm [mm], end_power [-]:
        extra loss ``end_drop`` reached at ``life_mm``, growing as ``w^end_power``.
    wear_floor [-]:
        wear factor of a worn-out tyre (smooth lower bound).
    """

    peak: float = 1.0
    t_lo: float = 90.0
    t_hi: float = 105.0
    cold_width: float = 60.0
    hot_width: float = 30.0
    floor: float = 0.5
    eps: float = 1.0
    cure_drop: float = 0.03
    cure_mm: float = 0.15
    slope_per_mm: float = 0.01
    end_drop: float = 0.1
    life_mm: float = 3.0
    end_power: float = 4.0
    wear_floor: float = 0.5

    def __post_init__(self) -> None:
        bad = [f.name for f in fields(self)
               if not (isinstance(getattr(self, f.name), (int, float)) and math.isfinite(getattr(self, f.name)))]
        if bad:
            raise CompoundError(f"grip parameter(s) {bad} must be finite numbers")
        checks = {
            "peak": 0 < self.peak <= 3, "t_hi": self.t_hi >= self.t_lo, "cold_width": self.cold_width > 0,
            "hot_width": self.hot_width > 0, "floor": 0 <= self.floor < 1, "eps": self.eps > 0,
            "cure_drop": 0 <= self.cure_drop < 0.5, "cure_mm": self.cure_mm > 0,
            "slope_per_mm": self.slope_per_mm >= 0, "end_drop": 0 <= self.end_drop < 1,
            "life_mm": self.life_mm > 0, "end_power": self.end_power >= 1,
            "wear_floor": 0 <= self.wear_floor < 1,
        }
        wrong = [k for k, ok in checks.items() if not ok]
        if wrong:
            raise CompoundError("grip parameter(s) out of range: " + ", ".join(f"{k}={getattr(self, k)!r}" for k in wrong)
                                + " (peak in (0, 3], t_hi >= t_lo, widths/eps/cure_mm/life_mm > 0, floor and drops "
                                  "in [0, 1), end_power >= 1)")

    # --------------------------------------------------------------- factors
    def temperature_factor(self, t_tread):
        """f_T(T) in [floor, 1] (Fig. 3)."""
        cold = smooth_pos(self.t_lo - t_tread, math.sqrt(self.eps)) / self.cold_width
        hot = smooth_pos(t_tread - self.t_hi, math.sqrt(self.eps)) / self.hot_width
        return self.floor + (1.0 - self.floor) * _exp(-(cold * cold) - hot * hot)

    def _raw_wear(self, wear):
        w_pos = smooth_pos(wear, 1e-3)
        return (1.0 - self.cure_drop * _exp(-wear / self.cure_mm) - self.slope_per_mm * wear
                - self.end_drop * (w_pos / self.life_mm) ** self.end_power)

    @cached_property
    def _wear_peak(self) -> tuple[float, float]:
        w = np.linspace(0.0, 2.0 * self.life_mm, 20001)
        g = self._raw_wear(w)
        i = int(np.argmax(g))
        return float(w[i]), float(g[i])

    @property
    def wear_at_peak(self) -> float:
        """Wear [mm] at which the grip peaks (end of curing)."""
        return self._wear_peak[0]

    def wear_factor(self, wear):
        """f_w(w), peak 1, floor ``wear_floor`` (Fig. 4); ``wear`` in mm."""
        f = self._raw_wear(wear) / self._wear_peak[1]
        d = f - self.wear_floor
        return 0.5 * (f + self.wear_floor + _sqrt(d * d + 1e-4))

    def factor(self, t_tread, wear):
        """The grip factor ``peak * f_T(T) * f_w(w)`` (Fig. 5); floats, arrays or CasADi symbols."""
        return self.peak * self.temperature_factor(t_tread) * self.wear_factor(wear)

    def as_dict(self) -> dict[str, float]:
        return {f.name: float(getattr(self, f.name)) for f in fields(self)}


@dataclass(frozen=True)
class Compound:
    """A tyre compound: its grip surface and its wear constants."""

    name: str
    grip: GripModel
    wear: WearModel
    description: str = ""
    source: str = field(default="", compare=False)

    def as_dict(self) -> dict:
        return {"name": self.name, "description": self.description, "grip": self.grip.as_dict(),
                "wear": self.wear.as_dict()}


# ------------------------------------------------------------------ loading
_GRIP_KEYS = {f.name for f in fields(GripModel)}


def compound_names() -> list[str]:
    """Names of the bundled compounds."""
    folder = resources.files("tyrefit") / "data" / "compounds"
    return sorted(p.name[:-5] for p in folder.iterdir() if p.name.endswith(".yaml"))


def load_compound(name_or_path: str | Path) -> Compound:
    """A bundled compound by name (``"supersoft"``) or a compound YAML file by path."""
    text_path = str(name_or_path)
    if text_path in compound_names():
        ref = resources.files("tyrefit") / "data" / "compounds" / f"{text_path}.yaml"
        where = f"compound {text_path!r}"
        try:
            data = parse_yaml(ref.read_text(encoding="utf-8"), where, CompoundError)
        except yaml.YAMLError as exc:
            raise CompoundError(f"{where}: not valid YAML ({str(exc).splitlines()[0]})") from None
    else:
        p = Path(text_path)
        if not p.exists():
            raise CompoundError(f"unknown compound {text_path!r}: use one of {', '.join(compound_names())} "
                                "or the path of a compound YAML file")
        where = str(p)
        data = read_yaml_file(p, "compound file", CompoundError)
    return compound_from_mapping(data, where=where)


def compound_from_mapping(data: Any, where: str = "compound") -> Compound:
    """Build a compound from the YAML layout (``name``, ``description``, ``grip``, ``wear``)."""
    if not isinstance(data, Mapping):
        raise CompoundError(f"{where}: expected a mapping with name, grip, wear")
    for key in ("name", "grip", "wear"):
        if key not in data:
            raise CompoundError(f"{where}: missing key {key!r}")
    grip = data["grip"]
    if not isinstance(grip, Mapping):
        raise CompoundError(f"{where}: grip must be a mapping")
    g: dict[str, float] = {}
    for k, v in grip.items():
        if k == "window_C":
            if not (isinstance(v, (list, tuple)) and len(v) == 2):
                raise CompoundError(f"{where}: grip.window_C must be [low, high] in degC")
            g["t_lo"], g["t_hi"] = v
        elif k in ("cold_width_C", "hot_width_C"):
            g[k[:-2]] = v
        elif k == "wear_curve":
            if not isinstance(v, Mapping):
                raise CompoundError(f"{where}: grip.wear_curve must be a mapping")
            g.update(v)
        else:
            g[k] = v
    unknown = set(g) - _GRIP_KEYS
    if unknown:
        raise CompoundError(f"{where}: unknown grip key(s) {sorted(unknown)}; known: {sorted(_GRIP_KEYS)}")
    try:
        grip_model = GripModel(**{k: float(v) for k, v in g.items()})
    except (TypeError, ValueError):
        raise CompoundError(f"{where}: grip values must be numbers") from None
    except CompoundError as exc:
        raise CompoundError(f"{where}: {exc}") from None
    wear = data["wear"]
    if not isinstance(wear, Mapping):
        raise CompoundError(f"{where}: wear must be a mapping of Table A.3 constants")
    from ..exceptions import ModelError

    try:
        wear_model = WearModel.from_mapping(wear, where=f"{where}: wear")
    except ModelError as exc:
        raise CompoundError(str(exc)) from None
    return Compound(str(data["name"]), grip_model, wear_model, str(data.get("description", "")), where)


# ------------------------------------------------------------------ plots
def compound_figure(compounds: Compound | list[Compound], *, wear_max: float | None = None):
    """Figs. 3-5 of the paper for one or more compounds: f_T(T), f_w(w), and the surface of the first."""
    import matplotlib

    from matplotlib.figure import Figure

    comps = [compounds] if isinstance(compounds, Compound) else list(compounds)
    fig = Figure(figsize=(13, 4.0), layout="constrained")
    ax1, ax2, ax3 = fig.subplots(1, 3)
    T = np.linspace(30.0, 150.0, 241)
    wmax = wear_max or max(1.3 * c.grip.life_mm for c in comps)
    W = np.linspace(0.0, wmax, 241)
    for c in comps:
        g = c.grip
        line, = ax1.plot(T, g.peak * g.temperature_factor(T), label=c.name)
        ax1.axvspan(g.t_lo, g.t_hi, color=line.get_color(), alpha=0.12)
        ax2.plot(W, g.peak * g.wear_factor(W), color=line.get_color(), label=c.name)
        ax2.axvline(g.wear_at_peak, color=line.get_color(), ls=":", lw=0.8)
    ax1.set(xlabel="tread temperature [°C]", ylabel="grip factor [-]", title="temperature (cf. Fig. 3)")
    ax2.set(xlabel="wear [mm]", ylabel="grip factor [-]", title="wear (cf. Fig. 4)")
    ax1.legend(fontsize=8)
    ax2.legend(fontsize=8)
    c0 = comps[0]
    TT, WW = np.meshgrid(T, W)
    cs = ax3.contourf(TT, WW, c0.grip.factor(TT, WW), levels=20, cmap=matplotlib.colormaps["viridis"])
    fig.colorbar(cs, ax=ax3, label="grip factor [-]")
    ax3.set(xlabel="tread temperature [°C]", ylabel="wear [mm]", title=f"{c0.name}: surface (cf. Fig. 5)")
    return fig
