"""IMU-GNSS time offset: the configured correction (its sign) and the online estimate."""

import math

from gnss_ins_fusion.analysis import evaluation
from gnss_ins_fusion.core.aiding.gnss import GnssPosition, GnssVelocity
from gnss_ins_fusion.core.config import engine_config
from gnss_ins_fusion.core.engine import runner
from gnss_ins_fusion.core.engine.ins_engine import InsEngine
from gnss_ins_fusion.core.engine.time_offset import MOVE_LIMIT, TimeOffset
from gnss_ins_fusion.core.nav.imu_grades import preset
from gnss_ins_fusion.msgs.health import engine_status
from gnss_ins_fusion.sim.experiment import gnss_measurements
from gnss_ins_fusion.sim.gnss_sim import GnssConfig, simulate_gnss
from gnss_ins_fusion.sim.imu_sim import simulate_imu
from gnss_ins_fusion.sim.scenarios import car_drive
import numpy as np
import pytest

EVAL_FROM = 200.0          # [s] after any correction has been applied (and a restart)


@pytest.fixture(scope='module')
def drive():
    truth = car_drive(duration=300.0, rate=50.0)
    gnss = simulate_gnss(truth, GnssConfig(rate=1.0, sigma_h=1.5, sigma_v=3.0, sigma_vel=0.1),
                         seed=11)
    imu = simulate_imu(truth, preset('industrial'), seed=3)
    return truth, imu, gnss, {}


def run(drive, offset, params=None):
    """
    Run with every GNSS stamp taken on a clock ``offset`` behind the IMU's.

    t_imu = t_gnss + offset: the GNSS stamp is the truth time minus the offset.  Returns the
    engine and the horizontal RMSE from `EVAL_FROM` on (each run once per module).
    """
    truth, imu, gnss, cache = drive
    key = repr((offset, sorted((params or {}).items())))
    if key in cache:
        return cache[key]
    meas = gnss_measurements(gnss)
    for _, m in meas:
        m.time -= offset
    eng = InsEngine(engine_config(dict({'imu.grade': 'industrial', 'nhc.enable': True},
                                       **(params or {}))))
    sol = runner.run(eng, imu.t, imu.gyro, imu.accel, meas, interval=0.1)
    cache[key] = eng, evaluation.evaluate(sol, truth, t_start=EVAL_FROM).horiz_rmse_m
    return cache[key]


def test_configured_offset_sign():
    """t_imu = t_gnss + gnss.time_offset: a stamp moves once, a replayed one not again."""
    tof = TimeOffset(engine_config({'gnss.time_offset': 4.6}))
    fix = GnssPosition(10.0, 0.7, 0.2, 10.0, np.eye(3))
    tof.correct(fix)
    assert fix.time == pytest.approx(14.6)
    tof.correct(fix)
    assert fix.time == pytest.approx(14.6)
    assert tof.report() == (4.6, pytest.approx(math.nan, nan_ok=True), 'configured')


def test_configured_offset_restores_the_accuracy(drive):
    eng, _ = run(drive, 0.0)
    assert eng.time_offset.n_applied == 0
    # like with like: with the estimate on, the fixes' R carries its uncertainty
    # (`TimeOffset.inflate`), which the configured offset with the estimate off does not
    _, base = run(drive, 0.0, {'gnss.time_offset_estimate': 'off'})
    _, right = run(drive, 0.3, {'gnss.time_offset': 0.3, 'gnss.time_offset_estimate': 'off'})
    _, none = run(drive, 0.3, {'gnss.time_offset_estimate': 'off'})
    # measured: 0.399 m, the same to the last digit with the right sign; 0.3 s left: ~5 m
    assert right == pytest.approx(base, rel=1e-6)
    assert none > 3.0 * base


