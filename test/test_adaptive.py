"""
Adaptive process noise, lock-out recovery and plausible position resets (issue 15).

Unit tests of `core.filter.adaptive` and `core.engine.lockout`, then engine-level runs on
the simulator with small local glitch injection: a 707 m spike, a 30 m spike after a 1 s IMU
dropout, 50 m steps for 10 s and 15 s of null-island fixes, parked and driving: the fused
position never moves more than 5 m from the truth and the health warns while the GNSS
disagrees.
"""

import dataclasses
import math

from gnss_ins_fusion.core.aiding.gnss import GnssPosition
from gnss_ins_fusion.core.config import engine_config
from gnss_ins_fusion.core.engine import lockout
from gnss_ins_fusion.core.engine.ins_engine import InsEngine
from gnss_ins_fusion.core.filter.adaptive import AdaptConfig, QAdapter
from gnss_ins_fusion.core.nav import earth
from gnss_ins_fusion.core.nav.attitude import quat_to_euler
from gnss_ins_fusion.core.nav.imu_grades import preset
from gnss_ins_fusion.core.nav.state import NavState
from gnss_ins_fusion.core.params import validate
from gnss_ins_fusion.msgs import node_state
from gnss_ins_fusion.msgs.health import engine_status
from gnss_ins_fusion.sim import scenarios
from gnss_ins_fusion.sim.experiment import gnss_measurements
from gnss_ins_fusion.sim.gnss_sim import GnssConfig, simulate_gnss
from gnss_ins_fusion.sim.imu_sim import simulate_imu
import numpy as np
import pytest

from sim_helpers import P0_BASIC


@dataclasses.dataclass
class _Rec:
    kind: str
    time: float
    nis: float
    dof: int = 3
    threshold: float = 16.27


def _adapter(**changes):
    cfg = AdaptConfig.from_params(validate({})[0])
    return QAdapter(dataclasses.replace(cfg, **changes))


def _feed(ad, nis_of, t0, t1, rate=10.0, kinds=('gnss_pos', 'gnss_vel')):
    for t in np.arange(t0, t1, 1.0 / rate):
        for k in kinds:
            ad.add(_Rec(k, float(t), nis_of(k, t)))


def test_adapter_holds_on_a_consistent_filter_grows_bounded_and_decays():
    rng = np.random.default_rng(1)
    ad = _adapter()
    _feed(ad, lambda k, t: rng.chisquare(3), 0.0, 300.0)
    assert ad.scale == 1.0                            # chi-square(3) NIS: left alone
    r, n = ad.window.ratio('gnss_vel')
    assert 0.7 < r < 1.3 and 299 <= n <= 301          # 30 s at 10 Hz
    _feed(ad, lambda k, t: 4.0 * rng.chisquare(3), 300.0, 330.0)
    assert 1.0 < ad.scale < 2.0 ** (30.0 / 10.0) + 1e-9     # rate limited (doubling 10 s)
    _feed(ad, lambda k, t: 4.0 * rng.chisquare(3), 330.0, 900.0)
    assert ad.scale == 25.0 and ad.at_bound           # bounded
    _feed(ad, lambda k, t: 0.3 * rng.chisquare(3), 900.0, 1500.0)
    assert ad.scale == 1.0 and not ad.at_bound        # back to the configured noise
    # raised, then consistent again (NIS/dof ~ 1, inside the dead band): relaxes back to 1
    _feed(ad, lambda k, t: 4.0 * rng.chisquare(3), 1500.0, 1560.0)
    raised = ad.scale
    _feed(ad, lambda k, t: rng.chisquare(3), 1560.0, 2400.0)
    assert raised > 4.0 and ad.scale == 1.0


def test_adapter_ignores_glitches_and_disagreeing_kinds():
    rng = np.random.default_rng(2)
    ad = _adapter()
    # a huge outlier every second (1 in 10): clipped at 3 per dof, r ~ 1.2: held
    _feed(ad, lambda k, t: 1e6 if abs(t % 1.0) < 1e-6 else rng.chisquare(3), 0.0, 200.0)
    assert ad.scale == 1.0
    # positions 4x optimistic, velocities consistent-to-low: R is wrong, not Q: held
    ad = _adapter()
    _feed(ad, lambda k, t: rng.chisquare(3) * (4.0 if k == 'gnss_pos' else 0.5),
          0.0, 300.0)
    assert ad.scale == 1.0
    # switched off: only the window is kept
    ad = _adapter(enable=False)
    _feed(ad, lambda k, t: 5.0 * rng.chisquare(3), 0.0, 100.0)
    assert ad.scale == 1.0 and ad.window.ratio('gnss_vel')[0] > 3.0


