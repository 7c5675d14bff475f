"""The carry over a reset (`core.engine.carry`): keep, peek, take, growth, the P0 block."""

from gnss_ins_fusion.core.engine.carry import Carry, set_block
import numpy as np


def test_take_gives_what_was_kept_once_and_peek_leaves_it():
    c = Carry()
    assert not c.held and c.take() is None
    assert c.peek((0.0, 4e-4)) == (0.0, 4e-4)           # the prior while nothing is kept
    c.keep(-0.01, 1e-6)
    assert c.held and c.peek((0.0, 4e-4)) == (-0.01, 1e-6)
    assert c.held                                       # peek does not take it
    assert c.take() == (-0.01, 1e-6)
    assert not c.held and c.take() is None              # taken once: the next start's prior
    c.keep(1.0, 2.0)
    c.drop()
    assert c.peek('prior') == 'prior'


def test_a_random_walk_block_grows_until_the_start_and_not_backwards():
    c = Carry()
    cov = np.diag([1e-6, 4e-6])
    c.keep(('bg',), cov, t=10.0, q_rate=np.array([1e-8, 2e-8]))
    value, grown = c.take(25.0)
    assert value == ('bg',)
    np.testing.assert_array_equal(grown, cov + np.diag([15e-8, 30e-8]))
    np.testing.assert_array_equal(cov, np.diag([1e-6, 4e-6]))   # the kept one untouched
    # a start before the reset (a clock that went back) takes nothing, and forgets it
    c.keep(('bg',), cov, t=10.0, q_rate=np.array([1e-8, 2e-8]))
    assert c.take(9.0) is None and not c.held


def test_set_block_makes_the_states_independent_of_the_rest():
    P0 = np.full((5, 5), 0.5) + np.eye(5)
    set_block(P0, [1, 3], np.array([[2.0, 0.1], [0.1, 3.0]]))
    assert P0[1, 1] == 2.0 and P0[3, 3] == 3.0 and P0[1, 3] == P0[3, 1] == 0.1
    for k in (0, 2, 4):
        assert P0[k, 1] == P0[1, k] == P0[k, 3] == P0[3, k] == 0.0
        assert P0[k, k] == 1.5                         # the others as they were
    assert P0[0, 2] == 0.5
    one = np.eye(3)
    set_block(one, range(2, 3), 7.0)                    # a scalar variance, a range
    assert one[2, 2] == 7.0 and one[1, 1] == 1.0
