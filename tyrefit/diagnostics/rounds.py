"""Rounds of discovery: what a kept effect leaves is searched again, and the rounds join one written effect.

:func:`~.discover.discover` runs a round, and another on the baseline with the kept effect while the
held-out laps stay above the noise floor.  A kept round of the same form joins the main class (its
features added, every coefficient at the last round's refit); one of the other form becomes a
companion class (``<Class>_2``) in the same file.
"""

from __future__ import annotations

from dataclasses import replace
from typing import Sequence

import numpy as np

from .discovered_source import TARGET, TermSpec, coefficient_name, expression
from .discovery import Discovery
from .features import Feature

__all__ = ["header", "merged", "named", "param_names", "revalued", "round_summary", "with_shape"]


def header(d: Discovery) -> str:
    return (f"Discovered by tyrefit (sparse regression of {TARGET[d.kind]}), corner {d.corner}, fit laps {list(d.fit_laps)}, "
            f"held-out laps {list(d.holdout_laps)}.")


def round_summary(r: int, d: Discovery) -> dict:
    return {"round": r, "kind": d.kind, "expression": d.expression, "features": list(d.features),
            "holdout_rmse_C": d.holdout_rmse_C, "baseline_holdout_rmse_C": d.baseline_holdout_rmse_C,
            "kept": d.kept, "why": d.why}


def param_names(features: Sequence[Feature]) -> set[str]:
    """The parameter names of ``features``' coefficients and shape values."""
    return {n for f in features for n in [coefficient_name(f), *(sp.name for sp in f.shape)]}


def merged(first: Discovery, nxt: Discovery, r: int, join: bool = True) -> Discovery:
    """One effect of both rounds' features (``join``; else ``first``'s alone, ``nxt`` a companion class), at
    the last round's refitted values (``first`` was refitted again there, with the new features)."""
    feats = tuple(with_shape(f, nxt.refit_values) for f in first.spec.features)
    feats += nxt.spec.features if join else ()
    keys = [k for f in feats for k in [coefficient_name(f), *(sp.name for sp in f.shape)]]
    values = {k: nxt.refit_values[k] for k in keys}
    spec = TermSpec(first.corner, feats, values, {**first.spec.bounds, **nxt.spec.bounds}, first.kind,
                    first.spec.name)
    return replace(first, expression=expression(feats), features=tuple(f.name for f in feats),
                   channels=tuple(sorted({ch for f in feats for ch in f.channels})), coefficients=values,
                   stderr={k: nxt.refit_stderr.get(k) for k in [*keys, *nxt.spec.values]},
                   refit_rmse_C=nxt.refit_rmse_C, holdout_rmse_C=nxt.holdout_rmse_C,
                   why=f"{nxt.why} in round {r} (before: {first.why})", spec=spec, refit_values=nxt.refit_values,
                   refit_stderr=nxt.refit_stderr, dropped=first.dropped + nxt.dropped,
                   holdout_series={"baseline": first.holdout_series.get("baseline", {}),
                                   "discovered": nxt.holdout_series.get("discovered", {})})


def named(main: TermSpec, companions: Sequence[TermSpec], class_name: str) -> list[tuple[TermSpec, str]]:
    """The classes of one corner's effect: the main one ``class_name``, the others ``class_name_2`` ..."""
    return [(main, class_name), *((sp, f"{class_name}_{i + 2}") for i, sp in enumerate(companions))]


def revalued(spec: TermSpec, values: dict[str, float]) -> TermSpec:
    """``spec`` at the refitted ``values`` (its features' shapes moved along)."""
    feats = tuple(with_shape(f, values) for f in spec.features)
    return replace(spec, features=feats, values={k: values.get(k, v) for k, v in spec.values.items()})


def with_shape(feature: Feature, shape: dict[str, float]) -> Feature:
    """``feature`` with its shape parameters starting at the values in ``shape``."""
    if not feature.shape:
        return feature
    new = tuple(sp.with_(value=float(np.clip(shape.get(sp.name, sp.value), *sp.bounds))) for sp in feature.shape)
    return replace(feature, shape=new)
