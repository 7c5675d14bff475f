"""
A start in a sharp turn with GNSS stamps 0.4 s early: the heading is honest or WARN.

The red team's drive_0708 case (`toff_turn`, `heading_timing`): a velocity stamped tau off is
the vehicle's at t + tau, in a turn at r its course is r tau off (26 deg/s x 0.4 s: 10 deg);
on main the heading went 9 deg off with a 0.7 deg sigma and /diagnostics said OK.
"""

import math

from gnss_ins_fusion.core.config import engine_config
from gnss_ins_fusion.core.engine.ins_engine import InsEngine
from gnss_ins_fusion.core.engine.toff_turn import TURN_WARNING
from gnss_ins_fusion.core.init.heading_timing import timing_sigma, yaw_rate_rms
from gnss_ins_fusion.core.init.track_heading import TrackHeading
from gnss_ins_fusion.core.nav.imu_grades import preset
from gnss_ins_fusion.msgs.health import engine_status, OK
from gnss_ins_fusion.sim.experiment import gnss_measurements
from gnss_ins_fusion.sim.gnss_sim import GnssConfig, simulate_gnss
from gnss_ins_fusion.sim.imu_sim import simulate_imu
from gnss_ins_fusion.sim.trajectory import generate_truth, Segment
import numpy as np
import pytest

from sim_helpers import feed

EARLY = 0.4            # [s] GNSS stamps this much before the truth (t_imu = t_gnss + 0.4)


@pytest.fixture(scope='module')
def turning_start():
    """Drive off in a 26 deg/s turn, then straight, another turn, straight (consumer IMU)."""
    segments = [Segment('turn', 10.0, yaw_rate=-math.radians(26.0), ramp=0.5),
                Segment('cruise', 8.0), Segment('turn', 6.0, yaw_rate=math.radians(18.0)),
                Segment('cruise', 8.0)]
    truth = generate_truth(segments, speed0=5.0, rate=100.0)
    gnss = simulate_gnss(truth, GnssConfig(rate=1.0, sigma_h=1.0, sigma_v=2.0,
                                           sigma_vel=0.05), seed=4)
    imu = simulate_imu(truth, preset('consumer'), seed=2)
    return truth, imu, gnss


def _run(turning_start, early, params=None):
    """Return per-second rows (t, heading error [rad], heading sigma [rad], level, message)."""
    truth, imu, gnss = turning_start
    meas = sorted(gnss_measurements(gnss), key=lambda e: e[0])
    for _, m in meas:
        m.time -= early
    eng = InsEngine(engine_config(dict({'imu.grade': 'consumer'}, **(params or {}))))
    rows, t_next = [], 0.0
    for _, t in feed(eng, imu, meas):
        if eng.kf is not None and t >= t_next:
            t_next = t + 1.0
            row = eng.output_row()
            qw, qx, qy, qz = row[1][6:10]
            yaw = math.atan2(2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))
            err = math.remainder(yaw - float(np.interp(t, truth.t, np.unwrap(truth.euler[:, 2]))),
                                 2.0 * math.pi)
            level, message, values = engine_status(eng, t, last_fix_time=t)
            sigma = math.radians(float(values['sigma_heading_deg']))
            rows.append((t, err, sigma, level, message))
    return eng, rows


def test_heading_honest_or_warn(turning_start):
    """Every second of navigation: heading error within 3 sigma, or /diagnostics WARN."""
    eng, rows = _run(turning_start, EARLY)
    assert rows and rows[0][0] < 5.0
    # (the IMU heading's sigma, as /diagnostics gives it; the vehicle's is smaller)
    bad = [(round(t, 1), round(math.degrees(e), 1), round(math.degrees(s), 2), msg)
           for t, e, s, level, msg in rows if abs(e) > 3.0 * s and level == OK]
    assert not bad
    # the turn's warning was given while the offset was not measured
    assert any(msg == TURN_WARNING for *_, msg in rows)


def test_no_turn_term_with_the_estimate_off(turning_start):
    """With ``gnss.time_offset_estimate: off`` the offset is taken as known: no warning."""
    eng, rows = _run(turning_start, 0.0, {'gnss.time_offset_estimate': 'off'})
    assert timing_sigma(eng.time_offset) == 0.0
    assert rows and not any(msg == TURN_WARNING for *_, msg in rows)
    # and with the estimate on, the same start warns in its turn (the offset unmeasured)
    _, rows_on = _run(turning_start, 0.0)
    assert any(msg == TURN_WARNING for *_, msg in rows_on)


def test_yaw_rate_rms_of_the_level_frame():
    """The RMS rate over a span from the level-frame samples; 0 without samples."""
    track = TrackHeading()
    assert yaw_rate_rms(track, 0.0, 2.0) == 0.0
    track.samples.extend((0.1 * k, 0.3 * 0.1 * k, 0, 0, 0, 0, 0, 0) for k in range(40))
    assert yaw_rate_rms(track, 1.0, 3.0) == pytest.approx(0.3, rel=1e-6)
