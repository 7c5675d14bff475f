"""
RINEX navigation files, versions 2.10/2.11 (GPS) and 3.0x (mixed).

The broadcast ephemerides and the ionosphere coefficients of the header are read.

    nav = read_nav('BRDM00DLR_S_20230730000_01D_MN.rnx')
    nav.ephemerides['G01']      # list of `KeplerEphemeris`, in file order
    nav.iono['GPSA'], nav.iono['GPSB']

Kepler-orbit systems are read: GPS (G), Galileo (E), BeiDou (C), QZSS (J).  GLONASS (R), SBAS
(S) and NavIC (I) records are skipped and counted in ``NavData.skipped`` (their orbits are
state vectors, not Kepler elements).

Record layout [RINEX 2.11 Table A4; RINEX 3.04 Table A6 (GPS), A8 (Galileo), A14 (BeiDou)]:
the first line holds the satellite, the clock reference time Toc in the system's own time
scale and af0, af1, af2; then seven "broadcast orbit" lines of four D19.12 fields each.
Times are converted to GPS time (`gnss_time`); the week fields are used to place Toe.
"""

import dataclasses
import math

from gnss_ins_fusion.core.gnss import gnss_time

KEPLER_SYSTEMS = 'GECJ'
# broadcast-orbit lines after the first line, per system (RINEX 3.04 Table A5-A19)
_ORBIT_LINES = {'G': 7, 'E': 7, 'C': 7, 'J': 7, 'I': 7, 'R': 3, 'S': 3}


@dataclasses.dataclass
class KeplerEphemeris:
    """
    One broadcast ephemeris of a Kepler-orbit satellite (GPS, Galileo, BeiDou, QZSS).

    Times are GPS time [s since 1980-01-06]; ``toe_sow`` is Toe as seconds of the system's
    week (what the orbit's node longitude uses).  Angles [rad] (RINEX stores radians),
    ``sqrt_a`` [m^0.5], clock terms [s, s/s, s/s^2], group delays [s]:
    GPS/QZSS ``tgd`` = TGD; Galileo ``tgd`` = BGD(E1, E5b), ``tgd2`` = BGD(E1, E5a);
    BeiDou ``tgd`` = TGD1 (B1I), ``tgd2`` = TGD2 (B2I).  ``health`` 0 is healthy.
    ``accuracy`` [m] (URA, SISA, or BeiDou URA).  ``iode`` is IODE / IODnav / AODE.
    """

    sat: str
    toc: float
    af0: float
    af1: float
    af2: float
    iode: float
    crs: float
    delta_n: float
    m0: float
    cuc: float
    e: float
    cus: float
    sqrt_a: float
    toe: float
    toe_sow: float
    cic: float
    omega0: float
    cis: float
    i0: float
    crc: float
    omega: float
    omega_dot: float
    idot: float
    week: int
    accuracy: float
    health: int
    tgd: float
    tgd2: float
    t_transmit: float
    data_sources: int = 0

    @property
    def system(self):
        return self.sat[0]


@dataclasses.dataclass
class NavData:
    """
    The contents of a navigation file.

    The ephemerides by satellite ('G05', ...), the header's ionosphere coefficients by
    RINEX 3 label ('GPSA', 'GPSB', 'GAL', 'BDSA', ...; RINEX 2 ION ALPHA/BETA become
    'GPSA'/'GPSB') and the count of records of other systems skipped.
    """

    version: float
    ephemerides: dict
    iono: dict
    leap_seconds: float
    skipped: dict


def _floats(line, start, n, path, lineno):
    """
    Read ``n`` D19.12 fields from column ``start``.

    Blank fields are 0 (RINEX 3.04 sec. 6.10: missing parameters are blank or zero).
    """
    out = []
    for k in range(n):
        field = line[start + 19 * k:start + 19 * (k + 1)].strip()
        try:
            out.append(_number(field.replace('D', 'E').replace('d', 'e')) if field else 0.0)
        except ValueError:
            raise ValueError(f'{path}:{lineno}: not a number: {field!r}') from None
    return out


