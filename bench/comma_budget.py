"""
Issue 15, Done 6b: where the fused comma2k19/seg40 track differs from its fixes, and the bound.

Used by `bench/real_comma.py` (printed and written to its results) and
`test/test_real_recordings.py`.  All distances are horizontal, against comma's global pose
(the camera's position: the fixes are the u-blox antenna's, whose offset from the camera the
data does not give; on this segment the course stays within 1.85-3.04 deg of north, so a
body-fixed antenna offset and a north/east receiver bias cannot be told apart: `course_span`).

`fused_vs_fixes`: the fused track minus the fixes (interpolated at the output epochs inside
the fixes' span), along and across the pose's course, its correlation with speed, forward
acceleration and course rate, the fused velocity's along-track error against the pose, the
wheel speeds' scale against the pose speed and the horizontal NEES against the pose.

`tracking_bound`: what any filter of the fixes could reach if it knew the motion exactly (a
perfect INS): the fixes' errors e_k are then all it has to estimate, and a Kalman filter
with position noise R and random-walk process noise q (per axis, the ideal filter of
`real_common.causal_average` with process noise) leaves its estimate of the running error,
over a grid of (R, q).  Also the oracle: the causal FIR of n taps whose weights (summing to
1) are fitted to this very realisation in hindsight, a bound no real filter reaches.
"""

import math

from gnss_ins_fusion.core.nav import earth
import numpy as np
import real_common as rc

R_SIGMAS = (0.01, 0.05, 0.1, 0.5, 1.0)      # [m] the grid of `tracking_bound`
Q_PSDS = (0.0, 0.01, 0.05, 0.2, 1.0)        # [m/sqrt(s)] random-walk process noise
FIR_TAPS = (10, 50)                         # oracle FIR lengths (1 s, 5 s of 10 Hz fixes)


def _ne(ref, lat, lon):
    """North and east [m] of (lat, lon) [rad] from the pose's first epoch."""
    r_m, r_n = earth.radii(float(np.mean(ref['lat'])))
    return np.column_stack([(np.asarray(lat) - ref['lat'][0]) * r_m,
                            (np.asarray(lon) - ref['lon'][0]) * r_n
                            * math.cos(float(np.mean(ref['lat'])))])


def _along_cross(d, course):
    """Split north/east vectors (N, 2) into along and across (right of) the course [rad]."""
    c, s = np.cos(course), np.sin(course)
    return d[:, 0] * c + d[:, 1] * s, -d[:, 0] * s + d[:, 1] * c


def fix_errors(seg):
    """Return (t, north/east error (N, 2) [m]) of the fixes against the pose, inside it."""
    fix, ref = seg['fix'], seg['ref']
    m = (fix['t'] > ref['t'][0] + 0.5) & (fix['t'] < ref['t'][-1] - 0.5)
    t = fix['t'][m]
    lat = np.interp(t, ref['t'], ref['lat'])
    lon = np.interp(t, ref['t'], ref['lon'])
    r_m, r_n = earth.radii(float(np.mean(lat)))
    return t, np.column_stack([(np.radians(fix['lat'][m]) - lat) * r_m,
                               (np.radians(fix['lon'][m]) - lon) * r_n * np.cos(lat)])


def course_span(seg):
    """Return the pose's course range [deg] (min, max)."""
    v = seg['ref']['vel_ned']
    c = np.degrees(np.unwrap(np.arctan2(v[:, 1], v[:, 0])))
    return [round(float(c.min()), 2), round(float(c.max()), 2)]


def wheel_scale(seg):
    """Least-squares scale of the mean wheel speed against the pose speed (1: none)."""
    ref, wheel = seg['ref'], seg['wheel']
    sp = np.hypot(ref['vel_ned'][:, 0], ref['vel_ned'][:, 1])
    ws = np.interp(ref['t'], wheel['t'], wheel['speed'])
    return float(ws @ sp / (sp @ sp))


