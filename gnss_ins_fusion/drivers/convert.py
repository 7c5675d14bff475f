"""
Convert GNSS receiver logs into ROS 2 bags of observation tables (`gnss-ins-fusion convert`).

    gnss-ins-fusion convert rinex OBS NAV --out BAG [--topic T] [--frame-id F] [--sat-states]
    gnss-ins-fusion convert gsdc device_gnss.csv --out BAG [--truth ground_truth.csv]

Each receiver epoch becomes one sensor_msgs/PointCloud2 observation table
(`gnss_ins_fusion.core.gnss.obs_table`) on ``/gnss/observations``, one row per satellite: each
system's single-frequency reference signal (GPS/QZSS L1 C/A, Galileo E1, BeiDou B1I, GLONASS
G1 C/A), the signals the broadcast group delays refer to; other signals are counted as
skipped.  The header stamp is the epoch's UTC as a POSIX time (GPS time - leap seconds +
315964800 s): these logs have no robot clock, so UTC stands in for it.  The bags are rosbag2
(sqlite3, metadata version 9) with the ROS2_JAZZY typestore; an existing output is refused.

RINEX: pseudorange_rate = -wavelength x Doppler [m/s] (wavelength c / f of the band: GPS L1 and
Galileo E1 1575.42 MHz, BeiDou B1I 1561.098 MHz, GLONASS 1602 + k x 0.5625 MHz with k from
the header's GLONASS SLOT / FRQ #), carrier_phase the L code [cycles], cn0 the S code;
lock_time is 0 where the phase's loss-of-lock indicator (bit 0) is set and NaN otherwise.
With ``sat_states`` the satellite fields come from the navigation file's broadcast ephemeris
at transmit time, in the ECEF frame of the transmit time (no Earth-rotation correction);
sat_clock_bias = c (clock - group delay).  Rows without an ephemeris keep NaN there (GLONASS
always: its orbits are not read) and are counted.  Nothing else comes from the navigation file.

GSDC: the reference signals `gsdc.read_device_gnss` keeps, with the file's satellite state
(SvClockBiasMeters includes the group delay), modelled delays, rates and uncertainties;
carrier_phase = AccumulatedDeltaRangeMeters / wavelength where its state is valid.  Google's
IsrbMeters has no field in the table and is not written.  With a ground truth (``--truth``, or
``ground_truth.csv`` beside the input) also ``/ground_truth/fix`` sensor_msgs/NavSatFix.
"""

import collections
import csv
import dataclasses
import heapq
import math
import pathlib
import shutil
import time

from gnss_ins_fusion.core.gnss import ephemeris, gnss_time, gsdc, obs_table, rinex_nav, rinex_obs
from gnss_ins_fusion.core.gnss.ephemeris import C_LIGHT
from gnss_ins_fusion.msgs import obs_cloud
import numpy as np
from rosbags.rosbag2 import Writer
from rosbags.typesys import get_typestore, Stores

TOPIC_OBS = '/gnss/observations'
TOPIC_TRUTH_FIX = '/ground_truth/fix'
_PC2, _FIX = 'sensor_msgs/msg/PointCloud2', 'sensor_msgs/msg/NavSatFix'
# reference signal of each system: RINEX 3 pseudorange codes in order of preference
REFERENCE_CODES = {'G': ('C1C',), 'J': ('C1C',), 'E': ('C1C', 'C1X', 'C1B'), 'C': ('C2I',),
                   'R': ('C1C',)}
_REF_SIGNALS = {k: {c[1:] for c in v} for k, v in REFERENCE_CODES.items()}
CARRIER_HZ = {'G': 1575.42e6, 'J': 1575.42e6, 'E': 1575.42e6, 'C': 1561.098e6}
GLONASS_G1_HZ, GLONASS_G1_STEP_HZ = 1602.0e6, 0.5625e6
GSDC_BANDS = {'GPS_L1': 1, 'QZS_J1': 1, 'GAL_E1': 1, 'BDS_B1I': 2}
_ADR_VALID, _ADR_RESET, _ADR_CYCLE_SLIP = 1, 2, 4      # Android AccumulatedDeltaRangeState
_NAN = float('nan')


