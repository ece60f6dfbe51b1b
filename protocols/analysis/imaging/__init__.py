"""Under-raft camera frames -> the grains' velocity field, profiles and elementary strains.

numpy and scipy (and trackpy for the per-grain tracking): frames are arrays and their
metadata a dict (the camera's frame contract, docs/imaging.md), so a real camera's files
reduce the same way (never imports the emulator).

- geometry: pixel <-> cell coordinates, (r, theta, s), the gap's mask and window coverage;
- piv: window cross-correlation of frame pairs (multi-pass, deformed windows);
- profiles: v_theta(s), v_M and slip, v(s), T(s), gamma_l(s), I_c(s), s*;
- analytic: the paper's analytic profile and its fit (A, delta / e);
- strain: elementary shear rates and their PDFs;
- ptv: per-grain tracking, v_theta(s) and T(s) bead by bead;
- guess: a pair's PIV field as the tracking's guess of the motion;
- exponent: the fit of T^(1/2) ~ I_c^(1/(2 beta - 1)) over filmed bins (fig. 4b's beta).
"""

from .analytic import Analv2Fit, analv2, fit_analv2
from .geometry import (
    FrameGeometry,
    cell_to_pixel,
    frame_geometry,
    gap_mask,
    pixel_to_cell,
    polar_coordinates,
    window_coverage,
)
from .piv import PivSettings, VectorField, frame_pairs, piv_pair, piv_sequence, sample_field
from .profiles import (
    I_C_STAR,
    FluctuationProfile,
    NoiseFloor,
    ShearProfile,
    SteadyState,
    VelocityProfile,
    WallVelocity,
    crossing,
    fluctuation_profile,
    local_shear_rate,
    noise_floor,
    normalised_profile,
    polar_field,
    shear_profile,
    slip,
    steady_state,
    velocity_profile,
    wall_velocity,
)
from .strain import (
    ElementaryStrains,
    StrainPdf,
    elementary_shear_rates,
    normalise_rates,
    polar_grid,
    strain_pdf,
    strain_pdfs,
)

__all__ = [
    "I_C_STAR", "Analv2Fit", "ElementaryStrains", "FluctuationProfile", "FrameGeometry",
    "NoiseFloor", "PivSettings", "ShearProfile", "SteadyState", "StrainPdf", "VectorField",
    "VelocityProfile", "WallVelocity", "analv2", "cell_to_pixel", "crossing",
    "elementary_shear_rates", "fit_analv2", "fluctuation_profile", "frame_pairs", "gap_mask",
    "frame_geometry", "local_shear_rate", "noise_floor", "normalise_rates", "normalised_profile",
    "piv_pair", "piv_sequence", "pixel_to_cell", "polar_coordinates", "polar_field",
    "polar_grid", "sample_field", "shear_profile", "slip", "steady_state", "strain_pdf",
    "strain_pdfs", "velocity_profile", "wall_velocity", "window_coverage",
]
