"""Fitting on derived wheel inputs, and how much of the parameters' uncertainty the car description causes.

:func:`fit_derived` derives the wheel inputs (:func:`tyrefit.vehicle.derive.derive`) and fits them; its
result's sources say which channels were estimated, so the parameter file records them
(``provenance.inputs[].derived``).

:func:`input_uncertainty` refits under perturbed car and tyre parameters, one at a time, each to
both ends of its range (:data:`~tyrefit.vehicle.uncertainty.PERTURBATIONS`: mass +-2 %, CoG height
+-10 %, aero (ClA and CdA together) +-10 %, roll-stiffness distribution +-10 %, peak slip angle +-15 %,
peak slip ratio +-20 %, slip-curve stiffness ratio +-15 %), and once with each other combined-slip
law, and reports per corner and parameter:

``value``, ``stderr``
    the fit with the car as described, and its statistical standard error;
``by_input``
    the value at the low and the high end of each perturbation, and ``combined_slip``: the value
    with each other law;
``half_ranges``
    per source, ``|high - low| / 2``; for the combined-slip law the largest change from the
    described law (a choice between laws has no centre: the band has to reach every law);
``input_spread``
    the root sum of squares of the half-ranges (each range read as one standard deviation, the
    sources independent);
``input_worst``
    the sum of the half-ranges (every source at the end of its range, to first order);
``input_dominant``
    the source with the largest half-range.

When no input was derived with the tyre model (every slip angle kinematic, from ``body_slip``, and every
slip ratio from a wheel speed) the tyre's ranges and the laws change nothing: they are not refitted,
their half-ranges are 0 and ``not_refitted`` lists them.

The result is a frozen :class:`InputUncertainty`; its ``to_dict()`` is plain numbers, strings and lists,
ready for a fit report (:func:`tyrefit.printfuncs.input_uncertainty_report`) or a YAML/JSON file.

:func:`fit_recordings` is the recipe ``tyrefit fit`` and ``tyrefit batch`` share, in this order: the
wheel inputs derived with the car (when one is given), the model (plus ``add``: library names or
``file.py:Name``) configured for the first recording and fitted, and on request the input
uncertainty; it returns a frozen :class:`FitRun` (``run.result.fitted`` is what is written).
"""

from __future__ import annotations

import dataclasses
import math
import os
from dataclasses import dataclass
from typing import Any, Callable, Iterable, Mapping, Sequence

from .exceptions import TyrefitError
from .fitting import FitOptions, FitResult, fit
from .io import load
from .io.schema import DERIVE_INPUTS, MODEL_INPUTS, split_column
from .io.telemetry import Telemetry
from .model import effects as fx
from .model.data import DataContext
from .model.model import ThermalModel
from .model.options import ModelOptions
from .printfuncs import input_uncertainty_report
from .vehicle.car import Car
from .vehicle.carfile import load_car
from .vehicle.derive import derive
from .vehicle.record import car_record
from .vehicle.uncertainty import LAW_KEY, PERTURBATIONS, TYRE_KEYS, other_laws, perturbed_car, with_law

__all__ = ["PERTURBATIONS", "FitComparison", "FitRun", "InputUncertainty", "compare_fits", "fit_derived",
           "fit_recordings", "input_uncertainty", "load_recordings", "model_for", "motion_only",
           "with_derived_sources"]