def _fixes(offsets, t0=0.0, dt=1.0, var=1.0, null=False):
    return tuple((t0 + dt * i, tuple(z), (var,) * 3, null) for i, z in enumerate(offsets))


def test_reset_verdict():
    rng = np.random.default_rng(3)
    noise = rng.normal(0.0, 1.0, (30, 3))
    anchor = (-1.0, (0.0, 0.0, 0.0))
    step = [np.array([50.0, 0.0, 0.0]) + e for e in noise]
    v = lockout.reset_verdict
    # never one fix, never null island
    assert v(anchor, _fixes(step[:1]), 10, 0.1, 20.0) == (False, 'too few fixes')
    assert v(anchor, _fixes(step[:10], null=True), 10, 0.1, 20.0) == (False, 'null island fix')
    # a jump the INS did not make: held until the fixes agree for the confirmation time
    assert v(anchor, _fixes(step[:10]), 10, 0.1, 20.0) == (False, 'jump the INS did not make')
    assert v(anchor, _fixes(step[:21]), 10, 0.1, 20.0) == (True, 'confirmed')
    # fixes scattered over 100 m do not form a cluster
    scatter = [e * 40.0 for e in noise]
    assert v(anchor, _fixes(scatter[:21]), 10, 0.1, 20.0)[0] is False
    # the INS drifting away at 1.5 m/s (its velocity wrong): followed at once
    drift = [np.array([1.5 * (i + 3), 0.0, 0.0]) + e for i, e in enumerate(noise)]
    assert v(anchor, _fixes(drift[:10], t0=2.0), 10, 0.5, 20.0) == (True, 'drift')
    # fixes moving at 30 m/s against a parked INS: not a position
    fast = [np.array([30.0 * i, 0.0, 0.0]) + e for i, e in enumerate(noise)]
    assert v(anchor, _fixes(fast[:21]), 10, 0.1, 20.0) == (False, 'fixes move unlike the INS')


def test_reset_verdict_does_not_take_a_jump_for_a_drift_whatever_the_covariance():
    # a 30 m jump of fixes with an unknown or zero covariance (the 5 m default, variance 25):
    # main took it for a drift and reset onto it after 10 fixes; it must wait for the
    # confirmation time like any jump the INS did not make
    rng = np.random.default_rng(5)
    noise = rng.normal(0.0, 0.5, (30, 3))
    anchor = (-1.0, (0.0, 0.0, 0.0))
    v = lockout.reset_verdict
    jump = [np.array([30.0, 0.0, 0.0]) + e for e in noise]
    assert v(anchor, _fixes(jump[:10], var=25.0), 10, 0.5, 20.0) == (
        False, 'jump the INS did not make')
    assert v(anchor, _fixes(jump[:21], var=25.0), 10, 0.5, 20.0) == (True, 'confirmed')
    # a real drift at 1.5 m/s with the same default covariance is still followed at once
    drift = [np.array([1.5 * (i + 3), 0.0, 0.0]) + e for i, e in enumerate(noise)]
    assert v(anchor, _fixes(drift[:10], t0=2.0, var=25.0), 10, 0.5, 20.0) == (True, 'drift')