def _number(text):
    """
    Return float(text), refusing 'nan' and 'inf'.

    No Fortran field writes them; a broken file must not give NaN or infinite orbit
    parameters.
    """
    x = float(text)
    if not math.isfinite(x):
        raise ValueError(f'not a finite number: {text!r}')
    return x


def _header(lines, path):
    """(version, ionosphere coefficients, leap seconds, index of the first data line)."""
    version = None
    iono, leap = {}, math.nan
    for k, line in enumerate(lines):
        label = line[60:80].strip()
        if k == 0:
            if 'RINEX VERSION / TYPE' not in line:
                raise ValueError(f'{path}: not a RINEX file (no RINEX VERSION / TYPE line)')
            try:
                version = float(line[:9])
            except ValueError:
                raise ValueError(f'{path}:1: bad RINEX version {line[:9]!r}') from None
            kind = line[20:21]
            if kind not in 'NGH' or (version < 3 and kind != 'N'):
                raise ValueError(f'{path}: not a GPS/mixed navigation file (type {kind!r})')
            if not (2.0 <= version < 4.0):
                raise ValueError(f'{path}: RINEX version {version} is not supported (2.x, 3.x)')
            continue
        if label == 'END OF HEADER':
            return version, iono, leap, k + 1
        try:          # a malformed number: the file and the line, not a bare ValueError
            if label == 'ION ALPHA':                    # RINEX 2
                iono['GPSA'] = _ion2(line)
            elif label == 'ION BETA':
                iono['GPSB'] = _ion2(line)
            elif label == 'IONOSPHERIC CORR':           # RINEX 3: A4, 4D12.4
                key = line[:4].strip()
                fields = (line[5 + 12 * i:17 + 12 * i].strip() for i in range(4))
                iono[key] = [_number(f.replace('D', 'E')) for f in fields if f]
            elif label == 'LEAP SECONDS':
                leap = _number(line[:6])
        except ValueError as exc:
            raise ValueError(f'{path}:{k + 1}: bad {label} record: {exc}') from None
    raise ValueError(f'{path}: no END OF HEADER')


def _ion2(line):
    """Read the four coefficients of an ION ALPHA / BETA line [RINEX 2.11 Table A4: 2X, 4D12.4]."""
    return [_number(line[2 + 12 * i:14 + 12 * i].replace('D', 'E')) for i in range(4)]


def read_nav(path):
    """
    Read a RINEX 2.x GPS or 3.x (mixed) navigation file into `NavData`.

    Raises ValueError (with the file and line) for a file that is not RINEX navigation
    data, an unsupported version, or a malformed or truncated record.
    """
    with open(path, encoding='ascii', errors='replace') as fh:
        lines = fh.read().splitlines()
    if not lines:
        raise ValueError(f'{path}: empty file')
    version, iono, leap, k = _header(lines, path)
    ephs, skipped = {}, {}
    v3 = version >= 3.0
    while k < len(lines):
        line = lines[k]
        if not line.strip():
            k += 1
            continue
        if v3:
            system = line[0]
            sat = f'{system}{int(line[1:3]):02d}' if line[1:3].strip().isdigit() else None
            n_orbit = _ORBIT_LINES.get(system)
            if sat is None or n_orbit is None:
                raise ValueError(f'{path}:{k + 1}: not a navigation record: {line[:20]!r}')
            if system == 'R' and version >= 3.05:
                n_orbit = 4
            start = 4
        else:
            system, n_orbit, start = 'G', 7, 3
            # I2 PRN: digits only (int() would take '-5' and give 'G-5')
            if not line[0:2].strip().isdigit():
                raise ValueError(f'{path}:{k + 1}: not a navigation record: {line[:22]!r}')
            sat = f'G{int(line[0:2]):02d}'
        if k + n_orbit >= len(lines):
            raise ValueError(f'{path}:{k + 1}: record of {sat} truncated at the end of file')
        if system not in KEPLER_SYSTEMS:
            skipped[system] = skipped.get(system, 0) + 1
            k += n_orbit + 1
            continue
        vals = _floats(line, 23 if v3 else 22, 3, path, k + 1)
        for j in range(1, n_orbit + 1):
            vals += _floats(lines[k + j], start, 4, path, k + j + 1)
        toc = _epoch(line, v3, system, path, k + 1)
        ephs.setdefault(sat, []).append(_kepler(sat, toc, vals))
        k += n_orbit + 1
    return NavData(version=version, ephemerides=ephs, iono=iono, leap_seconds=leap,
                   skipped=skipped)


