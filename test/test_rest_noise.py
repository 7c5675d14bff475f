"""The IMU's white noise as mounted, measured at rest (`core/engine/rest_noise.py`)."""

import math

from gnss_ins_fusion.core.config import engine_config
from gnss_ins_fusion.core.engine import rest_noise
from gnss_ins_fusion.core.engine.ins_engine import InsEngine
from gnss_ins_fusion.core.nav.state import NavState
import numpy as np
import pytest

DT = 0.01
G = 9.80


def _feed(rn, t, w, f, slow=True):
    changed = False
    for k in range(len(t)):
        changed |= rn.add(float(t[k]), w[k], f[k], lambda: slow)
    return changed


def _white(n, sigma_w, sigma_f, seed=0, t0=0.0):
    rng = np.random.default_rng(seed)
    t = t0 + DT * np.arange(n)
    w = 0.002 + sigma_w * rng.standard_normal((n, 3))      # a constant bias cancels
    f = np.array([0.1, -0.2, -G]) + sigma_f * rng.standard_normal((n, 3))
    return t, w, f


def test_white_noise_density_is_recovered():
    """Per-sample sigma s at interval dt is a density s^2 dt: recovered within 10 %."""
    rn = rest_noise.RestNoise()
    sw, sf = 0.02, 0.05
    t, w, f = _white(12000, sw, sf)                       # 120 s: 119 pairs
    assert _feed(rn, t, w, f)
    psd_f, psd_w = rn.psd()
    assert psd_w == pytest.approx(sw * sw * DT, rel=0.1)
    assert psd_f == pytest.approx(sf * sf * DT, rel=0.1)
    vrw, arw = rn.density_units(rn.psd())
    assert arw == pytest.approx(60 * math.degrees(sw * 0.1), rel=0.06)
    assert vrw == pytest.approx(60 * sf * 0.1, rel=0.06)


def test_needs_rest_and_enough_pairs():
    """Fewer than MIN_PAIRS pairs, a moving solution, a turn, gaps: no estimate."""
    rn = rest_noise.RestNoise()
    n = int((rest_noise.MIN_PAIRS + 0.5) * rest_noise.TAU / DT)   # MIN_PAIRS blocks: 1 short
    t, w, f = _white(n, 0.02, 0.05)
    assert not _feed(rn, t, w, f) and rn.psd() is None
    rn = rest_noise.RestNoise()
    t, w, f = _white(6000, 0.02, 0.05)
    assert not _feed(rn, t, w, f, slow=False) and rn.psd() is None
    # a steady turn is not rest, however smooth
    assert not _feed(rn, t, w + [0.0, 0.0, 2 * rest_noise.MAX_STATIC_RATE], f)
    assert rn.psd() is None
    # samples 0.1 s apart: every block is a new chain
    assert not _feed(rn, 10.0 * t, w, f) and rn.psd() is None


def test_motion_starting_in_rest_blocks_is_not_noise():
    """A few blocks where motion begins (a 2 m/s^2 step) leave the estimate near the rest's."""
    rn = rest_noise.RestNoise()
    t, w, f = _white(6000, 0.02, 0.05)
    clean = rest_noise.RestNoise()
    _feed(clean, t, w, f)
    f = f.copy()
    w = w.copy()
    for start in (1000, 3000, 5000):                    # three starts, one block each
        f[start:start + 50, 0] += 2.0
        w[start:start + 50, 1] += 0.04
    _feed(rn, t, w, f)
    for got, want in zip(rn.psd(), clean.psd()):
        assert got == pytest.approx(want, rel=0.15)
    # a plain mean would be dominated by them
    d2 = np.array(rn.pairs)[:, 3]
    assert 0.5 * d2.mean() * rest_noise.TAU > 3 * clean.psd()[0]


def _engine_at_rest(noise_factor, seconds=20.0, seed=1):
    cfg = engine_config({'imu.grade': 'consumer'})
    eng = InsEngine(cfg)
    eng.initialize(NavState(t=0.0, lat=math.radians(40.0), lon=math.radians(-105.0), h=1600.0,
                            vel_ned=np.zeros(3), quat_nb=np.array([1.0, 0.0, 0.0, 0.0])),
                   np.eye(eng.idx.dim) * 1e-4)
    rng = np.random.default_rng(seed)
    sw = math.sqrt(cfg.noise.gyro_psd / DT) * noise_factor
    sf = math.sqrt(cfg.noise.accel_psd / DT) * noise_factor
    for k in range(1, int(seconds / DT)):
        eng.add_imu(k * DT, sw * rng.standard_normal(3),
                    np.array([0.0, 0.0, -9.80]) + sf * rng.standard_normal(3))
    return cfg, eng


def test_engine_raises_its_white_noise_to_the_imus_own():
    """An IMU 5x noisier than its grade at rest: Q's densities become ~25x the preset's."""
    cfg, eng = _engine_at_rest(5.0)
    psd_f, psd_w = eng.propagator.white_psd
    assert psd_w == pytest.approx(25.0 * cfg.noise.gyro_psd, rel=0.3)
    assert psd_f == pytest.approx(25.0 * cfg.noise.accel_psd, rel=0.3)
    a = eng.idx.ATT.start
    assert eng.propagator.gqg[a, a] == pytest.approx(psd_w * eng.propagator.q_scale)
    # as quiet as its grade says: kept at the configuration (never lowered)
    cfg, eng = _engine_at_rest(0.5)
    assert eng.propagator.white_psd == (cfg.noise.accel_psd, cfg.noise.gyro_psd)