def test_tracker_inflates_then_realigns_or_reports():
    cfg = lockout.LockoutConfig(True, 5.0, 0.8, 10, 20.0)
    tr = lockout.RejectionTracker(cfg)
    acts = [tr.add('gnss_vel', 0.1 * i, False, 30.0) for i in range(10)]     # 10 Hz
    assert acts[:9] == [None] * 9 and acts[9] == ('inflate', 30.0)
    acts = [tr.add('gnss_vel', 1.0 + 0.1 * i, False, 30.0) for i in range(10)]
    assert acts[9] == ('realign', None)
    # NHC rejected while GNSS is accepted: its model is wrong, reported
    tr = lockout.RejectionTracker(cfg)
    out = []
    for i in range(40):
        t = 0.1 * i
        tr.add('gnss_pos', t, True, 1.0)
        out.append(tr.add('nhc', t, False, 1e3))
    assert ('inflate', lockout.MAX_INFLATE) in out and ('model', None) in out
    assert ('realign', None) not in out
    # NHC rejected in a GNSS outage: inflated again, never aligned (no output until GNSS);
    # with GNSS arriving and rejected too, the filter is wrong: aligned again
    tr = lockout.RejectionTracker(cfg)
    out = [tr.add('nhc', 0.1 * i, False, 1e3) for i in range(200)]
    assert out.count(('inflate', lockout.MAX_INFLATE)) >= 3 and ('realign', None) not in out
    tr = lockout.RejectionTracker(cfg)
    out = []
    for i in range(40):
        tr.add('gnss_pos', 0.1 * i, False, 1.0)
        out.append(tr.add('nhc', 0.1 * i, False, 1e3))
    assert ('realign', None) in out
    # 1 Hz: five seconds in a row
    tr = lockout.RejectionTracker(cfg)
    acts = [tr.add('gnss_vel', float(i), False, 9.0) for i in range(7)]
    assert acts[:5] == [None] * 5 and acts[5] == ('inflate', 9.0)
    # mostly accepted: nothing
    tr = lockout.RejectionTracker(cfg)
    assert all(tr.add('odom', 0.1 * i, i % 3 == 0, 5.0) is None for i in range(100))


# ---------------------------------------------------------------------- engine level
def _scenario(kind):
    if kind == 'parked':
        truth = scenarios.static(duration=70.0, rate=100.0)
    else:
        truth = scenarios.car_drive(duration=70.0, rate=100.0)
    imu = simulate_imu(truth, preset('industrial'), seed=11)
    gnss = simulate_gnss(truth, GnssConfig(rate=1.0, sigma_h=1.0, sigma_v=2.0), seed=12)
    return truth, imu, gnss_measurements(gnss)


@pytest.fixture(scope='module', params=['parked', 'driving'])
def scenario(request):
    return _scenario(request.param)


def _shift(m, truth, d_ned):
    k = int(np.argmin(np.abs(truth.t - m.time)))
    lat, lon, h = earth.ned_to_lla(np.asarray(d_ned, dtype=float) + earth.lla_to_ned(
        m.lat, m.lon, m.h, truth.lat[k], truth.lon[k], truth.h[k]),
        truth.lat[k], truth.lon[k], truth.h[k])
    return GnssPosition(m.time, float(lat), float(lon), float(h), m.cov_ned)


def _glitch(meas, truth, what):
    out = []
    for a, m in meas:
        if isinstance(m, GnssPosition):
            t = m.time
            if what == 'spike' and abs(t - 30.0) < 0.01:
                m = _shift(m, truth, (500.0, 500.0, 0.0))            # 707 m
            elif what == 'dropout_spike' and abs(t - 31.0) < 0.01:
                m = _shift(m, truth, (30.0, 0.0, 0.0))
            elif what == 'step' and 30.0 <= t < 40.0:
                m = _shift(m, truth, (50.0, 0.0, 0.0))
            elif what == 'null_island' and 30.0 <= t < 45.0:
                m = GnssPosition(t, 0.0, 0.0, 0.0, m.cov_ned)
        out.append((a, m))
    return out


def _run(truth, imu, meas, dropout=None):
    """Start at 5 s from the truth; return (engine, max error [m], warned while glitching)."""
    eng = InsEngine(engine_config({'imu.grade': 'industrial'}))
    k0 = int(np.searchsorted(imu.t, 5.0))
    eng.add_imu(imu.t[k0], imu.gyro[k0], imu.accel[k0])
    eng.initialize(NavState(t=truth.t[k0], lat=truth.lat[k0], lon=truth.lon[k0],
                            h=truth.h[k0], vel_ned=truth.vel_ned[k0],
                            quat_nb=truth.quat_nb[k0]), P0_BASIC)
    meas = sorted(((a, m) for a, m in meas if m.time > truth.t[k0]), key=lambda x: x[0])
    j, worst, warned = 0, 0.0, set()
    for k in range(k0 + 1, len(imu.t)):
        t = imu.t[k]
        while j < len(meas) and meas[j][0] <= t:
            eng.add_measurement(meas[j][1])
            j += 1
        if dropout is not None and dropout[0] <= t < dropout[1]:
            continue
        eng.add_imu(t, imu.gyro[k], imu.accel[k])
        if k % 10 == 0:
            assert eng.kf is not None, eng.degraded
            n = eng.nav_state()
            d = earth.lla_to_ned(n.lat, n.lon, n.h, truth.lat[k], truth.lon[k], truth.h[k])
            worst = max(worst, math.hypot(d[0], d[1]))
            if eng.health.warning is not None:
                warned.add(int(t))
    return eng, worst, warned


