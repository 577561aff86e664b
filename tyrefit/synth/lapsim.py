"""Quasi-steady-state lap simulation and the kinematics/forces part of synthetic stints.

The car (:class:`~tyrefit.vehicle.Car`) drives a closed track
(:class:`~tyrefit.vehicle.Track`) at the limit of a g-g-v envelope built
from its own four tyres: at each speed the largest lateral acceleration with
no tyre force along the path (``ay_max``, "apex limit"), and for each share
``r = |ay| / ay_max`` of it the largest traction and braking accelerations
that keep every tyre inside ``limit`` of its friction circle (traction also
limited by the engine power).  Speeds follow from

1. apex limits ``v^2 |kappa| <= ay_max(v)`` at every node,
2. a forward pass (accelerate as hard as the envelope and power allow),
3. a backward pass (brake as hard as the envelope allows),

each acceleration being checked at both ends of its step, so the constant
acceleration of each step between nodes lies inside the envelope at both nodes.

A stint (:func:`solve_stint`) runs several laps in one continuous solution
with a flying start: the passes start in an extra lap in lap-1 conditions at
its slowest apex (where the speed is the apex limit whatever came before) and
end in an extra lap in last-lap conditions at its slowest apex; both extras
are cut off, so lap 1 starts at the speed the car carries onto the line on a
flying lap (with no variation the solution is exactly periodic).  Laps differ
as real laps do (:class:`LapVariation`, all drawn from one
``numpy.random.Generator`` seeded by ``seed``): a grip factor per lap, fuel
burning off, and a driver who leaves a smoothly varying small share of the
envelope unused in corners, under braking (braking points) and on throttle.

:meth:`StintSolution.sample` resamples the solution uniformly in time with
exact constant-acceleration kinematics inside each step and evaluates the
wheel forces, slips and speeds at every sample (:meth:`Car.wheel_states`), so
``sum(Fz) = m g + downforce``, ``sum(Fy) = m v^2 kappa`` and ``sum(Fx) = m ax +
drag`` hold at each sample.
"""

from __future__ import annotations

import math
import time as _time
from dataclasses import asdict, dataclass, field

import numpy as np
import pandas as pd
from scipy.ndimage import gaussian_filter1d

from ..io.schema import CORNERS
from ..vehicle import Car, Track, WheelStates
from ..vehicle import sliding_power as wheel_sliding_power
from .envelope import Envelope, apex_speed_sq, build_envelopes
from .errors import SynthError

__all__ = ["LapVariation", "StintSolution", "solve_stint", "simulate_stint", "sliding_power",
           "STINT_COLUMNS", "WHEEL_CHANNELS"]

#: per-corner channels of a stint frame, in column order
WHEEL_CHANNELS = ("wheel_vx", "fx", "fy", "fz", "slip_angle", "slip_ratio", "brake_power")
#: columns of the frame :func:`simulate_stint` returns
STINT_COLUMNS = ("time", "lap", "distance", "speed") + tuple(
    f"{base}_{c}" for base in WHEEL_CHANNELS for c in CORNERS)

_V_FLOOR = 1.0  #: lowest speed a pass may reach [m/s]


# ---------------------------------------------------------------------- variation
@dataclass(frozen=True)
class LapVariation:
    """How the laps of a stint differ (all random draws come from the stint's seed).

    Attributes
    ----------
    grip_spread:
        each lap's friction factor is uniform in ``1 +- grip_spread`` [-].
    fuel_per_lap:
        fuel burnt per lap [kg]; lap k runs with ``car.mass - (k - 1) fuel_per_lap``.
    lateral_margin, braking_margin, traction_margin:
        mean share of the envelope the driver leaves unused in corners, under
        braking (moves braking points by a few metres) and on throttle at
        traction-limited exits [-].  The share left unused at distance s is
        ``margin * xi(s)^2`` with ``xi`` a smooth standard-normal field
        (clipped at 3), so the driver now and then reaches the limit.
    length_scale:
        correlation length of the driver fields along the track [m].
    """

    grip_spread: float = 0.01
    fuel_per_lap: float = 1.5
    lateral_margin: float = 0.01
    braking_margin: float = 0.04
    traction_margin: float = 0.03
    length_scale: float = 150.0

    def __post_init__(self) -> None:
        bad = []
        if not 0.0 <= self.grip_spread < 0.2:
            bad.append("grip_spread (in [0, 0.2))")
        if not 0.0 <= self.fuel_per_lap <= 10.0:
            bad.append("fuel_per_lap (in [0, 10] kg)")
        for name in ("lateral_margin", "braking_margin", "traction_margin"):
            if not 0.0 <= getattr(self, name) <= 0.1:
                bad.append(f"{name} (in [0, 0.1])")
        if not self.length_scale > 0.0:
            bad.append("length_scale (> 0 m)")
        if bad:
            raise SynthError("lap variation out of range: " + ", ".join(bad))

    @classmethod
    def none(cls) -> LapVariation:
        """Identical laps: no grip change, no fuel burn, a driver exactly at the envelope."""
        return cls(0.0, 0.0, 0.0, 0.0, 0.0)