def fused_vs_fixes(sol, seg, skip=0.0):
    """
    Compare the fused solution with the fixes and the pose (module doc).

    ``sol`` {t, lat, lon [rad], vel_ned, P}; ``skip`` [s] after the first output left out.
    Figures [m], [m/s]; along is positive ahead, across positive right of the course.
    """
    ref, fix = seg['ref'], seg['fix']
    t = np.asarray(sol['t'])
    m = (t > max(ref['t'][0], fix['t'][0], t[0] + skip)) & (t < min(ref['t'][-1],
                                                                    fix['t'][-1]))
    t = t[m]
    fused = _ne(ref, np.asarray(sol['lat'])[m], np.asarray(sol['lon'])[m])
    pose = np.column_stack([np.interp(t, ref['t'], c)
                            for c in _ne(ref, ref['lat'], ref['lon']).T])
    fixes = np.column_stack([np.interp(t, fix['t'], c) for c in _ne(
        ref, np.radians(fix['lat']), np.radians(fix['lon'])).T])
    v_ref = np.column_stack([np.interp(t, ref['t'], ref['vel_ned'][:, k]) for k in range(3)])
    course = np.arctan2(v_ref[:, 1], v_ref[:, 0])
    speed = np.hypot(v_ref[:, 0], v_ref[:, 1])
    along, cross = _along_cross(fused - fixes, course)
    fa, fc = _along_cross(fused - pose, course)
    xa, xc = _along_cross(fixes - pose, course)
    dv_along = _along_cross(np.asarray(sol['vel_ned'])[m][:, :2] - v_ref[:, :2], course)[0]
    drivers = {'speed': speed, 'accel': np.gradient(speed, t),
               'course_rate': np.gradient(np.unwrap(course), t)}
    e = fused - pose
    p_h = np.asarray(sol['P'])[m][:, :2, :2]
    nees = np.einsum('ki,kij,kj->k', e, np.linalg.inv(p_h), e) / 2.0

    def stats(x):
        return [round(float(np.mean(x)), 3), round(float(np.std(x)), 3)]

    return {
        'epochs': int(m.sum()),
        'fused_minus_fixes_along_mean_std': stats(along),
        'fused_minus_fixes_cross_mean_std': stats(cross),
        'fused_minus_fixes_rms': round(rc.rms(np.hypot(along, cross)), 3),
        'r_along_with': {k: round(float(np.corrcoef(v, along)[0, 1]), 2)
                         for k, v in drivers.items()},
        'fused_vs_pose_along_cross_mean': [round(float(fa.mean()), 3),
                                           round(float(fc.mean()), 3)],
        'fixes_vs_pose_along_cross_mean': [round(float(xa.mean()), 3),
                                           round(float(xc.mean()), 3)],
        'fused_vel_minus_pose_along_mean_std': stats(dv_along),
        'fused_rmse_same_epochs': round(rc.rms(np.hypot(fa, fc)), 4),
        'fixes_rmse_same_epochs': round(rc.rms(np.hypot(xa, xc)), 4),
        'nees_h_over_2': round(float(np.mean(nees)), 1)}


def _kalman_track(t, z, var, q):
    """Run the scalar filter of a known motion (random walk q [m/sqrt(s)]): its estimates."""
    x, p = float(z[0]), float(var)
    out = np.empty(len(z))
    out[0] = x
    for k in range(1, len(z)):
        p += q * q * (t[k] - t[k - 1])
        gain = p / (p + var)
        x += gain * (z[k] - x)
        p *= 1.0 - gain
        out[k] = x
    return out


def tracking_bound(seg):
    """
    Return the perfect-INS bounds of the fixes (module doc) [m].

    ``kalman``: {'R sigma, q': RMSE} over the grid; ``kalman_best``: the smallest;
    ``running_mean``: q = 0 (all fixes averaged); ``oracle_fir``: {n: [fixes' RMSE, the
    oracle's] on the same epochs}.
    """
    t, d = fix_errors(seg)
    grid = {}
    for sig in R_SIGMAS:
        for q in Q_PSDS:
            est = np.column_stack([_kalman_track(t, d[:, a], sig * sig, q) for a in (0, 1)])
            grid[f'{sig:g},{q:g}'] = round(rc.rms(np.hypot(*est.T)), 4)
    fir = {}
    for n in FIR_TAPS:
        lagged = np.vstack([np.column_stack([d[n - 1 - j:len(d) - j, a] for j in range(n)])
                            for a in (0, 1)])
        w = np.linalg.solve(lagged.T @ lagged, np.ones(n))
        w /= w.sum()
        fir[str(n)] = [round(rc.rms(np.hypot(*d[n - 1:].T)), 4),
                       round(math.sqrt(2.0 * np.mean((lagged @ w) ** 2)), 4)]
    best = min(grid, key=grid.get)
    return {'fixes_rmse': round(rc.rms(np.hypot(*d.T)), 4), 'kalman': grid,
            'kalman_best': [best, grid[best]],
            'running_mean': grid[f'{R_SIGMAS[-1]:g},0'], 'oracle_fir': fir,
            'course_span_deg': course_span(seg), 'wheel_scale': round(wheel_scale(seg), 4)}


def causal_wheel_scale(seg, min_distance=50.0):
    """
    Return the wheel speeds' correction (per wheel sample) learnt causally from the fixes.

    What an odometry scale estimate of the engine would learn online: the chord of the
    fixes since the first one over the wheel distance on the same span (this road is
    straight: the chord is the arc within 1e-4), from ``min_distance`` [m] on, held between
    fixes (1 before).  Measured: 1.0082 after 5 s, 1.0087 at the end (the pose: 1.0082).
    """
    ref, fix, wheel = seg['ref'], seg['fix'], seg['wheel']
    ne = _ne(ref, np.radians(fix['lat']), np.radians(fix['lon']))
    dist = np.concatenate([[0.0], np.cumsum(0.5 * (wheel['speed'][1:] + wheel['speed'][:-1])
                                            * np.diff(wheel['t']))])
    w = np.interp(fix['t'], wheel['t'], dist) - np.interp(fix['t'][0], wheel['t'], dist)
    chord = np.hypot(*(ne - ne[0]).T)
    ratio = np.where(w > min_distance, chord / np.maximum(w, 1e-9), 1.0)
    k = np.searchsorted(fix['t'], wheel['t'], side='right') - 1
    return np.where(k >= 0, ratio[np.clip(k, 0, None)], 1.0)
