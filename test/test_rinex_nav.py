"""RINEX navigation files: real RINEX 2 and 3 files, values read back as the text gives them."""

from gnss_ins_fusion.core.gnss import gnss_time
from gnss_ins_fusion.core.gnss.rinex_nav import read_nav
import pytest


def test_rinex2_gps_file(shared_data):
    nav = read_nav(shared_data / 'rinex' / '07590920.05n')
    assert nav.version == 2.1 and nav.leap_seconds == 13.0
    assert nav.iono['GPSA'] == [1.1180e-08, 1.4900e-08, -5.9600e-08, -5.9600e-08]
    assert nav.iono['GPSB'] == [8.8060e+04, 1.6380e+04, -1.9660e+05, -1.3110e+05]
    assert sum(len(v) for v in nav.ephemerides.values()) == 162
    # the first record: ' 1 05  4  2  2  0  0.0 3.966595977540D-04 1.705302565820D-12 ...'
    e = nav.ephemerides['G01'][0]
    assert e.toc == gnss_time.gpst_from_calendar(2005, 4, 2, 2, 0, 0.0)
    assert e.af0 == 3.966595977540e-04 and e.af1 == 1.705302565820e-12
    assert e.iode == 140.0 and e.crs == -5.218750000000e+01 and e.m0 == 2.871534990340
    assert e.sqrt_a == 5.153636478420e+03 and e.e == 5.957618006510e-03
    # Toe 525600 s of GPS week 1316 (Saturday 02:00), TGD -3.26 ns, health 0
    assert e.toe_sow == 525600.0 and e.week == 1316
    assert e.toe == 1316 * 604800.0 + 525600.0 == e.toc
    assert e.tgd == -3.259629011150e-09 and e.health == 0 and e.accuracy == 1.0
    assert e.t_transmit == 1316 * 604800.0 + 519576.0


def test_rinex3_mixed_file(shared_data):
    nav = read_nav(shared_data / 'rinex3' / 'BRDM00DLR_S_20230730000_01D_MN.rnx')
    assert nav.version == 3.04
    counts = {s: sum(len(v) for k, v in nav.ephemerides.items() if k[0] == s) for s in 'GECJ'}
    assert counts == {'G': 6, 'E': 6, 'C': 6, 'J': 6}
    # state-vector systems are skipped and counted, not silently dropped
    assert nav.skipped == {'R': 7, 'S': 6, 'I': 6}
    assert nav.iono['GAL'] == [1.3875e+02, 1.2891e-01, 1.8494e-02]
    assert nav.iono['BDSA'][0] == 3.3528e-08
    g = nav.ephemerides['G01'][0]
    # 'G01 2023 03 14 00 00 00 2.030883915722e-04-3.865352482535e-12 0.0', Toe 172800 week 2253
    assert g.af0 == 2.030883915722e-04 and g.sqrt_a == 5.153655818939e+03
    assert g.toe == 2253 * 604800.0 + 172800.0 == g.toc
    # BeiDou: Toc and Toe are BDT (GPST - 14 s) with the BDT week count (+1356 GPS weeks)
    c = nav.ephemerides['C01'][0]
    assert c.week == 897
    assert c.toe == (897 + 1356) * 604800.0 + 172800.0 + 14.0 == c.toc
    assert c.tgd == -5.4e-09 and c.tgd2 == -9.7e-09
    # Galileo: data sources 516 = I/NAV E5b (bit 2) with the clock for E5b/E1 (bit 9); the
    # BGD(E1, E5b) an E1 user needs is the fourth field of orbit line 6, SISA 3.12 m
    e = nav.ephemerides['E01'][0]
    assert e.data_sources == 516 and e.accuracy == 3.12
    assert e.tgd == 2.328306436539e-10 and e.t_transmit == 2253 * 604800.0 + 173464.0


def test_rinex305_file_with_five_line_glonass_records(shared_data):
    """RINEX 3.05 GLONASS records have one more line; reading must stay in step."""
    nav = read_nav(shared_data / 'rinex3' / 'BRDC00WRD_S_20230730000_01D_MN.rnx')
    assert nav.version == 3.05 and nav.skipped == {'R': 6}
    counts = {s: sum(len(v) for k, v in nav.ephemerides.items() if k[0] == s) for s in 'GECJ'}
    assert counts == {'G': 4, 'E': 38, 'C': 4, 'J': 4}
    for ephs in nav.ephemerides.values():
        for e in ephs:
            assert 5000.0 < e.sqrt_a < 6600.0 and 0.0 <= e.e < 0.1


def test_broken_files_are_clear_errors(shared_data, tmp_path):
    with pytest.raises(ValueError, match='not a GPS/mixed navigation file'):
        read_nav(shared_data / 'rinex' / '07590920.05o')
    text = (shared_data / 'rinex' / '07590920.05n').read_text().splitlines()
    cut = tmp_path / 'cut.05n'
    cut.write_text('\n'.join(text[:-3]) + '\n')
    with pytest.raises(ValueError, match=r'cut.05n:\d+: record of G\d\d truncated'):
        read_nav(cut)
    bad = tmp_path / 'bad.05n'
    lines = list(text)
    k = next(i for i, line in enumerate(lines) if 'END OF HEADER' in line) + 2
    lines[k] = lines[k][:10] + 'x.xxxxxxxxxxxxD+02' + lines[k][28:]
    bad.write_text('\n'.join(lines) + '\n')
    with pytest.raises(ValueError, match=rf'bad.05n:{k + 1}: not a number'):
        read_nav(bad)
    empty = tmp_path / 'empty.rnx'
    empty.write_text('')
    with pytest.raises(ValueError, match='empty file'):
        read_nav(empty)
    other = tmp_path / 'other.txt'
    other.write_text('hello\nworld\n')
    with pytest.raises(ValueError, match='not a RINEX file'):
        read_nav(other)
