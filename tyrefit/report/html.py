"""Self-contained HTML reports (plots embedded as PNG, no network, printable)."""

from __future__ import annotations

import base64
import datetime as _dt
import html
import io
from pathlib import Path
from typing import TYPE_CHECKING, Iterable, Sequence

import numpy as np

from .._version import __version__
from . import plots

if TYPE_CHECKING:  # pragma: no cover
    from ..diagnostics.diagnose import CornerDiagnosis, Diagnosis
    from ..fitting import CornerFit, FitResult
    from ..io.telemetry import Telemetry

CSS = """
body{font-family:system-ui,-apple-system,Segoe UI,Helvetica,Arial,sans-serif;margin:2em auto;max-width:1200px;
color:#222;line-height:1.4}
h1{font-size:1.6em;margin-bottom:0.2em} h2{border-bottom:2px solid #ddd;padding-bottom:0.2em;margin-top:1.6em}
h3{margin-top:1.2em} table{border-collapse:collapse;margin:0.6em 0;font-size:0.92em}
td,th{border:1px solid #ccc;padding:3px 8px;text-align:right} th{background:#f3f3f3}
td.l,th.l{text-align:left} .muted{color:#666;font-size:0.9em} img{max-width:100%;border:1px solid #eee}
.ok{color:#1a7f37;font-weight:600} .bad{color:#b42318;font-weight:600} .box{background:#f7f9fc;border-left:4px solid
#3b82f6;padding:0.6em 1em;margin:0.8em 0} .warn{background:#fff8e6;border-left:4px solid #f59e0b}
@media print{img{page-break-inside:avoid} h2{page-break-before:auto}}
"""


def _img(fig) -> str:
    if fig is None:
        return ""
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=96)
    data = base64.b64encode(buf.getvalue()).decode("ascii")
    return f'<img alt="figure" src="data:image/png;base64,{data}">'


def _e(x) -> str:
    return html.escape(str(x))


def _fmt(v, spec=".4g") -> str:
    if v is None:
        return "–"
    try:
        if not np.isfinite(v):
            return "–"
    except TypeError:
        return _e(v)
    return format(v, spec)


def _page(title: str, body: list[str], provenance: dict) -> str:
    prov = "".join(f"<tr><th class=l>{_e(k)}</th><td class=l>{_e(v)}</td></tr>" for k, v in provenance.items())
    return (f"<!doctype html><html lang=en><head><meta charset=utf-8><title>{_e(title)}</title>"
            f"<style>{CSS}</style></head><body><h1>{_e(title)}</h1>"
            + "".join(body)
            + f"<h2>Provenance</h2><table>{prov}</table>"
            f"<p class=muted>tyrefit {__version__} — generated "
            f"{_dt.datetime.now(_dt.timezone.utc).strftime('%Y-%m-%d %H:%M UTC')}</p></body></html>")


def _write(path: str | Path, text: str) -> Path:
    from ..outputs import atomic_write_text

    atomic_write_text(path, text)
    return Path(path)


def _param_rows(params) -> list[str]:
    """The table head and one row per parameter (value, stderr, unit, note) of a Parameters."""
    rows = ["<table><tr><th class=l>parameter</th><th>value</th><th>± stderr</th><th class=l>unit</th>"
            "<th class=l>note</th></tr>"]
    for e in params.values():
        rows.append(f"<tr><td class=l>{_e(e.name)}</td><td>{_fmt(e.value, '.6g')}</td><td>{_fmt(e.stderr, '.3g')}</td>"
                    f"<td class=l>{_e(e.unit)}</td><td class=l>{_e(e.note)}</td></tr>")
    return rows


def _param_table(cf: "CornerFit") -> str:
    rows = _param_rows(cf.params)
    for i, st in enumerate(cf.initial_states):
        rows.append(f"<tr><td class=l>initial carcass{'' if len(cf.initial_states) == 1 else f' run {i + 1}'}</td>"
                    f"<td>{st['carcass_temp_C']:.2f}</td><td></td><td class=l>°C</td><td class=l>estimated</td></tr>")
    rows.append("</table>")
    return "".join(rows)


def _corr_table(cf: "CornerFit") -> str:
    names = cf.correlation_names
    head = "".join(f"<th>{_e(n)}</th>" for n in names)
    rows = [f"<table><tr><th></th>{head}</tr>"]
    for i, n in enumerate(names):
        cells = "".join(f"<td>{_fmt(cf.correlation[i, j], '+.2f')}</td>" for j in range(len(names)))
        rows.append(f"<tr><th class=l>{_e(n)}</th>{cells}</tr>")
    rows.append(f"</table><p class=muted>condition number {_fmt(cf.condition_number, '.3g')}; |correlation| near 1 "
                "means the data cannot separate the two.</p>")
    return "".join(rows)


