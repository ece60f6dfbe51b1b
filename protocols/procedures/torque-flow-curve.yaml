# Flow curve in controlled stress, as the paper measures rafts: pre-shear at constant speed for
# ten rotations, then a ramp of torques, each held until the speed Omega is steady (typically
# 150 s in the paper). On the blank it gives M_f(Omega) the other way round.
name: torque-flow-curve
description: >-
  Controlled-stress flow curve: pre-shear at constant speed for ten rotations, then impose a
  logarithmic ramp of torques M and wait at each for a steady rotation speed Omega_inf.
scene: blank
parameters:
  preshear_speed_rad_s: 1.0     # pre-shear speed (controlled rate)
  preshear_time_s: 62.83        # ten rotations at 1 rad/s: 10 * 2 pi / 1
  torque_min_n_m: 0.5e-6        # first torque
  torque_max_n_m: 6.0e-6        # last torque (paper, fig. 2a)
  points: 6                     # torques, log-spaced, both ends included
  tolerance: 0.002              # steady when Omega drifts less than this fraction of its mean
  abs_tolerance_rad_s: 1.0e-6   # ... or less than this (rad/s)
  window_s: 30.0                # ... over the last window_s seconds
  timeout_s: 900.0              # give up on a point after this long (status "timeout")
  min_time_s: 60.0              # never judge a point steady earlier than this
  averaging_s: 30.0             # measuring-point duration once steady (also sets MEAS:AVER)
steps:
  - reset:
  - configure:
      mode: CSR
      speed_rad_s: $preshear_speed_rad_s
      averaging_s: $averaging_s
      trace_period_s: 0.1
  - motor: on
  - hold: {duration_s: $preshear_time_s}
  - sweep:
      control: torque
      start: $torque_min_n_m
      stop: $torque_max_n_m
      points: $points
      spacing: log
      averaging_s: $averaging_s
      settle:
        tolerance: $tolerance
        window_s: $window_s
        timeout_s: $timeout_s
        min_time_s: $min_time_s
        abs_tolerance: $abs_tolerance_rad_s
        method: slope
  - motor: off
