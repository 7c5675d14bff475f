"""Outbound sensor_msgs/NavSatFix: the fused position (and the odometry's datum) as CDR bytes."""

import math

from gnss_ins_fusion.core.nav import frames
from gnss_ins_fusion.msgs.gnss_in import COVARIANCE_TYPE_KNOWN
from gnss_ins_fusion.msgs.stamps import sec_to_stamp


def navsatfix_cdr(encoder, t, lat, lon, h, cov_ned, status=0):
    """
    Encode a position (lat, lon [rad], h [m]) with its NED covariance [m^2] as NavSatFix CDR.

    The bytes are a sensor_msgs/NavSatFix from a `cdr.NavSatFixEncoder` (degrees, ENU
    covariance, KNOWN).
    """
    return encoder.encode(*sec_to_stamp(t), status, math.degrees(lat), math.degrees(lon),
                          float(h), frames.cov_ned_to_enu(cov_ned).ravel().tolist(),
                          COVARIANCE_TYPE_KNOWN)
