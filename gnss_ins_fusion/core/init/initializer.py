"""
Initialization: from raw IMU samples and the first GNSS fixes to a navigation state and P0.

Order of sources [Groves Sec. 5.6, 14.4.1]:
* roll and pitch: static levelling from the mean specific force when the vehicle stood still
  for ``init.static_duration``; otherwise level (0, 0) with ``init.tilt_sigma_deg``;
* heading: ``init.heading_deg`` if given; else an AHRS heading (``ahrs.enable``); else
  gyrocompassing when it is allowed and its
  expected sigma is below ``init.gyrocompass_max_sigma_deg``; else the course over ground from
  GNSS velocity once the speed exceeds ``init.min_speed`` (a ground vehicle's heading equals
  its course when it does not slip; a drone needs one of the first two);
* position: the GNSS fix moved from the antenna to the IMU through the lever arm;
* velocity: GNSS velocity, or the central difference of recent fixes, or zero when static;
* time: the state is built at the time of the fix it uses; the engine then replays the IMU
  samples and measurements it buffered since then, so nothing is extrapolated;
* gyro bias: the static mean rate minus the Earth rate in body once the heading is known.
"""

import collections
import math

from gnss_ins_fusion.core.aiding.ahrs import AttitudeAiding
from gnss_ins_fusion.core.aiding.gnss import GnssPosition, GnssVelocity
from gnss_ins_fusion.core.init.alignment import AlignmentStatus, StaticAligner
from gnss_ins_fusion.core.init.course import heading_from_velocity, heading_sigma_from_velocity
from gnss_ins_fusion.core.nav import earth
from gnss_ins_fusion.core.nav.attitude import euler_to_mat, euler_to_quat
from gnss_ins_fusion.core.nav.state import NavState
import numpy as np

_FIX_MAX_AGE = 1.5      # [s] a fix older than this is not used to start
_FIX_HISTORY = 5.0      # [s] window of the fix-difference velocity
_VEL_MODEL_SIGMA = 0.3  # [m/s] velocity error of the central difference from jerk


