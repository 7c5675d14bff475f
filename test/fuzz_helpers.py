"""
Shared helpers of the fuzz tests of the input readers (hypothesis, seeded).

The hypothesis settings of every fuzz test; the text-file mutations (truncated, lines
deleted/duplicated/swapped, characters replaced, garbage lines, no header body, non-UTF-8
bytes, CRLF, and fixed-width fields of the RINEX records overwritten); the checks a reader's
result must pass (numbers where the format guarantees them); and a clean refusal: a
ValueError/OSError naming the file, never another exception.
"""

import dataclasses
import math
import random
import re

from gnss_ins_fusion.core.gnss import gsdc, rinex_header, rinex_nav, rinex_obs
from hypothesis import event, HealthCheck, settings, strategies as st
import numpy as np
import pytest


def fuzz_settings(n, shared=False):
    """Seeded, no deadline, no example database (the same examples every run)."""
    checks = [HealthCheck.too_slow, HealthCheck.data_too_large]
    if shared:      # the shared_data fixture only returns a constant path
        checks.append(HealthCheck.function_scoped_fixture)
    return settings(max_examples=n, derandomize=True, deadline=None, database=None,
                    suppress_health_check=checks)


def header_line(body, label):
    """One header line: body in columns 1-60, label in 61-80."""
    return body.ljust(60)[:60] + label


def d19(x):
    """Format a D19.12 field (exponent of two digits: |x| < 1e99)."""
    return f'{x:19.12E}'.replace('E', 'D')


GSDC_COLUMNS = ['MessageType', 'utcTimeMillis', 'TimeNanos', 'FullBiasNanos', 'BiasNanos',
                'Svid', 'Cn0DbHz', 'PseudorangeRateMetersPerSecond', 'ConstellationType',
                'RawPseudorangeMeters', 'SignalType', 'SvPositionXEcefMeters',
                'SvPositionYEcefMeters', 'SvPositionZEcefMeters',
                'SvVelocityXEcefMetersPerSecond', 'SvVelocityYEcefMetersPerSecond',
                'SvVelocityZEcefMetersPerSecond', 'SvClockBiasMeters',
                'SvClockDriftMetersPerSecond', 'IsrbMeters', 'IonosphericDelayMeters',
                'TroposphericDelayMeters', 'WlsPositionXEcefMeters', 'WlsPositionYEcefMeters',
                'WlsPositionZEcefMeters']


_CHARS = list(' 0123456789.-+DEe>GRECJSx,\t"') + ['\x00', '\u00e9', '\r', '\x0c']
_TOKENS = ['nan', 'NaN', 'inf', '-inf', 'Infinity', '1e300', '', ' ', '-1', '0', '-', 'x',
           '99999999999999999999', '"', '1_0']
_GARBAGE = st.one_of(
    st.text(st.characters(min_codepoint=1, max_codepoint=0x2ff, exclude_characters='\n\r'),
            max_size=100),
    st.sampled_from([' ' * 60 + 'END OF HEADER', ' ' * 60 + 'COMMENT',
                     '> 2020 05 21 21 22 20.4435980  0 99', '> 2020 13 21 21 22 20.44  4  1',
                     ' 05  4  2  0  0  0.0000000  4  3', ' 05  4  2  0  0 nan         0  1G 3',
                     'G01 2023 03 14 00 00 00' + ' 1.0D+00' * 3, 'R01', 'E',
                     '1,2,3', ',,,,,,,,,,,,,,,,,,,,,,,', '\ufeff',
                     # an event record and a header record it carries (two lines)
                     ' ' * 28 + '4  1\n'
                     + header_line('     x    C1    L1', '# / TYPES OF OBSERV'),
                     ' ' * 28 + '4  1\n'
                     + header_line('     3    C1    L1', '# / TYPES OF OBSERV'),
                     '> 2020 05 21 21 22 20.0000000  4  1\n'
                     + header_line('G  xx C1C', 'SYS / # / OBS TYPES'),
                     '> 2020 05 21 21 22 20.0000000  4  1\n'
                     + header_line('       C1C', 'SYS / # / OBS TYPES'),
                     header_line('       C1C L1C', 'SYS / # / OBS TYPES')]))
