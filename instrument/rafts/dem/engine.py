"""DemRaft: the discrete-element raft in a periodic sector of one gap, as a stand-alone engine.

Coupling interface (for the rotor/liquid/camera later): ``advance(dt_s, wall_speed_rad_s,
surface_velocity)`` runs as many DEM steps as fit in dt_s with the measuring cylinder's glued
wall turning at the given speed and drag towards the given surface flow u_theta(r), and
returns the raft's torque on that wall scaled to the full circumference; ``state()`` gives a
snapshot. The sign convention of torques is about +z (counter-clockwise positive).
"""

from __future__ import annotations

import math

import numba
import numpy as np

import granular_raft.instrument.rafts.dem.layout as L
from granular_raft.instrument.rafts.dem.bundles import Flow
from granular_raft.instrument.rafts.dem.config import DemConfig
from granular_raft.instrument.rafts.dem.errors import STATUS_TEXT, DemInstabilityError
from granular_raft.instrument.rafts.dem.flow import SurfaceVelocity, surface_grid
from granular_raft.instrument.rafts.dem.geometry import spatial_order
from granular_raft.instrument.rafts.dem.packing import pack
from granular_raft.instrument.rafts.dem.results import DemState, DemStepResult
from granular_raft.instrument.rafts.dem.stepper import prime, run_steps
from granular_raft.instrument.rafts.dem.system import RaftSystem
from granular_raft.instrument.rafts.dem.team_stepper import run_steps_team
from granular_raft.instrument.rafts.dem.timestep import choose_dt, contact_time_s
from granular_raft.instrument.rafts.dem.walls import WallSet, build_walls, free_area_m2

KIND_MOBILE, KIND_MOVING_WALL, KIND_FIXED_WALL = 0, 1, 2


