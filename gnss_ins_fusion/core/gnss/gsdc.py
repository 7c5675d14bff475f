"""
Google Smartphone Decimeter Challenge (2022) files.

``device_gnss.csv`` (Android raw measurements with Google's derived values) and
``ground_truth.csv``.

    epochs = read_device_gnss('device_gnss.csv')        # list of GsdcEpoch
    truth = read_ground_truth('ground_truth.csv')       # dict of arrays

Column meanings follow the GSDC 2022 data description: the receiver time of an epoch is
TimeNanos - (FullBiasNanos + BiasNanos) in GPS time; RawPseudorangeMeters is the code
pseudorange; SvPosition/SvVelocity are ECEF at the transmit time (in the ECEF frame of that
time); SvClockBiasMeters includes the relativistic term and the group delay; IsrbMeters is
the inter-signal range bias Google estimated, IonosphericDelayMeters and
TroposphericDelayMeters its models.  Only each system's reference signal is kept (GPS L1 C/A,
QZSS L1, Galileo E1, BeiDou B1I): the signals the broadcast group delays refer to.
"""

import csv
import dataclasses
import math

from gnss_ins_fusion.core.gnss import gnss_time
from gnss_ins_fusion.core.gnss.ephemeris import C_LIGHT, SatState
import numpy as np

# Android GnssStatus constellation types -> RINEX system letters
CONSTELLATION = {'1': 'G', '2': 'S', '3': 'R', '4': 'J', '5': 'C', '6': 'E', '7': 'I'}
REFERENCE_SIGNALS = {'GPS_L1', 'QZS_J1', 'GAL_E1', 'BDS_B1I'}
_NEED = {'utcTimeMillis', 'TimeNanos', 'FullBiasNanos', 'BiasNanos', 'Svid',
         'ConstellationType', 'SignalType', 'RawPseudorangeMeters', 'SvPositionXEcefMeters',
         'SvClockBiasMeters'}
# the numbers of a kept row, parsed while reading it (so that a bad one names its line)
_FLOATS = ('BiasNanos', 'RawPseudorangeMeters', 'PseudorangeRateMetersPerSecond', 'Cn0DbHz',
           'SvClockBiasMeters', 'SvClockDriftMetersPerSecond', 'IsrbMeters',
           'IonosphericDelayMeters', 'TroposphericDelayMeters') + tuple(
    f'{k}{a}{u}' for k, u in (('SvPosition', 'EcefMeters'), ('WlsPosition', 'EcefMeters'),
                              ('SvVelocity', 'EcefMetersPerSecond')) for a in 'XYZ')


@dataclasses.dataclass
class GsdcEpoch:
    """
    One receiver epoch.

    ``t_rx`` GPS time [s]; per satellite (``sats``, 'G05'): code pseudorange ``pr`` [m],
    pseudorange rate ``pr_rate`` [m/s], ``cn0`` [dB-Hz], Google's satellite ``states`` (`SatState`,
    clock [s] with the group delay), its modelled ``iono``/``tropo`` delays and inter-signal bias
    ``isrb`` [m]; ``utc_ms`` (the key of the ground truth) and Google's own weighted-least-squares
    position ``wls_ecef`` [m].
    """

    t_rx: float
    utc_ms: int
    sats: list
    pr: np.ndarray
    pr_rate: np.ndarray
    cn0: np.ndarray
    states: dict
    iono: np.ndarray
    tropo: np.ndarray
    isrb: np.ndarray
    wls_ecef: np.ndarray


def _f(row, key):
    """Column ``key`` of a CSV row as a float; NaN when blank or absent (a short row)."""
    v = row.get(key, '')
    try:
        return float(v) if v not in ('', None) else float('nan')
    except ValueError:
        raise ValueError(f'{key}: not a number: {v!r}') from None


def _int(row, key):
    """
    Return column ``key`` of a CSV row as an integer.

    Android's are int64: a larger one is an error, as is a blank or absent one.
    """
    v = row.get(key)
    try:
        n = int(v)
    except (TypeError, ValueError):      # None: a short row
        raise ValueError(f'{key}: not an integer: {v!r}') from None
    if not -2 ** 63 <= n < 2 ** 63:
        raise ValueError(f'{key}: {v!r} is not a 64-bit integer')
    return n


def _sat_id(row):
    """Return the RINEX satellite id ('G05') of a row; None for a constellation unknown here."""
    system = CONSTELLATION.get(row['ConstellationType'])
    if system is None:
        return None
    svid = _int(row, 'Svid')
    if system == 'J' and svid > 192:
        svid -= 192                       # Android QZSS svids are 193-202 (PRN)
    return f'{system}{svid:02d}'


