"""The NHC schedule keeps its interval on sample stamps with rounding errors."""

from gnss_ins_fusion.core.config import engine_config
from gnss_ins_fusion.core.engine.constraints import Constraints
import numpy as np


def test_nhc_every_interval_on_a_200_hz_grid():
    cfg = engine_config({'nhc.enable': True, 'zupt.enable': False, 'nhc.interval': 0.1})
    cons = Constraints(cfg)
    stamps = (11.0 + np.arange(4001) * 0.005).tolist()    # 20 s at 200 Hz, as a driver's
    cons.start(stamps[0])
    applied = []
    for t in stamps:
        cons.apply_due(t, None, lambda meas: applied.append(meas.time))
    # one every 20 samples, none slipped to the next sample by a rounding error of t + 0.1
    assert len(applied) == 201
    assert np.allclose(np.diff(applied), 0.1, atol=1e-9)
