"""The season report of ``tyrefit trend``: p1-p3 per corner across recordings, self-contained HTML.

It renders :meth:`tyrefit.batch.Trend.to_dict` only: figures (embedded PNG) of every parameter
against time and against the ``--by`` column, error bars at one standard error, flagged outliers
in red and the weighted drift line; then the tests, the flags and the per track x compound table.
"""

from __future__ import annotations

from pathlib import Path

from .html import _e, _fmt, _img, _page, _write
from .plots import _figure

PARAMETERS = ("p1", "p2", "p3")


def trend_figure(series: list[dict], parameter: str, axis: str, label: str):
    """One panel per corner: ``parameter`` with error bars against ``axis`` ("t" or "by")."""
    rows = [s for s in series if s["parameter"] == parameter]
    if not rows:
        return None
    fig = _figure(1, len(rows), figsize=(3.4 * len(rows), 3.0), layout="constrained")
    axes = fig.subplots(1, len(rows), squeeze=False)[0]
    drift_key = "drift" if axis == "t" else "drift_by"
    for ax, s in zip(axes, rows):
        pts = [p for p in s["points"] if p[axis] is not None]
        for flagged, color in ((False, "#1f77b4"), (True, "#d62728")):
            sel = [p for p in pts if p["outlier"] == flagged]
            if sel:
                ax.errorbar([p[axis] for p in sel], [p["value"] for p in sel], yerr=[p["stderr"] for p in sel],
                            fmt="o", ms=3.5, color=color, ecolor=color, capsize=2,
                            label="outlier" if flagged else "recording")
        ax.axhline(s["weighted_mean"], color="#555555", lw=0.8, ls=":", label="weighted mean")
        d = s.get(drift_key)
        if d and pts:
            xs = sorted(p[axis] for p in pts)
            ax.plot([xs[0], xs[-1]], [d["intercept"] + d["slope"] * xs[0], d["intercept"] + d["slope"] * xs[-1]],
                    color="#d62728" if d["flagged"] else "#999999", lw=1.2,
                    label=f"drift p={d['p_value']:.2g}")
        ax.set_title(f"{s['corner']} {parameter}", fontsize=10)
        ax.set_xlabel(label, fontsize=8)
        ax.tick_params(labelsize=7)
        ax.legend(fontsize=6)
    return fig


def _series_table(doc: dict) -> str:
    by = doc["by"]
    head = ("<tr><th class=l>corner</th><th class=l>parameter</th><th>n</th><th>weighted mean</th><th>± stderr</th>"
            "<th>Birge ratio</th><th>homogeneity p</th><th>drift / unit</th><th>± stderr</th><th>drift p</th>"
            + (f"<th>vs {_e(by)} / unit</th><th>p</th>" if by else "") + "<th>outliers</th></tr>")
    rows = [f"<table>{head}"]
    for s in doc["series"]:
        d, db = s["drift"] or {}, s.get("drift_by") or {}

        def p_cell(x: dict) -> str:
            cls = " class=bad" if x.get("flagged") else ""
            return f"<td{cls}>{_fmt(x.get('p_value'), '.2g')}</td>"

        rows.append(f"<tr><td class=l>{s['corner']}</td><td class=l>{s['parameter']}</td><td>{s['n']}</td>"
                    f"<td>{_fmt(s['weighted_mean'], '.6g')}</td><td>{_fmt(s['mean_stderr'], '.2g')}</td>"
                    f"<td>{_fmt(s['birge_ratio'], '.3g')}</td><td>{_fmt(s['p_homogeneity'], '.2g')}</td>"
                    f"<td>{_fmt(d.get('slope'), '.3g')}</td><td>{_fmt(d.get('slope_stderr'), '.2g')}</td>{p_cell(d)}"
                    + (f"<td>{_fmt(db.get('slope'), '.3g')}</td>{p_cell(db)}" if by else "")
                    + f"<td>{sum(p['outlier'] for p in s['points'])}</td></tr>")
    rows.append("</table>")
    return "".join(rows)


def _flags(doc: dict) -> str:
    out = []
    if doc["outliers"]:
        out.append("<h3>Outliers</h3><table><tr><th class=l>recording</th><th class=l>corner</th>"
                   "<th class=l>parameter</th><th>value</th><th>± stderr</th><th>z</th></tr>")
        out += [f"<tr><td class=l>{_e(o['recording'])}</td><td class=l>{o['corner']}</td><td class=l>{o['parameter']}"
                f"</td><td>{_fmt(o['value'], '.6g')}</td><td>{_fmt(o['stderr'], '.2g')}</td><td>{_fmt(o['z'], '+.1f')}"
                "</td></tr>" for o in doc["outliers"]]
        out.append("</table>")
    if doc["drifts"]:
        out.append("<h3>Drifts</h3><ul>")
        out += [f"<li>{d['corner']} {d['parameter']} against {_e(d['against'])}: {_fmt(d['slope'], '+.3g')} ± "
                f"{_fmt(d['slope_stderr'], '.2g')} per unit, p {_fmt(d['p_value'], '.2g')}</li>" for d in doc["drifts"]]
        out.append("</ul>")
    if not out:
        out.append(f"<div class=box>No outlier and no drift at level {doc['alpha']:g}.</div>")
    return "".join(out)


def _groups_table(doc: dict) -> str:
    rows = ["<table><tr><th class=l>track</th><th class=l>compound</th><th class=l>corner</th><th class=l>parameter</th>"
            "<th>n</th><th>weighted mean</th><th>± stderr</th><th>spread (sd)</th></tr>"]
    rows += [f"<tr><td class=l>{_e(g['track'])}</td><td class=l>{_e(g['compound'])}</td><td class=l>{g['corner']}</td>"
             f"<td class=l>{g['parameter']}</td><td>{g['n']}</td><td>{_fmt(g['mean'], '.6g')}</td>"
             f"<td>{_fmt(g['stderr'], '.2g')}</td><td>{_fmt(g['spread'], '.2g')}</td></tr>" for g in doc["groups"]]
    rows.append("</table>")
    return "".join(rows)


def trend_report_html(doc: dict, path: str | Path) -> Path:
    """Write the season report of a :class:`~tyrefit.batch.Trend` ``to_dict()`` to ``path``, atomically."""
    body = [f"<p>{doc['recordings']} recordings from {_e(doc['source'])}. Error bars: one standard error of each "
            "fit. Outliers: each recording against the weighted mean of the others, errors scaled by their excess "
            "scatter (Birge ratio), Bonferroni over the recordings; drift: weighted least-squares slope, t-test. "
            f"Level {doc['alpha']:g}.</p>", "<h2>Tests</h2>", _series_table(doc), _flags(doc),
            f"<h2>Against time</h2><p class=muted>x axis: {_e(doc['time_axis'])}</p>"]
    body += [_img(trend_figure(doc["series"], p, "t", doc["time_axis"])) for p in PARAMETERS]
    if doc["by"]:
        body.append(f"<h2>Against {_e(doc['by'])}</h2>")
        body += [_img(trend_figure(doc["series"], p, "by", doc["by"])) for p in PARAMETERS]
    body += ["<h2>Per track and compound</h2>", _groups_table(doc)]
    return _write(path, _page("tyrefit trend", body, {"results table": doc["source"], "by": doc["by"] or "–"}))
