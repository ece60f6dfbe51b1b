"""The report of a run's camera acquisitions: the paper's fig. 2b and 4a-e, and summary lines.

Every step group with acquisitions (an ``acquire`` step, protocols/storage/frames.py) is
reduced from its stored PIV fields (protocols/analysis/imaging/series.py): per torque step
v(s) with the fit of the paper's profile, T(s) with the noise floor of the pairs at rest,
gamma_l and I_c on the same bins, the strain PDFs at s = 0.1 and 0.5, and the bootstrap errors
of T and of the PDFs against the number of pairs. Where the acquisitions hold tracked beads
(``tracking``, protocols/analysis/imaging/ptv.py), v_theta(s) and T(s) are also reduced bead
by bead, on bins of s two bead diameters wide, the tracking noise of the pairs at rest
subtracted: beside PIV, not instead of it (PIV's windows cannot resolve a profile localised
over a few grains at the moving wall; the beads can). The stress tau of each step is the
run's reduction (M - M_f)/(4 pi R^2) where the run has one (a blank), else M/(4 pi R^2)
(said so). The figures are drawn by report/imaging_figures.py.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import h5py
import numpy as np

from granular_raft.protocols.analysis.imaging.exponent import (
    FluctuationExponent,
    fluctuation_exponent,
)
from granular_raft.protocols.analysis.imaging.ptv import (
    BEAD_DIAMETER_M,
    BeadProfile,
    BeadTracks,
    bead_noise_variance,
    bead_profile,
)
from granular_raft.protocols.analysis.imaging.series import (
    BootstrapErrors,
    ReducedPoint,
    bootstrap_errors,
    reduce_point,
)
from granular_raft.protocols.analysis.rheology.reduction import RunAnalysis
from granular_raft.protocols.measure.scene_info import DEFAULT_RADIUS_M
from granular_raft.protocols.report import imaging_figures as draw
from granular_raft.protocols.report.overview import scene_info
from granular_raft.protocols.storage.contents import stored_steps
from granular_raft.protocols.storage.frames import StoredAcquisition, acquisitions, imaging_steps

T_C_S = 0.6986e-3
"""t_c = d sqrt(rho d / sigma) of the paper's raft (docs/reference.md), when the run has none."""
SIGMA_N_M = 5.9e-3
"""sigma = chi cos(zeta) of the paper (docs/reference.md), when the run has none."""
BOOTSTRAP_DRAWS = 100
PAPER = {"I_c_star": 2e-4, "beta": 1.25, "beta_err": 0.05, "tau_over_sigma_s05": 5.7e-2,
         "kappa": 12.6e-2, "eps": 3.3e-4, "eps_over_sigma": 0.056}
"""The paper's numbers for these figures (docs/reference.md): crossover I_c*, the exponent beta
of T^(1/2) ~ I_c^(1/(2 beta - 1)), the stress above which I_c > I_c* at s = 0.5, and the
fitted (2 kappa_0 eta_0)^(1/2), (eps_0 eta_0)^(1/2) (units as printed) of delta(tau)."""
BEAD_BIN_DIAMETERS = 2.0
"""Width of the tracking's bins of s in bead diameters (16 bins across the paper's 4.5 mm)."""


@dataclass
class ImagedStep:
    """One filmed torque step, reduced."""

    acquisition: StoredAcquisition
    torque_n_m: float
    omega_rad_s: float
    stress_n_m: float
    reduced: ReducedPoint
    errors: BootstrapErrors | None
    ptv: BeadProfile | None = None
    """v_theta(s), T(s) bead by bead (None: no tracked beads)."""
    beads_per_pair: float = math.nan
    """Beads tracked per pair (mean over the pairs)."""


@dataclass
class ImagingView:
    """Every filmed step of one acquire step, with what the figures need to say."""

    path: str
    label: str
    stem: str
    scene: str
    constitutive: bool
    t_c_s: float
    sigma_n_m: float
    stress_from_blank: bool
    steps: list[ImagedStep] = field(default_factory=list)
    rest: StoredAcquisition | None = None
    ptv_noise_m2: float | None = None
    """Tracking noise of the pairs at rest (m^2 of displacement; 0 without them; None: no
    step has tracked beads)."""
    notes: list[str] = field(default_factory=list)