def read_device_gnss(path):
    """
    Read the reference-signal measurements of ``device_gnss.csv``.

    One `GsdcEpoch` per receiver epoch in file order.  Rows without derived values (no
    satellite position) or of other signals are left out (so are the missing last columns
    of a short row: NaN).  Raises ValueError when a required column is missing, and (naming
    the line) for a malformed number, a blank BiasNanos or bytes that are not UTF-8.
    """
    groups, missing = {}, None
    with open(path, newline='', encoding='utf-8') as fh:
        reader = csv.DictReader(fh)
        try:
            missing = _NEED - set(reader.fieldnames or ())
            for row in [] if missing else reader:
                if row['SignalType'] not in REFERENCE_SIGNALS or not row['SvPositionXEcefMeters']:
                    continue
                sat = _sat_id(row)
                if sat is None:
                    continue
                ints = [_int(row, k) for k in ('utcTimeMillis', 'TimeNanos', 'FullBiasNanos')]
                values = {k: _f(row, k) for k in _FLOATS}
                if not math.isfinite(values['BiasNanos']):     # the receiver time needs it
                    raise ValueError(f'BiasNanos: not a number: {row["BiasNanos"]!r}')
                groups.setdefault(ints[0], []).append((sat, ints, values))
        except UnicodeDecodeError:          # (a ValueError too: before the one below)
            raise ValueError(f'{path}: not UTF-8 text (after line {reader.line_num})') from None
        except (ValueError, csv.Error) as exc:
            raise ValueError(f'{path}, line {reader.line_num}: {exc}') from None
    if missing:
        raise ValueError(f'{path}: not a GSDC device_gnss.csv (missing {sorted(missing)})')
    epochs = []
    for utc_ms, items in groups.items():
        _, (_, time_nanos, full_bias), v0 = items[0]
        # GPS time of reception: TimeNanos - (FullBiasNanos + BiasNanos), integers first
        t_rx = (time_nanos - full_bias) * 1e-9 - v0['BiasNanos'] * 1e-9
        states = {}
        for sat, _, v in items:
            states[sat] = SatState(
                pos=np.array([v[f'SvPosition{a}EcefMeters'] for a in 'XYZ']),
                vel=np.array([v[f'SvVelocity{a}EcefMetersPerSecond'] for a in 'XYZ']),
                clock_bias=v['SvClockBiasMeters'] / C_LIGHT,
                clock_drift=v['SvClockDriftMetersPerSecond'] / C_LIGHT)
        col = (lambda key: np.array([v[key] for _, _, v in items]))
        epochs.append(GsdcEpoch(
            t_rx=t_rx, utc_ms=utc_ms, sats=[s for s, _, _ in items],
            pr=col('RawPseudorangeMeters'), pr_rate=col('PseudorangeRateMetersPerSecond'),
            cn0=col('Cn0DbHz'), states=states, iono=col('IonosphericDelayMeters'),
            tropo=col('TroposphericDelayMeters'), isrb=col('IsrbMeters'),
            wls_ecef=np.array([v0[f'WlsPosition{a}EcefMeters'] for a in 'XYZ'])))
    return epochs


def read_ground_truth(path):
    """
    Read ``ground_truth.csv``.

    Returns a dict of arrays ``utc_ms``, ``t_gpst`` [s], ``lat``, ``lon`` [rad], ``h`` [m]
    (WGS-84 ellipsoidal, as GSDC gives AltitudeMeters).  Raises ValueError for a file
    without these columns or rows, and (naming the line) for a malformed or missing value
    (every row is a reference: no NaN) or bytes that are not UTF-8.
    """
    keys = ('LatitudeDegrees', 'LongitudeDegrees', 'AltitudeMeters')
    utc_ms, lla, columns = [], [], False
    with open(path, newline='', encoding='utf-8') as fh:
        reader = csv.DictReader(fh)
        try:
            columns = {'UnixTimeMillis', *keys} <= set(reader.fieldnames or ())
            for r in reader if columns else []:
                utc_ms.append(_int(r, 'UnixTimeMillis'))
                lla.append([_f(r, k) for k in keys])
                if not all(map(math.isfinite, lla[-1])):
                    raise ValueError(f'no position: {[r.get(k) for k in keys]}')
        except UnicodeDecodeError:          # (a ValueError too: before the one below)
            raise ValueError(f'{path}: not UTF-8 text (after line {reader.line_num})') from None
        except (ValueError, csv.Error) as exc:
            raise ValueError(f'{path}, line {reader.line_num}: {exc}') from None
    if not utc_ms:
        raise ValueError(f'{path}: not a GSDC ground_truth.csv')
    utc_ms, lla = np.array(utc_ms), np.array(lla)
    t_utc = utc_ms * 1e-3 - gnss_time.UNIX_AT_GPS_EPOCH
    return {'utc_ms': utc_ms,
            't_gpst': np.array([gnss_time.gpst_from_utc(t) for t in t_utc]),
            'lat': np.radians(lla[:, 0]), 'lon': np.radians(lla[:, 1]), 'h': lla[:, 2]}
