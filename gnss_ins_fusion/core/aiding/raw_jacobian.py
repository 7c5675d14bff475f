"""The Jacobian of the tightly coupled pseudorange-rate rows (`gnss_raw.GnssRaw.linearize`)."""

from gnss_ins_fusion.core.aiding.gnss import (add_mount_lever_jacobian, gyro_rate_jacobians,
                                              transport_rate_vel_jacobian)
from gnss_ins_fusion.core.gnss.ephemeris import C_LIGHT, OMEGA_E_GPS
from gnss_ins_fusion.core.nav import earth
from gnss_ins_fusion.core.nav.attitude import cross3, skew
import numpy as np

_OMEGA_E = OMEGA_E_GPS


def rate_rows(Hr, nav, idx, lever, u_ned, rho, dv_ned, mat_en, sat_pos,
              v_a_ned):
    """
    Fill the rows ``Hr`` of d Pdot / d(error state) of the pseudorange rates.

    Through v_a (VEL, ATT, BG, SG, LEVER; the antenna velocity of `gnss.antenna_velocity`)
    and through the line of sight's change with position, d(u . dv)/d r_a =
    -(dv - u (u . dv))/rho.
    """
    c_nb = nav.mat_nb
    omega = np.asarray(nav.omega_ib_b, dtype=float)
    c_wl = c_nb @ cross3(omega, lever)
    c_l = c_nb @ lever
    w_ie = earth.earth_rate_ned(nav.lat)
    # Sagnac rate: d/d v_a of w_e/c (ys va_x - xs va_y), in NED
    sag = _OMEGA_E / C_LIGHT * np.column_stack(
        [sat_pos[:, 1], -sat_pos[:, 0], np.zeros(len(sat_pos))]) @ mat_en
    g = -u_ned + sag                                      # d Pdot / d v_a (NED)
    Hr[:, idx.VEL] = g
    # v_a = v + C (w x l) - w_ie x (C l): C_est a = C a + (C a) x phi
    Hr[:, idx.ATT] = g @ (skew(c_wl) - skew(w_ie) @ skew(c_l))
    d_bg, d_sg = gyro_rate_jacobians(nav)
    c_lx = c_nb @ skew(lever)
    Hr[:, idx.BG] = g @ (-c_lx @ d_bg)
    if idx.SG is not None:
        Hr[:, idx.SG] = g @ (-c_lx @ d_sg)
    if idx.LEVER is not None:
        Hr[:, idx.LEVER] = g @ (c_nb @ skew(omega) - skew(w_ie) @ c_nb)
    # position: through the line of sight, and through the NED frame the velocity is
    # resolved in (a move dr turns it by d theta = T dr, T the transport-rate map:
    # C_en v -> C_en (I + [d theta x]) v)
    proj = dv_ned - u_ned * np.einsum('ij,ij->i', u_ned, dv_ned)[:, None]
    turn = -skew(v_a_ned) @ transport_rate_vel_jacobian(nav.lat, nav.h)
    h_pos = -proj / rho[:, None] + g @ turn
    Hr[:, idx.POS] = h_pos
    # the antenna position moves with the attitude and the lever arm: r_a = r + C l
    Hr[:, idx.ATT] += h_pos @ skew(c_l)
    if idx.LEVER is not None:
        Hr[:, idx.LEVER] += h_pos @ c_nb
    # a vehicle-frame arm turns with the mounting (`gnss.add_mount_lever_jacobian`)
    add_mount_lever_jacobian(Hr, nav, idx, lever,
                             g @ (c_nb @ skew(omega) - skew(w_ie) @ c_nb) + h_pos @ c_nb)
