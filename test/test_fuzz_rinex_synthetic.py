"""
Fuzz tests of the RINEX readers on synthetic files (hypothesis, seeded).

RINEX 2.11 and 3.04 observation and navigation files written here: intact, they parse to
what was written; mutated, a result that passes the reader's checks or a ValueError/OSError
naming the file.
"""

import math

from fuzz_helpers import check_nav, check_obs, d19, fuzz_once, fuzz_settings, GRID_OPS
from fuzz_helpers import header_line, same
from gnss_ins_fusion.core.gnss import gnss_time, rinex_header, rinex_nav, rinex_obs
from hypothesis import given, strategies as st
import numpy as np


# ---------------------------------------------------------------- synthetic RINEX obs

def _field(v, lli, ssi):
    return (' ' * 14 if v is None else f'{v:14.3f}') + lli + ssi


_DIGIT = st.sampled_from(' 0123456789')
_OBS_VALUE = st.one_of(st.none(), st.just(0.0), st.floats(-9e8, 9e8).map(lambda x: round(x, 3)))
_TYPES2 = ['C1', 'P1', 'L1', 'D1', 'S1', 'C2', 'P2', 'L2', 'D2', 'S2', 'C5', 'L5']
_CODES3 = ['C1C', 'L1C', 'D1C', 'S1C', 'C1W', 'C2W', 'L2W', 'C5X', 'L5X', 'D5X', 'S5X',
           'C2I', 'L2I', 'C7Q', 'L7Q']
_SATS = {'G': range(1, 33), 'R': range(1, 25), 'E': range(1, 37), 'C': range(1, 47),
         'S': range(20, 40)}