def _stresses(analysis: RunAnalysis | None, sample: str) -> dict[int, float]:
    if analysis is None:
        return {}
    for curve in analysis.curves:
        if curve.sample == sample:
            return {int(i): float(tau) for i, tau in zip(curve.index, curve.stress_n_m,
                                                         strict=True)}
    return {}


def bead_edges(tracks: Sequence[BeadTracks]) -> np.ndarray:
    """Bins of s for the tracked beads: BEAD_BIN_DIAMETERS bead diameters wide, 0 to 1."""
    gap = tracks[0].geometry.gap_m
    n = max(4, int(round(gap / (BEAD_BIN_DIAMETERS * BEAD_DIAMETER_M))))
    return np.linspace(0.0, 1.0, n + 1)


def _bead_noise(view: ImagingView, found: Sequence[StoredAcquisition]) -> float:
    """The tracking noise floor (m^2) of the tracked pairs at rest; 0, said so, without."""
    rests = [acq for acq in found if acq.static and acq.tracks]
    if not rests:
        view.notes.append("no tracked pairs of the raft at rest: the per-grain T(s) includes "
                          "the tracking noise (floor 0)")
        return 0.0
    try:
        return bead_noise_variance(rests[0].tracks)
    except ValueError as exc:
        view.notes.append(f"no tracking noise floor from the pairs at rest ({exc}): the "
                          "per-grain T(s) includes the tracking noise (floor 0)")
        return 0.0


def _bead_step(step: ImagedStep, view: ImagingView) -> None:
    """Reduce the step's tracked beads into ``step.ptv`` (a note if that fails)."""
    tracks = step.acquisition.tracks
    try:
        step.ptv = bead_profile(tracks, bead_edges(tracks), noise_m2=view.ptv_noise_m2 or 0.0)
    except ValueError as exc:
        view.notes.append(f"point {step.acquisition.point}: no per-grain profile ({exc})")
        return
    step.beads_per_pair = float(np.mean([t.col.size for t in tracks]))


def imaging_view(file: h5py.File, path: str, analysis: RunAnalysis | None,
                 seed: int = 0) -> ImagingView:
    """Reduce the acquisitions of the step group at ``path``."""
    known = {step.path: step for step in stored_steps(file)}
    stored = known.get(path)
    label = stored.label if stored else path.strip("/")
    text = stored.scene_yaml if stored else ""
    info = scene_info(text)
    sample = stored.sample if stored else ""
    t_c = analysis.config.t_c_s if analysis is not None else T_C_S
    sigma = analysis.config.sigma_n_m if analysis is not None else SIGMA_N_M
    radius = info.radius_m if info is not None else DEFAULT_RADIUS_M
    taus = _stresses(analysis, sample)
    view = ImagingView(path=path, label=label, stem=stored.stem if stored else "imaging",
                       scene=stored.scene if stored else "", t_c_s=t_c, sigma_n_m=sigma,
                       constitutive=info is not None and info.raft_model == "bingham",
                       stress_from_blank=bool(taus))
    found = acquisitions(file[path])
    rests = [acq for acq in found if acq.static and acq.fields]
    view.rest = rests[0] if rests else None
    statics = view.rest.fields if view.rest is not None else None
    if statics is None:
        view.notes.append("no pairs of the raft at rest: T(s) includes the PIV noise")
    for acq in found:
        if acq.static or not acq.fields:
            continue
        omega = float(acq.attrs.get("omega_rad_s", math.nan))
        torque = float(acq.attrs.get("setpoint", math.nan))
        tau = taus.get(acq.point, torque / (4 * math.pi * radius**2))
        reduced = reduce_point(acq.fields, omega, t_c, statics)
        errors = bootstrap_errors(acq.fields, reduced, statics, BOOTSTRAP_DRAWS, seed)
        view.steps.append(ImagedStep(acq, torque, omega, tau, reduced, errors))
    if any(step.acquisition.tracks for step in view.steps):
        view.ptv_noise_m2 = _bead_noise(view, found)
        for step in view.steps:
            if step.acquisition.tracks:
                _bead_step(step, view)
    return view


# -- summary --------------------------------------------------------------------------------


def _f(value: float, spec: str = ".3g") -> str:
    return "-" if value is None or not math.isfinite(value) else format(value, spec)


def _pm(value: float, error: float, spec: str = ".3g") -> str:
    if value is None or not math.isfinite(value):
        return "-"
    return f"{value:{spec}} ± {_f(error, '.2g')}"


