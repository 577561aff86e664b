"""The live command: estimate the tyre's hidden state from a game's stream or a replayed recording."""

from __future__ import annotations

from typing import Optional

import typer

from .app import app, console, err_console, print_warnings
from .common import TRUST_HELP

#: the filter's default process noise, as in tyrefit.live.Tuning (kept equal by tests/live/test_cli.py; the
#: CLI does not import the filter before it runs)
Q_TREAD, Q_CARCASS, Q_P1 = 0.2, 0.0006, 1e-6


@app.command()
def live(
    source: str = typer.Argument(..., help="f1 (the F1 game's UDP stream), forza (Forza Data Out, with --car) or "
                                           "replay (a recording, as if live)."),
    file: Optional[str] = typer.Argument(None, help="replay: the recording (an F1 capture or any telemetry file)."),
    params: str = typer.Option(..., "--params", help="Parameter YAML fitted on this car (tyrefit fit)."),
    port: Optional[int] = typer.Option(None, "--port", help="UDP port the game sends to (F1: 20777, Forza: 5300)."),
    car: Optional[str] = typer.Option(None, "--car", help="forza: the car description that derives the wheel "
                                                          "inputs (docs/car.md)."),
    host: str = typer.Option("0.0.0.0", "--host", help="Address to listen on."),
    speed: float = typer.Option(1.0, "--speed", help="replay: times real time (0: as fast as possible)."),
    track: Optional[str] = typer.Option(None, "--track", help="p1: also estimate a slowly varying p1 scale."),
    log: Optional[str] = typer.Option(None, "-o", "--log", help="MCAP log of every estimate (a new file; default "
                                                                "beside the input, or <source>-live-<time>.mcap)."),
    capture: Optional[str] = typer.Option(None, "--capture", help="f1, forza: also record the raw packets here."),
    foxglove: bool = typer.Option(False, "--foxglove", help="Serve the estimates to Foxglove (WebSocket)."),
    foxglove_port: int = typer.Option(8765, "--foxglove-port", help="Port of the Foxglove server."),
    dashboard: bool = typer.Option(True, "--dashboard/--no-dashboard", help="Show the terminal dashboard."),
    noise: Optional[float] = typer.Option(None, "--noise", help="Reading noise [degC] (default: the fit's "
                                                                "noise_floor_C)."),
    q_tread: float = typer.Option(Q_TREAD, "--q-tread", help="Process noise of the tread [degC^2/s]."),
    q_carcass: float = typer.Option(Q_CARCASS, "--q-carcass", help="Process noise of the carcass "
                                                                            "[degC^2/s]."),
    q_p1: float = typer.Option(Q_P1, "--q-p1", help="Random-walk intensity of the p1 scale [1/s]."),
    duration: Optional[float] = typer.Option(None, "--duration", help="Stop after this many seconds."),
    trust_terms: bool = typer.Option(False, "--trust-terms", help=TRUST_HELP),
) -> None:
    """Estimate tread and carcass temperature (and p1) per corner while the car runs; Ctrl-C stops."""
    from ..exceptions import LiveError
    from ..live import LiveOptions, Tuning, run_live
    from ..report import terminal as T

    if track not in (None, "p1"):
        raise LiveError(f"--track {track!r}: the live filter tracks p1 (--track p1)")
    tuning = Tuning(q_tread=q_tread, q_carcass=q_carcass, q_p1=q_p1, noise_C=noise)
    opts = LiveOptions(source, file, port, host, speed, track == "p1", tuning, log, capture,
                       foxglove_port if foxglove else None, duration, trust_terms, car)
    show = None
    if dashboard:
        from ..live.dashboard import Dashboard

        def show(session, title, stream_log):
            return Dashboard(session, title, stream_log, err_console).start()

    run = run_live(params, opts, dashboard=show, on_warning=None if dashboard else (
        lambda msg: print_warnings([msg])))
    print_warnings(run.warnings)
    T.live(console, run.to_dict())
