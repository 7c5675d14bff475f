"""
Seeded chaos cases through the engine alone (core): the fuzz test's and bench's generator.

A case (`run_case`): a short clean start at rest until the engine navigates; a burst of
bad input drawn by a seeded generator from `EVENTS`; then clean input again until the
engine navigates on the clean fixes (`recovered`) or `MAX_CLEAN` seconds pass.  The bad
events mix what issue 16 reproduced together: position resets (a run of fixes far off),
IMU samples stamped back, late and duplicate fixes, NaN and inf fields, huge values, clock
jumps, and the state itself blown up (v = 4e10 m/s, a sigma of 1e138: what those inputs
once produced, until strapdown gravity raised `math domain error` out of ``add_imu``).
Each case returns what it saw; an exception out of the engine is the failure.
"""

import math
import random

from gnss_ins_fusion.core.aiding.gnss import GnssPosition, GnssVelocity
from gnss_ins_fusion.core.config import engine_config
from gnss_ins_fusion.core.engine.ins_engine import InsEngine
import numpy as np

LAT, LON, H = math.radians(45.0), math.radians(7.0), 300.0
DT = 0.01           # [s] IMU interval
FIX_EVERY = 10      # IMU samples a fix (10 Hz)
MAX_CLEAN = 25.0    # [s] of clean input after the bad burst, at most (> reset_confirm_time)
EVENTS = ('imu_back', 'imu_dup', 'imu_nan', 'imu_huge', 'fix_late', 'fix_dup', 'fix_far',
          'fix_nan', 'fix_huge', 'vel_bad', 'clock_back', 'clock_ahead', 'blow_up', 'gap')
CONFIG = {'imu.grade': 'industrial', 'init.heading_deg': 0.0, 'init.static_duration': 0.2,
          'nhc.enable': True, 'zupt.enable': True}
R_EARTH = 6378137.0  # [m] (a radius for small offsets in latitude)
_G = [0.0, 0.0, -9.80]
_ZERO = [0.0, 0.0, 0.0]


def _fix(t, north=0.0, sigma=1.0, h=H):
    """Return a fix at ``north`` [m] from the start point."""
    return GnssPosition(t, LAT + north / R_EARTH, LON, h, np.eye(3) * sigma * sigma)


def _bad(eng, rng, kind, t):
    """Apply one bad event at time ``t``; return the new current time."""
    if kind == 'imu_back':
        eng.add_imu(t - rng.choice((0.5, 0.05, 3.0)), _ZERO, _G)
    elif kind == 'imu_dup':
        eng.add_imu(t, _ZERO, _G)
        eng.add_imu(t, [0.1, 0.0, 0.0], _G)
    elif kind == 'imu_nan':
        v = [0.0, 0.0, 0.0, 0.0, 0.0, -9.8]
        v[rng.randrange(6)] = rng.choice((math.nan, math.inf, -math.inf))
        t += DT
        eng.add_imu(t, v[:3], v[3:])
    elif kind == 'imu_huge':
        t += DT
        x = rng.choice((1e3, 1e10, 1e300))
        eng.add_imu(t, [x * rng.random(), 0.0, 0.0], [0.0, x * rng.random(), -9.8])
    elif kind == 'fix_late':
        eng.add_measurement(_fix(t - rng.choice((0.3, 0.5, 1.5, 30.0)),
                                 north=rng.uniform(-50.0, 50.0)))
    elif kind == 'fix_dup':
        eng.add_measurement(_fix(t))
        eng.add_measurement(_fix(t, north=rng.uniform(-5.0, 5.0)))
    elif kind == 'fix_far':
        # a run of fixes far off: the watchdog's position reset onto them, then back
        north = rng.choice((500.0, 5e4, 5e6))
        for _ in range(rng.randrange(3, 14)):
            for _ in range(FIX_EVERY):
                t += DT
                eng.add_imu(t, _ZERO, _G)
            eng.add_measurement(_fix(t, north=north))
    elif kind == 'fix_nan':
        try:
            eng.add_measurement(GnssPosition(t, LAT, rng.choice((math.nan, LON)),
                                             rng.choice((H, math.inf)), np.eye(3)))
        except ValueError:
            pass                          # the constructor refuses it: fine
    elif kind == 'fix_huge':
        try:
            eng.add_measurement(_fix(t, north=rng.choice((0.0, 1e6)),
                                     sigma=rng.choice((1e-9, 1e150, 1e-150)),
                                     h=rng.choice((H, 1e5, -5e3))))
        except ValueError:
            pass
    elif kind == 'vel_bad':
        try:
            eng.add_measurement(GnssVelocity(t + rng.uniform(-1.0, 0.2),
                                             [rng.choice((0.0, 4e10, math.nan)), 0.0, 0.0],
                                             np.eye(3) * rng.choice((1e-12, 1.0, 1e200))))
        except ValueError:
            pass
    elif kind == 'clock_back':
        t -= rng.choice((0.5, 60.0, 1e4))
    elif kind == 'clock_ahead':
        t += rng.choice((0.5, 5.0, 1e5))
    elif kind == 'blow_up':
        _blow_up(eng, rng)
    else:                                  # a gap in the IMU
        t += rng.choice((0.2, 2.0, 20.0))
    return t


