"""The CLI's application object, its consoles and the exception policy of :func:`main`.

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
from typer.core import TyperGroup

from ..exceptions import FitError, TyrefitError, TyrefitWarning

#: ``tyrefit --help`` lists the commands in the order of the work (a command not named here follows them)
COMMAND_ORDER = ("inspect", "fit", "diagnose", "compare", "report", "simulate", "derive", "synth", "import",
                 "record", "batch", "trend", "race", "strategy")


def _plain_flags(params) -> list:
    """``params`` with no metavar shown for on/off flags (typer would print ``--debug <bool>``)."""
    for param in params:
        if getattr(param, "is_flag", False) and param.metavar is None:
            param.metavar = ""
    return params


class _Commands(TyperGroup):
    """The command group: commands listed in :data:`COMMAND_ORDER`, flags without a metavar."""

    def list_commands(self, ctx) -> list[str]:
        names = super().list_commands(ctx)
        return [n for n in COMMAND_ORDER if n in names] + [n for n in names if n not in COMMAND_ORDER]

    def get_command(self, ctx, name):
        cmd = super().get_command(ctx, name)
        if cmd is not None:
            _plain_flags(cmd.get_params(ctx))
        return cmd

    def get_params(self, ctx) -> list:
        return _plain_flags(super().get_params(ctx))


app = typer.Typer(
    cls=_Commands,
    name="tyrefit",
    help="Fit tyre thermal models to lap telemetry, find what they miss, feed a race optimiser.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)
console = Console()
err_console = Console(stderr=True)


@app.callback()
def _main(
    debug: bool = typer.Option(False, "--debug", help="Show full tracebacks on errors."),
) -> None:
    """tyrefit: fit tyre thermal models to telemetry (``--debug`` is read by :func:`main`)."""


def print_warnings(messages: list[str]) -> None:
    for msg in messages:
        err_console.print(f"[yellow]warning:[/yellow] {msg}", highlight=False, soft_wrap=True)


def _error(message: str, code: int) -> None:
    err_console.print(f"[red]error:[/red] {message}", highlight=False, soft_wrap=True, markup=True)
    raise SystemExit(code)


def main(argv: Optional[list[str]] = None) -> None:
    """Console-script entry point: every failure a user can meet ends in a short message, not a traceback.

    Exit codes: 0 done; 1 a fit did not converge; 2 bad input, usage or output path; 3 an internal
    error (a bug: the message says how to report it); 130 interrupted.
    """
    from rich.markup import escape

    args = list(sys.argv[1:] if argv is None else argv)
    debug = "--debug" in args
    with warnings.catch_warnings():
        # tyrefit warnings are collected in the results and printed by the commands
        warnings.simplefilter("ignore", TyrefitWarning)
        try:
            code = app(args=args, standalone_mode=False, prog_name="tyrefit")
        except FitError as exc:
            if debug:
                raise
            _error(escape(str(exc)), 1)
        except TyrefitError as exc:
            if debug:
                raise
            _error(escape(str(exc)), 2)
        except (typer.Abort, KeyboardInterrupt):
            err_console.print("aborted")
            raise SystemExit(130)
        except typer.Exit as exc:
            raise SystemExit(exc.exit_code)
        except typer.exceptions.TyperException as exc:  # click's usage errors (typer vendors click)
            if debug:
                raise
            _usage_error(exc)
        except MemoryError:
            _error("out of memory; try fewer laps or files, or a coarser --grid", 2)
        except Exception as exc:
            if debug:
                raise
            _error(escape(f"internal error: {type(exc).__name__}: {exc}. This is a bug in tyrefit: please report "
                          "it with the command and `--debug` output"), 3)
    if isinstance(code, int) and code:
        raise SystemExit(code)


def _usage_error(exc: Exception) -> None:
    """A usage error as one or two lines: the message, and where to find help."""
    from rich.markup import escape

    message = exc.format_message() if hasattr(exc, "format_message") else str(exc)
    ctx = getattr(exc, "ctx", None)
    hint = ""
    if ctx is not None and getattr(ctx, "command_path", None):
        hint = f" (see {ctx.command_path} --help)"
    _error(escape(message + hint), int(getattr(exc, "exit_code", 2) or 2))
