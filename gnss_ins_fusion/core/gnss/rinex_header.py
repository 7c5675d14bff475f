"""
Read the header of a RINEX 2.10/2.11 or 3.00-3.05 observation file [2.11, 3.04 Table A1].

The observation types come out in the RINEX 3 form (RINEX 2 codes mapped by `RINEX2_TO_3`)
with each one's field index and SYS / SCALE FACTOR (`field_layout`), which the epoch reader
(`rinex_obs`) decodes the data section with.  The field parsers (`sat_id`, `number`,
`optional_number`) are shared with it.
"""

import dataclasses
import math
import re
import types

import numpy as np

DEFAULT_TS = {'R': 'GLO', 'E': 'GAL', 'C': 'BDT', 'J': 'QZS', 'I': 'IRN'}
TS_OFFSET = {'GPS': 0.0, 'GAL': 0.0, 'QZS': 0.0, 'IRN': 0.0, 'BDT': 14.0, 'GLO': None}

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
    """
    Header of a RINEX observation file.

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


def error(name, lineno, msg):
    return ValueError(f'{name}, line {lineno}: {msg}')


def sat_id(s, blank):
    """'G 5' / ' 5' / 'G05' -> 'G05'; a blank letter becomes ``blank`` (RINEX 2: GPS)."""
    s = s.ljust(3)
    letter = blank if s[0] == ' ' else s[0]
    # A1,I2: an upper-case letter [3.04 sec. 3.5] and digits (int() would take '-5', '+5')
    if letter is None or not ('A' <= letter <= 'Z') or not s[1:3].strip().isdigit():
        raise ValueError(f'bad satellite id {s!r}')
    return f'{letter}{int(s[1:3]):02d}'


def number(s):
    """
    Read a Fortran F field as a float, refusing 'nan' and 'inf'.

    float() takes them and no F field writes them: a broken file must not give NaN times or
    infinite observations.
    """
    x = float(s)
    if not math.isfinite(x):
        raise ValueError(f'not a finite number: {s.strip()!r}')
    return x


def optional_number(s):
    """Read an optional F field: NaN when blank."""
    return number(s) if s.strip() else math.nan


def types_record(st, label, body):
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


def field_layout(st, name, lineno):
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
            raise error(name, lineno, f'observation types {s}: {listed} listed, {declared} '
                                      'declared')
    if not by_sys:
        raise error(name, lineno, 'no observation types in the header')
    # the last SYS / SCALE FACTOR record of the system naming the code (or naming none)
    return {s: [(i, c, c[0] == 'C',
                 next((f for sy, f, cs in reversed(st.scale) if sy == s and (not cs or c in cs)),
                      1.0))
                for i, c in pairs] for s, pairs in by_sys.items()}


def read_header(lines, name):
    """Parse the header [2.11, 3.04 Table A1]; returns (ObsHeader, state, next line)."""
    first = lines[0]
    label = first[60:80].strip()
    if label.startswith('CRINEX'):
        raise error(name, 1, 'Hatanaka-compressed RINEX: decompress it first (crx2rnx)')
    if label != 'RINEX VERSION / TYPE':
        raise error(name, 1, 'not a RINEX file (no RINEX VERSION / TYPE record)')
    try:
        version = float(first[:9])
    except ValueError:
        raise error(name, 1, f'bad RINEX version {first[:9]!r}') from None
    if first[20:21] != 'O':
        raise error(name, 1, f'not RINEX observation data (file type {first[20:21]!r})')
    if not (2.0 <= version <= 2.11 or 3.0 <= version <= 3.05):
        raise error(name, 1, f'unsupported RINEX version {version}')
    systems = first[40:41].strip() or 'G'
    # one letter [2.11 Table A1: G R E S M; 3.04 sec. 3.5: G R E C J I S M]
    if systems not in ('GRESM' if version < 3 else 'GRECJISM'):
        raise error(name, 1, f'unsupported RINEX {int(version)} satellite system {systems!r}')
    st = types.SimpleNamespace(version=version, systems=systems, types2=[], count2=0,
                               types3={}, count3={}, cur=None, scale=[])
    xyz, interval, ts, slots, marker = {}, None, '', {}, ''
    for i in range(1, len(lines)):
        label, body = lines[i][60:80].strip(), lines[i][:60].ljust(60)
        if label == 'END OF HEADER':
            break
        try:
            if types_record(st, label, body):
                pass
            elif label == 'MARKER NAME':
                marker = body.strip()
            elif label in ('APPROX POSITION XYZ', 'ANTENNA: DELTA H/E/N'):    # 3F14.4 [m]
                xyz[label] = np.array([number(body[k:k + 14]) for k in (0, 14, 28)])
            elif label == 'INTERVAL':                     # F10.3 [s]
                interval = number(body[:10])
            elif label == 'TIME OF FIRST OBS':            # 5I6,F13.7,5X,A3
                ts = body[48:51].strip()
                if ts and ts not in TS_OFFSET:
                    raise ValueError(f'unsupported time system {ts!r}')
            elif label == 'GLONASS SLOT / FRQ #':         # I3,1X,8(A3,1X,I2,1X)
                for m in re.finditer(r'([A-Z][ \d]\d) +([-+]?\d+)', body[3:]):
                    slots[sat_id(m.group(1), 'R')] = int(m.group(2))
            elif label == 'SYS / SCALE FACTOR':           # A1,1X,I4,2X,I2,12(1X,A3)
                if body[0] != ' ':
                    st.scale.append((body[0], float(body[2:6]), []))
                    if st.scale[-1][1] not in (1.0, 10.0, 100.0, 1000.0):
                        raise ValueError(f'scale factor {body[2:6]!r} not 1, 10, 100, 1000')
                st.scale[-1][2].extend(body[10:60].split())
        except (ValueError, IndexError, KeyError, TypeError) as exc:
            raise error(name, i + 1, f'bad {label} record: {exc}') from None
    else:
        raise error(name, len(lines), 'no END OF HEADER record')
    layout = field_layout(st, name, i + 1)                    # also validates the type lists
    pos = xyz.get('APPROX POSITION XYZ')
    header = ObsHeader(version, systems, pos if pos is not None and pos.any() else None,
                       xyz.get('ANTENNA: DELTA H/E/N', np.zeros(3)),
                       {s: [c for _, c, _, _ in f] for s, f in layout.items()}, interval,
                       ts or DEFAULT_TS.get(systems, 'GPS'), slots, marker)
    return header, st, i + 1