def _driver_usage(rng: np.random.Generator, distance: np.ndarray, margin: float, length_scale: float) -> np.ndarray:
    """Share of the envelope used at each ``distance`` [m], ``1 - margin xi^2``, with xi a
    smooth standard-normal field (Gaussian-filtered white noise of correlation length
    ``length_scale``, drawn on a grid of length_scale / 8 and interpolated linearly)."""
    step = length_scale / 8.0
    n = int(math.ceil(distance[-1] / step)) + 2
    white = rng.standard_normal(n)
    if margin == 0.0:
        return np.ones(distance.size)
    sigma = length_scale / step
    xi = gaussian_filter1d(white, sigma, mode="wrap") * math.sqrt(2.0 * math.sqrt(math.pi) * sigma)
    xi = np.interp(distance, np.arange(n) * step, xi)
    return 1.0 - margin * np.square(np.clip(xi, -3.0, 3.0))


# ---------------------------------------------------------------------- passes
def _sweep(cap: list[float], kappa: list[float], usage: list[float], ay_tabs: list, ax_tabs: list,
           inv_mass: list[float], sign: float, power: float, c_drag: float, env: Envelope,
           ds: float) -> list[float]:
    """One pass over the nodes in list order: the largest v^2 below ``cap`` reachable
    with the acceleration limit ``sign * a`` (``sign = +1`` traction, ``-1`` braking
    when the node lists are reversed).

    The limit at a node and speed^2 ``vsq`` is the bilinear table value in (v,
    theta = asin(v^2 |kappa| / ay_max(v))), scaled about the coasting
    acceleration by the driver's usage, and for traction capped by the engine
    power.  Each step's constant acceleration is checked against the limit at
    both of its nodes: the limit at the far node, evaluated at the speed the
    step would reach, is also the next step's own limit, so every node is
    evaluated once.  Scalar code on plain floats: the pass is sequential.
    """
    v0 = float(env.v[0])
    inv_dv = 1.0 / float(env.v[1] - env.v[0])
    nv2 = env.v.size - 2
    nth = env.theta.size
    nth2 = nth - 2
    inv_dth = (nth - 1) / (0.5 * math.pi)
    sqrt, asin = math.sqrt, math.asin
    floor = _V_FLOOR ** 2
    two_ds = 2.0 * ds
    out = []
    store = out.append
    vsq = cap[0]
    gain = math.inf
    for cap_i, kap, use, aym, tab, inv_m in zip(cap, kappa, usage, ay_tabs, ax_tabs, inv_mass):
        # candidate speed^2 at this node from the previous node's limit
        nxt = vsq + two_ds * gain
        if nxt > cap_i:
            nxt = cap_i
        elif nxt < floor:
            nxt = floor
        # limit at this node and the candidate speed (bilinear table lookup, inlined)
        v = sqrt(nxt)
        fv = (v - v0) * inv_dv
        iv = int(fv) if fv > 0.0 else 0
        if iv > nv2:
            iv = nv2
        fv -= iv
        if fv < 0.0:
            fv = 0.0
        elif fv > 1.0:
            fv = 1.0
        r = nxt * kap / (aym[iv] + fv * (aym[iv + 1] - aym[iv]))
        th = asin(r if r < 1.0 else 1.0) * inv_dth
        it = int(th)
        if it > nth2:
            it = nth2
        ft = th - it
        k = iv * nth + it
        k1 = k + nth
        lo = tab[k] + ft * (tab[k + 1] - tab[k])
        a_tyre = lo + fv * (tab[k1] + ft * (tab[k1 + 1] - tab[k1]) - lo)
        a_coast = -c_drag * nxt * inv_m
        g_next = sign * (a_coast + use * (a_tyre - a_coast))
        if power < math.inf:
            g_power = a_coast + power / v * inv_m
            if g_next > g_power:
                g_next = g_power
        # the step into this node must respect this node's limit too
        if g_next < gain:
            alt = vsq + two_ds * g_next
            if alt < nxt:
                nxt = alt if alt > floor else floor
        store(nxt)
        vsq = nxt
        gain = g_next
    return out