@st.composite
def synthetic_obs(draw):
    """(file text, expected epochs) of a RINEX 2.11 or 3.04 file written here."""
    v3 = draw(st.booleans())
    systems = draw(st.sampled_from(['G', 'M'])) if not v3 else 'M'
    sys_list = 'G' if systems == 'G' else ('GRES' if not v3 else 'GREC')
    if v3:
        used = draw(st.lists(st.sampled_from(sys_list), min_size=1, max_size=4, unique=True))
        types3 = {s: draw(st.lists(st.sampled_from(_CODES3), min_size=1, max_size=15,
                                   unique=True)) for s in used}
        lines = [header_line('     3.04           OBSERVATION DATA    M', 'RINEX VERSION / TYPE')]
        for s, codes in types3.items():
            for k in range(0, len(codes), 13):
                head = f'{s}  {len(codes):3d}' if k == 0 else ' ' * 6
                lines.append(header_line(head + ''.join(f' {c}' for c in codes[k:k + 13]),
                                         'SYS / # / OBS TYPES'))
        layout = {s: [(i, c) for i, c in enumerate(codes)] for s, codes in types3.items()}
    else:
        types2 = draw(st.lists(st.sampled_from(_TYPES2), min_size=1, max_size=12, unique=True))
        lines = [header_line('     2.11           OBSERVATION DATA    ' + systems,
                             'RINEX VERSION / TYPE')]
        for k in range(0, len(types2), 9):
            head = f'{len(types2):6d}' if k == 0 else ' ' * 6
            lines.append(header_line(head + ''.join(f'{t:>6s}' for t in types2[k:k + 9]),
                                     '# / TYPES OF OBSERV'))
        layout = {s: [(i, rinex_header.RINEX2_TO_3[s][t]) for i, t in enumerate(types2)
                      if t in rinex_header.RINEX2_TO_3[s]] for s in sys_list}
        used = [s for s in sys_list if layout[s]]
        if not used:
            used = ['G']
    pos = draw(st.lists(st.floats(-7e6, 7e6).map(lambda x: round(x, 4)), min_size=3,
                        max_size=3))
    lines.append(header_line(''.join(f'{x:14.4f}' for x in pos), 'APPROX POSITION XYZ'))
    lines.append(header_line('    30.000', 'INTERVAL'))
    lines.append(header_line('', 'END OF HEADER'))
    expected = []
    for _ in range(draw(st.integers(1, 3))):
        year = draw(st.integers(1980, 2079))
        mo, d, h, mi = (draw(st.integers(1, 12)), draw(st.integers(1, 28)),
                        draw(st.integers(0, 23)), draw(st.integers(0, 59)))
        sec = round(draw(st.floats(0.0, 59.9999999)), 7)
        clk = draw(st.none() | st.floats(-0.9, 0.9).map(lambda x: round(x, 9)))
        sats = draw(st.lists(st.sampled_from(
            [f'{s}{k:02d}' for s in used for k in _SATS[s]]), max_size=14, unique=True))
        n = len(sats)
        if v3:
            head = (f'> {year:4d} {mo:02d} {d:02d} {h:02d} {mi:02d}{sec:11.7f}  0{n:3d}'
                    + ('' if clk is None else f'      {clk:15.12f}'))
            lines.append(head)
        else:
            ids = ''.join(f'{s[0]}{int(s[1:]):2d}' for s in sats)
            head = (f' {year % 100:02d} {mo:2d} {d:2d} {h:2d} {mi:2d}{sec:11.7f}  0{n:3d}'
                    + ids[:36])
            if clk is not None:
                head = head.ljust(68) + f'{clk:12.9f}'
            lines.append(head)
            lines += [' ' * 32 + ids[k:k + 36] for k in range(36, len(ids), 36)]
        codes = list(dict.fromkeys(c for f in layout.values() for _, c in f))
        obs = {c: [math.nan] * n for c in codes}
        lli = {c: [0] * n for c in codes}
        snr = {c: [0] * n for c in codes}
        for j, sat in enumerate(sats):
            n_fields = len(types3[sat[0]]) if v3 else len(types2)
            vals = [(draw(_OBS_VALUE), draw(_DIGIT), draw(_DIGIT)) for _ in range(n_fields)]
            text = [_field(*v) for v in vals]
            if v3:
                lines.append(sat + ''.join(text).rstrip())
            else:
                lines += [''.join(text[k:k + 5]).rstrip() for k in range(0, n_fields, 5)]
            for i, code in layout[sat[0]]:
                v, a, b = vals[i]
                x = math.nan if v is None else float(f'{v:.3f}')
                obs[code][j] = math.nan if code[0] == 'C' and x == 0.0 else x
                lli[code][j], snr[code][j] = int(a.strip() or 0), int(b.strip() or 0)
        expected.append(rinex_obs.ObsEpoch(
            gnss_time.gpst_from_calendar(year, mo, d, h, mi, sec), 0,
            math.nan if clk is None else clk, sats,
            {c: np.array(x, dtype=float) for c, x in obs.items()},
            {c: np.array(x, dtype=np.int8) for c, x in lli.items()},
            {c: np.array(x, dtype=np.int8) for c, x in snr.items()}))
    return ('\n'.join(lines) + '\n').encode('ascii'), np.array(pos), expected


@given(case=synthetic_obs())
@fuzz_settings(100)
def test_synthetic_rinex_obs_reads_as_written(fuzz_dir, case):
    data, pos, expected = case
    path = fuzz_dir / 'synthetic.obs'
    path.write_bytes(data)
    header, epochs = rinex_obs.read_obs(path)
    check_obs((header, epochs))
    if pos.any():
        np.testing.assert_array_equal(header.approx_position_ecef, pos)
    else:
        assert header.approx_position_ecef is None
    same(epochs, expected, 'epochs')


@given(case=synthetic_obs(), ops=GRID_OPS)
@fuzz_settings(200)
def test_synthetic_rinex_obs_mutated(fuzz_dir, case, ops):
    fuzz_once('obs', case[0], ops, fuzz_dir / 'synthetic_mutated.obs')


# ---------------------------------------------------------------- synthetic RINEX nav

_NAV_VALUE = st.one_of(st.floats(-1e98, 1e98), st.floats(-1.0, 1.0), st.just(0.0)).map(
    lambda x: 0.0 if abs(x) < 1e-98 else x)            # two exponent digits


