"""
Inbound GNSS messages to the core's measurements.

sensor_msgs/NavSatFix -> `GnssPosition`, geometry_msgs/TwistWithCovarianceStamped ->
`GnssVelocity`.

NavSatFix covariance in ENU [m^2] (the message definition), velocity in ENU; both become the
core's NED.  Each function returns the measurement or (None, reason).
"""

import math

from gnss_ins_fusion.core.aiding.gnss import GnssPosition, GnssVelocity
from gnss_ins_fusion.core.nav import frames
from gnss_ins_fusion.msgs.stamps import stamp_to_sec
import numpy as np

# sensor_msgs/NavSatStatus.STATUS_NO_FIX and NavSatFix.COVARIANCE_TYPE_UNKNOWN / _KNOWN; the
# values the definitions give (Jazzy: STATUS_UNKNOWN -2 .. STATUS_GBAS_FIX 2; covariance
# types 0-3): another one is a driver fault, rejected and counted (red-team rt16 N10)
STATUS_NO_FIX = -1
STATUSES = (-2, -1, 0, 1, 2)
COVARIANCE_TYPE_UNKNOWN = 0
COVARIANCE_TYPE_KNOWN = 3
BAD_STATUS = 'status not a NavSatStatus value'
BAD_COVARIANCE_TYPE = 'position_covariance_type not a NavSatFix value'
MAX_SPEED = 1000.0     # [m/s] a velocity or odometry speed above this is not a vehicle's


def _vec3(v):
    return np.array([v.x, v.y, v.z], dtype=float)


def navsatfix_measurement(msg, lever_arm=None, default_sigma=(5.0, 10.0)):
    """
    sensor_msgs/NavSatFix -> `GnssPosition` (antenna), or (None, reason).

    Rejected: status NO_FIX, or a status or covariance type the definitions do not have;
    non-finite or out-of-range latitude/longitude/altitude; a known
    covariance that is not positive definite.  An unknown covariance (type 0, or all zeros) is
    replaced by ``default_sigma`` = (horizontal, vertical) [m] and reported as such.
    """
    t = stamp_to_sec(msg.header.stamp)
    if msg.status.status == STATUS_NO_FIX:
        return None, 'status NO_FIX'
    if msg.status.status not in STATUSES:
        return None, BAD_STATUS
    if not COVARIANCE_TYPE_UNKNOWN <= msg.position_covariance_type <= COVARIANCE_TYPE_KNOWN:
        return None, BAD_COVARIANCE_TYPE
    lat, lon, alt = float(msg.latitude), float(msg.longitude), float(msg.altitude)
    if not all(map(math.isfinite, (t, lat, lon, alt))):
        return None, 'non-finite fix'
    if abs(lat) > 90.0 or abs(lon) > 180.0 or not -1e4 < alt < 1e6:
        return None, 'fix off the Earth'
    cov_enu = np.asarray(msg.position_covariance, dtype=float).reshape(3, 3)
    note = ''
    if msg.position_covariance_type == COVARIANCE_TYPE_UNKNOWN or not np.any(cov_enu):
        sh, sv = default_sigma
        cov_enu = np.diag([sh * sh, sh * sh, sv * sv])
        note = 'unknown covariance: default used'
    elif not np.isfinite(cov_enu).all():
        return None, 'non-finite covariance'
    else:
        # positive definiteness: meas.check() below, on the NED covariance the engine uses
        cov_enu = 0.5 * cov_enu + 0.5 * cov_enu.T       # no overflow at 9e307 (fuzz)
    meas = GnssPosition(t, math.radians(lat), math.radians(lon), alt,
                        frames.cov_enu_to_ned(cov_enu), lever_arm)
    why = meas.check()        # the engine's own test, on the covariance it will use
    return (None, why) if why else (meas, note)


def twist_velocity(msg, lever_arm=None):
    """
    Convert a geometry_msgs/TwistWithCovarianceStamped to a `GnssVelocity`, or (None, reason).

    The linear velocity is ENU.  Rejected: non-finite values, a speed above `MAX_SPEED`, a
    covariance that is all zeros (unknown) or not positive definite.
    """
    t = stamp_to_sec(msg.header.stamp)
    v_enu = _vec3(msg.twist.twist.linear)
    cov = np.asarray(msg.twist.covariance, dtype=float).reshape(6, 6)[:3, :3]
    if not (math.isfinite(t) and np.isfinite(v_enu).all() and np.isfinite(cov).all()):
        return None, 'non-finite velocity'
    # a component above the limit first: squaring a huge (finite) value would overflow
    if np.abs(v_enu).max() > MAX_SPEED or float(v_enu @ v_enu) > MAX_SPEED ** 2:
        return None, f'velocity above {MAX_SPEED:.0f} m/s'
    if not np.any(cov):
        return None, 'velocity covariance unknown (all zeros)'
    cov = 0.5 * (cov + cov.T)           # positive definite: meas.check() below
    meas = GnssVelocity(t, frames.enu_to_ned(v_enu), frames.cov_enu_to_ned(cov), lever_arm)
    why = meas.check()
    return (None, why) if why else (meas, '')
