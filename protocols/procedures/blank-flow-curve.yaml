# Flow curve of the clean liquid (the paper's "blank"): the resisting torque M_f(Omega) of the
# cell without a raft, in controlled rate, one steady point per speed on a logarithmic ramp.
# Override any parameter: rheo run blank-flow-curve --set points=5 --set tolerance=0.002
name: blank-flow-curve
description: >-
  Resisting torque M_f of the liquid-filled cell without particles, as a function of the
  cylinder speed Omega (controlled rate, logarithmic ramp up), waiting at each speed for a
  steady torque. Subtract it from a raft's torque: tau = (M - M_f) / (4 pi R^2).
scene: blank
parameters:
  omega_min_rad_s: 0.05     # first speed
  omega_max_rad_s: 5.0      # last speed
  points: 8                 # speeds, log-spaced, both ends included
  tolerance: 0.005          # steady when the torque drifts less than this fraction of its mean
  abs_tolerance_n_m: 2.0e-9 # ... or less than this (noise floor of the torque, N·m)
  window_s: 10.0            # ... over the last window_s seconds
  timeout_s: 300.0          # give up on a point after this long (status "timeout")
  min_time_s: 10.0          # never judge a point steady earlier than this
  averaging_s: 10.0         # measuring-point duration once steady (also sets MEAS:AVER)
  trace_period_s: 0.1       # sampling period of the recorded series (10 Hz)
steps:
  - reset:
  - configure:
      mode: CSR
      speed_rad_s: 0.0
      averaging_s: $averaging_s
      trace_period_s: $trace_period_s
  - motor: on
  - sweep:
      control: speed
      start: $omega_min_rad_s
      stop: $omega_max_rad_s
      points: $points
      spacing: log
      averaging_s: $averaging_s
      settle:
        tolerance: $tolerance
        window_s: $window_s
        timeout_s: $timeout_s
        min_time_s: $min_time_s
        abs_tolerance: $abs_tolerance_n_m
        method: slope
  - motor: off
