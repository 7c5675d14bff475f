"""
The ground-truth container: a trajectory sampled at the IMU times, and its interpolation.

Body frame FRD, navigation frame NED (`gnss_ins_fusion` conventions).  `trajectory` and
`motion` build it; the IMU and GNSS simulators and the evaluation read it.
"""

import dataclasses

from gnss_ins_fusion.core.nav.attitude import wrap_angle
from gnss_ins_fusion.sim.kinematics import euler_to_mat, euler_to_quat, position_rates
import numpy as np


@dataclasses.dataclass
class Truth:
    """
    Ground truth sampled at the IMU times.  N samples; body frame FRD, nav frame NED.

    t (N,) [s]; lat, lon (N,) [rad]; h (N,) [m, ellipsoidal]; vel_ned (N,3) [m/s];
    quat_nb (N,4) body->NED [w,x,y,z], w >= 0; omega_ib_b (N,3) [rad/s] and f_ib_b (N,3)
    [m/s^2]: the ideal gyro/accelerometer outputs; acc_ned (N,3) dv_ned/dt [m/s^2];
    omega_nb_b (N,3) [rad/s]; euler (N,3) (roll, pitch, yaw) [rad], yaw wrapped to (-pi, pi];
    euler_rate (N,3) [rad/s]; vehicle 'car' or 'drone'.
    """

    t: np.ndarray
    lat: np.ndarray
    lon: np.ndarray
    h: np.ndarray
    vel_ned: np.ndarray
    quat_nb: np.ndarray
    omega_ib_b: np.ndarray
    f_ib_b: np.ndarray
    acc_ned: np.ndarray
    omega_nb_b: np.ndarray
    euler: np.ndarray
    euler_rate: np.ndarray
    vehicle: str = 'car'

    def __len__(self):
        return len(self.t)

    @property
    def mat_nb(self):
        """(N,3,3) C_b^n."""
        return euler_to_mat(self.euler)

    def interpolate(self, times):
        """
        Truth at arbitrary ``times`` (M,) inside [t[0], t[-1]].

        Position, velocity and Euler angles use cubic Hermite interpolation with their exact
        derivatives (error O(dt^4)); rates, specific force and acceleration are linear.
        """
        times = np.atleast_1d(np.asarray(times, dtype=float))
        k = np.clip(np.searchsorted(self.t, times, side='right') - 1, 0, len(self.t) - 2)
        dt = self.t[k + 1] - self.t[k]
        u = ((times - self.t[k]) / dt)[:, None]
        pos = _hermite(np.stack([self.lat, self.lon, self.h], 1),
                       position_rates(self.lat, self.h, self.vel_ned), k, u, dt)
        eul = _hermite(np.unwrap(self.euler, axis=0), self.euler_rate, k, u, dt)
        eul[:, 2] = wrap_angle(eul[:, 2])

        def lin(x):
            return (1.0 - u) * x[k] + u * x[k + 1]
        return Truth(t=times, lat=pos[:, 0], lon=pos[:, 1], h=pos[:, 2],
                     vel_ned=_hermite(self.vel_ned, self.acc_ned, k, u, dt),
                     quat_nb=euler_to_quat(eul), omega_ib_b=lin(self.omega_ib_b),
                     f_ib_b=lin(self.f_ib_b), acc_ned=lin(self.acc_ned),
                     omega_nb_b=lin(self.omega_nb_b), euler=eul,
                     euler_rate=lin(self.euler_rate), vehicle=self.vehicle)


def _hermite(y, dy, k, u, dt):
    """Cubic Hermite between samples k and k+1 at fraction u (M,1), interval dt (M,)."""
    u2, u3 = u * u, u * u * u
    dt = dt[:, None]
    return ((2 * u3 - 3 * u2 + 1) * y[k] + (u3 - 2 * u2 + u) * dt * dy[k]
            + (-2 * u3 + 3 * u2) * y[k + 1] + (u3 - u2) * dt * dy[k + 1])
