"""
The heading-free output needs an IMU sample (red team N1).

After a reset in a long saturated run the fixes start the heading-free filter while the
IMU's samples are not taken (`imu_guard`): ``Initializer.last_imu`` is None.  The output
row read its rate from it and raised a TypeError out of ``add_imu`` (through the rest-noise
speed test) and ``output_row``; with ``init.heading_deg`` set, replay ended with a
traceback.  Now there is no output until the first sample: ``has_output`` False, and
``output_row``, ``nav_state`` and ``covariance`` None, the status WAITING.
"""

from engine_chaos import _fix, _G, _ZERO, clean, CONFIG, DT
from gnss_ins_fusion.core.config import engine_config
from gnss_ins_fusion.core.engine.ins_engine import InsEngine
from gnss_ins_fusion.core.init.alignment import AlignmentStatus
from gnss_ins_fusion.core.init.initializer import Initializer
import pytest


def _fixes_only(ini, t0, n=20):
    for k in range(n):
        ini.add_measurement(_fix(t0 + 0.1 * k))
    return t0 + 0.1 * (n - 1)


def test_a_heading_free_filter_without_an_imu_sample_has_no_output():
    eng = InsEngine(engine_config(CONFIG))
    ini = Initializer(eng.cfg, eng.idx)
    t = _fixes_only(ini, 10.0)
    assert ini.free is not None and ini.last_imu is None   # the state N1 reached
    assert not ini.has_output and ini.status is AlignmentStatus.WAITING
    assert ini.output_row(t) is None
    assert ini.nav_state(t) is None
    assert ini.covariance(t) is None
    ini.add_imu(t + DT, _ZERO, _G)
    assert ini.has_output
    assert ini.output_row(t + DT) is not None and ini.covariance(t + DT) is not None


def test_the_engine_after_a_reset_on_fixes_alone_neither_raises_nor_outputs():
    eng = InsEngine(engine_config(CONFIG))
    t, _ = clean(eng, 100.0, 5.0)
    assert eng.kf is not None
    eng.reset('test: no IMU sample after it')
    eng.propagator.last = None       # (as after a reset for a clock that went back)
    _fixes_only(eng.initializer, t)
    assert eng.initializer.free is not None
    assert not eng.has_output
    assert eng.output_row() is None and eng.nav_state() is None and eng.covariance() is None
    # the next sample is taken, and the outputs agree with has_output from then on
    assert eng.add_imu(t + 2.0, _ZERO, _G)
    assert eng.has_output == (eng.output_row() is not None)


def test_the_state_guard_catches_numerical_errors_only(monkeypatch):
    # what the README says of `state_guard`: a numerical error resets, any other goes on
    eng = InsEngine(engine_config(CONFIG))

    def broken(*_):
        raise TypeError('a programming error')
    monkeypatch.setattr(eng.initializer, 'add_imu', broken)
    with pytest.raises(TypeError):
        eng.add_imu(1.0, _ZERO, _G)
    assert eng.counters['numerical_errors'] == 0

    def blown_up(*_):
        raise OverflowError('a state out of bounds')
    monkeypatch.setattr(eng.initializer, 'add_imu', blown_up)
    assert eng.add_imu(1.01, _ZERO, _G) is False
    assert eng.counters['numerical_errors'] == 1
