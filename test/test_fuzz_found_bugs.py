"""
The reader bugs the fuzz tests found, pinned as minimal inputs.

Each is now a ValueError naming the file and the line; the unbroken inputs read.
"""

import re

from fuzz_helpers import d19, GSDC_COLUMNS, header_line, READERS
import pytest


# ---------------------------------------------------------------- the bugs found, pinned

_OBS3 = [header_line('     3.04           OBSERVATION DATA    M', 'RINEX VERSION / TYPE'),
         header_line('G    2 C1C L1C', 'SYS / # / OBS TYPES'), header_line('', 'END OF HEADER'),
         '> 2020 05 21 21 22 20.4435980  0  1', 'G02  20832141.28024     38129.73024']
_OBS2 = [header_line('     2.11           OBSERVATION DATA    G', 'RINEX VERSION / TYPE'),
         header_line('     2    C1    L1', '# / TYPES OF OBSERV'),
         header_line(' -3976219.5082  3382372.5671  3652512.9849', 'APPROX POSITION XYZ'),
         header_line('    30.000', 'INTERVAL'), header_line('', 'END OF HEADER'),
         ' 05  4  2  0  0  0.0000000  0  1G 3', '  23407378.219    14018464.8094']
_NAV2 = [header_line('     2.10           N: GPS NAV DATA', 'RINEX VERSION / TYPE'),
         header_line('    1.1180D-08  1.4900D-08 -5.9600D-08 -5.9600D-08', 'ION ALPHA'),
         header_line('    13', 'LEAP SECONDS'), header_line('', 'END OF HEADER'),
         ' 1 05  4  2  2  0  0.0' + d19(3.9e-4) + d19(1.7e-12) + d19(0.0)]
_NAV2 += ['   ' + d19(1.0) * 4] * 7
_NAV3 = [header_line('     3.04           N: GNSS NAV DATA    M', 'RINEX VERSION / TYPE'),
         header_line('GPSA   1.1180E-08  1.4900E-08 -5.9600E-08 -5.9600E-08', 'IONOSPHERIC CORR'),
         header_line('', 'END OF HEADER'), 'G01 2023 03 14 00 00 00' + d19(1e-4) * 3]
_NAV3 += ['    ' + d19(1.0) * 4] * 7
_CSV = [','.join(GSDC_COLUMNS),
        ','.join({'MessageType': 'Raw', 'utcTimeMillis': '1619735725999',
                  'TimeNanos': '2122186000000', 'FullBiasNanos': '-1303768821813692247',
                  'BiasNanos': '0.5', 'Svid': '2', 'ConstellationType': '1',
                  'SignalType': 'GPS_L1'}.get(c, '1.5') for c in GSDC_COLUMNS)]
_TRUTH = ['MessageType,Provider,LatitudeDegrees,LongitudeDegrees,AltitudeMeters,'
          'UnixTimeMillis', 'Fix,GT,37.395817,-122.102916,-4.488,1619735725999']


def _edit(lines, k, col, text):
    """``lines`` with ``text`` written over line ``k`` from column ``col``."""
    out = list(lines)
    out[k] = out[k][:col] + text + out[k][col + len(text):]
    return out


def _cell(lines, k, column, value):
    """CSV ``lines`` with one cell of row ``k`` replaced."""
    out = list(lines)
    cells = out[k].split(',')
    cells[out[0].split(',').index(column)] = value
    out[k] = ','.join(cells)
    return out


