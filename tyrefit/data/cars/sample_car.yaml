# tyrefit car description: the sample car, the default Car() of tyrefit.vehicle.car that the synthetic
# generator (`tyrefit synth`) and the race optimiser use: an F1-like 2019-20 car at Catalunya.
# How to fill one in from a spec sheet: docs/car.md.  Quantities are numbers in the unit shown, or
# strings "<number> <unit>" in any unit of the same dimension ("1630 lb", "300 mm", "46 %").
schema: {name: tyrefit.car, version: 1}
name: sample car (tyrefit generator default)
mass: 740 kg                 # with driver and the fuel on board at the start of the stint
cog_height: 0.30 m           # height of the centre of gravity above the ground
wheelbase: 3.6 m
weight_front: 0.46           # static front share of the weight (46 % on the front axle)
track:
  front: 1.60 m
  rear: 1.55 m
aero:
  cla: 4.5 m^2               # downforce area: downforce = 0.5 rho ClA v^2
  cda: 1.4 m^2               # drag area
  balance: 0.45              # front share of the downforce
  air_density: 1.2 kg/m^3
  ride_height_sensitivity: 0 1/m   # relative ClA change per metre the car sinks (0: not modelled)
roll_balance: 0.52           # front share of the roll stiffness, i.e. of the lateral load transfer
brake_bias: 0.58             # front share of the braking force
driven_axle: rear            # rear, front or all
diff_lock: 0.5               # 0 open differential ... 1 locked
power: 700 kW                # engine power at the wheels
steering_ratio: 12           # steering-wheel angle per road-wheel angle
gravity: 9.81 m/s^2
wheel_radius: 0.33 m         # loaded rolling radius
suspension:                  # rates at the wheel; needed only to read damper positions
  spring_rate_front: 200 kN/m
  spring_rate_rear: 180 kN/m
  arb_rate_front: 150 kN/m
  arb_rate_rear: 100 kN/m
  motion_ratio_front: 1.0    # damper travel per wheel travel
  motion_ratio_rear: 1.0
tyre:                        # optional; peak slips form (or B_lateral, B_longitudinal, C, E)
  mu_nominal: 1.75           # peak friction coefficient at fz_nominal
  fz_nominal: 4000 N
  load_sensitivity: 0.05     # relative drop of mu per fz_nominal of extra load
  peak_slip_angle: 0.17 rad
  peak_slip_ratio: 0.17
  shape: 1.7                 # Magic-Formula C
  stiffness_ratio: 1.6       # B*C of the normalised curve
  combined_slip: similarity # how the slips share the friction: similarity, independent or ellipse
