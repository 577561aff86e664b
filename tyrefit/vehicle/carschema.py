"""The keys of the car description file (:mod:`tyrefit.vehicle.carfile`) and its writer.

Kept apart from the reader so that :meth:`Car.to_yaml <tyrefit.vehicle.car.Car.to_yaml>` can write a
car without importing the reader (which builds cars).  Each table row names the file key, the
attribute, the canonical unit and the range the reader enforces.
"""

from __future__ import annotations

from typing import Any

import yaml

__all__ = ["CAR_KEYS", "SCHEMA_NAME", "SCHEMA_VERSION", "SUSPENSION_KEYS", "TYRE_COMMON_KEYS", "TYRE_MF_KEYS",
           "TYRE_PEAK_KEYS", "car_to_dict", "car_yaml"]

SCHEMA_NAME = "tyrefit.car"
SCHEMA_VERSION = 1

#: (key, Car attribute, canonical unit, required, lo, hi, what the range means); lo/hi exclusive
#: unless the range text says otherwise
CAR_KEYS = (
    ("mass", "mass", "kg", True, 0.0, 1e5, "a positive mass"),
    ("cog_height", "cog_height", "m", True, 0.0, 5.0, "a positive height"),
    ("wheelbase", "wheelbase", "m", True, 0.0, 20.0, "a positive length"),
    ("weight_front", "weight_front", "", True, 0.0, 1.0, "a share between 0 and 1 (or 0 % and 100 %)"),
    ("track.front", "track_front", "m", True, 0.0, 10.0, "a positive width"),
    ("track.rear", "track_rear", "m", True, 0.0, 10.0, "a positive width"),
    ("aero.cla", "cla", "m^2", True, 0.0, 100.0, "a positive area (ClA: lift coefficient times area)"),
    ("aero.cda", "cda", "m^2", True, 0.0, 100.0, "a positive area (CdA: drag coefficient times area)"),
    ("aero.balance", "aero_balance", "", True, 0.0, 1.0, "a front share between 0 and 1"),
    ("aero.air_density", "air_density", "kg/m^3", False, 0.0, 10.0, "a positive density"),
    ("aero.ride_height_sensitivity", "ride_height_sensitivity", "1/m", False, -100.0, 100.0,
     "a relative ClA change per metre of ride-height drop between -100 and 100 1/m"),
    ("roll_balance", "roll_balance", "", True, 0.0, 1.0, "a front share between 0 and 1"),
    ("brake_bias", "brake_bias", "", True, 0.0, 1.0, "a front share between 0 and 1"),
    ("diff_lock", "diff_lock", "", False, -1e-12, 1.0 + 1e-12, "a number from 0 (open) to 1 (locked), inclusive"),
    ("power", "power", "W", False, 1e3, 1e7, "a power at the wheels from 1 kW to 10 MW (a number without a unit "
     "is read in W: write e.g. `power: 700 kW`)"),
    ("steering_ratio", "steering_ratio", "", False, 0.0, 100.0, "a positive ratio"),
    ("gravity", "gravity", "m/s^2", False, 0.0, 100.0, "a positive acceleration"),
)
SUSPENSION_KEYS = (
    ("spring_rate_front", "N/m", 0.0, 1e8, "a positive rate at the wheel"),
    ("spring_rate_rear", "N/m", 0.0, 1e8, "a positive rate at the wheel"),
    ("arb_rate_front", "N/m", -1e-12, 1e8, "a rate at the wheel of 0 or more"),
    ("arb_rate_rear", "N/m", -1e-12, 1e8, "a rate at the wheel of 0 or more"),
    ("motion_ratio_front", "", 0.0, 10.0, "a positive ratio (damper travel per wheel travel)"),
    ("motion_ratio_rear", "", 0.0, 10.0, "a positive ratio (damper travel per wheel travel)"),
)
#: tyre keys shared by both forms: (key, unit, lo, hi, range text)
TYRE_COMMON_KEYS = (
    ("mu_nominal", "", 0.1, 5.0, "a friction coefficient between 0.1 and 5"),
    ("fz_nominal", "N", 0.0, 1e6, "a positive load"),
    ("load_sensitivity", "", -1e-12, 0.5, "a share from 0 to 0.5"),
)
TYRE_PEAK_KEYS = (
    ("peak_slip_angle", "rad", 0.0, 0.5, "an angle between 0 and 0.5 rad (28.6 deg)"),
    ("peak_slip_ratio", "", 0.0, 0.5, "a slip ratio between 0 and 0.5"),
    ("shape", "", 1.0, 2.0, "a Magic-Formula shape factor C between 1 and 2"),
    ("stiffness_ratio", "", 1.0 - 1e-12, 10.0, "a ratio B*C from 1 to 10"),
)
TYRE_MF_KEYS = (
    ("B_lateral", "1/rad", 0.0, 1e3, "a positive stiffness factor per radian"),
    ("B_longitudinal", "", 0.0, 1e3, "a positive stiffness factor"),
    ("C", "", 1.0, 2.0, "a shape factor between 1 and 2"),
    ("E", "", -50.0, 1.0, "a curvature factor below 1"),
)


def car_to_dict(car: Any, name: str = "") -> dict:
    """The car description of ``car`` (quantities as ``"<number> <unit>"``, exact floats)."""
    def q(value: float, unit: str) -> Any:
        return f"{float(value)!r} {unit}" if unit else float(value)

    out: dict[str, Any] = {"schema": {"name": SCHEMA_NAME, "version": SCHEMA_VERSION}}
    if name:
        out["name"] = name
    for key, attr, unit, *_ in CAR_KEYS:
        node = out
        *parents, leaf = key.split(".")
        for part in parents:
            node = node.setdefault(part, {})
        node[leaf] = q(getattr(car, attr), unit)
    out["driven_axle"] = car.driven_axle
    out["wheel_radius"] = q(car.tyre.radius, "m")
    out["suspension"] = {k: q(getattr(car.suspension, k), u) for k, u, *_ in SUSPENSION_KEYS}
    out["tyre"] = {k: q(getattr(car.tyre, k), u) for k, u, *_ in TYRE_COMMON_KEYS + TYRE_PEAK_KEYS}
    out["tyre"]["combined_slip"] = car.tyre.combined_slip
    return out


def car_yaml(car: Any, name: str = "") -> str:
    """The text of the car description of ``car``."""
    return ("# tyrefit car description: see docs/car.md\n"
            + yaml.safe_dump(car_to_dict(car, name), sort_keys=False, default_flow_style=False))
