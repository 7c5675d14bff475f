"""
The share of an unknown IMU-GNSS time offset in a start heading from GNSS (`heading_sources`).

A GNSS course, velocity change or track stamped tau off the IMU clock is the vehicle's at
t + tau: in a turn at yaw rate r the heading it gives is off by r tau, the same for every
epoch of the source (a bias, not noise: more epochs do not average it).  So every heading
source that compares GNSS with the IMU (velocity matching, the course, the course over
epochs, the track shape, the course over a baseline) gets

    sigma_psi^2 += (r sigma_tau)^2

with r the RMS yaw rate of the level frame (`level_frame`, from the gyros) over the span of
the epochs it used, and sigma_tau the offset's sigma now (`timing_sigma`: the time-offset
estimate's, or ``gnss.time_offset_sigma`` before it has one; 0 with
``gnss.time_offset_estimate: off``, where the configured offset is taken as known).  The
configured heading, the AHRS and gyrocompassing use no GNSS timing: unchanged.  A start in
a 26 deg/s turn with the 0.2 s prior: 5.2 deg instead of 0.7 (GNSS stamps 0.4 s early, the
red team's drive_0708 start: 6 deg off).
"""

import math

RATE_STEP = 0.5          # [s] yaw rates as differences over this (vibration is no turn)


def prior_sigma(cfg):
    """Return the offset's sigma [s] before the engine says more (its configuration)."""
    return 0.0 if cfg.time_offset_estimate == 'off' else float(cfg.time_offset_sigma)


def timing_sigma(toff):
    """
    Return the sigma [s] of the IMU-GNSS offset left after the one in force (`TimeOffset`).

    0 with the estimate off; the square root of `TimeOffset.variance` once a GNSS velocity
    came (the prior until the estimate is good, then its tau^2 + sigma^2); with fixes only
    the prior (or a realignment's sigma): their course is stamped as late as a velocity's.
    """
    if toff.mode == 'off':
        return 0.0
    if toff.velocities:
        return math.sqrt(max(toff.variance(), 0.0))
    return math.sqrt(toff.consider.prior())


def yaw_rate_rms(track, t0, t1):
    """
    Return the RMS yaw rate [rad/s] of the level frame over [t0, t1] (at least `RATE_STEP`).

    From the samples of ``track`` (`track_heading.TrackHeading.yaw_level_at`); 0 without.
    """
    t0 = min(float(t0), float(t1) - RATE_STEP)
    n = max(int((t1 - t0) / RATE_STEP), 1)
    step = (t1 - t0) / n
    total, count = 0.0, 0
    y_prev = track.yaw_level_at(t0)
    for k in range(1, n + 1):
        y = track.yaw_level_at(t0 + k * step)
        if y is not None and y_prev is not None:
            rate = (y - y_prev) / step
            total += rate * rate
            count += 1
        y_prev = y
    return math.sqrt(total / count) if count else 0.0


def with_timing(ini, sigma, t0, t1):
    """Return ``sigma`` [rad] with the timing term over the epochs in [t0, t1] (docstring)."""
    sigma_tau = ini.timing_sigma if ini.timing_sigma is not None else prior_sigma(ini.cfg)
    if not sigma_tau > 0.0:
        return sigma
    return math.hypot(sigma, yaw_rate_rms(ini.track, t0, t1) * sigma_tau)
