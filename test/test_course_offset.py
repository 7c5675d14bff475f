"""The heading from many slow GNSS velocity epochs (`course.CourseOffset`)."""

import math

from gnss_ins_fusion.core.init.course import CourseOffset
import numpy as np

SPEED, SIGMA_V = 0.4, 0.1        # a slow rover with Doppler noise: 14 deg an epoch


def _epochs(offset, n, rng, reverse_from=None, yaw_rate=0.05):
    """(t, vel, cov, yaw_level) of a vehicle turning slowly, heading = yaw_level + offset."""
    out = []
    for k in range(n):
        yaw_level = yaw_rate * k
        heading = yaw_level + offset
        if reverse_from is not None and k >= reverse_from:
            heading += math.pi                  # driving backwards: the course flips
        vel = SPEED * np.array([math.cos(heading), math.sin(heading), 0.0])
        vel[:2] += SIGMA_V * rng.standard_normal(2)
        out.append((float(k), vel, np.eye(3) * SIGMA_V ** 2, yaw_level))
    return out


def test_many_noisy_epochs_give_a_consistent_heading():
    rng = np.random.default_rng(3)
    errors, sigmas = [], []
    for trial in range(200):
        acc = CourseOffset()
        offset = rng.uniform(-math.pi, math.pi)
        for t, v, c, yl in _epochs(offset, 30, rng):
            acc.add(t, v, c, yl)
        yaw, sigma = acc.heading(yl, t, gyro_bias_sigma=1e-4)
        errors.append(math.remainder(yaw - (yl + offset), 2.0 * math.pi))
        sigmas.append(sigma)
    errors, sigmas = np.array(errors), np.array(sigmas)
    # one epoch is 14 deg; 30 of them (plus the 2 deg slip allowance) about 3 deg
    assert np.median(sigmas) < math.radians(4.0)
    nees = np.mean((errors / sigmas) ** 2)
    assert 0.3 < nees < 1.5, nees            # honest, a little conservative (slip allowance)


def test_few_epochs_or_standing_give_nothing():
    rng = np.random.default_rng(4)
    acc = CourseOffset()
    for t, v, c, yl in _epochs(0.3, 3, rng):
        acc.add(t, v, c, yl)
    assert acc.heading(0.0, 3.0, 1e-4) is None          # fewer than min_epochs
    acc.clear()
    for k in range(20):                                  # at rest: no course at all
        acc.add(float(k), np.array([0.01, -0.02, 0.0]), np.eye(3) * SIGMA_V ** 2, 0.0)
    assert acc.heading(0.0, 20.0, 1e-4) is None


def test_a_reversal_is_refused_not_averaged():
    rng = np.random.default_rng(5)
    acc = CourseOffset()
    for t, v, c, yl in _epochs(1.0, 30, rng, reverse_from=15):
        acc.add(t, v, c, yl)
    assert acc.heading(yl, t, 1e-4) is None


def test_old_epochs_weigh_less_when_the_gyro_drifts():
    rng = np.random.default_rng(6)
    acc = CourseOffset()
    for t, v, c, yl in _epochs(0.5, 30, rng):
        acc.add(t, v, c, yl)
    later = t + 30.0                     # 30 s on, no new epoch: the level frame has drifted
    _, tight = acc.heading(yl, later, gyro_bias_sigma=1e-5)
    _, loose = acc.heading(yl, later, gyro_bias_sigma=5e-3)   # 0.3 deg/s: a poor gyro
    assert tight < math.radians(4.0)
    assert loose > 0.8 * 5e-3 * 30.0     # about the drift since the newest epoch, or more
