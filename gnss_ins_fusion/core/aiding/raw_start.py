"""
The start fix of a raw GNSS epoch, and how much the tightly coupled INS may trust it.

Before navigation starts, a raw epoch (`gnss_raw.GnssRaw`) gives the initializer its
single-point position as a loosely coupled fix, `RawStartFix`, and its Doppler velocity as
a `GnssVelocity` (`startup_measurements`, from the epoch's single-point solution,
`spp_solution`).  The heading-free filter
(`init.heading_free`) averages those fixes as if their errors were independent, which they
are not: the ionosphere and troposphere models' errors (and multipath) of a satellite stay
for minutes, so ten seconds of fixes know the position hardly better than one.  Its
covariance at the hand-over to the INS (0.5 m on the simulated drive) then claims less than
the error of the averaged fixes (1-3 m), and a tightly coupled filter, which weights the
pseudoranges with the atmosphere errors inflated for their correlation
(`RawSettings.correlated_inflation`), keeps such a start error for minutes.

`RawStartFix.start_cov_floor` is the least position covariance the tightly coupled INS
starts with: the covariance of the epoch's own single-epoch solution under the filter's own
pseudorange model and weights (`GnssRaw.linearize`, its inflated R), solved for position,
receiver clock and inter-system biases:

    P_floor = [(G^T R^-1 G)^-1]_pos,   G = dz/d(r_ned, b, isb)

so that the INS trusts the start no more than its own model trusts one epoch, and the
pseudoranges after the start decide the position by the same weights as ever after.  A
loosely coupled filter (no clock states) gets None: its fixes are what it navigates by.
"""

from gnss_ins_fusion.core.aiding.gnss import GnssPosition, GnssVelocity
from gnss_ins_fusion.core.gnss.ephemeris import C_LIGHT, SatState
from gnss_ins_fusion.core.gnss.spp import GivenSource, solve_epoch, SppConfig
from gnss_ins_fusion.core.nav import earth
from gnss_ins_fusion.core.nav.state import NavState, StateIndex
import numpy as np

MAX_PDOP = 10.0     # an epoch of a weaker geometry gives no start fix


class RawStartFix(GnssPosition):
    """The single-point position fix of a raw epoch (see the module docstring)."""

    def __init__(self, time, lat, lon, h, cov_ned, epoch, lever_arm=None):
        super().__init__(time, lat, lon, h, cov_ned, lever_arm=lever_arm)
        self.epoch = epoch                  # the `GnssRaw` it was solved from

    def start_cov_floor(self, idx):
        """
        Return the least start position covariance (3, 3) NED [m^2] for ``idx``, or None.

        None for a filter without clock states (loosely coupled) or when the epoch's rows do
        not determine position and clock.
        """
        if idx.CLK is None:
            return None
        n_isb = 0 if idx.ISB is None else idx.ISB.stop - idx.ISB.start
        at_fix = StateIndex.build(clock=True, n_isb=n_isb)
        nav = NavState(t=self.time, lat=self.lat, lon=self.lon, h=self.h, vel_ned=np.zeros(3),
                       quat_nb=np.array([1.0, 0.0, 0.0, 0.0]), isb=np.zeros(n_isb))
        lin = self.epoch.linearize(nav, at_fix)
        n = lin.n_code
        cols = list(range(at_fix.POS.start, at_fix.POS.stop)) + [at_fix.CLK.start]
        if at_fix.ISB is not None:
            cols += list(range(at_fix.ISB.start, at_fix.ISB.stop))
        G = lin.H[:n][:, cols]
        G = G[:, np.any(G != 0.0, axis=0)]        # an inter-system bias with no satellite
        if n < G.shape[1]:
            return None
        var = np.diag(lin.R)[:n]
        info = G.T @ (G / var[:, None])
        try:
            cov = np.linalg.inv(info)[0:3, 0:3]
        except np.linalg.LinAlgError:
            return None
        if not np.all(np.isfinite(cov)) or np.any(np.diag(cov) <= 0.0):
            return None
        return 0.5 * (cov + cov.T)


def spp_solution(epoch):
    """
    Return the single-point solution of ``epoch`` (`GnssRaw`) at the antenna.

    `gnss.spp.solve_epoch` from the satellite states, delays and C/N0 the epoch carries;
    ``ok`` False when it has too few satellites.
    """
    ok = np.isfinite(epoch.pr) & np.isfinite(epoch.sat_pos).all(axis=1)
    ok &= np.isfinite(epoch.sat_clock)
    states = {epoch.sats[k]: SatState(pos=epoch.sat_pos[k], vel=epoch.sat_vel[k],
                                      clock_bias=epoch.sat_clock[k] / C_LIGHT,
                                      clock_drift=epoch.sat_clock_drift[k] / C_LIGHT)
              for k in np.flatnonzero(ok)}
    sats = [epoch.sats[k] for k in np.flatnonzero(ok)]
    given = np.isfinite(epoch.iono[ok]).all() and np.isfinite(epoch.tropo[ok]).all()
    iono = None
    if epoch.klobuchar is not None:
        iono = {'GPSA': epoch.klobuchar[0], 'GPSB': epoch.klobuchar[1]}
    cfg = SppConfig(elevation_mask_deg=epoch.settings.elevation_mask_deg)
    cn0 = epoch.cn0[ok] if np.isfinite(epoch.cn0[ok]).all() else None
    return solve_epoch(epoch.t_gpst, sats, epoch.pr[ok], GivenSource(states), iono=iono,
                       pr_rate=epoch.rate[ok], cn0=cn0, x0=None, config=cfg,
                       extra_delay=(epoch.iono[ok] + epoch.tropo[ok]) if given else None)


def startup_measurements(epoch):
    """
    Return the single-point fixes of ``epoch`` (`GnssRaw`) for the initializer.

    Before navigation starts: the single-point position (`RawStartFix`) and Doppler velocity
    as loosely coupled fixes; empty when the epoch has too few satellites or a PDOP above
    `MAX_PDOP`.  The antenna-to-IMU lever arm applies to them as to any fix.
    """
    sol = spp_solution(epoch)
    if not sol.ok or sol.dop['PDOP'] > MAX_PDOP:
        return []
    lat, lon, h = earth.ecef_to_lla(sol.pos_ecef)
    mat_en = earth.mat_en(lat, lon)
    scale = max(1.0, sol.sigma0) ** 2
    out = [RawStartFix(epoch.time, lat, lon, h, scale * mat_en.T @ sol.cov_pos @ mat_en,
                       epoch, lever_arm=epoch.lever_arm)]
    if sol.vel_ecef is not None:
        sigma = epoch.settings.rate_sigma_zenith * sol.dop['PDOP'] * 2.0
        out.append(GnssVelocity(epoch.time, mat_en.T @ sol.vel_ecef, sigma * sigma,
                                lever_arm=epoch.lever_arm))
    return out
