"""Read RINEX 2.10/2.11 and 3.00-3.05 observation files into one numpy representation.

Both versions come out alike: satellite ids in the RINEX 3 form ('G03'; a blank RINEX 2 system
letter is GPS), observation codes in the RINEX 3 form (RINEX 2 codes mapped by `RINEX2_TO_3`;
its GPS L2 'W' choice assumes a semi-codeless P(Y) tracking receiver, what RINEX 2 P2 means).
Units are the file's [RINEX 3.04 sec. 3]: pseudorange C [m], phase L [cycles], Doppler D [Hz],
strength S [usually dB-Hz], divided by any header SYS / SCALE FACTOR.  Blank fields are NaN; a
pseudorange of exactly 0.0 is invalid, so C codes equal to 0.0 are NaN too (a zero phase,
Doppler or strength is kept as 0.0).

``t_gpst`` is the receiver's epoch time [s since 1980-01-06 00:00:00 GPST], in the time system
of TIME OF FIRST OBS (blank: the spec default, GPS for GPS and mixed files): GPS, GAL, QZS and
IRN are read as GPST, BDT = GPST - 14 s, GLO is UTC (leap seconds from `gnss_time`).  Event
epochs (flags 2-5) are skipped, but observation types redefined in flag 3/4 header records
apply to the later epochs; cycle-slip records (flag 6) are dropped; flag 1 epochs are kept.
Not handled: Hatanaka/gzip files, RINEX 4, scale factors in event records, WAVELENGTH FACT.
"""

import dataclasses
import math
import re
import types

import numpy as np

from gnss_ins_fusion.core.gnss import gnss_time

_NAN = float('nan')
_FIELD = 16           # one observation: F14.3 value, LLI, SSI [2.11, 3.04 Table A2]
_PER_LINE2 = 5        # RINEX 2 observations per 80-column line [2.11 Table A2]
_SATS_PER_LINE2 = 12  # RINEX 2 satellites per epoch line [2.11 Table A2]
_DEFAULT_TS = {'R': 'GLO', 'E': 'GAL', 'C': 'BDT', 'J': 'QZS', 'I': 'IRN'}
_TS_OFFSET = {'GPS': 0.0, 'GAL': 0.0, 'QZS': 0.0, 'IRN': 0.0, 'BDT': 14.0, 'GLO': None}

# RINEX 2 -> RINEX 3 observation codes [RINEX 2.11 Table A1; RINEX 3.04 sec. 5.1].
# RINEX 2 names only the kind (C/P code pseudorange, L phase, D Doppler, S strength) and the
# band; the RINEX 3 tracking attribute is this module's choice:
#   GPS: C1 (C/A) -> C; P1 -> W; band 2 P2/L2/D2/S2 -> W, which assumes a semi-codeless P(Y)
#        tracking receiver, what RINEX 2 P2 means; C2 (L2C, RINEX 2.11) -> X; band 5 -> X.
#   GLONASS: C/A -> C, P -> P; L2/D2/S2 -> P.   Galileo (bands 1 5 6 7 8): X (data + pilot).
#   SBAS: band 1 -> C, band 5 -> X.   Types with no entry for a system are dropped for it.
RINEX2_TO_3 = {
    'G': {'C1': 'C1C', 'P1': 'C1W', 'L1': 'L1C', 'D1': 'D1C', 'S1': 'S1C',
          'C2': 'C2X', 'P2': 'C2W', 'L2': 'L2W', 'D2': 'D2W', 'S2': 'S2W',
          'C5': 'C5X', 'L5': 'L5X', 'D5': 'D5X', 'S5': 'S5X'},
    'R': {'C1': 'C1C', 'P1': 'C1P', 'L1': 'L1C', 'D1': 'D1C', 'S1': 'S1C',
          'C2': 'C2C', 'P2': 'C2P', 'L2': 'L2P', 'D2': 'D2P', 'S2': 'S2P'},
    'E': {k + b: k + b + 'X' for b in '15678' for k in 'CLDS'},
    'S': {'C1': 'C1C', 'L1': 'L1C', 'D1': 'D1C', 'S1': 'S1C',
          'C5': 'C5X', 'L5': 'L5X', 'D5': 'D5X', 'S5': 'S5X'},
}


