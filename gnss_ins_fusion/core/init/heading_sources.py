"""
The heading sources of the start-up, in their order (`initializer` docstring).

`first_heading` asks them in turn: configured, AHRS, gyrocompass, velocity matching, the
GNSS course (one epoch, `COURSE_EPOCHS` in a row, over many noisy velocity epochs
(`course.CourseOffset`), the shape of the track of fixes with NHC on
(`track_heading.TrackHeading`: a slow rover with no Doppler velocity), or over a straight
baseline; never for ``vehicle.kind: pedestrian``, whose IMU does not point where its wearer
walks).  The course is
the heading only while driving forwards (a vehicle that reverses at the start, or an IMU
mounted backwards, starts 180 deg off; telling them apart from a coarse velocity matching was
tried and refused a forward start on a straight acceleration, where the matching is
ill-conditioned).
"""

import math

from gnss_ins_fusion.core.init.course import heading_sigma_from_velocity
from gnss_ins_fusion.core.init.heading_timing import with_timing
from gnss_ins_fusion.core.init.level_frame import velocity_match
from gnss_ins_fusion.core.nav.attitude import wrap_angle
import numpy as np

COURSE_EPOCHS = 3        # epochs the course sigma must stay small
_FIX_MAX_AGE = 1.5       # [s] a heading source older than this is not used


def first_heading(ini, t_now):
    """Return (yaw, sigma, source) of the first source of ``ini`` (`Initializer`), or None."""
    cfg = ini.cfg
    if cfg.heading is not None:
        return cfg.heading, cfg.heading_sigma, 'configured'
    if ini.ahrs is not None and t_now - ini.ahrs.time < _FIX_MAX_AGE:
        return (ini.ahrs.yaw_meas, math.sqrt(float(ini.ahrs._r_heading[0, 0])), 'AHRS')
    al = ini.aligner
    if (cfg.gyrocompass != 'off' and ini.still and al.ready
            and al.duration >= cfg.static_duration):
        sol = al.solution(lat=ini.free.datum[0], gyrocompass=True)
        if cfg.gyrocompass == 'on' or sol.yaw_sigma < cfg.gyrocompass_max_sigma:
            return sol.yaw, sol.yaw_sigma, 'gyrocompass'
    if ini.matched_epochs and not ini.still:
        sigma_v = math.sqrt(float(np.mean(np.diag(ini.free.P)[3:5])))
        res = velocity_match(list(ini.matched_epochs), sigma_v)
        if res is not None and res[1] < min(cfg.max_heading_sigma, math.radians(5.0)):
            yaw = float(wrap_angle(res[0] + ini.level.euler()[2]))
            ep = ini.matched_epochs
            return (yaw, with_timing(ini, max(res[1], cfg.heading_sigma), ep[0][0], ep[-1][0]),
                    'velocity matching')
    course = None
    if not cfg.course_heading:
        return None                      # a pedestrian: the course is not the IMU's heading
    if ini.course_ok >= COURSE_EPOCHS:
        v = ini.free.x[3:6]
        sigma = heading_sigma_from_velocity(v, ini.free.P[3:6, 3:6])
        course = (math.atan2(v[1], v[0]),
                  with_timing(ini, max(cfg.heading_sigma, sigma), *_epoch_span(ini)), 'course')
    else:
        acc = ini.course_offset.heading(ini.level.euler()[2], t_now, cfg.gyro_bias_sigma0)
        if acc is not None and acc[1] < min(cfg.max_heading_sigma, math.radians(5.0)):
            ep = ini.course_offset.epochs
            return (acc[0], with_timing(ini, max(cfg.heading_sigma, acc[1]), ep[0][0], ep[-1][0]),
                    'course over epochs')
        track = ini.track.heading(ini.free.t, ini.level.bias_sigma) if cfg.nhc_enable else None
        if track is not None and track[1] < min(cfg.max_heading_sigma, math.radians(5.0)):
            fx = ini.track.fixes
            return (track[0], with_timing(ini, max(cfg.heading_sigma, track[1]), fx[0][0],
                                          fx[-1][0]), 'track shape')
        base = ini.baseline.course()
        if base is not None and 2.0 * base[1] < cfg.max_heading_sigma:
            # twice the sigma at the start (and for the test): the course of a
            # skid-steer or slipping vehicle over a baseline is not quite its heading
            ep = ini.baseline.epochs
            course = (base[0], with_timing(ini, max(cfg.heading_sigma, 2.0 * base[1]), ep[0][0],
                                           ep[-1][0]), 'course over a baseline')
    return course


def _epoch_span(ini):
    """Return (t0, t1): the latest `COURSE_EPOCHS` GNSS epochs up to the heading-free filter."""
    t1 = ini.free.t
    src = ini.vels if ini.vels and ini.vels[-1].time > t1 - _FIX_MAX_AGE else ini.fixes
    times = [m.time for m in list(src)[-COURSE_EPOCHS:]]
    return (min(min(times), t1) if times else t1), t1


def cluster_course_epochs(ini):
    """Count the latest GNSS velocities of the start cluster whose course sigma is small."""
    c, n = ini.cfg, 0
    t0 = ini.fixes[0].time if len(ini.fixes) < 3 else ini.fixes[-3].time
    for v in reversed(ini.vels):
        speed = math.hypot(v.vel_ned[0], v.vel_ned[1])
        if (v.time < t0 - 1e-3 or ini.still or speed < c.min_speed
                or heading_sigma_from_velocity(v.vel_ned, v.cov_ned) >= c.max_heading_sigma):
            break
        n += 1
    return min(n, COURSE_EPOCHS - 1)
