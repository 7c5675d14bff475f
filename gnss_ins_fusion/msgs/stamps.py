"""Header stamps: builtin_interfaces/Time <-> seconds (every message module uses these)."""

import math

import numpy as np


def stamp_to_sec(stamp):
    """builtin_interfaces/Time (ROS 2: sec/nanosec; rosbags ROS 1: sec/nanosec too) -> s."""
    return stamp.sec + stamp.nanosec * 1e-9


def sec_to_stamp(t):
    """Seconds -> (sec, nanosec), nanosec in [0, 1e9)."""
    sec = math.floor(t)
    nsec = int(round((t - sec) * 1e9))
    if nsec >= 1_000_000_000:
        sec, nsec = sec + 1, nsec - 1_000_000_000
    return int(sec), nsec


def sec_to_stamp_many(t):
    """`sec_to_stamp` for an array of times: (sec, nanosec) int arrays, the same values."""
    t = np.asarray(t, dtype=float)
    sec = np.floor(t)
    nsec = np.round((t - sec) * 1e9)
    carry = nsec >= 1_000_000_000
    sec, nsec = sec + carry, nsec - carry * 1_000_000_000
    return sec.astype(np.int64), nsec.astype(np.int64)


def stamp_pair(stamp):
    """Float seconds, or an exact (sec, nanosec) pair, -> (sec, nanosec)."""
    if isinstance(stamp, tuple):
        return int(stamp[0]), int(stamp[1])
    return sec_to_stamp(stamp)
