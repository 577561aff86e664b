"""Commands on fitted parameters: diagnose, compare, report."""

from __future__ import annotations

from typing import Optional

import typer

from ..report import terminal as show
from .app import app, console, err_console
from .common import TRUST_HELP, code_files, guard, load_all, parse_corners, parse_laps, progress, write_json

PARAMS_HELP = "Parameter YAML written by tyrefit fit."
MAP_HELP = "Channel map (YAML file or preset name)."


@app.command()
def diagnose(
    file: str = typer.Argument(..., help="Telemetry file."),
    params_: str = typer.Option(..., "--params", help=PARAMS_HELP),
    map_: Optional[str] = typer.Option(None, "--map", help=MAP_HELP),
    corners: Optional[str] = typer.Option(None, "--corners", help="Corners to diagnose, e.g. FL,RR."),
    candidate: Optional[list[str]] = typer.Option(None, "--candidate",
                                                  help="Extra candidate: file.py:Name (repeatable)."),
    json_out: Optional[str] = typer.Option(None, "--json", help="Write the diagnosis as JSON here."),
    report_: Optional[str] = typer.Option(None, "--report", help="Write an HTML report here."),
    no_stability: bool = typer.Option(False, "--no-stability", help="Skip the lap-by-lap refits."),
    discover: Optional[str] = typer.Option(None, "--discover", help="Folder: find the missing term by sparse "
                                  "regression, write DIR/discovered.py (discovered-N.py if that exists)."),
    holdout_laps: Optional[str] = typer.Option(None, "--holdout-laps", help="Laps that judge a discovered term "
                                                                              "(default: the last complete lap)."),
    trust_terms: bool = typer.Option(False, "--trust-terms", help=TRUST_HELP),
) -> None:
    """Where the model fails, and which physical effect is missing (ranked candidate effects)."""
    from .. import params as P
    from ..diagnostics import diagnose as run

    guard([file, params_, map_, *code_files(candidate)], {"--json": json_out, "--report": report_},
          {"--discover": (discover, ["discovered.py"])})
    held = parse_laps(holdout_laps, "--holdout-laps")
    pf = P.load(params_, trust_terms=trust_terms)
    tel = load_all([file], map_)[0]
    if discover:  # the laps are known now: say before the diagnosis when none is left to fit
        from ..diagnostics.diagnose import discovery_laps

        discovery_laps(tel, held)
    wanted = parse_corners(corners)
    n = len(wanted or [c for c in pf.corners if c in tel.corners])
    with progress(n, "diagnosing") as prog:
        task = prog.add_task("diagnosing corners", total=n)
        d = run(tel, pf, corners=wanted, extra=candidate or (), stability=not no_stability,
                progress=lambda c: prog.advance(task), discover=discover, holdout_laps=held)
    doc = d.to_dict()
    show.diagnosis(console, doc, file)
    if json_out:
        write_json(json_out, doc, "diagnosis")
    if report_:
        from ..report.html import diagnosis_report_html

        diagnosis_report_html(d, tel, report_)
        console.print(f"report written to {report_}", highlight=False)


@app.command()
def compare(
    params_files: list[str] = typer.Argument(..., help="Parameter YAML files, the baseline first."),
    data: str = typer.Option(..., "--data", help="Telemetry file to compare on."),
    map_: Optional[str] = typer.Option(None, "--map", help=MAP_HELP),
    holdout_laps: Optional[str] = typer.Option(None, "--holdout-laps", help="Held-out laps, e.g. 7-10."),
    corners: Optional[str] = typer.Option(None, "--corners", help="Corners, e.g. FL,RR."),
    report_: Optional[str] = typer.Option(None, "--report", help="Write an HTML report here."),
    as_json: bool = typer.Option(False, "--json", help="Print the comparison as JSON."),
    trust_terms: bool = typer.Option(False, "--trust-terms", help=TRUST_HELP),
) -> None:
    """RMSE before/after on fitted and held-out laps, ΔAIC/BIC, new parameters, residuals overlaid."""
    from .. import params as P
    from ..compare import compare as run
    from ..outputs import json_text

    guard([*params_files, data, map_], {"--report": report_})
    pfs = [P.load(p, trust_terms=trust_terms) for p in params_files]
    tel = load_all([data], map_)[0]
    holdout = parse_laps(holdout_laps, "--holdout-laps") or []
    result = run(pfs, tel, holdout=holdout, corners=parse_corners(corners))
    doc = result.to_dict()
    if as_json:
        typer.echo(json_text(doc))
        return
    show.comparison(console, doc)
    if report_:
        from ..report.html import compare_report_html
        from ..report.plots import compare_figure

        figs = [compare_figure(c, [(m.label, m.residuals) for m in ms]) for c, ms in result.corners.items()]
        table = {c: [dict(m, verdict=block["verdict"]) for m in block["models"]] for c, block in doc.items()}
        compare_report_html(table, figs, report_, {"data": f"{data} (sha256 {tel.meta.sha256[:16]}…)",
                                                    "parameter files": ", ".join(params_files),
                                                    "held-out laps": holdout or "none"})
        console.print(f"report written to {report_}", highlight=False)


@app.command()
def report(
    file: str = typer.Argument(..., help="Telemetry file."),
    params_: str = typer.Option(..., "--params", help=PARAMS_HELP),
    output: str = typer.Option("reports/report.html", "-o", "--output", help="HTML file to write."),
    map_: Optional[str] = typer.Option(None, "--map", help=MAP_HELP),
    corners: Optional[str] = typer.Option(None, "--corners", help="Corners, e.g. FL,RR."),
    trust_terms: bool = typer.Option(False, "--trust-terms", help=TRUST_HELP),
) -> None:
    """One self-contained HTML report: parameters, fit plots, heat flows, diagnosis, what to try next."""
    from .. import params as P
    from ..diagnostics import diagnose as run
    from ..report.html import diagnosis_report_html

    guard([file, params_, map_], {"-o": output})
    pf = P.load(params_, trust_terms=trust_terms)
    tel = load_all([file], map_)[0]
    with err_console.status("diagnosing…"):
        d = run(tel, pf, corners=parse_corners(corners))
    diagnosis_report_html(d, tel, output, params_file=pf)
    console.print(f"report written to {output}", highlight=False)
