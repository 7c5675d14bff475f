"""
gnss_ins_fusion: GNSS/INS integration for ROS 2 Jazzy.

Conventions (stated once; every module follows them)
----------------------------------------------------
Frames
    n   navigation frame: local-level North-East-Down (NED) at the current position.
    b   body (IMU) frame inside the core: Forward-Right-Down (FRD).
    e   Earth-centred Earth-fixed (ECEF, WGS-84).
    i   inertial frame.
    At the ROS edges (REP-103/105) positions and velocities are East-North-Up (ENU) and the
    body frame is Forward-Left-Up (FLU); `gnss_ins_fusion.core.nav.frames` holds the only
    conversions between the two.
Naming
    ``mat_ab`` is the rotation matrix that projects a vector from frame b to frame a:
    ``v_a = mat_ab @ v_b``.  So ``mat_nb`` is C_b^n (body to navigation).
    ``quat_ab`` is the matching unit quaternion, Hamilton convention, stored as
    ``[w, x, y, z]`` (scalar first), with ``v_a = quat_ab * v_b * conj(quat_ab)``.
    ``omega_ab_c`` is the angular rate of frame b relative to frame a, resolved in frame c
    (``omega_ie_n`` is Earth rate in the navigation frame).
    ``vel_ned`` is the velocity of the body relative to the Earth, resolved in n.
Units
    SI and radians everywhere inside the core: m, m/s, m/s^2, rad, rad/s, s.  Geodetic
    latitude and longitude are radians, height is metres above the WGS-84 ellipsoid.
    Degrees and datasheet units (deg/sqrt(h), deg/h, mg, ppm) appear only at the edges and are
    converted by `gnss_ins_fusion.core.nav.units`.
Time
    Float seconds (a ROS stamp converted once at the edge).
Error state
    The filter is an error-state EKF with error = estimate - truth (Shin 2005, Sec. 2.3).
    Attitude error is the phi-angle in n: ``mat_nb_est = (I - [phi x]) mat_nb_true``.
    The layout is declared once in `gnss_ins_fusion.core.nav.state`.

References
----------
    [Groves]  P. D. Groves, Principles of GNSS, Inertial, and Multisensor Integrated
              Navigation Systems, 2nd ed., 2013.
    [Shin]    E.-H. Shin, Estimation Techniques for Low-Cost Inertial Navigation, UCGE
              Report 20219, University of Calgary, 2005.
    [Savage]  P. G. Savage, Strapdown Inertial Navigation Integration Algorithm Design,
              J. Guidance, Control and Dynamics 21(1) and 21(2), 1998.
    [Titterton] D. Titterton, J. Weston, Strapdown Inertial Navigation Technology, 2nd ed.

"""

__version__ = '0.1.0'