@pytest.mark.parametrize('what', ['spike', 'dropout_spike', 'step', 'null_island'])
def test_glitches_never_move_the_solution(scenario, what):
    truth, imu, meas = scenario
    # parked: 1 s without IMU (bridged with the last rates); driving: 0.4 s (integrated over
    # the long interval; bridging 1 s of a manoeuvre with held rates costs 15 m by itself)
    dropout = None
    if what == 'dropout_spike':
        dropout = (29.0, 30.0) if not np.abs(truth.vel_ned).max() else (29.6, 30.0)
    eng, worst, warned = _run(truth, imu, _glitch(meas, truth, what), dropout)
    c = eng.counters
    assert worst < 5.0, (what, worst)
    assert c['watchdog_position_resets'] == 0 and c['resets'] == 0
    assert c['gnss_pos_rejected'] == {'spike': 1, 'dropout_spike': 1, 'step': 10,
                                      'null_island': 15}[what]
    if what in ('step', 'null_island'):
        # WARN while the fixes disagree, refused reset reported; clear again afterwards
        assert set(range(32, 40)) <= warned, sorted(warned)
        assert c['watchdog_position_reset_refused'] == 1
    assert eng.health.warning is None and not any(t > 50 for t in warned)


def test_nis_window_and_q_scale_are_exposed(scenario):
    truth, imu, meas = scenario
    eng, worst, _ = _run(truth, imu, meas)
    w = eng.health.nis_window
    assert set(w) >= {'gnss_pos', 'gnss_vel'}
    for kind in ('gnss_pos', 'gnss_vel'):
        r, n = w[kind]
        assert 0.3 < r < 2.0 and 29 <= n <= 31      # 1 Hz, 30 s window
    assert eng.health.q_scale == 1.0 and worst < 3.0


def _wrong_heading_run(params=None):
    """Drive started with the heading 20 deg wrong and a 0.1 deg sigma; return the engine."""
    truth, imu, meas = _scenario('driving')
    k0 = int(np.searchsorted(imu.t, 5.0))
    yaw = math.radians(20.0)
    w0, v0 = math.cos(yaw / 2), np.array([0.0, 0.0, math.sin(yaw / 2)])
    w1, v1 = truth.quat_nb[k0, 0], truth.quat_nb[k0, 1:]
    # q_rot (x) q: the body turned by 20 deg about the down axis
    q = np.concatenate([[w0 * w1 - v0 @ v1], w0 * v1 + w1 * v0 + np.cross(v0, v1)])
    P0 = P0_BASIC.copy()
    P0[8, 8] = math.radians(0.1) ** 2
    eng = InsEngine(engine_config(dict({'imu.grade': 'industrial'}, **(params or {}))))
    eng.add_imu(imu.t[k0], imu.gyro[k0], imu.accel[k0])
    eng.initialize(NavState(t=truth.t[k0], lat=truth.lat[k0], lon=truth.lon[k0],
                            h=truth.h[k0], vel_ned=truth.vel_ned[k0], quat_nb=q), P0)
    meas = sorted(((a, m) for a, m in meas if m.time > truth.t[k0]), key=lambda x: x[0])
    j = 0
    for k in range(k0 + 1, len(imu.t)):
        while j < len(meas) and meas[j][0] <= imu.t[k]:
            eng.add_measurement(meas[j][1])
            j += 1
        eng.add_imu(imu.t[k], imu.gyro[k], imu.accel[k])
    return eng, truth


def _heading_error(eng, truth):
    """Heading error [deg] at the end of the run, wrapped to (-180, 180]."""
    d = quat_to_euler(eng.nav_state().quat_nb)[2] - truth.euler[-1, 2]
    return math.degrees(math.atan2(math.sin(d), math.cos(d)))