@pytest.mark.parametrize('offset', [0.3, 4.6])
def test_online_estimate_finds_and_applies_the_offset(drive, offset):
    """
    IMU clock ahead of the GNSS clock by 0.3 s and 4.6 s (the real rover's), 1 Hz GNSS.

    The fixes of the 4.6 s case arrive 4.6 s after their stamps, which the clock
    realignment (`clock_lead`) takes at once (`test_fixes_that_stay_behind_realign_the_clock`);
    a ``filter.max_lead`` above it leaves it to the online estimate's wide search.
    """
    _, base = run(drive, 0.0)
    eng, rmse = run(drive, offset, {'filter.max_lead': 10.0})
    est, sigma, source = eng.time_offset.report()
    # measured: 0.297 and 4.597 s, sigma 0.023 s; RMSE 0.436 and 0.459 m against 0.392 m
    # (with the restart after a 0.3 s correction before: 0.268 s, 0.437 m)
    assert source == 'applied'
    assert abs(est - offset) < 0.1              # a tenth of the GNSS interval
    assert abs(est - offset) < 4.0 * sigma + 0.02
    assert rmse < 1.25 * base
    # 0.3 s: the solution moves with the clock (no restart); 4.6 s: the one restart
    assert eng.counters['resets'] == (0 if offset < MOVE_LIMIT else 1)
    assert eng.time_offset.n_applied >= 1
    assert eng.counters['gnss_clock_realigned'] == 0


def test_fixes_that_stay_behind_realign_the_clock(drive):
    """Fixes arriving 4.6 s after their stamps: a clock offset, realigned from the first fixes."""
    _, base = run(drive, 0.0)
    eng, rmse = run(drive, 4.6)
    est, sigma, source = eng.time_offset.report()
    # measured: in force 4.60 s, reported 4.597 +- 0.023 s (the online estimate after it);
    # RMSE 0.486 m against 0.392 m, no restart
    assert eng.counters['gnss_clock_realigned'] == 1
    assert source == 'realigned' and eng.time_offset.n_applied == 0
    assert eng.time_offset.applied == pytest.approx(4.6, abs=0.02)
    assert abs(est - 4.6) < 4.0 * sigma + 0.02
    assert rmse < 1.25 * base
    assert eng.counters['resets'] == 0


def test_no_offset_is_not_applied(drive):
    eng, _ = run(drive, 0.0)
    est, sigma, source = eng.time_offset.report()
    assert source == 'estimated' and eng.time_offset.n_applied == 0
    assert abs(est) < 0.05 and sigma < 0.05
    assert eng.counters['resets'] == 0


def test_straight_drive_gives_no_confident_estimate():
    """No turn, no information: the sigma says so and nothing is applied."""
    tof = TimeOffset(engine_config({}))
    for k in range(100 * 120):
        t = k / 100.0
        tof.add_imu(t, (0.0, 0.0, 1e-5), (0.0, 0.0, -9.8))
        if k % 100 == 0:
            tof.take(GnssVelocity(t - 1.0, [10.0, 0.0, 0.0], np.eye(3) * 0.01))
    est, sigma, _ = tof.report()
    assert tof.n_applied == 0
    assert not sigma < 0.5


def test_reported_in_diagnostics_and_summary(drive):
    eng, _ = run(drive, 4.6)
    _, _, values = engine_status(eng, eng.time, last_fix_time=eng.time)
    assert float(values['gnss_time_offset_s']) == pytest.approx(4.6, abs=0.1)
    assert values['gnss_time_offset_source'] == 'realigned'
    assert float(values['gnss_time_offset_sigma_s']) < 0.05
    assert values['mount_estimated'] == 'yes'
    assert len(values['mount_rpy_deg'].split()) == 3
    doc = eng.time_offset.summary()
    assert doc['corrections'] == 0 and doc['in_force_s'] == pytest.approx(4.6, abs=0.1)
    assert doc['source'] == 'realigned' and doc['sigma_s'] < 0.05
    assert eng.mounting.summary()['estimated'] is True