class DemRaft(RaftSystem):
    """The raft of one gap's sector; build it with :meth:`from_config` or :meth:`from_disks`."""

    def __init__(self, cfg: DemConfig, xy: np.ndarray, radii: np.ndarray, walls: WallSet,
                 velocities: np.ndarray | None = None, spins: np.ndarray | None = None) -> None:
        super().__init__(cfg, xy, radii, walls, velocities, spins)
        self.contact_time_s = contact_time_s(cfg, self.m_min_kg)
        self.dt_s, self.dt_limit_s = choose_dt(cfg, self.m_min_kg, self.drag_rate_per_s,
                                               self.lubrication_xi_max_kg_s,
                                               self.lubrication_xi_t_max_kg_s)
        self.ugrid, self.wgrid = surface_grid(None, cfg.r_in_m, cfg.r_out_m)
        self.time_s = 0.0
        self.omega = 0.0
        self.has_ext = False  # external forces set (tests, later coupling)
        self._field_set = False  # a non-zero surface flow is loaded
        self._team_speed = np.ones(1)  # threads' relative speeds (team_stepper balancing)
        # threads stepping the raft; None: numba.get_num_threads() of the calling thread.
        # Any count runs team_stepper, a team of one included: on one thread it is a little
        # faster than stepper.run_steps (docs/dem.md, Threads). serial_loop picks
        # stepper.run_steps, the reference loop, for one thread (tests). All give
        # bit-identical results.
        self.threads: int | None = None
        self.serial_loop = False
        self.ids = np.arange(self.buf.n_total, dtype=np.int64)
        self.free_area_m2 = free_area_m2(cfg.r_in_m, cfg.r_out_m, self.sector, walls)
        self._prime()

    # construction -----------------------------------------------------------------------
    @classmethod
    def from_config(cls, cfg: DemConfig, seed: int) -> DemRaft:
        """Glued walls and a packing at cfg.surface_fraction, both drawn from ``seed``."""
        rng = np.random.default_rng(seed)
        walls = cls.make_walls(cfg, rng)
        xy, radii = pack(cfg, walls, rng)
        order = spatial_order(xy, 2.0 * cfg.particle_diameter_m / cfg.r_in_m)
        return cls(cfg, xy[order], radii[order], walls)

    @classmethod
    def from_disks(cls, cfg: DemConfig, xy: np.ndarray, radii: np.ndarray, seed: int = 0,
                   velocities: np.ndarray | None = None, spins: np.ndarray | None = None,
                   walls: WallSet | None = None) -> DemRaft:
        """Given disks (m, m/s, rad/s) between ``walls`` or walls drawn from ``seed``."""
        if walls is None:
            walls = cls.make_walls(cfg, np.random.default_rng(seed))
        return cls(cfg, np.asarray(xy, float), np.asarray(radii, float), walls,
                   velocities, spins)

    @staticmethod
    def make_walls(cfg: DemConfig, rng: np.random.Generator) -> WallSet:
        return build_walls(rng, cfg.r_in_m, cfg.r_out_m, cfg.sector_angle_rad,
                           cfg.particle_diameter_m, cfg.size_spread, cfg.size_distribution,
                           cfg.wall_rows, cfg.moving_wall)

    def _flow(self) -> Flow:
        return Flow(self.ugrid, self.wgrid, self.buf.uc)

    def _prime(self) -> None:
        b = self.buf
        while True:
            status = prime(b.particles(), self.params(self.has_ext), self._flow(), b.lists(),
                           b.scratch(), self.omega)
            if status == L.ERR_CAPACITY:
                b.grow()
                continue
            if status != L.OK:
                raise DemInstabilityError(0, self.time_s, STATUS_TEXT[status], math.nan)
            return

    # running ----------------------------------------------------------------------------
    @property
    def torque_scale(self) -> float:
        """Factor from the sector to the full circumference, 2 pi / Theta."""
        return 2.0 * math.pi / self.sector

    def surface_fraction(self) -> float:
        """Area of the mobile disks over the free area of the gap's sector."""
        r = self.buf.P[: self.n_mobile, L.RAD]
        return float(np.sum(np.pi * r * r) / self.free_area_m2)

    def set_external(self, force_n: np.ndarray | None, torque_n_m: np.ndarray | None = None
                     ) -> None:
        """Constant external force (N, shape (n, 2)) and torque on mobile disks; None clears."""
        b = self.buf
        b.ext[:] = 0.0
        if force_n is not None:
            b.ext[: self.n_mobile, :2] = force_n
        if torque_n_m is not None:
            b.ext[: self.n_mobile, 2] = torque_n_m
        self.has_ext = force_n is not None or torque_n_m is not None

    def advance(self, dt_s: float, wall_speed_rad_s: float,
                surface_velocity: SurfaceVelocity | None = None,
                sample_every: int | None = None) -> DemStepResult:
        """Advance by ``dt_s`` (rounded up to whole DEM steps of at most self.dt_s).

        surface_velocity: u_theta(r) of the liquid surface, a callable of r (m) or arrays
        (r_m, u_theta_m_s); None is liquid at rest. Raises DemInstabilityError on blow-up.
        """
        if not (dt_s > 0 and math.isfinite(dt_s)):
            raise ValueError(f"dt_s must be a positive finite time, got {dt_s!r}")
        if not math.isfinite(wall_speed_rad_s):
            raise ValueError(f"wall speed must be finite, got {wall_speed_rad_s!r}")
        nsteps = max(1, math.ceil(dt_s / self.dt_s - 1e-9))
        return self.run(nsteps, dt_s / nsteps, wall_speed_rad_s, surface_velocity,
                        sample_every)

    def run(self, nsteps: int, dt: float, wall_speed_rad_s: float,
            surface_velocity: SurfaceVelocity | None = None,
            sample_every: int | None = None) -> DemStepResult:
        """Run exactly ``nsteps`` steps of ``dt`` (s); dt above the limit is refused."""
        if dt > self.dt_limit_s:
            raise ValueError(f"time step {dt:.4g} s is above the stability limit "
                             f"{self.dt_limit_s:.4g} s")
        if surface_velocity is not None or self._field_set:
            self.ugrid, self.wgrid = surface_grid(surface_velocity, self.cfg.r_in_m,
                                                   self.cfg.r_out_m)
            self._field_set = surface_velocity is not None
        every = nsteps if sample_every is None else max(1, int(sample_every))
        samples = np.zeros((nsteps // every + 2, L.S_COLS))
        b = self.buf
        self.omega = float(wall_speed_rad_s)
        done = 0
        nsamp = 0
        torque_sum = 0.0
        resume = False
        nteam = numba.get_num_threads() if self.threads is None else int(self.threads)
        if nteam < 1:
            raise ValueError(f"threads must be at least 1, got {nteam}")
        while done < nsteps:
            args = (nsteps - done, dt, self.omega, every, resume, self.time_s, b.particles(),
                    self.params(self.has_ext), self._flow(), b.lists(), b.scratch(),
                    samples[nsamp:])
            if nteam == 1 and self.serial_loop:
                status, steps, ns, bad = run_steps(*args)
            else:
                if self._team_speed.size != nteam:
                    self._team_speed = np.ones(nteam)
                status, steps, ns, bad = run_steps_team(nteam, *args, speed=self._team_speed)
            done += steps
            nsamp += ns
            torque_sum += b.wst[2]
            self.time_s += steps * dt
            if status == L.ERR_CAPACITY:
                b.grow()
                resume = True
                continue
            if status != L.OK:
                raise DemInstabilityError(done, self.time_s, STATUS_TEXT[status], bad)
        rows = samples[:nsamp].copy()
        rows[:, L.S_TORQUE] *= self.torque_scale
        rows[:, L.S_TORQUE_FIXED] *= self.torque_scale
        last = rows[-1]
        return DemStepResult(
            wall_torque_n_m=torque_sum / nsteps * self.torque_scale,
            wall_torque_end_n_m=float(last[L.S_TORQUE]),
            fixed_wall_torque_end_n_m=float(last[L.S_TORQUE_FIXED]),
            kinetic_energy_j=float(last[L.S_KE]),
            max_overlap_frac=float(rows[:, L.S_OVERLAP].max()),
            contact_count=int(last[L.S_CONTACTS]),
            time_s=self.time_s, steps=nsteps, samples=rows)

    # inspection -------------------------------------------------------------------------
    def state(self) -> DemState:
        """Copy of positions, velocities (at the current time), spins, radii, ids, kinds."""
        b = self.buf
        P = b.P
        kinds = np.full(b.n_total, KIND_FIXED_WALL, np.int8)
        kinds[: b.n_mobile] = KIND_MOBILE
        kinds[b.n_mobile: b.n_mobile + b.n_moving] = KIND_MOVING_WALL
        return DemState(self.time_s, P[:, L.X:L.Y + 1].copy(), P[:, L.VX:L.VY + 1].copy(),
                        P[:, L.W].copy(), P[:, L.RAD].copy(), self.ids.copy(), kinds,
                        float(b.wst[0]))
