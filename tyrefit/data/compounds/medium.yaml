# Medium compound: harder than the supersoft -- a higher, wider grip window, a little less peak grip,
# slower wear and a longer life.  Our choice (the paper gives only the supersoft).
name: medium
description: Harder compound; grip window 95-115 degC, 2 % less peak grip, about half the supersoft's wear.
grip:
  peak: 0.98
  window_C: [95, 115]
  cold_width_C: 65
  hot_width_C: 35
  floor: 0.5
  eps: 1.0
  wear_curve:
    cure_drop: 0.02
    cure_mm: 0.5
    slope_per_mm: 0.0025
    end_drop: 0.06
    life_mm: 14.0
    end_power: 4
    wear_floor: 0.5
wear:
  w_p1: 0.05
  w_p2: 1.6
  Q_ref: 150000.0
  w_g1: 0.2e-5
  w_g2: 2
  w_b1: 0.5e-5
  w_b2: 2
  t_tp: 105.0
  eps: 1.0
