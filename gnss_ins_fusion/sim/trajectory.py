"""
Ground-truth trajectories from motion segments, with the ideal IMU outputs.

A trajectory is a list of `Segment` s.  Each segment drives a few *input channels* with one
smooth pulse: a plateau value with raised-cosine ramps of length ``ramp`` at both ends, so each
channel is C1 in time and its integral and derivative are known in closed form.

car    channels: longitudinal acceleration a, yaw rate r, path-angle rate q.  Speed s, heading
       psi and path angle gamma are their integrals; v = s (cg cpsi, cg spsi, -sg), roll = roll0,
       pitch = gamma, yaw = psi (heading along the velocity, pitch follows the climb).
drone  channels: acceleration in NED (3) and yaw rate.  Attitude is either level (roll0, pitch0)
       or, with ``tilt=True``, the multirotor attitude whose thrust axis (-z body) carries the
       commanded acceleration: f_n = a_n - g_n along -z_b.

Velocity, acceleration, Euler angles and Euler rates are therefore analytic; the position
(lat, lon, h) is the only integrated quantity (composite Simpson with ``substeps`` per sample
interval, Picard-iterated for the weak latitude dependence of the radii).  The ideal IMU outputs
follow from the strapdown equations the navigation engine integrates [Groves Sec. 5.4]:

    f_ib_b     = C_n^b (dv_n/dt + (2 w_ie_n + w_en_n) x v_n - g_n),   g_n = (0, 0, g(lat, h))
                                                                  (from Groves eq. 5.54)
    omega_ib_b = omega_nb_b + C_n^b (w_ie_n + w_en_n)
"""

import dataclasses
import math

from gnss_ins_fusion.core.nav import earth, units
from gnss_ins_fusion.core.nav.attitude import wrap_angle
from gnss_ins_fusion.sim.kinematics import (euler_rates_to_omega_nb_b, euler_to_mat, euler_to_quat,
                                            position_rates)
from gnss_ins_fusion.sim.truth import Truth
import numpy as np

CAR_KINDS = ('cruise', 'accelerate', 'stop', 'turn', 'climb')
DRONE_KINDS = CAR_KINDS + ('hover', 'move')
DEFAULT_LAT = units.deg(45.0)
DEFAULT_LON = units.deg(7.0)
DEFAULT_H = 300.0


@dataclasses.dataclass(frozen=True)
class Segment:
    """
    One manoeuvre.  ``None`` means "leave this channel alone".

    kind        'cruise', 'accelerate', 'stop', 'turn', 'climb' (car and drone), 'hover',
                'move' (drone).  'stop'/'hover' bring the speed (drone: full velocity) to zero.
    duration    [s].
    accel       car: longitudinal plateau [m/s^2]; drone: (forward, right, down) plateau
                [m/s^2] in the level heading frame at the segment start.
    speed       car: speed at the segment end [m/s] (overrides ``accel``).
    velocity    drone: (forward, right) horizontal velocity at the end [m/s], heading frame at
                the segment start (overrides the horizontal part of ``accel``).
    yaw_rate    plateau yaw rate [rad/s] (positive: clockwise seen from above, a right turn).
    turn_angle  heading change over the segment [rad] (overrides ``yaw_rate``).
    climb_rate  vertical speed, up positive, at the segment end [m/s]; the car realises it with
                the path angle asin(climb_rate / speed) and keeps that grade afterwards.
    ramp        raised-cosine ramp time of every pulse [s] (limited to duration / 2).
    """

    kind: str
    duration: float
    accel: object = None
    speed: float = None
    velocity: tuple = None
    yaw_rate: float = None
    turn_angle: float = None
    climb_rate: float = None
    ramp: float = 1.0


def sample_times(duration, rate, t0=0.0, jitter=0.0, seed=None):
    """
    IMU sample times (N,) [s]: t0 + k / rate, k = 0..round(duration*rate), inclusive.

    ``jitter`` in [0, 0.5) moves each inner sample uniformly by up to jitter / rate (times stay
    strictly increasing; first and last are exact).
    """
    n = int(round(duration * rate)) + 1
    t = t0 + np.arange(n) / rate
    if jitter:
        if not 0.0 <= jitter < 0.5:
            raise ValueError('jitter must be in [0, 0.5) of the sample interval')
        rng = np.random.default_rng(seed)
        t[1:-1] += rng.uniform(-jitter, jitter, n - 2) / rate
    return t


