"""Terminal renderers: every table and line the CLI prints, fed by the results' plain ``to_dict()``.

One function per result (in the spirit of lmfit's ``printfuncs``): :func:`inspect`,
:func:`fit`, :func:`replay`, :func:`effects`, :func:`synth`, :func:`diagnosis`,
:func:`comparison`, :func:`race`, :func:`strategy`, :func:`batch`, :func:`trend`.  Each takes a rich ``Console``
and the dict; none computes anything the result does not hold.
"""

from __future__ import annotations

from typing import Optional

from rich.console import Console
from rich.table import Table

from ..io.schema import CORNERS

_VERDICT_STYLE = {"clean": "[green]clean[/green]", "explained": "[yellow]explained[/yellow]",
                  "partly_explained": "[red]partly explained[/red]", "unexplained": "[red]unexplained[/red]"}
_MARKS = {"present": "[green]yes[/green]", "missing": "[red]missing[/red]", "empty": "[yellow]empty[/yellow]"}


def fmt(x: Optional[float], spec: str = ".4g", none: str = "-") -> str:
    """A number, or ``none`` for None and NaN."""
    return none if x is None or x != x else format(x, spec)


def _table(title: str, columns: list[str], **kw) -> Table:
    t = Table(title=title, title_justify="left", **kw)
    for col in columns:
        t.add_column(col, justify="right")
    return t


# ----------------------------------------------------------------- inspect
def inspect(con: Console, report: dict) -> None:
    con.print(f"[bold]{report['file']}[/bold]  format {report['format']}, channel map "
              f"{report['channel_map']}, sha256 {report['sha256'][:12]}…", highlight=False)
    table = Table(title="Channels and topics in the file", title_justify="left", pad_edge=False)
    table.add_column("column / topic / field", overflow="fold", ratio=3)
    table.add_column("Hz", justify="right", no_wrap=True, min_width=5)
    table.add_column("unit / type", overflow="fold", ratio=2)
    table.add_column("dur s", justify="right", no_wrap=True, min_width=6)
    table.add_column("missing", justify="right", no_wrap=True, min_width=7)
    table.add_column("loaded as", overflow="fold", ratio=2)
    for e in report["source_channels"]:
        miss = e["missing_share"]
        topic = e["kind"] == "topic"
        table.add_row(f"[bold]{e['name']}[/bold]" if topic else e["name"], fmt(e["rate_hz"]),
                      f"[dim]{e['detail']}[/dim]" if topic else (e["unit"] or ""), fmt(e["duration_s"], ".2f"),
                      "" if topic or miss is None else f"{100 * miss:.1f}%", e["canonical"] or "")
    con.print(table)
    canon = Table(title="Canonical channels per corner", title_justify="left")
    for col in ("channel", "required", *CORNERS):
        canon.add_column(col)
    for base, status in report["canonical"]["per_corner"].items():
        canon.add_row(base, status["required"], *(_MARKS.get(status[c], status[c]) for c in CORNERS))
    con.print(canon)
    single = ", ".join(f"{k}: {_MARKS.get(v, v)}" for k, v in report["canonical"]["channels"].items())
    con.print(f"Other canonical channels: {single}", highlight=False)
    if report["rows"]:
        con.print(f"Grid: {report['rows']} rows at {fmt(report['grid_rate_hz'])} Hz, "
                  f"{fmt(report['duration_s'], '.2f')} s, {len(report['segments'])} segment(s); "
                  f"usable corners: {', '.join(report['corners_usable'])}", highlight=False)
    laps = report["laps"]
    if laps:
        lt = _table(f"Laps: {len(laps)}", ["lap", "start s", "time s", "complete"])
        for lap in laps:
            lt.add_row(str(lap["lap"]), f"{lap['t_start']:.2f}", f"{lap['duration_s']:.3f}",
                       "yes" if lap["complete"] else "no")
        con.print(lt)
    elif report["error"]:
        con.print("Laps: unknown (the file could not be loaded, see the error below)")
    else:
        con.print("Laps: none found (no lap or distance channel)")
    if report["warnings"]:
        con.print("[bold yellow]Quality warnings[/bold yellow]")
        for w in report["warnings"]:
            con.print(f"  [yellow]•[/yellow] {w}", highlight=False, soft_wrap=True)
    else:
        con.print("Quality warnings: none")
    for note in report["info"]:
        con.print(f"  note: {note}", highlight=False, soft_wrap=True)


