"""RINEX observation reader: real RINEX 2.10 / 3.03 files, and small synthetic files."""

import math
import time

from gnss_ins_fusion.core.gnss import rinex_obs
from gnss_ins_fusion.core.gnss.rinex_obs import read_obs
import numpy as np
import pytest

DAY = 86400.0
WEEK = 7 * DAY


def _h(body, label):
    """One header line: body in columns 1-60, label in 61-80."""
    return body.ljust(60)[:60] + label


def _f(v, lli=' ', ssi=' '):
    """One 16-column observation field (None: blank value)."""
    return (' ' * 14 if v is None else f'{v:14.3f}') + lli + ssi


def _rinex2_header(types, system='G', version=2.11, extra=()):
    lines = [_h(f'{version:9.2f}' + ' ' * 11 + 'OBSERVATION DATA'.ljust(20) + system,
                'RINEX VERSION / TYPE'),
             _h('TEST', 'MARKER NAME')]
    for k in range(0, len(types), 9):
        head = f'{len(types):6d}' if k == 0 else ' ' * 6
        lines.append(_h(head + ''.join(f'{t:>6s}' for t in types[k:k + 9]),
                        '# / TYPES OF OBSERV'))
    lines += list(extra)
    lines.append(_h('', 'END OF HEADER'))
    return lines


def _rinex2_epoch(t, sats, flag=0, clock=None):
    """Epoch record: t = (yy, mm, dd, h, mi, sec); 12 satellites per line."""
    yy, mm, dd, h, mi, sec = t
    head = f' {yy:02d} {mm:2d} {dd:2d} {h:2d} {mi:2d}{sec:11.7f}  {flag:1d}{len(sats):3d}'
    ids = [f'{s[0]}{int(s[1:]):2d}' for s in sats]
    first = ''.join(ids[:12])
    if clock is not None:
        first = first.ljust(36) + f'{clock:12.9f}'
    lines = [head + first]
    lines += [' ' * 32 + ''.join(ids[k:k + 12]) for k in range(12, len(ids), 12)]
    return lines


def _rinex2_obs(fields):
    """One satellite's fields, 5 per line."""
    return [''.join(fields[k:k + 5]) for k in range(0, len(fields), 5)]


def _write(tmp_path, lines, name='test.obs'):
    path = tmp_path / name
    path.write_text('\n'.join(lines) + '\n')
    return path


# ---------------------------------------------------------------- real RINEX 2.10 file

def test_rinex2_header(shared_data):
    hdr, _ = read_obs(shared_data / 'rinex' / '07590920.05o')
    assert hdr.version == 2.10 and hdr.systems == 'G' and hdr.marker_name == '0759'
    np.testing.assert_array_equal(hdr.approx_position_ecef,
                                  [-3976219.5082, 3382372.5671, 3652512.9849])
    np.testing.assert_array_equal(hdr.antenna_delta_hen, [0.0, 0.0, 0.0])
    # L1 C1 L2 P2 -> RINEX 3 (P2/L2 'W': semi-codeless P(Y))
    assert hdr.obs_types == {'G': ['L1C', 'C1C', 'L2W', 'C2W']}
    assert hdr.interval == 30.0 and hdr.time_system == 'GPS' and hdr.glonass_slots == {}


def test_rinex2_first_epoch(shared_data):
    _, epochs = read_obs(shared_data / 'rinex' / '07590920.05o')
    ep = epochs[0]
    # 2005-04-02 00:00:00 GPST is a Saturday of GPS week 1316: 1316 * 604800 + 6 * 86400
    assert ep.t_gpst == 1316 * WEEK + 6 * DAY == 796435200.0
    assert ep.sats == ['G03', 'G07', 'G08', 'G11', 'G19', 'G20', 'G24', 'G28']
    assert ep.flag == 0 and math.isnan(ep.receiver_clock_offset)
    # '  55923622.160    24767686.375    43647388.2424   24767684.8224' (file line 19)
    assert ep.obs['C1C'][0] == 24767686.375 and ep.obs['L1C'][0] == 55923622.160
    assert ep.obs['L2W'][0] == 43647388.242 and ep.obs['C2W'][0] == 24767684.822
    assert ep.obs['C1C'][-1] == 21543408.487                     # G28, file line 26
    # the '4' after the L2/P2 values is the LLI column: bit 2, under anti-spoofing
    assert list(ep.lli['L2W']) == [4] * 8 and list(ep.lli['C1C']) == [0] * 8
    assert not any(ep.snr[c].any() for c in ep.snr)
    assert ep.obs['C1C'].dtype == float and ep.lli['L2W'].dtype == np.int8


