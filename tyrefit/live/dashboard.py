"""The terminal dashboard: one row per corner, refreshed a few times a second (rich Live).

Per corner: the last tread reading; the estimated tread and carcass, each with one standard
deviation; the 30 s forecast's lowest and highest tread (two standard deviations out); the p1
scale with its deviation (when tracked); the NIS health (mean NIS of the recent window, and the
share of readings inside the 95 % chi-squared band: about 95 % when the filter is right).  Under
the table: the stream's counted warnings and the latest events.
"""

from __future__ import annotations

import time
from collections import deque

from rich.console import Console, Group
from rich.live import Live
from rich.table import Table
from rich.text import Text

from .estimator import P1_SCALE
from .frames import StreamLog
from .session import LiveSession

__all__ = ["Dashboard", "render"]

#: refreshes per second
REFRESH_HZ = 4.0


def _pm(value: float, sigma: float, fmt: str = ".1f") -> str:
    return f"{value:{fmt}} ± {sigma:{fmt}}"


def _health(est) -> tuple[str, str]:
    mean = est.window_nis()
    if mean is None:
        return "–", "dim"
    share = est.health()["inside_95"]
    style = "green" if mean <= est.nis_bound else "red"
    return f"{mean:.2f} ({100 * share:.0f} % in band)", style


def render(session: LiveSession, title: str, log: StreamLog | None = None, events=()) -> Group:
    """The dashboard's current picture."""
    lap = f"lap {session.lap}" if session.lap is not None else "lap –"
    t = f"t {session.t:.1f} s" if session.t is not None else "waiting for data"
    head = Text(f"tyrefit live · {title} · {t} · {lap} · {session.frames} frames", style="bold")
    table = Table(expand=False, header_style="bold")
    for col in ("corner", "reading °C", "tread °C", "carcass °C", "30 s forecast °C", "p1 scale", "NIS (window)"):
        table.add_column(col, justify="right" if col != "corner" else "left")
    for c in session.corners:
        v = session.view[c]
        e = v.estimate
        est = session.estimators[c]
        reading = f"{v.reading:.0f}" if v.reading is not None else "–"
        if e is None:
            table.add_row(c, reading, "–", "–", "–", "–", "–")
            continue
        fc = f"{v.forecast.low:.0f} – {v.forecast.high:.0f}" if v.forecast is not None else "after a lap"
        p1 = _pm(e.value(P1_SCALE), e.sigma(P1_SCALE), ".3f") if P1_SCALE in e.names else "not tracked"
        nis, style = _health(est)
        table.add_row(c, reading, _pm(e.tread, e.sigma("tread")), _pm(e.carcass, e.sigma("carcass")), fc, p1,
                      Text(nis, style=style))
    parts = [head, table]
    if log is not None and log.first:
        parts.append(Text("stream: " + "; ".join(f"{log.counts[k]} {k}" for k in log.first), style="yellow"))
    for ev in events:
        parts.append(Text(ev, style="cyan"))
    return Group(*parts)


class Dashboard:
    """A :class:`~tyrefit.live.session.Sink` that shows :func:`render` in a rich Live display."""

    def __init__(self, session: LiveSession, title: str, log: StreamLog, console: Console | None = None) -> None:
        self.session, self.title, self.log = session, title, log
        self.events: deque = deque(maxlen=4)
        self._live = Live(self.picture(), console=console, auto_refresh=False, transient=False)
        self._next = 0.0

    def picture(self) -> Group:
        return render(self.session, self.title, self.log, list(self.events))

    def start(self) -> "Dashboard":
        self._live.start()
        return self

    def tick(self, force: bool = False) -> None:
        now = time.monotonic()
        if force or now >= self._next:
            self._next = now + 1.0 / REFRESH_HZ
            self._live.update(self.picture(), refresh=True)

    # ------------------------------------------------------------ sink
    def frame(self, frame, estimates) -> None:
        self.tick()

    def forecasts(self, t, forecasts) -> None:
        pass

    def event(self, t: float, corner: str | None, message: str) -> None:
        self.events.append(f"{t:8.1f} s {corner or 'all'}: {message}")

    def close(self, summary: dict) -> None:
        self.tick(force=True)
        self._live.stop()