# (id, reader, file bytes, the message expected after the file name)
_FOUND = [
    ('obs3-negative-sat', 'obs', _edit(_OBS3, 4, 1, '-2'), r', line 5: bad satellite id'),
    ('obs2-negative-sat', 'obs', _edit(_OBS2, 5, 33, '-3'), r', line 6: .*bad satellite id'),
    ('obs3-lower-case-system', 'obs', _edit(_OBS3, 4, 0, 'g'), r', line 5: bad satellite id'),
    ('obs3-inf-observation', 'obs', _edit(_OBS3, 4, 3, '           inf'),
     r', line 5: bad C1C observation'),
    ('obs3-nan-seconds', 'obs', _edit(_OBS3, 3, 18, '        nan'),
     r', line 4: malformed epoch record: not a finite number'),
    ('obs2-inf-seconds', 'obs', _edit(_OBS2, 5, 15, '        inf'),
     r', line 6: malformed epoch record: not a finite number'),
    ('obs3-inf-clock', 'obs', [*_OBS3[:3], _OBS3[3] + '      ' + '            inf', _OBS3[4]],
     r', line 4: malformed epoch record: not a finite number'),
    ('obs2-nan-position', 'obs', _edit(_OBS2, 2, 0, '           nan'),
     r', line 3: bad APPROX POSITION XYZ record: not a finite number'),
    ('obs2-inf-interval', 'obs', _edit(_OBS2, 3, 0, '       inf'),
     r', line 4: bad INTERVAL record: not a finite number'),
    ('obs2-event-bad-type-count', 'obs',
     [*_OBS2, ' ' * 28 + '4  1', header_line('     x    C1    L1', '# / TYPES OF OBSERV')],
     r', line 9: bad # / TYPES OF OBSERV record'),
    ('obs3-event-bad-type-count', 'obs',
     [*_OBS3, '> 2020 05 21 21 22 21.0000000  4  1',
      header_line('G  xx C1C', 'SYS / # / OBS TYPES')],
     r', line 7: bad SYS / # / OBS TYPES record'),
    ('obs3-bad-system', 'obs', _edit(_OBS3, 0, 40, 'N'),
     r", line 1: unsupported RINEX 3 satellite system 'N'"),
    ('obs3-continuation-first', 'obs', [_OBS3[0], header_line('       C1C', 'SYS / # / OBS TYPES'),
                                        *_OBS3[1:]],
     r', line 2: bad SYS / # / OBS TYPES record: a continuation line before'),
    ('nav2-bad-ion-alpha', 'nav', _edit(_NAV2, 1, 4, '1.1180D-0x'),
     r':2: bad ION ALPHA record'),
    ('nav3-bad-ionospheric-corr', 'nav', _edit(_NAV3, 1, 7, '1 1180E-08'),
     r':2: bad IONOSPHERIC CORR record'),
    ('nav2-bad-leap-seconds', 'nav', _edit(_NAV2, 2, 0, '    xx'),
     r':3: bad LEAP SECONDS record'),
    ('nav2-month-13', 'nav', _edit(_NAV2, 4, 5, '13'), r':5: bad epoch'),
    ('nav3-month-13', 'nav', _edit(_NAV3, 3, 9, '13'), r':4: bad epoch'),
    ('nav2-nan-seconds', 'nav', _edit(_NAV2, 4, 17, '  nan'), r':5: bad epoch'),
    ('nav2-nan-orbit', 'nav', _edit(_NAV2, 5, 3, 'nan'.rjust(19)), r':6: not a number'),
    ('nav2-inf-week', 'nav', _edit(_NAV2, 9, 22, 'inf'.rjust(19)), r':10: not a number'),
    ('nav2-negative-prn', 'nav', _edit(_NAV2, 4, 0, '-1'), r':5: not a navigation record'),
    ('gsdc-not-utf8', 'gsdc', [_CSV[0], _CSV[1].replace('GPS_L1', 'GPS_L\x80')],
     r': not UTF-8 text'),
    ('gsdc-bad-svid', 'gsdc', _cell(_CSV, 1, 'Svid', 'x'), r', line 2: Svid: not an integer'),
    ('gsdc-bad-number', 'gsdc', _cell(_CSV, 1, 'Cn0DbHz', '4 0'),
     r', line 2: Cn0DbHz: not a number'),
    ('gsdc-huge-integer', 'gsdc', _cell(_CSV, 1, 'TimeNanos', '9' * 20),
     r', line 2: TimeNanos: .* not a 64-bit integer'),
    ('gsdc-no-bias', 'gsdc', _cell(_CSV, 1, 'BiasNanos', ''),
     r', line 2: BiasNanos: not a number'),
    ('truth-not-utf8', 'truth', [_TRUTH[0], _TRUTH[1].replace('GT', 'G\xff')],
     r': not UTF-8 text'),
    ('truth-short-row', 'truth', [*_TRUTH, 'Fix,GT,37.3'], r', line 3: .*not an integer'),
    ('truth-missing-column', 'truth', [_TRUTH[0].replace('Latitude', 'Lat'), _TRUTH[1]],
     r': not a GSDC ground_truth.csv'),
    ('truth-nan-position', 'truth', _cell(_TRUTH, 1, 'LatitudeDegrees', 'nan'),
     r', line 2: no position'),
    ('truth-huge-time', 'truth', _cell(_TRUTH, 1, 'UnixTimeMillis', '9' * 20),
     r', line 2: UnixTimeMillis: .* not a 64-bit integer'),
]


@pytest.mark.parametrize('kind, lines, message', [f[1:] for f in _FOUND],
                         ids=[f[0] for f in _FOUND])
def test_found_bugs_are_clean_errors(tmp_path, kind, lines, message):
    """
    The bugs found while writing these tests are now a ValueError naming file and line.

    Found by the fuzzing, or by reading the readers and then by the fuzzing; as minimal
    inputs.
    """
    path = tmp_path / f'found.{kind}'
    text = '\n'.join(lines) + '\n'
    path.write_bytes(text.encode('utf-8').replace(b'\xc2\x80', b'\x80')
                     .replace(b'\xc3\xbf', b'\xff'))          # the raw non-UTF-8 bytes
    with pytest.raises(ValueError) as info:
        READERS[kind][0](path)
    assert type(info.value) is ValueError
    assert re.match(re.escape(str(path)) + message, str(info.value)), str(info.value)


@pytest.mark.parametrize('kind, lines', [(k, x) for k, x in (
    ('obs', _OBS3), ('obs', _OBS2), ('nav', _NAV2), ('nav', _NAV3), ('gsdc', _CSV),
    ('truth', _TRUTH))], ids=['obs3', 'obs2', 'nav2', 'nav3', 'gsdc', 'truth'])
def test_found_bugs_bases_read(tmp_path, kind, lines):
    """The unbroken inputs of `_FOUND` read (the errors there are the edits')."""
    path = tmp_path / f'base.{kind}'
    path.write_text('\n'.join(lines) + '\n')
    reader, check = READERS[kind]
    check(reader(path))