def _blow_up(eng, rng):
    """Set the state to what the issue's inputs produced: v = 4e10 m/s, sigma 1e138."""
    if eng.kf is None:
        return
    nom = eng.propagator.nominal
    pva = list(nom.pva)
    pva[3] = rng.choice((4e10, math.inf, -4e10))
    nom.pva = tuple(pva) if isinstance(nom.pva, tuple) else np.array(pva)
    P = eng.kf.P.copy()
    P[np.diag_indices_from(P)] *= rng.choice((1e276, 1.0))
    eng.kf.P = P


def clean(eng, t, seconds, stop=None):
    """Feed ``seconds`` of clean input from ``t`` at rest; return (t, stop() became true)."""
    n = int(round(seconds / DT))
    for k in range(n):
        t += DT
        eng.add_imu(t, _ZERO, _G)
        if k % FIX_EVERY == 0:
            eng.add_measurement(_fix(t))
            if stop is not None and stop():
                return t, True
    return t, False


def recovered(eng, max_error=20.0):
    """Tell whether ``eng`` navigates with a finite solution within ``max_error`` [m]."""
    if eng.kf is None:
        return False
    nav = eng.nav_state()
    if nav is None or not (np.all(np.isfinite(nav.vel_ned)) and math.isfinite(nav.h)):
        return False
    north = (nav.lat - LAT) * R_EARTH
    east = (nav.lon - LON) * R_EARTH * math.cos(LAT)
    return (math.hypot(north, east) < max_error and abs(nav.h - H) < max_error
            and bool(np.all(np.isfinite(eng.covariance()))))


def run_case(seed, n_bad=12):
    """
    Run one seeded case; return a summary dict (an exception escaping is the failure).

    ``recovered``: navigating again on the clean fixes within `MAX_CLEAN` s of them,
    ``recovery_s``: how long that took, ``events``: the bad events drawn;
    ``disagreement_reported``: not recovered, but navigating with a finite solution away
    from the clean fixes and with the warning that says so (``health.warning``: the engine
    aligned on a run of far fixes, then refuses to jump back, 'jump the INS did not make').
    """
    with np.errstate(all='ignore'):         # NaN and overflow are the point here
        return _run_case(seed, n_bad)


def _run_case(seed, n_bad):
    rng = random.Random(seed)
    eng = InsEngine(engine_config(CONFIG))
    t, started = clean(eng, 100.0, 2.0, stop=lambda: eng.kf is not None)
    assert started, 'the clean start did not navigate'
    events = [rng.choice(EVENTS) for _ in range(rng.randrange(1, n_bad + 1))]
    for kind in events:
        t = _bad(eng, rng, kind, t)
        t, _ = clean(eng, t, rng.choice((0.0, 0.03, 0.3)))
    # clean again, on a clock past anything seen (a clock that went back stays back)
    t_bad = t = max(t, eng.time or t)
    t, ok = clean(eng, t, MAX_CLEAN, stop=lambda: recovered(eng))
    return {'seed': seed, 'events': events, 'recovered': ok,
            'recovery_s': round(t - t_bad, 3) if ok else None,
            # navigating, finite, away from the fixes, and saying so (a refused reset)
            'disagreement_reported': (not ok and recovered(eng, math.inf)
                                      and eng.health.warning is not None),
            'warning': eng.health.warning,
            'resets': eng.counters.get('resets', 0),
            'numerical_errors': eng.counters.get('numerical_errors', 0),
            'last_event': eng.last_event}