def constitutive_caption(view: ImagingView) -> str:
    """What the fluctuations and the strain PDFs mean on this raft."""
    if view.constitutive:
        return ("On a constitutive (Bingham) raft the fluctuations are absent by construction: "
                "the camera films a synthetic texture advected by the raft's mean velocity "
                "field omega(r) (docs/camera.md), so T(s) is zero within its statistical error "
                "once the PIV noise of the pairs at rest is subtracted, and the strain PDFs are "
                "the PIV noise around gamma_i/gamma_l = 1 (no negative rates from the raft "
                "itself). The raw T (open symbols of fig. 4b) grows with I_c only because a "
                "PIV noise constant in pixels is divided by a pair interval that shrinks as "
                "1/Omega. These figures check the acquisition and the analysis, not the "
                "paper's physics.")
    return ("The raft's fluctuations are measured from the pairs (PIV noise of the pairs at "
            "rest subtracted where there are any).")


def _table(view: ImagingView) -> list[str]:
    lines = ["| point | M (N·m) | Omega (rad/s) | tau/sigma | pairs | interval (ms) | wall (px) "
             "| v_M/(R Omega) | delta/e | A | s* | T(0.1) (m²/s²) | T(0.5) (m²/s²) "
             "| I_c(0.1) | I_c(0.5) | negative at 0.1 | negative at 0.5 |",
             "|" + "---|" * 17]
    for step in view.steps:
        red, attrs = step.reduced, step.acquisition.attrs
        radius = float(attrs.get("radius_m", DEFAULT_RADIUS_M))
        slip_free = red.steady.wall.v_m_s / (radius * step.omega_rad_s) \
            if step.omega_rad_s else math.nan
        fit = red.fit
        t_err = {s: math.nan for s in (0.1, 0.5)}
        if step.errors is not None:
            for s in t_err:
                t_err[s] = red.value_at(step.errors.t_err_m2_s2[-1], s)
        negative = []
        for s in (0.1, 0.5):
            pdf = red.pdfs.get(s)
            negative.append("-" if pdf is None else
                            _pm(pdf.fraction_negative, pdf.fraction_negative_err, ".2g"))
        s_star = red.steady.shear.s_star
        lines.append(
            f"| {step.acquisition.point} | {step.torque_n_m:.4g} | {step.omega_rad_s:.4g} "
            f"| {step.stress_n_m / view.sigma_n_m:.4g} | {red.n_pairs} "
            f"| {1e3 * float(attrs.get('pair_interval_s', math.nan)):.3g} "
            f"| {_f(float(attrs.get('expected_wall_px', math.nan)), '.2f')} "
            f"| {_f(slip_free, '.4f')} "
            f"| {_pm(fit.delta_over_e, fit.delta_over_e_err) if fit else '-'} "
            f"| {_pm(fit.a, fit.a_err) if fit else '-'} "
            f"| {'-' if s_star is None else f'{s_star:.3f}'} "
            f"| {_pm(red.value_at(red.t_m2_s2, 0.1), t_err[0.1])} "
            f"| {_pm(red.value_at(red.t_m2_s2, 0.5), t_err[0.5])} "
            f"| {_f(red.value_at(red.inertial_number, 0.1))} "
            f"| {_f(red.value_at(red.inertial_number, 0.5))} | {negative[0]} | {negative[1]} |")
    return lines


def bead_value_at(profile: BeadProfile, values: np.ndarray, s: float) -> float:
    """``values`` (on the profile's bins) at the bin nearest s (NaN if none is finite)."""
    ok = np.isfinite(profile.s) & np.isfinite(values)
    if not ok.any():
        return math.nan
    k = np.flatnonzero(ok)[np.argmin(np.abs(profile.s[ok] - s))]
    return float(values[k])


