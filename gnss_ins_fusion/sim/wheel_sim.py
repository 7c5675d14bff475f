"""
Simulated wheel odometry: the forward speed at a wheel point, with a scale-factor error.

The truth's body frame is the vehicle's (FRD, x along the direction of travel).  The speed
the odometer reads is
    speed = (1 + scale_error) v_p^v[0] + n,   v_p^v = C_n^b v^n + omega_nb^b x l,
n white with ``sigma_speed`` [m/s] (the rolling-radius error of a real wheel is the
``scale_error``: [Groves 2nd ed. Sec. 6.3, 16.3]); the yaw rate, when asked for, is
omega_nb^b[2] plus white noise of ``sigma_yaw_rate`` [rad/s] (FRD: positive turning right).
"""

import dataclasses

from gnss_ins_fusion.core.aiding.vehicle import WheelOdometry
import numpy as np


@dataclasses.dataclass(frozen=True)
class WheelConfig:
    """
    The simulated odometer.

    rate [Hz]; scale_error [-] (speed read = (1 + scale_error) x true); sigma_speed [m/s]
    the white noise, also the sigma the measurements carry; sigma_yaw_rate [rad/s] or None
    (no yaw rate); lever_arm [m] the wheel point relative to the IMU, vehicle FRD.
    """

    rate: float = 10.0
    scale_error: float = 0.0
    sigma_speed: float = 0.05
    sigma_yaw_rate: float = None
    lever_arm: tuple = (0.0, 0.0, 0.0)


def simulate_wheel(truth, cfg=WheelConfig(), seed=0):
    """Return [(arrival time, `WheelOdometry`)] at ``cfg.rate`` over the truth's span."""
    rng = np.random.default_rng(seed)
    times = np.arange(truth.t[0], truth.t[-1], 1.0 / cfg.rate)
    tr = truth.interpolate(times)
    lever = np.asarray(cfg.lever_arm, dtype=float)
    # v_p^b = C_n^b v^n + omega_nb^b x l  (row vectors: v^T C_b^n = (C_n^b v)^T)
    v_b = np.einsum('kji,kj->ki', tr.mat_nb, tr.vel_ned) + np.cross(tr.omega_nb_b, lever)
    speed = (1.0 + cfg.scale_error) * v_b[:, 0] + cfg.sigma_speed * rng.standard_normal(
        len(times))
    out = []
    for k, t in enumerate(times.tolist()):
        if cfg.sigma_yaw_rate is None:
            meas = WheelOdometry(t, speed[k], cfg.sigma_speed, lever_arm=lever)
        else:
            rate = tr.omega_nb_b[k, 2] + cfg.sigma_yaw_rate * rng.standard_normal()
            meas = WheelOdometry(t, speed[k], cfg.sigma_speed, rate, cfg.sigma_yaw_rate,
                                 lever)
        out.append((t, meas))
    return out
