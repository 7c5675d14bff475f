"""
Drive an `InsEngine` over recorded data in arrival order and collect its solution.

The offline counterpart of the ROS node: IMU samples and measurements are merged by the time
they *arrive* (a measurement's arrival can be later than its stamp, which exercises the
engine's late-measurement handling exactly as a live system would), and the solution is
sampled at a fixed output interval for evaluation.
"""

import dataclasses
import heapq
import math

from gnss_ins_fusion.core.engine.mounting import vehicle_covariance
from gnss_ins_fusion.core.nav.attitude import quat_to_mat
from gnss_ins_fusion.core.nav.strapdown import PVA_HEIGHT, PVA_LAT, PVA_LON, PVA_QUAT, PVA_VEL
import numpy as np


@dataclasses.dataclass
class Solution:
    """
    Engine output sampled every ``interval``: N epochs.

    t (N,) [s]; lat, lon (N,) [rad]; h (N,) [m]; vel_ned (N,3) [m/s]; quat_nb (N,4): the
    vehicle's attitude, as published (`InsEngine.output_row`: the mounting removed);
    gyro_bias, accel_bias (N,3) [SI]; P (N,9,9): covariance of POS/VEL/ATT errors (ATT: of
    that attitude, `mounting.vehicle_covariance`);
    status (N,) alignment status names; records: every `InnovationRecord`.
    """

    t: np.ndarray
    lat: np.ndarray
    lon: np.ndarray
    h: np.ndarray
    vel_ned: np.ndarray
    quat_nb: np.ndarray
    gyro_bias: np.ndarray
    accel_bias: np.ndarray
    P: np.ndarray
    status: np.ndarray
    records: list
    counters: dict


def run(engine, imu_t, gyro, accel, measurements=(), interval=0.1, t_end=None, screen=None):
    """
    Feed everything to ``engine``; return the `Solution`.

    Parameters
    ----------
    engine : InsEngine
        The engine to feed.
    imu_t : (N,) float
        IMU stamps [s] (arrival = stamp).
    gyro, accel : (N, 3) float
        FRD rates [rad/s] and specific force [m/s^2].
    measurements : iterable of (arrival_time, Measurement)
        The aiding measurements with the time each arrives [s].
    interval : float
        Output sampling interval [s] (0: every IMU sample).
    t_end : float, optional
        Stop after this IMU time [s].
    screen : callable (engine, measurement) -> measurement or None, optional
        what stands between the sensor and the engine (an integrity monitor): called as each
        measurement arrives, the engine gets what it returns (None: nothing)

    """
    records = []
    engine.on_innovation = records.append
    meas = sorted(((float(a), k, m) for k, (a, m) in enumerate(measurements)),
                  key=lambda e: (e[0], e[1]))
    heapq.heapify(meas)
    out = {k: [] for k in ('t', 'lat', 'lon', 'h', 'vel_ned', 'quat_nb', 'gyro_bias',
                           'accel_bias', 'P', 'status')}
    tt = np.asarray(imu_t, dtype=float).tolist()
    gg = np.asarray(gyro, dtype=float).tolist()
    aa = np.asarray(accel, dtype=float).tolist()
    next_out = None
    idx = engine.idx
    sl = slice(idx.POS.start, idx.ATT.stop)
    for k in range(len(tt)):
        t = tt[k]
        if t_end is not None and t > t_end:
            break
        while meas and meas[0][0] <= t:
            m = heapq.heappop(meas)[2]
            if screen is not None:
                m = screen(engine, m)
            if m is not None:
                engine.add_measurement(m)
        engine.add_imu(t, gg[k], aa[k])
        if not engine.has_output:
            continue
        if next_out is None:
            next_out = t
        if t + 1e-9 >= next_out:
            next_out += interval
            if interval > 0.0 and next_out <= t + 1e-9:
                # slots missed in a gap of the data: no burst of epochs to catch up with,
                # which weighted the restart after a 20 s logging gap 10 times in an RMSE
                next_out += interval * (math.floor((t + 1e-9 - next_out) / interval) + 1)
            row = engine.output_row()      # the vehicle's attitude (`Mounting.vehicle_row`)
            if engine.kf is not None:
                # navigating: the nominal state's own floats (what `nav_state` would copy)
                nom = engine.propagator.nominal
                pva = nom.pva
                t_nav, gyro_bias, accel_bias = engine.propagator.t, nom.gyro_bias, nom.accel_bias
            else:
                # heading-free: the row's time, position and velocity are `nav_state`'s (the
                # mounting turns only the attitude and rate): one evaluation, not two (the
                # heading-free state's geodetic position by numpy costs 0.1 ms)
                t_nav, pva = row[0], row[1]
                gyro_bias, accel_bias = engine.initializer.output_biases()
            out['t'].append(t_nav)
            out['lat'].append(pva[PVA_LAT])
            out['lon'].append(pva[PVA_LON])
            out['h'].append(pva[PVA_HEIGHT])
            out['vel_ned'].append(pva[PVA_VEL])
            quat = row[1][PVA_QUAT]
            out['quat_nb'].append(quat)
            out['gyro_bias'].append(gyro_bias)
            out['accel_bias'].append(accel_bias)
            # (the engine's own array, read only: the stack below copies it); the vehicle
            # frame's attitude rows only with MOUNT states (`vehicle_covariance`)
            P = engine.covariance(copy=False)
            if idx.MOUNT is not None:
                P = vehicle_covariance(P, idx, quat_to_mat(quat))
            out['P'].append(P[sl, sl])
            out['status'].append(engine.status.name)
    engine.on_innovation = None
    arr = {k: np.array(v) for k, v in out.items()}
    if not out['t']:
        arr = {k: np.zeros((0,)) for k in out}
    return Solution(records=records, counters=dict(engine.counters), **arr)