def _passes(car: Car, envelopes: list[Envelope], lap_of_node: np.ndarray, abs_kappa: np.ndarray,
            vsq_apex: np.ndarray, traction: np.ndarray, braking: np.ndarray, ds: float) -> np.ndarray:
    """Forward (traction) then backward (braking) pass; v^2 [m^2/s^2] at every node."""
    laps = lap_of_node.tolist()

    def per_node(values: list) -> list:
        return [values[j] for j in laps]

    ay_tabs = per_node([e.ay_max.tolist() for e in envelopes])
    hi = per_node([e.ax_max.ravel().tolist() for e in envelopes])
    lo = per_node([e.ax_min.ravel().tolist() for e in envelopes])
    inv_mass = per_node([1.0 / e.mass for e in envelopes])
    kappa = abs_kappa.tolist()
    c_drag = 0.5 * car.air_density * car.cda
    fwd = _sweep(vsq_apex.tolist(), kappa, traction.tolist(), ay_tabs, hi, inv_mass,
                 1.0, car.power, c_drag, envelopes[0], ds)
    rev = slice(None, None, -1)
    bwd = _sweep(fwd[rev], kappa[rev], braking.tolist()[rev], ay_tabs[rev], lo[rev],
                 inv_mass[rev], -1.0, math.inf, c_drag, envelopes[0], ds)
    return np.asarray(bwd[rev])


