"""Contact law of one pair of disks: normal spring-dashpot, Cundall-Strack friction, rolling
resistance and short-range capillary attraction.

Sign conventions (2D, z out of the interface): n points from i to j, t = (-n_y, n_x);
delta = R_i + R_j - r is the overlap; the relative velocity is that of i with respect to j,
evaluated at the contact point (lever arms R - delta/2).
The returned force acts on i (the force on j is its opposite), torques are about each centre.

- Normal: F_n = k delta + gamma_n d(delta)/dt with gamma_n = 2 zeta sqrt(k m_eff) and
  zeta = -ln e / sqrt(pi^2 + ln^2 e), so that an isolated collision has restitution e and
  duration pi / (omega_0 sqrt(1 - zeta^2)), omega_0 = sqrt(k / m_eff). F_n is not clipped at
  zero, as in the analytic spring-dashpot model. Hertz option: F = k delta sqrt(delta /
  delta_ref), delta_ref = f_ref (R_i + R_j), with the same zeta applied to the tangent stiffness
  (Tsuji-like; restitution then only approximate).
- Tangential (Cundall & Strack 1979): a spring xi (m) integrated from the sliding velocity,
  F_t = -k_t xi - gamma_t v_t, capped at mu (F_n+ + F_c); at the cap the spring is reset to
  the value that gives the capped force (as LAMMPS gran/hooke/history), which keeps history.
- Rolling (Ai et al. 2011, Powder Technol. 206:269, model "elastic-plastic spring"): spring on
  the relative rotation, k_r = 2.25 k mu_r^2 R_r^2, capped at mu_r R_r (F_n+ + F_c),
  R_r = R_i R_j / (R_i + R_j).
- Capillary attraction: F_c = c sigma d_ij (d_ij = R_i + R_j) in contact, falling linearly to
  zero at a gap lambda d_ij (see docs/dem.md for the form and its source); the attraction is
  also counted as load in the Coulomb and rolling caps.
- Lubrication (opt-in, off when its coefficient is 0): the squeeze-film force of two spheres
  at a surface gap h = r - d_ij below h_cut = lambda_l d_ij, F = -xi(h) v_n n on i with
  v_n = (v_i - v_j).n, xi = f 6 pi eta a_r^2 / max(h, h_min), a_r = R_i R_j / d_ij and
  h_min = epsilon d_ij (Kim & Karrila 1991, leading term of the normal resistance; lubrication.py,
  docs/dem-lubrication.md). In overlap xi(h_min) acts in addition to the dashpot; it is a
  hydrodynamic force, not a solid load, so it is not counted in the Coulomb and rolling caps.
  With the tangential term, F = -xi_t(h) v_t t on i, v_t the sliding velocity at the gap's
  mid-point (spins included, as for friction), xi_t the leading logarithmic term of the
  shearing resistance (lubrication.tangential_xi); in overlap xi_t(h_min) is added to the
  capped friction, outside the cap.
"""

from __future__ import annotations

import math

from numba import njit

from granular_raft.instrument.rafts.dem.layout import (
    COH_F,
    COH_RANGE,
    G_T_RATIO,
    HERTZ,
    HERTZ_REF,
    K_N,
    K_T_RATIO,
    MU,
    MU_R,
    ZETA_N,
)
from granular_raft.instrument.rafts.dem.lubrication import (
    contact_tangential_xi,
    contact_xi,
    gap_force,
    gap_tangential,
    lubrication_on,
    lubrication_range,
)


def damping_ratio(restitution: float) -> float:
    """Damping ratio zeta of the linear spring-dashpot giving restitution e."""
    if restitution >= 1.0:
        return 0.0
    le = math.log(restitution)
    return -le / math.sqrt(math.pi**2 + le * le)


@njit(cache=True, inline="always")
def contact_coeffs(prm):
    """Contact constants read once per kernel call (kept in registers in the pair loop)."""
    return (prm[K_N], prm[K_T_RATIO], 2.0 * prm[ZETA_N] * math.sqrt(prm[K_N]),
            prm[G_T_RATIO], prm[MU], prm[MU_R], prm[HERTZ], prm[HERTZ_REF], prm[COH_F],
            prm[COH_RANGE], 2.0 * prm[ZETA_N], 1.0 / (prm[K_T_RATIO] * prm[K_N]))


@njit(cache=True, inline="always")
def reach_factor(c, lub):
    """1 + the widest gap (fraction of R_i + R_j) at which a pair feels a force: the
    capillary range when cohesion is on, the lubrication range when lubrication is on."""
    grow = 1.0 + (c[9] if c[8] > 0.0 else 0.0)
    if lubrication_on(lub):
        grow = max(grow, 1.0 + lubrication_range(lub))
    return grow


