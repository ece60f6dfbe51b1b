"""Newtonian liquid subphase of the double-gap Couette cell: steady and modal transient model.

Axisymmetric azimuthal flow u_theta(r, z, t) obeys rho du/dt = eta (d/dr((1/r) d(r u)/dr) +
d2u/dz2). It is discretised by finite volumes on the angular velocity w = u / r
(:mod:`instrument.physics.liquid_grid`), giving M dw/dt = -L w + b Omega and the torque of the
liquid on the cylinder T = g_tot Omega - b.w (positive when it resists a positive rotation).

Two solvers:

* steady: one sparse solve L w = b Omega (no eigendecomposition), for blanks and checks;
* transient: the generalised eigenproblem L phi = lambda M phi is solved once, and the modal
  amplitudes a (w = Phi a) are advanced exactly over a step dt during which the wall speed is
  constant: a_k <- E_k a_k + (1 - E_k) / lambda_k beta_k Omega, E_k = exp(-lambda_k dt). The
  step is unconditionally stable, so the time step is set by the instrument, not by diffusion.

The numba kernels :func:`modal_advance` and :func:`modal_torque_n_m` are what the rotor loop
calls; they allocate nothing. A surface traction (later: the raft) enters the same way as the
wall, as another input column projected on the modes (:attr:`ModalLiquid.surface_coupling`,
:func:`modal_add_forcing`).
"""

from __future__ import annotations

import numpy as np
import scipy.linalg
import scipy.sparse.linalg
from numba import njit

from instrument.physics.liquid_grid import (
    DoubleGapGeometry,
    FvSystem,
    LiquidGridSpec,
    annulus_system,
    double_gap_system,
    require_count,
    require_finite_positive,
)

__all__ = [
    "DoubleGapGeometry",
    "LiquidGridSpec",
    "LiquidFlow",
    "ModalLiquid",
    "modal_advance",
    "modal_add_forcing",
    "modal_torque_n_m",
    "MAX_MODAL_UNKNOWNS",
]

#: Largest system that :meth:`LiquidFlow.modal` will decompose (dense eigh: memory ~ 8 n^2 B).
MAX_MODAL_UNKNOWNS = 4000


@njit(cache=True)
def modal_advance(
    amplitudes: np.ndarray, decay: np.ndarray, drive: np.ndarray, omega_rad_s: float
) -> None:
    """Advance modal amplitudes (rad/s) in place over one step at constant wall speed.

    a_k <- decay_k a_k + drive_k omega, with (decay, drive) from
    :meth:`ModalLiquid.step_coefficients`. Exact for omega constant over the step.
    """
    for k in range(amplitudes.shape[0]):
        amplitudes[k] = decay[k] * amplitudes[k] + drive[k] * omega_rad_s


@njit(cache=True)
def modal_add_forcing(amplitudes: np.ndarray, gain: np.ndarray, modal_force: np.ndarray) -> None:
    """Add the response to an extra input held constant over the step (in place).

    a_k += gain_k f_k, with gain = (1 - E) / lambda (s, :meth:`ModalLiquid.step_gain`) and f the
    modal projection of the input torques (N m, e.g. surface_coupling @ traction). Call after
    :func:`modal_advance` for the same step: the sum is the exact step with both inputs.
    """
    for k in range(amplitudes.shape[0]):
        amplitudes[k] += gain[k] * modal_force[k]


@njit(cache=True)
def modal_torque_n_m(
    amplitudes: np.ndarray, beta: np.ndarray, wall_conductance: float, omega_rad_s: float
) -> float:
    """Torque of the liquid on the cylinder (N m): g_tot omega - sum_k beta_k a_k."""
    s = 0.0
    for k in range(amplitudes.shape[0]):
        s += beta[k] * amplitudes[k]
    return wall_conductance * omega_rad_s - s


def _validate_material(density_kg_m3: float, viscosity_pa_s: float) -> tuple[float, float]:
    """Finite positive density (kg/m^3) and viscosity (Pa s)."""
    return (
        require_finite_positive("density_kg_m3", density_kg_m3),
        require_finite_positive("viscosity_pa_s", viscosity_pa_s),
    )


