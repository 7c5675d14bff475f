"""
A slow skid-steer rover on rolling terrain: lateral slip, terrain roll and pitch, climb.

Built on a control grid (``ctrl_dt``) and turned into a consistent `Truth` by
`motion.truth_from_motion`:

speed     0 for ``rest`` s, then a 2 s smoothstep ramp to ``speed`` (slowly varying by
          about +-``speed_var``), one stop in the middle with a 90 deg turn in place (skid
          steering);
yaw rate  straights and turns of random sign and rate (up to ``max_turn_rate``), smoothed;
slip      the angle beta from the body x axis to the horizontal velocity: outward in turns,
          ``slip_max_deg`` * tanh(r / ``slip_rate_ref``), plus a downhill drift of
          ``slip_per_roll`` * roll and a slow random part; the lateral body velocity is
          speed * sin(beta): NHC is violated by these amounts;
terrain   z(x, y) = sum_i A_i sin(k_i . p + phi_i), three plane waves of random direction and
          ``wavelengths_m``, each amplitude so that the slopes add up to at most
          ``max_slope_deg``; pitch = atan(grad z . forward), roll = -atan(grad z . right)
          (right side high: roll negative), vertical velocity v_D = -grad z . v_h.
"""

import dataclasses
import math

from gnss_ins_fusion.core.nav import units
from gnss_ins_fusion.sim.motion import truth_from_motion
from gnss_ins_fusion.sim.trajectory import DEFAULT_H, DEFAULT_LAT, DEFAULT_LON, sample_times
import numpy as np


@dataclasses.dataclass(frozen=True)
class RoverConfig:
    """Rover and terrain parameters (module docstring); SI unless the name says deg."""

    duration: float = 150.0
    rest: float = 1.0
    speed: float = 0.4
    speed_var: float = 0.08
    max_turn_rate: float = 0.25
    slip_max_deg: float = 5.0
    slip_rate_ref: float = 0.15
    slip_per_roll: float = 0.25
    max_slope_deg: float = 18.0
    wavelengths_m: tuple = (12.0, 20.0, 35.0)
    ctrl_dt: float = 0.05


def _smooth(x, width, dt):
    """Two passes of a moving average of ``width`` [s] (a triangular kernel), edges held."""
    n = max(1, int(round(width / dt)))
    k = np.ones(n) / n
    for _ in range(2):
        pad = np.concatenate([np.full(n, x[0]), x, np.full(n, x[-1])])
        x = np.convolve(pad, k, mode='same')[n:-n]
    return x


def _window(tc, t0, t1, ramp):
    """1 on [t0 + ramp, t1 - ramp], 0 outside [t0, t1], quintic smoothstep ramps (C2)."""
    u = np.clip(np.minimum(tc - t0, t1 - tc) / ramp, 0.0, 1.0)
    return u * u * u * (10.0 - 15.0 * u + 6.0 * u * u)


def _profiles(rng, cfg, tc):
    """Speed s and body yaw rate r on the control grid tc (exactly 0 during the rest)."""
    dt = cfg.ctrl_dt
    end = cfg.duration + 10.0
    # a stop half-way: 4 s standing, 8 s turning in place, 3 s standing
    t_stop = cfg.rest + 0.5 * (cfg.duration - cfg.rest)
    env = _window(tc, cfg.rest, t_stop, 2.0) + _window(tc, t_stop + 15.0, end, 2.0)
    wander = 4.0 * _smooth(rng.standard_normal(len(tc)), 5.0, dt)     # std about 0.5
    s = env * (cfg.speed + cfg.speed_var * wander)
    r = np.zeros(len(tc))
    t, sign = cfg.rest + 3.0, 1.0 if rng.random() < 0.5 else -1.0
    while t < cfg.duration:
        straight, turn = rng.uniform(6.0, 15.0), rng.uniform(5.0, 12.0)
        r += sign * rng.uniform(0.4, 1.0) * cfg.max_turn_rate * _window(
            tc, t + straight, t + straight + turn, 1.5)
        sign = -sign if rng.random() < 0.7 else sign
        t += straight + turn
    r *= env
    turn_rate = (math.pi / 2.0) / 6.5 * (1.0 if rng.random() < 0.5 else -1.0)
    r += turn_rate * _window(tc, t_stop + 4.0, t_stop + 12.0, 1.5)   # 90 deg in place
    return np.clip(s, 0.0, None), r