def _pulse_shapes(tau, dur, ramp):
    """
    Raised-cosine pulse on [0, dur]: value w, integral W and derivative dw at tau (in window).

    w = (1 - cos(pi tau / T)) / 2 on the ramps, 1 on the plateau; W(dur) = dur - T.
    """
    k = math.pi / ramp
    w = np.ones_like(tau)
    big_w = ramp / 2.0 + (tau - ramp)
    dw = np.zeros_like(tau)
    up = tau < ramp
    w[up] = 0.5 * (1.0 - np.cos(k * tau[up]))
    big_w[up] = 0.5 * (tau[up] - np.sin(k * tau[up]) / k)
    dw[up] = 0.5 * k * np.sin(k * tau[up])
    down = tau > dur - ramp
    sig = dur - tau[down]
    w[down] = 0.5 * (1.0 - np.cos(k * sig))
    big_w[down] = (dur - ramp) - 0.5 * (sig - np.sin(k * sig) / k)
    dw[down] = -0.5 * k * np.sin(k * sig)
    return w, big_w, dw


def _channels(pulses, t, n_ch=4):
    """Sum of pulses at sorted times t: value U, integral I, derivative dU, each (N, n_ch)."""
    u = np.zeros((len(t), n_ch))
    big_i = np.zeros((len(t), n_ch))
    du = np.zeros((len(t), n_ch))
    steps = np.zeros((len(t) + 1, n_ch))
    for t0, dur, ramp, amp in pulses:
        i0, i1 = np.searchsorted(t, [t0, t0 + dur], side='left')
        w, big_w, dw = _pulse_shapes(t[i0:i1] - t0, dur, ramp)
        u[i0:i1] += np.outer(w, amp)
        big_i[i0:i1] += np.outer(big_w, amp)
        du[i0:i1] += np.outer(dw, amp)
        steps[i1] += amp * (dur - ramp)
    return u, big_i + np.cumsum(steps[:-1], axis=0), du


def _plan(segments, vehicle, heading0, speed0, pitch0):
    """Turn segments into pulses (t0, dur, ramp, amplitude(4,)) in the vehicle's channels."""
    pulses, t0 = [], 0.0
    s, psi, gam = speed0, heading0, pitch0
    v = np.array([speed0 * math.cos(heading0), speed0 * math.sin(heading0), 0.0])
    kinds = CAR_KINDS if vehicle == 'car' else DRONE_KINDS
    for seg in segments:
        if seg.kind not in kinds:
            raise ValueError(f'segment kind {seg.kind!r} not valid for a {vehicle}: {kinds}')
        dur = float(seg.duration)
        if dur <= 0.0:
            raise ValueError('segment duration must be positive')
        ramp = min(seg.ramp, dur / 2.0)
        eff = dur - ramp                      # integral of a unit pulse
        amp = np.zeros(4)
        yaw_ch = 1 if vehicle == 'car' else 3
        if seg.turn_angle is not None:
            amp[yaw_ch] = seg.turn_angle / eff
        elif seg.yaw_rate is not None:
            amp[yaw_ch] = seg.yaw_rate
        if vehicle == 'car':
            if seg.kind == 'stop':
                amp[0] = -s / eff
            elif seg.speed is not None:
                amp[0] = (seg.speed - s) / eff
            elif seg.accel is not None:
                amp[0] = float(seg.accel)
            s_end = s + amp[0] * eff
            if seg.climb_rate is not None:
                if seg.climb_rate != 0.0 and s_end <= 0.0:
                    raise ValueError('a car climb needs a positive speed')
                gam_end = math.asin(seg.climb_rate / s_end) if seg.climb_rate else 0.0
                amp[2] = (gam_end - gam) / eff
            s, gam = s_end, gam + amp[2] * eff
        else:
            c, sn = math.cos(psi), math.sin(psi)
            level_to_ned = np.array([[c, -sn, 0.0], [sn, c, 0.0], [0.0, 0.0, 1.0]])
            if seg.accel is not None:
                amp[:3] = level_to_ned @ np.asarray(seg.accel, dtype=float)
            target = np.full(3, np.nan)
            if seg.kind in ('stop', 'hover'):
                target[:] = 0.0
            if seg.velocity is not None:
                target[:2] = level_to_ned[:2, :2] @ np.asarray(seg.velocity, dtype=float)
            if seg.climb_rate is not None:
                target[2] = -seg.climb_rate
            set_ = ~np.isnan(target)
            amp[:3][set_] = (target[set_] - v[set_]) / eff
            v = v + amp[:3] * eff
        psi += amp[yaw_ch] * eff
        if np.any(amp != 0.0):
            pulses.append((t0, dur, ramp, amp))
        t0 += dur
    return pulses, t0


