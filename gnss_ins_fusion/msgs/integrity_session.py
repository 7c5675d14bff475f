"""
What the `integrity_monitor` node does with its inputs, without ROS.

It forms the INS prediction from the fusion node's odometry, tests each GNSS epoch against
it (or by snapshot RAIM when there is none) and counts the verdicts.

    session = MonitorSession(engine_config(params))
    session.set_datum(lat, lon, h)                  # the odometry's ENU datum [rad, rad, m]
    session.add_odometry(t, values)                 # odometry.ODOM_VALUES, stamp t [s]
    res = session.check_observations(gnss_raw)      # `MonitorResult`
    res = session.check_fix(gnss_position)

The prediction for an epoch stamped t is the latest odometry stamped before t, moved to t
(`prediction.Prediction.at`): when the fusion node consumes the screened epochs, that is its
state before this epoch's update; when it consumes the raw ones, the odometry at t itself
may already contain the update, and is not used.  An odometry older than
``max_prediction_age`` [s] is no prediction (snapshot RAIM instead).  The bench harness
(`sim.experiment_integrity`) drives the same class with the engine's odometry values, so
the figures it reports are the node's.
"""

import collections
import math

from gnss_ins_fusion.core.integrity.monitor import IntegrityMonitor
from gnss_ins_fusion.core.nav.state import StateIndex
from gnss_ins_fusion.core.nav.strapdown import PVA_POS
from gnss_ins_fusion.msgs import odometry
from gnss_ins_fusion.msgs import prediction

_ODOM_KEEP = 64          # odometry messages kept (at 1 kHz, 64 ms)


class MonitorSession:
    """
    See the module docstring.

    ``counters``: epochs by mode and status, exclusions per satellite, alerts; ``last``: the last
    `MonitorResult` with its stamp.
    """

    def __init__(self, cfg, max_prediction_age=0.5, datum=None):
        self.cfg = cfg
        self.monitor = IntegrityMonitor(cfg.monitor)
        self.idx = StateIndex.build(clock=True, n_isb=max(len(cfg.raw.systems) - 1, 0))
        self.max_age = float(max_prediction_age)
        self.datum = datum
        self._odom = collections.deque(maxlen=_ODOM_KEEP)
        self.counters = collections.Counter()
        self.excluded_by_sat = collections.Counter()
        self.last = None                  # (t, MonitorResult)

    def set_datum(self, lat, lon, h):
        """Set the ENU datum of the odometry [rad, rad, m]; a new one drops older odometry."""
        datum = (float(lat), float(lon), float(h))
        if datum != self.datum:
            self.datum = datum
            self._odom.clear()

    def add_odometry(self, t, values):
        """
        Add one odometry (stamp [s], the 85 `ODOM_VALUES`).

        A stamp that goes back (a restarted fusion node, a bag loop) starts the history
        again.
        """
        if self._odom and t < self._odom[-1][0]:
            self._odom.clear()
            self.monitor.reset()
            self.counters['odometry_time_back'] += 1
        self._odom.append((float(t), values))

    def prediction(self, t):
        """Return the `Prediction` at ``t`` (module docstring), or None."""
        if self.datum is None:
            return None
        for t_odom, values in reversed(self._odom):
            if t_odom < t - 1e-6:
                if t - t_odom > self.max_age:
                    return None
                pred = prediction.from_odometry(t_odom, values, self.datum, self.idx,
                                                self.cfg.lever_arm)
                if pred is None:
                    self.counters['odometry_unusable'] += 1
                    return None
                return pred.at(t)
        return None

    def waiting_for(self, t):
        """
        Tell whether no odometry at or after ``t`` has arrived yet (True while none has).

        The node holds an epoch until the prediction for it exists, or until it times out.
        """
        return not self._odom or self._odom[-1][0] < t - 1e-6

    def check_observations(self, meas):
        """Test a `GnssRaw` epoch: against the prediction, else by snapshot RAIM."""
        pred = self.prediction(meas.time)
        if pred is None:
            res = self.monitor.check_snapshot(meas, self.idx)
        else:
            res = self.monitor.check_raw(meas, pred.nav, pred.P, self.idx, clock_known=False)
        return self._count(meas.time, res)

    def check_fix(self, fix):
        """
        Test a `GnssPosition` fix.

        The 3-D test against the prediction and the jump test; the jump test alone without
        a prediction.
        """
        pred = self.prediction(fix.time)
        if pred is None:
            res = self.monitor.check_fix(fix)
        else:
            res = self.monitor.check_fix(fix, pred.nav, pred.P, self.idx)
        return self._count(fix.time, res)

    def _count(self, t, res):
        c = self.counters
        c['epochs'] += 1
        c[f'{res.mode}_{res.status}'] += 1
        c[res.status] += 1
        if res.alert:
            c['alerts'] += 1
        for sat in res.excluded:
            self.excluded_by_sat[sat] += 1
        if res.ramp:
            c['ramp_exclusions'] += len(res.ramp)
        self.last = (t, res)
        return res


class NodeScreen:
    """
    `runner.run`'s ``screen``: the node's monitor on the engine's own odometry.

    The odometry is the values `fusion_node` would publish (`odometry.OdometryValues`); used
    by the simulator harness and for offline bags (`monitor_bag`).  ``screen`` False:
    verdicts only, the engine gets the epochs as they came.
    """

    def __init__(self, cfg, screen=True):
        self.session = MonitorSession(cfg)
        self.screen = screen
        self.verdicts = []
        self._values = None

    def __call__(self, engine, meas):
        row = engine.output_row()
        if row is not None:
            t, pva, w_comp = row
            if self.session.datum is None:
                self.session.set_datum(*pva[PVA_POS])
                self._values = odometry.OdometryValues(engine.idx, self.session.datum)
            self.session.add_odometry(t, self._values.values(pva, w_comp, engine.covariance()))
        if meas.kind == 'gnss_raw':
            res = self.session.check_observations(meas)
        elif meas.kind == 'gnss_pos':
            res = self.session.check_fix(meas)
        else:
            return meas
        self.verdicts.append((meas.time, res))
        return res.screened if self.screen else meas


def protection_levels_known(res):
    """Tell whether a verdict has protection levels (none: a fix by the jump test alone)."""
    return math.isfinite(res.hpl) and math.isfinite(res.vpl)


def level_of(res):
    """
    Return the /diagnostics level of a verdict.

    0 OK, 1 WARN (exclusions, the protection levels above the alert limits or unknown), 2 ERROR
    (the epoch failed and could not be repaired, or was passed on after too many such).
    """
    if res is None:
        return 1
    if res.status == 'alert':
        return 2
    # no protection level (a fix tested by the jump test alone: no INS prediction) is no
    # integrity: never OK
    return 1 if res.excluded or res.alert or not protection_levels_known(res) else 0
