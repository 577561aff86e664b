# The canonical layout, spelled out. This is what tyrefit uses when no channel
# map is given; copy it as a starting point for your own logger.
# CSV: `column` is the header name. MCAP: `topic` + `field` in JSON, ROS 2 or
# protobuf messages, log_time [ns] is the sample time.
name: canonical
description: canonical CSV column names and the default MCAP layout (SI units, degC, rad)
time: {column: time, unit: s}
channels:
  lap:          {column: lap,          topic: /vehicle, field: lap}
  distance:     {column: distance,     topic: /vehicle, field: distance,     unit: m}
  speed:        {column: speed,        topic: /vehicle, field: speed,        unit: m/s}
  ambient_temp: {column: ambient_temp, topic: /vehicle, field: ambient_temp, unit: degC}
  track_temp:   {column: track_temp,   topic: /vehicle, field: track_temp,   unit: degC}
  accel_x:      {column: accel_x,      topic: /imu,     field: accel_x,      unit: m/s^2}
  accel_y:      {column: accel_y,      topic: /imu,     field: accel_y,      unit: m/s^2}
  yaw_rate:     {column: yaw_rate,     topic: /imu,     field: yaw_rate,     unit: rad/s}
  steering:     {column: steering,     topic: /vehicle, field: steering,     unit: rad}
  body_slip:    {column: body_slip,    topic: /imu,     field: body_slip,    unit: rad}
  wheel_vx_{corner}:   {column: "wheel_vx_{corner}",   topic: "/tyre/{corner}", field: wheel_vx,   unit: m/s}
  fx_{corner}:         {column: "fx_{corner}",         topic: "/tyre/{corner}", field: fx,         unit: N}
  fy_{corner}:         {column: "fy_{corner}",         topic: "/tyre/{corner}", field: fy,         unit: N}
  fz_{corner}:         {column: "fz_{corner}",         topic: "/tyre/{corner}", field: fz,         unit: N}
  slip_angle_{corner}: {column: "slip_angle_{corner}", topic: "/tyre/{corner}", field: slip_angle, unit: rad}
  slip_ratio_{corner}: {column: "slip_ratio_{corner}", topic: "/tyre/{corner}", field: slip_ratio}
  wheel_speed_{corner}: {column: "wheel_speed_{corner}", topic: "/wheel/{corner}", field: speed,  unit: rad/s}
  wheel_road_speed_{corner}: {column: "wheel_road_speed_{corner}", topic: "/wheel/{corner}", field: road_speed, unit: m/s}
  damper_{corner}:      {column: "damper_{corner}",      topic: "/wheel/{corner}", field: damper, unit: m}
  tread_temp_{corner}:   {column: "tread_temp_{corner}",   topic: "/tyre/{corner}/temperature", field: tread,   unit: degC}
  tread_temp_inner_{corner}:  {column: "tread_temp_inner_{corner}",  topic: "/tyre/{corner}/temperature", field: inner,  unit: degC}
  tread_temp_middle_{corner}: {column: "tread_temp_middle_{corner}", topic: "/tyre/{corner}/temperature", field: middle, unit: degC}
  tread_temp_outer_{corner}:  {column: "tread_temp_outer_{corner}",  topic: "/tyre/{corner}/temperature", field: outer,  unit: degC}
  carcass_temp_{corner}: {column: "carcass_temp_{corner}", topic: "/tyre/{corner}/carcass",     field: carcass, unit: degC}
  brake_temp_{corner}:   {column: "brake_temp_{corner}",   topic: "/brake/{corner}",          field: temp,     unit: degC}
  pressure_{corner}:     {column: "pressure_{corner}",     topic: "/tyre/{corner}/pressure",  field: pressure, unit: kPa}
