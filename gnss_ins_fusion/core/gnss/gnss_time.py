"""
GNSS time scales as float seconds since the GPS epoch (1980-01-06 00:00:00 GPST).

A float64 count of seconds since 1980 resolves about 0.2 us today: 0.8 mm of satellite motion,
well below what positioning needs (the pseudorange itself carries the receiver clock).

Scales [IS-GPS-200 20.3.3.5.2.4; Galileo OS SIS ICD 5.1.2; BDS-SIS-ICD-B1I 3.0 sec. 4]:
* GPST: continuous, no leap seconds; GPS week 0 began at the GPS epoch.
* GST (Galileo): aligned with GPST (the broadcast GGTO, a few ns, is ignored); GST week 0
  began on 1999-08-22, 1024 GPS weeks later (RINEX gives Galileo weeks on the GPS count).
* BDT (BeiDou): BDT = GPST - 14 s; BDT week 0 began on 2006-01-01 00:00:00 BDT, GPS week 1356.
* UTC = GPST - leap seconds (`LEAP_SECONDS`); GLONASS time = UTC(SU) + 3 h.
"""

import datetime

SECONDS_PER_WEEK = 604800.0
BDT_MINUS_GPST = -14.0                 # [s]
BDT_WEEK_ZERO = 1356                   # GPS week of BDT week 0
_GPS_EPOCH = datetime.date(1980, 1, 6).toordinal()
UNIX_AT_GPS_EPOCH = 315964800.0       # [s] POSIX time of 1980-01-06 00:00:00 UTC

# (first UTC day of the new offset, GPST - UTC [s]) from the IERS bulletins C
_LEAPS = ((1981, 7, 1, 1), (1982, 7, 1, 2), (1983, 7, 1, 3), (1985, 7, 1, 4), (1988, 1, 1, 5),
          (1990, 1, 1, 6), (1991, 1, 1, 7), (1992, 7, 1, 8), (1993, 7, 1, 9), (1994, 7, 1, 10),
          (1996, 1, 1, 11), (1997, 7, 1, 12), (1999, 1, 1, 13), (2006, 1, 1, 14),
          (2009, 1, 1, 15), (2012, 7, 1, 16), (2015, 7, 1, 17), (2017, 1, 1, 18))


def gpst_from_calendar(year, month, day, hour=0, minute=0, second=0.0):
    """
    Return the seconds since the GPS epoch of a calendar date and time.

    The date and time are in the same scale's count (GPST, or any scale whose calendar is
    read the same way; convert offsets separately).

    Whole days are counted with integers, so no precision is lost before the seconds.
    """
    days = datetime.date(int(year), int(month), int(day)).toordinal() - _GPS_EPOCH
    return days * 86400.0 + int(hour) * 3600.0 + int(minute) * 60.0 + float(second)


def leap_seconds(t_gpst):
    """GPST - UTC [s] at GPS time ``t_gpst`` (0 before 1981-07-01)."""
    n = 0
    for y, m, d, k in _LEAPS:
        # from 00:00:00 UTC of that day, which is GPST = that day + k s
        if t_gpst >= gpst_from_calendar(y, m, d) + k:
            n = k
    return float(n)


def gpst_from_utc(t_utc):
    """
    Return the GPS time of a UTC time given as seconds since 1980-01-06 00:00:00 UTC.

    The input is counted without leap seconds (as a POSIX time is, shifted by 315964800 s).
    """
    n = 0
    for y, m, d, k in _LEAPS:
        if t_utc >= gpst_from_calendar(y, m, d):
            n = k
    return t_utc + n


def week_tow(t_gpst):
    """(GPS week, seconds of week) of a GPS time."""
    week = int(t_gpst // SECONDS_PER_WEEK)
    return week, t_gpst - week * SECONDS_PER_WEEK


def gpst_from_week_tow(week, tow):
    """GPS time from a GPS week (full count, no 1024 roll-over) and seconds of week."""
    return week * SECONDS_PER_WEEK + tow


def gpst_from_bdt_week_tow(bdt_week, bdt_tow):
    """GPS time from a BDT week and seconds of week (BDT = GPST - 14 s)."""
    return (bdt_week + BDT_WEEK_ZERO) * SECONDS_PER_WEEK + bdt_tow - BDT_MINUS_GPST
