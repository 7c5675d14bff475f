"""The heading-free output through the node's and replay's output path (msgs, no ROS)."""

import math

from gnss_ins_fusion.core.config import engine_config
from gnss_ins_fusion.core.engine.ins_engine import InsEngine
from gnss_ins_fusion.core.init.alignment import AlignmentStatus
from gnss_ins_fusion.core.nav.imu_grades import preset
from gnss_ins_fusion.msgs import health, odometry
from gnss_ins_fusion.msgs.output_schedule import ODOMETRY, OutputSchedule
from gnss_ins_fusion.sim import scenarios
from gnss_ins_fusion.sim.experiment import gnss_measurements
from gnss_ins_fusion.sim.gnss_sim import GnssConfig, simulate_gnss
from gnss_ins_fusion.sim.imu_sim import simulate_imu
import numpy as np
import pytest

from sim_helpers import feed


def test_parked_engine_publishes_heading_free_odometry_with_its_covariance():
    truth = scenarios.static(duration=8.0, rate=50.0, heading=0.3)
    imu = simulate_imu(truth, preset('consumer'), seed=1)
    gnss = simulate_gnss(truth, GnssConfig(rate=1.0), seed=2)
    meas = sorted(gnss_measurements(gnss), key=lambda e: e[0])
    eng = InsEngine(engine_config({'imu.grade': 'consumer'}))
    schedule = OutputSchedule(0.1, 1.0)
    published = []
    for _, t in feed(eng, imu, meas):
        if schedule.after_sample(eng, t) & ODOMETRY:
            published.append((t, eng.output_row(), eng.covariance(0.1, copy=False)))
    assert eng.status is AlignmentStatus.HEADING_FREE
    # from the third 1 Hz fix on, every 0.1 s
    assert published and published[0][0] <= gnss.t[0] + 3.0
    assert len(published) >= 10 * (truth.t[-1] - published[0][0]) - 1
    t, (_, pva, w_comp), P = published[-1]
    values = odometry.OdometryValues(eng.idx, pva[0:3]).values(pva, w_comp, P)
    pose_cov = np.array(values[odometry.ODOM_VALUES['pose_cov']]).reshape(6, 6)
    # the yaw variance (about the up axis in ENU/FLU) is that of a uniform heading
    assert pose_cov[5, 5] == pytest.approx((math.pi / math.sqrt(3.0)) ** 2)
    assert 0.0 < pose_cov[0, 0] < 25.0
    level, message, vals = health.engine_status(eng, t, gnss.t[-1])
    assert level == health.WARN and message == 'heading-free: heading not yet observable'
    assert float(vals['sigma_heading_deg']) == pytest.approx(180.0 / math.sqrt(3.0), rel=1e-3)
