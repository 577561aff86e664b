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

