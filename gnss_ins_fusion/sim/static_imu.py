"""
Static IMU recordings of any grade, for Allan-variance work.

`StaticImu` streams a recording chunk by chunk (10 h at 400 Hz in bounded memory).  Its sensor
model is `imu_sim.simulate_imu`'s (`imu_errors`), with the ideal outputs of a vehicle at rest.
"""

from gnss_ins_fusion.core.nav import units
from gnss_ins_fusion.sim.imu_errors import (bias_samples, in_run_bias, misalignment_matrix,
                                            noise_sigmas)
from gnss_ins_fusion.sim.scenarios import static
import numpy as np


class StaticImu:
    """
    A static IMU recording streamed in chunks.

    ``for t, gyro, accel in StaticImu(spec, rate).chunks(duration)``; t [s] from 0, gyro [rad/s]
    and accel [m/s^2] (n, 3) in the body FRD frame.  The vehicle is at rest at (lat, lon, h) with
    attitude (roll, pitch, heading) [rad]; ``bias_model`` as in the module docstring.  The same
    seed gives the same data for any chunk size.
    """

    def __init__(self, spec, rate, seed=0, bias_model='flicker', **static_kwargs):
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
            m = misalignment_matrix(rng_err, units.mrad_to_si(spec.misalignment))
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
        """Return the whole recording as (t, gyro, accel) arrays."""
        parts = list(self.chunks(duration))
        return tuple(np.concatenate([p[k] for p in parts]) for k in range(3))
