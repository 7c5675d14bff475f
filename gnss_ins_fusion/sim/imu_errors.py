"""
IMU error processes of the simulator.

White noise, Gauss-Markov and flicker biases, axis misalignment.

A datasheet's "bias instability" B is the flat floor of the Allan deviation, sigma = 0.664 B
[IEEE Std 952-1997, Annex C.1.3]: flicker (1/f) rate noise, not a Gauss-Markov process (a
single Gauss-Markov process has no floor: its Allan deviation rises as sqrt(tau), peaks at
0.617 sigma at tau = 1.89 T and falls again).  To simulate what a datasheet describes,
``bias_model='flicker'`` draws the in-run bias as a sum of first-order Gauss-Markov processes
with correlation times spaced two per decade from ``FLICKER_T_LOW`` up to the spec's
``*_bias_corr_time`` (capped at ``FLICKER_T_HIGH``), all with the same variance: equal
variances on a log-uniform grid of corner frequencies give a 1/f spectrum between them
[Keshner, Proc. IEEE 70(3), 1982; the usual sum-of-Lorentzians construction].  The common
variance is scaled so that the analytic Allan deviation of the sum is 0.664 B (its geometric
mean over the band), so B is the floor's level up to about the correlation time; beyond it
the bias is bounded.  ``bias_model='gauss_markov'`` is the filter's own model
(`core.imu_grades`).

Used by `imu_sim.simulate_imu` (a trajectory) and `static_imu.StaticImu` (a streamed recording
at rest), whose sensor model is measured = (I + diag(s) + M) x + b_turn_on + b(t) + n.
"""

import math

from gnss_ins_fusion.analysis.allan_fit import gm_avar
from gnss_ins_fusion.core.nav import units
import numpy as np
from scipy.signal import lfilter

FLICKER_T_LOW = 0.01         # [s] shortest correlation time of the flicker components
FLICKER_T_HIGH = 1.0e5       # [s] longest (for corr_time = inf)
FLICKER_PER_DECADE = 2       # components per decade of correlation time
BIAS_MODELS = ('gauss_markov', 'flicker')
ALLAN_FLOOR = 0.664          # Allan floor / bias instability [IEEE Std 952-1997, C.1.3]


def flicker_components(bias_instability, corr_time):
    """(sigmas, corr_times) of the Gauss-Markov sum whose Allan floor is 0.664 B."""
    t_high = min(corr_time, FLICKER_T_HIGH) if math.isfinite(corr_time) else FLICKER_T_HIGH
    t_high = max(t_high, FLICKER_T_LOW)
    decades = math.log10(t_high / FLICKER_T_LOW)
    n = max(1, int(round(decades * FLICKER_PER_DECADE)) + 1)
    taus = np.logspace(math.log10(FLICKER_T_LOW), math.log10(t_high), n)
    if bias_instability == 0.0:
        return np.zeros(n), taus
    # unit-variance components: the sum's Allan deviation over the band's inner part
    band = np.logspace(math.log10(3.0 * FLICKER_T_LOW), math.log10(max(t_high, 10.0)), 40)
    unit = np.sqrt(sum(gm_avar(band, 1.0, tc) for tc in taus))
    level = math.exp(np.mean(np.log(unit)))
    return np.full(n, ALLAN_FLOOR * bias_instability / level), taus