_IDX = st.integers(0, 2 ** 16)
TEXT_OPS = st.one_of(
    st.tuples(st.just('truncate'), st.floats(0.0, 1.0)),
    st.tuples(st.just('delete'), _IDX),
    st.tuples(st.just('duplicate'), _IDX),
    st.tuples(st.just('swap'), _IDX, _IDX),
    st.tuples(st.just('char'), _IDX, _IDX, st.sampled_from(_CHARS)),
    st.tuples(st.just('token'), _IDX, _IDX, st.sampled_from(_TOKENS),
              st.sampled_from([0, 2, 3, 6, 11, 12, 14, 15, 19])),    # right-justified
    st.tuples(st.just('garbage'), _IDX, _GARBAGE),
    st.tuples(st.just('bytes'), st.floats(0.0, 1.0),
              st.binary(min_size=1, max_size=3).map(lambda b: bytes(x | 0x80 for x in b))),
    st.tuples(st.just('empty'),),
    st.tuples(st.just('header_only'),),
    st.tuples(st.just('crlf'),),
)
OPS = st.lists(TEXT_OPS, min_size=1, max_size=4)

# Fixed-width fields of the RINEX records, for the 'grid' mutation: (lines of the kind, first
# column, period (several fields on a line), width) [RINEX 2.11 Tables A2, A4; 3.04 A2, A6]
_V2_EPOCH = r' [ \d]\d [ \d]\d [ \d]\d [ \d]\d [ \d]\d '
_GRIDS = {
    'obs': [(r'[A-Z]\d\d ', 3, 16, 14), (r'[ \d.\-]+$', 0, 16, 14),      # observations
            (r'[A-Z]\d\d ', 1, 0, 2), (r'>', 18, 0, 11), (r'>', 41, 0, 15),
            (r'>', 2, 0, 4), (r'>', 7, 3, 2), (r'>', 31, 0, 1), (r'>', 32, 0, 3),
            (_V2_EPOCH, 15, 0, 11), (_V2_EPOCH, 68, 0, 12), (_V2_EPOCH, 33, 3, 2),
            (_V2_EPOCH, 1, 3, 2), (_V2_EPOCH, 29, 0, 3),
            (r'.{60}APPROX POSITION XYZ', 0, 14, 14), (r'.{60}ANTENNA: DELTA', 0, 14, 14),
            (r'.{60}INTERVAL', 0, 0, 10), (r'.{60}# / TYPES OF OBSERV', 0, 0, 6),
            (r'.{60}SYS / # / OBS TYPES', 3, 0, 3), (r'.{60}SYS / SCALE FACTOR', 2, 0, 4),
            (r'.{60}GLONASS SLOT', 4, 7, 3), (r'.{60}RINEX VERSION', 0, 0, 9),
            (r'.{60}RINEX VERSION', 20, 0, 1), (r'.{60}RINEX VERSION', 40, 0, 1)],
    'nav': [(r'[ \d]\d [ \d]\d ', 22, 19, 19), (r'   [ \-]\d\.', 3, 19, 19),
            (r'[ \d]\d [ \d]\d ', 0, 0, 2), (r'[ \d]\d [ \d]\d ', 2, 3, 3),
            (r'[ \d]\d [ \d]\d ', 17, 0, 5),
            (r'[A-Z]\d\d \d{4} ', 23, 19, 19), (r'    [ \-]\d\.', 4, 19, 19),
            (r'[A-Z]\d\d \d{4} ', 4, 0, 4), (r'[A-Z]\d\d \d{4} ', 9, 3, 2),
            (r'[A-Z]\d\d \d{4} ', 1, 0, 2),
            (r'.{60}ION (ALPHA|BETA)', 2, 12, 12), (r'.{60}IONOSPHERIC CORR', 5, 12, 12),
            (r'.{60}LEAP SECONDS', 0, 0, 6), (r'.{60}RINEX VERSION', 0, 0, 9),
            (r'.{60}RINEX VERSION', 20, 0, 1)],
}
_GRID_TOKENS = ['nan', 'NaN', 'inf', '-inf', 'Infinity', '1e300', '-1e300', '-5', '13', '0',
                '', 'x', '99', '60.0', '1_0', '-', '+5', '1e99']
# a grid mutation is a seed: it picks, uniformly, one of the grids that match a line of the
# file, one of those lines, one of its fields and a token (hypothesis' own choices of small
# integers would keep hitting the first few)
_GRID_OP = st.tuples(st.just('grid'), st.integers(0, 2 ** 32 - 1))
GRID_OPS = st.lists(st.sampled_from([True, True, False]).flatmap(
    lambda grid: _GRID_OP if grid else TEXT_OPS), min_size=1, max_size=4)


