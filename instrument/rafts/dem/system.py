"""One raft's arrays and constants: disks and glued walls in Buffers, grid and parameters.

DemRaft (engine.py) adds the time step and the run loop; the packing (packing.py) relaxes
soft disks in a system of its own. Both build on this module and neither imports the
other, so the engine can pack without an import cycle.
"""

from __future__ import annotations

import math

import numpy as np

import granular_raft.instrument.rafts.dem.layout as L
from granular_raft.instrument.rafts.dem.buffers import Buffers
from granular_raft.instrument.rafts.dem.bundles import Params
from granular_raft.instrument.rafts.dem.config import DemConfig
from granular_raft.instrument.rafts.dem.contact import damping_ratio
from granular_raft.instrument.rafts.dem.flow import U_GRID_POINTS
from granular_raft.instrument.rafts.dem.geometry import (
    CellGrid,
    cutoff_m,
    make_grid,
    polar_angle,
    seam_cos_sin,
    wall_depth_m,
)
from granular_raft.instrument.rafts.dem.lubrication import lubrication_args
from granular_raft.instrument.rafts.dem.sizes import (
    max_diameter_factor,
    sphere_inertia_kg_m2,
    sphere_mass_kg,
)
from granular_raft.instrument.rafts.dem.walls import WallSet


class RaftSystem:
    """Disks (m, m/s, rad/s) and ``walls`` laid into the kernels' arrays for ``cfg``."""

    def __init__(self, cfg: DemConfig, xy: np.ndarray, radii: np.ndarray, walls: WallSet,
                 velocities: np.ndarray | None = None, spins: np.ndarray | None = None) -> None:
        self.cfg = cfg
        self.walls = walls
        n_mob = int(radii.size)
        n_mov = int(np.count_nonzero(walls.moving))
        n_tot = n_mob + walls.count
        self.sector = cfg.sector_angle_rad
        self.cos_s, self.sin_s = seam_cos_sin(self.sector)
        d = cfg.particle_diameter_m
        self.d_max = d * max_diameter_factor(cfg.size_spread)
        depth = wall_depth_m(d, cfg.size_spread, cfg.wall_rows)
        skin = cfg.neighbour_skin_frac * d
        # the list and the grid cover the widest force switched on (capillary, lubrication)
        self.grid: CellGrid = make_grid(cfg.r_in_m - depth, cfg.r_out_m + depth, self.sector,
                                        cutoff_m(self.d_max, cfg.reach_frac, skin))
        self.buf = Buffers(n_mob, n_mov, n_tot, self.grid)
        P = self.buf.P
        P[:n_mob, L.X] = xy[:, 0]
        P[:n_mob, L.Y] = xy[:, 1]
        P[:n_mob, L.RAD] = radii
        P[n_mob:, L.X] = walls.x
        P[n_mob:, L.Y] = walls.y
        P[n_mob:, L.RAD] = walls.radius
        mass = sphere_mass_kg(2 * radii, cfg.particle_density_kg_m3)
        P[:n_mob, L.INV_M] = 1.0 / mass
        P[:n_mob, L.INV_I] = 1.0 / sphere_inertia_kg_m2(2 * radii, cfg.particle_density_kg_m3)
        if velocities is not None:
            P[:n_mob, L.VX:L.VY + 1] = velocities
        if spins is not None:
            P[:n_mob, L.W] = spins
        self.wall_r = np.hypot(walls.x[:n_mov], walls.y[:n_mov]).copy()
        self.wall_th0 = polar_angle(walls.x[:n_mov], walls.y[:n_mov]).copy()
        self.m_min_kg = (float(mass.min()) if n_mob
                         else float(sphere_mass_kg(np.array([d]), 1.0)[0]))
        self.drag_c = cfg.drag_factor * 6.0 * math.pi * cfg.viscosity_pa_s
        self.drag_rot_c = cfg.rotational_drag_factor * 8.0 * math.pi * cfg.viscosity_pa_s
        r_min = float(radii.min()) if n_mob else 0.5 * d
        # the fastest drag relaxation rate of the lightest disk (1/s), for the dt limit
        self.drag_rate_per_s = max(
            self.drag_c * r_min / self.m_min_kg,
            self.drag_rot_c * r_min**3 * 10.0 / (self.m_min_kg * 4.0 * r_min**2))
        self.lubrication_xi_max_kg_s = lubrication_xi_bound(cfg, r_min)
        self.lubrication_xi_t_max_kg_s = tangential_xi_bound(cfg, r_min)
        self.prm = parameter_vector(cfg, self.grid, skin, self.drag_c, self.drag_rot_c)

    @property
    def n_mobile(self) -> int:
        return self.buf.n_mobile

    def params(self, has_ext: bool = False) -> Params:
        """The constants bundle of a run; ``has_ext``: the external loads are read."""
        b = self.buf
        return Params(self.prm, b.n_mobile, b.n_moving, self.cos_s, self.sin_s,
                      bool(has_ext), self.wall_r, self.wall_th0, lubrication_args(self.prm))


