"""
Bad IMU streams and filter health.

Stamp outliers and clock jumps, gaps, saturation, measurements from the future, the
watchdog's checks and its recovery steps (`core.imu_guard`, `core.watchdog`, `health`).
"""

import math

from gnss_ins_fusion.core.aiding.gnss import GnssPosition
from gnss_ins_fusion.core.config import engine_config
from gnss_ins_fusion.core.engine.ins_engine import InsEngine
from gnss_ins_fusion.core.nav import earth
from gnss_ins_fusion.core.nav.imu_grades import preset
from gnss_ins_fusion.core.nav.strapdown import PVA_VEL
from gnss_ins_fusion.msgs.health import engine_status, ERROR, OK
from gnss_ins_fusion.sim import scenarios
from gnss_ins_fusion.sim.experiment import gnss_measurements
from gnss_ins_fusion.sim.gnss_sim import GnssConfig, simulate_gnss
from gnss_ins_fusion.sim.imu_sim import simulate_imu
import numpy as np
import pytest


@pytest.fixture(scope='module')
def drive():
    truth = scenarios.car_drive(duration=150.0, rate=100.0)
    imu = simulate_imu(truth, preset('industrial'), seed=3)
    gnss = simulate_gnss(truth, GnssConfig(rate=1.0), seed=4)
    return truth, imu, gnss_measurements(gnss)


def _run(drive, edit=None, params=None, t_end=None):
    """
    Run the drive through a new engine.

    ``edit(k, t, w, f)`` returns the samples to feed in place of sample k (a list of
    (t, w, f)), or None for the sample itself.
    """
    truth, imu, meas = drive
    p = {'imu.grade': 'industrial'}
    p.update(params or {})
    e = InsEngine(engine_config(p))
    meas = sorted(meas, key=lambda m: m[0])
    j = 0
    for k in range(len(imu.t)):
        t = float(imu.t[k])
        if t_end is not None and t > t_end:
            break
        while j < len(meas) and meas[j][0] <= t:
            e.add_measurement(meas[j][1])
            j += 1
        samples = edit(k, t, imu.gyro[k], imu.accel[k]) if edit else None
        for s in ([(t, imu.gyro[k], imu.accel[k])] if samples is None else samples):
            e.add_imu(*s)
    return e


def _horizontal_error(e, truth):
    n = e.nav_state()
    k = int(np.argmin(np.abs(truth.t - n.t)))
    d = earth.lla_to_ned(n.lat, n.lon, n.h, truth.lat[k], truth.lon[k], truth.h[k])
    return math.hypot(d[0], d[1])


@pytest.fixture(scope='module')
def clean(drive):
    return _run(drive)


def test_single_stamp_outliers_are_dropped_without_a_reset(drive, clean):
    # one sample stamped an hour ahead, one 100 s back: each is held, then dropped when the
    # next sample follows the old stream
    def edit(k, t, w, f):
        if k == 6000:
            return [(t + 3600.0, w, f)]
        if k == 8000:
            return [(t - 100.0, w, f)]
        return None
    e = _run(drive, edit)
    c = e.counters
    assert c['imu_stamp_outliers'] == 2 and c['resets'] == 0 and c['imu_time_jumps'] == 0
    assert c['imu'] == clean.counters['imu'] - 2
    assert abs(_horizontal_error(e, drive[0]) - _horizontal_error(clean, drive[0])) < 0.05


def test_sim_time_reset_realigns_and_reports_degraded(drive):
    truth, imu, meas = drive
    e = _run(drive, t_end=100.0)
    assert e.status.name == 'NAVIGATING'
    # the clock restarts at 20 s (a looped bag): held, confirmed by the next sample, reset
    k0 = int(np.searchsorted(imu.t, 20.0))
    e.add_imu(imu.t[k0], imu.gyro[k0], imu.accel[k0])
    assert e.counters['resets'] == 0
    e.add_imu(imu.t[k0 + 1], imu.gyro[k0 + 1], imu.accel[k0 + 1])
    assert e.counters['resets'] == 1 and e.counters['imu_time_jumps'] == 1
    level, message, _ = engine_status(e, imu.t[k0 + 1])
    assert level == ERROR and message.startswith('degraded: aligning again after time jumped')
    # the replayed stretch from 20 s on: navigating again from the fixes, as at the start
    started = None
    j = 0
    ms = sorted((m for m in meas if m[0] > imu.t[k0 + 1]), key=lambda m: m[0])
    for k in range(k0 + 2, int(np.searchsorted(imu.t, 60.0))):
        while j < len(ms) and ms[j][0] <= imu.t[k]:
            e.add_measurement(ms[j][1])
            j += 1
        e.add_imu(imu.t[k], imu.gyro[k], imu.accel[k])
        if started is None and e.kf is not None:
            started = imu.t[k]
    assert started is not None and started - imu.t[k0] < 10.0
    assert e.degraded is None and e.recoveries[-1][1] == 'navigating again'
    assert engine_status(e, e.time, last_fix_time=e.time)[0] == OK
    assert _horizontal_error(e, truth) < 3.0


