# Example map for a MoTeC i2 CSV export ("File > Export > CSV").
# Channel names depend on how the logger was configured: copy this file and
# rename the columns to match yours (`tyrefit inspect FILE` lists them).
# Units are read from the export's units row (km/h, kN, deg, C, F, K, kPa,
# bar, psi, % ...); add `unit:` to an entry only when the units row is wrong
# or empty.
name: motec_example
description: MoTeC-style channel names (Ground Speed, Tyre Temp FL Centre, ...)
time: {column: Time}
channels:
  lap:          {column: Lap Number}
  distance:     {column: Lap Distance}
  speed:        {column: Ground Speed}
  ambient_temp: {column: Air Temp}
  track_temp:   {column: Track Temp}
  body_slip:    {column: Body Slip Angle}          # optical / GPS-IMU slip sensor; units row (deg) converted
  wheel_speed_{corner}:  {column: "Wheel Speed {corner}"}   # km/h in a units row: a road speed (docs/car.md)
  wheel_vx_{corner}:     {column: "Wheel Vel Long {corner}"}
  fx_{corner}:           {column: "Tyre Force Long {corner}"}
  fy_{corner}:           {column: "Tyre Force Lat {corner}"}
  fz_{corner}:           {column: "Tyre Load {corner}"}
  slip_angle_{corner}:   {column: "Tyre Slip Angle {corner}"}
  slip_ratio_{corner}:   {column: "Tyre Slip Ratio {corner}"}
  tread_temp_{corner}:   {column: "Tyre Temp {corner} Centre"}
  tread_temp_inner_{corner}:  {column: "Tyre Temp {corner} Inner"}
  tread_temp_middle_{corner}: {column: "Tyre Temp {corner} Middle"}
  tread_temp_outer_{corner}:  {column: "Tyre Temp {corner} Outer"}
  carcass_temp_{corner}: {column: "Tyre Carcass Temp {corner}"}
  brake_temp_{corner}:   {column: "Brake Temp {corner}"}
  pressure_{corner}:     {column: "Tyre Pres {corner}"}
