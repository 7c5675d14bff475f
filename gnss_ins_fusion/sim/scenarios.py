"""
Ready-made ground-truth scenarios: static, a ~10-minute car drive and a drone flight.

All start at t = 0 at 45 deg N, 7 deg E, 300 m unless told otherwise, and are sampled at the
IMU ``rate`` [Hz] (optionally with timing ``jitter``, a fraction of the interval).
"""

import math

from gnss_ins_fusion.core.nav import units
from gnss_ins_fusion.sim.trajectory import (DEFAULT_H, DEFAULT_LAT, DEFAULT_LON, generate_truth,
                                            Segment)
import numpy as np

S = Segment


def static(duration=60.0, lat=DEFAULT_LAT, lon=DEFAULT_LON, h=DEFAULT_H, heading=0.0,
           rate=200.0, roll=0.0, pitch=0.0, jitter=0.0, seed=None):
    """
    Make a vehicle at rest: zero velocity, constant attitude (roll, pitch, heading) [rad].

    The ideal outputs are exactly f_ib_b = C_n^b (0, 0, -g) and omega_ib_b = C_n^b omega_ie_n.
    """
    return generate_truth([], 'car', duration=duration, rate=rate, lat0=lat, lon0=lon, h0=h,
                          heading0=heading, pitch0=pitch, roll0=roll, jitter=jitter, seed=seed)


def car_segments(seed=None, duration=600.0):
    """
    Return the car-drive segment list, filled to ``duration`` [s].

    ``seed=None`` gives the fixed reference profile; an integer draws a random variant of the
    same structure (speeds 10-20 m/s, turn angles 30-120 deg either way, stop lengths).
    """
    rng = np.random.default_rng(seed) if seed is not None else None

    def pick(nominal, low, high):
        return nominal if rng is None else float(rng.uniform(low, high))

    def turn(nominal_deg):
        if rng is None:
            return units.deg(nominal_deg)
        return units.deg(rng.uniform(30.0, 120.0)) * (1.0 if rng.random() < 0.5 else -1.0)

    lap = [
        S('cruise', 10.0),                                              # standing still
        S('accelerate', 10.0, speed=pick(15.0, 10.0, 20.0)),
        S('cruise', 30.0),
        S('turn', 10.0, turn_angle=turn(90.0)),                         # right turn
        S('cruise', 25.0),
        S('accelerate', 6.0, speed=pick(20.0, 15.0, 20.0)),
        S('climb', 10.0, climb_rate=0.4),                               # 2 % grade
        S('cruise', 40.0),
        S('climb', 10.0, climb_rate=0.0),
        S('turn', 12.0, turn_angle=turn(-90.0)),                        # left turn
        S('cruise', 20.0),
        S('stop', 12.0),
        S('cruise', pick(15.0, 5.0, 25.0)),
        S('accelerate', 8.0, speed=pick(12.0, 10.0, 14.0)),
        S('turn', 15.0, turn_angle=turn(-120.0)),
        S('cruise', 30.0),
        S('accelerate', 6.0, speed=pick(18.0, 12.0, 20.0)),
        S('turn', 10.0, turn_angle=turn(45.0)),
        S('cruise', 40.0),
        S('climb', 10.0, climb_rate=-0.3),
        S('cruise', 30.0),
        S('climb', 10.0, climb_rate=0.0),
        S('turn', 8.0, turn_angle=turn(60.0), speed=pick(14.0, 10.0, 16.0)),
        S('cruise', 25.0),
        S('turn', 10.0, turn_angle=turn(-75.0)),
        S('cruise', 30.0),
        S('stop', 12.0),
    ]
    # Laps until a final 12-s stop (levelling out) plus >= 5 s at rest no longer fit.
    segments, total = [], 0.0
    while True:
        for seg in lap:
            if total + seg.duration + 17.0 > duration:
                segments.append(S('stop', 12.0, climb_rate=0.0))
                segments.append(S('cruise', max(duration - total - 12.0, 1.0)))
                return segments
            segments.append(seg)
            total += seg.duration
        lap = lap[1:]                       # repeat without the initial standstill


def car_drive(duration=600.0, rate=200.0, seed=None, jitter=0.0, lat=DEFAULT_LAT,
              lon=DEFAULT_LON, h=DEFAULT_H, heading=0.0):
    """
    Make a ~10-minute car drive: straights at 10-20 m/s, left/right turns, stops, a climb.

    The climb is gentle.  Starts and ends at rest.  ``seed=None`` is the fixed reference
    profile (the Monte Carlo benchmark's); an integer gives a random variant (see
    `car_segments`).
    """
    segs = car_segments(seed, duration)
    return generate_truth(segs, 'car', duration=duration, rate=rate, lat0=lat, lon0=lon, h0=h,
                          heading0=heading, jitter=jitter, seed=seed)


def drone_segments():
    """
    Return the drone flight's segments (160 s).

    Hover, vertical climb, forward flight, coordinated and in-place yaw, sideways flight,
    descent and hover.
    """
    return [
        S('hover', 10.0),
        S('climb', 4.0, climb_rate=2.0),
        S('cruise', 8.0),
        S('climb', 4.0, climb_rate=0.0),
        S('move', 5.0, velocity=(8.0, 0.0)),
        S('cruise', 15.0),
        S('turn', 10.0, turn_angle=math.pi / 2.0, velocity=(0.0, 8.0)),  # bank round a corner
        S('cruise', 10.0),
        S('hover', 5.0),
        S('move', 4.0, velocity=(0.0, 4.0)),                          # sideways to the right
        S('cruise', 12.0),
        S('hover', 4.0),
        S('turn', 8.0, turn_angle=-math.pi),                         # yaw in place
        S('move', 5.0, velocity=(-3.0, 2.0), climb_rate=1.0),         # backwards, climbing
        S('cruise', 10.0),
        S('hover', 6.0),
        S('climb', 4.0, climb_rate=-1.5),
        S('cruise', 14.0),
        S('hover', 4.0),
        S('cruise', 18.0),
    ]


def drone_flight(duration=None, rate=200.0, tilt=True, jitter=0.0, seed=None, lat=DEFAULT_LAT,
                 lon=DEFAULT_LON, h=DEFAULT_H, heading=0.0):
    """Make a multirotor flight (`drone_segments`); ``tilt`` gives the thrust-vector attitude."""
    return generate_truth(drone_segments(), 'drone', duration=duration, rate=rate, lat0=lat,
                          lon0=lon, h0=h, heading0=heading, tilt=tilt, jitter=jitter, seed=seed)