def lubrication_coefficient(cfg: DemConfig) -> float:
    """f 6 pi eta (Pa s): the lubrication resistance is this times a_r^2 / h."""
    return cfg.lubrication_factor * 6.0 * math.pi * cfg.viscosity_pa_s


def lubrication_xi_bound(cfg: DemConfig, r_min_m: float) -> float:
    """Bound (kg/s) on xi(h_min) of any pair of the lightest disk, radius r_min, for the dt
    limit: xi = c a_i^2 a_j^2 / (eps (a_i + a_j)^3) is largest at a_j = 2 a_i, where it is
    c (4 / 27) a_i / eps (c = f 6 pi eta, eps = lubrication_min_gap_frac); 0 when off. Over
    the partner's mass too, xi / m_j <= this / m_min, as a / m falls with a."""
    if cfg.lubrication_factor <= 0:
        return 0.0
    return lubrication_coefficient(cfg) * 4.0 / 27.0 * r_min_m / cfg.lubrication_min_gap_frac


def tangential_xi_bound(cfg: DemConfig, r_min_m: float) -> float:
    """Bound (kg/s) on the sliding resistance xi_t(h_min) of any pair of the lightest disk,
    for the dt limit: g = 4 a_i a_j (2 a_i^2 + a_i a_j + 2 a_j^2) / (15 (a_i + a_j)^3) rises
    with a_j towards 8 a_i / 15, so xi_t <= c (8 / 15) a_i ln(1 / (2 eps)); 0 when the term
    is off."""
    if cfg.lubrication_factor <= 0 or not cfg.lubrication_tangential:
        return 0.0
    return (lubrication_coefficient(cfg) * 8.0 / 15.0 * r_min_m
            * math.log(1.0 / (2.0 * cfg.lubrication_min_gap_frac)))


def parameter_vector(cfg: DemConfig, grid: CellGrid, skin_m: float, drag_c: float,
                     drag_rot_c: float) -> np.ndarray:
    """The kernels' float parameters (indices K_N ... SIGMA of layout.py) for ``cfg``."""
    sector = cfg.sector_angle_rad
    cos_s, sin_s = seam_cos_sin(sector)
    p = np.zeros(L.N_PRM)
    p[L.K_N] = cfg.stiffness_n_m
    p[L.K_T_RATIO] = cfg.tangential_stiffness_ratio
    p[L.ZETA_N] = damping_ratio(cfg.restitution)
    p[L.G_T_RATIO] = cfg.tangential_damping_ratio
    p[L.MU] = cfg.friction
    p[L.MU_R] = cfg.rolling_friction
    p[L.HERTZ] = 1.0 if cfg.contact_model == "hertz" else 0.0
    p[L.HERTZ_REF] = cfg.hertz_reference_overlap_frac
    p[L.COH_F] = cfg.cohesion_force_factor * cfg.sigma_n_m
    p[L.COH_RANGE] = cfg.cohesion_range_frac
    p[L.DRAG_C] = drag_c
    p[L.DRAG_ROT_C] = drag_rot_c
    p[L.SECTOR] = sector
    p[L.COS_S] = cos_s
    p[L.SIN_S] = sin_s
    p[L.SKIN] = skin_m
    p[L.R_BACK_IN] = cfg.r_in_m
    p[L.R_BACK_OUT] = cfg.r_out_m
    p[L.BACKSTOP] = 1.0 if cfg.wall_backstop else 0.0
    p[L.GRID_R0], p[L.GRID_DR], p[L.GRID_NR] = grid.r0_m, grid.dr_m, grid.n_r
    p[L.GRID_NT], p[L.GRID_DT] = grid.n_theta, grid.dtheta_rad
    p[L.U_R0] = cfg.r_in_m**2
    p[L.U_DRINV] = (U_GRID_POINTS - 1) / (cfg.r_out_m**2 - cfg.r_in_m**2)
    p[L.U_N] = U_GRID_POINTS
    p[L.OVERLAP_STOP] = cfg.max_overlap_stop_frac
    p[L.R_ESC_IN] = cfg.r_in_m
    p[L.R_ESC_OUT] = cfg.r_out_m
    p[L.SIGMA] = cfg.sigma_n_m
    p[L.LUB_C] = lubrication_coefficient(cfg)
    p[L.LUB_RANGE] = cfg.lubrication_range_frac
    p[L.LUB_MIN] = cfg.lubrication_min_gap_frac
    p[L.LUB_T] = lubrication_coefficient(cfg) if cfg.lubrication_tangential else 0.0
    return p
