"""Commands for game and logger captures: import, record."""

from __future__ import annotations

from typing import Optional

import typer

from ..io.games import games, recording_games
from .app import app, console, print_warnings
from .common import guard

#: the KIND help of ``import`` and ``record``, from the registered games
IMPORT_KINDS = ", ".join(f"{g.name} ({g.summary})" for g in games())
RECORD_KINDS = " or ".join(f"{g.name} ({g.record_summary}, port {g.port})" for g in recording_games())


@app.command("import")
def import_(
    kind: str = typer.Argument(..., help=f"Capture kind: {IMPORT_KINDS}."),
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
    kind: str = typer.Argument(..., help=f"What to record: {RECORD_KINDS}."),
    output: str = typer.Option(..., "-o", "--output", help="Capture file to write (a new file)."),
    port: Optional[int] = typer.Option(None, "--port", help="UDP port the game sends to, 1-65535 (default: the "
                                                            "game's)."),
    host: str = typer.Option("0.0.0.0", "--host", help="Address to listen on (0.0.0.0: every interface)."),
    from_: Optional[str] = typer.Option(None, "--from", help="Accept datagrams from this address only (the game's "
                                                             "machine); others are dropped and counted."),
    seconds: Optional[float] = typer.Option(None, "--seconds", help="Stop after this many seconds (default: at "
                                                                    "Ctrl-C)."),
) -> None:
    """Capture live UDP telemetry into MCAP until Ctrl-C; a crash loses at most the last second."""
    import math
    import time

    from ..exceptions import TyrefitError
    from ..io.games.capture import check_port, ipv4_address
    from ..io.games.capture import record as run
    from .app import err_console

    formats = {g.name: (g.capture, g.port) for g in recording_games()}
    if kind not in formats:
        raise TyrefitError(f"tyrefit record {kind!r}: unknown kind; tyrefit records: {', '.join(formats)}")
    if seconds is not None and not (math.isfinite(seconds) and seconds > 0):
        raise TyrefitError(f"--seconds {seconds:g}: give a duration above 0 s, or leave it out to stop at Ctrl-C")
    fmt, default_port = formats[kind]
    port = check_port(default_port if port is None else port)
    address = ipv4_address(host, "--host")
    source = None if from_ is None else ipv4_address(from_, "--from")
    guard([], {"-o": output})
    senders = f"from {source} only" if source else "from any sender (--from ADDRESS accepts the game's machine only)"
    end = None if seconds is None else time.monotonic() + seconds
    with err_console.status(f"recording UDP {host}:{port} into {output} (Ctrl-C to stop)…") as status:
        res = run(output, fmt, port, address, allow_from=source, timeout=0.5 if end is None else min(0.5, seconds),
                  on_listening=lambda where: console.print(f"listening on UDP port {port} on {where}, {senders}",
                                                           highlight=False, soft_wrap=True),
                  stop=None if end is None else lambda: time.monotonic() >= end,
                  on_packet=lambda k: status.update(f"recording UDP {host}:{port} into {output}: {k} packet(s) "
                                                    "(Ctrl-C to stop)") if k % 100 == 0 else None)
    if res.dropped:
        print_warnings([f"{res.dropped} datagram(s) from other senders than {source} dropped (from "
                        f"{', '.join(res.dropped_from[:5])}{', …' if len(res.dropped_from) > 5 else ''})"])
    console.print(f"{res.written} packet(s) written to {output}", highlight=False)