# ----------------------------------------------------------------- fit
def gap_line(plans: list[dict]) -> str:
    """'gaps (tread time constant 3.0 s): 33 integrated, tread re-anchored (longest 0.9 s)', or ''."""
    counts: dict[str, list] = {}
    for plan in plans:
        for action, d in plan["gaps"].items():
            entry = counts.setdefault(action, [0, 0.0])
            entry[0] += d["count"]
            entry[1] = max(entry[1], d["longest_s"])
    if not counts:
        return ""
    tau = ", ".join(f"{plan['tread_time_constant_s']:.1f}" for plan in plans)
    parts = [f"{n} {action} (longest {longest:.2g} s)" for action, (n, longest) in counts.items()]
    return f"gaps (tread time constant {tau} s): " + "; ".join(parts)


def fit(con: Console, result: dict) -> None:
    """Per corner: the parameters with their standard errors, the initial carcass, strong correlations, gaps."""
    for c, f in result["corners"].items():
        s = f["fit"]
        t = Table(title=f"{c}: RMSE {s['rmse_C']:.3f} °C, bias {s['bias_C']:+.3f} °C, max {s['max_error_C']:.2f} °C, "
                        f"{s['n_samples']} samples, converged {'yes' if s['converged'] else '[red]NO[/red]'}",
                  title_justify="left")
        for col in ("parameter", "value", "± stderr", "unit", "note"):
            t.add_column(col, justify="right" if col in ("value", "± stderr") else "left")
        for name, e in f["parameters"].items():
            t.add_row(name, f"{e['value']:.6g}", fmt(e["stderr"], ".3g"), e["unit"], e.get("note", ""))
        states = f.get("runs") or [f["initial_state"]]
        stderr = f.get("initial_stderr_C") or [None] * len(states)
        for i, (st, se) in enumerate(zip(states, stderr)):
            key = "carcass0" if len(states) == 1 else f"carcass0[{i + 1}]"
            t.add_row(key, f"{st['carcass_temp_C']:.2f}", fmt(se, ".3g"), "°C", "initial carcass")
        con.print(t)
        corr = f["correlation"]
        names, matrix = corr["names"], corr["matrix"]
        strong = sorted(((abs(matrix[i][j]), names[i], names[j], matrix[i][j])
                         for i in range(len(names)) for j in range(i + 1, len(names))
                         if matrix[i][j] is not None and abs(matrix[i][j]) >= 0.9), reverse=True)
        if strong:
            con.print("  strongly correlated: " + ", ".join(f"{a}/{b} {r:+.2f}" for _, a, b, r in strong)
                      + f" (condition number {fmt(corr['condition_number'], '.3g')})", highlight=False)
        text = gap_line(f.get("gaps", []))
        if text:
            con.print(f"  {text}", highlight=False)
    for c, why in result["skipped"].items():
        con.print(f"[yellow]{c} skipped:[/yellow] {why}", highlight=False)


def replay(con: Console, rows: dict, title: str) -> None:
    """Replays (``Replay.to_dict()`` per corner): the replay's statistics beside the fit's own RMSE."""
    t = _table(title, ["corner", "RMSE °C", "bias °C", "max °C", "fitted RMSE °C", "samples", "initial carcass °C"])
    for c, r in rows.items():
        s = r["fit"]
        t.add_row(c, f"{s['rmse_C']:.3f}", f"{s['bias_C']:+.3f}", f"{s['max_error_C']:.2f}",
                  fmt(r["fitted"]["rmse_C"], ".3f"), str(s["n_samples"]),
                  f"{r['initial_state']['carcass_temp_C']:.1f} ({r['initial']})")
    con.print(t)


