"""Track: bundled Catalunya lines, smooth periodic curvature, any x_m,y_m file, clear errors."""

from __future__ import annotations

import math

import numpy as np
import pytest

from tyrefit.exceptions import TyrefitError
from tyrefit.vehicle import Track, TrackError


def write_circle(path, radius, spacing=5.0, *, header="# x_m,y_m", extra_column=False, repeat_first=False):
    n = int(round(2 * math.pi * radius / spacing))
    th = np.linspace(0.0, 2 * math.pi, n, endpoint=False)
    rows = np.column_stack([radius * np.cos(th), radius * np.sin(th)])
    if extra_column:
        rows = np.column_stack([rows, np.full(n, 5.9), np.full(n, 6.1)])
    if repeat_first:
        rows = np.vstack([rows, rows[:1]])
    lines = ([header] if header else []) + [",".join(f"{v:.9f}" for v in r) for r in rows]
    path.write_text("\n".join(lines) + "\n")
    return path


@pytest.fixture(scope="module")
def race():
    return Track.catalunya()


def test_race_line_length_and_closure(race):
    assert 4560.0 < race.length < 4585.0  # TUMFTM race line: about 4.57 km
    assert race.name == "catalunya-race"
    assert race.ds == pytest.approx(1.0, rel=1e-3)
    # the loop closes: position and heading run continuously through s = L
    x, y = race.position_at(np.array([0.0, race.length]))
    assert x[0] == pytest.approx(x[1]) and y[0] == pytest.approx(y[1])
    turning = race.heading[-1] - race.heading[0] + race.curvature[-1] * race.ds
    assert turning == pytest.approx(-2 * math.pi, abs=2e-3)  # clockwise circuit, one turn
    assert np.sum(race.curvature) * race.ds == pytest.approx(-2 * math.pi, abs=2e-3)


def test_curvature_is_periodic_and_smooth(race):
    k = race.curvature
    assert np.allclose(race.curvature_at(race.s + race.length), k)
    assert np.allclose(race.curvature_at(race.s - 3 * race.length), k)
    dk = np.diff(np.append(k, k[0])) / race.ds  # the last step crosses the seam
    seam = abs(dk[-1])
    assert seam <= 3 * np.median(np.abs(dk)) + 1e-6  # nothing special at s = 0
    assert np.max(np.abs(dk)) < 5e-3  # no spikes: 1/m per m
    assert np.max(np.abs(np.diff(dk))) / race.ds < 1e-3
    # radii of the slowest bends are F1-like (tens of metres), nothing tighter
    assert 20.0 < 1.0 / np.max(np.abs(k)) < 40.0


def test_centre_line_and_resampling():
    centre = Track.catalunya("centre", ds=2.0)
    assert 4630.0 < centre.length < 4670.0
    assert centre.ds == pytest.approx(2.0, rel=1e-3)
    with pytest.raises(TrackError, match="unknown Catalunya line"):
        Track.catalunya("pit")


def test_circle_file_has_constant_curvature(tmp_path):
    radius = 80.0
    track = Track.from_csv(write_circle(tmp_path / "circle.csv", radius))
    assert track.length == pytest.approx(2 * math.pi * radius, rel=1e-6)
    assert np.allclose(track.curvature, 1.0 / radius, rtol=1e-4)  # counter-clockwise: left bend
    assert track.name == "circle"


@pytest.mark.parametrize("kw", [dict(header="x_m,y_m"), dict(header=""), dict(extra_column=True),
                                dict(repeat_first=True), dict(header="# x_m,y_m,w_tr_right_m,w_tr_left_m",
                                                              extra_column=True)])
def test_any_file_in_the_format_reads(tmp_path, kw):
    track = Track.from_csv(write_circle(tmp_path / "t.csv", 50.0, **kw))
    assert np.allclose(track.curvature, 1 / 50.0, rtol=1e-3)


def test_clockwise_circle_has_negative_curvature(tmp_path):
    path = write_circle(tmp_path / "cw.csv", 60.0)
    rows = path.read_text().splitlines()
    path.write_text("\n".join([rows[0]] + rows[1:][::-1]) + "\n")
    assert np.allclose(Track.from_csv(path).curvature, -1 / 60.0, rtol=1e-3)


@pytest.mark.parametrize("content, message", [
    ("# x_m,y_m\n1,2\n3,oops\n", "line 3"),
    ("x_m\n1\n2\n3\n", "one column"),
    ("# x_m,y_m\n1,2\n3,4,5\n", "columns"),
    ("# x_m,y_m\n0,0\nnan,1\n", "finite"),
    ("# x_m,y_m\n0,0\n1,0\n1,1\n", "distinct points"),
    ("# only a comment\n", "no x_m,y_m rows"),
])
def test_malformed_files_are_refused(tmp_path, content, message):
    path = tmp_path / "bad.csv"
    path.write_text(content)
    with pytest.raises(TrackError, match=message) as err:
        Track.from_csv(path)
    assert isinstance(err.value, TyrefitError)
    assert "bad.csv" in str(err.value)


def test_open_path_and_jumbled_points_are_refused(tmp_path):
    th = np.linspace(0.0, math.pi, 40)  # half a circle: does not close
    half = tmp_path / "half.csv"
    half.write_text("\n".join(f"{100 * math.cos(t)},{100 * math.sin(t)}" for t in th))
    with pytest.raises(TrackError, match="closed circuit"):
        Track.from_csv(half)
    rng = np.random.default_rng(0)
    th = rng.permutation(np.linspace(0.0, 2 * math.pi, 60, endpoint=False))
    jumbled = tmp_path / "jumbled.csv"
    jumbled.write_text("\n".join(f"{100 * math.cos(t)},{100 * math.sin(t)}" for t in th))
    with pytest.raises(TrackError):
        Track.from_csv(jumbled)


def test_missing_file_and_bad_settings(tmp_path):
    with pytest.raises(TrackError, match="not found"):
        Track.from_csv(tmp_path / "nope.csv")
    path = write_circle(tmp_path / "c.csv", 50.0)
    with pytest.raises(TrackError, match="ds"):
        Track.from_csv(path, ds=0.0)
    with pytest.raises(TrackError, match="smooth"):
        Track.from_csv(path, smooth_m=-1.0)


def test_track_arrays_are_read_only(race):
    with pytest.raises(ValueError):
        race.curvature[0] = 1.0
