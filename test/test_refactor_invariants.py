"""
Work saved or merged without changing a result: the levelling span, q_fix, the node state.

`MotionLevel.fresh` finds the GNSS span `level` then uses (found once, not twice);
`Nominal.inject` stops turning the mounting-yaw check's q_fix once the check has decided
(it is read only while the check is undecided, `Nominal.add_free_increment`);
`health.with_node_state` is the one rule of the node's report and the replay's.
"""

import math

from gnss_ins_fusion.core.aiding.gnss import GnssVelocity
from gnss_ins_fusion.core.engine.nominal import Nominal
from gnss_ins_fusion.core.init.motion_level import MotionLevel
from gnss_ins_fusion.core.nav.state import NavState, StateIndex
from gnss_ins_fusion.msgs.health import with_node_state
import numpy as np


def _motion(n_imu=300, rate=100.0):
    """Return a MotionLevel fed 3 s of a car accelerating at 1 m/s^2, and 5 Hz velocities."""
    ml = MotionLevel(True, math.radians(3.0), 1e-4)
    for k in range(n_imu):
        ml.add(k / rate, (0.0, 0.0, 0.01), (1.0, 0.05, -9.81))
    vels = [GnssVelocity(0.2 * k, np.array([2.0 + 0.2 * k, 0.0, 0.0]), np.eye(3) * 0.01)
            for k in range(15)]
    return ml, vels


def test_level_takes_the_span_fresh_found(monkeypatch):
    """After fresh(), level() finds no span of its own and levels exactly as without."""
    ml, vels = _motion()
    twin, _ = _motion()
    assert ml.fresh(vels)
    calls = []
    real = MotionLevel.span
    monkeypatch.setattr(MotionLevel, 'span', lambda self, v: calls.append(1) or real(self, v))
    got = ml.level(vels)
    assert calls == []
    assert twin.level(vels) == got and got[3]             # bit-identical, compensated
    assert len(calls) == 1                                 # the twin found its own


def test_a_stale_span_is_not_taken(monkeypatch):
    """A sample or velocity added after fresh(): level() finds the span anew."""
    ml, vels = _motion()
    assert ml.fresh(vels[:-1])
    ml.add(3.0, (0.0, 0.0, 0.01), (1.0, 0.05, -9.81))
    calls = []
    real = MotionLevel.span
    monkeypatch.setattr(MotionLevel, 'span', lambda self, v: calls.append(1) or real(self, v))
    twin, _ = _motion()
    twin.add(3.0, (0.0, 0.0, 0.01), (1.0, 0.05, -9.81))
    assert ml.level(vels) == twin.level(vels)
    assert len(calls) == 2
    # taken once only: the next level() finds it again
    ml.level(vels)
    assert len(calls) == 3


def _nominal():
    nav = NavState(t=0.0, lat=0.7, lon=0.2, h=100.0, vel_ned=np.array([10.0, 0.0, 0.0]),
                   quat_nb=np.array([1.0, 0.0, 0.0, 0.0]))
    return Nominal(nav)


def _update(idx, yaw=0.01):
    dx = np.zeros(idx.dim)
    dx[idx.ATT] = (0.001, -0.002, yaw)
    return dx


def test_q_fix_follows_until_the_check_has_decided():
    """Before the check and while it runs q_fix turns; once it has decided it stays."""
    idx = StateIndex.build(mounting=2)
    nom = _nominal()
    nom.inject(_update(idx), idx)                  # before the check begins: follows
    first = nom.att_fix
    assert first != (1.0, 0.0, 0.0, 0.0)
    nom.dv_free = (0.0, 0.0)                        # the check begins (`Mounting.check_yaw`)
    nom.inject(_update(idx), idx)
    running, rows = nom.att_fix, nom.fix_rows
    assert running != first
    nom.dv_free = None                              # decided
    nom.inject(_update(idx), idx)
    assert nom.att_fix == running and nom.fix_rows == rows
    # a checkpoint taken while it ran brings it back with it
    saved = _nominal()
    saved.dv_free = (0.0, 0.0)
    saved.inject(_update(idx), idx)
    nom.load(saved.save())
    nom.inject(_update(idx), idx)
    assert nom.att_fix != saved.att_fix
    # the rest of the update as before: the attitude still turns
    assert nom.pva[6:10] != saved.pva[6:10]


def test_q_fix_is_not_kept_without_mounting_states():
    """No MOUNT states: the check never runs, q_fix stays the identity."""
    idx = StateIndex.build()
    nom = _nominal()
    nom.inject(_update(idx), idx)
    assert nom.att_fix == (1.0, 0.0, 0.0, 0.0)


def test_node_state_sets_the_level_when_at_least_as_bad():
    """The node's state over the engine's status (the node's report and the replay's)."""
    values = {}
    assert with_node_state(1, 'aligning', values, (2, 'lost', 'no IMU for 2.0 s')) == (
        2, 'lost: no IMU for 2.0 s')
    assert values == {'state': 'lost'}
    assert with_node_state(1, 'aligning', values, (1, 'recovered', 'recovered')) == (
        1, 'recovered')
    assert with_node_state(2, 'covariance error', values, (0, 'ok', 'ok')) == (
        2, 'covariance error')
    assert values == {'state': 'ok'}
