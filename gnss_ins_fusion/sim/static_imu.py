"""Static IMU recordings of any grade, for Allan-variance work, and the flicker bias model.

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

`StaticImu` streams a recording chunk by chunk (10 h at 400 Hz in bounded memory).  Its sensor
model is `imu_sim.simulate_imu`'s, with the ideal outputs of a vehicle at rest:
measured = (I + diag(s) + M) x + b_turn_on + b(t) + n.
"""

import math

import numpy as np
from scipy.signal import lfilter

from gnss_ins_fusion.core import units
from gnss_ins_fusion.core.allan_fit import gm_avar  # noqa: F401 (re-exported)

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
    """First-order Gauss-Markov samples (n, 3) at a fixed step, continued across calls:
    x_k+1 = phi x_k + sigma sqrt(1 - phi^2) w_k, phi = exp(-dt/T), x_0 ~ N(0, sigma^2)
    (exact discretisation [Brown & Hwang Sec. 2.9])."""

    def __init__(self, rng, sigma, corr_time, dt):
        self.rng, self.sigma = rng, sigma
        self.phi = math.exp(-dt / corr_time) if math.isfinite(corr_time) else 1.0
        self.x = sigma * rng.standard_normal(3)
        self.first = True

    def next(self, n):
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
    """One generator per bias process, drawn from ``rng`` (so the draws do not depend on
    how a recording is split into chunks)."""
    return [np.random.default_rng(int(k)) for k in rng.integers(0, 2**63, n)]


def in_run_bias(rng, sigma_b, corr_time, dt, bias_model):
    """The in-run bias streams of one sensor: a list of `_GaussMarkovStream` to be summed."""
    sigmas, taus = bias_processes(sigma_b, corr_time, bias_model)
    return [_GaussMarkovStream(r, s, tc, dt)
            for r, s, tc in zip(component_rngs(rng, len(sigmas)), sigmas, taus)]


def bias_samples(streams, n):
    """Sum of the streams' next n samples (n, 3)."""
    out = streams[0].next(n)
    for s in streams[1:]:
        out += s.next(n)
    return out


class StaticImu:
    """A static IMU recording streamed in chunks: ``for t, gyro, accel in StaticImu(spec,
    rate).chunks(duration)``; t [s] from 0, gyro [rad/s] and accel [m/s^2] (n, 3) in the body
    FRD frame.  The vehicle is at rest at (lat, lon, h) with attitude (roll, pitch, heading)
    [rad]; ``bias_model`` as in the module docstring.  The same seed gives the same data for
    any chunk size."""

    def __init__(self, spec, rate, seed=0, bias_model='flicker', **static_kwargs):
        from gnss_ins_fusion.sim.imu_sim import _misalignment, noise_sigmas
        from gnss_ins_fusion.sim.scenarios import static
        truth = static(duration=1.0, rate=rate, **static_kwargs)
        self.dt = 1.0 / rate
        self.spec, self.bias_model = spec, bias_model
        streams = [np.random.default_rng(s) for s in np.random.SeedSequence(seed).spawn(6)]
        sig_n = noise_sigmas(spec, self.dt)
        self.sensors = []
        for i, (ideal, to_si, turn_on, instab, tau, sf_ppm, sig_white) in enumerate((
                (truth.omega_ib_b[0], units.deg_per_h_to_si, spec.gyro_bias_turn_on,
                 spec.gyro_bias_instability, spec.gyro_bias_corr_time, spec.gyro_scale_factor,
                 sig_n[0]),
                (truth.f_ib_b[0], units.mg_to_si, spec.accel_bias_turn_on,
                 spec.accel_bias_instability, spec.accel_bias_corr_time,
                 spec.accel_scale_factor, sig_n[1]))):
            rng_bias, rng_err, rng_noise = streams[3 * i:3 * i + 3]
            b_on = to_si(turn_on) * rng_bias.standard_normal(3)
            bias = in_run_bias(rng_bias, to_si(instab), tau, self.dt, bias_model)
            s = units.ppm_to_si(sf_ppm) * rng_err.standard_normal(3)
            m = _misalignment(rng_err, units.mrad_to_si(spec.misalignment))
            # (I + diag(s) + M) x + b_turn_on: the constant part of the output
            const = (np.eye(3) + np.diag(s) + m) @ np.asarray(ideal) + b_on
            self.sensors.append((const, bias, sig_white, rng_noise))
        self.gyro_lsb = units.deg(spec.gyro_quantization)
        self.accel_lsb = spec.accel_quantization

    def chunks(self, duration, chunk=1 << 18):
        n_total = int(round(duration / self.dt))
        done = 0
        while done < n_total:
            n = min(chunk, n_total - done)
            t = (done + np.arange(n)) * self.dt
            out = []
            for (const, bias, sig_white, rng_noise), lsb in zip(
                    self.sensors, (self.gyro_lsb, self.accel_lsb)):
                x = bias_samples(bias, n)
                x += const
                x += sig_white * rng_noise.standard_normal((n, 3))
                out.append(np.round(x / lsb) * lsb if lsb > 0.0 else x)
            done += n
            yield t, out[0], out[1]

    def record(self, duration):
        """The whole recording as (t, gyro, accel) arrays."""
        parts = list(self.chunks(duration))
        return tuple(np.concatenate([p[k] for p in parts]) for k in range(3))