def _terrain(rng, cfg):
    """Plane waves (amplitudes A (3,), wave vectors k (3,2), phases (3,))."""
    lam = np.asarray(cfg.wavelengths_m, dtype=float)
    ang = rng.uniform(0.0, 2.0 * math.pi, len(lam))
    k = (2.0 * math.pi / lam)[:, None] * np.stack([np.cos(ang), np.sin(ang)], axis=1)
    amp = math.tan(units.deg(cfg.max_slope_deg)) / len(lam) / (2.0 * math.pi / lam)
    return amp, k, rng.uniform(0.0, 2.0 * math.pi, len(lam))


def rover_truth(seed=0, config=None, rate=100.0, lat0=DEFAULT_LAT, lon0=DEFAULT_LON,
                h0=DEFAULT_H):
    """
    Make the rover's `Truth` at ``rate`` [Hz] and a dict of its slip and terrain figures.

    The dict holds 'slip_deg' (N,) (the angle from the body x axis to the horizontal velocity,
    positive to the right), 'lateral_vel' (N,) [m/s] (the body-frame lateral velocity) and
    'terrain' (amplitudes, wave vectors, phases).
    """
    cfg = config or RoverConfig()
    rng = np.random.default_rng(np.random.SeedSequence([int(seed), 4242]))
    tc = np.arange(0.0, cfg.duration + 2.0 * cfg.ctrl_dt, cfg.ctrl_dt)
    s, r = _profiles(rng, cfg, tc)
    amp, k, phase = _terrain(rng, cfg)
    psi = rng.uniform(-math.pi, math.pi) + np.concatenate(
        [[0.0], np.cumsum(0.5 * (r[1:] + r[:-1]) * cfg.ctrl_dt)])
    drift = units.deg(0.5) * _smooth(rng.standard_normal(len(tc)), 3.0, cfg.ctrl_dt) * 4.0
    # first pass without the roll drift to find the terrain under the path, then with it
    roll = np.zeros(len(tc))
    for _ in range(2):
        beta = (units.deg(cfg.slip_max_deg) * np.tanh(r / cfg.slip_rate_ref)
                + cfg.slip_per_roll * roll + drift) * (s > 0.02)
        chi = psi + beta
        v_h = s[:, None] * np.stack([np.cos(chi), np.sin(chi)], axis=1)
        steps = 0.5 * (v_h[1:] + v_h[:-1]) * cfg.ctrl_dt
        p = np.concatenate([[[0.0, 0.0]], np.cumsum(steps, axis=0)])
        arg = p @ k.T + phase
        grad = (amp * np.cos(arg)) @ k               # dz/d(north, east), z up
        fwd = np.stack([np.cos(psi), np.sin(psi)], axis=1)
        right = np.stack([-np.sin(psi), np.cos(psi)], axis=1)
        pitch = np.arctan(np.sum(grad * fwd, axis=1))
        roll = -np.arctan(np.sum(grad * right, axis=1) * np.cos(pitch))
    vel = np.column_stack([v_h, -np.sum(grad * v_h, axis=1)])
    euler = np.column_stack([roll, pitch, psi])
    t = sample_times(cfg.duration, rate)
    truth = truth_from_motion(t, tc, vel, euler, lat0, lon0, h0, vehicle='rover')
    beta_t = np.interp(t, tc, beta)
    lateral = s_t = np.interp(t, tc, s)
    lateral = s_t * np.sin(beta_t)
    return truth, {'slip_deg': np.degrees(beta_t), 'lateral_vel': lateral,
                   'terrain': (amp, k, phase)}