# ----------------------------------------------------------------- synth
def effects(con: Console, infos: list[dict]) -> None:
    t = Table(title="Effects (tyrefit synth --effect NAME[=magnitude], tyrefit fit --add NAME)", title_justify="left")
    t.add_column("name", no_wrap=True)
    t.add_column("parameter = default", no_wrap=True)
    t.add_column("tread alone", no_wrap=True)
    t.add_column("what it is", overflow="fold")
    for i in infos:
        t.add_row(i["name"], f"{i['primary']} = {i['default_magnitude']:g} {i['unit']}",
                  "yes" if i["tread_identifiable"] else "hardly", f"{i['kind']}: {i['summary']}")
    con.print(t)


def synth(con: Console, paths: list[str], f: dict) -> None:
    con.print(f"wrote {', '.join(paths)}", highlight=False)
    con.print(f"lap times (s): {', '.join(f'{x:.3f}' for x in f['lap_times_s'])}; peak lateral "
              f"{f['peak_lateral_g']:.2f} g; peak braking {f['peak_braking_g']:.2f} g; top speed "
              f"{f['top_speed_kmh']:.0f} km/h", highlight=False)
    t = _table("per wheel", ["corner", "Fz min N", "Fz max N", "tread lap mean °C", "tread peak °C", "carcass end °C"])
    for c in CORNERS:
        lo, hi = f["fz_range_N"][c]
        t.add_row(c, f"{lo:.0f}", f"{hi:.0f}", ", ".join(f"{v:.1f}" for v in f["tread_lap_mean_C"][c]),
                  f"{f['tread_peak_C'][c]:.1f}", f"{f['carcass_end_C'][c]:.1f}")
    con.print(t)


# ----------------------------------------------------------------- diagnose
def _candidate_verdict(cand: dict) -> str:
    if cand["direction"] == "outside bounds":
        return "outside bounds"
    if cand["absorbed"]:
        return "absorbed by " + str(cand["correlated_with"])
    if not cand["detectable"]:
        return "too weak here"
    return "significant" if cand["p_value_corrected"] < 0.01 else "-"


def diagnosis(con: Console, diag: dict, file: str) -> None:
    """Per corner: the verdict line, the candidate table, where the error lives, advice, the discovered term."""
    for c, cd in diag["corners"].items():
        share = cd["explained_share"]
        con.print(f"[bold]{c}[/bold]: {_VERDICT_STYLE.get(cd['verdict'], cd['verdict'])} — RMSE {cd['rmse_C']:.3f} °C "
                  f"against a noise floor of {fmt(cd['noise_floor_C'], '.3f')} °C, best refit explains "
                  f"{'-' if share is None else f'{100 * share:.0f} %'} of the structured variance; whiteness p "
                  f"{cd['whiteness_p']:.2g}, repeatability {100 * cd['repeatability']:.0f} %", highlight=False)
        t = Table(show_header=True, title_justify="left")
        t.add_column("candidate", no_wrap=True)
        for col in ("pred. RMSE °C", "refit RMSE °C", "χ² (dof)", "p (Bonf.)", "signal left"):
            t.add_column(col, justify="right")
        t.add_column("verdict", overflow="fold")
        for cand in cd["candidates"][:6]:
            refit = (cand["refit"] or {}).get("rmse_C")
            t.add_row(cand["name"], "not reachable" if cand["direction"] == "outside bounds" else
                      f"{cand['predicted_rmse_C']:.3f}", fmt(refit, ".3f"), f"{cand['statistic']:.4g} ({cand['dof']})",
                      f"{cand['p_value_corrected']:.2g}", f"{100 * cand['surviving_share']:.1f}%",
                      _candidate_verdict(cand))
        con.print(t)
        if cd["regimes"]:
            con.print("  error lives where (share of the structured variance, p): "
                      + "; ".join(f"{g['text']} ({100 * g['share']:.0f} %, p {g['p_value']:.1g})"
                                  for g in cd["regimes"][:3])
                      + f"; missing heat in: {cd['missing_heat_location'] or 'nowhere significant'}",
                      highlight=False, soft_wrap=True, markup=False)
        for a in cd["advice"][:3]:
            con.print(f"  → {a}", highlight=False, soft_wrap=True)
        disc = cd.get("discovered")
        if disc is not None:
            con.print("  discovered: " + disc["text"], highlight=False, soft_wrap=True, markup=False)
            if disc["kept"] and disc["file"]:
                adds = " ".join(f"--add {disc['file']}:{c}" for c in disc.get("classes") or [disc["class"]])
                con.print(f"  → add it: tyrefit fit {file} {adds}", highlight=False, soft_wrap=True, markup=False)
    notes = [(cd.get("discovered") or {}).get("file_note") for cd in diag["corners"].values()]
    for note in dict.fromkeys(n for n in notes if n):
        con.print(f"discovery: {note}", highlight=False, soft_wrap=True, markup=False)