class ModalLiquid:
    """Eigen-decomposed liquid: exact stepping of modal amplitudes at piecewise-constant speed.

    Modes are M-orthonormal (Phi^T M Phi = I, Phi^T L Phi = diag(lambda)); amplitudes a are in
    rad/s per unit M-norm, w = Phi a. Attributes:

    decay_rates_1_s: lambda_k, ascending, 1/s.
    coupling_beta: beta_k = phi_k . b (N m s per unit amplitude): drive and torque read-out.
    wall_conductance_n_m_s: g_tot, the sum of moving-wall conductances.
    modes: Phi (n_unknowns, n_modes).
    surface_coupling: (n_modes, n_surface) projection of a traction (Pa) on the free-surface
        faces onto the modes: da/dt += surface_coupling @ traction (traction along +theta).
    """

    def __init__(self, system: FvSystem) -> None:
        """Solve L phi = lambda M phi (dense, symmetric) and precompute the couplings."""
        self._system = system
        m_inv_sqrt = 1.0 / np.sqrt(system.inertia_kg_m2)
        sym = system.stiffness_n_m_s.toarray()
        sym *= m_inv_sqrt[:, None]
        sym *= m_inv_sqrt[None, :]
        lam, vec = scipy.linalg.eigh(sym, overwrite_a=True, check_finite=False, driver="evd")
        vec *= m_inv_sqrt[:, None]
        self.decay_rates_1_s: np.ndarray = np.ascontiguousarray(lam)
        self.modes: np.ndarray = vec
        self.coupling_beta: np.ndarray = np.ascontiguousarray(vec.T @ system.drive_n_m_s)
        self.wall_conductance_n_m_s: float = system.total_wall_conductance_n_m_s
        top = vec[system.top_cells, :]
        self.surface_coupling: np.ndarray = np.ascontiguousarray(
            (top * system.top_face_moment_m3[:, None]).T
        )
        if not np.all(lam > 0.0):
            raise RuntimeError("liquid operator is not positive definite (no fixed wall?)")

    @property
    def n_modes(self) -> int:
        """Number of modes (= number of unknowns)."""
        return int(self.decay_rates_1_s.size)

    def zero_amplitudes(self) -> np.ndarray:
        """Amplitudes of the liquid at rest (a fresh, contiguous array)."""
        return np.zeros(self.n_modes)

    def steady_amplitudes(self, omega_rad_s: float) -> np.ndarray:
        """Amplitudes of the steady flow at wall speed omega: beta / lambda * omega."""
        return self.coupling_beta / self.decay_rates_1_s * float(omega_rad_s)

    def step_gain(self, dt_s: float) -> np.ndarray:
        """(1 - E_k) / lambda_k (s) for a step dt_s: the response to a constant input."""
        dt = require_finite_positive("dt_s", dt_s)
        return -np.expm1(-self.decay_rates_1_s * dt) / self.decay_rates_1_s

    def step_coefficients(self, dt_s: float) -> tuple[np.ndarray, np.ndarray]:
        """(E, drive) for :func:`modal_advance`: E_k = exp(-lambda_k dt), drive = gain beta."""
        dt = require_finite_positive("dt_s", dt_s)
        decay = np.exp(-self.decay_rates_1_s * dt)
        drive = self.step_gain(dt) * self.coupling_beta
        return np.ascontiguousarray(decay), np.ascontiguousarray(drive)

    def mean_torque_coefficients(self, dt_s: float) -> tuple[np.ndarray, float]:
        """(beta_mean, g_mean) giving the torque averaged over a step at constant Omega.

        mean T = g_mean Omega - beta_mean . a_start, i.e. ``modal_torque_n_m(a_start,
        beta_mean, g_mean, omega)`` with the amplitudes at the START of the step: the exact
        angular impulse / dt, for a rotor update that conserves angular momentum.
        """
        dt = require_finite_positive("dt_s", dt_s)
        x = self.decay_rates_1_s * dt
        mean_decay = np.where(x > 1e-4, -np.expm1(-x) / np.maximum(x, 1e-300), 1.0 - x / 2.0)
        # 1 - mean_decay, with a series where it would cancel
        rest = np.where(x > 1e-4, 1.0 - mean_decay, x / 2.0 - x**2 / 6.0 + x**3 / 24.0)
        beta = self.coupling_beta
        g_mean = self.wall_conductance_n_m_s - float(np.sum(beta**2 / self.decay_rates_1_s * rest))
        return np.ascontiguousarray(beta * mean_decay), g_mean

    def torque_n_m(self, amplitudes: np.ndarray, omega_rad_s: float) -> float:
        """Torque of the liquid on the cylinder (N m), same as :func:`modal_torque_n_m`."""
        return float(
            self.wall_conductance_n_m_s * omega_rad_s - self.coupling_beta @ np.asarray(amplitudes)
        )

    def angular_velocity(self, amplitudes: np.ndarray) -> np.ndarray:
        """Cell angular velocities w = Phi a (rad/s), one per unknown."""
        return self.modes @ np.asarray(amplitudes, dtype=float)

    def velocity_field(self, amplitudes: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(r centres m, z centres m, u_theta m/s of shape (n_r, n_z), NaN inside the cylinder)."""
        return self._system_field(self.angular_velocity(amplitudes))

    def _system_field(self, w: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Scatter w per unknown onto the (n_r, n_z) grid as u = r w."""
        s = self._system
        u = np.full(s.fluid.shape, np.nan)
        u[s.fluid] = s.cell_r_m * w
        return s.r_centres_m, s.z_centres_m, u

    def surface_velocity(self, amplitudes: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(r m, u_theta m/s) at the free surface, over the fluid columns in increasing r.

        Read at the centres of the top cells: second-order accurate for a stress-free surface
        (du/dz = 0 there).
        """
        s = self._system
        w = self.modes[s.top_cells, :] @ np.asarray(amplitudes, dtype=float)
        r = s.cell_r_m[s.top_cells]
        return r, r * w

    def slowest_time_s(self) -> float:
        """1 / lambda_min (s): the longest relaxation time of the liquid."""
        return float(1.0 / self.decay_rates_1_s[0])


class LiquidFlow:
    """The liquid in a Couette cell: finite-volume operators, steady solve and modal model."""

    def __init__(self, system: FvSystem, density_kg_m3: float, viscosity_pa_s: float) -> None:
        """Wrap an assembled system; use :meth:`double_gap` or :meth:`annulus` instead."""
        self.system = system
        self.density_kg_m3 = density_kg_m3
        self.viscosity_pa_s = viscosity_pa_s
        self._steady_w: np.ndarray | None = None
        self._modal: ModalLiquid | None = None

    @classmethod
    def double_gap(
        cls,
        geometry: DoubleGapGeometry,
        density_kg_m3: float,
        viscosity_pa_s: float,
        grid: LiquidGridSpec | None = None,
    ) -> LiquidFlow:
        """The double-gap cell of ``geometry`` filled to the cylinder's immersion depth."""
        if not isinstance(geometry, DoubleGapGeometry):
            raise ValueError(f"geometry must be a DoubleGapGeometry, got {type(geometry)!r}")
        grid = LiquidGridSpec() if grid is None else grid
        if not isinstance(grid, LiquidGridSpec):
            raise ValueError(f"grid must be a LiquidGridSpec, got {type(grid)!r}")
        rho, eta = _validate_material(density_kg_m3, viscosity_pa_s)
        return cls(double_gap_system(geometry, grid, rho, eta), rho, eta)

    @classmethod
    def annulus(
        cls,
        r_inner_m: float,
        r_outer_m: float,
        height_m: float,
        density_kg_m3: float,
        viscosity_pa_s: float,
        n_r: int,
        n_z: int,
        moving_wall: str = "inner",
        bottom: str = "stress_free",
        wall_grading: float = 1.0,
    ) -> LiquidFlow:
        """A plain annulus for analytic checks: one side wall turns, the other is fixed.

        Top stress-free; bottom ``"stress_free"`` (flow independent of z: exact Couette) or
        ``"no_slip"`` (fixed).
        """
        r1 = require_finite_positive("r_inner_m", r_inner_m)
        r2 = require_finite_positive("r_outer_m", r_outer_m)
        if r2 <= r1:
            raise ValueError(f"r_outer_m = {r_outer_m!r} must be larger than r_inner_m = {r1!r}")
        h = require_finite_positive("height_m", height_m)
        rho, eta = _validate_material(density_kg_m3, viscosity_pa_s)
        nr, nz = require_count("n_r", n_r), require_count("n_z", n_z)
        if moving_wall not in ("inner", "outer"):
            raise ValueError(f"moving_wall must be 'inner' or 'outer', got {moving_wall!r}")
        if bottom not in ("stress_free", "no_slip"):
            raise ValueError(f"bottom must be 'stress_free' or 'no_slip', got {bottom!r}")
        g = require_finite_positive("wall_grading", wall_grading)
        if g < 1.0:
            raise ValueError(f"wall_grading must be >= 1, got {wall_grading!r}")
        return cls(annulus_system(r1, r2, h, rho, eta, nr, nz, moving_wall, bottom, g), rho, eta)

    @property
    def n_unknowns(self) -> int:
        """Number of fluid cells (unknowns)."""
        return self.system.n_unknowns

    def steady_angular_velocity_per_speed(self) -> np.ndarray:
        """Steady w / Omega per unknown (dimensionless): sparse solve of L w = b (cached)."""
        if self._steady_w is None:
            s = self.system
            self._steady_w = scipy.sparse.linalg.spsolve(s.stiffness_n_m_s.tocsc(), s.drive_n_m_s)
        return self._steady_w

    def steady_torque_per_speed_n_m_s(self) -> float:
        """Steady torque of the liquid on the cylinder per wall speed, M_f / Omega (N m s)."""
        s = self.system
        w = self.steady_angular_velocity_per_speed()
        return float(s.total_wall_conductance_n_m_s - s.drive_n_m_s @ w)

    def steady_torque_by_part(self) -> dict[str, float]:
        """Steady torque per speed (N m s) by cylinder face: inner_side, outer_side, bottom.

        "bottom" is present only for a wall of finite thickness; the parts sum to the total.
        """
        return self.system.wall_torque_per_speed(self.steady_angular_velocity_per_speed())

    def steady_velocity_field_per_speed(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(r centres m, z centres m, u_theta / Omega in m per rad of shape (n_r, n_z))."""
        s = self.system
        u = np.full(s.fluid.shape, np.nan)
        u[s.fluid] = s.cell_r_m * self.steady_angular_velocity_per_speed()
        return s.r_centres_m, s.z_centres_m, u

    def modal(self) -> ModalLiquid:
        """The eigendecomposed model (computed on first call, then cached)."""
        if self._modal is None:
            if self.n_unknowns > MAX_MODAL_UNKNOWNS:
                raise ValueError(
                    f"grid has {self.n_unknowns} unknowns; the modal model is limited to "
                    f"{MAX_MODAL_UNKNOWNS} (reduce the LiquidGridSpec cell counts)"
                )
            self._modal = ModalLiquid(self.system)
        return self._modal
