"""Shared test helper: every column of a measurement's H against central differences."""

from gnss_ins_fusion.core.nav.state import perturb, StateIndex
import numpy as np

LAYOUTS = {
    'base': StateIndex.build(),
    'full': StateIndex.build(scale_factors=True, lever_arm=True),
    'full_clock': StateIndex.build(scale_factors=True, lever_arm=True, clock=True, n_isb=1),
    'mount2': StateIndex.build(mounting=2),
    'full_mount3': StateIndex.build(scale_factors=True, lever_arm=True, mounting=3),
    'full_toff': StateIndex.build(scale_factors=True, lever_arm=True, mounting=2,
                                  time_offset=True),
}
# step per block: small enough for the linearisation, large enough for rounding
EPS = {'POS': 1e-1, 'VEL': 1e-3, 'ATT': 1e-5, 'BG': 1e-5, 'BA': 1e-3, 'SG': 1e-4, 'SA': 1e-4,
       'LEVER': 1e-3, 'CLK': 1e-1, 'ISB': 1e-1, 'MOUNT': 1e-5, 'TOFF': 1e-3, 'GPOS': 1e-1}


def block_of(idx, k):
    """Name of the state block holding error-state element k."""
    for name in EPS:
        sl = getattr(idx, name)
        if sl is not None and sl.start <= k < sl.stop:
            return name
    raise AssertionError(k)


def rate_est(nav, raw):
    """Compensated gyro rate of an estimate: omega = (raw - b_g) / (1 + s_g)."""
    return (raw - nav.gyro_bias) / (1.0 + nav.gyro_scale)


def check_fd(meas, nav_true, idx, raw, atol=1e-6, rtol=1e-5, eps=None):
    """
    Assert H == dz/dx column by column (the estimate's rate recomputed from ``raw``).

    ``eps``: steps per block replacing `EPS` (e.g. larger ones where z is the small difference of
    large numbers, as pseudoranges are).
    """
    steps = dict(EPS, **(eps or {}))
    _, H, _ = meas.model(nav_true, idx)
    assert H.shape[1] == idx.dim
    for k in range(idx.dim):
        eps = steps[block_of(idx, k)]
        zs = []
        for s in (+1.0, -1.0):
            dx = np.zeros(idx.dim)
            dx[k] = s * eps
            est = perturb(nav_true, dx, idx)
            est.omega_ib_b = rate_est(est, raw)
            zs.append(meas.model(est, idx)[0])
        fd = (zs[0] - zs[1]) / (2.0 * eps)
        np.testing.assert_allclose(fd, H[:, k], rtol=rtol, atol=atol,
                                   err_msg=f'column {k} ({idx.names()[k]})')
    return H