@pytest.mark.parametrize('gap, bridged, reset', [(0.1, 0, False), (2.0, 1, False),
                                                 (30.0, 1, True)])
def test_imu_gaps(drive, gap, bridged, reset):
    truth = drive[0]
    t0 = 40.0                        # driving at 15-20 m/s from here to 105 s

    def edit(k, t, w, f):
        return [] if t0 < t < t0 + gap else None
    e = _run(drive, edit)
    c = e.counters
    assert c['imu_gap'] == 1 and c['imu_gap_bridged'] == (1 if 0.5 < gap < 5.0 else 0)
    assert c['resets'] == int(reset)
    # navigating at the end in every case; after the 30 s gap on a new alignment, and the
    # solution was not extrapolated through the gap (no output until the new start)
    assert e.status.name == 'NAVIGATING'
    if reset:
        assert [r[1] for r in e.recoveries] == ['navigating again']
        # aligned again in motion (heading from the GNSS course) within 5 s of the gap
        assert t0 + gap < e.recoveries[-1][0] < t0 + gap + 5.0
    assert _horizontal_error(e, truth) < 3.0


def _static_engine(params):
    truth = scenarios.static(duration=30.0, rate=100.0)
    imu = simulate_imu(truth, preset('industrial'), seed=1)
    e = InsEngine(engine_config({'imu.grade': 'industrial', 'init.heading_deg': 0.0,
                                 **params}))
    fix = GnssPosition(0.0, truth.lat[0], truth.lon[0], truth.h[0], np.eye(3))
    return e, imu, fix


@pytest.mark.parametrize('params', [{'imu.accel_range': 4.0}, {}])
def test_saturated_samples_are_flagged_and_widen_the_covariance(params):
    def run(saturate):
        e, imu, fix = _static_engine(params)
        for k in range(len(imu.t)):
            if k % 100 == 0:
                e.add_measurement(GnssPosition(imu.t[k], fix.lat, fix.lon, fix.h, np.eye(3)))
            f = imu.accel[k].copy()
            if saturate and 2000 <= k < 2050:
                f[0] = 4.0 * 9.80665          # x at its rail (a crash, a pothole)
            e.add_imu(imu.t[k], imu.gyro[k], f)
            if saturate and k == 2049:
                return e
        return e
    sat, ref = run(True), run(False)
    # the first sample at the rail is only flagged by the range (a repeat needs two)
    assert sat.counters['imu_saturated'] == (50 if params else 49)
    assert ref.counters['imu_saturated'] == 0
    v = sat.idx.VEL
    assert sat.kf.P[v, v][0, 0] > 2.0 * ref.kf.P[v, v][0, 0]
    assert engine_status(sat, sat.time, last_fix_time=sat.time)[1].startswith('IMU saturated')


def test_measurement_from_the_future_is_rejected_not_queued(drive):
    e = _run(drive, t_end=50.0)
    m = drive[2][-2][1]
    far = GnssPosition(e.time + 100.0, m.lat, m.lon, m.h, m.cov_ned)
    e.add_measurement(far)
    assert e.counters['gnss_pos_from_future'] == 1 and not e.timeline.pending


def test_watchdog_realigns_on_a_state_that_is_not_finite(drive):
    e = _run(drive, t_end=50.0)
    p = list(e.propagator.nominal.pva)
    p[PVA_VEL.start] = math.nan                  # a numerical failure somewhere upstream
    e.propagator.nominal.pva = tuple(p)
    truth, imu, _ = drive
    k = int(np.searchsorted(imu.t, 50.0))
    for j in range(k, k + 150):        # the watchdog looks once a second
        e.add_imu(imu.t[j], imu.gyro[j], imu.accel[j])
    assert e.counters['resets'] == 1 and e.kf is None
    assert e.degraded[0] == 'navigation state not finite'


