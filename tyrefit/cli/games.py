"""Commands for game and logger captures: import, record."""

from __future__ import annotations

from typing import Optional

import typer

from .app import app, console, print_warnings
from .common import guard


@app.command("import")
def import_(
    kind: str = typer.Argument(..., help="Capture kind: f1 (the F1 game's UDP telemetry, tyrefit record f1), "
                                         "forza (Forza Data Out: tyrefit record forza, or a recorder's CSV), "
                                         "iracing (an iRacing .ibt file)."),
    file: str = typer.Argument(..., help="The capture file."),
    output: str = typer.Option(..., "-o", "--output", help="Canonical MCAP file to write."),
) -> None:
    """Turn a game's capture into canonical MCAP (every channel on its own time stamps)."""
    from ..io.importers import import_file

    guard([file], {"-o": output})
    path, warnings = import_file(kind, file, output)
    print_warnings([f"{file}: {w}" for w in warnings])
    console.print(f"imported {file} into {path}", highlight=False)


@app.command()
def record(
    kind: str = typer.Argument(..., help="What to record: f1 (the F1 game's UDP telemetry, port 20777) or forza "
                                         "(Forza Data Out, 'Dash' format, port 5300)."),
    output: str = typer.Option(..., "-o", "--output", help="Capture file to write (a new file)."),
    port: Optional[int] = typer.Option(None, "--port", help="UDP port the game sends to (default: the game's)."),
    host: str = typer.Option("0.0.0.0", "--host", help="Address to listen on."),
) -> None:
    """Capture live UDP telemetry into MCAP until Ctrl-C; a crash loses at most the last second."""
    from ..exceptions import TyrefitError
    from ..io import f1_capture, forza
    from ..io.capture import record as run
    from .app import err_console

    formats = {"f1": (f1_capture.F1, f1_capture.PORT), "forza": (forza.FORMAT, forza.PORT)}
    if kind not in formats:
        raise TyrefitError(f"tyrefit record {kind!r}: unknown kind; tyrefit records: {', '.join(formats)}")
    fmt, default_port = formats[kind]
    port = default_port if port is None else port
    guard([], {"-o": output})
    with err_console.status(f"recording UDP {host}:{port} into {output} (Ctrl-C to stop)…") as status:
        n = run(output, fmt, port, host, on_packet=lambda k: status.update(
            f"recording UDP {host}:{port} into {output}: {k} packet(s) (Ctrl-C to stop)") if k % 100 == 0 else None)
    console.print(f"{n} packet(s) written to {output}", highlight=False)