def _stats_line(cf: "CornerFit") -> str:
    laps = ", ".join(f"lap {k}: {v:.3f}" for k, v in cf.per_lap_rmse.items())
    ok = "<span class=ok>converged</span>" if cf.converged else f"<span class=bad>NOT converged</span> ({_e(cf.message)})"
    return (f"<p>RMSE <b>{cf.rmse:.3f} °C</b>, bias {cf.bias:+.3f} °C, max |error| {cf.max_error:.2f} °C, "
            f"{cf.n_samples} readings, {ok}. Per lap: {laps or '–'}</p>")


def _heat_flow_section(cf: "CornerFit", tel: "Telemetry") -> str:
    from ..model.simulate import simulate

    params = cf.parameters()
    st = cf.initial_states[0]
    sim = simulate(tel, cf.corner, params, model=cf.model, tread0=st["tread_temp_C"], carcass0=st["carcass_temp_C"])
    lap = tel.lap_index()
    laps = [lp.lap for lp in tel.meta.laps if lp.complete] or sorted(set(lap.tolist()))
    mask = lap == (laps[-1] if laps else 0)
    dist = tel.channel("distance") if tel.has("distance") else None
    if dist is None or not mask.any():
        mask, dist = None, None
    return _img(plots.heat_flow_figure(sim, dist, mask))


def fit_report_html(result: "FitResult", tels: Sequence["Telemetry"], path: str | Path,
                    diagnosis: "Diagnosis | None" = None) -> Path:
    """One HTML file: summary, per-corner parameters, correlations, RMSE and plots (plus a diagnosis)."""
    body = [f"<div class=box>Fitted {len(result.corners)} corner(s) of {len(tels)} recording(s) "
            f"({_e(', '.join(t.meta.source for t in tels))}); laps {_e(result.laps or 'all')}. "
            f"Model terms: {_e(', '.join(result.model.term_names))}"
            f"{'; sensors: ' + _e(', '.join(s.name for s in result.model.sensors)) if result.model.sensors else ''}."
            "</div>"]
    summary = ["<table><tr><th class=l>corner</th><th>RMSE °C</th><th>bias °C</th><th>max °C</th>"
               + "".join(f"<th>{_e(n)}</th>" for n in result.model.param_names) + "<th>converged</th></tr>"]
    for c, f in result.corners.items():
        vals = "".join(f"<td>{_fmt(f.params[n].value, '.4g')}</td>" for n in result.model.param_names)
        summary.append(f"<tr><td class=l>{c}</td><td>{f.rmse:.3f}</td><td>{f.bias:+.3f}</td><td>{f.max_error:.2f}</td>"
                       f"{vals}<td>{'yes' if f.converged else 'NO'}</td></tr>")
    summary.append("</table>")
    body.append("<h2>Summary</h2>" + "".join(summary))
    for c, why in result.skipped.items():
        body.append(f"<div class='box warn'>{c} skipped: {_e(why)}</div>")
    warnings = [w for t in tels for w in t.meta.warnings]
    if warnings:
        body.append("<div class='box warn'><b>Data-quality warnings</b><ul>"
                    + "".join(f"<li>{_e(w)}</li>" for w in warnings) + "</ul></div>")
    for c, f in result.corners.items():
        body.append(f"<h2>{c}</h2>" + _stats_line(f) + _param_table(f) + "<h3>Correlations</h3>" + _corr_table(f))
        body.append("<h3>Measured vs modelled</h3>" + _img(plots.fit_figure(f)))
        body.append("<h3>Heat flows along the last lap</h3>" + _heat_flow_section(f, tels[0]))
        if diagnosis is not None and c in diagnosis.corners:
            body.append(_diagnosis_section(diagnosis.corners[c]))
    prov = {"inputs": "; ".join(f"{s['path']} (sha256 {s['sha256'][:16]}…)" for s in result.sources),
            "channel map": ", ".join(sorted({str(s.get('channel_map')) for s in result.sources})),
            "laps": result.laps, "model": ", ".join(result.model.term_names)}
    return _write(path, _page("tyrefit fit report", body, prov))


