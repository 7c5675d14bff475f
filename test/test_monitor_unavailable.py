"""
The integrity monitor never says OK without a protection level (red-team F14, issue 16).

An Odometry whose orientation is all zeros (what many drivers send for 'none') or not of
unit length was taken, made no prediction, and the fixes were then tested by the jump
test alone: /diagnostics OK with HPL nan m.  Now such odometry is refused with a fixed
reason, and a verdict without protection levels is WARN, 'protection levels unavailable'.
"""

import math

from gnss_ins_fusion.core.aiding.gnss import GnssPosition
from gnss_ins_fusion.core.config import engine_config
from gnss_ins_fusion.msgs.integrity_session import level_of, MonitorSession
from gnss_ins_fusion.msgs.monitor_report import verdict_message
from gnss_ins_fusion.msgs.odometry import ODOM_VALUES
from gnss_ins_fusion.msgs.prediction import odometry_problem
import numpy as np


def _values(quat_xyzw):
    v = [0.0] * 85
    v[ODOM_VALUES['quat_enu_flu_xyzw']] = quat_xyzw
    return v


def test_odometry_without_a_unit_quaternion_is_refused_with_a_reason():
    assert odometry_problem(_values([0.0, 0.0, 0.0, 1.0])) is None
    assert odometry_problem(_values([0.0, 0.0, math.sqrt(0.5), math.sqrt(0.5)])) is None
    for q in ([0.0, 0.0, 0.0, 0.0], [0.0, 0.0, 0.0, 2.0], [0.0, 0.1, 0.0, 1.0]):
        assert odometry_problem(_values(q)) == 'orientation not a unit quaternion'
    assert odometry_problem(_values([math.nan, 0.0, 0.0, 1.0])) == 'non-finite values'


def test_an_asymmetric_pose_covariance_is_refused_and_huge_levels_read_as_numbers():
    """Red-team rt16 N15: cov[1] 0.9 with cov[6] 0 taken at OK; a 300-digit HPL in the text."""
    v = _values([0.0, 0.0, 0.0, 1.0])
    cov = np.diag([1.0, 1.0, 1.0, 0.01, 0.01, 0.01])
    v[ODOM_VALUES['pose_cov']] = cov.ravel().tolist()
    assert odometry_problem(v) is None
    cov[0, 1] = 0.9
    v[ODOM_VALUES['pose_cov']] = cov.ravel().tolist()
    assert odometry_problem(v) == 'pose covariance not symmetric'

    class Res:
        status, excluded, alert, screened, mode = 'ok', (), True, True, 'fix'
        hpl, vpl = 8.0e301, 3.5
    assert verdict_message(Res()) == ('ALERT: protection levels 8e+301/3.5 m above the alert '
                                      'limits')


def test_a_fix_tested_without_a_prediction_is_not_ok():
    session = MonitorSession(engine_config({}))
    lat, lon = math.radians(45.0), math.radians(7.0)
    for k in range(3):
        res = session.check_fix(GnssPosition(100.0 + k, lat, lon, 200.0, np.eye(3)))
        assert res.status == 'ok' and math.isnan(res.hpl)
        assert level_of(res) == 1
        assert verdict_message(res).startswith('protection levels unavailable (fix')
