# The paper's velocity fields ("Rheology of Granular Rafts", arXiv 2212.03607: the camera below
# the cell films the outer gap; DIC gives the grains' velocity field), for one surface fraction:
#   1. load the raft's cell and pre-shear ten rotations at constant speed (as paper.yaml);
#   2. the raft at rest (torque 0, steady) filmed: rest_pairs static frame pairs, the PIV noise
#      floor; then torque steps as in paper.yaml (multiples of the static yield torque), each
#      held until Omega is steady and averaged, then filmed: `pairs` frame pairs at that steady
#      state, the pair interval chosen to move the raft at the moving wall by target_px pixels;
#      the PIV field of every pair goes to the run file, with tracking its beads tracked one
#      by one (the PIV field as the guess of their motion), and the frames with keep_frames;
#   3. the blank at each Omega_inf reached and the paper's reduction (tau per torque step).
# `rheo report RUN.h5` draws fig. 2b (v(s)) and 4a-e (T(s), T^1/2 against I_c, delta against
# tau, the strain PDFs) next to the paper's values, v(s) and T(s) from PIV and, with tracking,
# from the tracked beads beside. On a constitutive (Bingham) raft the synthetic texture has no
# fluctuations: T and the strain PDFs' widths are then the PIV (tracking) noise only.
name: imaging
description: >-
  The paper's velocity fields for one surface fraction: pre-shear, the raft filmed at rest,
  torque steps as in paper each filmed by the under-raft camera at its steady state (frame
  pairs, PIV), the blank, the reduction; the report draws the figures 2b and 4a-e.
scene: raft-bingham-0.74
parameters:
  phis: [0.74]                            # one surface fraction (a list: --set 'phis=[0.76]')
  scene_template: raft-bingham-{phi}      # the cell ({phi} as written above)
  blank_scene: blank                      # the cell without particles
  preshear_speed_rad_s: 1.0               # pre-shear speed (controlled rate)
  preshear_rotations: 10.0                # paper: ten rotations
  torque_start: 1.5                       # first torque (x static yield torque), as paper
  torque_stop: 10.0                       # last torque, as paper
  torque_points: 4                        # torques filmed (paper.yaml: 8 up, 8 down)
  torque_spacing: linear                  # linear or log
  torque_relative_to: yield               # yield: x 2 pi tau_0 ((R-e)^2 + R^2); none: N·m
  direction: up                           # up, down or up-down
  tolerance: 0.002                        # Omega steady: relative drift over the window
  abs_tolerance_rad_s: 1.0e-6             # ... or an absolute one (rad/s)
  window_s: 30.0                          # judged window (s)
  min_time_s: 60.0                        # earliest steady time after a torque step (s)
  timeout_s: 600.0                        # a torque step that never settles ends here
  averaging_s: 30.0                       # Omega_inf: mean over this once steady (s)
  pairs: 16                               # frame pairs per torque step
  rest_pairs: 16                          # static pairs of the raft at rest (0: none)
  target_px: 3.0                          # raft's displacement at the moving wall per pair (px)
  max_interval_s: 1.0                     # longest pair interval (s): the camera's limit
  frame_rate_hz: 10.0                     # pairs per second of instrument time
  keep_frames: true                       # store the frames as well as the PIV fields
  tracking: true                          # track the beads of every pair too (per-grain)
  blank_tolerance: 0.005                  # M_f steady: relative drift over the window
  blank_abs_tolerance_n_m: 2.0e-9         # ... or an absolute one (torque noise floor)
  blank_window_s: 10.0
  blank_min_time_s: 10.0
  blank_timeout_s: 300.0
  blank_averaging_s: 10.0
  trace_period_s: 0.1                     # raw series at 10 Hz
  radius_m: 0.030                         # R (paper)
  gap_m: 0.0045                           # e (paper)
  sigma_n_m: 5.9e-3                       # sigma = chi cos(zeta) (paper)
  t_c_s: 0.6986e-3                        # t_c = d sqrt(rho d / sigma) (docs/reference.md)
steps:
  - samples:
      phi: $phis
      scene: $scene_template
      name: phi_{phi}
      steps:
        - reset:
        - configure:
            mode: CSR
            speed_rad_s: $preshear_speed_rad_s
            trace_period_s: $trace_period_s
        - motor: on
        - hold: {name: preshear, rotations: $preshear_rotations, timeout_s: 3600.0}
        - acquire:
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
            pairs: $pairs
            rest_pairs: $rest_pairs
            target_px: $target_px
            max_interval_s: $max_interval_s
            frame_rate_hz: $frame_rate_hz
            keep_frames: $keep_frames
            tracking: $tracking
        - motor: off
        - load: {scene: $blank_scene}
        - reset:
        - configure:
            mode: CSR
            speed_rad_s: 0.0
            trace_period_s: $trace_period_s
        - motor: on
        - sweep:
            name: blank
            control: speed
            measured_from: torque-steps
            averaging_s: $blank_averaging_s
            settle:
              tolerance: $blank_tolerance
              window_s: $blank_window_s
              timeout_s: $blank_timeout_s
              min_time_s: $blank_min_time_s
              abs_tolerance: $blank_abs_tolerance_n_m
        - motor: off
  - analyse:
      flow: torque-steps
      blank: blank
      radius_m: $radius_m
      gap_m: $gap_m
      sigma_n_m: $sigma_n_m
      t_c_s: $t_c_s
