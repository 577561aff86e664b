# Supersoft compound: the reference paper's compound (West & Limebeer 2020).
# grip: see tyrefit/race/grip.py for the formulas; wear: Table A.3, see tyrefit/race/wear.py.
name: supersoft
description: Softest compound; grip window 90-105 degC (paper, section 2.3), Table A.3 wear constants.
grip:
  peak: 1.0              # grip factor at the best temperature and wear [-]
  window_C: [90, 105]    # window of maximum grip [degC]
  cold_width_C: 60       # Gaussian fall-off width below the window [degC]
  hot_width_C: 30        # ... above the window [degC]
  floor: 0.5             # share of grip left far outside the window [-]
  eps: 1.0               # smoothing of max(., 0) [degC^2]
  wear_curve:
    cure_drop: 0.03      # grip deficit of a new, uncured tyre [-]
    cure_mm: 0.3        # wear over which it cures [mm]
    slope_per_mm: 0.004   # steady loss per mm of wear [1/mm]
    end_drop: 0.06       # extra loss reached at life_mm [-]
    life_mm: 8.0         # [mm]
    end_power: 4         # [-]
    wear_floor: 0.5      # wear factor of a worn-out tyre [-]
wear:                    # Table A.3 (w_g1, w_b1 in mm/(degC^2 s))
  w_p1: 0.09
  w_p2: 1.6
  Q_ref: 150000.0
  w_g1: 0.4e-5
  w_g2: 2
  w_b1: 0.8e-5
  w_b2: 2
  t_tp: 100.0
  eps: 1.0
