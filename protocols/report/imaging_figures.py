"""The paper's imaging figures from a run's acquisitions (matplotlib, Agg).

- fig. 2b: v(s) = v_theta / v_M against s = (r - R)/e per torque, with the fitted profile of
  the paper (analv2) and the linear one; PIV (filled circles) and, where the beads were
  tracked, per-grain tracking (open squares, over the same v_M);
- fig. 4a: T(s), the velocity fluctuations (noise floor of the pairs at rest subtracted), PIV
  and per-grain tracking alike;
- fig. 4b: T^(1/2) against I_c = gamma_l t_c, with the paper's crossover I_c* = 2e-4 and the
  slope 1/(2 beta - 1), beta = 1.25;
- fig. 4c: delta/e from the fit against tau/sigma, with the paper's tau/sigma = 5.7e-2;
- fig. 4d, 4e: the PDFs of the elementary rates at s = 0.1 and 0.5, as gamma_i / gamma_l and
  scaled by gamma_l^(3/4).

Units and factors sit in the labels; error bars are the statistical errors (bootstrap over
pairs for T, Poisson for the PDFs, the fits' standard errors for delta).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from granular_raft.protocols.report.figures import plain, plain_log, plt, save, si_scale

if TYPE_CHECKING:
    from matplotlib.figure import Figure

    from granular_raft.protocols.report.imaging import ImagedStep, ImagingView

PAPER_I_C_STAR = 2e-4
PAPER_BETA, PAPER_BETA_ERR = 1.25, 0.05
PAPER_TAU_OVER_SIGMA_S05 = 5.7e-2
CONSTITUTIVE_NOTE = "constitutive raft: no fluctuations by construction"


def _colours(n: int) -> list[tuple[float, float, float, float]]:
    cmap = plt.get_cmap("viridis")
    return [cmap(x) for x in np.linspace(0.05, 0.85, max(n, 1))]


def _torque_label(step: ImagedStep, sigma: float) -> str:
    factor, unit = si_scale(step.torque_n_m, "N·m")
    return (f"M = {step.torque_n_m * factor:.3g} {unit}, "
            rf"$\tau/\sigma$ = {step.stress_n_m / sigma:.3g}")


def _title(fig: Figure, view: ImagingView, what: str) -> None:
    note = f" ({CONSTITUTIVE_NOTE})" if view.constitutive else ""
    fig.suptitle(f"{what}\n{view.label}, scene {view.scene or '?'}{note}", fontsize=8)


PIV_LABEL = "PIV"
PTV_LABEL = "per-grain tracking"


def _tracked(view: ImagingView) -> bool:
    return any(step.ptv is not None for step in view.steps)


def fig2b(view: ImagingView) -> Figure:
    """v(s) per torque with the analv2 fits and the linear profile 1 - s; PIV and, where the
    beads were tracked, per-grain tracking (both over PIV's v_M)."""
    fig, ax = plt.subplots(figsize=(6.0, 4.2), layout="constrained")
    grid = np.linspace(0.0, 1.0, 201)
    for colour, step in zip(_colours(len(view.steps)), view.steps, strict=True):
        st = step.reduced.steady
        ax.errorbar(st.s, st.v, yerr=st.v_err, fmt="o", ms=4, color=colour, capsize=2,
                    label=_torque_label(step, view.sigma_n_m))
        beads, v_m = step.ptv, st.wall.v_m_s
        if beads is not None and v_m:
            ax.errorbar(beads.s, beads.v_theta_m_s / v_m, yerr=beads.v_theta_se_m_s / abs(v_m),
                        fmt="s", ms=3.5, mfc="none", mew=0.8, color=colour, capsize=1.5)
        fit = step.reduced.fit
        if fit is not None:
            ax.plot(grid, fit(grid), "-", lw=1, color=colour,
                    label=rf"  analv2 fit: $\delta/e$ = {fit.delta_over_e:.2g}, A = {fit.a:.2g}")
    ax.plot(grid, 1.0 - grid, "k:", lw=1, label="linear profile 1 - s")
    if _tracked(view):
        ax.plot([], [], "o", ms=4, color="grey", label=PIV_LABEL)
        ax.plot([], [], "s", ms=3.5, mfc="none", color="grey", label=PTV_LABEL)
    ax.set_xlabel(r"s = (r - R)/e")
    ax.set_ylabel(r"v = $v_\theta / v_M$")
    ax.set_xlim(0, 1)
    ax.set_ylim(bottom=min(0.0, ax.get_ylim()[0]))
    ax.legend(fontsize=6.5, loc="upper right")
    plain(ax)
    _title(fig, view, "Fig. 2b, velocity profiles")
    return fig


def _t_scale(view: ImagingView) -> tuple[float, str]:
    raws = [step.reduced.raw_t_m2_s2 for step in view.steps]
    raws += [step.ptv.raw_m2_s2 for step in view.steps if step.ptv is not None]
    top = max((float(np.nanmax(np.abs(raw))) for raw in raws if np.isfinite(raw).any()),
              default=0.0)
    return (1e6, "mm²/s²") if top > 1e-6 else (1e12, "µm²/s²")


def _floor_drawn(noise: np.ndarray) -> bool:
    return bool(np.isfinite(noise).any() and np.nanmax(noise) > 0)


def fig4a(view: ImagingView) -> Figure:
    """T(s) with the bootstrap errors; the subtracted noise floor dashed; where the beads
    were tracked, the per-grain T(s) beside (open squares, its floor dash-dotted)."""
    fig, ax = plt.subplots(figsize=(6.0, 4.2), layout="constrained")
    factor, unit = _t_scale(view)
    bead_floor = False
    for colour, step in zip(_colours(len(view.steps)), view.steps, strict=True):
        red = step.reduced
        err = step.errors.t_err_m2_s2[-1] if step.errors is not None else None
        ax.errorbar(red.s, red.t_m2_s2 * factor, yerr=None if err is None else err * factor,
                    fmt="o-", ms=4, lw=0.8, color=colour, capsize=2,
                    label=_torque_label(step, view.sigma_n_m))
        if _floor_drawn(red.noise_m2_s2):
            ax.plot(red.s, red.noise_m2_s2 * factor, "--", lw=0.8, color=colour)
        beads = step.ptv
        if beads is not None:
            ax.plot(beads.s, beads.t_m2_s2 * factor, "s:", ms=3.5, mfc="none", mew=0.8,
                    lw=0.8, color=colour)
            if _floor_drawn(beads.noise_m2_s2):
                ax.plot(beads.s, beads.noise_m2_s2 * factor, "-.", lw=0.8, color=colour)
                bead_floor = True
    ax.axhline(0.0, color="k", lw=0.6)
    ax.plot([], [], "k--", lw=0.8, label="PIV noise floor subtracted (pairs at rest)")
    if _tracked(view):
        ax.plot([], [], "o-", ms=4, lw=0.8, color="grey", label=PIV_LABEL)
        ax.plot([], [], "s:", ms=3.5, mfc="none", lw=0.8, color="grey", label=PTV_LABEL)
        if bead_floor:
            ax.plot([], [], "k-.", lw=0.8,
                    label="tracking noise floor subtracted (pairs at rest)")
    ax.set_xlabel(r"s = (r - R)/e")
    ax.set_ylabel(rf"T = $\langle V_\theta^2\rangle - v_\theta^2$ ({unit})")
    ax.set_xlim(0, 1)
    ax.legend(fontsize=6.5)
    plain(ax)
    _title(fig, view, "Fig. 4a, velocity fluctuations")
    return fig


def bead_points(step: ImagedStep, t_c_s: float) -> tuple[np.ndarray, np.ndarray]:
    """(I_c, T) of a step's tracked beads (exponent.bead_inertial_points); empty without."""
    from granular_raft.protocols.analysis.imaging.exponent import bead_inertial_points

    if step.ptv is None or not step.acquisition.tracks:
        return np.zeros(0), np.zeros(0)
    geometry = step.acquisition.tracks[0].geometry
    return bead_inertial_points(step.ptv, geometry.moving_wall_radius_m, geometry.gap_m, t_c_s)


def fig4b(view: ImagingView) -> Figure:
    """T^(1/2) against I_c (log-log): measured (noise subtracted, where T > 0) and raw."""
    fig, ax = plt.subplots(figsize=(6.0, 4.2), layout="constrained")
    xs, ys = [], []
    for colour, step in zip(_colours(len(view.steps)), view.steps, strict=True):
        red = step.reduced
        i_c = red.inertial_number
        good = np.isfinite(i_c) & (i_c > 0) & np.isfinite(red.t_m2_s2) & (red.t_m2_s2 > 0)
        raw = np.isfinite(i_c) & (i_c > 0) & np.isfinite(red.raw_t_m2_s2) & \
            (red.raw_t_m2_s2 > 0)
        ax.plot(i_c[good], np.sqrt(red.t_m2_s2[good]) * 1e6, "o", ms=4, color=colour,
                label=_torque_label(step, view.sigma_n_m))
        ax.plot(i_c[raw], np.sqrt(red.raw_t_m2_s2[raw]) * 1e6, "o", ms=5, mfc="none",
                color=colour, alpha=0.6)
        xs += list(i_c[raw])
        ys += list(np.sqrt(red.raw_t_m2_s2[raw]) * 1e6)
        bead_i_c, bead_t = bead_points(step, view.t_c_s)
        ax.plot(bead_i_c, np.sqrt(bead_t) * 1e6, "s", ms=3.5, mfc="none", mew=0.8,
                color=colour)
    ax.plot([], [], "o", mfc="none", color="grey", label="before the noise floor is subtracted")
    if _tracked(view):
        ax.plot([], [], "s", ms=3.5, mfc="none", color="grey",
                label=PTV_LABEL + r": $I_c$ from its own $v_\theta(s)$")
    ax.axvline(PAPER_I_C_STAR, color="k", ls=":", lw=1,
               label=r"paper: $I_c^*$ = 2 $\times 10^{-4}$")
    if xs:
        x_lo, x_hi = min(min(xs), PAPER_I_C_STAR) / 1.5, max(max(xs), PAPER_I_C_STAR) * 1.5
        anchor_x = math.exp(float(np.mean(np.log(xs))))
        anchor_y = math.exp(float(np.mean(np.log(ys))))
        grid = np.geomspace(x_lo, x_hi, 20)
        for beta, style in ((PAPER_BETA, "-"), (PAPER_BETA - PAPER_BETA_ERR, ":"),
                            (PAPER_BETA + PAPER_BETA_ERR, ":")):
            slope = 1.0 / (2.0 * beta - 1.0)
            ax.plot(grid, anchor_y * (grid / anchor_x) ** slope, style, color="tab:red", lw=0.8)
        ax.plot([], [], "-", color="tab:red", lw=0.8,
                label=rf"paper: slope 1/(2$\beta$ - 1), $\beta$ = {PAPER_BETA} ± "
                      f"{PAPER_BETA_ERR} (line placed at the data)")
    ax.set_xscale("log")
    ax.set_yscale("log")
    plain_log(ax.xaxis)
    ax.set_xlabel(r"$I_c = \dot\gamma_l\, t_c$")
    plain_log(ax.yaxis)
    ax.set_ylabel(r"$T^{1/2}$ (µm/s)")
    ax.legend(fontsize=6.5)
    _title(fig, view, "Fig. 4b, fluctuations against the inertial number")
    return fig


def fig4c(view: ImagingView) -> Figure:
    """delta/e of the analv2 fit against tau/sigma."""
    fig, ax = plt.subplots(figsize=(6.0, 4.2), layout="constrained")
    tau = np.array([s.stress_n_m / view.sigma_n_m for s in view.steps])
    delta = np.array([s.reduced.delta_over_e for s in view.steps])
    err = np.array([s.reduced.fit.delta_over_e_err if s.reduced.fit else np.nan
                    for s in view.steps])
    ax.errorbar(tau, delta, yerr=err, fmt="D", ms=5, capsize=3, color="tab:blue",
                label=r"$\delta/e$ fitted (analv2, free scale)")
    ax.axvline(PAPER_TAU_OVER_SIGMA_S05, color="k", ls=":", lw=1,
               label=r"paper: $\tau/\sigma$ = 5.7 $\times 10^{-2}$ keeps $I_c > I_c^*$ at s = 0.5")
    ax.plot([], [], " ", label=r"paper: $(2\kappa_0\eta_0)^{1/2}$ = 12.6 $\times 10^{-2}$, "
                               r"$(\epsilon_0\eta_0)^{1/2}/\sigma$ = 0.056")
    ax.set_xlabel(r"$\tau/\sigma$")
    ax.set_ylabel(r"$\delta/e$")
    ax.set_ylim(bottom=0)
    ax.legend(fontsize=6.5)
    plain(ax)
    _title(fig, view, r"Fig. 4c, $\delta(\tau)$")
    return fig


def _pdf_panels(view: ImagingView, scaled: bool) -> Figure:
    fig, axes = plt.subplots(1, 2, figsize=(8.5, 3.8), layout="constrained", sharey=True)
    for ax, s in zip(axes, (0.1, 0.5), strict=True):
        drawn = False
        for colour, step in zip(_colours(len(view.steps)), view.steps, strict=True):
            pdfs = step.reduced.scaled_pdfs if scaled else step.reduced.pdfs
            pdf = pdfs.get(s)
            if pdf is None:
                continue
            keep = pdf.pdf > 0
            factor, unit = si_scale(step.torque_n_m, "N·m")
            ax.errorbar(pdf.centres[keep], pdf.pdf[keep], yerr=pdf.pdf_err[keep], fmt="o-",
                        ms=3, lw=0.7, color=colour, capsize=1.5,
                        label=f"M = {factor * step.torque_n_m:.3g} {unit}, negative: "
                              f"{pdf.fraction_negative:.2g}")
            drawn = True
            where = pdf.s
        ax.axvline(0.0, color="k", lw=0.6)
        ax.set_yscale("log")
        ax.set_xlabel(r"$\dot\gamma_i\, t_c / (\dot\gamma_l\, t_c)^{3/4}$" if scaled
                      else r"$\dot\gamma_i / \dot\gamma_l$")
        title = f"s = {s:g}"
        if drawn:
            title += f" (interval at s = {where:.2f})"
            ax.legend(fontsize=6)
        ax.set_title(title, fontsize=8)
    axes[0].set_ylabel("PDF")
    return fig


def fig4d(view: ImagingView) -> Figure:
    fig = _pdf_panels(view, scaled=False)
    _title(fig, view, "Fig. 4d, PDFs of elementary strains (paper: narrow and positive at "
                      "s = 0.1, wide with negative values at 0.5)")
    return fig


def fig4e(view: ImagingView) -> Figure:
    fig = _pdf_panels(view, scaled=True)
    _title(fig, view, r"Fig. 4e, PDFs scaled by $\dot\gamma_l^{3/4}$ (paper: they collapse)")
    return fig


FIGURES = (("fig2b_velocity_profiles", fig2b), ("fig4a_fluctuations", fig4a),
           ("fig4b_fluctuations_vs_inertial_number", fig4b), ("fig4c_delta_vs_stress", fig4c),
           ("fig4d_strain_pdfs", fig4d), ("fig4e_strain_pdfs_scaled", fig4e))


def draw_imaging(view: ImagingView, folder: Path, suffix: str = "") -> list[Path]:
    """The six figures (PNG and PDF); the paths written."""
    folder.mkdir(parents=True, exist_ok=True)
    written: list[Path] = []
    for stem, make in FIGURES:
        written += save(make(view), folder, f"{stem}{suffix}")
    return written