def _candidate_table(cd: "CornerDiagnosis") -> str:
    rows = ["<table><tr><th class=l>candidate</th><th>predicted RMSE °C</th><th>after refit °C</th>"
            "<th>χ² (dof)</th><th>p (Bonferroni)</th><th>signal left by refit</th><th>max |corr|</th>"
            "<th class=l>estimate</th><th class=l>verdict</th></tr>"]
    for c in cd.candidates:
        est = ", ".join(f"{k} = {v:.3g}" for k, v in (c.refit["parameters"].items() if c.refit and "parameters" in c.refit
                                                        else []) for v in [v["value"]]) if c.refit else \
            ", ".join(f"{k} ≈ {v:.3g}" for k, v in c.estimate.items())
        outside = c.direction == "outside bounds"
        if outside:
            verdict = f"<span class=bad>outside bounds</span>: {_e(c.bound_reading)}"
        elif c.absorbed:
            verdict = f"absorbed by {c.correlated_with}"
        elif not c.detectable:
            verdict = "too weak to see on this data"
        elif c.p_value_corrected < 0.01:
            verdict = "<span class=ok>significant</span>"
        else:
            verdict = "not significant"
        refit = c.refit.get("rmse_C") if c.refit else None
        pred = "not reachable" if outside else f"{c.predicted_rmse_C:.3f}"
        rows.append(f"<tr><td class=l>{_e(c.name)}</td><td>{pred}</td><td>{_fmt(refit, '.3f')}</td>"
                    f"<td>{c.statistic:.4g} ({c.dof})</td><td>{c.p_value_corrected:.2g}</td>"
                    f"<td>{100 * c.surviving_share:.1f} %</td>"
                    f"<td>{c.max_correlation:.2f} ({_e(c.correlated_with)})</td><td class=l>{_e(est)}</td>"
                    f"<td class=l>{verdict}</td></tr>")
    rows.append("</table>")
    return "".join(rows)


_VERDICT_HTML = {"clean": "<span class=ok>clean</span>: the model explains the data to the noise",
                 "explained": "<span class=bad>explained</span>: a candidate effect is missing, and its refit "
                              "reaches the noise floor",
                 "partly_explained": "<span class=bad>partly explained</span>: the best effect leaves the error "
                                     "above the noise floor",
                 "unexplained": "<span class=bad>unexplained</span>: no candidate effect explains the error"}


def _verdict_line(cd: "CornerDiagnosis") -> str:
    """The noise floor, the structured variance and the share of it the best refit explains."""
    share = "–" if cd.explained_share is None else f"{100 * cd.explained_share:.0f} %"
    best = cd.judgement.best_effect
    return (f"<p>Baseline RMSE <b>{cd.rmse_C:.3f} °C</b> against a noise floor of "
            f"<b>{_fmt(cd.noise_floor_C, '.3f')} °C</b> (estimated from the residual's second differences); "
            f"structured variance {_fmt(cd.judgement.structured_variance_C2, '.3g')} °C²; best refit "
            + (f"{_e(best)} {_fmt(cd.judgement.best_refit_rmse_C, '.3f')} °C, " if best else "– , ")
            + f"explaining <b>{share}</b> of it.</p>")


def _discovery_box(disc) -> str:
    """The term (or sensor) sparse regression found: its expression, coefficients, and whether held-out laps
    kept it."""
    if not disc.features:
        return f"<div class=box><b>Discovery</b>: nothing found ({_e(disc.why)})</div>"
    coef = ", ".join(f"{_e(k)} = {v:.4g}" for k, v in disc.coefficients.items())
    held = ", ".join(str(lap) for lap in disc.holdout_laps)
    kept = ("<b>kept</b>" if disc.kept else "<b>not kept</b>")
    adds = " ".join(f"--add {_e(disc.file)}:{_e(c)}" for c in disc.classes)
    use = f"<p>Add it with <code>tyrefit fit FILE {adds}</code></p>" if disc.kept and disc.file else ""
    lhs = disc.law_lhs
    law = "<br>".join(_e(line) for line in disc.law)
    return (f"<div class=box><b>Discovery</b> ({_e(disc.kind)}): "
            f"<code>{lhs}{_e(disc.expression)}</code><br><code>{law}</code><br>{coef}<br>"
            f"refit RMSE {_fmt(disc.refit_rmse_C, '.3f')} °C; held-out lap(s) {_e(held)}: "
            f"{_fmt(disc.holdout_rmse_C, '.3f')} °C against {_fmt(disc.baseline_holdout_rmse_C, '.3f')} °C "
            f"without it (noise floor {_fmt(disc.noise_floor_C, '.3f')} °C): {kept} — {_e(disc.why)}{use}"
            f"{_img(plots.holdout_figure(disc))}</div>")


