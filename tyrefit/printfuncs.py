"""Plain-text reports, fed by the results' ``to_dict()`` (as lmfit's ``printfuncs``).

:func:`fit_report` is what ``CornerFit.fit_report()`` and ``FitResult.fit_report()``
print.  It reads only plain dicts, so a fit written to YAML and read back, or sent
over the wire by a batch, prints the same.
"""

from __future__ import annotations

import math


def _num(v: float | None, spec: str) -> str:
    """``v`` formatted, or "n/a" when a file does not record it."""
    return "n/a" if v is None else format(v, spec)


def _correlation_pairs(corr: dict, min_correl: float) -> list[tuple[float, str, str, float]]:
    names, matrix = corr["names"], corr["matrix"]
    pairs = []
    for i in range(len(names)):
        for j in range(i + 1, len(names)):
            r = matrix[i][j]
            if r is not None and math.isfinite(r) and abs(r) >= min_correl:
                pairs.append((abs(r), names[i], names[j], r))
    return sorted(pairs, reverse=True)


def corner_report(corner: str, d: dict, min_correl: float = 0.3) -> str:
    """One corner's fit (a corner block: ``CornerFit.to_dict()`` or a parameter file's) as text:
    statistics, variables, correlations."""
    s = d["fit"]
    lines = [f"[[Corner {corner}]]",
             f"    converged:  {s.get('converged')} ({s.get('message', '')})",
             f"    samples:    {s.get('n_samples')}",
             f"    RMSE:       {_num(s.get('rmse_C'), '.3f')} degC   bias {_num(s.get('bias_C'), '+.3f')} degC   "
             f"max |error| {_num(s.get('max_error_C'), '.3f')} degC",
             f"    evaluations: {s.get('nfev')}"]
    if s.get("per_lap_rmse_C"):
        lines.append("    per lap RMSE: " + ", ".join(f"{k}: {v:.3f}" for k, v in s["per_lap_rmse_C"].items()))
    lines.append("[[Variables]]")
    for name, e in d["parameters"].items():
        se = e["stderr"]
        if se is not None and math.isfinite(se):
            rel = f" ({100 * se / abs(e['value']):.2f}%)" if e["value"] else ""
            unc = f" +/- {se:.4g}{rel}"
        else:
            unc = f" ({e['note']})" if e.get("note") else ""
        lines.append(f"    {name:<12s} {e['value']:12.6g}{unc}  [{e['unit']}]")
    for i, st in enumerate(d.get("runs") or [d["initial_state"]]):
        lines.append(f"    run {i + 1} initial: tread {st['tread_temp_C']:.2f} degC, "
                     f"carcass {st['carcass_temp_C']:.2f} degC")
    corr = d.get("correlation") or {"names": [], "matrix": [], "condition_number": None}
    cond = corr["condition_number"]
    lines.append(f"[[Correlations]] (unreported correlations are < {min_correl:.3f}; "
                 f"condition number {cond if cond is None else format(cond, '.3g')})")
    for _, a, b, r in _correlation_pairs(corr, min_correl):
        lines.append(f"    C({a}, {b}) = {r:+.4f}")
    return "\n".join(lines)


def fit_report(d: dict, min_correl: float = 0.3) -> str:
    """A whole fit (``FitResult.to_dict()``, or a parameter file's layout): every corner, then the corners
    skipped and why."""
    parts = [corner_report(c, block, min_correl) for c, block in d["corners"].items()]
    parts += [f"[[Corner {c}]] skipped: {why}" for c, why in d["skipped"].items()]
    return "\n\n".join(parts)


__all__ = ["corner_report", "fit_report"]


def input_uncertainty_report(report: dict) -> str:
    """The input uncertainty (``InputUncertainty.to_dict()``, or a fit's JSON) as text lines for a fit report."""
    ranges = ", ".join(f"{k} +-{100 * v:g} %" for k, v in report["perturbations"].items())
    laws = report.get("combined_slip", {})
    if laws.get("others"):
        ranges += f"; combined slip {laws['described']} against {', '.join(laws['others'])}"
    lines = [f"[[Input uncertainty]] {report.get('refits', '')} refits under perturbed car and tyre parameters "
             f"({ranges})"]
    if report.get("not_refitted"):
        lines.append(f"    not refitted, the derivation does not use the tyre (kinematic slip angles, measured "
                     f"slip ratios): {', '.join(report['not_refitted'])} (0 each)")
    for c, block in report["corners"].items():
        for n, e in block["parameters"].items():
            se = f"{e['stderr']:.4g}" if e["stderr"] is not None else "n/a"
            dom = e.get("input_dominant")
            share = f", dominant {dom} +/- {e['half_ranges'][dom]:.4g}" if dom else ""
            lines.append(f"    {c} {n:<4s} {e['value']:12.6g}  stat +/- {se:<10s} input +/- {e['input_spread']:.4g} "
                         f"(worst {e['input_worst']:.4g}{share})")
    return "\n".join(lines)
