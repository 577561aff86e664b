"""The text of ``discovered.py``: a discovered effect written as a ready ``Term`` or ``Sensor`` class.

A *term* (``kind="term"``) adds a tread heat flow, ``Q = sum_i k_i * feature_i`` [W]; a
*carcass* term (``kind="carcass"``) adds that heat to the carcass; a
*sensor* (``kind="sensor"``) adds an offset to the reading, ``y = T + sum_i k_i * feature_i``
[K].  Each coefficient and each shape value (a threshold, the edges of a stretch of
track) is one ``Parameter`` of the class, so ``tyrefit fit --add DIR/discovered.py:Name``
refits them.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from typing import Sequence

from ..exceptions import TyrefitError
from .features import Feature
from .units import unit_of

_PLACEHOLDER = re.compile(r"\{(\w+)\}")
#: the paper's terms by name, as a sensor's expression writes their heat (``Friction().heat(x)``)
SENSOR_FLOW_CLASSES = {"friction": "Friction", "convection": "Convection", "track_conduction": "TrackConduction",
                       "tread_carcass": "TreadCarcass", "deflection": "Deflection"}

#: class name of a discovered term or sensor
CLASS_NAME = "Discovered"
#: the forms a discovered effect is written in
KINDS = ("term", "carcass", "sensor")
#: the unit a coefficient multiplies its feature's unit into, by kind
COEFFICIENT_UNIT = {"term": "W", "carcass": "W", "sensor": "K"}
#: what the regression of each kind explains, for the written file's header
TARGET = {"term": "the missing tread heat", "carcass": "the missing carcass heat", "sensor": "the missed sensor reading"}
#: the left-hand side of a printed law, by kind
LAW_LHS = {"term": "Q = ", "carcass": "Q_carcass = ", "sensor": "reading = T_tread + "}


@dataclass(frozen=True)
class TermSpec:
    """What a discovered class is written from: a tread heat (``kind="term"``), a carcass heat
    (``kind="carcass"``) or a reading offset (``kind="sensor"``)."""

    corner: str
    features: tuple[Feature, ...]
    values: dict[str, float]
    bounds: dict[str, tuple[float, float]]
    kind: str = "term"
    #: the term's (sensor's) name in the model; default ``discovered_<corner>``
    name: str = ""

    @property
    def term_name(self) -> str:
        return self.name or f"discovered_{self.corner}"

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise TyrefitError(f"a discovered effect is a {' or a '.join(KINDS)}, not {self.kind!r}")


def coefficient_name(feature: Feature) -> str:
    return f"k_{feature.name}"


def coefficient_unit(feature: Feature, kind: str = "term") -> str:
    """The unit of a feature's coefficient: the form's unit over the feature's (pint for composed features)."""
    if feature.group == "composed":
        return unit_of(COEFFICIENT_UNIT[kind], divide=feature.unit)
    return f"{COEFFICIENT_UNIT[kind]} per {feature.unit}"


def printed(feature: Feature, values: dict[str, float] | None = None) -> str:
    """The feature's printed symbol (its name without one), shape values from ``values`` or its start."""
    given = {sp.name: sp.value for sp in feature.shape}
    given.update(values or {})
    return _PLACEHOLDER.sub(lambda m: f"{given.get(m.group(1), math.nan):.4g}", feature.symbol or feature.name)


def law(spec: "TermSpec") -> list[str]:
    """The discovered law in symbols and words, one line per coefficient and shape value, with units."""
    out = [LAW_LHS[spec.kind] + " + ".join(f"{coefficient_name(f)} * {printed(f, spec.values)}" for f in spec.features)]
    for f in spec.features:
        k = coefficient_name(f)
        out.append(f"{k} = {spec.values[k]:.4g} {coefficient_unit(f, spec.kind)}: {f.note or f.name}")
        out.extend(f"{sp.name} = {spec.values[sp.name]:.4g} {sp.unit}: {sp.description}" for sp in f.shape)
    return out


def _docstring(first: str, spec: "TermSpec") -> str:
    """A class docstring: ``first`` and the law (:func:`law`), safe inside triple quotes."""
    lines = "\n".join(f"    {line}" for line in law(spec))
    text = f"{first}\n\n{lines}\n    ".replace("\\", "/").replace('"', "'")
    return f'    """{text}"""\n'


def expression(features: Sequence[Feature]) -> str:
    """The heat flow (or reading offset) with named coefficients and shape values."""
    return " + ".join(f"{coefficient_name(f)} * ({f.source(symbolic=True)})" for f in features)


def class_source(spec: TermSpec, class_name: str = CLASS_NAME) -> str:
    """The text of the ``Term`` (or ``Sensor``) class of a discovered effect."""
    params = []
    for f in spec.features:
        k = coefficient_name(f)
        lo, hi = spec.bounds[k]
        params.append(f'        Parameter("{k}", {spec.values[k]!r}, ({lo!r}, {hi!r}), '
                      f'"{coefficient_unit(f, spec.kind)}", "{f.note}"),')
        for sp in f.shape:
            params.append(f'        Parameter("{sp.name}", {spec.values[sp.name]!r}, ({sp.bounds[0]!r}, '
                          f'{sp.bounds[1]!r}), "{sp.unit}", "{sp.description}"),')
    body = "\n            + ".join(f'x.p("{coefficient_name(f)}") * ({f.source(symbolic=True)})'
                                    for f in spec.features)
    summary = " + ".join(coefficient_name(f) + " * " + f.name for f in spec.features)
    if spec.kind == "sensor":
        doc = _docstring(f"Discovered sensor reading of corner {spec.corner}: the reading exceeds the tread by "
                         f"{summary}.", spec)
        head = f'class {class_name}(Sensor):\n{doc}\n    name = "{spec.term_name}"\n'
        method = f"    def output(self, x, signal):\n        return signal + ({body})\n"
    else:
        where = "carcass" if spec.kind == "carcass" else "tread"
        doc = _docstring(f"Discovered {where} heat of corner {spec.corner}: {summary}.", spec)
        head = f'class {class_name}(Term):\n{doc}\n    name = "{spec.term_name}"\n    into = {{"{where}": +1}}\n'
        method = f"    def heat(self, x):\n        return ({body})\n"
    return f"{head}    parameters = (\n{chr(10).join(params)}\n    )\n\n{method}"


def module_source(classes: Sequence[tuple[TermSpec, str]], header: str) -> str:
    """The text of a ``discovered.py`` holding the given (spec, class name) pairs."""
    blocks = "\n\n".join(class_source(spec, name) for spec, name in classes)
    used = sorted({cls for spec, _ in classes for f in spec.features for cls in SENSOR_FLOW_CLASSES.values()
                   if f"{cls}().heat(x)" in f.expr})
    terms = f"from tyrefit.model.terms import {', '.join(used)}\n" if used else ""
    return f'''"""{header}"""

import casadi as ca

from tyrefit.model import Parameter, Sensor, Term
{terms}

{blocks}'''


def term_source(corner: str, features: Sequence[Feature], values: dict[str, float],
                bounds: dict[str, tuple[float, float]], header: str, class_name: str = CLASS_NAME,
                kind: str = "term", name: str = "") -> str:
    """The text of a ``discovered.py`` holding one class, ``Discovered`` unless named."""
    spec = TermSpec(corner, tuple(features), dict(values), dict(bounds), kind, name)
    return module_source([(spec, class_name)], header)