def _kinematics(pulses, t, vehicle, start, want_rates=True):
    """Velocity (N,3), and if ``want_rates`` acc (N,3), euler (N,3), euler_rate (N,3) at t."""
    u, big_i, du = _channels(pulses, t)
    idle = ~np.any((u != 0.0) | (du != 0.0), axis=1)
    zeros = np.zeros(len(t))
    if vehicle == 'car':
        s = start['speed0'] + big_i[:, 0]
        s[idle & (np.abs(s) < 1e-9)] = 0.0           # exact standstill after a stop
        psi = start['heading0'] + big_i[:, 1]
        gam = start['pitch0'] + big_i[:, 2]
        cg, sg, cpsi, spsi = np.cos(gam), np.sin(gam), np.cos(psi), np.sin(psi)
        dirn = np.stack([cg * cpsi, cg * spsi, -sg], axis=1)
        vel = s[:, None] * dirn
        if not want_rates:
            return vel
        a, r, q = u[:, 0], u[:, 1], u[:, 2]
        # dv/dt = a dir + s r d(dir)/dpsi + s q d(dir)/dgamma
        acc = (a[:, None] * dirn
               + (s * r)[:, None] * np.stack([-cg * spsi, cg * cpsi, zeros], axis=1)
               + (s * q)[:, None] * np.stack([-sg * cpsi, -sg * spsi, -cg], axis=1))
        euler = np.stack([zeros + start['roll0'], gam, psi], axis=1)
        euler_rate = np.stack([zeros, q, r], axis=1)
        return vel, acc, euler, euler_rate
    v0 = np.array([math.cos(start['heading0']), math.sin(start['heading0']), 0.0])
    vel = start['speed0'] * v0 + big_i[:, :3]
    vel[idle & (np.linalg.norm(vel, axis=1) < 1e-9)] = 0.0
    if not want_rates:
        return vel
    acc, jerk = u[:, :3], du[:, :3]
    psi, r = start['heading0'] + big_i[:, 3], u[:, 3]
    if start['tilt']:
        # Thrust along -z_b: f_n = a_n - g_n.  In the level heading frame (Rz(-psi) a):
        # pitch = atan2(-a_x, g - a_z), roll = atan2(a_y, hypot(a_x, g - a_z)).
        c, sn = np.cos(psi), np.sin(psi)
        ax = c * acc[:, 0] + sn * acc[:, 1]
        ay = -sn * acc[:, 0] + c * acc[:, 1]
        dax = c * jerk[:, 0] + sn * jerk[:, 1] + r * ay
        day = -sn * jerk[:, 0] + c * jerk[:, 1] - r * ax
        x, dx = units.G0 - acc[:, 2], -jerk[:, 2]
        pitch = np.arctan2(-ax, x)
        dpitch = (-x * dax + ax * dx) / (x * x + ax * ax)
        hyp = np.hypot(ax, x)
        dhyp = (ax * dax + x * dx) / hyp
        roll = np.arctan2(ay, hyp)
        droll = (hyp * day - ay * dhyp) / (hyp * hyp + ay * ay)
        euler = np.stack([roll + start['roll0'], pitch + start['pitch0'], psi], axis=1)
        euler_rate = np.stack([droll, dpitch, r], axis=1)
    else:
        euler = np.stack([zeros + start['roll0'], zeros + start['pitch0'], psi], axis=1)
        euler_rate = np.stack([zeros, zeros, r], axis=1)
    return vel, acc, euler, euler_rate


def _integrate_position(pulses, t, vehicle, start, substeps):
    """
    lat, lon, h (N,) by composite Simpson on ``substeps`` sub-intervals per sample interval.

    Integrates `position_rates`; their weak dependence on the latitude (R_M, R_N) is resolved
    by 3 Picard iterations (each gains a factor ~ e^2 * dlat).
    """
    m2 = 2 * substeps
    frac = np.arange(m2) / m2
    tf = np.concatenate([(t[:-1, None] + np.diff(t)[:, None] * frac).ravel(), t[-1:]])
    vel = _kinematics(pulses, tf, vehicle, start, want_rates=False)
    hs = tf[2::2] - tf[:-2:2]                       # Simpson sub-interval lengths

    def cumint(f, y0):
        # Values at every fine node: Simpson to the even nodes; 3-point rule to the midpoints,
        # int_0^{h/2} f = h/24 (5 f0 + 8 f1 - f2).
        f0, f1, f2 = f[:-2:2], f[1::2], f[2::2]
        y = np.empty_like(f)
        y[0] = y0
        y[2::2] = y0 + np.cumsum(hs / 6.0 * (f0 + 4.0 * f1 + f2))
        y[1::2] = y[:-2:2] + hs / 24.0 * (5.0 * f0 + 8.0 * f1 - f2)
        return y

    h = cumint(-vel[:, 2], start['h0'])
    lat = np.full(len(tf), start['lat0'])
    for _ in range(3):
        lat = cumint(position_rates(lat, h, vel)[:, 0], start['lat0'])
    lon = cumint(position_rates(lat, h, vel)[:, 1], start['lon0'])
    return lat[::m2], lon[::m2], h[::m2]