@dataclasses.dataclass
class ObsHeader:
    """Header of a RINEX observation file.

    Attributes
    ----------
    version : float
        RINEX version, e.g. 2.11 or 3.03.
    systems : str
        Satellite system letter of the file: 'G', 'R', 'E', 'C', 'J', 'S', 'I' or 'M' (mixed).
    approx_position_ecef : numpy.ndarray or None
        (3,) APPROX POSITION XYZ, ECEF [m]; None when missing or all zero.
    antenna_delta_hen : numpy.ndarray
        (3,) ANTENNA: DELTA H/E/N, antenna height and east/north eccentricity [m].
    obs_types : dict
        System letter -> list of RINEX 3 observation codes, in file order.
    interval : float or None
        Observation interval [s].
    time_system : str
        Time system of the epochs: 'GPS', 'GLO', 'GAL', 'BDT', 'QZS' or 'IRN'.
    glonass_slots : dict
        GLONASS satellite id ('R05') -> frequency channel number k.
    marker_name : str
        MARKER NAME.
    """

    version: float
    systems: str
    approx_position_ecef: np.ndarray | None
    antenna_delta_hen: np.ndarray
    obs_types: dict
    interval: float | None
    time_system: str
    glonass_slots: dict
    marker_name: str


@dataclasses.dataclass
class ObsEpoch:
    """One observation epoch.

    Attributes
    ----------
    t_gpst : float
        Receiver time of the epoch [s since 1980-01-06 00:00:00 GPST].
    flag : int
        Epoch flag: 0 ok, 1 power failure since the previous epoch.
    receiver_clock_offset : float
        Receiver clock offset [s]; NaN when absent.
    sats : list of str
        Satellite ids ('G05', 'R07', 'E11', ...).
    obs : dict
        RINEX 3 code -> (len(sats),) float array, units as the file; NaN where missing.
    lli : dict
        Code -> (len(sats),) int8 loss-of-lock indicator, 0 when blank.
    snr : dict
        Code -> (len(sats),) int8 signal-strength digit 1-9, 0 when blank.
    """

    t_gpst: float
    flag: int
    receiver_clock_offset: float
    sats: list
    obs: dict
    lli: dict
    snr: dict


class _FieldError(ValueError):
    """A bad observation field; ``idx`` is its position in the system's type list."""

    def __init__(self, idx, msg):
        super().__init__(msg)
        self.idx = idx


def _err(name, lineno, msg):
    return ValueError(f'{name}, line {lineno}: {msg}')


def _gpst(year, month, day, hour, minute, second, time_system):
    """Calendar date and time in ``time_system`` -> seconds since the GPS epoch [s]
    (`gnss_time.gpst_from_calendar`: whole days as integers, no precision lost)."""
    t = gnss_time.gpst_from_calendar(year, month, day, hour, minute, second)
    offset = _TS_OFFSET[time_system]
    if offset is None:        # GLO epochs are UTC [RINEX 3.04 sec. 3.1]
        return gnss_time.gpst_from_utc(t)
    return t + offset


def _sat(s, blank):
    """'G 5' / ' 5' / 'G05' -> 'G05'; a blank letter becomes ``blank`` (RINEX 2: GPS)."""
    s = s.ljust(3)
    letter = blank if s[0] == ' ' else s[0]
    # A1,I2: an upper-case letter [3.04 sec. 3.5] and digits (int() would take '-5', '+5')
    if letter is None or not ('A' <= letter <= 'Z') or not s[1:3].strip().isdigit():
        raise ValueError(f'bad satellite id {s!r}')
    return f'{letter}{int(s[1:3]):02d}'


def _num(s):
    """float(s) of a Fortran F field, refusing 'nan' and 'inf' (which float() takes and no
    F field writes: a broken file must not give NaN times or infinite observations)."""
    x = float(s)
    if not math.isfinite(x):
        raise ValueError(f'not a finite number: {s.strip()!r}')
    return x


