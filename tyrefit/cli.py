"""Command-line interface: a thin layer over the tyrefit API.

Every command turns a :class:`~tyrefit.exceptions.TyrefitError` into a one- or
two-line message on stderr and exit code 2 (``--debug`` shows the traceback);
a fit that does not converge exits with code 1.
"""

from __future__ import annotations

import sys
import warnings
from typing import Optional

import typer
from rich.console import Console

from .exceptions import FitError, TyrefitError, TyrefitWarning

app = typer.Typer(
    name="tyrefit",
    help="Fit tyre thermal models to lap telemetry, find what they miss, feed a race optimiser.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)
console = Console()
err_console = Console(stderr=True)

_state = {"debug": False}


@app.callback()
def _main(
    debug: bool = typer.Option(False, "--debug", help="Show full tracebacks on errors."),
) -> None:
    _state["debug"] = debug


def print_warnings(messages: list[str]) -> None:
    for msg in messages:
        err_console.print(f"[yellow]warning:[/yellow] {msg}", highlight=False, soft_wrap=True)


def main(argv: Optional[list[str]] = None) -> None:
    """Console-script entry point."""
    args = list(sys.argv[1:] if argv is None else argv)
    debug = "--debug" in args
    with warnings.catch_warnings():
        # tyrefit warnings are collected in the results and printed by the commands
        warnings.simplefilter("ignore", TyrefitWarning)
        try:
            app(args=args, standalone_mode=False)
        except FitError as exc:
            if debug:
                raise
            err_console.print(f"[red]error:[/red] {exc}", highlight=False, soft_wrap=True)
            raise SystemExit(1)
        except TyrefitError as exc:
            if debug:
                raise
            err_console.print(f"[red]error:[/red] {exc}", highlight=False, soft_wrap=True)
            raise SystemExit(2)
        except (typer.Abort, KeyboardInterrupt):
            err_console.print("aborted")
            raise SystemExit(130)
        except typer.Exit as exc:
            raise SystemExit(exc.exit_code)
        except Exception as exc:  # click usage errors
            import click

            if isinstance(exc, click.exceptions.ClickException):
                exc.show()
                raise SystemExit(2)
            raise


# --- commands are registered below, one section per command ---------------



# --- inspect ------------------------------------------------------------------
def _fmt(x: Optional[float], spec: str = ".4g", none: str = "-") -> str:
    return none if x is None else format(x, spec)


def _print_inspect(report: dict) -> None:
    from rich.table import Table

    console.print(f"[bold]{report['file']}[/bold]  format {report['format']}, channel map "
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
        table.add_row(f"[bold]{e['name']}[/bold]" if topic else e["name"], _fmt(e["rate_hz"]),
                      f"[dim]{e['detail']}[/dim]" if topic else (e["unit"] or ""), _fmt(e["duration_s"], ".2f"),
                      "" if topic or miss is None else f"{100 * miss:.1f}%", e["canonical"] or "")
    console.print(table)

    marks = {"present": "[green]yes[/green]", "missing": "[red]missing[/red]", "empty": "[yellow]empty[/yellow]"}
    canon = Table(title="Canonical channels per corner", title_justify="left")
    canon.add_column("channel")
    canon.add_column("required")
    for c in ("FL", "FR", "RL", "RR"):
        canon.add_column(c)
    for base, status in report["canonical"]["per_corner"].items():
        canon.add_row(base, status["required"], *(marks.get(status[c], status[c]) for c in ("FL", "FR", "RL", "RR")))
    console.print(canon)
    single = ", ".join(f"{k}: {marks.get(v, v)}" for k, v in report["canonical"]["channels"].items())
    console.print(f"Other canonical channels: {single}", highlight=False)

    if report["rows"]:
        console.print(f"Grid: {report['rows']} rows at {_fmt(report['grid_rate_hz'])} Hz, "
                      f"{_fmt(report['duration_s'], '.2f')} s, {len(report['segments'])} segment(s); "
                      f"usable corners: {', '.join(report['corners_usable'])}", highlight=False)
    laps = report["laps"]
    if laps:
        lt = Table(title=f"Laps: {len(laps)}", title_justify="left")
        for col in ("lap", "start s", "time s", "complete"):
            lt.add_column(col, justify="right")
        for lap in laps:
            lt.add_row(str(lap["lap"]), f"{lap['t_start']:.2f}", f"{lap['duration_s']:.3f}",
                       "yes" if lap["complete"] else "no")
        console.print(lt)
    else:
        console.print("Laps: none found (no lap or distance channel)")
    if report["warnings"]:
        console.print("[bold yellow]Quality warnings[/bold yellow]")
        for w in report["warnings"]:
            console.print(f"  [yellow]•[/yellow] {w}", highlight=False, soft_wrap=True)
    else:
        console.print("Quality warnings: none")
    for note in report["info"]:
        console.print(f"  note: {note}", highlight=False, soft_wrap=True)


@app.command()
def inspect(
    file: str = typer.Argument(..., help="Telemetry file (MCAP or CSV)."),
    map_: Optional[str] = typer.Option(None, "--map", help="Channel map: YAML file or preset name "
                                                           "(canonical, motec_example)."),
    as_json: bool = typer.Option(False, "--json", help="Print the report as JSON on stdout."),
) -> None:
    """Show what a telemetry file holds: channels, rates, units, gaps, laps, quality warnings."""
    import json as _json

    from .exceptions import TelemetryError
    from .io.inspect import inspect_file

    report = inspect_file(file, map_)
    if as_json:
        typer.echo(_json.dumps(report, indent=2))
    else:
        _print_inspect(report)
    if report["error"]:
        raise TelemetryError(report["error"])
