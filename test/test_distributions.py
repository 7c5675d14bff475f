"""The quantiles from scipy.special are scipy.stats' values (`core.filter.distributions`)."""

from gnss_ins_fusion.core.filter import distributions as d
import numpy as np
import pytest
from scipy import stats


@pytest.mark.parametrize('dof', [1, 2, 3, 4, 6, 10, 17, 30, 60, 150, 600, 3000])
def test_chi_square_quantiles_are_scipy_stats_values(dof):
    for p in (1e-7, 1e-4, 1e-3, 0.01, 0.025, 0.05, 0.5, 0.95, 0.975):
        assert d.chi2_isf(p, dof) == float(stats.chi2.isf(p, dof))
        assert d.chi2_ppf(p, dof) == float(stats.chi2.ppf(p, dof))
    for x in (0.1, 1.0, 7.8, 40.0):
        for nc in (0.0, 1e-9, 0.5, 12.0, 300.0):
            assert d.ncx2_cdf(x, dof, nc) == pytest.approx(float(stats.ncx2.cdf(x, dof, nc)),
                                                           rel=1e-12, abs=1e-300)


def test_arrays_of_degrees_of_freedom():
    dof = np.array([1, 3, 3, 9])
    assert np.array_equal(d.chi2_ppf(0.95, dof), stats.chi2.ppf(0.95, dof))
    assert np.array_equal(d.chi2_isf(1e-3, dof), stats.chi2.isf(1e-3, dof))


def test_normal_quantile_is_scipy_stats_value():
    for q in (1e-9, 1e-5, 0.005, 0.025, 0.5, 0.9):
        assert d.norm_isf(q) == float(stats.norm.isf(q))
