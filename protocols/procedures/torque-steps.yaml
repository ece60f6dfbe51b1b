# Controlled stress, as the paper measures rafts: a ramp (or a list) of torques M, increasing
# then decreasing, each held until the speed Omega is steady; the point's Omega_inf is the mean
# over the following averaging_s. A point that never settles ends after timeout_s with status
# "timeout" (the run goes on). Torques are multiples of the sample's static yield torque
# 2 pi tau_0 ((R - e)^2 + R^2) (read from the scene) with torque_relative_to: yield, or N·m with
# torque_relative_to: none. A list instead of the ramp: replace start/stop/points/spacing by
# `values: [4.0e-7, 1.0e-6, 2.0e-6]` in a copy of this file.
name: torque-steps
description: >-
  Controlled-stress flow curve: a ramp of torques M up and down again, each held until the
  rotation speed Omega is steady; records Omega_inf and the time to steady state per torque.
scene: raft-bingham-0.74
parameters:
  torque_start: 1.5             # first torque (x yield torque, or N·m with relative_to none)
  torque_stop: 10.0             # last torque of the ramp up
  torque_points: 8              # torques of the ramp up
  torque_spacing: linear        # linear or log
  torque_relative_to: yield     # yield: multiples of the static yield torque; none: N·m
  direction: up-down            # up, down, or up-down (the same torques down again)
  tolerance: 0.002              # steady when Omega drifts less than this fraction of its mean
  abs_tolerance_rad_s: 1.0e-6   # ... or less than this (rad/s)
  window_s: 30.0                # ... over the last window_s seconds
  min_time_s: 60.0              # never judge a point steady earlier than this
  timeout_s: 600.0              # give up on a point after this long (status "timeout")
  averaging_s: 30.0             # measuring-point duration once steady
  trace_period_s: 0.1           # sampling period of the recorded series (10 Hz)
steps:
  - reset:
  - configure:
      mode: CSS
      torque_n_m: 0.0
      trace_period_s: $trace_period_s
  - motor: on
  - sweep:
      name: torque-steps
      control: torque
      start: $torque_start
      stop: $torque_stop
      points: $torque_points
      spacing: $torque_spacing
      relative_to: $torque_relative_to
      direction: $direction
      averaging_s: $averaging_s
      settle:
        tolerance: $tolerance
        window_s: $window_s
        timeout_s: $timeout_s
        min_time_s: $min_time_s
        abs_tolerance: $abs_tolerance_rad_s
        method: slope
  - motor: off
