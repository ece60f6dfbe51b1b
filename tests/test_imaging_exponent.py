"""The fit of T^(1/2) ~ I_c^(1/(2 beta - 1)) (protocols/analysis/imaging/exponent.py)."""

from __future__ import annotations

import numpy as np
import pytest

from granular_raft.protocols.analysis.imaging.exponent import fluctuation_exponent


def test_the_papers_beta_comes_back_from_a_noisy_power_law() -> None:
    """beta = 1.25 (slope 2/3) over two decades with 5 % scatter: within 2 standard errors,
    and the error about the spread expected from 40 points."""
    rng = np.random.default_rng(4)
    i_c = np.geomspace(3e-4, 3e-2, 40)
    t = (2e-3 * i_c ** (1 / (2 * 1.25 - 1))) ** 2 * np.exp(rng.normal(0.0, 0.1, i_c.size))
    fit = fluctuation_exponent(i_c, t)
    assert fit is not None and fit.n_points == 40
    assert abs(fit.beta - 1.25) < 2 * fit.beta_se
    assert 0.002 < fit.beta_se < 0.02
    assert (fit.i_c_min, fit.i_c_max) == pytest.approx((3e-4, 3e-2))


def test_points_below_the_floor_or_at_rest_are_left_out_and_too_few_give_none() -> None:
    i_c = np.array([1e-3, 2e-3, 4e-3, 8e-3, 0.0, np.nan])
    t = np.array([1e-8, -1e-9, 4e-8, 8e-8, 1e-8, 1e-8])
    fit = fluctuation_exponent(i_c, t)
    assert fit is not None and fit.n_points == 3          # T < 0, I_c = 0 and NaN dropped
    assert fluctuation_exponent(i_c[:2], t[:2]) is None   # one point left
    assert fluctuation_exponent([1e-3, 1.2e-3, 1.5e-3], [1e-8, 2e-8, 3e-8]) is None  # no span