@njit(cache=True, error_model="numpy", inline="always")
def pair_contact(dx, dy, r2, ri, rj, vrx, vry, wi, wj, inv_m_sum, ht, hr, dt, c, lub=None):
    """Force on i and torques of one pair; returns (fx, fy, ti, tj, ht, hr, overlap, touch).

    dx, dy: centre of j minus centre of i (m); vrx, vry: v_i - v_j (m/s); wi, wj: spins
    (rad/s); inv_m_sum: 1/m_i + 1/m_j (1/kg, 1/m_eff); ht, hr: spring history;
    c: tuple from contact_coeffs; lub: lubrication.lubrication_args (None, the default: off,
    compiled out).
    ``overlap`` is delta (m, 0 when apart).
    """
    kn, ktr, gcoef, gtr, mu, mur, hertz, href, cohf, cohr, two_zeta, inv_kt = c
    rsum = ri + rj
    reach = rsum * (1.0 + cohr) if cohf > 0.0 else rsum
    if r2 >= reach * reach and not lubrication_on(lub):
        return 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, False
    r = math.sqrt(r2)
    inv_r = 1.0 / r
    nx = dx * inv_r
    ny = dy * inv_r
    delta = rsum - r
    fcoh = cohf * rsum
    if delta <= 0.0:
        if lubrication_on(lub):
            # apart, within the lubrication or capillary range (each force cut at its own
            # range, zero beyond both): no spring history
            fa = gap_force(lub, delta, rsum, ri, rj, vrx * nx + vry * ny, cohf, cohr)
            li = ri - 0.5 * delta  # lever arms to the gap's mid-point, l_i + l_j = r
            lj = rj - 0.5 * delta
            fth = gap_tangential(lub, delta, rsum, ri, rj,
                                 -vrx * ny + vry * nx + wi * li + wj * lj)
            return (fa * nx - fth * ny, fa * ny + fth * nx, li * fth, lj * fth, 0.0, 0.0, 0.0,
                    False)
        # within the capillary range but apart: attraction only, no spring history
        fa = fcoh + delta * (cohf / cohr)  # = F_c (1 - gap / (lambda d_ij)), no division
        return fa * nx, fa * ny, 0.0, 0.0, 0.0, 0.0, 0.0, False
    smeff = 1.0 / math.sqrt(inv_m_sum)
    if hertz > 0.0:
        root = math.sqrt(delta / (href * rsum))
        k_sec = kn * root
        gn = two_zeta * math.sqrt(1.5 * k_sec) * smeff
        inv_kt = inv_kt / root
    else:
        k_sec = kn
        gn = gcoef * smeff
    kt = ktr * k_sec
    vn = vrx * nx + vry * ny
    fn = k_sec * delta + gn * vn
    load = (fn if fn > 0.0 else 0.0) + fcoh
    li = ri - 0.5 * delta  # lever arms to the contact point: l_i + l_j = r exactly, so
    lj = rj - 0.5 * delta  # contact forces conserve angular momentum about the axis
    vt = -vrx * ny + vry * nx + wi * li + wj * lj
    gt = gtr * gn
    xt = ht + vt * dt
    ft = -kt * xt - gt * vt
    fmax = mu * load
    # Coulomb cap without a branch (sticking and sliding alternate unpredictably)
    ftc = min(max(ft, -fmax), fmax)
    xt = xt if ftc == ft else -(ftc + gt * vt) * inv_kt
    ft = ftc
    mr = 0.0
    xr = 0.0
    if mur > 0.0:
        rr = ri * rj / rsum
        kr = 2.25 * mur * mur * k_sec * rr * rr
        xr = hr + (wi - wj) * dt
        mr = -kr * xr
        mmax = mur * rr * load
        if abs(mr) > mmax:
            mr = mmax if mr > 0.0 else -mmax
            xr = -mr / kr
    fnet = fn - fcoh
    fts = ft  # friction plus, with the tangential lubrication term, the film's shear
    if lubrication_on(lub):
        fnet += contact_xi(lub, ri, rj, rsum) * vn
        fts = ft - contact_tangential_xi(lub, ri, rj, rsum) * vt
    fx = -fnet * nx - fts * ny
    fy = -fnet * ny + fts * nx
    return fx, fy, li * fts + mr, lj * fts - mr, xt, xr, delta, True


@njit(cache=True, error_model="numpy")
def pair_energy(r2, ri, rj, ht, c):
    """Stored energy of one pair (J): normal spring, tangential spring, capillary well
    (lubrication stores none: it only dissipates)."""
    kn, ktr, gcoef, gtr, mu, mur, hertz, href, cohf, cohr, two_zeta, inv_kt = c
    rsum = ri + rj
    r = math.sqrt(r2)
    delta = rsum - r
    e = 0.0
    if cohf > 0.0 and delta > -cohr * rsum:
        fc = cohf * rsum
        lam = cohr * rsum
        if delta <= 0.0:
            e -= 0.5 * fc * lam * (1.0 + delta / lam) ** 2
        else:
            e -= 0.5 * fc * lam + fc * delta
    if delta > 0.0:
        if hertz > 0.0:
            e += 0.4 * kn * delta**2.5 / math.sqrt(href * rsum)
            kt = ktr * kn * math.sqrt(delta / (href * rsum))
        else:
            e += 0.5 * kn * delta * delta
            kt = ktr * kn
        e += 0.5 * kt * ht * ht
    return e
