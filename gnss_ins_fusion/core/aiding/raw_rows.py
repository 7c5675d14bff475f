"""Rows of a raw GNSS epoch that no receiver can produce (`ROW_LIMITS`): made unusable."""

import collections

import numpy as np

# what a GNSS receiver can produce; rows outside are made unusable (`screen_rows`)
ROW_LIMITS = {
    'pseudorange': (1e6, 1e8),        # [m] MEO to GEO satellites: 2e7 to 4.2e7
    'sat_range': (1e7, 1e8),          # [m] satellite distance from the Earth's centre
    'sigma': (0.0, 1e4),              # [m]
    'sat_clock': (-1e6, 1e6),         # [m] (3.3 ms; broadcast offsets stay below 1 ms)
    'iono': (-1.0, 1e3),              # [m]
    'tropo': (-1.0, 1e2),             # [m]
    'cn0': (0.0, 100.0),              # [dB-Hz]
    'rate': (-1e5, 1e5),              # [m/s] (satellite motion plus a free receiver clock)
    'rate_sigma': (0.0, 1e3),         # [m/s]
}


def _outside(x, limit):
    """Return the given values outside ``ROW_LIMITS[limit]`` (NaN: not given, passes)."""
    lo, hi = ROW_LIMITS[limit]
    given = ~np.isnan(x)
    with np.errstate(invalid='ignore'):
        return given & ~((x > lo) & (x < hi))


def screen_rows(meas):
    """
    Make the rows of ``meas`` (`GnssRaw`) no receiver can produce unusable.

    The pseudorange or rate is set to NaN; returns {reason: rows} (`ROW_LIMITS`).  NaN in
    an optional column means "not given" and stays; an unknown satellite velocity makes the
    rate row unusable.
    """
    out = collections.Counter()
    with np.errstate(over='ignore', invalid='ignore'):
        rng = np.sqrt(np.sum(meas.sat_pos * meas.sat_pos, axis=1))
    checks = (
        ('pseudorange', ~((meas.pr > ROW_LIMITS['pseudorange'][0])
                          & (meas.pr < ROW_LIMITS['pseudorange'][1])), True),
        ('pseudorange_sigma', _outside(meas.pr_sigma, 'sigma'), True),
        ('satellite position', ~((rng > ROW_LIMITS['sat_range'][0])
                                 & (rng < ROW_LIMITS['sat_range'][1])), True),
        ('satellite clock', _outside(meas.sat_clock, 'sat_clock'), True),
        ('iono delay', _outside(meas.iono, 'iono'), True),
        ('tropo delay', _outside(meas.tropo, 'tropo'), True),
        ('cn0', _outside(meas.cn0, 'cn0'), True),
        ('pseudorange rate', _outside(meas.rate, 'rate'), False),
        ('pseudorange-rate sigma', _outside(meas.rate_sigma, 'rate_sigma'), False),
        ('satellite velocity', np.isfinite(meas.rate)
         & ~np.isfinite(meas.sat_vel).all(axis=1), False))
    code_ok = np.isfinite(meas.pr)
    for reason, bad, code in checks:
        # a row already unusable is not counted again (NaN pseudorange: not observed)
        bad = bad & code_ok if code else bad & code_ok & np.isfinite(meas.rate)
        if bad.any():
            out[reason] += int(bad.sum())
            if code:
                meas.pr = np.where(bad, np.nan, meas.pr)
                code_ok = code_ok & ~bad
            else:
                meas.rate = np.where(bad, np.nan, meas.rate)
    meas.sat_vel = np.where(np.isfinite(meas.sat_vel), meas.sat_vel, 0.0)
    # the other columns of an unusable row are not used either: no overflow on them
    for name in ('pr_sigma', 'iono', 'tropo', 'cn0', 'sat_clock'):
        setattr(meas, name, np.where(code_ok, getattr(meas, name), np.nan))
    return out
