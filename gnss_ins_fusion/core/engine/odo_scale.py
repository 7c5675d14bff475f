"""
The wheel-odometry scale factor: its start value, its carry over a reset, its report.

A wheel odometer counts revolutions and multiplies by a rolling radius that tyre wear,
pressure, load and speed change by a few tenths of a percent to a few percent; taken as
white noise (``odom.sigma_speed_rel``) the error is a bias of the forward speed that the
position integrates (comma2k19 seg40: the wheels read 0.81 % low, the fused velocity was
0.079 m/s slow along the track).  With ``states.odom_scale`` (on by default, laid out only
when ``input.use_wheel_odom`` is set) the filter estimates it as the ``ODOSF`` error state
(`gnss_ins_fusion.core.nav.state`), the measurement model
    v_odom = (1 + k) v_fwd,   H_k = v_fwd,   H_x = (1 + k) dv_fwd/dx
[Groves 2nd ed. Sec. 16.3, odometer scale-factor state] (`core.aiding.vehicle`), a random
walk of density ``odom.scale_random_walk`` from an initial sigma ``odom.scale_sigma``.  It is
observable whenever the vehicle moves and the GNSS (or anything else) gives the speed: the
odometry then reads k v_fwd more than the INS velocity.  Like the mounting it outlives a
reset of the engine (the wheels do not change when the filter loses its position).
"""

import math

from gnss_ins_fusion.core.engine.carry import Carry, set_block
from gnss_ins_fusion.core.nav.state import pad_covariance
import numpy as np


class OdoScale:
    """The engine's odometry scale-factor estimate across starts and resets."""

    def __init__(self, engine):
        self.engine, self.idx = engine, engine.idx
        self.sigma0 = float(engine.cfg.odom_scale_sigma)
        self.carry = Carry()        # (k, variance) over a reset (`carry`)

    def start(self, nav, P0):
        """
        Set the ODOSF state for a start: the navigation state and P0 (no ODOSF: unchanged).

        A P0 without the ODOSF row is extended; a zero ODOSF variance takes the carried
        estimate and variance, else k = 0 with ``odom.scale_sigma`` squared.
        """
        idx = self.idx
        if idx.ODOSF is None:
            return nav, P0
        k = idx.ODOSF.start
        P0 = pad_covariance(np.array(P0, dtype=float), idx.dim)
        if P0[k, k] > 0.0:
            return nav, P0
        scale, var = self.carry.take() or (0.0, self.sigma0 ** 2)
        nav = nav.copy()
        nav.odo_scale = scale
        set_block(P0, [k], var)
        return nav, P0

    def keep(self):
        """Carry the current estimate and its variance over a reset (not navigating: no-op)."""
        eng = self.engine
        if eng.kf is None or self.idx.ODOSF is None:
            return
        k = self.idx.ODOSF.start
        self.carry.keep(float(eng.propagator.nominal.odo_scale), float(eng.kf.P[k, k]))

    def report(self):
        """
        Return (k, sigma) [-]: the odometer reads (1 + k) times the speed; None without ODOSF.

        Before navigation and between a reset and the next start: the carried (or initial)
        value.
        """
        eng, idx = self.engine, self.idx
        if idx.ODOSF is None:
            return None
        if eng.kf is not None:
            k = idx.ODOSF.start
            return (float(eng.propagator.nominal.odo_scale),
                    math.sqrt(max(float(eng.kf.P[k, k]), 0.0)))
        scale, var = self.carry.peek((0.0, self.sigma0 ** 2))
        return scale, math.sqrt(var)

    def summary(self):
        """
        Return the report as a JSON-ready dict (the replay report).

        ``estimated``: the state has been in a navigating filter (now, or carried from one);
        False for a run that never navigated, whose figures are the prior's.
        """
        rep = self.report()
        if rep is None:
            return {'estimated': False}
        learnt = self.engine.kf is not None or self.carry.held
        return {'estimated': learnt, 'scale_error': rep[0], 'sigma': rep[1]}

    def values(self):
        """Return the report for /diagnostics: strings by key (none without ODOSF)."""
        rep = self.report()
        if rep is None:
            return {}
        return {'odom_scale_error_pct': f'{100.0 * rep[0]:+.3f}',
                'odom_scale_sigma_pct': f'{100.0 * rep[1]:.3f}'}
