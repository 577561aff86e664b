"""Closed circuits: a smooth periodic path with arc length, heading and curvature.

A track file is a CSV of points along the path, ``x_m,y_m[,...]`` (metres; more
columns, such as the track widths of a centre-line file, are ignored).  Lines
that start with ``#`` are comments and a first non-numeric row is taken as a
header.  The points form an *open* loop: the last point is followed by the
first (a repeated first point at the end is accepted and dropped).

The path is a periodic cubic spline through the points over their cumulative
chord length; it is resampled at a fixed arc-length step ``ds`` and its
curvature is lightly smoothed by a periodic Gaussian filter (``smooth_m``, the
standard deviation in metres) so that the lap simulation sees no spikes from
the spline's piecewise-linear second derivative.  The smoothing keeps the total
turning angle and leaves a constant curvature (a circle) unchanged.

Sign conventions: ``heading`` is the angle of the direction of travel from the
x axis, counter-clockwise positive [rad]; ``curvature`` is d(heading)/ds
[1/m], positive in a left-hand (counter-clockwise) bend.  Circuit de
Catalunya runs clockwise, so most of its bends are right-handers (kappa < 0).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import numpy as np
from scipy.interpolate import CubicSpline
from scipy.ndimage import gaussian_filter1d

from .errors import TrackError

__all__ = ["Track", "TrackError", "CATALUNYA_FILES"]

#: bundled files of Circuit de Catalunya (see ``tyrefit/data/tracks/NOTICE.md``)
CATALUNYA_FILES = {"race": "catalunya_raceline.csv", "centre": "catalunya_centreline.csv"}

_MIN_POINTS = 8
#: a radius below this after smoothing means points out of order or a broken file
_MIN_RADIUS_M = 2.0
#: fine sub-steps per input segment used to integrate the arc length
_SUBSTEPS = 16


@dataclass(frozen=True, eq=False)
class Track:
    """A closed circuit sampled at a fixed arc-length step.

    All arrays have one entry per node ``s = 0, ds, 2 ds, ..., length - ds``
    (the node at ``s = length`` is the node at ``s = 0``).

    Attributes
    ----------
    name:
        label of the track (file stem by default).
    s:
        arc length of each node [m].
    x, y:
        node position [m].
    heading:
        tangent direction [rad], counter-clockwise from the x axis, unwrapped.
    curvature:
        signed path curvature [1/m], > 0 in left-hand bends.
    length:
        lap length [m].
    """

    name: str
    s: np.ndarray
    x: np.ndarray
    y: np.ndarray
    heading: np.ndarray
    curvature: np.ndarray
    length: float

    @property
    def ds(self) -> float:
        """Arc-length step between nodes [m]."""
        return self.length / self.s.size

    @property
    def n(self) -> int:
        """Number of nodes."""
        return int(self.s.size)

    def curvature_at(self, s: np.ndarray | float) -> np.ndarray:
        """Curvature [1/m] at arc length ``s`` [m] (any real value: the lap repeats),
        linear between nodes."""
        return self._periodic(self.curvature, s)

    def position_at(self, s: np.ndarray | float) -> tuple[np.ndarray, np.ndarray]:
        """Position (x, y) [m] at arc length ``s`` [m], linear between nodes."""
        return self._periodic(self.x, s), self._periodic(self.y, s)

    def _periodic(self, values: np.ndarray, s: np.ndarray | float) -> np.ndarray:
        nodes = np.append(self.s, self.length)
        return np.interp(np.mod(s, self.length), nodes, np.append(values, values[0]))

    # ------------------------------------------------------------------ builders
    @classmethod
    def catalunya(cls, line: str = "race", *, ds: float = 1.0, smooth_m: float = 5.0) -> Track:
        """Circuit de Catalunya from the bundled TUMFTM files.

        ``line="race"`` (default) is the minimum-curvature race line (4.57 km);
        ``line="centre"`` the centre line (4.65 km), which is smoothed in the
        source data and opens the slowest chicane (apex speeds there come out high).
        """
        if line not in CATALUNYA_FILES:
            raise TrackError(f"unknown Catalunya line {line!r}: use one of {sorted(CATALUNYA_FILES)}")
        return _bundled(CATALUNYA_FILES[line], float(ds), float(smooth_m), f"catalunya-{line}")

    @classmethod
    def from_csv(cls, path: str | Path, *, ds: float = 1.0, smooth_m: float = 5.0,
                 name: str | None = None) -> Track:
        """Read a track file (``x_m,y_m[,...]``, see the module docstring) and fit the path.

        Raises :class:`TrackError` for a missing or malformed file or a path that
        does not close.
        """
        path = Path(path)
        x, y = _read_points(path)
        return cls.from_points(x, y, ds=ds, smooth_m=smooth_m, name=name or path.stem, source=str(path))

    @classmethod
    def from_points(cls, x, y, *, ds: float = 1.0, smooth_m: float = 5.0, name: str = "track",
                    source: str = "points") -> Track:
        """Fit the closed path through points ``x, y`` [m] (open loop, in driving order)."""
        if not (math.isfinite(ds) and ds > 0):
            raise TrackError(f"track step ds must be a positive number of metres, got {ds!r}")
        if not (math.isfinite(smooth_m) and smooth_m >= 0):
            raise TrackError(f"curvature smoothing smooth_m must be >= 0 m, got {smooth_m!r}")
        pts = _clean_loop(np.column_stack([np.asarray(x, float), np.asarray(y, float)]), source)
        closed = np.vstack([pts, pts[:1]])
        chord = np.hypot(*np.diff(closed, axis=0).T)
        u = np.concatenate([[0.0], np.cumsum(chord)])
        spline = CubicSpline(u, closed, bc_type="periodic")

        # arc length s(u) by trapezoidal integration of |dr/du| on a fine grid
        u_fine = np.linspace(0.0, u[-1], chord.size * _SUBSTEPS + 1)
        speed = np.hypot(*spline(u_fine, 1).T)
        s_fine = np.concatenate([[0.0], np.cumsum(0.5 * (speed[1:] + speed[:-1]) * np.diff(u_fine))])
        length = float(s_fine[-1])

        n = max(int(round(length / ds)), 4 * _MIN_POINTS)
        s = np.arange(n) * (length / n)
        u_s = np.interp(s, s_fine, u_fine)
        xy, d1, d2 = spline(u_s), spline(u_s, 1), spline(u_s, 2)
        heading = np.unwrap(np.arctan2(d1[:, 1], d1[:, 0]))
        kappa = (d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0]) / np.hypot(d1[:, 0], d1[:, 1]) ** 3
        if smooth_m > 0:
            kappa = gaussian_filter1d(kappa, smooth_m / (length / n), mode="wrap")
        i_max = int(np.argmax(np.abs(kappa)))
        if abs(kappa[i_max]) > 1.0 / _MIN_RADIUS_M:
            raise TrackError(
                f"{source}: the fitted path turns on a radius of {1 / abs(kappa[i_max]):.2f} m at "
                f"s = {s[i_max]:.0f} m; are the points in driving order and free of repeats or jumps?")
        arrays = [s, xy[:, 0].copy(), xy[:, 1].copy(), heading, kappa]
        for a in arrays:
            a.flags.writeable = False
        return cls(name, *arrays, length)


@functools.lru_cache(maxsize=8)
def _bundled(filename: str, ds: float, smooth_m: float, name: str) -> Track:
    """A bundled track, fitted once per setting (tracks are immutable)."""
    ref = resources.files("tyrefit") / "data" / "tracks" / filename
    with resources.as_file(ref) as path:
        return Track.from_csv(path, ds=ds, smooth_m=smooth_m, name=name)


def _read_points(path: Path) -> tuple[np.ndarray, np.ndarray]:
    """Parse ``x_m,y_m[,...]`` rows; comments (#), blank lines and one header row are skipped."""
    if not path.is_file():
        raise TrackError(f"track file {path} not found")
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise TrackError(f"cannot read track file {path}: {exc}") from None
    rows: list[tuple[float, float]] = []
    n_cols = None
    header_allowed = True
    for lineno, raw in enumerate(text.splitlines(), start=1):
        line = raw.strip()
        if not line or line.startswith("#"):
            continue
        fields = [f.strip() for f in line.split(",")]
        try:
            values = [float(f) for f in fields]
        except ValueError:
            if header_allowed:
                header_allowed = False
                continue
            raise TrackError(f"{path}, line {lineno}: {line!r} is not a row of numbers; "
                             "a track file has rows x_m,y_m[,...]") from None
        header_allowed = False
        if len(values) < 2:
            raise TrackError(f"{path}, line {lineno}: one column only; a track row needs x_m,y_m")
        if n_cols is not None and len(values) != n_cols:
            raise TrackError(f"{path}, line {lineno}: {len(values)} columns where the rows above have {n_cols}")
        n_cols = len(values)
        if not (math.isfinite(values[0]) and math.isfinite(values[1])):
            raise TrackError(f"{path}, line {lineno}: x_m,y_m must be finite numbers, got {line!r}")
        rows.append((values[0], values[1]))
    if not rows:
        raise TrackError(f"{path}: no x_m,y_m rows found")
    xy = np.asarray(rows)
    return xy[:, 0], xy[:, 1]


def _clean_loop(pts: np.ndarray, source: str) -> np.ndarray:
    """Drop repeated points (and a repeated first point at the end); check the loop closes."""
    if pts.ndim != 2 or not np.all(np.isfinite(pts)):
        raise TrackError(f"{source}: track points must be finite x, y pairs")
    if len(pts):
        keep = np.concatenate([[True], np.hypot(*np.diff(pts, axis=0).T) > 1e-6])
        pts = pts[keep]
    if len(pts) > 1 and np.hypot(*(pts[-1] - pts[0])) <= 1e-6:
        pts = pts[:-1]
    if len(pts) < _MIN_POINTS:
        raise TrackError(f"{source}: {len(pts)} distinct points; a closed track needs at least {_MIN_POINTS}")
    steps = np.hypot(*np.diff(pts, axis=0).T)
    gap = float(np.hypot(*(pts[0] - pts[-1])))
    if gap > 2.0 * steps.max():
        raise TrackError(
            f"{source}: the last point is {gap:.1f} m from the first while the longest step between "
            f"points is {steps.max():.1f} m: the points do not describe a closed circuit")
    return pts
