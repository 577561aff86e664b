"""The result of discovery for one corner: what was found, refitted and judged on held-out laps."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from .discovered_source import LAW_LHS, TermSpec, coefficient_name, coefficient_unit, law

__all__ = ["Discovery"]


@dataclass(frozen=True)
class Discovery:
    """What :func:`discover` found for one corner (``summary()`` is its JSON block)."""

    corner: str
    #: the heat flow (``kind="term"``) or the reading's offset (``kind="sensor"``) with named
    #: coefficients, e.g. ``k_load_sq * ((x.q("fz_pos") / 1000.0) ** 2)``
    expression: str
    class_name: str
    file: str | None
    #: the selected features' names (library names)
    features: tuple[str, ...]
    #: channels the selected features read
    channels: tuple[str, ...]
    #: coefficients and shape values after the refit, by parameter name
    coefficients: dict[str, float]
    #: coefficients from the sparse regression (the refit's start)
    regression_coefficients: dict[str, float]
    refit_rmse_C: float
    holdout_rmse_C: float
    baseline_rmse_C: float
    baseline_holdout_rmse_C: float
    noise_floor_C: float
    kept: bool
    why: str
    cv_error_W: float = math.nan
    cv_error_empty_W: float = math.nan
    fit_laps: tuple[int, ...] = ()
    holdout_laps: tuple[int, ...] = ()
    #: features the regression chose that the refit left with a negligible share of the heat
    dropped: tuple[str, ...] = ()
    #: "term" (a tread heat), "carcass" (a carcass heat) or "sensor" (an offset of the reading): the form written
    kind: str = "term"
    #: lap-wise cross-validated error of each form on what the reading misses [degC]:
    #: {"term": ..., "carcass": ..., "sensor": ..., "none": ...} (the lowest of the forms is the one written)
    form_cv_error_C: dict[str, float] = field(default_factory=dict)
    #: what the class is written from (None when nothing was refitted)
    spec: TermSpec | None = field(default=None, repr=False, compare=False)
    #: when the folder had a ``discovered.py`` already: that it was kept, and where the term went instead
    file_note: str = ""
    #: per form ("term", "sensor"): how many composed features were generated and how many passed the screen
    library: dict[str, dict[str, int]] = field(default_factory=dict)
    #: the best explanation without the chosen features (its features, printed law, cross-validated error
    #: in the form's unit, W or degC), at the library's shapes
    runner_up: dict = field(default_factory=dict)
    #: the recording's channels derived from the car's motion (estimated, not measured)
    estimated_inputs: tuple[str, ...] = ()
    #: standard errors of the refitted coefficients and shape values (None where the fit gave none)
    stderr: dict[str, float | None] = field(default_factory=dict)
    #: every round of discovery (the first, and those run on what a kept effect left)
    rounds: tuple[dict, ...] = ()
    #: kept rounds of the other form (a sensor beside a term, or the reverse), written as classes
    #: ``<class_name>_2``, ... beside the main one
    companions: tuple[TermSpec, ...] = field(default=(), repr=False, compare=False)
    #: the held-out laps' residuals (model - measured) without and with the effect, for the report's figure:
    #: {"baseline": {"time": [...], "residual": [...]}, "discovered": {...}}
    holdout_series: dict = field(default_factory=dict, repr=False, compare=False)
    #: every value of the refit (p1-p3 with the effect's), and their standard errors
    refit_values: dict[str, float] = field(default_factory=dict, repr=False, compare=False)
    refit_stderr: dict[str, float | None] = field(default_factory=dict, repr=False, compare=False)

    @property
    def specs(self) -> tuple[TermSpec, ...]:
        """The written effects: the main class's and its companions'."""
        return ((self.spec,) if self.spec is not None else ()) + tuple(self.companions)

    @property
    def classes(self) -> tuple[str, ...]:
        """The class names in ``file``: the main one, then its companions'."""
        return (self.class_name, *(f"{self.class_name}_{i + 2}" for i in range(len(self.companions))))

    @property
    def units(self) -> dict[str, str]:
        """The unit of every coefficient and shape value, by parameter name."""
        units: dict[str, str] = {}
        for spec in self.specs:
            for f in spec.features:
                units[coefficient_name(f)] = coefficient_unit(f, spec.kind)
                units.update({sp.name: sp.unit for sp in f.shape})
        return units

    @property
    def law_lhs(self) -> str:
        """The left-hand side of the printed law: ``Q = ``, ``Q_carcass = `` or ``reading = T_tread + ``."""
        return LAW_LHS[self.kind]

    @property
    def law(self) -> list[str]:
        """The law in symbols and words with the refitted values and units (:func:`~.discovered_source.law`)."""
        return [line for spec in self.specs for line in law(spec)]

    def describe(self) -> str:
        """Plain text: the expression, its named coefficients and the held-out verdict."""
        if not self.features:
            return f"corner {self.corner}: nothing discovered ({self.why}){self._notes()}"
        units = self.units

        def one(k: str, v: float) -> str:
            se = self.stderr.get(k)
            pm = f" +- {se:.2g}" if se is not None and math.isfinite(se) else ""
            return f"{k} = {v:.6g}{pm} {units.get(k, '')}".rstrip()

        values = ", ".join(one(k, v) for k, v in self.coefficients.items())
        verdict = "kept" if self.kept else "NOT kept"
        lhs = {"sensor": "reading = T_tread + ", "carcass": "Q_carcass = "}.get(self.kind, "Q_discovered = ")
        words = f"\n  law: {self.law[0]}" if self.law else ""
        return (f"corner {self.corner}: {lhs}{self.expression}{words}\n  {values}\n"
                f"  refit RMSE {self.refit_rmse_C:.3f} degC (baseline {self.baseline_rmse_C:.3f}), held-out "
                f"{self.holdout_rmse_C:.3f} degC (baseline {self.baseline_holdout_rmse_C:.3f}, noise floor "
                f"{self.noise_floor_C:.3f}): {verdict}: {self.why}{self._notes()}")

    def _notes(self) -> str:
        out = ""
        if self.library:
            out += "\n  composed library: " + "; ".join(f"{form} {v['generated']} generated, {v['surviving']} past "
                                                       "the screen" for form, v in self.library.items())
        if self.runner_up:
            out += f"\n  runner-up: {self.runner_up['law']} (cross-validated error {self.runner_up['cv_error']:.4g})"
        if len(self.rounds) > 1:
            out += "\n  rounds: " + "; ".join(f"{r['round']}: {r['kind']} {'kept' if r['kept'] else 'not kept'}, "
                                               f"held-out {r['holdout_rmse_C']:.3f} degC" for r in self.rounds)
        if self.estimated_inputs:
            out += (f"\n  estimated inputs (derived from the car's motion, not measured): "
                    f"{', '.join(self.estimated_inputs)}; an error there can read as missing physics")
        return out

    def summary(self) -> dict:
        return {"kind": self.kind, "expression": self.expression, "file": self.file, "class": self.class_name,
                "refit_rmse_C": self.refit_rmse_C, "holdout_rmse_C": self.holdout_rmse_C,
                "baseline_holdout_rmse_C": self.baseline_holdout_rmse_C, "noise_floor_C": self.noise_floor_C,
                "kept": self.kept, "why": self.why, "features": list(self.features),
                "coefficients": dict(self.coefficients), "fit_laps": list(self.fit_laps),
                "holdout_laps": list(self.holdout_laps), "form_cv_error_C": dict(self.form_cv_error_C),
                "file_note": self.file_note, "library": {k: dict(v) for k, v in self.library.items()},
                "units": self.units, "stderr": dict(self.stderr), "law": self.law, "runner_up": dict(self.runner_up),
                "estimated_inputs": list(self.estimated_inputs), "rounds": [dict(r) for r in self.rounds],
                "classes": list(self.classes)}
