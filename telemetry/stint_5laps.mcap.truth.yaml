generator: tyrefit.synth 0.1.0
seed: 202
laps: 5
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
  - 82.423
  - 82.683
  - 82.287
  - 81.864
  - 82.382
  peak_lateral_g: 4.397
  peak_braking_g: 7.629
  top_speed_kmh: 335.7
  fz_range_N:
    FL:
    - 482.9
    - 8683.0
    FR:
    - 504.8
    - 9120.1
    RL:
    - 927.0
    - 8708.5
    RR:
    - 950.7
    - 8932.4
  tread_lap_mean_C:
    FL:
    - 79.87
    - 78.19
    - 78.89
    - 78.67
    - 78.31
    FR:
    - 67.14
    - 62.51
    - 60.77
    - 59.63
    - 58.95
    RL:
    - 78.49
    - 79.02
    - 80.68
    - 81.31
    - 81.84
    RR:
    - 80.79
    - 79.69
    - 79.97
    - 80.0
    - 80.1
  tread_peak_C:
    FL: 122.69
    FR: 79.76
    RL: 109.16
    RR: 97.81
  carcass_end_C:
    FL: 80.6
    FR: 59.69
    RL: 98.94
    RR: 80.48
lapsim:
  generator: tyrefit.synth.lapsim
  seed: 2151173594
  n_laps: 5
  track: catalunya-race
  track_length_m: 4572.93373368644
  lap_times_s:
  - 82.42330854449376
  - 82.68316523484306
  - 82.28666967851117
  - 81.86424328719761
  - 82.38186464293119
  lap_grip:
  - 0.9934557415922738
  - 0.9989128182399934
  - 0.9988422335168086
  - 1.0086117741970253
  - 0.9986121089722726
  lap_mass_kg:
  - 740.0
  - 738.5
  - 737.0
  - 735.5
  - 734.0
  limit: 0.995
