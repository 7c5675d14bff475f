"""
IMU measurement simulator: ideal outputs from a `Truth` plus the errors of an `ImuSpec`.

Sensor model per sensor (gyro: x = omega_ib_b, accelerometer: x = f_ib_b), FRD:

    measured = Q( (I + diag(s) + M) x + b(t) + n )

s    scale-factor errors (3,), random constants, sigma = ``*_scale_factor`` [ppm]
M    misalignment / non-orthogonality, zero diagonal, off-diagonals with sigma ``misalignment``
b    bias = turn-on constant + first-order Gauss-Markov (see `core.imu_grades`), discretised
     exactly: b_k+1 = phi b_k + sigma sqrt(1 - phi^2) w_k,  phi = exp(-dt / tau)
     (exact discrete first-order Gauss-Markov [Brown & Hwang]); b_gm(0) stationary
n    white noise of the instantaneous rate samples: sigma = N / sqrt(dt), N the ARW / VRW
     density [Groves Sec. 4.4.3]; dt the nominal (median) sample interval
Q    quantisation to the LSB (if non-zero)

Every error process draws from its own child of ``np.random.SeedSequence(seed)``, so switching
one error term off does not change the others.  Finite ``scale_factor_corr_time`` is not
modelled: scale factors are constant over a run.
"""

import dataclasses

from gnss_ins_fusion.core.nav import units
from gnss_ins_fusion.core.nav.imu_grades import ImuSpec
from gnss_ins_fusion.sim.imu_errors import (bias_processes, component_rngs, gauss_markov,
                                            misalignment_matrix, noise_sigmas)
from gnss_ins_fusion.sim.scenarios import static
import numpy as np


@dataclasses.dataclass
class ImuData:
    """
    Simulated IMU samples and the true error processes (N samples, FRD, SI).

    t (N,) [s]; gyro (N,3) [rad/s]; accel (N,3) [m/s^2] (specific force);
    gyro_bias, accel_bias (N,3): total bias (turn-on + Gauss-Markov) at each sample;
    gyro_turn_on, accel_turn_on (3,): the turn-on parts; gyro_scale, accel_scale (3,) [-];
    gyro_misalignment, accel_misalignment (3,3) [rad], zero diagonal;
    gyro_noise, accel_noise (N,3): the white noise added; dt: nominal sample interval [s];
    spec: the ImuSpec; seed: the seed used.
    """

    t: np.ndarray
    gyro: np.ndarray
    accel: np.ndarray
    gyro_bias: np.ndarray
    accel_bias: np.ndarray
    gyro_turn_on: np.ndarray
    accel_turn_on: np.ndarray
    gyro_scale: np.ndarray
    accel_scale: np.ndarray
    gyro_misalignment: np.ndarray
    accel_misalignment: np.ndarray
    gyro_noise: np.ndarray
    accel_noise: np.ndarray
    dt: float
    spec: ImuSpec
    seed: object = None

    def __len__(self):
        return len(self.t)

    @property
    def rate(self):
        """Nominal sample rate [Hz]."""
        return 1.0 / self.dt


def _quantize(x, lsb):
    return np.round(x / lsb) * lsb if lsb > 0.0 else x


def simulate_imu(truth, spec, seed=0, *, bias=True, scale=True, misalignment=True,
                 noise=True, quantization=True, bias_model='gauss_markov'):
    """
    Simulate gyro and accelerometer samples for ``truth`` with the errors of ``spec``.

    Parameters
    ----------
    truth : Truth
        Supplies t (N,), omega_ib_b (N,3) [rad/s] and f_ib_b (N,3) [m/s^2].
    spec : ImuSpec
        Datasheet error specification (converted with `core.units`).
    seed : int or None
        Seed of ``np.random.SeedSequence``; the same seed gives the same data.
    bias, scale, misalignment, noise, quantization : bool
        Switch individual error terms off (the draws of the others are unaffected).
    bias_model : str
        'gauss_markov' (the filter's model, `core.imu_grades`) or 'flicker' (the datasheet's
        bias instability: an Allan floor of 0.664 B up to the correlation time;
        `sim.static_imu`).

    Returns
    -------
    ImuData

    """
    t = np.asarray(truth.t, dtype=float)
    n = len(t)
    dt = float(np.median(np.diff(t)))
    streams = [np.random.default_rng(s) for s in np.random.SeedSequence(seed).spawn(6)]
    out = {}
    sig_n = noise_sigmas(spec, dt)
    sensors = [
        ('gyro', truth.omega_ib_b, units.deg_per_h_to_si, spec.gyro_bias_turn_on,
         spec.gyro_bias_instability, spec.gyro_bias_corr_time, spec.gyro_scale_factor,
         sig_n[0], units.deg(spec.gyro_quantization)),
        ('accel', truth.f_ib_b, units.mg_to_si, spec.accel_bias_turn_on,
         spec.accel_bias_instability, spec.accel_bias_corr_time, spec.accel_scale_factor,
         sig_n[1], spec.accel_quantization),
    ]
    for i, (name, ideal, to_si, turn_on, instab, tau, sf_ppm, sig_white, lsb) in \
            enumerate(sensors):
        rng_bias, rng_err, rng_noise = streams[3 * i], streams[3 * i + 1], streams[3 * i + 2]
        # Turn-on constant + Gauss-Markov in-run bias [core.imu_grades docstring].
        b_on = to_si(turn_on) * rng_bias.standard_normal(3)
        if bias_model == 'gauss_markov':
            b_gm = gauss_markov(rng_bias, t, to_si(instab), tau)
        else:
            sigmas, taus = bias_processes(to_si(instab), tau, bias_model)
            b_gm = sum(gauss_markov(r, t, sc, tc) for r, sc, tc in
                       zip(component_rngs(rng_bias, len(sigmas)), sigmas, taus))
        s = units.ppm_to_si(sf_ppm) * rng_err.standard_normal(3)
        m = misalignment_matrix(rng_err, units.mrad_to_si(spec.misalignment))
        w = sig_white * rng_noise.standard_normal((n, 3))
        if not bias:
            b_on, b_gm = np.zeros(3), np.zeros((n, 3))
        if not scale:
            s = np.zeros(3)
        if not misalignment:
            m = np.zeros((3, 3))
        if not noise:
            w = np.zeros((n, 3))
        b = b_on + b_gm
        # measured = (I + diag(s) + M) x + b + n
        gain = np.eye(3) + np.diag(s) + m
        meas = np.asarray(ideal) @ gain.T + b + w
        out[name] = _quantize(meas, lsb) if quantization else meas
        out.update({f'{name}_bias': b, f'{name}_turn_on': b_on, f'{name}_scale': s,
                    f'{name}_misalignment': m, f'{name}_noise': w})
    return ImuData(t=t.copy(), dt=dt, spec=spec, seed=seed, **out)


def static_recording(spec, duration, rate, seed=0, bias_model='gauss_markov', **static_kwargs):
    """
    Simulate IMU data of a vehicle at rest (for Allan-variance work).

    Parameters
    ----------
    spec : ImuSpec
        The IMU's error specification.
    duration : float
        Length of the recording [s].
    rate : float
        Sample rate [Hz].
    seed : int
        Seed of the IMU errors.
    bias_model : str
        As `simulate_imu`.  Long recordings stream with `sim.static_imu.StaticImu`.
    **static_kwargs
        Passed to `scenarios.static` (lat, lon, h, heading, roll, pitch).

    Returns
    -------
    ImuData

    """
    truth = static(duration=duration, rate=rate, **static_kwargs)
    return simulate_imu(truth, spec, seed, bias_model=bias_model)
