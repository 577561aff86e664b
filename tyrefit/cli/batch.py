"""Commands on many recordings: batch (fit a season on Dask) and trend (the season report).

``tyrefit batch`` exits 0 when every recording was fitted, 1 when some failed (each has a row with
its error in the results table), and 2 on bad usage (no such input, unwritable folder, no scheduler).
"""

from __future__ import annotations

from typing import Optional

import typer

from ..report import terminal as show
from .app import app, console, err_console, print_warnings
from .common import TLS_HELP, tls_files


@app.command()
def batch(
    inputs: list[str] = typer.Argument(..., help="Telemetry files, folders (their *.mcap and *.csv) or patterns."),
    output: str = typer.Option(..., "-o", "--output", help="Folder for results.parquet, results.csv and params/."),
    map_: Optional[str] = typer.Option(None, "--map", help="Channel map (YAML file or preset name) for every file."),
    car: Optional[str] = typer.Option(None, "--car", help="Car description YAML: derive the wheel inputs the "
                                                          "loggers lack from speed and accelerations (docs/car.md)."),
    diagnose: bool = typer.Option(False, "--diagnose", help="Also diagnose each fit (verdict, top candidate)."),
    scheduler: Optional[str] = typer.Option(None, "--scheduler", help="Dask scheduler address, e.g. "
                                            "tcp://host:8786 (default: a local cluster)."),
    workers: Optional[int] = typer.Option(None, "--workers", min=1, help="Local worker processes (default one "
                                          "per core); with --scheduler, wait until this many have joined."),
    tls_ca: Optional[str] = typer.Option(None, "--tls-ca", help=TLS_HELP["ca"]),
    tls_cert: Optional[str] = typer.Option(None, "--tls-cert", help=TLS_HELP["cert"]),
    tls_key: Optional[str] = typer.Option(None, "--tls-key", help=TLS_HELP["key"]),
) -> None:
    """Fit every recording as one Dask task; resumable; one results table for the season."""
    from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

    tls = tls_files(scheduler, tls_ca, tls_cert, tls_key)
    from ..batch import TaskOptions, run_batch

    columns = (TextColumn("{task.description}"), BarColumn(), TextColumn("{task.completed}/{task.total}"),
               TimeElapsedColumn())
    with Progress(*columns, console=err_console, transient=True) as prog:
        task = prog.add_task("starting", total=None)

        def tick(c: dict) -> None:
            prog.update(task, total=c["total"], completed=c["done"] + c["failed"],
                        description=f"{c['done']} done, {c['failed']} failed, {c['running']} running")

        result = run_batch(inputs, output, options=TaskOptions(channel_map=map_, diagnose=diagnose, car=car),
                           scheduler=scheduler, workers=workers, progress=tick, tls=tls)
    show.batch(console, result.to_dict())
    if result.failed:
        raise typer.Exit(1)


@app.command()
def trend(
    table: str = typer.Argument(..., help="results.parquet (or results.csv) written by tyrefit batch."),
    report_: Optional[str] = typer.Option(None, "--report", help="Write the season report (HTML) here."),
    by: Optional[str] = typer.Option(None, "--by", help="Also test against this numeric column, e.g. track_temp_C "
                                     "(track_temp and ambient_temp name the °C columns)."),
    alpha: float = typer.Option(0.01, "--alpha", help="Level of the outlier and drift tests."),
) -> None:
    """p1-p3 per corner across recordings: outliers and drifts, tested; per track and compound."""
    from ..batch import read_table
    from ..batch import trend as run_trend
    from .common import guard

    guard([table], {"--report": report_})
    df = read_table(table)
    column = f"{by}_C" if by in ("track_temp", "ambient_temp") else by
    doc = run_trend(df, by=column, alpha=alpha, source=table).to_dict()
    print_warnings([f"{table}: {w}" for w in doc["warnings"]])
    show.trend(console, doc)
    if report_:
        from ..report.trend import trend_report_html

        trend_report_html(doc, report_)
        console.print(f"report written to {report_}", highlight=False)