def _mutate_text(data, ops, grids=()):
    """
    Apply the mutations to the bytes of a text file.

    Each one of `TEXT_OPS`, or 'grid': one field of ``grids``.
    """
    for op in ops:
        kind, lines = op[0], data.split(b'\n')
        k = op[1] % len(lines) if len(op) > 1 and isinstance(op[1], int) else 0
        if kind == 'grid':
            rnd = random.Random(op[1])
            rows = [[i for i, x in enumerate(lines) if re.match(g[0].encode(), x)]
                    for g in grids]
            usable = [(g, r) for g, r in zip(grids, rows) if r]
            if not usable:
                continue
            (_, start, period, width), rows = rnd.choice(usable)
            k = rnd.choice(rows)
            n_fields = max(1, (len(lines[k].rstrip(b'\r')) - start) // period) if period else 1
            col = start + period * rnd.randrange(n_fields)
            tok = rnd.choice(_GRID_TOKENS).encode().rjust(width)
            line = lines[k].ljust(col)
            lines[k] = line[:col] + tok + line[col + len(tok):]
        elif kind == 'truncate':
            data = data[:int(op[1] * len(data))]
            continue
        if kind == 'delete':
            del lines[k]
        elif kind == 'duplicate':
            lines.insert(k, lines[k])
        elif kind == 'swap':
            j = op[2] % len(lines)
            lines[k], lines[j] = lines[j], lines[k]
        elif kind == 'char':
            j = op[2] % (len(lines[k]) + 1)
            lines[k] = lines[k][:j] + op[3].encode('utf-8') + lines[k][j + 1:]
        elif kind == 'token':
            tok, line = op[3].encode(), lines[k]
            tok = tok.rjust(op[4]) if b',' not in line else tok
            if b',' in line:          # CSV: one field
                cells = line.split(b',')
                cells[op[2] % len(cells)] = tok
                lines[k] = b','.join(cells)
            else:                     # fixed columns: overwrite in place
                j = op[2] % (len(line) + 1)
                lines[k] = line[:j] + tok + line[j + len(tok):]
        elif kind == 'garbage':
            lines.insert(op[1] % (len(lines) + 1), op[2].encode('utf-8'))
        elif kind == 'bytes':
            pos = int(op[1] * len(data))
            data = data[:pos] + op[2] + data[pos:]
            continue
        elif kind == 'empty':
            lines = [b'']
        elif kind == 'header_only':
            end = next((i for i, x in enumerate(lines) if b'END OF HEADER' in x), 0)
            lines = lines[:end + 1] + [b'']
        elif kind == 'crlf':
            data = data.replace(b'\r\n', b'\n').replace(b'\n', b'\r\n')
            continue
        data = b'\n'.join(lines)
    return data


def _read(reader, path):
    """
    Return the reader's result, or None after a clean refusal.

    A clean refusal is a ValueError or OSError with a message that names the file (never a
    UnicodeError, which is a ValueError too).
    """
    try:
        result = reader(path)
        event('read')
        return result
    except UnicodeError as exc:
        pytest.fail(f'{type(exc).__name__} leaked from {reader.__name__}: {exc}')
    except (ValueError, OSError) as exc:
        msg = str(exc)
        assert type(exc) is ValueError or isinstance(exc, OSError), type(exc)
        assert path.name in msg, f'message does not name the file: {msg!r}'
        assert len(msg) > len(str(path)) + 4, f'no reason given: {msg!r}'
        event('refused, ' + ('with a line' if re.search(r'(line |:)\d+', msg[len(str(path)):])
                             else 'no line'))
        return None


def _finite(x):
    return bool(np.all(np.isfinite(np.asarray(x, dtype=float))))


def _no_inf(x):
    return not np.any(np.isinf(np.asarray(x, dtype=float)))


_SAT_ID = re.compile(r'[A-Z]\d\d')


def check_obs(result):
    """
    Check a RINEX observation result.

    Numbers where the format has them (epoch time; header position, antenna offset and
    interval when given); observations NaN when blank, never Inf; consistent shapes.
    """
    header, epochs = result
    assert isinstance(header, rinex_header.ObsHeader)
    assert 2.0 <= header.version <= 3.05 and header.systems in 'GRECJSIM'
    assert header.approx_position_ecef is None or (header.approx_position_ecef.shape == (3,)
                                                   and _finite(header.approx_position_ecef))
    assert header.antenna_delta_hen.shape == (3,) and _finite(header.antenna_delta_hen)
    assert header.interval is None or math.isfinite(header.interval)
    assert header.time_system in rinex_header.TS_OFFSET
    assert header.obs_types and all(len(c) == 3 for v in header.obs_types.values() for c in v)
    assert all(_SAT_ID.fullmatch(s) for s in header.glonass_slots)
    for ep in epochs:
        assert isinstance(ep, rinex_obs.ObsEpoch)
        assert math.isfinite(ep.t_gpst) and ep.flag in (0, 1)
        assert _no_inf(ep.receiver_clock_offset)
        assert all(_SAT_ID.fullmatch(s) for s in ep.sats), ep.sats
        n = len(ep.sats)
        assert set(ep.obs) == set(ep.lli) == set(ep.snr)
        for code, v in ep.obs.items():
            assert v.shape == (n,) and v.dtype == float and _no_inf(v), code
            assert ep.lli[code].shape == ep.snr[code].shape == (n,)
            assert np.all((ep.lli[code] >= 0) & (ep.lli[code] <= 9))
            assert np.all((ep.snr[code] >= 0) & (ep.snr[code] <= 9))
            if code[0] == 'C':
                assert not np.any(v == 0.0)               # a zero pseudorange is NaN


_EPH_FLOATS = [f.name for f in dataclasses.fields(rinex_nav.KeplerEphemeris)
               if f.type == 'float' or f.type is float]


def check_nav(nav):
    """
    Check a RINEX navigation result.

    Every ephemeris number finite (D19.12 fields; blank is 0), but the tgd2 of GPS/QZSS
    (NaN: none); finite ionosphere coefficients.
    """
    assert isinstance(nav, rinex_nav.NavData)
    assert 2.0 <= nav.version < 4.0
    for sat, ephs in nav.ephemerides.items():
        assert _SAT_ID.fullmatch(sat) and sat[0] in rinex_nav.KEPLER_SYSTEMS, sat
        for e in ephs:
            assert e.sat == sat
            for name in _EPH_FLOATS:
                if name == 'tgd2' and sat[0] in 'GJ':
                    assert math.isnan(e.tgd2)
                else:
                    assert math.isfinite(getattr(e, name)), (sat, name, getattr(e, name))
            assert isinstance(e.week, int) and isinstance(e.health, int)
    assert all(isinstance(k, str) and _finite(v) for k, v in nav.iono.items())
    assert math.isnan(nav.leap_seconds) or math.isfinite(nav.leap_seconds)
    assert all(s in 'RSI' and c > 0 for s, c in nav.skipped.items())


def check_gsdc(epochs):
    """
    Check GSDC device_gnss epochs.

    A finite receiver time (integer TimeNanos/FullBiasNanos and BiasNanos: always given),
    consistent shapes, a state for every satellite.
    """
    assert isinstance(epochs, list)
    for ep in epochs:
        assert isinstance(ep, gsdc.GsdcEpoch)
        assert math.isfinite(ep.t_rx) and isinstance(ep.utc_ms, int)
        n = len(ep.sats)
        assert n > 0 and set(ep.states) == set(ep.sats)
        assert all(re.fullmatch(r'[GSRJCEI]\d\d+', s) for s in ep.sats), ep.sats
        for name in ('pr', 'pr_rate', 'cn0', 'iono', 'tropo', 'isrb'):
            assert getattr(ep, name).shape == (n,), name
        assert ep.wls_ecef.shape == (3,)
        assert all(s.pos.shape == (3,) and s.vel.shape == (3,) for s in ep.states.values())


def _check_truth(truth):
    """GSDC ground truth: equal-length arrays, every value finite (a reference)."""
    n = len(truth['utc_ms'])
    assert n > 0 and truth['utc_ms'].dtype.kind == 'i'
    for key in ('t_gpst', 'lat', 'lon', 'h'):
        assert truth[key].shape == (n,) and _finite(truth[key]), key


READERS = {'obs': (rinex_obs.read_obs, check_obs), 'nav': (rinex_nav.read_nav, check_nav),
           'gsdc': (gsdc.read_device_gnss, check_gsdc),
           'truth': (gsdc.read_ground_truth, _check_truth)}


def fuzz_once(kind, data, ops, path):
    """Mutate, write, read; a result must pass the reader's checks."""
    path.write_bytes(_mutate_text(data, ops, _GRIDS.get(kind, ())))
    reader, check = READERS[kind]
    result = _read(reader, path)
    if result is not None:
        check(result)
    return result


def same(a, b, where='result'):
    """Recursive equality of reader results (dataclasses, dicts, lists, arrays; NaN == NaN)."""
    if dataclasses.is_dataclass(a):
        assert type(a) is type(b), where
        for f in dataclasses.fields(a):
            same(getattr(a, f.name), getattr(b, f.name), f'{where}.{f.name}')
    elif isinstance(a, dict):
        assert a.keys() == b.keys(), where
        for k in a:
            same(a[k], b[k], f'{where}[{k!r}]')
    elif isinstance(a, (list, tuple)) and not (a and isinstance(a[0], (int, float))):
        assert len(a) == len(b), where
        for k, (x, y) in enumerate(zip(a, b)):
            same(x, y, f'{where}[{k}]')
    elif isinstance(a, (np.ndarray, list, tuple, float)):
        np.testing.assert_array_equal(a, b, err_msg=where)
    else:
        assert a == b, where