@dataclass(frozen=True)
class InputUncertainty:
    """What :func:`input_uncertainty` measured: its settings and, per corner, each parameter's spread."""

    #: relative half-range of each perturbed car or tyre parameter
    perturbations: Mapping[str, float]
    #: the combined-slip law as described (``described``) and the laws also refitted (``others``)
    combined_slip: Mapping[str, Any]
    #: number of fits run, the described car's included
    refits: int
    #: perturbations not refitted, because the derivation does not use the tyre
    not_refitted: tuple[str, ...]
    #: the channels that were derived
    derived_channels: tuple[str, ...]
    #: per corner: ``parameters`` (per parameter: value, stderr, input_spread, input_worst, input_dominant,
    #: half_ranges, by_input), ``rmse_C`` and ``rmse_by_input_C``
    corners: Mapping[str, Mapping[str, Any]]

    def to_dict(self) -> dict:
        return {"perturbations": dict(self.perturbations), "combined_slip": dict(self.combined_slip),
                "refits": self.refits, "not_refitted": list(self.not_refitted),
                "derived_channels": list(self.derived_channels),
                "corners": {c: dict(b) for c, b in self.corners.items()}}

    def report(self) -> str:
        """The text lines of a fit report (:func:`tyrefit.printfuncs.input_uncertainty_report`)."""
        return input_uncertainty_report(self.to_dict())


@dataclass(frozen=True)
class FitComparison:
    """:func:`compare_fits`: per corner, each parameter of the reference and the other fit
    (``true``, ``derived``, ``rel``, ``abs``), both RMSEs (``rmse_true``, ``rmse_derived``, ``rmse_rel``)
    and ``accepted``."""

    corners: Mapping[str, Mapping[str, Any]]

    @property
    def accepted(self) -> bool:
        """Whether every compared corner is accepted."""
        return all(e["accepted"] for e in self.corners.values())

    def to_dict(self) -> dict:
        return {c: dict(e) for c, e in self.corners.items()}

def with_derived_sources(result: FitResult, tels: Telemetry | Iterable[Telemetry], car: Car | None = None,
                         car_path: str | os.PathLike | None = None) -> FitResult:
    """``result`` whose ``sources`` also list each input's derived channels (``meta.derived``) and, with
    ``car``, the car description that derived them (:func:`tyrefit.vehicle.record.car_record`)."""
    tels = [tels] if isinstance(tels, Telemetry) else list(tels)
    record = car_record(car, car_path) if car is not None else None
    sources = []
    for s, t in zip(result.sources, tels):
        entry = {**s, "derived": dict(t.meta.derived)} if t.meta.derived else dict(s)
        if record is not None and t.meta.derived:
            entry["car"] = record
        sources.append(entry)
    return dataclasses.replace(result, sources=sources)


def fit_derived(tel: Telemetry, car: Car, *, car_path: str | os.PathLike | None = None, **fit_kwargs) -> FitResult:
    """Derive the wheel inputs ``tel`` lacks with ``car`` and fit (keyword arguments as :func:`tyrefit.fitting.fit`);
    the result's sources record the car (``car_path``: the file it was read from)."""
    derived = derive(tel, car)
    return with_derived_sources(fit(derived, **fit_kwargs), derived, car, car_path)