def test_watchdog_bounds_a_runaway_sigma(drive):
    e = _run(drive, t_end=50.0)
    P = e.kf.P.copy()
    p = e.idx.POS.start
    P[p, p] = 1e14                   # 10,000 km
    e.kf.P = P
    truth, imu, _ = drive
    k = int(np.searchsorted(imu.t, 50.0))
    for j in range(k, k + 150):        # the watchdog looks once a second
        e.add_imu(imu.t[j], imu.gyro[j], imu.accel[j])
    assert e.counters['covariance_bounded'] == 1 and e.counters['resets'] == 0
    assert e.kf.P[p, p] <= 0.25e10 * 1.01         # half the 100 km bound
    assert np.all(np.linalg.eigvalsh(e.kf.P) > 0.0)
    assert e.recoveries[-1][1] == 'bound'


def test_optimistic_fixes_are_reported_not_followed(drive):
    truth, imu, _ = drive
    gnss = simulate_gnss(truth, GnssConfig(rate=1.0, sigma_h=3.0, sigma_v=5.0), seed=4)
    told = gnss_measurements(gnss)
    for _, m in told:                # the driver claims 2x better than it is
        m.cov_ned = m.cov_ned / 4.0
    bad = _run((truth, imu, told))
    good = _run((truth, imu, gnss_measurements(gnss)))
    assert bad.counters['watchdog_nis_high'] >= 1
    assert bad.counters['watchdog_inflations'] == 0           # P is not the cause
    assert good.counters['watchdog_nis_high'] == good.counters['watchdog_inflations'] == 0
    assert {r[1] for r in bad.recoveries} == {'NIS high'}


def test_an_overconfident_filter_is_inflated(drive):
    # a consumer IMU configured as an industrial one, with 0.2 m fixes: P too small (GNSS
    # aiding only: NHC, on for vehicle.kind ground, holds such a filter without inflation)
    truth = drive[0]
    imu = simulate_imu(truth, preset('consumer'), seed=3)
    meas = gnss_measurements(simulate_gnss(truth, GnssConfig(rate=1.0, sigma_h=0.2,
                                                             sigma_v=0.4), seed=4))
    # (the time-offset estimate off: with it, its prior sigma x speed in the fixes' R
    # until it has an estimate, `TimeOffset.inflate`, hides the overconfidence tested here)
    off = {'gnss.time_offset_estimate': 'off'}
    e = _run((truth, imu, meas), params={'imu.grade': 'industrial', 'vehicle.kind': 'free',
                                         **off})
    assert e.counters['watchdog_inflations'] >= 1
    assert e.counters['resets'] == 0 and e.status.name == 'NAVIGATING'
    # configured as what it is, the same data raises nothing
    ok = _run((truth, imu, meas), params={'imu.grade': 'consumer', 'vehicle.kind': 'free',
                                          **off})
    assert not list(ok.recoveries)


def test_a_gap_reset_keeps_the_imu_errors(drive):
    """The biases learnt before a gap reset start the next alignment, not the preset's."""
    truth, imu, meas = drive
    e = InsEngine(engine_config({'imu.grade': 'industrial'}))
    meas = sorted(meas, key=lambda m: m[0])
    t0, gap, before, j = 40.0, 10.0, None, 0
    idx = e.idx
    sensors = list(range(idx.BG.start, idx.BA.stop))
    for k in range(len(imu.t)):
        t = float(imu.t[k])
        if t > t0 + gap + 8.0:
            break
        while j < len(meas) and meas[j][0] <= t:
            e.add_measurement(meas[j][1])
            j += 1
        if t0 < t < t0 + gap:
            if before is None:
                n = e.propagator.nominal
                before = (np.r_[n.gyro_bias, n.accel_bias], e.kf.P[np.ix_(sensors, sensors)])
            continue
        e.add_imu(t, imu.gyro[k], imu.accel[k])
    assert e.counters['resets'] == 1 and e.counters['imu_sensors_carried'] == 1
    assert e.status.name == 'NAVIGATING'
    sigma_before = np.sqrt(np.diag(before[1]))
    sigma_now = np.sqrt(np.diag(e.kf.P[np.ix_(sensors, sensors)]))
    # the accelerometer bias sigma is what it was (a fresh start: the 2 mg turn-on sigma)
    turn_on = e.cfg.accel_bias_sigma0
    assert np.all(sigma_now[3:6] <= 1.05 * sigma_before[3:6])
    assert np.all(sigma_before[3:6] < 0.7 * turn_on)
    n = e.propagator.nominal
    assert np.allclose(np.r_[n.gyro_bias, n.accel_bias], before[0], atol=3.0 * sigma_before)
    assert np.any(np.abs(before[0]) > 0.0)
