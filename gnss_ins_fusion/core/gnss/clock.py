"""
Receiver clock model: bias and drift driven by the oscillator's noise.

The two-state model of Brown & Hwang (Introduction to Random Signals and Applied Kalman
Filtering, 4th ed., sec. 9.3), in range units: bias b = c dt [m], drift d = c ddt [m/s],

    b' = d + w_b,   d' = w_d,   q_b = c^2 h_0 / 2 [m^2/s],   q_d = 2 pi^2 c^2 h_-2 [m^2/s^3]

with h_0 and h_-2 the oscillator's Allan-variance coefficients (white and random-walk
frequency noise).  A TCXO has about h_0 = 2e-19, h_-2 = 2e-20 (Brown & Hwang Table 9.1).
"""

import math

C_LIGHT = 299792458.0


def clock_psd(h0, h_2):
    """(q_b [m^2/s], q_d [m^2/s^3]) of an oscillator with Allan coefficients h0, h_-2."""
    return C_LIGHT * C_LIGHT * h0 / 2.0, 2.0 * math.pi ** 2 * C_LIGHT * C_LIGHT * h_2


def discrete_noise(q_b, q_d, dt):
    """
    Return the covariance of the clock's process noise over ``dt`` [s] (the exact integral).

    [[q_b dt + q_d dt^3/3, q_d dt^2/2], [q_d dt^2/2, q_d dt]].
    """
    return ((q_b * dt + q_d * dt ** 3 / 3.0, q_d * dt * dt / 2.0),
            (q_d * dt * dt / 2.0, q_d * dt))