def _bead_row(step: ImagedStep, prof: BeadProfile) -> str:
    radius = float(step.acquisition.attrs.get("radius_m", DEFAULT_RADIUS_M))
    wall = radius * step.omega_rad_s
    v_m = step.reduced.steady.wall.v_m_s
    have = np.flatnonzero(np.isfinite(prof.s) & np.isfinite(prof.v_theta_m_s))
    s_1, v_1, se_1 = ((float(prof.s[have[0]]), float(prof.v_theta_m_s[have[0]]),
                       float(prof.v_theta_se_m_s[have[0]])) if have.size
                      else (math.nan, math.nan, math.nan))
    floor = float(prof.noise_m2_s2[0]) if prof.noise_m2_s2.size else math.nan
    return (f"| {step.acquisition.point} | {len(step.acquisition.tracks)} "
            f"| {_f(step.beads_per_pair, '.0f')} | {_f(s_1, '.3f')} "
            f"| {_pm(v_1 / wall, se_1 / abs(wall), '.4f') if wall else '-'} "
            f"| {_f(v_1 / v_m, '.4f') if v_m else '-'} "
            f"| {_f(bead_value_at(prof, prof.t_m2_s2, 0.1))} "
            f"| {_f(bead_value_at(prof, prof.t_m2_s2, 0.5))} | {_f(floor)} |")


def _bead_table(view: ImagingView) -> list[str]:
    """The per-grain tracking's table (none if no step has tracked beads)."""
    tracked: list[tuple[ImagedStep, BeadProfile]] = [
        (step, step.ptv) for step in view.steps if step.ptv is not None]
    if not tracked:
        return []
    noise = view.ptv_noise_m2 or 0.0
    first, prof = tracked[0]
    pixel = first.acquisition.tracks[0].geometry.pixel_size_m
    floor = (f"the tracking noise of the pairs at rest subtracted ({math.sqrt(noise) / pixel:.3g}"
             " px rms per displacement)" if noise > 0 else "no noise floor subtracted")
    lines = ["", "Per-grain tracking of the same pairs (each bead located in the first frame "
             "and its image matched in the second, the search starting from the pair's PIV "
             "motion; docs/imaging.md, 'Per-grain tracking'), beside PIV: "
             f"{prof.counts.size} bins of s, {BEAD_BIN_DIAMETERS:g} bead diameters wide; v_1 "
             "is v_theta in the bin next to the moving wall (at s_1, ± its standard error), "
             f"T at the bins nearest s = 0.1 and 0.5, {floor}:", "",
             "| point | pairs | beads tracked per pair | s_1 | v_1/(R Omega) | v_1/v_M (PIV v_M) "
             "| T(0.1) (m²/s²) | T(0.5) (m²/s²) | floor (m²/s²) |",
             "|" + "---|" * 9]
    lines += [_bead_row(step, prof) for step, prof in tracked]
    return lines


def _error_table(view: ImagingView) -> list[str]:
    lines = ["| point | pairs m | std T(0.1) (m²/s²) | std T(0.5) (m²/s²) "
             "| PDF rel. error at 0.1 | PDF rel. error at 0.5 |", "|---|---|---|---|---|---|"]
    slopes = []
    for step in view.steps:
        err = step.errors
        if err is None:
            continue
        red = step.reduced
        pdf_cols = {s: k for k, s in enumerate(err.pdf_s)}
        for row, m in enumerate(err.n_pairs):
            cells = [_f(red.value_at(err.t_err_m2_s2[row], s), ".2g") for s in (0.1, 0.5)]
            cells += [_f(err.pdf_rel_err[row, pdf_cols[s]], ".2f") if s in pdf_cols else "-"
                      for s in (0.1, 0.5)]
            lines.append(f"| {step.acquisition.point} | {int(m)} | " + " | ".join(cells) + " |")
        k = int(np.argmin(np.abs(red.s - 0.5))) if np.isfinite(red.s).any() else 0
        slopes.append(err.slope(err.t_err_m2_s2[:, k]))
        slopes += [err.slope(err.pdf_rel_err[:, c]) for c in range(len(err.pdf_s))]
    finite = [s for s in slopes if math.isfinite(s)]
    if finite:
        lines += ["", f"Fitted d log(error)/d log(m) over all rows: {np.median(finite):.2f} "
                  f"(median; {min(finite):.2f} to {max(finite):.2f}); independent pairs give "
                  "-0.5, so the error for N pairs is about the one for m pairs times "
                  "(m/N)^(1/2)."]
    return lines


def _exponent_text(label: str, fit: FluctuationExponent | None) -> str:
    if fit is None:
        return f"{label}: too few points above the floor for a slope"
    return (f"{label}: beta = {fit.beta:.3f} ± {fit.beta_se:.2g} (slope {fit.slope:.3f} ± "
            f"{fit.slope_se:.2g}, {fit.n_points} points, I_c {fit.i_c_min:.2g} to "
            f"{fit.i_c_max:.2g})")