@st.composite
def synthetic_nav(draw):
    """(file text, expected ephemerides {sat: [(toc, week, health, values)]}, skipped)."""
    v3 = draw(st.booleans())
    lines = [(f'{3.04:9.2f}           N: GNSS NAV DATA    M' if v3 else
              f'{2.11:9.2f}           N: GPS NAV DATA').ljust(60) + 'RINEX VERSION / TYPE']
    alpha = [round(draw(st.floats(-1e-6, 1e-6)), 12) for _ in range(4)]
    if v3:
        lines.append('GPSA ' + ''.join(f'{a:12.4E}' for a in alpha).ljust(55)
                     + 'IONOSPHERIC CORR')
    else:
        lines.append('  ' + ''.join(f'{a:12.4E}'.replace('E', 'D') for a in alpha).ljust(58)
                     + 'ION ALPHA')
    lines.append('    18'.ljust(60) + 'LEAP SECONDS')
    lines.append(' ' * 60 + 'END OF HEADER')
    expected, skipped = {}, {}
    for _ in range(draw(st.integers(0, 4))):
        system = draw(st.sampled_from('GECJRS')) if v3 else 'G'
        prn = draw(st.integers(1, 36))
        sat = f'{system}{prn:02d}'
        y, mo = draw(st.integers(1980, 2079)), draw(st.integers(1, 12))
        d = draw(st.integers(1, 28))
        h, mi, s = draw(st.integers(0, 23)), draw(st.integers(0, 59)), draw(st.integers(0, 59))
        if system in 'RS':
            lines.append(f'{sat} {y:4d} {mo:02d} {d:02d} {h:02d} {mi:02d} {s:02d}'
                         + d19(1e-5) * 3)
            lines += ['    ' + d19(1.0) * 4 for _ in range(3)]
            skipped[system] = skipped.get(system, 0) + 1
            continue
        vals = [draw(_NAV_VALUE) for _ in range(31)]
        week, health = draw(st.integers(0, 4000)), draw(st.integers(0, 63))
        vals[21], vals[24] = float(week), float(health)          # orbit 5.3, orbit 6.2
        if v3:
            first = f'{sat} {y:4d} {mo:02d} {d:02d} {h:02d} {mi:02d} {s:02d}'
        else:
            first = f'{prn:2d} {y % 100:02d} {mo:2d} {d:2d} {h:2d} {mi:2d}{float(s):5.1f}'
        lines.append(first + ''.join(d19(v) for v in vals[:3]))
        lead = '    ' if v3 else '   '
        lines += [lead + ''.join(d19(v) for v in vals[3 + 4 * k:7 + 4 * k]) for k in range(7)]
        toc = gnss_time.gpst_from_calendar(y, mo, d, h, mi, s) + (14.0 if system == 'C' else 0)
        parsed = [float(d19(v).replace('D', 'E')) for v in vals]
        expected.setdefault(sat, []).append((toc, week, health, parsed))
    return ('\n'.join(lines) + '\n').encode('ascii'), alpha, expected, skipped


_KEPLER_ORDER = ['af0', 'af1', 'af2', 'iode', 'crs', 'delta_n', 'm0', 'cuc', 'e', 'cus',
                 'sqrt_a', 'toe_sow', 'cic', 'omega0', 'cis', 'i0', 'crc', 'omega',
                 'omega_dot', 'idot']


@given(case=synthetic_nav())
@fuzz_settings(100)
def test_synthetic_rinex_nav_reads_as_written(fuzz_dir, case):
    data, alpha, expected, skipped = case
    path = fuzz_dir / 'synthetic.nav'
    path.write_bytes(data)
    nav = rinex_nav.read_nav(path)
    check_nav(nav)
    np.testing.assert_allclose(nav.iono['GPSA'], alpha, rtol=1e-4, atol=1e-15)
    assert nav.leap_seconds == 18.0 and nav.skipped == skipped
    assert nav.ephemerides.keys() == expected.keys()
    for sat, want in expected.items():
        for e, (toc, week, health, vals) in zip(nav.ephemerides[sat], want, strict=True):
            assert (e.toc, e.week, e.health) == (toc, week, health)
            assert [getattr(e, f) for f in _KEPLER_ORDER] == vals[:20]
            assert e.accuracy == vals[23]


@given(case=synthetic_nav(), ops=GRID_OPS)
@fuzz_settings(200)
def test_synthetic_rinex_nav_mutated(fuzz_dir, case, ops):
    fuzz_once('nav', case[0], ops, fuzz_dir / 'synthetic_mutated.nav')
