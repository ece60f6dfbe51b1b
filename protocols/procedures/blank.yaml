# The paper's "benchmark measure ... without particles": swap the cell for the blank (clean
# liquid at the same depth) with SCENE:LOAD, as a user would, and measure the liquid's resisting
# torque M_f in controlled rate at each speed. In the paper procedure the speeds are the
# Omega_inf the raft reached (measured_from: torque-steps); here they are a list.
name: blank
description: >-
  Resisting torque M_f of the cell without particles at a list of speeds Omega (controlled
  rate), after loading the blank cell; subtract it from a raft's torque at the same Omega.
scene: blank
parameters:
  scene: blank                                        # the blank cell
  speeds_rad_s: [0.005, 0.01, 0.02, 0.05, 0.1, 0.2]   # speeds, in the order measured
  tolerance: 0.005          # steady when the torque drifts less than this fraction of its mean
  abs_tolerance_n_m: 2.0e-9 # ... or less than this (noise floor of the torque, N·m)
  window_s: 10.0            # ... over the last window_s seconds
  min_time_s: 10.0          # never judge a point steady earlier than this
  timeout_s: 300.0          # give up on a point after this long (status "timeout")
  averaging_s: 10.0         # measuring-point duration once steady
  trace_period_s: 0.1       # sampling period of the recorded series (10 Hz)
steps:
  - load: {scene: $scene}
  - reset:
  - configure:
      mode: CSR
      speed_rad_s: 0.0
      trace_period_s: $trace_period_s
  - motor: on
  - sweep:
      name: blank
      control: speed
      values: $speeds_rad_s
      averaging_s: $averaging_s
      settle:
        tolerance: $tolerance
        window_s: $window_s
        timeout_s: $timeout_s
        min_time_s: $min_time_s
        abs_tolerance: $abs_tolerance_n_m
        method: slope
  - motor: off