def comparison(con: Console, table: dict) -> None:
    for c, block in table.items():
        t = Table(title=f"{c}", title_justify="left")
        for col in ("model", "fitted RMSE °C", "held-out RMSE °C", "k", "AIC", "BIC"):
            t.add_column(col)
        models = block["models"]
        for m in models:
            t.add_row(m["label"], f"{m['rmse_fit']:.3f}", fmt(m["rmse_holdout"], ".3f"), str(m["k"]),
                      f"{m['aic']:.1f}", f"{m['bic']:.1f}")
        con.print(t)
        for m in models[1:]:
            for n, e in m["new_parameters"].items():
                se = f" ± {e['stderr']:.3g}" if e.get("stderr") else ""
                con.print(f"  new parameter {n} = {e['value']:.4g}{se} {e.get('unit', '')}", highlight=False)
        con.print(f"  → {block['verdict']}", highlight=False, soft_wrap=True)


# ----------------------------------------------------------------- race
def race(con: Console, doc: dict, folder: str) -> None:
    """The lap table of a race, its fastest lap against the paper's, and the fine-grid check."""
    r = doc["race"]
    wear = f"wear x{r['wear_scale']:g}" if r["wear"] else "no wear"
    t = _table(f"{r['laps']} laps, {r['compound']}, {wear}, grid {r['grid_m']:.2f} m",
               ["lap", "time s", "delta s", "tread mean °C (FL FR RL RR)", "carcass mean °C", "wear mm"])
    for row in doc["laps"]:
        t.add_row(str(row["lap"]), f"{row['time_s']:.3f}", f"{row['delta_s']:.3f}",
                  " ".join(f"{row[f'tread_mean_C_{c}']:.0f}" for c in CORNERS),
                  " ".join(f"{row[f'carcass_mean_C_{c}']:.0f}" for c in CORNERS),
                  " ".join(f"{row[f'wear_end_mm_{c}']:.2f}" for c in CORNERS))
    con.print(t)
    res, paper = doc["result"], doc["paper"]
    con.print(f"fastest lap {res['fastest_lap']}: {res['fastest_lap_s']:.3f} s, last lap delta "
              f"{res['last_delta_s']:.3f} s (paper, no wear: fastest lap {paper['fastest_lap']} in "
              f"{paper['fastest_lap_s']} s, plateau ≈ {paper['plateau_delta_s']} s after ≈ "
              f"{paper['plateau_after_laps']} laps)", highlight=False)
    chk = doc.get("check")
    if chk is not None:
        con.print(f"check on a {chk['factor']}x finer grid: lap times differ by at most "
                  f"{chk['max_abs_lap_time_diff_s']:.4f} s, worst friction-ellipse violation "
                  f"{100 * chk['ellipse_violation']:.2f} %", highlight=False)
    con.print(f"results written to {folder}/ (laps.csv, race.yaml, traces.csv, *.png) in {doc['seconds']:.1f} s",
              highlight=False)


