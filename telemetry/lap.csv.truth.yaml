generator: tyrefit.synth 0.1.0
seed: 101
laps: 1
rate_hz: 100.0
sensor:
  noise_C: 0.5
  rate_hz: 50.0
  dropout_share: 0.0
  dropout_burst_s: 0.5
  carcass: false
  carcass_rate_hz: 10.0
  carcass_noise_C: 1.0
ambient_temp_C: 25.0
track_temp_C: 35.0
initial_state:
  tread_temp_C: 75.0
  carcass_temp_C: 82.0
parameters:
  FL:
    p1: 0.7291
    p2: 0.006
    p3: 252.53
  FR:
    p1: 0.567
    p2: 0.0
    p3: 263.48
  RL:
    p1: 0.5071
    p2: 0.0125
    p3: 174.93
  RR:
    p1: 0.6124
    p2: 0.0
    p3: 181.38
effects: {}
model:
  terms:
  - friction
  - convection
  - track_conduction
  - tread_carcass
  - deflection
  sensors: []
  options: {}
figures:
  lap_times_s:
  - 82.027
  peak_lateral_g: 4.334
  peak_braking_g: 7.643
  top_speed_kmh: 335.7
  fz_range_N:
    FL:
    - 493.6
    - 8644.1
    FR:
    - 504.5
    - 9083.2
    RL:
    - 929.3
    - 8641.4
    RR:
    - 957.8
    - 8937.6
  tread_lap_mean_C:
    FL:
    - 80.15
    FR:
    - 67.29
    RL:
    - 78.61
    RR:
    - 80.93
  tread_peak_C:
    FL: 122.55
    FR: 80.43
    RL: 105.64
    RR: 97.86
  carcass_end_C:
    FL: 82.13
    FR: 72.31
    RL: 89.17
    RR: 81.7
lapsim:
  generator: tyrefit.synth.lapsim
  seed: 453755088
  n_laps: 1
  track: catalunya-race
  track_length_m: 4572.93373368644
  lap_times_s:
  - 82.02668455032274
  lap_grip:
  - 1.0058025050427801
  lap_mass_kg:
  - 740.0
  limit: 0.995
