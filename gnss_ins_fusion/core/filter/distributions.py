"""
The chi-square, non-central chi-square and normal quantiles the gates and tests use.

From `scipy.special`, the functions `scipy.stats` calls for the same quantities
(scipy 1.17: ``chi2._isf`` is ``chdtri``, ``chi2._ppf`` is ``2 gammaincinv(k / 2, q)``,
``ncx2._cdf`` is ``chndtr``, ``norm._isf`` is ``-ndtri``), so the values are the same; importing
`scipy.stats` costs about 1.3 s in every process (the node's start, each command), `scipy.special`
0.3 s.  `test_distributions` compares them with `scipy.stats`.
"""

import numpy as np
from scipy import special


def _value(x):
    """Return a float for a scalar, the array for an array of arguments."""
    return float(x) if np.ndim(x) == 0 else x


def chi2_isf(p, dof):
    """
    Return x with P(chi2(dof) > x) = ``p`` (a gate of false-alarm probability p).

    ``p``, ``dof``: scalars (a float) or arrays.
    """
    return _value(special.chdtri(dof, p))


def chi2_ppf(q, dof):
    """Return x with P(chi2(dof) <= x) = ``q``; scalars or arrays as `chi2_isf`."""
    return _value(2.0 * special.gammaincinv(0.5 * np.asarray(dof, dtype=float), q))


def ncx2_cdf(x, dof, nc):
    """Return P(chi2(dof, non-centrality ``nc``) <= x); ``nc`` 0 is the central chi-square."""
    return float(special.chndtr(x, dof, nc) if nc != 0 else special.chdtr(dof, x))


def norm_isf(q):
    """Return x with P(N(0, 1) > x) = ``q``."""
    return float(-special.ndtri(q))