def _opt(s):
    """An optional F field: NaN when blank."""
    return _num(s) if s.strip() else _NAN


def _types_record(st, label, body):
    """Apply an observation-type header record to ``st``; False for other labels."""
    if label == '# / TYPES OF OBSERV':                # I6,9(4X,A2) [2.11 Table A1]
        if body[:6].strip():
            st.types2, st.count2 = [], int(body[:6])
        st.types2 += body[6:60].split()
    elif label == 'SYS / # / OBS TYPES':              # A1,2X,I3,13(1X,A3) [3.04 Table A1]
        if body[0] != ' ':
            st.cur = body[0]
            st.types3[st.cur], st.count3[st.cur] = [], int(body[3:6])
        elif st.cur is None:
            raise ValueError('a continuation line before the first system')
        st.types3[st.cur] += body[6:60].split()
    else:
        return False
    return True


def _layout(st, name, lineno):
    """System -> [(field index, RINEX 3 code, is pseudorange, scale factor)]."""
    if st.version < 3:
        counts = {'(all systems)': (len(st.types2), st.count2)}
        systems = 'GRES' if st.systems == 'M' else st.systems
        by_sys = {s: [(i, RINEX2_TO_3[s][t]) for i, t in enumerate(st.types2)
                      if t in RINEX2_TO_3[s]] for s in systems}
    else:
        counts = {s: (len(c), st.count3[s]) for s, c in st.types3.items()}
        by_sys = {s: list(enumerate(codes)) for s, codes in st.types3.items()}
    for s, (listed, declared) in counts.items():
        if listed != declared or not listed:
            raise _err(name, lineno, f'observation types {s}: {listed} listed, {declared} '
                                     'declared')
    if not by_sys:
        raise _err(name, lineno, 'no observation types in the header')
    return {s: [(i, c, c[0] == 'C', next((f for sy, f, cs in reversed(st.scale)
                                           if sy == s and (not cs or c in cs)), 1.0))
                for i, c in pairs] for s, pairs in by_sys.items()}


def _read_header(lines, name):
    """Parse the header [2.11, 3.04 Table A1]; returns (ObsHeader, state, next line)."""
    first = lines[0]
    label = first[60:80].strip()
    if label.startswith('CRINEX'):
        raise _err(name, 1, 'Hatanaka-compressed RINEX: decompress it first (crx2rnx)')
    if label != 'RINEX VERSION / TYPE':
        raise _err(name, 1, 'not a RINEX file (no RINEX VERSION / TYPE record)')
    try:
        version = float(first[:9])
    except ValueError:
        raise _err(name, 1, f'bad RINEX version {first[:9]!r}') from None
    if first[20:21] != 'O':
        raise _err(name, 1, f'not RINEX observation data (file type {first[20:21]!r})')
    if not (2.0 <= version <= 2.11 or 3.0 <= version <= 3.05):
        raise _err(name, 1, f'unsupported RINEX version {version}')
    systems = first[40:41].strip() or 'G'
    # one letter [2.11 Table A1: G R E S M; 3.04 sec. 3.5: G R E C J I S M]
    if systems not in ('GRESM' if version < 3 else 'GRECJISM'):
        raise _err(name, 1, f'unsupported RINEX {int(version)} satellite system {systems!r}')
    st = types.SimpleNamespace(version=version, systems=systems, types2=[], count2=0,
                               types3={}, count3={}, cur=None, scale=[])
    xyz, interval, ts, slots, marker = {}, None, '', {}, ''
    for i in range(1, len(lines)):
        label, body = lines[i][60:80].strip(), lines[i][:60].ljust(60)
        if label == 'END OF HEADER':
            break
        try:
            if _types_record(st, label, body):
                pass
            elif label == 'MARKER NAME':
                marker = body.strip()
            elif label in ('APPROX POSITION XYZ', 'ANTENNA: DELTA H/E/N'):    # 3F14.4 [m]
                xyz[label] = np.array([_num(body[k:k + 14]) for k in (0, 14, 28)])
            elif label == 'INTERVAL':                     # F10.3 [s]
                interval = _num(body[:10])
            elif label == 'TIME OF FIRST OBS':            # 5I6,F13.7,5X,A3
                ts = body[48:51].strip()
                if ts and ts not in _TS_OFFSET:
                    raise ValueError(f'unsupported time system {ts!r}')
            elif label == 'GLONASS SLOT / FRQ #':         # I3,1X,8(A3,1X,I2,1X)
                for m in re.finditer(r'([A-Z][ \d]\d) +([-+]?\d+)', body[3:]):
                    slots[_sat(m.group(1), 'R')] = int(m.group(2))
            elif label == 'SYS / SCALE FACTOR':           # A1,1X,I4,2X,I2,12(1X,A3)
                if body[0] != ' ':
                    st.scale.append((body[0], float(body[2:6]), []))
                    if st.scale[-1][1] not in (1.0, 10.0, 100.0, 1000.0):
                        raise ValueError(f'scale factor {body[2:6]!r} not 1, 10, 100, 1000')
                st.scale[-1][2].extend(body[10:60].split())
        except (ValueError, IndexError, KeyError, TypeError) as exc:
            raise _err(name, i + 1, f'bad {label} record: {exc}') from None
    else:
        raise _err(name, len(lines), 'no END OF HEADER record')
    layout = _layout(st, name, i + 1)                    # also validates the type lists
    pos = xyz.get('APPROX POSITION XYZ')
    header = ObsHeader(version, systems, pos if pos is not None and pos.any() else None,
                       xyz.get('ANTENNA: DELTA H/E/N', np.zeros(3)),
                       {s: [c for _, c, _, _ in f] for s, f in layout.items()}, interval,
                       ts or _DEFAULT_TS.get(systems, 'GPS'), slots, marker)
    return header, st, i + 1