# ---------------------------------------------------------------------- stint
@dataclass(frozen=True, eq=False)
class StintSolution:
    """A stint solved along the track (distance domain).

    Node ``k`` sits at stint distance ``k * track.ds`` (``k = 0 .. n_laps *
    track.n``); step ``k`` joins nodes ``k`` and ``k + 1`` at the constant
    acceleration ``accel[k]`` and belongs to lap ``k // track.n + 1``.

    Attributes
    ----------
    track, car, variation, seed, limit:
        the inputs.
    speed:
        speed at each node [m/s].
    accel:
        acceleration of each step [m/s^2].
    time:
        time at each node [s] (0 at the start of lap 1).
    lap_grip, lap_mass:
        friction factor [-] and mass [kg] of each lap.
    solve_seconds:
        wall-clock time of the solution [s].
    """

    track: Track
    car: Car
    variation: LapVariation
    seed: int
    limit: float
    speed: np.ndarray
    accel: np.ndarray
    time: np.ndarray
    lap_grip: np.ndarray
    lap_mass: np.ndarray
    solve_seconds: float = field(default=0.0)

    @property
    def n_laps(self) -> int:
        return int(self.lap_grip.size)

    @property
    def lap_times(self) -> np.ndarray:
        """Time of each lap [s]."""
        return np.diff(self.time[:: self.track.n])

    @property
    def duration(self) -> float:
        return float(self.time[-1])

    def states_at(self, t: np.ndarray) -> dict[str, np.ndarray]:
        """Car state at times ``t`` [s] in ``[0, duration)``: exact constant-acceleration
        motion inside each step.

        Returns arrays ``distance_total`` [m], ``lap`` [-], ``distance`` [m into the lap],
        ``speed`` [m/s], ``accel`` [m/s^2], ``curvature`` [1/m], ``mass`` [kg], ``grip`` [-].
        """
        t = np.asarray(t, float)
        ds, n = self.track.ds, self.track.n
        k = np.clip(np.searchsorted(self.time, t, side="right") - 1, 0, self.accel.size - 1)
        tau = t - self.time[k]
        v0, a = self.speed[k], self.accel[k]
        speed = v0 + a * tau
        offset = np.clip(v0 * tau + 0.5 * a * tau ** 2, 0.0, ds)
        lap0 = k // n
        distance = (k - lap0 * n) * ds + offset
        return {
            "distance_total": k * ds + offset,
            "lap": lap0 + 1,
            "distance": distance,
            "speed": speed,
            "accel": a,
            "curvature": self.track.curvature_at(distance),
            "mass": self.lap_mass[lap0],
            "grip": self.lap_grip[lap0],
        }

    def wheel_states(self, states: dict[str, np.ndarray]) -> WheelStates:
        """Per-wheel forces, slips, speeds and brake power for :meth:`states_at` output."""
        return self.car.wheel_states(states["speed"], states["accel"], states["curvature"],
                                     states["mass"], states["grip"])

    def sample(self, rate_hz: float = 100.0) -> pd.DataFrame:
        """The stint on a uniform time grid ``t = i / rate_hz`` covering ``[0, duration)``.

        Columns :data:`STINT_COLUMNS`; ``frame.attrs['synth']`` holds the seed,
        lap times, lap grip factors and masses, track and car.
        """
        _check_rate(rate_hz)
        t = np.arange(int(math.ceil(self.duration * rate_hz))) / rate_hz
        st = self.states_at(t)
        ws = self.wheel_states(st)
        data: dict[str, np.ndarray] = {"time": t, "lap": st["lap"].astype(np.int64),
                                       "distance": st["distance"], "speed": st["speed"]}
        for base in WHEEL_CHANNELS:
            values = getattr(ws, base)
            for i, c in enumerate(CORNERS):
                data[f"{base}_{c}"] = values[:, i]
        frame = pd.DataFrame(data, columns=list(STINT_COLUMNS))
        frame.attrs["synth"] = self.provenance() | {"rate_hz": float(rate_hz)}
        return frame

    def provenance(self) -> dict:
        """Plain-Python description of how the stint was made (for truth files)."""
        return {
            "generator": "tyrefit.synth.lapsim",
            "seed": int(self.seed),
            "n_laps": self.n_laps,
            "track": self.track.name,
            "track_length_m": float(self.track.length),
            "lap_times_s": [float(x) for x in self.lap_times],
            "lap_grip": [float(x) for x in self.lap_grip],
            "lap_mass_kg": [float(x) for x in self.lap_mass],
            "limit": float(self.limit),
            "car": asdict(self.car),
            "variation": asdict(self.variation),
        }

    def figures(self) -> dict[str, float]:
        """Headline figures at the nodes: lap times [s], top and slowest speed [m/s],
        peak lateral and longitudinal acceleration [g]."""
        g = self.car.gravity
        kappa = np.tile(self.track.curvature, self.n_laps)
        v = self.speed[:-1]
        return {
            "lap_time_best_s": float(self.lap_times.min()),
            "lap_time_mean_s": float(self.lap_times.mean()),
            "top_speed_ms": float(self.speed.max()),
            "min_speed_ms": float(self.speed.min()),
            "peak_lateral_g": float(np.max(np.abs(v ** 2 * kappa)) / g),
            "peak_accel_g": float(self.accel.max() / g),
            "peak_braking_g": float(-self.accel.min() / g),
        }


def _check_rate(rate_hz: float) -> None:
    if not (isinstance(rate_hz, (int, float)) and math.isfinite(rate_hz) and 1.0 <= rate_hz <= 10_000.0):
        raise SynthError(f"rate_hz must be between 1 and 10000 Hz, got {rate_hz!r}")


def _check_int(name: str, value, lo: int, hi: int) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or not lo <= value <= hi:
        raise SynthError(f"{name} must be an integer in [{lo}, {hi}], got {value!r}")
    return int(value)


