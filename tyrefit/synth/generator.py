"""Synthetic telemetry with a known thermal truth and switchable hidden effects.

The lap simulation (:mod:`tyrefit.synth.lapsim`) gives speeds, loads, forces and
slips; the thermal model (:mod:`tyrefit.model`) with chosen p1-p3 plus any
number of effects from :mod:`tyrefit.model.effects` gives the true tread and
carcass temperatures; a sensor model samples the tread temperature at its own
rate with Gaussian noise and optional dropouts.  Everything is reproducible
from the seed: the lap simulation, the noise and the dropouts draw from
independent streams of ``numpy.random.SeedSequence(seed)``.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Mapping, Sequence

import numpy as np
import pandas as pd
import yaml

from .._version import __version__
from ..io.schema import CHANNELS, CORNERS
from ..model import effects as fx
from ..model.constants import DEFAULT_AMBIENT_C, DEFAULT_TRACK_C, TABLE1
from ..model.data import DataContext
from ..model.model import ThermalModel
from ..model.simulate import frame_inputs, simulate_arrays
from .errors import SynthError
from .lapsim import solve_stint

GENERATOR = f"tyrefit.synth {__version__}"


@dataclass(frozen=True)
class SensorSpec:
    """How the tread (and optional carcass) temperature is measured."""

    noise_C: float = 0.5          #: standard deviation of Gaussian noise [degC]
    rate_hz: float = 50.0         #: tread-temperature sample rate [Hz]
    dropout_share: float = 0.0    #: share of readings lost, in bursts of ``dropout_burst_s``
    dropout_burst_s: float = 0.5
    carcass: bool = False         #: also log a carcass (TPMS gas) temperature
    carcass_rate_hz: float = 10.0
    carcass_noise_C: float = 1.0


@dataclass(frozen=True)
class ImuSpec:
    """Noise of the motion channels a logger records besides the wheel inputs (white, Gaussian, per
    sample; the accelerations' noise stands for engine and kerb vibration as well as the sensor)."""

    accel_noise: float = 0.5          #: accel_x, accel_y [m/s^2]
    yaw_rate_noise: float = 0.01      #: [rad/s]
    steering_noise: float = 0.002     #: steering-wheel angle [rad]
    wheel_speed_noise: float = 0.2    #: [rad/s]
    damper_noise: float = 1e-4        #: [m]
    body_slip_noise: float = 0.0035   #: body slip angle [rad] (0.2 deg: optical and GPS/IMU slip sensors)


@dataclass
class Synthetic:
    """A generated stint: the canonical frame to write, and the truth behind it."""

    frame: pd.DataFrame
    truth: dict
    states: dict[str, pd.DataFrame]  #: per corner: true tread, carcass, sensor output at every row

    def write(self, path: str | Path, *, truth_file: bool = True, compression: str = "zstd",
              quantize: bool = True, provenance: Mapping[str, str] | None = None,
              zstd_level: int = 3, indexed: bool = True) -> list[Path]:
        """Write canonical CSV (``.csv``) or default-layout MCAP (``.mcap``), and a truth YAML beside it.

        ``quantize`` rounds every channel to a logger's resolution (:data:`RESOLUTION`), far below
        the sensor noise; the CSV then holds exactly the values of the MCAP copy.
        """
        from ..io import write_csv, write_mcap
        from ..outputs import atomic_write_text

        path = Path(path)
        meta = {"generator": GENERATOR, "seed": str(self.truth["seed"]), "laps": str(self.truth["laps"]),
                "tyrefit": __version__}
        meta.update(provenance or {})
        frame = quantized(self.frame) if quantize else self.frame
        if path.suffix.lower() == ".csv":
            write_csv(frame, path, metadata=meta)
        elif path.suffix.lower() == ".mcap":
            write_mcap(frame, path, encoding="json", compression=compression, metadata=meta,
                       zstd_level=zstd_level, indexed=indexed)
        else:
            raise SynthError(f"output {str(path)!r}: use a .csv or .mcap file name")
        out = [path]
        if truth_file:
            tpath = path.with_name(path.name + ".truth.yaml")
            atomic_write_text(tpath, yaml.safe_dump(self.truth, sort_keys=False))
            out.append(tpath)
        return out

    def figures(self) -> dict:
        return dict(self.truth["figures"])


#: logger resolution used when a stint is written (``Synthetic.write(quantize=True)``): what a real
#: data logger stores; keeps sample files small and is exact in CSV and MCAP alike
RESOLUTION = {
    "time": 1e-4, "distance": 1e-2, "speed": 1e-3, "wheel_vx": 1e-3, "fx": 1.0, "fy": 1.0, "fz": 1.0,
    "slip_angle": 1e-5, "slip_ratio": 1e-5, "tread_temp": 1e-2, "carcass_temp": 1e-2,
    "ambient_temp": 1e-2, "track_temp": 1e-2, "accel_x": 1e-3, "accel_y": 1e-3, "yaw_rate": 1e-5,
    "steering": 1e-5, "wheel_speed": 1e-3, "damper": 1e-6,
}


def quantized(frame: pd.DataFrame) -> pd.DataFrame:
    """A copy with every channel rounded to the logger resolution :data:`RESOLUTION`."""
    out = frame.copy()
    for col in out.columns:
        base = col.rsplit("_", 1)[0] if col.rsplit("_", 1)[-1] in CORNERS else col
        step = RESOLUTION.get(base)
        if step is not None:
            digits = int(round(-np.log10(step)))
            out[col] = np.round(out[col].to_numpy(dtype=float), digits)
    return out


def parse_effects(specs: Mapping[str, float | None] | list[str] | None) -> dict[str, float]:
    """``["brake_heat", "sensor_lag=0.3"]`` or ``{"brake_heat": None}`` -> name -> magnitude."""
    if not specs:
        return {}
    items = specs.items() if isinstance(specs, Mapping) else [
        (s.split("=", 1)[0].strip(), (float(s.split("=", 1)[1]) if "=" in s else None)) for s in specs]
    out: dict[str, float] = {}
    for name, mag in items:
        if name not in fx.names():
            fx.get(name)  # raises a helpful ModelError
        cls = fx.effect_class(name)
        out[name] = float(cls.default_magnitude if mag is None else mag)
    return out


def truth_model(effect_magnitudes: Mapping[str, float], lap_length: float,
                extra_terms: Sequence[tuple] = (),
                model_options: Mapping[str, str] | None = None) -> tuple[ThermalModel, dict]:
    """The truth model (baseline + effects + user terms, with ``model_options``) and the effect parameter values."""
    extra = []
    values: dict[str, dict[str, float]] = {}
    for term, vals in extra_terms:
        extra.append(term)
        values[term.name] = {**{p.name: p.value for p in term.parameters}, **{k: float(v) for k, v in vals.items()}}
    data = DataContext(lap_length, frozenset(CHANNELS))
    for name, mag in effect_magnitudes.items():
        e = fx.get(name).configure(data)
        extra.append(e)
        vals = {p.name: p.value for p in e.parameters}
        vals[e.primary] = float(mag)
        values[name] = vals
    base = ThermalModel(options=model_options)
    return base.add(*extra) if extra else base, values


def generate(n_laps: int = 1, *, seed: int = 0, effects: Mapping[str, float | None] | list[str] | None = None,
             params: Mapping[str, Mapping[str, float]] | None = None, tread0: float = 75.0,
             carcass0: float = 82.0, rate_hz: float = 100.0, sensor: SensorSpec | None = None,
             ambient_temp: float = DEFAULT_AMBIENT_C, track_temp: float = DEFAULT_TRACK_C,
             car=None, track=None, variation=None, extra_terms: Sequence[tuple] = (),
             model_options: Mapping[str, str] | None = None, imu: ImuSpec | None = None) -> Synthetic:
    """Generate an ``n_laps`` stint with known thermal truth.

    ``params``: per corner p1-p3 (default Table 1); ``effects``: hidden effects
    with magnitudes (``None`` = the effect's plausible default); ``tread0`` and
    ``carcass0`` the initial temperatures [degC] of every corner; ``extra_terms``:
    ``(term, {parameter: value})`` pairs of terms outside the library (user terms);
    ``model_options``: departures from the printed equations
    (:mod:`tyrefit.model.options`; default: the paper as printed); ``imu``: the noise of the
    motion channels (:func:`motion_channels`).
    """
    sensor = sensor or SensorSpec()
    if sensor.rate_hz > rate_hz:
        raise SynthError(f"the tread sensor rate ({sensor.rate_hz} Hz) cannot exceed the grid rate ({rate_hz} Hz)")
    if sensor.noise_C < 0 or not 0 <= sensor.dropout_share < 1:
        raise SynthError("noise must be >= 0 and the dropout share in [0, 1)")
    mags = parse_effects(effects)
    ss = np.random.SeedSequence(seed)
    lap_seed, noise_seed, drop_seed, carc_seed, imu_seed = (int(s.generate_state(1)[0]) for s in ss.spawn(5))
    sol = solve_stint(n_laps, seed=lap_seed % (2**63 - 1), car=car, track=track, variation=variation)
    frame = sol.sample(rate_hz)
    frame = frame.drop(columns=[c for c in frame.columns if c.startswith("brake_power_")])
    imu = imu or ImuSpec()
    for name, values in motion_channels(sol, frame, imu, np.random.default_rng(imu_seed)).items():
        frame[name] = values
    frame["ambient_temp"] = float(ambient_temp)
    frame["track_temp"] = float(track_temp)
    lap_length = float(sol.track.length)
    model, eff_values = truth_model(mags, lap_length, extra_terms, model_options)
    built = model.build()
    t = frame["time"].to_numpy()
    n = t.size
    rng_noise = np.random.default_rng(noise_seed)
    rng_drop = np.random.default_rng(drop_seed)
    rng_carc = np.random.default_rng(carc_seed)
    step = rate_hz / sensor.rate_hz
    sample_rows = np.unique(np.round(np.arange(0, n, step)).astype(int))
    sample_rows = sample_rows[sample_rows < n]
    corner_params: dict[str, dict[str, float]] = {}
    states: dict[str, pd.DataFrame] = {}
    for c in CORNERS:
        p = built.default_parameters(c)
        base = dict(TABLE1[c])
        if params and c in params:
            base.update({k: float(v) for k, v in params[c].items()})
        for k, v in base.items():
            p.set(k, value=v)
        for vals in eff_values.values():
            for k, v in vals.items():
                p.set(k, value=v)
        corner_params[c] = dict(base)
        U = frame_inputs(built, frame, c, time=t)
        sim = simulate_arrays(built, c, t, U, p, built.initial_state(tread0, carcass0))
        meas = np.full(n, np.nan)
        noisy = sim.output[sample_rows] + rng_noise.normal(0.0, sensor.noise_C, sample_rows.size)
        keep = np.ones(sample_rows.size, dtype=bool)
        if sensor.dropout_share > 0:
            burst = max(1, int(round(sensor.dropout_burst_s * sensor.rate_hz)))
            n_bursts = int(round(sensor.dropout_share * sample_rows.size / burst))
            for s0 in rng_drop.integers(0, max(1, sample_rows.size - burst), n_bursts):
                keep[s0:s0 + burst] = False
        meas[sample_rows[keep]] = noisy[keep]
        frame[f"tread_temp_{c}"] = meas
        if sensor.carcass:
            crow = np.unique(np.round(np.arange(0, n, rate_hz / sensor.carcass_rate_hz)).astype(int))
            crow = crow[crow < n]
            cm = np.full(n, np.nan)
            cm[crow] = sim.carcass[crow] + rng_carc.normal(0.0, sensor.carcass_noise_C, crow.size)
            frame[f"carcass_temp_{c}"] = cm
        states[c] = pd.DataFrame({"tread": sim.tread, "carcass": sim.carcass, "sensor": sim.output},
                                 index=pd.Index(t, name="time"))
    figures = _figures(sol, frame, states)
    truth = {
        "generator": GENERATOR, "seed": int(seed), "laps": int(n_laps), "rate_hz": float(rate_hz),
        "sensor": asdict(sensor), "imu": asdict(imu), "ambient_temp_C": float(ambient_temp),
        "track_temp_C": float(track_temp),
        "initial_state": {"tread_temp_C": float(tread0), "carcass_temp_C": float(carcass0)},
        "parameters": corner_params,
        "effects": {name: {"magnitude": mags.get(name), "parameters": eff_values[name]} for name in eff_values},
        "model": {"terms": built.term_names, "sensors": [s.name for s in built.sensors],
                  "options": built.options.non_default()},
        "figures": figures,
        "lapsim": {k: v for k, v in sol.provenance().items() if k not in ("car", "variation")},
    }
    return Synthetic(frame, truth, states)


def motion_channels(sol, frame: pd.DataFrame, imu: ImuSpec, rng: np.random.Generator) -> dict[str, np.ndarray]:
    """What a logger records of the car's motion at the rows of ``frame``, with ``imu`` noise:
    ``accel_x`` (the lap simulation's acceleration), ``accel_y`` (``v^2 kappa``), ``yaw_rate``
    (``v kappa``), ``steering`` (steering ratio x the mean road-wheel angle of the fronts,
    :meth:`Car.steer_angles`), ``wheel_speed_C`` (``u_n (1 + slip ratio) / R``), ``damper_C``
    (the travel that carries the load above the static load of ``car.mass``,
    :meth:`Suspension.damper_positions`) and ``body_slip`` (``atan(v_y / v)`` at the centre of
    gravity, ``v_y`` the front axle's lateral velocity less ``r a``)."""
    car = sol.car
    st = sol.states_at(frame["time"].to_numpy())
    v, kappa = st["speed"], st["curvature"]
    yaw = v * kappa
    alpha = np.stack([frame[f"slip_angle_{c}"].to_numpy() for c in CORNERS], axis=-1)
    vy_front = car.front_lateral_velocity(v, yaw, alpha, kappa)
    steer = car.steering_ratio * car.steer_angles(v, yaw, vy_front, alpha).mean(axis=-1)
    fz = np.stack([frame[f"fz_{c}"].to_numpy() for c in CORNERS], axis=-1)
    w = car.mass * car.gravity
    static = np.array([0.5 * car.weight_front * w] * 2 + [0.5 * (1.0 - car.weight_front) * w] * 2)
    damper = car.suspension.damper_positions(fz - static)

    def noisy(x, sd):
        return x + rng.normal(0.0, sd, np.shape(x)) if sd > 0 else x

    out = {"accel_x": noisy(np.asarray(st["accel"], float) * np.ones_like(v), imu.accel_noise),
           "accel_y": noisy(np.square(v) * kappa, imu.accel_noise),
           "yaw_rate": noisy(yaw, imu.yaw_rate_noise), "steering": noisy(steer, imu.steering_noise)}
    for i, c in enumerate(CORNERS):
        omega = frame[f"wheel_vx_{c}"].to_numpy() * (1.0 + frame[f"slip_ratio_{c}"].to_numpy()) / car.tyre.radius
        out[f"wheel_speed_{c}"] = noisy(omega, imu.wheel_speed_noise)
        out[f"damper_{c}"] = noisy(damper[:, i], imu.damper_noise)
    vy_cog = vy_front - yaw * car.wheel_x[0]
    out["body_slip"] = noisy(np.arctan2(vy_cog, v), imu.body_slip_noise)
    return out


def _figures(sol, frame: pd.DataFrame, states: dict[str, pd.DataFrame]) -> dict:
    f = sol.figures()
    out = {
        "lap_times_s": [round(float(x), 3) for x in sol.lap_times],
        "peak_lateral_g": round(f["peak_lateral_g"], 3),
        "peak_braking_g": round(f["peak_braking_g"], 3),
        "top_speed_kmh": round(f["top_speed_ms"] * 3.6, 1),
        "fz_range_N": {c: [round(float(frame[f"fz_{c}"].min()), 1), round(float(frame[f"fz_{c}"].max()), 1)]
                       for c in CORNERS},
        "tread_lap_mean_C": {}, "tread_peak_C": {}, "carcass_end_C": {},
    }
    lap = frame["lap"].to_numpy()
    for c, st in states.items():
        tr = st["tread"].to_numpy()
        out["tread_lap_mean_C"][c] = [round(float(tr[lap == k].mean()), 2) for k in np.unique(lap)]
        out["tread_peak_C"][c] = round(float(tr.max()), 2)
        out["carcass_end_C"][c] = round(float(st["carcass"].to_numpy()[-1]), 2)
    return out
