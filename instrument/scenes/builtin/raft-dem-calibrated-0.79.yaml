# Continuum raft calibrated on the discrete-element raft at surface fraction 0.79: a Bingham law
# per gap fitted to the flow curve of that gap's DEM sector of raft-dem-0.79 (the calibration table of their
# physics key; `rheo calibrate raft-dem-calibrated-0.79` makes it). The raft keys are those of
# raft-dem-0.79, so that both scenes share one key (docs/calibrated-raft.md). SI units.
name: raft-dem-calibrated-0.79
description: >
  Continuum (Bingham) raft at phi = 0.79, each gap's yield stress and surface viscosity fitted
  to the flow curve of that gap's DEM sector of raft-dem-0.79 (140 um polystyrene disks) stored in the
  calibration table of their physics; the camera films grains, the outer gap's DEM
  sector run only while it acquires.
seed: 1
geometry:
  cylinder_radius_m: 0.030          # paper: mean radius of the measuring cylinder
  cylinder_wall_thickness_m: 0.0    # assumption: thin-walled cylinder
  inner_gap_m: 0.0045               # paper
  outer_gap_m: 0.0045               # paper
  immersion_depth_m: 0.010          # paper: cylinder lowered 10 mm into the liquid
  bottom_clearance_m: 0.005         # assumption (paper silent)
liquid:
  density_kg_m3: 1050.0             # docs/reference.md: water + glycerol matched to polystyrene
  viscosity_pa_s: 1.8e-3            # docs/reference.md: assumption, ~20 wt% glycerol at 20 C
raft:
  model: dem-calibrated             # the law fitted to the DEM sectors' flow curves
  gap: both                         # a calibration covers both gaps' sectors
  sector_angle_rad: 0.30            # the calibration's sectors (not in the key)
  coupling_period_s: 2.0e-3         # DEM only (this raft couples every liquid period)
  surface_fraction: 0.79            # paper: 0.71 to 0.79 studied
  particle_diameter_m: 1.4e-4       # paper
  size_distribution: normal         # assumption (paper silent)
  size_spread: 0.15                 # assumption: docs/reference.md suggests 10-20 %
  particle_density_kg_m3: 1050.0    # paper: density-matched polystyrene
  sigma_n_m: 5.9e-3                 # paper: sigma = chi cos(zeta)
  contact_model: linear
  stiffness_number: 1.0e4           # docs/reference.md: k_n / P >= 1e3 to 1e4
  restitution: 0.6                  # assumption (LAMMPS peer scene)
  friction: 0.5                     # docs/reference.md peer scene
  rolling_friction: 0.0
  cohesion_force_factor: 0.05       # assumption: F_c = 0.05 sigma d
  cohesion_range_frac: 0.05         # assumption
  drag_factor: 0.5                  # half-immersed sphere at a clean interface
  rotational_drag_factor: 0.5
  dt_safety_factor: 50.0            # docs/reference.md: dt = contact time / 50
  wall_rows: 3
  wall_backstop: true
camera:                             # the under-raft camera (every key: docs/scenes.md)
  width_px: 256                     # assumption: 7.7 mm along the outer gap
  height_px: 192                    # assumption: 5.8 mm across it (the gap is 4.5 mm)
  pixel_size_m: 3.0e-5              # 4.7 px per 140 um bead (docs/reference.md: 3 to 5)
  exposure_s: 5.0e-4                # assumption
  frame_rate_hz: 50.0               # assumption