def _parse_sat(rec, fields, j, obs, lli, snr):
    """Decode one satellite's 16-column fields of ``rec`` into row ``j`` of the lists."""
    for idx, code, is_range, factor in fields:
        p = _FIELD * idx
        v, a, b = rec[p:p + 14], rec[p + 14], rec[p + 15]
        try:
            if v.strip():
                x = _num(v) / factor
                obs[code][j] = _NAN if is_range and x == 0.0 else x
            if a != ' ':
                lli[code][j] = int(a)
            if b != ' ':
                snr[code][j] = int(b)
        except ValueError:
            raise _FieldError(idx, f'bad {code} observation field {rec[p:p + 16]!r}') from None


def _epoch_head(lines, i, n, v3):
    """Epoch time fields, receiver clock offset [s] and (RINEX 2) satellite ids."""
    ln = lines[i]
    if v3:            # A1,1X,I4,4(1X,I2),F11.7,2X,I1,I3,6X,F15.12 [3.04 Table A2]
        return ((int(ln[2:6]), int(ln[7:9]), int(ln[10:12]), int(ln[13:15]), int(ln[16:18]),
                 _num(ln[18:29])), _opt(ln[41:56]), [])
    # 1X,I2,4(1X,I2),F11.7,2X,I1,I3,12(A1,I2),F12.9; then 32X,12(A1,I2) [2.11 Table A2]
    yy = int(ln[1:3])
    sats = [_sat(lines[i + k // 12][32 + 3 * (k % 12):35 + 3 * (k % 12)], 'G')
            for k in range(n)]
    return ((1900 + yy if yy >= 80 else 2000 + yy, int(ln[4:6]), int(ln[7:9]), int(ln[10:12]),
             int(ln[13:15]), _num(ln[15:26])), _opt(ln[68:80]), sats)


def _epochs(lines, i, st, header, name):
    """Read the data section [2.11, 3.04 Table A2] from line index i."""
    v3 = st.version >= 3
    layout = _layout(st, name, i)
    end, out = len(lines), []
    while i < end:
        ln = lines[i]
        if not ln.strip():
            i += 1
            continue
        if v3 and ln[0] != '>':
            raise _err(name, i + 1, f'expected an epoch record starting with ">": {ln!r}')
        try:          # flag (column 29 / 32), then I3 count
            p = 31 if v3 else 28
            flag, n = int(ln[p:p + 1].strip() or 0), int(ln[p + 1:p + 4])
        except ValueError:
            raise _err(name, i + 1, f'malformed epoch record {ln!r}') from None
        if not 0 <= flag <= 6 or n < 0:
            raise _err(name, i + 1, f'bad epoch flag {flag} or count {n}')
        if 2 <= flag <= 5:        # events: n header/comment records follow [2.11 Table A2]
            if i + 1 + n > end:
                raise _err(name, end, f'file ends inside the event records of line {i + 1}')
            changed = False
            for j in range(i + 1, i + 1 + n):
                label = lines[j][60:80].strip()
                try:          # a bad type record here is an error of its line too
                    changed |= _types_record(st, label, lines[j][:60].ljust(60))
                except ValueError as exc:
                    raise _err(name, j + 1, f'bad {label} record: {exc}') from None
            if changed:
                layout = _layout(st, name, i + 1)
            i += 1 + n
            continue
        per = 1 if v3 else -(-len(st.types2) // _PER_LINE2)       # lines per satellite
        base = i + (1 if v3 else max(1, -(-n // _SATS_PER_LINE2)))
        if base + n * per > end:
            raise _err(name, end, f'file ends inside the epoch of line {i + 1} '
                                  f'({n} satellites need {base + n * per - i} lines)')
        try:
            tfields, clk, sats = _epoch_head(lines, i, n, v3)
            t = _gpst(*tfields, header.time_system)
        except ValueError as exc:
            raise _err(name, i + 1, f'malformed epoch record: {exc}') from None
        keys = dict.fromkeys(c for f in layout.values() for _, c, _, _ in f)
        obs, lli, snr = ({c: [fill] * n for c in keys} for fill in (_NAN, 0, 0))
        for j in range(n):
            first = base + j * per
            if v3:
                sl = lines[first]
                if sl[:1] == '>':
                    raise _err(name, first + 1, f'epoch of line {i + 1} declares {n} '
                                                f'satellites, found {j}')
                try:
                    sats.append(_sat(sl[:3], None))
                except ValueError as exc:
                    raise _err(name, first + 1, str(exc)) from None
            fields = layout.get(sats[j][0])
            if fields is None:
                raise _err(name, first + 1, f'satellite {sats[j]}: system without '
                                            'observation types in the header')
            rec = (sl[3:].ljust(_FIELD * len(fields)) if v3 else
                   ''.join(x[:80].ljust(80) for x in lines[first:first + per]))
            try:
                _parse_sat(rec, fields, j, obs, lli, snr)
            except _FieldError as exc:
                lineno = first + 1 + (0 if v3 else exc.idx // _PER_LINE2)
                raise _err(name, lineno, str(exc)) from None
        i = base + n * per
        if flag != 6:             # flag 6: cycle-slip records, same format, not kept
            out.append(ObsEpoch(t, flag, clk, sats,
                                {c: np.array(x, dtype=float) for c, x in obs.items()},
                                {c: np.array(x, dtype=np.int8) for c, x in lli.items()},
                                {c: np.array(x, dtype=np.int8) for c, x in snr.items()}))
    return out


def read_obs(path):
    """Read a RINEX 2.10/2.11 or 3.00-3.05 observation file.

    Parameters
    ----------
    path : str or os.PathLike
        The observation file (uncompressed).

    Returns
    -------
    header : ObsHeader
        Header records; observation codes in the RINEX 3 form.
    epochs : list of ObsEpoch
        Observation epochs (flags 0 and 1) in file order.

    Raises
    ------
    ValueError
        Empty or non-RINEX-observation file, unsupported version, malformed or truncated
        header or epoch; the message names the file and the line.
    """
    name = str(path)
    with open(path, encoding='ascii', errors='replace', newline='') as f:
        text = f.read()
    if not text.strip():
        raise ValueError(f'{name}: empty file')
    lines = [ln.rstrip('\r') for ln in text.split('\n')]
    if lines[-1] == '':
        lines.pop()
    header, st, i = _read_header(lines, name)
    return header, _epochs(lines, i, st, header, name)
