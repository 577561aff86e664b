"""The one time grid of :func:`~tyrefit.io.align.build_telemetry`: its span, its gaps, the channels on it.

Steps 3 to 5 of :mod:`tyrefit.io.align` (grid, gaps, interpolation), one function each:
:func:`grid_span` finds the rate and the span the input channels share, :func:`cut_gaps` finds
every channel's gaps (short ones interpolated, long ones in an input cut out of the grid, long
ones elsewhere left NaN) and :func:`resample` puts every channel on the rows that are kept.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..exceptions import TelemetryError
from .channel_map import ChannelMap
from .plausibility import check_grid_size, check_sample_interval
from .raw import Diagnostics, RawChannel, RawRecording, median_rate
from .schema import canonical_columns, interpolation_of, unit_of
from .telemetry import ChannelInfo, GapInfo

#: longest gap [s] in an input channel that is interpolated; longer gaps are cut out
MAX_INTERP_GAP = 0.2
#: channels that change over minutes (air and track temperature, often sent every few seconds)
SLOW_CHANNELS = frozenset({"ambient_temp", "track_temp"})
#: longest gap [s] in a slow channel that is interpolated
SLOW_INTERP_GAP = 120.0
_EPS = 1e-9


@dataclass
class Grid:
    """The uniform grid from ``t0`` at ``rate`` Hz, and which of its rows survive the cut gaps."""

    rate: float
    t0: float
    times: np.ndarray  #: every row's time, before the cuts
    keep: np.ndarray   #: rows outside every cut gap

    @property
    def n_rows(self) -> int:
        return self.times.size

    @property
    def rows(self) -> np.ndarray:
        """Indices of the kept rows."""
        return np.flatnonzero(self.keep)

    @property
    def kept(self) -> np.ndarray:
        """The times of the kept rows."""
        return self.times[self.rows]

    def segments(self) -> list[tuple[int, int]]:
        """Row ranges ``[start, stop)`` of the kept rows between cuts."""
        rows = self.rows
        breaks = np.flatnonzero(np.diff(rows) != 1) + 1
        return [(int(a), int(b)) for a, b in zip(np.r_[0, breaks], np.r_[breaks, rows.size])]


@dataclass
class GapCut:
    """What :func:`cut_gaps` found: every gap, the rows filled across short ones, the spans left NaN."""

    gaps: list[GapInfo]
    interp_rows: np.ndarray
    nan_spans: dict[str, list[tuple[float, float]]]


def find_gaps(t: np.ndarray, v: np.ndarray) -> tuple[list[tuple[float, float, float]], float]:
    """Gaps of one channel: list of (t_before, t_after, duration) and the nominal period.

    A gap is a pair of consecutive valid values more than 1.5 nominal periods
    apart (nominal period: median spacing of all the channel's time stamps);
    its duration is the time without a value, ``t_after - t_before - period``.
    """
    if t.size < 2:
        return [], float("nan")
    period = float(np.median(np.diff(t)))
    ok = np.isfinite(v)
    tv = t[ok]
    if tv.size < 2:
        return [], period
    d = np.diff(tv)
    idx = np.flatnonzero(d > 1.5 * period)
    return [(float(tv[i]), float(tv[i + 1]), float(d[i] - period)) for i in idx], period


def _fmt_names(names: list[str], limit: int = 4) -> str:
    shown = ", ".join(names[:limit])
    return shown + (f" and {len(names) - limit} more" if len(names) > limit else "")


def _fmt_gaps(gaps: list[tuple[float, float, float]], limit: int = 3) -> str:
    shown = ", ".join(f"{dur:.3g} s at t = {a:.3f} s" for a, _b, dur in gaps[:limit])
    return shown + (f" and {len(gaps) - limit} more" if len(gaps) > limit else "")


def grid_span(chans: dict[str, RawChannel], cut_set: list[str], rec: RawRecording, cmap: ChannelMap,
              grid_rate: float | None, diag: Diagnostics) -> Grid:
    """The grid at ``grid_rate`` (default: the fastest input's rate) from the latest start to the earliest end."""
    check_sample_interval(chans, cut_set, rec, cmap)
    rate = float(grid_rate) if grid_rate else max(median_rate(chans[n].t[np.isfinite(chans[n].v)])
                                                   for n in cut_set if n in chans)
    if not np.isfinite(rate) or rate <= 0:
        raise TelemetryError(f"{rec.source}: cannot find a sample rate: the input channels hold fewer "
                             "than two values each")
    starts, ends = [], []
    for n in cut_set:
        ch = chans[n]
        ok = np.isfinite(ch.v)
        if not ok.any():
            raise TelemetryError(f"{rec.source}: input channel {n} ({ch.source}) holds no value at all")
        if n in SLOW_CHANNELS:
            continue  # held at its first and last value up to SLOW_INTERP_GAP beyond its ends
        starts.append((float(ch.t[ok][0]), n))
        ends.append((float(ch.t[ok][-1]), n))
    t0, n_start = max(starts)
    t1, n_end = min(ends)
    if t1 <= t0:
        raise TelemetryError(f"{rec.source}: the input channels do not overlap in time "
                             f"({n_start} starts at {t0:.3f} s after {n_end} ends at {t1:.3f} s)")
    first_any = min(s for s, _ in starts)
    last_any = max(e for e, _ in ends)
    if t0 - first_any > MAX_INTERP_GAP:
        diag.warn(f"{n_start} starts at t = {t0:.3f} s: the first {t0 - first_any:.2f} s of the recording "
                  "are dropped because it has no value there")
    if last_any - t1 > MAX_INTERP_GAP:
        diag.warn(f"{n_end} ends at t = {t1:.3f} s: the last {last_any - t1:.2f} s of the recording "
                  "are dropped because it has no value there")
    check_grid_size(t0, t1, rate, rec)
    n_rows = int(np.floor((t1 - t0) * rate + 1e-6)) + 1
    times = np.minimum(t0 + np.arange(n_rows) / rate, t1)  # the last row within 1e-6 periods of t1 ends at t1
    return Grid(rate, t0, times, np.ones(n_rows, dtype=bool))


def cut_gaps(chans: dict[str, RawChannel], cut_set: list[str], grid: Grid, diag: Diagnostics) -> GapCut:
    """Find the gaps of every linear channel; cut the long ones of ``cut_set`` out of ``grid.keep``."""
    grid_t = grid.times
    gaps: list[GapInfo] = []
    cuts: list[tuple[float, float]] = []
    interp_rows = np.zeros(grid.n_rows, dtype=bool)
    nan_spans: dict[str, list[tuple[float, float]]] = {}
    said: dict[tuple, list[str]] = {}  # (kind, gaps) -> channels, so that each kind is said once
    for n in [n for n in chans if interpolation_of(n) == "linear"]:
        ch = chans[n]
        found, _per = find_gaps(ch.t, ch.v)
        limit = SLOW_INTERP_GAP if n in SLOW_CHANNELS else MAX_INTERP_GAP
        short = [g for g in found if g[2] <= limit + _EPS]
        long_ = [g for g in found if g[2] > limit + _EPS]
        for a, b, dur in short:
            gaps.append(GapInfo(n, a, b, dur, "interpolated"))
            if n in cut_set:
                interp_rows |= (grid_t > a + _EPS) & (grid_t < b - _EPS)
        if short:
            said.setdefault((f"of up to {limit:g} s interpolated linearly", tuple(short)), []).append(n)
        if long_:
            action = "cut" if n in cut_set else "left NaN"
            for a, b, dur in long_:
                gaps.append(GapInfo(n, a, b, dur, action))
                if action == "cut":
                    cuts.append((a, b))
                else:
                    nan_spans.setdefault(n, []).append((a, b))
            kind = (f"longer than {limit:g} s cut out of the grid (the data is split into segments there)"
                    if action == "cut" else f"longer than {limit:g} s left as NaN")
            said.setdefault((kind, tuple(long_)), []).append(n)
    for (kind, found), names in said.items():
        who = (f"{names[0]} ({chans[names[0]].source})" if len(names) == 1 else
               f"{len(names)} channels ({_fmt_names(names)})")
        diag.warn(f"{who}: {len(found)} gap(s) {kind}: {_fmt_gaps(list(found))}")
    for a, b in cuts:
        grid.keep &= ~((grid_t > a + _EPS) & (grid_t < b - _EPS))
    return GapCut(gaps, interp_rows, nan_spans)


def _linear_column(n: str, tv: np.ndarray, vv: np.ndarray, kept: np.ndarray,
                   nan_spans: list[tuple[float, float]]) -> np.ndarray:
    """A linear channel interpolated onto the kept rows (a slow channel held up to SLOW_INTERP_GAP past its ends)."""
    held = n in SLOW_CHANNELS and tv.size and kept.size
    left = vv[0] if held and tv[0] - kept[0] <= SLOW_INTERP_GAP else np.nan
    right = vv[-1] if held and kept[-1] - tv[-1] <= SLOW_INTERP_GAP else np.nan
    col = np.interp(kept, tv, vv, left=left, right=right) if tv.size else np.full(kept.size, np.nan)
    for a, b in nan_spans:
        col[(kept > a + _EPS) & (kept < b - _EPS)] = np.nan
    return col


def _sampled_column(n: str, tv: np.ndarray, vv: np.ndarray, grid: Grid, new_pos: np.ndarray,
                    notes: list[str]) -> tuple[np.ndarray, np.ndarray]:
    """Real readings at their nearest kept row, never invented: the column and the rows measured.

    ``new_pos``: each grid row's index among the kept rows (-1 for a row cut out).
    """
    rows = np.flatnonzero(new_pos >= 0)
    col = np.full(rows.size, np.nan)
    mask = np.zeros(rows.size, dtype=bool)
    k = np.rint((tv - grid.t0) * grid.rate).astype(np.int64)
    inside = (k >= 0) & (k < grid.n_rows)
    k_in = k[inside]
    on_row = np.zeros(k.shape, dtype=bool)
    on_row[inside] = grid.keep[k_in]
    pos = np.full(k.shape, -1, dtype=np.int64)
    pos[on_row] = new_pos[k[on_row]]
    sel = np.flatnonzero(on_row)
    # nearest reading wins when two fall on one row
    dist = np.abs(tv[sel] - grid.times[k[sel]])
    order = np.lexsort((dist, pos[sel]))
    sel_sorted = sel[order]
    first = np.r_[True, np.diff(pos[sel_sorted]) != 0] if sel_sorted.size else np.zeros(0, bool)
    winners = sel_sorted[first]
    col[pos[winners]] = vv[winners]
    mask[pos[winners]] = True
    n_out = int(tv.size - on_row.sum())
    n_dup = int(sel.size - winners.size)
    if n_out:
        notes.append(f"{n}: {n_out} reading(s) outside the grid or inside a cut gap not used")
    if n_dup:
        notes.append(f"{n}: sampled faster than the {grid.rate:g} Hz grid; {n_dup} reading(s) "
                     "sharing a row with a nearer one not used")
    return col, mask


def resample(chans: dict[str, RawChannel], grid: Grid, cut: GapCut, diag: Diagnostics
             ) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray], dict[str, ChannelInfo]]:
    """Every channel on the kept rows, by its interpolation kind: the columns, the measured masks, the infos."""
    rows = grid.rows
    kept, n_kept = grid.times[rows], rows.size
    new_pos = np.full(grid.n_rows, -1, dtype=np.int64)
    new_pos[rows] = np.arange(rows.size)
    data: dict[str, np.ndarray] = {}
    measured: dict[str, np.ndarray] = {}
    infos: dict[str, ChannelInfo] = {}
    dropped_notes: list[str] = []
    for n in canonical_columns():
        if n == "time" or n not in chans:
            continue
        ch = chans[n]
        ok = np.isfinite(ch.v)
        tv, vv = ch.t[ok], ch.v[ok]
        kind = interpolation_of(n)
        if kind == "linear":
            col = _linear_column(n, tv, vv, kept, cut.nan_spans.get(n, []))
            rate_src = median_rate(ch.t)
        elif kind == "step":
            i = np.searchsorted(tv, kept + _EPS, side="right") - 1
            col = np.where(i >= 0, vv[np.clip(i, 0, None)] if vv.size else np.nan, np.nan)
            rate_src = median_rate(ch.t)
        else:
            col, measured[n] = _sampled_column(n, tv, vv, grid, new_pos, dropped_notes)
            rate_src = median_rate(tv)
        data[n] = col
        missing = float(1.0 - (measured[n].mean() if n in measured else np.isfinite(col).mean())) \
            if n_kept else 1.0
        infos[n] = ChannelInfo(n, ch.source, ch.unit if ch.unit is not None else unit_of(n), rate_src,
                               int(ok.sum()), missing)
    for note in dropped_notes:
        diag.note(note)
    return data, measured, infos


__all__ = ["MAX_INTERP_GAP", "SLOW_CHANNELS", "SLOW_INTERP_GAP", "Grid", "GapCut", "find_gaps", "grid_span",
           "cut_gaps", "resample"]