def strategy(con: Console, doc: dict, folder: str) -> None:
    t = _table(f"{doc['race_laps']}-lap race, pit loss {doc['pit_loss_s']:g} s",
               ["stops", "best plan", "race time s", "gap s"])
    for k, p in doc["best_by_stops"].items():
        if p is not None:
            t.add_row(str(k), p["plan"].split(":")[0], f"{p['race_time_s']:.3f}", f"{p['gap_s']:+.3f}")
    con.print(t)
    ts = _table("sensitivity to the pit loss", ["pit loss s", "best plan", "race time s"])
    for r in doc["sensitivity"]:
        ts.add_row(f"{r['pit_loss_s']:.1f}", r["best"].split(":")[0], f"{r['race_time_s']:.3f}")
    con.print(ts)
    se = doc.get("stint_search") or {}
    if se:
        solved = ", ".join(f"{c} {_lengths_text(v)}" for c, v in se["solved"].items())
        how = ("settled: no unsolved stint can beat it by more than "
               f"{se['tolerance_s']:g} s" if se["settled"] else
               "[yellow]not settled[/yellow]: an unsolved stint could still beat it (lowest bound "
               f"{se['lowest_bound_unsolved_s']:.2f} s)" if se["lowest_bound_unsolved_s"] is not None else "")
        con.print(f"stints solved ({se['mode']}): {se['stints_solved']} ({se['laps_solved']} laps) on "
                  f"{se['workers']} worker(s) in {se['seconds']:.0f} s: {solved}; {how}", highlight=False)
        for f in se["failed"]:
            con.print(f"[yellow]stint of {f['laps']} laps on {f['compound']} not solved[/yellow]: {f['error']}",
                      highlight=False)
    con.print(f"best: {doc['best']['plan']}; results written to {folder}/ (stints.csv, plans.csv, sensitivity.csv, "
              "strategy.yaml, strategy.png)", highlight=False)


def _lengths_text(values: list[int]) -> str:
    """[1, 2, 3, 5, 9, 10, 11] -> '1-3,5,9-11'."""
    parts, start = [], None
    for i, v in enumerate(values):
        if start is None:
            start = v
        if i + 1 == len(values) or values[i + 1] != v + 1:
            parts.append(str(v) if v == start else f"{start}-{v}")
            start = None
    return ",".join(parts)


# ----------------------------------------------------------------- batch and trend
#: most recordings listed one per line in the batch summary (the table holds them all)
BATCH_LIST = 30


def batch(con: Console, doc: dict) -> None:
    """Per recording one line (corners fitted, RMSE range, verdicts), the failures, the totals and the memory."""
    by_path: dict[str, list[dict]] = {}
    for r in doc["rows"]:
        by_path.setdefault(r["path"], []).append(r)
    t = _table("recordings", ["recording", "corners", "RMSE °C", "converged", "verdicts", "laps", "status"])
    for path, rows in list(by_path.items())[:BATCH_LIST]:
        ok = [r for r in rows if r.get("status") == "ok"]
        rmse = [r["rmse_C"] for r in ok]
        verdicts = sorted({str(r["verdict"]) for r in ok if r.get("verdict")})
        status = "[red]failed[/red]" if any(r.get("status") == "failed" for r in rows) else "ok"
        t.add_row(rows[0]["recording"], str(len(ok)), f"{min(rmse):.3f}–{max(rmse):.3f}" if rmse else "-",
                  f"{sum(bool(r['converged']) for r in ok)}/{len(ok)}" if ok else "-", ", ".join(verdicts) or "-",
                  str(ok[0].get("laps_used") or "-") if ok else "-", status)
    con.print(t)
    if len(by_path) > BATCH_LIST:
        con.print(f"  … and {len(by_path) - BATCH_LIST} more recordings in the results table", highlight=False)
    for f in doc["failures"]:
        con.print(f"[red]failed:[/red] {f['path']}: {f['error']}", highlight=False, soft_wrap=True)
    skipped = doc.get("skipped", [])
    for s in skipped[:BATCH_LIST]:
        con.print(f"[yellow]skipped:[/yellow] {s['path']}: {s['why']}", highlight=False, soft_wrap=True)
    peaks = doc["peak_rss_mb"]
    memory = f"; peak memory per worker {max(peaks.values()):.0f} MB" if peaks else ""
    con.print(f"{doc['recordings']} recordings: {doc['fitted']} fitted, {doc['resumed']} unchanged since the last run "
              f"(kept), {doc['failed']} failed{f', {len(skipped)} skipped' if skipped else ''}; {doc['seconds']:.1f} s on {doc['workers'] or 'no'} worker(s) at "
              f"{doc['scheduler']}{memory}", highlight=False)
    con.print(f"results written to {', '.join(doc['results'])}", highlight=False)