def input_uncertainty(tel: Telemetry, car: Car, *, names: Iterable[str] = ("p1", "p2", "p3"),
                      perturbations: Mapping[str, float] | None = None, laws: bool = True,
                      **fit_kwargs) -> InputUncertainty:
    """Spread of the fitted parameters under perturbed car and tyre parameters (module docstring).

    ``tel``: telemetry whose wheel inputs are (or are to be) derived; ``fit_kwargs`` go to every fit
    (``laps=``, ``corners=``, ``model=``, ...); ``laws``: also refit with the other combined-slip laws.
    """
    names = list(names)
    perturbations = dict(PERTURBATIONS if perturbations is None else perturbations)
    base = fit_derived(tel, car, **fit_kwargs)
    unused = [] if uses_tyre(base) else [k for k in perturbations if k in TYRE_KEYS] + ([LAW_KEY] if laws else [])
    ends: dict[str, tuple[FitResult, ...]] = {}
    for key, rel in perturbations.items():
        if key not in unused:
            ends[key] = tuple(fit_derived(tel, perturbed_car(car, key, 1.0 + sign * rel), **fit_kwargs)
                              for sign in (-1.0, 1.0))
    alternatives = other_laws(car) if laws and LAW_KEY not in unused else []
    by_law = {law: fit_derived(tel, with_law(car, law), **fit_kwargs) for law in alternatives}
    corners: dict[str, dict] = {}
    for c, f in base.corners.items():
        block: dict[str, dict] = {}
        for n in names:
            est = f.params[n]
            by_input: dict = {key: [float(r[c].params[n].value) for r in rs] for key, rs in ends.items()}
            halves = {key: abs(hi - lo) / 2.0 for key, (lo, hi) in by_input.items()} | dict.fromkeys(unused, 0.0)
            if by_law:
                by_input[LAW_KEY] = {law: float(r[c].params[n].value) for law, r in by_law.items()}
                halves[LAW_KEY] = max(abs(v - float(est.value)) for v in by_input[LAW_KEY].values())
            block[n] = {"value": float(est.value),
                        "stderr": None if est.stderr is None or not math.isfinite(est.stderr) else float(est.stderr),
                        "input_spread": math.sqrt(sum(x * x for x in halves.values())),
                        "input_worst": sum(halves.values()),
                        "input_dominant": max(halves, key=halves.get) if halves else None,
                        "half_ranges": halves, "by_input": by_input}
        rmse_by = {key: [float(r[c].rmse) for r in rs] for key, rs in ends.items()}
        rmse_by.update({f"{LAW_KEY}={law}": [float(r[c].rmse)] for law, r in by_law.items()})
        corners[c] = {"parameters": block, "rmse_C": float(f.rmse), "rmse_by_input_C": rmse_by}
    return InputUncertainty(perturbations={k: float(v) for k, v in perturbations.items()},
                            combined_slip={"described": car.tyre.combined_slip, "others": alternatives},
                            refits=1 + 2 * len(ends) + len(by_law), not_refitted=tuple(unused),
                            derived_channels=tuple(sorted(base.sources[0].get("derived", {}))), corners=corners)


def uses_tyre(result: FitResult) -> bool:
    """Whether the tyre model derived any input of ``result`` (not when every slip angle is kinematic and
    every slip ratio comes from a wheel speed: then the tyre's ranges change nothing and are not refitted)."""
    return any("tyre model" in how for s in result.sources for how in (s.get("derived") or {}).values())


def motion_only(tel: Telemetry, keep: Iterable[str] = ("accel_x", "accel_y")) -> Telemetry:
    """``tel`` as a logger without wheel-force channels records it: the wheel inputs
    (:data:`~tyrefit.io.schema.MODEL_INPUTS`) and the motion channels not in ``keep`` (base names of
    :data:`~tyrefit.io.schema.DERIVE_INPUTS`) removed."""
    keep = set(keep)
    drop = [c for c in tel.data.columns if (b := split_column(c)[0]) in MODEL_INPUTS
            or (b in DERIVE_INPUTS and b not in keep)]
    meta = dataclasses.replace(tel.meta, derived={})
    return Telemetry(tel.data.drop(columns=drop), tel.measured, tel.flags, meta)


def compare_fits(reference: FitResult, other: FitResult, *, names: Iterable[str] = ("p1", "p2", "p3"),
                 rel_tol: float = 0.05, abs_tol: Mapping[str, float] | None = None, rmse_tol: float = 0.20) -> FitComparison:
    """Per corner: each parameter of ``reference`` and ``other`` with their relative and absolute
    difference, both RMSEs, and ``accepted``: every parameter within ``rel_tol`` (or, for those in
    ``abs_tol``, default ``{"p2": 0.003}``, within that absolute difference) and the RMSE within
    ``rmse_tol`` of the reference's."""
    abs_tol = {"p2": 0.003} if abs_tol is None else dict(abs_tol)
    out: dict[str, dict] = {}
    for c, ref in reference.corners.items():
        if c not in other.corners:
            continue
        f = other.corners[c]
        entry: dict = {}
        ok = True
        for n in names:
            a, b = float(ref.params[n].value), float(f.params[n].value)
            rel = (b - a) / a if a else math.copysign(math.inf, b - a) if b != a else 0.0
            entry[n] = {"true": a, "derived": b, "rel": rel, "abs": b - a}
            ok &= abs(b - a) <= abs_tol[n] if n in abs_tol else abs(rel) <= rel_tol
        entry.update(rmse_true=float(ref.rmse), rmse_derived=float(f.rmse), rmse_rel=float(f.rmse / ref.rmse - 1.0))
        entry["accepted"] = bool(ok and entry["rmse_rel"] <= rmse_tol)
        out[c] = entry
    return FitComparison(out)