_LOCATION_HTML = {"tread": "the <b>tread</b> balance (the residual follows the variable through the tread's lag)",
                  "carcass": "the <b>carcass</b> balance (a slow error, the tread following the carcass)",
                  "sensor": "the <b>sensor reading</b> (the residual follows the variable without a thermal lag)"}


def _regimes_section(cd: "CornerDiagnosis") -> str:
    """Where the error lives: the plot and a table of the regimes, and where the missing heat sits."""
    if not cd.regimes:
        return ""
    ev = cd.regime_analysis.summary()
    where = _LOCATION_HTML.get(cd.missing_heat_location, "nowhere significant (no regime has p &lt; 0.01)")
    rows = ["<table><tr><th class=l>channel</th><th class=l>range</th><th>share</th><th>p (Bonferroni)</th>"
            "<th class=l>way</th><th>mean residual in / out °C</th><th>missing heat in / out W</th>"
            "<th>samples in range</th></tr>"]
    for g in cd.regimes:
        rows.append(f"<tr><td class=l>{_e(g.channel)}</td><td class=l>{_e(g.text)}</td><td>{100 * g.share:.0f} %</td>"
                    f"<td>{g.p_value:.2g}</td><td class=l>{_e(g.way)}</td>"
                    f"<td>{g.mean_in_C:+.2f} / {g.mean_out_C:+.2f}</td><td>{g.heat_in_W:+.0f} / {g.heat_out_W:+.0f}</td>"
                    f"<td>{100 * g.coverage:.0f} %</td></tr>")
    rows.append("</table>")
    fig = plots.regimes_figure(cd)
    tau = ev.get("time_constants_s", {})
    return ("<h3>Where the error lives</h3>" + (_img(fig) if fig is not None else "") + "".join(rows)
            + f"<p>The missing signal sits in {where}. Slow share of the structured variance "
              f"{100 * ev.get('slow_share', 0.0):.0f} %; time constants: tread {_fmt(tau.get('tread'), '.3g')} s, "
              f"carcass {_fmt(tau.get('carcass'), '.3g')} s.</p>")


def _diagnosis_section(cd: "CornerDiagnosis") -> str:
    verdict = _VERDICT_HTML.get(cd.verdict, _e(cd.verdict))
    parts = [f"<h3>Diagnosis: {verdict}</h3>" + _verdict_line(cd) + "<ul>"
             + "".join(f"<li>{_e(r)}</li>" for r in cd.reasoning) + "</ul>"]
    parts.append("<div class=box><b>What to try next</b><ul>" + "".join(f"<li>{_e(a)}</li>" for a in cd.advice)
                 + "</ul></div>")
    if cd.discovered is not None:
        parts.append(_discovery_box(cd.discovered))
    parts.append(f"<p>Whiteness: Ljung-Box p = {cd.whiteness_p:.2g}; repeatability over the lap "
                 f"{100 * cd.repeatability:.0f} %; lag of the residual behind d(T)/dt: peak correlation "
                 f"{_fmt(cd.lag.get('peak_correlation'), '+.2f')} at {_fmt(cd.lag.get('peak_lag_s'), '+.2f')} s.</p>")
    if cd.worst_sections:
        parts.append("<p>Worst track sections: " + "; ".join(
            f"{w['from_m']:.0f}–{w['to_m']:.0f} m (mean {w['mean_residual_C']:+.2f} °C)" for w in cd.worst_sections)
            + "</p>")
    ph = "".join(f"<tr><td class=l>{k}</td><td>{100 * v['share']:.0f} %</td><td>{_fmt(v['rmse_C'], '.3f')}</td>"
                 f"<td>{_fmt(v['bias_C'], '+.3f')}</td></tr>" for k, v in cd.phases.items())
    parts.append("<table><tr><th class=l>driving phase</th><th>share</th><th>RMSE °C</th><th>bias °C</th></tr>"
                 f"{ph}</table>")
    parts.append(_img(plots.residual_by_position_figure(cd)))
    parts.append(_regimes_section(cd))
    parts.append("<h3>Candidate effects</h3>" + _img(plots.candidate_figure(cd)) + _candidate_table(cd))
    fig = plots.stability_figure(cd)
    if fig is not None:
        parts.append("<h3>Parameter stability lap by lap</h3>" + _img(fig))
    if cd.missing_heat:
        mh = cd.missing_heat
        cc = mh.get("correlation_with_candidates", {})
        top = ", ".join(f"{k} {v:+.2f}" for k, v in list(cc.items())[:4])
        parts.append(f"<p>Heat the tread balance misses (m_t c_t dT/dt of the smoothed measurement minus the "
                     f"modelled flows): rms {mh['rms_W']:.0f} W (mean {mh['mean_W']:+.0f} W) against "
                     f"{mh['net_modelled_rms_W']:.0f} W rms of modelled net heat"
                     + (f"; it correlates best with {top}" if top else "") + ".</p>")
    return "".join(parts)


