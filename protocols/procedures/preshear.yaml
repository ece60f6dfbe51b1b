# Pre-shear, as the paper does before any measurement: "the raft is sheared at constant velocity
# for ten rotations". Controlled rate; the hold ends when the encoder angle has advanced by
# `rotations` turns (or after timeout_s, status "timeout", if the cylinder cannot turn).
# Copy and edit, or override: rheo run preshear --set rotations=5 --set speed_rad_s=0.5
name: preshear
description: >-
  Pre-shear the sample in controlled rate for a number of rotations of the cylinder (default
  ten, as in the paper), recording torque and speed.
scene: raft-bingham-0.74
parameters:
  speed_rad_s: 1.0          # pre-shear speed (controlled rate)
  rotations: 10.0           # turns of the cylinder (paper: ten)
  timeout_s: 3600.0         # give up after this long (status "timeout")
  trace_period_s: 0.1       # sampling period of the recorded series (10 Hz)
steps:
  - reset:
  - configure:
      mode: CSR
      speed_rad_s: $speed_rad_s
      trace_period_s: $trace_period_s
  - motor: on
  - hold: {name: preshear, rotations: $rotations, timeout_s: $timeout_s}
  - motor: off