def test_rinex2_whole_file(shared_data):
    _, epochs = read_obs(shared_data / 'rinex' / '07590920.05o')
    # the file holds the first hour (00:00:00 - 00:59:30.005) at 30 s: 120 epochs; its three
    # flag-4 'RINEX FILE SPLICE' event records (one comment line each) are skipped
    assert len(epochs) == 120 and all(ep.flag == 0 for ep in epochs)
    assert epochs[-1].t_gpst == pytest.approx(796435200.0 + 59 * 60 + 30.005, abs=1e-6)
    assert np.allclose(np.diff([ep.t_gpst for ep in epochs]), 30.0, atol=0.002)
    assert sorted({len(ep.sats) for ep in epochs}) == [7, 8, 9]
    # line 225-226: ' 05  4  2  0 11 30.0010000  0  8G 3G ...' then G03 '  59360706.453
    # 25421744.638': the short line leaves L2 and P2 blank -> NaN
    ep = epochs[23]
    assert ep.t_gpst == pytest.approx(796435200.0 + 11 * 60 + 30.001, abs=1e-6)
    assert ep.obs['L1C'][0] == 59360706.453 and ep.obs['C1C'][0] == 25421744.638
    assert math.isnan(ep.obs['L2W'][0]) and math.isnan(ep.obs['C2W'][0])
    assert ep.obs['C2W'][1] == 24313601.709                      # G07, line 227
    # line 289 (00:15:00.001, G03): '  60416220.8711' -> L1 with LLI 1 (cycle slip)
    ep = epochs[30]
    assert ep.obs['L1C'][0] == 60416220.871 and ep.lli['L1C'][0] == 1