class Initializer:
    """Collects data until a navigation state can be started; see the module docstring."""

    def __init__(self, config, idx):
        self.cfg = config
        self.idx = idx
        self.aligner = None
        self._noise = config.noise
        self.fix = None
        self.fixes = collections.deque()     # recent fixes for a fix-difference velocity
        self.vel = None
        self.ahrs = None
        self.last_imu = None
        self.reason = 'waiting for IMU data'

    @property
    def status(self):
        """Return WAITING before IMU data, ALIGNING afterwards (the engine reports NAVIGATING)."""
        return AlignmentStatus.WAITING if self.last_imu is None else AlignmentStatus.ALIGNING

    def add_imu(self, t, gyro, accel):
        """Feed one raw IMU rate sample (FRD, SI)."""
        if self.aligner is None and self.last_imu is not None:
            dt = t - self.last_imu[0]
            if dt > 0.0:
                # detector thresholds: 4x the per-sample white noise, at least the ZUPT ones
                acc_std = max(self.cfg.zupt_accel_std, 4.0 * math.sqrt(self._noise.accel_psd / dt))
                gyr_std = max(self.cfg.zupt_gyro_std, 4.0 * math.sqrt(self._noise.gyro_psd / dt))
                self.aligner = StaticAligner(
                    self.cfg.static_duration, acc_std, gyr_std,
                    accel_bias_sigma=self.cfg.accel_bias_sigma0,
                    gyro_bias_sigma=self.cfg.gyro_bias_sigma0,
                    gyro_noise_density=math.sqrt(self._noise.gyro_psd))
        if self.aligner is not None:
            self.aligner.add(t, accel, gyro)
        self.last_imu = (t, gyro, accel)
        if self.fix is None:
            self.reason = 'waiting for a GNSS fix'

    def add_measurement(self, meas):
        """Use a GNSS fix or velocity; returns (NavState, P0) once ready, else None."""
        if isinstance(meas, GnssPosition):
            self.fix = meas
            self.fixes.append(meas)
            while self.fixes and meas.time - self.fixes[0].time > _FIX_HISTORY:
                self.fixes.popleft()
        elif isinstance(meas, GnssVelocity):
            self.vel = meas
        elif isinstance(meas, AttitudeAiding):
            # an AHRS heading (magnetometer): usable for the start, like a configured heading
            self.ahrs = meas
            return None
        else:
            return None
        if self.last_imu is None or self.fix is None:
            return None
        return self._try_start(meas.time)

    def _try_start(self, t_now):
        cfg = self.cfg
        if t_now - self.fix.time > _FIX_MAX_AGE:
            self.reason = 'GNSS fix too old'
            return None
        lat = self.fix.lat
        static = self.aligner is not None and self.aligner.ready
        still = static and not self.aligner.frozen
        want_gc = cfg.gyrocompass != 'off' and cfg.heading is None
        sol = self.aligner.solution(lat=lat, gyrocompass=want_gc) if static else None
        fix, vel, vel_cov = self._velocity(still)
        if sol is not None:
            roll, pitch = sol.roll, sol.pitch
            tilt = (max(sol.roll_sigma, 1e-4), max(sol.pitch_sigma, 1e-4))
        else:
            speed_h = math.hypot(vel[0], vel[1]) if vel is not None else 0.0
            pitch = math.atan2(-vel[2], speed_h) if vel is not None and speed_h > cfg.min_speed \
                else 0.0
            roll = 0.0
            tilt = (cfg.tilt_sigma, cfg.tilt_sigma)
        # heading, in the order of the module docstring
        yaw = yaw_sigma = None
        if cfg.heading is not None:
            yaw, yaw_sigma = cfg.heading, cfg.heading_sigma
        elif self.ahrs is not None and t_now - self.ahrs.time < _FIX_MAX_AGE:
            yaw, yaw_sigma = self.ahrs.yaw_meas, math.sqrt(float(self.ahrs._r_heading[0, 0]))
        elif sol is not None and sol.yaw is not None and (
                cfg.gyrocompass == 'on' or sol.yaw_sigma < cfg.gyrocompass_max_sigma):
            yaw, yaw_sigma = sol.yaw, sol.yaw_sigma
        elif vel is not None:
            yaw = heading_from_velocity(vel, cfg.min_speed)
            if yaw is not None:
                yaw_sigma = max(cfg.heading_sigma, heading_sigma_from_velocity(vel, vel_cov))
                if yaw_sigma > cfg.max_heading_sigma:
                    # a noisy course (slow, or fixes only) would start the filter far outside
                    # its linear range: wait for more speed or a longer baseline
                    self.reason = (f'course too uncertain ({math.degrees(yaw_sigma):.1f} deg > '
                                   f'{math.degrees(cfg.max_heading_sigma):.1f} deg)')
                    return None
        if yaw is None:
            self.reason = ('static, heading unknown (set init.heading_deg or drive)' if still
                           else f'waiting for speed above {cfg.min_speed} m/s for the heading')
            return None
        if vel is None:
            self.reason = 'waiting for a velocity (GNSS velocity or more fixes)'
            return None
        return self._build(fix, vel, vel_cov, roll, pitch, yaw, tilt, yaw_sigma, sol)

    def _velocity(self, still):
        """
        (fix, vel_ned, cov): the fix to start at and the velocity at its time.

        From GNSS velocity at the latest fix; zero at standstill; otherwise the central
        difference of the fixes around the middle of the recent window, which is exact for a
        constant acceleration (its error is jerk * T^2 / 6).  (None, None, None) if none.
        """
        if self.vel is not None and abs(self.vel.time - self.fix.time) < 1e-3:
            return (self.fix, np.asarray(self.vel.vel_ned, float),
                    np.asarray(self.vel.cov_ned, float))
        if still:
            return self.fix, np.zeros(3), np.eye(3) * 0.05 ** 2
        fx = list(self.fixes)
        if len(fx) >= 3:
            t_mid = 0.5 * (fx[0].time + fx[-1].time)
            j = min(range(len(fx)), key=lambda i: abs(fx[i].time - t_mid))
            n = min(j, len(fx) - 1 - j)
            if n >= 1:
                a, b = fx[j - n], fx[j + n]
                dt = b.time - a.time
                d = earth.lla_to_ned(b.lat, b.lon, b.h, a.lat, a.lon, a.h)
                cov = (np.asarray(a.cov_ned) + np.asarray(b.cov_ned)) / dt ** 2
                return (fx[j], np.asarray(d, float) / dt,
                        cov + np.eye(3) * _VEL_MODEL_SIGMA ** 2)
        return None, None, None

    def _build(self, fix, vel, vel_cov, roll, pitch, yaw, tilt, yaw_sigma, sol):
        cfg, idx = self.cfg, self.idx
        t_imu = fix.time
        mat_nb = euler_to_mat(roll, pitch, yaw)
        lever = np.asarray(cfg.lever_arm, dtype=float)
        # r_imu = r_ant - C_b^n l^b at the fix time (the engine replays its IMU from there)
        d_ned = -mat_nb @ lever
        r_m, r_n = earth.radii(fix.lat)
        lat = fix.lat + d_ned[0] / (r_m + fix.h)
        lon = fix.lon + d_ned[1] / ((r_n + fix.h) * math.cos(fix.lat))
        h = fix.h - d_ned[2]
        nav = NavState(t=t_imu, lat=lat, lon=lon, h=h, vel_ned=np.array(vel, dtype=float),
                       quat_nb=euler_to_quat(roll, pitch, yaw),
                       lever_arm=lever.copy())
        bg_sigma = cfg.gyro_bias_sigma0
        if sol is not None and self.last_imu[0] - self.aligner.t_last < 60.0:
            # static mean rate minus Earth rate; its error is the Earth-rate error from the
            # heading uncertainty plus the noise of the mean and the bias drift since
            guess = sol.gyro_bias(yaw, fix.lat)
            noise_mean = math.sqrt(self._noise.gyro_psd / max(sol.duration, 1e-3))
            sigma = math.sqrt((earth.OMEGA_IE * yaw_sigma) ** 2 + noise_mean ** 2
                              + self._noise.gyro_bias_sigma ** 2)
            if sigma < bg_sigma:
                nav.gyro_bias = guess
                bg_sigma = sigma
        n = idx.dim
        P0 = np.zeros((n, n))
        P0[idx.POS, idx.POS] = np.asarray(fix.cov_ned, float) + np.eye(3) * 1e-4
        P0[idx.VEL, idx.VEL] = np.asarray(vel_cov, float) + np.eye(3) * 1e-4
        P0[idx.ATT, idx.ATT] = np.diag([tilt[0] ** 2, tilt[1] ** 2, yaw_sigma ** 2])
        P0[idx.BG, idx.BG] = np.eye(3) * bg_sigma ** 2
        P0[idx.BA, idx.BA] = np.eye(3) * cfg.accel_bias_sigma0 ** 2
        if idx.SG is not None:
            P0[idx.SG, idx.SG] = np.eye(3) * max(cfg.noise.gyro_scale_sigma, 1e-6) ** 2
            P0[idx.SA, idx.SA] = np.eye(3) * max(cfg.noise.accel_scale_sigma, 1e-6) ** 2
        if idx.LEVER is not None:
            P0[idx.LEVER, idx.LEVER] = np.eye(3) * cfg.lever_arm_sigma ** 2
        if idx.CLK is not None:
            P0[idx.CLK, idx.CLK] = np.diag([1e4 ** 2, 1e2 ** 2])
        if idx.ISB is not None:
            P0[idx.ISB, idx.ISB] = np.eye(idx.ISB.stop - idx.ISB.start) * 1e2 ** 2
        self.reason = 'started'
        return nav, P0