class _GaussMarkovStream:
    """
    First-order Gauss-Markov samples (n, 3) at a fixed step, continued across calls.

    x_k+1 = phi x_k + sigma sqrt(1 - phi^2) w_k, phi = exp(-dt/T), x_0 ~ N(0, sigma^2)
    (exact discretisation [Brown & Hwang Sec. 2.9]).
    """

    def __init__(self, rng, sigma, corr_time, dt):
        self.rng, self.sigma = rng, sigma
        self.phi = math.exp(-dt / corr_time) if math.isfinite(corr_time) else 1.0
        self.x = sigma * rng.standard_normal(3)
        self.first = True

    def draw(self, n):
        """Draw the next ``n`` samples (n, 3)."""
        w = self.rng.standard_normal((n, 3))
        if self.sigma == 0.0:
            return np.zeros((n, 3))
        w *= self.sigma * math.sqrt(1.0 - self.phi * self.phi)
        if self.first:          # sample 0 is the stationary draw itself
            w[0] = self.x
            self.first = False
            zi = np.zeros((1, 3))
        else:
            zi = (self.phi * self.x)[None, :]
        out = lfilter([1.0], [1.0, -self.phi], w, axis=0, zi=zi)[0]
        self.x = out[-1].copy()
        return out


def bias_processes(sigma_b, corr_time, bias_model):
    """(sigmas, corr_times) of the in-run bias processes of one sensor, to be summed."""
    if bias_model not in BIAS_MODELS:
        raise ValueError(f'unknown bias model {bias_model!r}; choose one of {BIAS_MODELS}')
    if bias_model == 'gauss_markov':
        return np.array([sigma_b]), np.array([corr_time])
    return flicker_components(sigma_b, corr_time)


def component_rngs(rng, n):
    """
    Return one generator per bias process, drawn from ``rng``.

    So the draws do not depend on how a recording is split into chunks.
    """
    return [np.random.default_rng(int(k)) for k in rng.integers(0, 2**63, n)]


def in_run_bias(rng, sigma_b, corr_time, dt, bias_model):
    """Make the in-run bias streams of one sensor: a list of `_GaussMarkovStream` to be summed."""
    sigmas, taus = bias_processes(sigma_b, corr_time, bias_model)
    return [_GaussMarkovStream(r, s, tc, dt)
            for r, s, tc in zip(component_rngs(rng, len(sigmas)), sigmas, taus)]


def bias_samples(streams, n):
    """Sum of the streams' next n samples (n, 3)."""
    out = streams[0].draw(n)
    for s in streams[1:]:
        out += s.draw(n)
    return out


def noise_sigmas(spec, dt):
    """
    Per-sample white-noise sigma of the rate samples: (gyro [rad/s], accel [m/s^2]).

    sigma = density / sqrt(dt)  (density from ARW / VRW) [Groves Sec. 4.4.3].
    """
    return (units.arw_to_si(spec.arw) / np.sqrt(dt), units.vrw_to_si(spec.vrw) / np.sqrt(dt))


def gauss_markov(rng, t, sigma, tau):
    """
    First-order Gauss-Markov samples (N,3) at times t (N,) with steady-state std ``sigma``.

    x_k+1 = phi_k x_k + sigma sqrt(1 - phi_k^2) w_k,  phi_k = exp(-(t_k+1 - t_k) / tau);
    x_0 ~ N(0, sigma^2).  ``tau = inf`` gives a random constant.
    """
    n = len(t)
    x0 = sigma * rng.standard_normal(3)
    w = rng.standard_normal((n - 1, 3))
    if sigma == 0.0 or np.isinf(tau):
        return np.tile(x0, (n, 1))
    dt = np.diff(t)
    phi = np.exp(-dt / tau)
    drive = sigma * np.sqrt(1.0 - phi * phi)[:, None] * w
    out = np.empty((n, 3))
    out[0] = x0
    if np.allclose(dt, dt[0], rtol=1e-9, atol=0.0):
        # Uniform steps: one linear recursive filter (exact, vectorised).
        out[1:] = lfilter([1.0], [1.0, -phi[0]], drive, axis=0, zi=(phi[0] * x0)[None, :])[0]
    else:
        for k in range(n - 1):
            out[k + 1] = phi[k] * out[k] + drive[k]
    return out


def misalignment_matrix(rng, sigma):
    """Small non-orthogonal axis matrix M (3,3) [rad], zero diagonal."""
    m = sigma * rng.standard_normal((3, 3))
    np.fill_diagonal(m, 0.0)
    return m