@dataclasses.dataclass
class ConvertSummary:
    """
    What a conversion wrote.

    ``epochs`` tables with ``rows`` rows in all, ``truth_fixes`` ground-truth fixes, ``skipped``
    signals by reason, ``notes`` (rows kept with fields left NaN, by reason), ``elapsed_s`` [s].
    """

    out: str
    epochs: int = 0
    rows: int = 0
    truth_fixes: int = 0
    skipped: collections.Counter = dataclasses.field(default_factory=collections.Counter)
    notes: collections.Counter = dataclasses.field(default_factory=collections.Counter)
    elapsed_s: float = 0.0

    def line(self):
        """Return a one-line summary."""
        fmt = (lambda c: ', '.join(f'{k} {v}' for k, v in sorted(c.items())) or 'none')
        truth = f', {self.truth_fixes} truth fixes' if self.truth_fixes else ''
        return (f'wrote {self.out}: {self.epochs} epochs, {self.rows} rows{truth} in '
                f'{self.elapsed_s:.2f} s; skipped signals: {fmt(self.skipped)}; '
                f'rows with NaN fields: {fmt(self.notes)}')


def posix_stamp(t_gpst):
    """
    Convert GPS time [s] to the UTC POSIX stamp (sec, nanosec).

    t - leap seconds + 315964800 s, whole seconds as integers so the fraction keeps the
    input's precision.
    """
    sec = math.floor(t_gpst)
    nsec = int(round((t_gpst - sec) * 1e9))
    sec, nsec = sec + nsec // 1_000_000_000, nsec % 1_000_000_000
    return (int(sec - gnss_time.leap_seconds(t_gpst) + gnss_time.UNIX_AT_GPS_EPOCH), nsec)


def _wavelength(sat, slots):
    """Carrier wavelength [m] of the reference signal, None for GLONASS without a slot."""
    if sat[0] == 'R':
        k = slots.get(sat)
        return None if k is None else C_LIGHT / (GLONASS_G1_HZ + k * GLONASS_G1_STEP_HZ)
    return C_LIGHT / CARRIER_HZ[sat[0]]


def _broadcast(store, sat, t_rx, pr):
    """
    Return (pos, vel, c (clock - group delay), c drift) at transmit time, or None.

    From the broadcast ephemeris, in the ECEF frame of the transmit time; None without an
    ephemeris.
    """
    t_sv = t_rx - pr / C_LIGHT
    eph = store.select(sat, t_sv)
    if eph is None:
        return None
    st = ephemeris.satellite_state(eph, t_sv)
    st = ephemeris.satellite_state(eph, t_sv - st.clock_bias)
    return (st.pos, st.vel, C_LIGHT * (st.clock_bias - ephemeris.group_delay(eph)),
            C_LIGHT * st.clock_drift)


def _put_states(table, i, pos, vel, clock_m, drift_m_s):
    table['sat_x'][i], table['sat_y'][i], table['sat_z'][i] = pos
    table['sat_vx'][i], table['sat_vy'][i], table['sat_vz'][i] = vel
    table['sat_clock_bias'][i], table['sat_clock_drift'][i] = clock_m, drift_m_s


def rinex_tables(header, epochs, store=None, summary=None):
    """
    Yield (stamp (sec, nanosec), table) per RINEX epoch (see the module docstring).

    ``store``: an `ephemeris.EphemerisStore` for the satellite fields; counts go to
    ``summary`` (a `ConvertSummary`).
    """
    summary = summary or ConvertSummary('')
    for ep in epochs:
        rows = []
        for j, sat in enumerate(ep.sats):
            finite = [c for c in ep.obs if c[0] == 'C' and math.isfinite(ep.obs[c][j])]
            if sat[0] not in REFERENCE_CODES:
                summary.skipped[f'{sat[0]} (system not converted)'] += len(finite)
                continue
            ref = next((c for c in REFERENCE_CODES[sat[0]] if c in finite), None)
            for c in finite:
                if c != ref:
                    summary.skipped[f'{sat[0]} {c} (not the reference signal)'] += 1
            if ref is not None:
                rows.append((j, sat, ref))
            elif any(c[1:] in _REF_SIGNALS[sat[0]] and math.isfinite(ep.obs[c][j])
                     for c in ep.obs):         # the reference signal without a code (Doppler)
                summary.skipped[f'{sat[0]} {REFERENCE_CODES[sat[0]][0]} without a value'] += 1
        table = obs_table.empty(len(rows))
        table['gps_week'], table['gps_tow'] = gnss_time.week_tow(ep.t_gpst)
        nan = np.full(len(ep.sats), _NAN)
        for i, (j, sat, code) in enumerate(rows):
            def val(kind):
                return ep.obs.get(kind + code[1:], nan)[j]
            table['constellation'][i], table['svid'][i] = ord(sat[0]), int(sat[1:])
            table['band'][i], table['attribute'][i] = int(code[1]), ord(code[2])
            table['pseudorange'][i] = ep.obs[code][j]
            table['carrier_phase'][i], table['cn0'][i] = val('L'), val('S')
            lli = ep.lli.get('L' + code[1:])
            if lli is not None and lli[j] & 1:
                table['lock_time'][i] = 0.0
            lam = _wavelength(sat, header.glonass_slots)
            if lam is not None:
                table['pseudorange_rate'][i] = -lam * val('D')
            elif math.isfinite(val('D')):
                summary.notes['GLONASS rate (no frequency slot)'] += 1
            if store is not None:
                st = _broadcast(store, sat, ep.t_gpst, ep.obs[code][j])
                if st is None:
                    summary.notes[f'{sat[0]} satellite state (no ephemeris)'] += 1
                else:
                    _put_states(table, i, *st)
        yield posix_stamp(ep.t_gpst), table


