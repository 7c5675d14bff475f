"""
The engine's own pseudo-measurements: non-holonomic constraint and ZUPT/ZARU.

The constraints for the instant of an IMU sample are applied when the next sample arrives,
after every measurement stamped at that instant, so that the order of updates (and hence the
result) does not depend on the order in which data arrives.  The stationary detector's
verdict is taken once per sample, on arrival, and logged with it for replays; the detector
sees at most `DETECTOR_RATE` samples per second (its window statistics need no more, and it
would otherwise cost a third of the sample's time).

The verdict is False (moving) or, at rest, the gyro spread of the detector's window per axis
[rad/s] (its vector std / sqrt(3), at least `MIN_SPREAD`): ZARU compares one sample's rate with
the Earth rate, so its sigma is ``zupt.sigma_rate`` and that spread in quadrature.  On a car
at idle the engine's vibration makes the rate of one sample scatter by several mrad/s, and a
ZARU weighted with ``zupt.sigma_rate`` alone (1 mrad/s) was rejected in 90 of 123 updates on
the real car (gnss_imu_car/drive_0708).  Logged with the sample, the verdict replays exactly.
"""

import math

from gnss_ins_fusion.core.aiding.vehicle import NonHolonomic, ZeroAngularRate, ZeroVelocity
from gnss_ins_fusion.core.engine.timeline import EPS_T
from gnss_ins_fusion.core.init.quiet_level import MAX_STATIC_RATE, quiet_level
from gnss_ins_fusion.core.init.stationary import StationaryDetector
from gnss_ins_fusion.core.nav.earth import gravity
from gnss_ins_fusion.core.nav.strapdown import PVA_HEIGHT, PVA_LAT, PVA_QUAT

SQRT3 = math.sqrt(3.0)
DETECTOR_RATE = 50.0   # [Hz] samples fed to the stationary detector
MIN_SPREAD = 1e-9      # [rad/s] the smallest rest verdict (a noise-free IMU: still truthy)


class Constraints:
    """NHC and ZUPT/ZARU generation (configuration ``nhc.*`` and ``zupt.*``)."""

    __slots__ = ('cfg', 'enabled', 'zupt', 'detector', 'detector_next', 'stationary_in',
                 'stationary', 'next_nhc', 'next_zupt', 'done_t')
    # restored from a checkpoint
    SAVED = ('next_nhc', 'next_zupt', 'done_t', 'stationary')

    def __init__(self, cfg):
        self.cfg = cfg
        self.enabled = cfg.nhc_enable or cfg.zupt_enable
        self.zupt = cfg.zupt_enable
        # thresholds from the data's own quiet level (`quiet_level`); a steady turn is
        # never rest (mean-rate test)
        self.detector = StationaryDetector(
            window_s=cfg.zupt_window, accel_std_thresh=cfg.zupt_accel_std_max,
            gyro_std_thresh=cfg.zupt_gyro_std_max, gyro_mean_thresh=MAX_STATIC_RATE,
            quiet=quiet_level(cfg, 1.0 / DETECTOR_RATE))
        self.stationary = False         # detector verdict at the current sample (above)
        self.next_nhc = self.next_zupt = -math.inf
        self.done_t = None              # instant whose constraints are applied
        self.reset()

    def reset(self):
        """Forget the detector's window (a reset of the engine)."""
        self.detector.reset()
        self.stationary_in = False      # latest verdict of the detector itself
        self.detector_next = -math.inf  # next sample time the detector is fed

    def start(self, t):
        """Navigation starts at ``t``: the first constraints are due then."""
        self.next_nhc = self.next_zupt = t
        self.done_t = None

    def detect(self, t, w, f):
        """Return the detector's verdict on a sample due for it (see the module docstring)."""
        self.detector_next = t + 1.0 / DETECTOR_RATE - 1e-6
        det = self.detector
        self.stationary_in = det.update(t, w, f) and max(det.gyro_std / SQRT3, MIN_SPREAD)
        return self.stationary_in

    def apply_due(self, t, nominal, apply):
        """
        Apply (``apply(meas)``) the constraints due at the solution time ``t``.

        Due within `EPS_T` of the interval's end: a sample stamped a rounding error before
        it (t + 0.1 is not a multiple of 0.1 in binary) is the due one, not the next (which
        slipped the phase by a sample at every such epoch: 0.105 s intervals, off the fix
        epochs, each then costing a covariance propagation of its own).
        """
        c = self.cfg
        if t == self.done_t:
            return          # already applied for this instant (a checkpoint holds them)
        self.done_t = t
        # an IMU alone cannot tell standstill from smooth motion: the detector's verdict must
        # agree with a low estimated speed and with no sensed kinematic acceleration
        if c.zupt_enable and self.stationary and t >= self.next_zupt - EPS_T and (
                nominal.speed2() < c.zupt_max_speed ** 2) and \
                kinematic_accel(nominal) < c.zupt_accel_tol:
            self.next_zupt = t + c.zupt_interval
            apply(ZeroVelocity(t, c.zupt_sigma_velocity))
            apply(ZeroAngularRate(t, math.hypot(c.zupt_sigma_rate, self.stationary)))
        elif c.nhc_enable and t >= self.next_nhc - EPS_T:
            self.next_nhc = t + c.nhc_interval
            apply(NonHolonomic(t, c.nhc_sigma[0], c.nhc_sigma[1], c.nhc_lever_arm))


def kinematic_accel(nominal):
    """
    Return |C_b^n f^b + g^n| [m/s^2], the acceleration the compensated IMU senses.

    Smooth motion (a gentle stop or start) has a small spread but a non-zero acceleration,
    which this separates from standstill far better than the spread.
    """
    pva = nominal.pva
    lat, h = pva[PVA_LAT], pva[PVA_HEIGHT]
    qw, qx, qy, qz = pva[PVA_QUAT]
    fx, fy, fz = nominal.force_comp
    an = ((qw * qw + qx * qx - qy * qy - qz * qz) * fx + 2.0 * (qx * qy - qw * qz) * fy
          + 2.0 * (qx * qz + qw * qy) * fz)
    ae = (2.0 * (qx * qy + qw * qz) * fx + (qw * qw - qx * qx + qy * qy - qz * qz) * fy
          + 2.0 * (qy * qz - qw * qx) * fz)
    ad = (2.0 * (qx * qz - qw * qy) * fx + 2.0 * (qy * qz + qw * qx) * fy
          + (qw * qw - qx * qx - qy * qy + qz * qz) * fz + gravity(lat, h))
    return math.sqrt(an * an + ae * ae + ad * ad)