def _file_param_table(fm, corner: str) -> str:
    cm = fm.corners[corner]
    rows = _param_rows(cm.params)
    rows.append("</table>")
    corr = cm.correlation
    if corr and corr.get("names"):
        names = corr["names"]
        head = "".join(f"<th>{_e(x)}</th>" for x in names)
        rows.append(f"<table><tr><th></th>{head}</tr>")
        for i, x in enumerate(names):
            rows.append(f"<tr><th class=l>{_e(x)}</th>" + "".join(
                f"<td>{_fmt(v, '+.2f')}</td>" for v in corr["matrix"][i]) + "</tr>")
        rows.append(f"</table><p class=muted>condition number {_fmt(corr.get('condition_number'), '.3g')}</p>")
    return "".join(rows)


def diagnosis_report_html(diag: "Diagnosis", tel: "Telemetry", path: str | Path, params_file=None) -> Path:
    from ..diagnostics.verdict import FLOOR_MARGIN, MEANINGFUL_SHARE

    body = ["<div class=box>" + "; ".join(
        f"<b>{c}</b>: {_e(d.verdict.replace('_', ' '))} (RMSE {d.rmse_C:.3f} °C, floor "
        f"{_fmt(d.noise_floor_C, '.3f')} °C"
        + (f", best effect {_e(d.judgement.best_effect)} explains "
           f"{_fmt(None if d.explained_share is None else 100 * d.explained_share, '.0f')} %"
           if d.judgement.best_effect else "") + ")"
        for c, d in diag.corners.items()) + "</div>"]
    body.append(f"<p class=muted>Thresholds: residual not white if Ljung-Box p &lt; {diag.thresholds.whiteness_alpha:g}; "
                f"candidate significant if Bonferroni-corrected p &lt; {diag.thresholds.candidate_alpha:g} "
                f"({diag.n_tests} tests); a refit reaches the noise floor within {100 * FLOOR_MARGIN:.0f} %; "
                f"a meaningful share of the structured variance is {100 * MEANINGFUL_SHARE:.0f} %.</p>")
    for c, d in diag.corners.items():
        table = _file_param_table(params_file, c) if params_file is not None and c in params_file.corners else ""
        body.append(f"<h2>{c}</h2>" + _stats_line(d.baseline) + table + _img(plots.fit_figure(d.baseline))
                    + _diagnosis_section(d))
        body.append("<h3>Heat flows along the last lap</h3>" + _heat_flow_section(d.baseline, tel))
    prov = {"input": f"{tel.meta.source} (sha256 {tel.meta.sha256[:16]}…)", "parameters": diag.params_source}
    return _write(path, _page("tyrefit diagnosis", body, prov))


def compare_report_html(rows: dict, figures: Iterable, path: str | Path, provenance: dict) -> Path:
    body = ["<h2>Before and after</h2><table><tr><th class=l>corner</th><th class=l>model</th><th>fitted laps RMSE</th>"
            "<th>held-out RMSE</th><th>k</th><th>AIC</th><th>BIC</th></tr>"]
    for c, models in rows.items():
        for m in models:
            body.append(f"<tr><td class=l>{c}</td><td class=l>{_e(m['label'])}</td><td>{_fmt(m['rmse_fit'], '.3f')}</td>"
                        f"<td>{_fmt(m['rmse_holdout'], '.3f')}</td><td>{m['k']}</td><td>{_fmt(m['aic'], '.1f')}</td>"
                        f"<td>{_fmt(m['bic'], '.1f')}</td></tr>")
    body.append("</table>")
    for c, models in rows.items():
        verdict = models[-1].get("verdict", "")
        if verdict:
            body.append(f"<div class=box><b>{c}</b>: {_e(verdict)}</div>")
    for fig in figures:
        body.append(_img(fig))
    return _write(path, _page("tyrefit compare", body, provenance))
