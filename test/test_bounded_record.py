"""BoundedRecord: a uniform time series in constant memory (the replay's report record)."""

from gnss_ins_fusion.core.filter.bounded_record import BoundedRecord
from gnss_ins_fusion.drivers.bag_eval import TruthCollector
import numpy as np


def test_full_record_halves_and_stays_uniform():
    rec = BoundedRecord({'x': (2,)}, capacity=8, interval=0.1)
    t_all = np.round(np.arange(0.0, 10.0, 0.01), 6)
    for t in t_all:
        if rec.due(t):
            rec.add(t, x=(t, 2 * t))
    out = rec.arrays()
    assert rec.n <= 8 and rec.data['x'].shape == (8, 2)       # allocated once
    d = np.diff(out['t'])
    # 100 rows at 0.1 s did not fit: the spacing doubled until they did, and stays uniform
    assert np.allclose(d, d[0], atol=0.03) and d[0] >= 1.6 - 0.011
    np.testing.assert_allclose(out['x'][:, 1], 2 * out['t'])


def test_a_record_that_fits_is_every_due_row():
    rec = BoundedRecord({'x': ()}, capacity=64, interval=0.1)
    kept = []
    for t in np.arange(0.0, 5.0, 0.01):
        if rec.due(t):
            rec.add(t, x=t)
            kept.append(t)
    np.testing.assert_array_equal(rec.arrays()['t'], kept)
    assert rec.interval == 0.1


def test_truth_collector_keeps_fix_and_odometry_paired():
    tc = TruthCollector(capacity=16)
    for k in range(100):
        t = 0.02 * k
        tc.add_fix_values(t, 45.0, 7.0 + 1e-6 * k, 300.0)
        tc.add_odometry_values(t, (0.0, 0.0, 0.0, 1.0), (1.0, 0.0, 0.0))
    tr = tc.trajectory()
    assert tr is not None and 8 <= len(tr.t) <= 16
    np.testing.assert_allclose(np.degrees(tr.lon), 7.0 + 1e-6 * tr.t / 0.02, atol=1e-12)
