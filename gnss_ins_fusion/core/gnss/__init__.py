"""
GNSS processing (numpy only): RINEX, broadcast ephemeris, corrections, single-point positioning.

Conventions (in addition to the package's, `gnss_ins_fusion`)
-------------------------------------------------------------
Time
    GPS time as float seconds since the GPS epoch, 1980-01-06 00:00:00 GPST (`gnss_time`
    converts to and from weeks, BDT, UTC and calendars).
Satellites
    RINEX 3 identifiers: system letter and two-digit number, 'G05', 'E11', 'C23', 'R07',
    'J02'.  Systems: G GPS, E Galileo, C BeiDou, J QZSS, R GLONASS, S SBAS, I NavIC.
Frames
    ECEF for satellites and receivers (WGS-84; Galileo's GTRF and BeiDou's CGCS2000 agree
    with it to centimetres, which is ignored).
Units
    Metres, seconds, radians; Doppler as pseudorange rate [m/s]; C/N0 [dB-Hz].

"""