def exponent_lines(view: ImagingView) -> list[str]:
    """The fit of T^(1/2) ~ I_c^(1/(2 beta - 1)) over every filmed bin of every torque, from
    PIV and (with tracked beads) from the beads (exponent.fluctuation_exponent)."""
    if not view.steps:
        return []
    piv_i = np.concatenate([s.reduced.inertial_number for s in view.steps])
    piv_t = np.concatenate([s.reduced.t_m2_s2 for s in view.steps])
    parts = [_exponent_text("PIV", fluctuation_exponent(piv_i, piv_t))]
    beads = [draw.bead_points(s, view.t_c_s) for s in view.steps if s.ptv is not None]
    if beads:
        fit = fluctuation_exponent(np.concatenate([b[0] for b in beads]),
                                   np.concatenate([b[1] for b in beads]))
        parts.append(_exponent_text("per-grain tracking (I_c from its own profile)", fit))
    return ["", "T^(1/2) against I_c (fig. 4b), fitted over every bin of every torque where T "
            "is above its floor: " + "; ".join(parts) + f". Paper: beta = {PAPER['beta']} ± "
            f"{PAPER['beta_err']} above I_c* = {PAPER['I_c_star']:g}. The errors take the bins "
            "as independent (they share the pairs): a lower bound."]


def imaging_markdown(view: ImagingView, figures: list[Path]) -> str:
    """The summary.md section of one acquire step."""
    draws = view.steps[0].errors.n_draws if view.steps and view.steps[0].errors else 0
    tau_note = ("tau = (M - M_f)/(4 pi R^2) from the run's reduction (blank subtracted)"
                if view.stress_from_blank else
                "tau = M/(4 pi R^2): the run has no blank, so M_f is not subtracted (tau is "
                "overestimated by M_f/(4 pi R^2))")
    lines = ["", f"## Imaging: {view.label} (fig. 2b, 4a-e)", ""]
    lines += [f"![{path.stem}]({path.name})" for path in figures if path.suffix == ".png"]
    rest = view.rest
    lines += ["", constitutive_caption(view), "",
              f"Scene {view.scene or '?'}; t_c = {view.t_c_s:.4g} s, sigma = "
              f"{view.sigma_n_m:.3g} N/m; {tau_note}. Pairs at rest (noise floor): "
              f"{rest.attrs.get('n_pairs', 0) if rest else 0}. v_M: a parabola through the "
              "first three bins (docs/imaging.md); delta/e and A: the paper's profile (analv2) "
              "fitted with a free scale (for delta/e >~ 1 the profile is close to linear and "
              "only a combination of A and delta is determined); s*: where I_c falls through "
              "I_c* = 2e-4 (paper); T "
              "and I_c at the bins nearest s = 0.1 and 0.5; the PDFs at the radial interval "
              "nearest each s with enough samples (strain.py). Paper (docs/reference.md): "
              "I_c* = 2e-4, beta = 1.25 ± 0.05 in T^(1/2) ~ I_c^(1/(2 beta - 1)), tau/sigma "
              ">= 5.7e-2 keeps I_c > I_c* at s = 0.5, PDFs narrow and positive at s = 0.1, wide "
              "with negative values at s = 0.5 where I_c <= I_c*.", ""]
    lines += _table(view)
    lines += _bead_table(view)
    lines += exponent_lines(view)
    lines += ["", f"Statistical errors against the number of pairs (bootstrap over pairs, "
              f"{draws} draws of m pairs with replacement; T's error is the std of T(s), the "
              "PDF's the median over its central bins of std/mean of the density):", ""]
    lines += _error_table(view)
    lines += ["", *[f"- {note}" for note in view.notes]] if view.notes else []
    return "\n".join(lines) + "\n"


def report_imaging(file: h5py.File, folder: Path,
                   analysis: RunAnalysis | None) -> tuple[list[Path], str]:
    """Figures 2b, 4a-e (PNG, PDF) and the summary section of every acquire step."""
    written: list[Path] = []
    text = ""
    paths = imaging_steps(file)
    for path in paths:
        view = imaging_view(file, path, analysis)
        if not view.steps:
            continue
        suffix = "" if len(paths) == 1 else f"_{view.stem}"
        figures = draw.draw_imaging(view, folder, suffix)
        written += figures
        text += imaging_markdown(view, figures)
    return written, text
