"""What the game readers (:mod:`~tyrefit.io.games.f1`, :mod:`~tyrefit.io.games.forza`, :mod:`~tyrefit.io.games.iracing`) share.

* :func:`increasing`: which samples to keep when a game's clock repeats or runs backwards;
* :func:`add_channel`: one raw canonical channel, with its source entry for ``tyrefit inspect``;
* :func:`zero_at_rest`: a suspension travel made a damper position (0 at the static ride height);
* :func:`check_signs`: the sign conventions of lateral acceleration, yaw rate and steering checked
  against each other on the recording itself (a steady corner has ``a_y = v r``);
* :func:`warn_no_forces`: the warning of a format that carries no wheel loads or forces.
"""

from __future__ import annotations

import numpy as np

from ..raw import Diagnostics, RawChannel, RawRecording, entry_for
from ..schema import CORNERS

#: below this speed [m/s] the car is at rest (the static ride height of :func:`zero_at_rest`)
REST_SPEED = 0.5
#: readings at rest needed to take the static ride height from them
REST_READINGS = 3
#: lateral acceleration [m/s^2] and speed [m/s] above which the sign check looks at a sample
_SIGN_AY, _SIGN_V, _SIGN_SAMPLES = 2.0, 5.0, 20


def increasing(t: np.ndarray) -> np.ndarray:
    """Mask of the samples later than every sample before them (repeats and backward jumps dropped)."""
    t = np.asarray(t, dtype=float)
    return t > np.maximum.accumulate(np.r_[-np.inf, t[:-1]])


def add_channel(rec: RawRecording, name: str, t: np.ndarray, v, unit: str | None, source: str) -> None:
    """Add the raw canonical channel ``name`` (values in ``unit``) read from ``source``."""
    v = np.asarray(v, dtype=float)
    rec.channels[name] = RawChannel(name, source, unit, np.asarray(t, dtype=float), v)
    rec.entries.append(entry_for(source, "column", rec.channels[name].t, v, unit or "", canonical=name))


def zero_at_rest(travel: np.ndarray, speed: np.ndarray, what: str, diag: Diagnostics) -> np.ndarray:
    """``travel`` (compression positive) less its static value: the median at rest, else the median.

    Without :data:`REST_READINGS` readings below :data:`REST_SPEED` the whole recording's median is
    taken, which includes the median aero compression: a warning says so.
    """
    travel = np.asarray(travel, dtype=float)
    rest = np.isfinite(travel) & (np.abs(speed) < REST_SPEED)
    if rest.sum() >= REST_READINGS:
        static = float(np.median(travel[rest]))
        diag.note(f"{what}: zeroed at the static ride height (median of {int(rest.sum())} readings at rest)")
    else:
        static = float(np.nanmedian(travel)) if np.isfinite(travel).any() else 0.0
        diag.warn(f"{what}: no reading at rest (speed below {REST_SPEED} m/s), so the dampers are zeroed at their "
                  "median over the recording; loads derived from them miss the median aero compression")
    return travel - static


def check_signs(speed: np.ndarray, accel_y: np.ndarray, yaw_rate: np.ndarray, steering: np.ndarray | None,
                names: str, diag: Diagnostics) -> None:
    """Warn when left-positive ``accel_y``, ``yaw_rate`` (and ``steering``) disagree in a corner.

    In a corner ``accel_y`` and ``speed * yaw_rate`` have one sign, and so do ``steering`` and
    ``yaw_rate`` (below the limit); a recording where most corner samples disagree has one of the
    channels with the opposite sign convention.  ``names`` names the source channels for the message.
    """
    v, ay, r = (np.asarray(x, dtype=float) for x in (speed, accel_y, yaw_rate))
    corner = np.isfinite(v) & np.isfinite(ay) & np.isfinite(r) & (np.abs(ay) > _SIGN_AY) & (v > _SIGN_V)
    if corner.sum() < _SIGN_SAMPLES:
        return
    if np.mean(np.sign(ay[corner]) == np.sign(v[corner] * r[corner])) < 0.5:
        diag.warn(f"accel_y and yaw_rate disagree in sign in most corner samples (a_y = v r expected, both "
                  f"positive to the left): one of {names} has the opposite sign convention; check the source")
    if steering is not None:
        d = np.asarray(steering, dtype=float)
        ok = corner & np.isfinite(d)
        if ok.sum() >= _SIGN_SAMPLES and np.mean(np.sign(d[ok]) == np.sign(r[ok])) < 0.5:
            diag.warn(f"steering and yaw_rate disagree in sign in most corner samples (both positive to the left "
                      f"expected): one of {names} has the opposite sign convention; check the source")


def warn_no_forces(what: str, rec: RawRecording, diag: Diagnostics) -> None:
    """The warning of a format without wheel loads or forces: which model inputs are missing, and the way out."""
    missing = [b for b in ("fx", "fy", "fz", "wheel_vx", "slip_angle", "slip_ratio")
               if not any(f"{b}_{c}" in rec.channels for c in CORNERS)]
    if not missing:
        return
    diag.warn(f"{what} carries no {', '.join(f'{b}_C' for b in missing)} (no tyre loads or forces): a fit needs "
              "them derived from the car's motion with a car description: `tyrefit derive FILE --car car.yaml "
              "-o derived.mcap` or `tyrefit fit FILE --car car.yaml` (tyrefit.vehicle.derive.derive_file; "
              "tyrefit.io.load(FILE, inputs=DERIVE_INPUTS) reads the file as it is)")


__all__ = ["REST_SPEED", "increasing", "add_channel", "zero_at_rest", "check_signs", "warn_no_forces"]