def _gsdc_extras(path, summary):
    """
    Read the extra values per (utcTimeMillis, satellite) of the kept rows.

    They are: attribute, pseudorange and rate sigmas [m, m/s], carrier phase [cycles], lock
    time [s]; the other rows are counted.
    """
    out = {}
    with open(path, newline='') as fh:
        for r in csv.DictReader(fh):
            signal = r.get('SignalType') or 'unknown'
            if signal not in gsdc.REFERENCE_SIGNALS:
                summary.skipped[f'{signal} (not a reference signal)'] += 1
                continue
            sat = gsdc._sat_id(r)
            if not r['SvPositionXEcefMeters'] or sat is None:
                summary.skipped[f'{signal} without derived satellite state'] += 1
                continue
            state = int(float(r.get('AccumulatedDeltaRangeState') or 0))
            f = gsdc._f(r, 'CarrierFrequencyHz')
            phase = gsdc._f(r, 'AccumulatedDeltaRangeMeters') * f / C_LIGHT
            lock = 0.0 if state & (_ADR_RESET | _ADR_CYCLE_SLIP) else _NAN
            out[int(r['utcTimeMillis']), sat] = (
                ord((r.get('CodeType') or '?')[0]), GSDC_BANDS[signal],
                gsdc._f(r, 'RawPseudorangeUncertaintyMeters'),
                gsdc._f(r, 'PseudorangeRateUncertaintyMetersPerSecond'),
                phase if state & _ADR_VALID else _NAN, lock)
    return out


