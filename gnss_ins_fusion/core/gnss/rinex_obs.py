"""
Read RINEX 2.10/2.11 and 3.00-3.05 observation files into one numpy representation.

Both versions come out alike: satellite ids in the RINEX 3 form ('G03'; a blank RINEX 2 system
letter is GPS), observation codes in the RINEX 3 form (RINEX 2 codes mapped by
`rinex_header.RINEX2_TO_3`; its GPS L2 'W' choice assumes a semi-codeless P(Y) tracking
receiver, what RINEX 2 P2 means).  The header is read by `rinex_header`, the epochs here.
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

from gnss_ins_fusion.core.gnss import gnss_time
from gnss_ins_fusion.core.gnss.rinex_header import (error, field_layout, number, optional_number,
                                                    read_header, sat_id, TS_OFFSET, types_record)
import numpy as np

_NAN = float('nan')
_FIELD = 16           # one observation: F14.3 value, LLI, SSI [2.11, 3.04 Table A2]
_PER_LINE2 = 5        # RINEX 2 observations per 80-column line [2.11 Table A2]
_SATS_PER_LINE2 = 12  # RINEX 2 satellites per epoch line [2.11 Table A2]


@dataclasses.dataclass
class ObsEpoch:
    """
    One observation epoch.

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


def _gpst(year, month, day, hour, minute, second, time_system):
    """
    Convert a calendar date and time in ``time_system`` to seconds since the GPS epoch [s].

    `gnss_time.gpst_from_calendar`: whole days as integers, no precision lost.
    """
    t = gnss_time.gpst_from_calendar(year, month, day, hour, minute, second)
    offset = TS_OFFSET[time_system]
    if offset is None:        # GLO epochs are UTC [RINEX 3.04 sec. 3.1]
        return gnss_time.gpst_from_utc(t)
    return t + offset


def _parsesat_id(rec, fields, j, obs, lli, snr):
    """Decode one satellite's 16-column fields of ``rec`` into row ``j`` of the lists."""
    for idx, code, is_range, factor in fields:
        p = _FIELD * idx
        v, a, b = rec[p:p + 14], rec[p + 14], rec[p + 15]
        try:
            if v.strip():
                x = number(v) / factor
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
                 number(ln[18:29])), optional_number(ln[41:56]), [])
    # 1X,I2,4(1X,I2),F11.7,2X,I1,I3,12(A1,I2),F12.9; then 32X,12(A1,I2) [2.11 Table A2]
    yy = int(ln[1:3])
    sats = [sat_id(lines[i + k // 12][32 + 3 * (k % 12):35 + 3 * (k % 12)], 'G')
            for k in range(n)]
    return ((1900 + yy if yy >= 80 else 2000 + yy, int(ln[4:6]), int(ln[7:9]), int(ln[10:12]),
             int(ln[13:15]), number(ln[15:26])), optional_number(ln[68:80]), sats)


def _epochs(lines, i, st, header, name):
    """Read the data section [2.11, 3.04 Table A2] from line index i."""
    v3 = st.version >= 3
    layout = field_layout(st, name, i)
    end, out = len(lines), []
    while i < end:
        ln = lines[i]
        if not ln.strip():
            i += 1
            continue
        if v3 and ln[0] != '>':
            raise error(name, i + 1, f'expected an epoch record starting with ">": {ln!r}')
        try:          # flag (column 29 / 32), then I3 count
            p = 31 if v3 else 28
            flag, n = int(ln[p:p + 1].strip() or 0), int(ln[p + 1:p + 4])
        except ValueError:
            raise error(name, i + 1, f'malformed epoch record {ln!r}') from None
        if not 0 <= flag <= 6 or n < 0:
            raise error(name, i + 1, f'bad epoch flag {flag} or count {n}')
        if 2 <= flag <= 5:        # events: n header/comment records follow [2.11 Table A2]
            if i + 1 + n > end:
                raise error(name, end, f'file ends inside the event records of line {i + 1}')
            changed = False
            for j in range(i + 1, i + 1 + n):
                label = lines[j][60:80].strip()
                try:          # a bad type record here is an error of its line too
                    changed |= types_record(st, label, lines[j][:60].ljust(60))
                except ValueError as exc:
                    raise error(name, j + 1, f'bad {label} record: {exc}') from None
            if changed:
                layout = field_layout(st, name, i + 1)
            i += 1 + n
            continue
        per = 1 if v3 else -(-len(st.types2) // _PER_LINE2)       # lines per satellite
        base = i + (1 if v3 else max(1, -(-n // _SATS_PER_LINE2)))
        if base + n * per > end:
            raise error(name, end, f'file ends inside the epoch of line {i + 1} '
                                   f'({n} satellites need {base + n * per - i} lines)')
        try:
            tfields, clk, sats = _epoch_head(lines, i, n, v3)
            t = _gpst(*tfields, header.time_system)
        except ValueError as exc:
            raise error(name, i + 1, f'malformed epoch record: {exc}') from None
        keys = dict.fromkeys(c for f in layout.values() for _, c, _, _ in f)
        obs, lli, snr = ({c: [fill] * n for c in keys} for fill in (_NAN, 0, 0))
        for j in range(n):
            first = base + j * per
            if v3:
                sl = lines[first]
                if sl[:1] == '>':
                    raise error(name, first + 1, f'epoch of line {i + 1} declares {n} '
                                                 f'satellites, found {j}')
                try:
                    sats.append(sat_id(sl[:3], None))
                except ValueError as exc:
                    raise error(name, first + 1, str(exc)) from None
            fields = layout.get(sats[j][0])
            if fields is None:
                raise error(name, first + 1, f'satellite {sats[j]}: system without '
                                             'observation types in the header')
            rec = (sl[3:].ljust(_FIELD * len(fields)) if v3 else
                   ''.join(x[:80].ljust(80) for x in lines[first:first + per]))
            try:
                _parsesat_id(rec, fields, j, obs, lli, snr)
            except _FieldError as exc:
                lineno = first + 1 + (0 if v3 else exc.idx // _PER_LINE2)
                raise error(name, lineno, str(exc)) from None
        i = base + n * per
        if flag != 6:             # flag 6: cycle-slip records, same format, not kept
            out.append(ObsEpoch(t, flag, clk, sats,
                                {c: np.array(x, dtype=float) for c, x in obs.items()},
                                {c: np.array(x, dtype=np.int8) for c, x in lli.items()},
                                {c: np.array(x, dtype=np.int8) for c, x in snr.items()}))
    return out


def read_obs(path):
    """
    Read a RINEX 2.10/2.11 or 3.00-3.05 observation file.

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
    header, st, i = read_header(lines, name)
    return header, _epochs(lines, i, st, header, name)
