"""
The IMU as a recording holds it: its own mounted frame, vibration, its own clock, dropouts.

    rec = record_imu(truth, spec, seed, vibration=Vibration(...), mount_rpy_deg=(0, 10, 0),
                     clock_offset=0.3, dropouts=((80.0, 81.0),))

Mounting: the IMU's axes are rotated from the vehicle body (FRD) by the roll, pitch, yaw
``mount_rpy_deg``: ``mat_bi`` = C_i^b = Rz(yaw) Ry(pitch) Rx(roll) (as `euler_to_mat`), and the
sensor measures x_i = C_b^i x_b = mat_bi^T x_b of the vehicle's ideal outputs (the IMU sits at
the vehicle's reference point, so no lever-arm terms).  The truth stays the vehicle's.
Errors (`imu_sim.simulate_imu`) and vibration act in the IMU's own frame.

Clock: the recorded stamps are ``t_true + clock_offset`` (the IMU clock ahead of the GNSS
clock for a positive offset); the samples themselves are taken at the true times.
Dropouts: windows [t0, t1) of the true clock without samples.
"""

import dataclasses

from gnss_ins_fusion.core.nav import units
from gnss_ins_fusion.sim.imu_errors import noise_sigmas
from gnss_ins_fusion.sim.imu_sim import simulate_imu
from gnss_ins_fusion.sim.kinematics import euler_to_mat
from gnss_ins_fusion.sim.vibration import vibration_samples
import numpy as np


@dataclasses.dataclass
class ImuRecord:
    """
    Recorded IMU samples: M samples after dropouts, in the IMU's mounted frame (FRD).

    t (M,) stamps on the IMU clock [s]; t_true (M,) the true sample times [s];
    gyro (M,3) [rad/s]; accel (M,3) [m/s^2]; vib_gyro, vib_accel (M,3): the vibration part;
    mat_bi (3,3) IMU -> vehicle body; clock_offset [s]; imu: the `ImuData` before dropouts
    (errors, in the IMU frame, on the true clock).
    """

    t: np.ndarray
    t_true: np.ndarray
    gyro: np.ndarray
    accel: np.ndarray
    vib_gyro: np.ndarray
    vib_accel: np.ndarray
    mat_bi: np.ndarray
    clock_offset: float
    imu: object

    def __len__(self):
        return len(self.t)


def mount_matrix(mount_rpy_deg):
    """C_i^b (3,3) of an IMU mounted at roll, pitch, yaw [deg] in the vehicle body frame."""
    return euler_to_mat(units.deg(np.asarray(mount_rpy_deg, dtype=float))[None, :])[0]


def in_imu_frame(truth, mat_bi):
    """Return a copy of ``truth`` whose ideal IMU outputs are resolved in the IMU frame."""
    # x_i = C_b^i x_b: rows times mat_bi (x_b @ mat_bi = (mat_bi^T x_b)^T)
    return dataclasses.replace(truth, omega_ib_b=truth.omega_ib_b @ mat_bi,
                               f_ib_b=truth.f_ib_b @ mat_bi)


def record_imu(truth, spec, seed, vibration=None, mount_rpy_deg=(0.0, 0.0, 0.0),
               clock_offset=0.0, dropouts=(), **imu_kwargs):
    """
    Simulate the recorded IMU along ``truth`` (module docstring).

    Parameters
    ----------
    truth : Truth
        The vehicle's trajectory at the IMU's true sample times.
    spec : ImuSpec
        Sensor errors (`imu_sim.simulate_imu`, seeded with ``seed``).
    seed : int
        Seed of the errors; the vibration draws from its own child stream.
    vibration : Vibration, optional
        Speed-dependent band-limited vibration (None: none).
    mount_rpy_deg : (3,) float
        IMU mounting in the vehicle body frame [deg].
    clock_offset : float
        IMU stamp minus true time [s].
    dropouts : ((t0, t1), ...)
        True-time windows without samples.
    **imu_kwargs
        Passed to `simulate_imu` (bias_model, switches).

    Returns
    -------
    ImuRecord

    """
    mat_bi = mount_matrix(mount_rpy_deg)
    imu = simulate_imu(in_imu_frame(truth, mat_bi), spec, seed=seed, **imu_kwargs)
    n = len(truth.t)
    if vibration is None:
        vg, va = np.zeros((n, 3)), np.zeros((n, 3))
    else:
        rng = np.random.default_rng(np.random.SeedSequence([int(seed), 77]))
        vg, va = vibration_samples(truth.t, np.linalg.norm(truth.vel_ned, axis=1), vibration,
                                   rng, noise_sigmas(spec, imu.dt))
    keep = np.ones(n, dtype=bool)
    for t0, t1 in dropouts:
        keep &= ~((truth.t >= t0) & (truth.t < t1))
    return ImuRecord(t=truth.t[keep] + clock_offset, t_true=truth.t[keep].copy(),
                     gyro=(imu.gyro + vg)[keep], accel=(imu.accel + va)[keep],
                     vib_gyro=vg[keep], vib_accel=va[keep], mat_bi=mat_bi,
                     clock_offset=float(clock_offset), imu=imu)