def test_read_time_24h(shared_data, tmp_path):
    t0 = time.perf_counter()
    read_obs(shared_data / 'rinex' / '07590920.05o')
    real = time.perf_counter() - t0
    # the real file is 1 h; a full day at 30 s with 12 satellites, same layout, synthetic:
    lines = _rinex2_header(['L1', 'C1', 'L2', 'P2'])
    sats = [f'G{k:02d}' for k in range(1, 13)]
    body = sum((_rinex2_obs([_f(55923622.16), _f(24767686.375), _f(43647388.242, '4'),
                             _f(24767684.822, '4')]) for _ in sats), [])
    for k in range(2880):
        h, s = divmod(k * 30, 3600)
        lines += _rinex2_epoch((5, 4, 2, h, s // 60, float(s % 60)), sats) + body
    path = _write(tmp_path, lines, 'day.05o')
    t0 = time.perf_counter()
    _, epochs = read_obs(path)
    day = time.perf_counter() - t0
    print(f'read: real 1 h file {real:.3f} s, synthetic 24 h file {day:.3f} s')
    assert len(epochs) == 2880 and epochs[-1].t_gpst - epochs[0].t_gpst == DAY - 30.0
    assert real < 5.0 and day < 5.0


def test_navigation_file_rejected(shared_data):
    with pytest.raises(ValueError, match='line 1: not RINEX observation data'):
        read_obs(shared_data / 'rinex' / '07590920.05n')


# ---------------------------------------------------------------- real RINEX 3.03 file

def test_rinex3_header(shared_data):
    hdr, _ = read_obs(shared_data / 'rinex3' / 'rinex_obs_mixed_types.20o')
    assert hdr.version == 3.03 and hdr.systems == 'M'
    assert hdr.approx_position_ecef is None                      # 0.0000 0.0000 0.0000
    assert hdr.marker_name == 'Google GnssLogger' and hdr.interval is None
    both = ['C1C', 'L1C', 'D1C', 'S1C', 'C5X', 'L5X', 'D5X', 'S5X']
    assert hdr.obs_types == {'G': both, 'R': ['C1C', 'L1C', 'D1C', 'S1C'], 'E': both}
    assert hdr.time_system == 'GPS'
    # ' 9 R05  1 R06 -4 R10 -7 R11  0 R12 -1 R13 -2 R20  2 R21  4' + '   R22 -3'
    assert hdr.glonass_slots == {'R05': 1, 'R06': -4, 'R10': -7, 'R11': 0, 'R12': -1,
                                 'R13': -2, 'R20': 2, 'R21': 4, 'R22': -3}


def test_rinex3_epochs(shared_data):
    _, epochs = read_obs(shared_data / 'rinex3' / 'rinex_obs_mixed_types.20o')
    assert [len(ep.sats) for ep in epochs] == [18, 20, 19, 21, 19]
    ep = epochs[0]
    # 2020-05-21 is the Thursday of GPS week 2106; 21:22:20.4435980 = 76940.443598 s of day
    assert ep.t_gpst == pytest.approx(2106 * WEEK + 4 * DAY + 76940.443598, abs=1e-6)
    assert ep.t_gpst == pytest.approx(1274131340.443598, abs=1e-6)
    assert ep.sats[:3] == ['G02', 'G05', 'G06'] and ep.sats[8:10] == ['R10', 'R22']
    assert ep.sats[-1] == 'E30'
    g06, g24, e13 = ep.sats.index('G06'), ep.sats.index('G24'), ep.sats.index('E13')
    # 'G06  21768230.63926 ... 21765880.26623 ...': C5X value, LLI 2, SSI 3
    assert ep.obs['C5X'][g06] == 21765880.266
    assert ep.lli['C5X'][g06] == 2 and ep.snr['C5X'][g06] == 3
    assert ep.obs['C1C'][g06] == 21768230.639 and ep.snr['C1C'][g06] == 6
    assert ep.obs['S1C'][g06] == 35.6
    # G02's line ends after S1C: its band 5 fields are missing
    assert all(math.isnan(ep.obs[c][0]) for c in ('C5X', 'L5X', 'D5X', 'S5X'))
    # G24: blank C5X field -> NaN, but '-0.00023' L5X is a real (zero) phase
    assert math.isnan(ep.obs['C5X'][g24]) and ep.obs['L5X'][g24] == 0.0
    assert ep.obs['D5X'][g24] == -1831.600 and ep.snr['L5X'][g24] == 3
    assert ep.obs['L1C'][e13] == 0.0                             # '0.00023' phase kept
    # GLONASS has no C5X type: NaN for all R satellites
    assert all(math.isnan(ep.obs['C5X'][k]) for k, s in enumerate(ep.sats) if s[0] == 'R')
    # epoch 2: 'G29                         0.00023 ...': blank C1C; 'E15 ... 23505952.005 4'
    ep = epochs[1]
    g29, e15 = ep.sats.index('G29'), ep.sats.index('E15')
    assert math.isnan(ep.obs['C1C'][g29]) and ep.obs['L1C'][g29] == 0.0
    assert ep.obs['C5X'][e15] == 23505952.005
    assert ep.lli['C5X'][e15] == 0 and ep.snr['C5X'][e15] == 4


# ---------------------------------------------------------------- synthetic files

def test_rinex2_many_sats_and_types(tmp_path):
    types = ['L1', 'L2', 'C1', 'P1', 'P2', 'D1', 'D2', 'S1', 'S2', 'C5', 'L5']   # 2 type lines
    sats = [f'G{k:02d}' for k in range(1, 14)] + ['R07']                    # 14: 2 sat lines
    lines = _rinex2_header(types, 'M', extra=[_h('    30.000', 'INTERVAL')])
    lines += _rinex2_epoch((99, 12, 31, 23, 59, 59.5), sats, clock=0.000123456)
    for k, s in enumerate(sats):
        lines += _rinex2_obs([_f(1000.0 * k + i + 0.125, str(i % 3), str(i % 10))
                              for i in range(len(types))])                  # 3 lines each
    hdr, epochs = read_obs(_write(tmp_path, lines))
    assert hdr.interval == 30.0 and hdr.systems == 'M'
    assert hdr.obs_types['G'] == ['L1C', 'L2W', 'C1C', 'C1W', 'C2W', 'D1C', 'D2W', 'S1C',
                                  'S2W', 'C5X', 'L5X']
    assert hdr.obs_types['R'] == ['L1C', 'L2P', 'C1C', 'C1P', 'C2P', 'D1C', 'D2P', 'S1C',
                                  'S2P']                                    # no R band 5
    (ep,) = epochs
    assert ep.sats == sats and ep.receiver_clock_offset == 0.000123456
    assert ep.t_gpst == rinex_obs._gpst(1999, 12, 31, 23, 59, 59.5, 'GPS')   # 99 -> 1999
    assert ep.obs['L1C'][0] == 0.125 and ep.obs['L5X'][0] == 10.125
    assert ep.obs['C5X'][12] == 12009.125 and ep.lli['C5X'][12] == 0 and ep.snr['C5X'][12] == 9
    assert ep.obs['S2W'][5] == 5008.125 and ep.lli['S2W'][5] == 2 and ep.snr['S2W'][5] == 8
    assert ep.obs['C1P'][13] == 13003.125 and ep.obs['L2P'][13] == 13001.125
    assert math.isnan(ep.obs['C1P'][0]) and math.isnan(ep.obs['C5X'][13])


def _small_rinex2(tmp_path, middle, name='small.05o'):
    """Write a 2-type GPS file: one epoch, then ``middle`` lines, then a last epoch."""
    lines = _rinex2_header(['C1', 'L1'])
    lines += _rinex2_epoch((5, 4, 2, 0, 0, 0.0), ['G01', 'G02'])
    lines += [_f(20000000.0) + _f(1.5, '1', '7'), _f(None) + _f(-2.25, ' ', '5')]
    lines += middle
    lines += _rinex2_epoch((5, 4, 2, 0, 0, 30.0), ['G01'])
    lines += [_f(0.0) + _f(0.0)]
    return _write(tmp_path, lines, name)


def test_blank_zero_lli_ssi(tmp_path):
    _, (e0, e1) = read_obs(_small_rinex2(tmp_path, []))
    assert e0.obs['C1C'][0] == 20000000.0 and math.isnan(e0.obs['C1C'][1])   # blank
    assert list(e0.obs['L1C']) == [1.5, -2.25]
    assert list(e0.lli['L1C']) == [1, 0] and list(e0.snr['L1C']) == [7, 5]
    assert list(e0.lli['C1C']) == [0, 0] and list(e0.snr['C1C']) == [0, 0]
    # a zero pseudorange is invalid -> NaN; a zero phase is kept
    assert math.isnan(e1.obs['C1C'][0]) and e1.obs['L1C'][0] == 0.0
    assert e1.t_gpst - e0.t_gpst == 30.0


def test_event_flags_skipped(tmp_path):
    comments = [_h('antenna moved', 'COMMENT'), _h('second comment', 'COMMENT')]
    middle = [' ' * 28 + '4  2'] + comments                 # flag 4, 2 records, blank time
    middle += _rinex2_epoch((5, 4, 2, 0, 0, 10.0), [], flag=5)               # event, 0 records
    middle += _rinex2_epoch((5, 4, 2, 0, 0, 15.0), ['G01'], flag=6)          # cycle slip
    middle += [_f(1.0) + _f(2.0, '1')]
    middle += _rinex2_epoch((5, 4, 2, 0, 0, 20.0), ['G03'], flag=1) + [_f(3.0) + _f(4.0)]
    _, epochs = read_obs(_small_rinex2(tmp_path, middle))
    assert [ep.flag for ep in epochs] == [0, 1, 0]
    assert [ep.sats for ep in epochs] == [['G01', 'G02'], ['G03'], ['G01']]
    assert epochs[1].obs['C1C'][0] == 3.0


def test_event_new_obs_types(tmp_path):
    middle = [' ' * 28 + '4  1', _h('     3    C1    L1    S1', '# / TYPES OF OBSERV')]
    _, epochs = read_obs(_small_rinex2(tmp_path, middle))
    # the last epoch's single line '0.000 0.000' now reads as C1 L1 with S1 missing
    assert set(epochs[1].obs) == {'C1C', 'L1C', 'S1C'} and math.isnan(epochs[1].obs['S1C'][0])


def test_truncated_rinex2(tmp_path):
    path = _small_rinex2(tmp_path, [])
    lines = path.read_text().splitlines()
    path.write_text('\n'.join(lines[:-1]) + '\n')        # drop the last epoch's data line
    n = len(lines) - 1
    with pytest.raises(ValueError, match=f'line {n}: file ends inside the epoch of line {n}'):
        read_obs(path)


def test_malformed_field(tmp_path):
    path = _small_rinex2(tmp_path, [])
    lines = path.read_text().splitlines()
    lines[-3] = '   12x45.000  ' + lines[-3][14:]
    path.write_text('\n'.join(lines) + '\n')
    with pytest.raises(ValueError, match=f'small.05o, line {len(lines) - 2}: bad C1C'):
        read_obs(path)


def test_bad_files(tmp_path):
    with pytest.raises(ValueError, match='empty file'):
        read_obs(_write(tmp_path, [''], 'empty.obs'))
    with pytest.raises(ValueError, match='not a RINEX file'):
        read_obs(_write(tmp_path, ['timestamp,lat,lon', '1,2,3'], 'x.csv'))
    with pytest.raises(ValueError, match='unsupported RINEX version 4.01'):
        read_obs(_write(tmp_path, _rinex2_header(['C1'], version=4.01), 'v4.obs'))
    crx = [_h('1.0                 COMPACT RINEX FORMAT', 'CRINEX VERS   / TYPE')]
    with pytest.raises(ValueError, match='line 1: Hatanaka-compressed'):
        read_obs(_write(tmp_path, crx, 'x.crx'))
    lines = _rinex2_header(['C1'])
    with pytest.raises(ValueError, match=f'no.obs, line {len(lines) - 1}: no END OF HEADER'):
        read_obs(_write(tmp_path, lines[:-1], 'no.obs'))
    lines += [' 05  4  2  0  0  0.0000000  9  1G01']
    with pytest.raises(ValueError, match=f'line {len(lines)}: bad epoch flag 9'):
        read_obs(_write(tmp_path, lines, 'flag.obs'))


def _rinex3(tmp_path, body, extra=(), ts='GPS'):
    types = [f'{k}{b}{a}' for b in '157' for a in 'CQ' for k in 'CLDS'][:14]  # 2 type lines
    lines = [_h('     3.04           OBSERVATION DATA    M', 'RINEX VERSION / TYPE'),
             _h(f'G {len(types):4d} ' + ' '.join(types[:13]), 'SYS / # / OBS TYPES'),
             _h('       ' + ' '.join(types[13:]), 'SYS / # / OBS TYPES'),
             _h('C    2 C2I L2I', 'SYS / # / OBS TYPES'),
             _h('  2020    05    21    21    22   20.0000000     ' + ts, 'TIME OF FIRST OBS'),
             *extra, _h('', 'END OF HEADER')]
    return _write(tmp_path, lines + body, 'r3.rnx'), types


def test_rinex3_synthetic(tmp_path):
    body = ['> 2020 05 21 21 22 20.5000000  0  2      0.000000123456',
            'G01' + ''.join(_f(100.0 * i + 1.0) for i in range(14)),
            'C23' + _f(2.5e7, ' ', '8') + _f(1234.5, '1'),
            '> 2020 05 21 21 22 21.5000000  3  1', _h('new site', 'COMMENT'),
            '> 2020 05 21 21 22 22.5000000  0  1', 'C05' + _f(2.4e7)]
    scale = [_h('C   10   1 L2I', 'SYS / SCALE FACTOR')]
    path, types = _rinex3(tmp_path, body, scale, ts='BDT')
    hdr, (e0, e1) = read_obs(path)
    assert hdr.obs_types == {'G': types, 'C': ['C2I', 'L2I']} and hdr.time_system == 'BDT'
    # BDT = GPST - 14 s
    assert e0.t_gpst == rinex_obs._gpst(2020, 5, 21, 21, 22, 20.5, 'GPS') + 14.0
    assert e0.receiver_clock_offset == 0.000000123456 and e0.sats == ['G01', 'C23']
    assert e0.obs[types[13]][0] == 1301.0 and math.isnan(e0.obs[types[13]][1])
    assert e0.obs['C2I'][1] == 2.5e7 and e0.snr['C2I'][1] == 8
    assert e0.obs['L2I'][1] == 123.45 and e0.lli['L2I'][1] == 1               # / 10
    assert e1.sats == ['C05'] and e1.t_gpst - e0.t_gpst == 2.0


def test_rinex3_errors(tmp_path):
    path, _ = _rinex3(tmp_path, [], [_h('G    0  1 C1C', 'SYS / SCALE FACTOR')])
    with pytest.raises(ValueError, match='r3.rnx, line 6: bad SYS / SCALE FACTOR record'):
        read_obs(path)
    ep = '> 2020 05 21 21 22 20.5000000  0  2'
    path, _ = _rinex3(tmp_path, [ep, 'C23' + _f(2.5e7)])
    with pytest.raises(ValueError, match='r3.rnx, line 8: file ends inside the epoch of line 7'):
        read_obs(path)
    path, _ = _rinex3(tmp_path, [ep, 'C23' + _f(2.5e7), ep, 'C23', 'C24'])
    with pytest.raises(ValueError, match='line 9: epoch of line 7 declares 2 satellites'):
        read_obs(path)
    path, _ = _rinex3(tmp_path, [ep, 'C23' + _f(2.5e7), 'E11' + _f(2.5e7)])
    with pytest.raises(ValueError, match='line 9: satellite E11: system without'):
        read_obs(path)


def test_time_helper():
    assert rinex_obs._gpst(1980, 1, 6, 0, 0, 0.0, 'GPS') == 0.0
    assert rinex_obs._gpst(1980, 1, 13, 0, 0, 0.5, 'GAL') == WEEK + 0.5
    # GLO epochs are UTC: GPST - UTC = 18 s in 2020
    utc = rinex_obs._gpst(2020, 5, 21, 0, 0, 0.0, 'GPS')
    assert rinex_obs._gpst(2020, 5, 21, 0, 0, 0.0, 'GLO') == utc + 18.0
    # a 30 s step late in a day keeps its exact float spacing
    assert rinex_obs._gpst(2005, 4, 2, 23, 59, 30.0, 'GPS') == 796435200.0 + DAY - 30.0