def _earth_terms(lat, h, vel):
    """omega_ie_n, omega_en_n, g_n (N,3) from core.earth itself, once per distinct state."""
    rows, inv = np.unique(np.column_stack([lat, h, vel]), axis=0, return_inverse=True)
    w_ie = np.array([earth.earth_rate_ned(r[0]) for r in rows])
    w_en = np.array([earth.transport_rate_ned(r[0], r[1], r[2:]) for r in rows])
    g_n = np.array([earth.gravity_ned(r[0], r[1]) for r in rows])
    inv = inv.ravel()
    return w_ie[inv], w_en[inv], g_n[inv]


def generate_truth(segments, vehicle='car', t=None, *, duration=None, rate=200.0, lat0=DEFAULT_LAT,
                   lon0=DEFAULT_LON, h0=DEFAULT_H, heading0=0.0, speed0=0.0, pitch0=0.0,
                   roll0=0.0, tilt=True, jitter=0.0, seed=None, substeps=2):
    """
    Sample the trajectory of ``segments`` and compute the ideal IMU outputs.

    Parameters
    ----------
    segments : sequence of Segment
        The path, in order.
    vehicle : {'car', 'drone'}
        The vehicle model.
    t : (N,) array, optional
        Strictly increasing sample times [s] from 0 (the first segment starts at t = 0).
    duration : float, optional
        [s]; default the sum of the segment durations (the last state is held afterwards).
    rate, jitter, seed :
        Default ``t``: `sample_times(duration, rate, jitter=jitter, seed=seed)`.
    lat0, lon0, h0, heading0, speed0, pitch0, roll0 : float
        Initial state: lat0, lon0 [rad], h0 [m], heading0 [rad], speed0 [m/s] (along the
        heading), pitch0, roll0 [rad] (car pitch0 is the initial path angle).
    tilt : bool
        Drone only: multirotor attitude from the acceleration (else level).
    substeps : int
        Simpson sub-intervals per sample interval for the position.

    Returns
    -------
    Truth

    """
    if vehicle not in ('car', 'drone'):
        raise ValueError("vehicle must be 'car' or 'drone'")
    pulses, total = _plan(segments, vehicle, heading0, speed0, pitch0)
    if t is None:
        t = sample_times(total if duration is None else duration, rate, jitter=jitter, seed=seed)
    t = np.asarray(t, dtype=float)
    if len(t) < 2 or np.any(np.diff(t) <= 0.0):
        raise ValueError('sample times must be strictly increasing (at least 2)')
    start = {'lat0': lat0, 'lon0': lon0, 'h0': h0, 'heading0': heading0, 'speed0': speed0,
             'pitch0': pitch0, 'roll0': roll0, 'tilt': tilt}
    vel, acc, euler, euler_rate = _kinematics(pulses, t, vehicle, start)
    lat, lon, h = _integrate_position(pulses, t, vehicle, start, substeps)
    return truth_from_kinematics(t, lat, lon, h, vel, acc, euler, euler_rate, vehicle)


def truth_from_kinematics(t, lat, lon, h, vel, acc, euler, euler_rate, vehicle,
                          earth_terms=_earth_terms):
    """
    Return the `Truth` of a path: the ideal IMU outputs from its kinematics.

    ``earth_terms(lat, h, vel)`` gives omega_ie_n, omega_en_n, g_n (N,3).
    """
    mat_nb = euler_to_mat(euler)
    omega_nb_b = euler_rates_to_omega_nb_b(euler, euler_rate)
    w_ie, w_en, g_n = earth_terms(lat, h, vel)
    # f_ib_n = dv/dt + (2 w_ie + w_en) x v - g  [Groves eq. 5.54]; f_b = C_n^b f_n.
    f_n = acc + np.cross(2.0 * w_ie + w_en, vel) - g_n
    f_ib_b = np.einsum('nji,nj->ni', mat_nb, f_n)
    # omega_ib_b = omega_nb_b + C_n^b omega_in_n  (attitude equation, Groves Sec. 5.4).
    omega_ib_b = omega_nb_b + np.einsum('nji,nj->ni', mat_nb, w_ie + w_en)
    euler_out = euler.copy()
    euler_out[:, 2] = wrap_angle(euler[:, 2])
    return Truth(t=t, lat=lat, lon=lon, h=h, vel_ned=vel, quat_nb=euler_to_quat(euler),
                 omega_ib_b=omega_ib_b, f_ib_b=f_ib_b, acc_ned=acc, omega_nb_b=omega_nb_b,
                 euler=euler_out, euler_rate=euler_rate, vehicle=vehicle)