def test_gnss_velocity_lockout_is_inflated_then_realigned():
    """
    Velocities rejected for a wrong, overconfident heading: inflated, then aligned again.

    The inflation (velocity and attitude, by the factor the NIS asks for) lets velocities
    in, but a 20 deg heading error is beyond it and the velocities are locked out again: the
    engine aligns again (reason key 'sustained gnss_vel rejection') and navigates with the
    right heading within a second.  Without the lock-out detection (and without the position
    reset of a diverged INS, which recovers it otherwise) it never recovers.
    """
    eng, truth = _wrong_heading_run()
    c = eng.counters
    assert c['gnss_vel_lockout_inflations'] == 1 and c['gnss_vel_lockout_resets'] == 1
    assert c['resets'] == 1 and eng.status.name == 'NAVIGATING'
    steps = [(s, r) for _, s, r in eng.recoveries]
    assert [s for s, _ in steps][-2:] == ['inflate', 'navigating again']
    assert steps[-1][1].endswith('(sustained gnss_vel rejection)')
    assert abs(_heading_error(eng, truth)) < 2.0
    assert eng.health.nis_window['gnss_vel'][0] < 2.0
    stuck, _ = _wrong_heading_run({'lockout.enable': False, 'filter.reset_after_rejections': 0})
    assert stuck.counters['resets'] == 0
    assert abs(_heading_error(stuck, truth)) > 5.0
    # with the lock-out off, the fixes the diverging INS leaves behind agree with each other:
    # the position reset moves position and velocity onto them and frees the attitude
    # (int12 refused it, 'fixes move unlike the INS', and stayed 20 deg off)
    reset, _ = _wrong_heading_run({'lockout.enable': False})
    assert reset.counters['resets'] == 0 and reset.counters['watchdog_position_resets'] >= 1
    assert abs(_heading_error(reset, truth)) < 2.0


def _gait(speed, force_std, share, n=120, seed=0):
    rng = np.random.default_rng(seed)
    g = lockout.GaitCheck()
    verdicts = [g.add(0.1 * k, speed, 9.8 + rng.normal(0.0, force_std), k % 10 < 10 * share)
                for k in range(n)]
    return any(verdicts)


def test_gait_check_tells_a_walk_from_a_car():
    # the walk (walk_0827 under vehicle.kind ground): 1.4 m/s, |f| spread 0.7-1.6, 29% rejected
    assert _gait(1.4, 1.0, 0.3)
    # a car: faster, or smooth, or its NHC accepted; and never before a full window
    assert not _gait(9.0, 1.0, 0.3)
    assert not _gait(1.4, 0.3, 0.3)
    assert not _gait(1.4, 1.0, 0.1)
    assert not _gait(1.4, 1.0, 1.0, n=99)
    assert _gait(1.4, 1.0, 1.0, n=100)


def test_a_walk_under_nhc_aligns_again_as_a_pedestrian_and_says_so():
    """Found a walk: NHC off, no course heading, the engine aligns again; WARN with the hint."""
    eng = InsEngine(engine_config({}))
    assert eng.cfg.nhc_enable and eng.cfg.course_heading
    eng.add_imu(1.0, [0, 0, 0], [0, 0, -9.8])
    eng.initialize(NavState(t=1.0, lat=0.7, lon=0.2, h=250.0, vel_ned=np.array([1.4, 0, 0]),
                            quat_nb=np.array([1.0, 0, 0, 0])), np.eye(15) * 1e-2)
    lockout.not_ground(eng)
    eng.add_imu(1.01, [0, 0, 0], [0, 0, -9.8])          # the deferred reset
    assert eng.kf is None and eng.counters['motion_not_ground'] == 1
    assert not eng.cfg.nhc_enable and not eng.constraints.cfg.nhc_enable
    assert not eng.initializer.cfg.course_heading
    assert eng.degraded is None          # a new normal, not a fault to recover from
    state = node_state.node_state(eng, 0.0, 0.5, 5.0, 5.0, None)
    assert state[:2] == (1, 'not a ground vehicle')
    assert 'set vehicle.kind: pedestrian' in state[2]
    level, message, _ = engine_status(eng, 1.01, 1.0)
    assert level == 1 and message.startswith(lockout.NOT_GROUND)