def gsdc_tables(path, summary=None):
    """Yield (stamp (sec, nanosec), table) per epoch of a GSDC ``device_gnss.csv``."""
    summary = summary or ConvertSummary('')
    epochs = gsdc.read_device_gnss(path)
    if not epochs:
        raise ValueError(f'{path}: no reference-signal measurements with satellite states')
    extras = _gsdc_extras(path, summary)
    for ep in epochs:
        table = obs_table.empty(len(ep.sats))
        table['constellation'] = [ord(s[0]) for s in ep.sats]
        table['svid'] = [int(s[1:]) for s in ep.sats]
        table['gps_week'], table['gps_tow'] = gnss_time.week_tow(ep.t_rx)
        for name, col in zip(('attribute', 'band', 'pseudorange_sigma', 'pseudorange_rate_sigma',
                              'carrier_phase', 'lock_time'),
                             zip(*(extras[ep.utc_ms, s] for s in ep.sats))):
            table[name] = col
        table['pseudorange'], table['pseudorange_rate'], table['cn0'] = ep.pr, ep.pr_rate, ep.cn0
        table['iono_delay'], table['tropo_delay'] = ep.iono, ep.tropo
        for i, s in enumerate(ep.sats):
            st = ep.states[s]
            _put_states(table, i, st.pos, st.vel, C_LIGHT * st.clock_bias,
                        C_LIGHT * st.clock_drift)
        yield (ep.utc_ms // 1000, ep.utc_ms % 1000 * 1_000_000), table


def _truth_fixes(types, path, frame_id):
    """(stamp, NavSatFix) of a GSDC ground_truth.csv: status FIX, covariance unknown."""
    truth = gsdc.read_ground_truth(path)
    status_t = types['sensor_msgs/msg/NavSatStatus']
    status = status_t(status=status_t.STATUS_FIX, service=status_t.SERVICE_GPS)
    for ms, lat, lon, h in zip(truth['utc_ms'], np.degrees(truth['lat']),
                               np.degrees(truth['lon']), truth['h']):
        stamp = types['builtin_interfaces/msg/Time'](sec=int(ms // 1000),
                                                     nanosec=int(ms % 1000) * 1_000_000)
        yield (stamp.sec, stamp.nanosec), types[_FIX](
            header=types['std_msgs/msg/Header'](stamp=stamp, frame_id=frame_id), status=status,
            latitude=float(lat), longitude=float(lon), altitude=float(h),
            position_covariance=np.zeros(9),
            position_covariance_type=types[_FIX].COVARIANCE_TYPE_UNKNOWN)


def _write(out, streams, summary):
    """
    Write the (topic, msgtype, iterable of (stamp, message or table)) streams to a new bag.

    The bag is at ``out``, in stamp order; tables become PointCloud2.  A failed write
    removes it.
    """
    ts = get_typestore(Stores.ROS2_JAZZY)
    frame = {topic: fr for topic, _, _, fr in streams}

    def keyed(topic, items):
        for stamp, m in items:
            yield stamp[0] * 1_000_000_000 + stamp[1], topic, stamp, m
    merged = heapq.merge(*(keyed(t, items) for t, _, items, _ in streams), key=lambda r: r[0])
    writer = Writer(out, version=9)          # refuses an existing path
    try:
        with writer:
            conns = {t: writer.add_connection(t, mt, typestore=ts) for t, mt, _, _ in streams}
            for ns, topic, stamp, m in merged:
                if conns[topic].msgtype == _PC2:
                    summary.epochs += 1
                    summary.rows += len(m)
                    m = obs_cloud.obs_table_pointcloud2_rosbags(ts.types, m, stamp, frame[topic])
                else:
                    summary.truth_fixes += 1
                writer.write(conns[topic], ns, ts.serialize_cdr(m, conns[topic].msgtype))
    except BaseException:
        shutil.rmtree(out, ignore_errors=True)
        raise
    return summary


def _new_output(out, *inputs):
    """``out`` as a Path after checking that it does not exist and the inputs do."""
    out = pathlib.Path(out)
    if out.exists():
        raise FileExistsError(f'{out}: output exists (will not overwrite)')
    for p in inputs:
        if not pathlib.Path(p).is_file():
            raise FileNotFoundError(f'{p}: no such file')
    return out


def convert_rinex(obs_path, nav_path, out, topic=TOPIC_OBS, frame_id='gnss_link',
                  sat_states=False):
    """
    Convert RINEX observation + navigation files to a bag of observation tables at ``out``.

    Returns the `ConvertSummary`.  ``sat_states``: fill the satellite fields from the
    navigation file (see the module docstring).
    """
    t0 = time.perf_counter()
    out = _new_output(out, obs_path, nav_path)
    header, epochs = rinex_obs.read_obs(obs_path)
    nav = rinex_nav.read_nav(nav_path)
    if not epochs:
        raise ValueError(f'{obs_path}: no observation epochs')
    summary = ConvertSummary(str(out))
    store = ephemeris.EphemerisStore(nav) if sat_states else None
    _write(out, [(topic, _PC2, rinex_tables(header, epochs, store, summary), frame_id)],
           summary)
    summary.elapsed_s = time.perf_counter() - t0
    return summary


def convert_gsdc(device_path, out, truth=None, topic=TOPIC_OBS, frame_id='gnss_link'):
    """
    Convert a GSDC ``device_gnss.csv`` to a bag of observation tables at ``out``.

    Its ground truth (``truth``, or ``ground_truth.csv`` beside it when it exists) goes to
    ``/ground_truth/fix`` in the same bag; returns the `ConvertSummary`.
    """
    t0 = time.perf_counter()
    if truth is None and (pathlib.Path(device_path).parent / 'ground_truth.csv').is_file():
        truth = pathlib.Path(device_path).parent / 'ground_truth.csv'
    out = _new_output(out, device_path, *([truth] if truth is not None else []))
    summary = ConvertSummary(str(out))
    tables = list(gsdc_tables(device_path, summary))          # validates before writing
    streams = [(topic, _PC2, tables, frame_id)]
    if truth is not None:
        types = get_typestore(Stores.ROS2_JAZZY).types
        streams.append((TOPIC_TRUTH_FIX, _FIX, list(_truth_fixes(types, truth, frame_id)),
                        frame_id))
    _write(out, streams, summary)
    summary.elapsed_s = time.perf_counter() - t0
    return summary