def trend(con: Console, doc: dict) -> None:
    """Per corner and parameter: the weighted mean, the homogeneity test, the drift test; then the flags."""
    t = _table(f"{doc['recordings']} recordings; drift against {doc['time_axis']}"
               + (f" and {doc['by']}" if doc["by"] else "") + f"; level {doc['alpha']:g}",
               ["corner", "parameter", "n", "weighted mean", "± stderr", "Birge ratio", "drift / unit", "drift p",
                *([f"vs {doc['by']} p"] if doc["by"] else []), "outliers"])
    for s in doc["series"]:
        d, db = s["drift"], s.get("drift_by")
        t.add_row(s["corner"], s["parameter"], str(s["n"]), f"{s['weighted_mean']:.5g}", fmt(s["mean_stderr"], ".2g"),
                  fmt(s["birge_ratio"], ".3g"), fmt(d["slope"] if d else None, ".3g"),
                  fmt(d["p_value"] if d else None, ".2g"),
                  *([fmt(db["p_value"] if db else None, ".2g")] if doc["by"] else []),
                  str(sum(p["outlier"] for p in s["points"])))
    con.print(t)
    for o in doc["outliers"]:
        con.print(f"[yellow]outlier:[/yellow] {o['corner']} {o['parameter']} = {o['value']:.5g} ± {o['stderr']:.2g} in "
                  f"{o['recording']} (z = {o['z']:+.1f})", highlight=False)
    for d in doc["drifts"]:
        con.print(f"[yellow]drift:[/yellow] {d['corner']} {d['parameter']} against {d['against']}: "
                  f"{d['slope']:+.3g} ± {d['slope_stderr']:.2g} per unit (p {d['p_value']:.2g})", highlight=False)


def live(con: Console, run: dict) -> None:
    """The end of a live run: frames, update time, each corner's NIS health, the stream's counts."""
    line = (f"{run['frames']} frame(s), {run['restarts']} restart(s); update {fmt(run['update_ms_mean'], '.3f')} ms "
            f"for {len(run['corners'])} corners (worst {fmt(run['update_ms_worst'], '.1f')} ms)")
    rp = run.get("replay")
    if rp:
        line += (f"; replayed {fmt(rp['stream_s'], '.1f')} s in {fmt(rp['wall_s'], '.1f')} s "
                 f"({fmt(rp['achieved_speed'], '.1f')}x, asked {fmt(rp['speed'], 'g')}x; fell behind at most "
                 f"{fmt(rp['behind_s'], '.2f')} s)")
    con.print(line, highlight=False)
    t = _table("NIS health (a consistent filter: mean 1, 95 % inside the band)",
               ["corner", "readings", "mean NIS", "inside 95 %", "events"])
    for c, h in run["corners"].items():
        ev = ", ".join(f"{k}: {v}" for k, v in h["events"].items()) or "-"
        t.add_row(c, str(h["readings"]), fmt(h["mean_nis"], ".2f"), fmt(100 * h["inside_95"], ".1f") + " %", ev)
    con.print(t)
    con.print(f"estimates written to {run['log']}", highlight=False)