def solve_stint(n_laps: int, *, seed: int = 0, car: Car | None = None, track: Track | None = None,
                variation: LapVariation | None = None, limit: float = 0.995) -> StintSolution:
    """Solve ``n_laps`` consecutive flying laps (see the module docstring).

    ``car`` defaults to :class:`Car()`, ``track`` to :meth:`Track.catalunya`,
    ``variation`` to :class:`LapVariation()`; ``limit`` is the largest share of a
    friction circle the car uses.
    """
    started = _time.perf_counter()
    n_laps = _check_int("n_laps", n_laps, 1, 1000)
    seed = _check_int("seed", seed, 0, 2 ** 63 - 1)
    car = Car() if car is None else car
    track = Track.catalunya() if track is None else track
    variation = LapVariation() if variation is None else variation
    rng = np.random.default_rng(seed)

    grip = 1.0 + variation.grip_spread * rng.uniform(-1.0, 1.0, n_laps)
    mass = car.mass - variation.fuel_per_lap * np.arange(n_laps)
    if mass.min() <= 0.5 * car.mass:
        raise SynthError(f"{n_laps} laps at {variation.fuel_per_lap} kg/lap burn more than half the car's mass")
    envelopes = build_envelopes(car, mass, grip, limit)

    # extended stint: a lap in lap-1 conditions before, one in last-lap conditions after
    n = track.n
    laps_ext = np.concatenate([[0], np.arange(n_laps), [n_laps - 1]])
    lap_of_node = np.append(np.repeat(laps_ext, n), laps_ext[-1])
    abs_kappa = np.abs(np.append(np.tile(track.curvature, n_laps + 2), track.curvature[0]))
    distance = np.arange(abs_kappa.size) * track.ds
    lateral = _driver_usage(rng, distance, variation.lateral_margin, variation.length_scale)
    braking = _driver_usage(rng, distance, variation.braking_margin, variation.length_scale)
    traction = _driver_usage(rng, distance, variation.traction_margin, variation.length_scale)

    vsq_apex = np.empty(abs_kappa.size)
    for j, env in enumerate(envelopes):
        sel = lap_of_node == j
        vsq_apex[sel] = apex_speed_sq(env, abs_kappa[sel], lateral[sel])
    # the passes forget where they start once they meet the slowest apex, where the speed
    # is the apex limit: start in the extra lap before at its slowest apex, end in the
    # extra lap after at its slowest apex (a whole lap where all apexes are alike)
    first = int(np.argmin(vsq_apex[:n]))
    last = (n_laps + 1) * n + int(np.argmin(vsq_apex[(n_laps + 1) * n:]))
    if last <= (n_laps + 1) * n:
        last = abs_kappa.size - 1
    part = slice(first, last + 1)
    vsq = _passes(car, envelopes, lap_of_node[part], abs_kappa[part], vsq_apex[part], traction[part],
                  braking[part], track.ds)[n - first: n - first + n_laps * n + 1]

    speed = np.sqrt(vsq)
    accel = np.diff(vsq) / (2.0 * track.ds)
    dt = 2.0 * track.ds / (speed[1:] + speed[:-1])
    time = np.concatenate([[0.0], np.cumsum(dt)])
    return StintSolution(track, car, variation, seed, float(limit), speed, accel, time, grip, mass,
                         _time.perf_counter() - started)


def simulate_stint(n_laps: int, *, rate_hz: float = 100.0, seed: int = 0, car: Car | None = None,
                   track: Track | None = None, variation: LapVariation | None = None) -> pd.DataFrame:
    """Kinematics and tyre forces of an ``n_laps`` stint sampled at ``rate_hz`` [Hz].

    Columns (exactly :data:`STINT_COLUMNS`): ``time`` [s], ``lap`` [from 1],
    ``distance`` [m into the lap], ``speed`` [m/s], and per corner ``C`` in FL,
    FR, RL, RR: ``wheel_vx_C`` [m/s], ``fx_C``, ``fy_C``, ``fz_C`` [N],
    ``slip_angle_C`` [rad], ``slip_ratio_C`` [-], ``brake_power_C`` [W].
    Reproducible from ``seed``.  See :func:`solve_stint` for the other arguments.
    """
    _check_rate(rate_hz)
    return solve_stint(n_laps, seed=seed, car=car, track=track, variation=variation).sample(rate_hz)


def sliding_power(frame: pd.DataFrame) -> pd.DataFrame:
    """Per-corner sliding power ``u_n (|Fx kappa| + |Fy tan(alpha)|)`` [W] of a stint frame
    (the frictional heating of eq. 1 before the factor p1), columns FL, FR, RL, RR."""
    out = {c: wheel_sliding_power(*(frame[f"{base}_{c}"].to_numpy() for base in
                                     ("wheel_vx", "fx", "fy", "slip_angle", "slip_ratio")))
           for c in CORNERS}
    return pd.DataFrame(out, index=frame.index)