# ----------------------------------------------------------------- the fit recipe
@dataclass(frozen=True)
class FitRun:
    """A fit as ``tyrefit fit`` runs it: the recordings as loaded and as fitted, the fit, the spread."""

    #: the recordings as loaded
    recorded: tuple[Telemetry, ...]
    #: the recordings as fitted (with the derived wheel inputs when a car was given)
    telemetry: tuple[Telemetry, ...]
    result: FitResult
    #: :func:`tyrefit.derived_fit.input_uncertainty`'s report, or None when not asked for
    input_uncertainty: InputUncertainty | None = None

    def to_dict(self) -> dict:
        return {"fit": self.result.to_dict(),
                "input_uncertainty": None if self.input_uncertainty is None else self.input_uncertainty.to_dict()}


def load_recordings(paths: Sequence[str | os.PathLike], channel_map: str | None = None, *,
                    derived: bool = False) -> list[Telemetry]:
    """Load every recording; ``derived``: the wheel inputs will be derived, so only speed and the tread
    readings are required."""
    return [load(p, channel_map, inputs=DERIVE_INPUTS if derived else MODEL_INPUTS) for p in paths]


def model_for(tel: Telemetry, add: Iterable[str] = (), options: ModelOptions | None = None) -> ThermalModel:
    """The baseline model plus the effects ``add`` (library names or ``file.py:Name``), configured for
    ``tel``, with the model ``options``."""
    data = DataContext.of(tel)
    extra = [fx.get(spec).configure(data) for spec in add]
    model = ThermalModel().add(*extra) if extra else ThermalModel()
    return model.with_options(options) if options is not None else model


def fit_recordings(recorded: Sequence[Telemetry], *, car: Car | str | os.PathLike | None = None,
                   add: Iterable[str] = (), model_options: ModelOptions | None = None,
                   corners: Iterable[str] | None = None, laps: Iterable[int] | None = None,
                   options: FitOptions | None = None, uncertainty: bool = False,
                   progress: Callable[[str], None] | None = None) -> FitRun:
    """The fit recipe of ``tyrefit fit`` and ``tyrefit batch``: derive the wheel inputs with ``car`` (a
    :class:`~tyrefit.vehicle.car.Car` or a car file), build the model (plus ``add``, configured for the
    first recording), fit (the sources recording the derived channels and the car), and with ``uncertainty``
    refit under perturbed car and tyre parameters."""
    if not recorded:
        raise TyrefitError("no recording to fit")
    if uncertainty and car is None:
        raise TyrefitError("--input-uncertainty needs --car: it refits under perturbed car parameters")
    car_path = None if car is None or isinstance(car, Car) else car
    car = load_car(car) if car_path is not None else car
    tels = list(recorded) if car is None else [derive(t, car) for t in recorded]
    model = model_for(tels[0], add, model_options)
    laps = list(laps) if laps is not None else None
    corners = list(corners) if corners is not None else None
    options = options or FitOptions()
    result = fit(tels, model=model, corners=corners, laps=laps, options=options, progress=progress)
    if car is not None:
        result = with_derived_sources(result, tels, car, car_path)
    spread = None
    if uncertainty:
        spread = input_uncertainty(recorded[0], car, corners=corners, laps=laps, model=model, options=options)
    return FitRun(tuple(recorded), tuple(tels), result, spread)
