"""
GNSS faults a real receiver produces, and a receiver whose velocity is a fix difference.

Spikes and steps reuse `GnssConfig.steps` (a constant NED offset over a window): `spike`
makes a window that holds exactly one epoch.  `null_island` replaces the fixes of a window by
(lat, lon, h) = (0, 0, 0), what some receivers report with status FIX after a cold start or a
firmware fault; the reported covariance stays the nominal one.  `velocity_from_fixes` makes
the velocity a receiver without Doppler output reports: the difference of consecutive
reported positions over their interval, stamped at the later fix, with the covariance of a
difference of independent fixes, (P_k + P_k-1) / dt^2 (honest for the white noise; its
errors are correlated from one epoch to the next, and faults pass straight into it).
"""

import dataclasses

from gnss_ins_fusion.core.nav import earth
import numpy as np


def spike(t, offset_ned, rate):
    """Make the `GnssConfig.steps` entry moving the one epoch at ``t`` [s] by ``offset_ned``."""
    half = 0.25 / rate
    return (t - half, t + half, tuple(float(x) for x in offset_ned))


def step(t0, duration, offset_ned):
    """Make a `GnssConfig.steps` entry: ``offset_ned`` [m] for ``duration`` [s] from ``t0``."""
    return (t0, t0 + duration, tuple(float(x) for x in offset_ned))


def _ned_error(lat, lon, h, lat_t, lon_t, h_t):
    """NED (M,3) of the reported minus the true position, in the true position's NED frame."""
    d_e = earth.lla_to_ecef(lat, lon, h) - earth.lla_to_ecef(lat_t, lon_t, h_t)
    mats = np.array([earth.mat_en(a, b) for a, b in zip(lat_t, lon_t)])
    return np.einsum('mji,mj->mi', mats, d_e)


def null_island(gnss, t0, t1):
    """Return a copy of ``gnss`` with the fixes stamped in [t0, t1) at (0, 0, 0)."""
    on = (gnss.t >= t0) & (gnss.t < t1)
    lat, lon, h = gnss.lat.copy(), gnss.lon.copy(), gnss.h.copy()
    lat[on] = lon[on] = h[on] = 0.0
    err = gnss.pos_error_ned.copy()
    if on.any():
        err[on] = _ned_error(lat[on], lon[on], h[on], gnss.true_lat[on], gnss.true_lon[on],
                             gnss.true_h[on])
    return dataclasses.replace(gnss, lat=lat, lon=lon, h=h, pos_error_ned=err,
                               fault=gnss.fault | on)


def velocity_from_fixes(gnss, max_interval=None):
    """
    Return a copy of ``gnss`` whose velocity is the difference of its reported fixes.

    The first epoch, and any epoch more than ``max_interval`` [s] (default 1.5 nominal
    intervals) after the previous one, has no velocity (NaN).
    """
    t = gnss.t
    m = len(t)
    vel = np.full((m, 3), np.nan)
    cov = np.tile(np.eye(3) * np.nan, (m, 1, 1))
    if m >= 2:
        dt = np.diff(t)
        limit = 1.5 * float(np.median(dt)) if max_interval is None else max_interval
        d_ned = _ned_error(gnss.lat[1:], gnss.lon[1:], gnss.h[1:], gnss.lat[:-1],
                           gnss.lon[:-1], gnss.h[:-1])
        ok = dt <= limit
        vel[1:][ok] = d_ned[ok] / dt[ok, None]
        cov[1:][ok] = (gnss.pos_cov_ned[1:][ok] + gnss.pos_cov_ned[:-1][ok]) / \
            (dt[ok] ** 2)[:, None, None]
    return dataclasses.replace(gnss, vel_ned=vel, vel_cov_ned=cov)