def _epoch(line, v3, system, path, lineno):
    """Toc as GPS time.  RINEX 3: I4,5(1X,I2.2) from column 5; RINEX 2: 5I3,F5.1 from 3."""
    try:
        if v3:
            y, mo, d, h, mi, s = (int(line[4:8]), int(line[9:11]), int(line[12:14]),
                                  int(line[15:17]), int(line[18:20]), _number(line[21:23]))
        else:
            y, mo, d, h, mi = (int(line[2 + 3 * i:5 + 3 * i]) for i in range(5))
            s = _number(line[17:22])
            y += 1900 if y >= 80 else 2000
        # (inside the try: a month 13 is a bad epoch of this line too)
        t = gnss_time.gpst_from_calendar(y, mo, d, h, mi, s)
    except ValueError:
        raise ValueError(f'{path}:{lineno}: bad epoch {line[:23]!r}') from None
    # BeiDou records carry BDT
    return t - gnss_time.BDT_MINUS_GPST if system == 'C' else t


def _kepler(sat, toc, v):
    """Make an ephemeris of the 31 values of one Kepler record (first line and 7 orbit lines)."""
    system = sat[0]
    (af0, af1, af2, iode, crs, delta_n, m0, cuc, e, cus, sqrt_a, toe_sow, cic, omega0, cis,
     i0, crc, omega, omega_dot, idot, field2, week, _, accuracy, health, tgd, field4,
     t_tx_sow) = v[:28]
    week = int(round(week))
    if system == 'C':
        toe = gnss_time.gpst_from_bdt_week_tow(week, toe_sow)
        t_tx = gnss_time.gpst_from_bdt_week_tow(week, t_tx_sow)
        tgd, tgd2 = tgd, field4
    else:
        # GPS and QZSS weeks count from the GPS epoch; RINEX 3 gives Galileo weeks on the
        # GPS count too (RINEX 3.04 Table A8, "GAL Week # ... aligned to GPS week")
        toe = gnss_time.gpst_from_week_tow(week, toe_sow)
        t_tx = gnss_time.gpst_from_week_tow(week, t_tx_sow)
        if system == 'E':
            # BGD(E1, E5a) is the third field, BGD(E1, E5b) the fourth
            tgd, tgd2 = field4, tgd
        else:
            tgd2 = math.nan
    # a transmission time a week before the record's week (the week field is Toe's)
    if t_tx > toe + 302400.0:
        t_tx -= gnss_time.SECONDS_PER_WEEK
    return KeplerEphemeris(
        sat=sat, toc=toc, af0=af0, af1=af1, af2=af2, iode=iode, crs=crs, delta_n=delta_n,
        m0=m0, cuc=cuc, e=e, cus=cus, sqrt_a=sqrt_a, toe=toe, toe_sow=toe_sow, cic=cic,
        omega0=omega0, cis=cis, i0=i0, crc=crc, omega=omega, omega_dot=omega_dot, idot=idot,
        week=week, accuracy=accuracy, health=int(round(health)), tgd=tgd, tgd2=tgd2,
        t_transmit=t_tx, data_sources=int(round(field2)) if system == 'E' else 0)
