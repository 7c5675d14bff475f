"""
Fuzz tests of the GSDC readers on synthetic files (hypothesis, seeded).

device_gnss.csv and ground_truth.csv written here: intact, they read as written; mutated, a
result that passes the reader's checks or a ValueError/OSError naming the file.
"""

from fuzz_helpers import check_gsdc, fuzz_once, fuzz_settings, GSDC_COLUMNS, OPS, TEXT_OPS
from gnss_ins_fusion.core.gnss import gsdc
from hypothesis import given, strategies as st
import numpy as np


# ---------------------------------------------------------------- synthetic GSDC files

_SIGNALS = {'1': ['GPS_L1', 'GPS_L5'], '3': ['GLO_G1'], '4': ['QZS_J1'], '5': ['BDS_B1I'],
            '6': ['GAL_E1', 'GAL_E5A'], '9': ['UNKNOWN']}
_NUM = st.floats(-3e7, 3e7).map(repr)


@st.composite
def synthetic_gsdc(draw):
    """(device_gnss.csv text, expected [(utc_ms, t_rx, sats, pr)])."""
    rows, expected = [], []
    utc0 = draw(st.integers(1_600_000_000_000, 1_700_000_000_000))
    full_bias = -draw(st.integers(10 ** 18, 2 * 10 ** 18))
    for e in range(draw(st.integers(1, 3))):
        utc, time_nanos = utc0 + 1000 * e, draw(st.integers(0, 10 ** 13))
        bias = draw(st.floats(-1.0, 1.0))
        sats, prs, t_rx = [], [], None
        for _ in range(draw(st.integers(1, 6))):
            ctype = draw(st.sampled_from(sorted(_SIGNALS)))
            signal = draw(st.sampled_from(_SIGNALS[ctype]))
            svid = draw(st.integers(193, 199) if ctype == '4' else st.integers(1, 36))
            has_state = draw(st.booleans())
            pr = draw(st.floats(1.9e7, 3e7))
            values = {'MessageType': 'Raw', 'utcTimeMillis': str(utc),
                      'TimeNanos': str(time_nanos), 'FullBiasNanos': str(full_bias),
                      'BiasNanos': repr(bias), 'Svid': str(svid), 'ConstellationType': ctype,
                      'SignalType': signal, 'RawPseudorangeMeters': repr(pr)}
            for col in GSDC_COLUMNS:
                values.setdefault(col, draw(_NUM))
            if not has_state:
                values['SvPositionXEcefMeters'] = ''
            rows.append(','.join(values[c] for c in GSDC_COLUMNS))
            system = gsdc.CONSTELLATION.get(ctype)
            if system and signal in gsdc.REFERENCE_SIGNALS and has_state:
                if t_rx is None:
                    t_rx = (time_nanos - full_bias) * 1e-9 - bias * 1e-9
                sats.append(f'{system}{svid - 192 if system == "J" else svid:02d}')
                prs.append(pr)
        if sats:
            expected.append((utc, t_rx, sats, prs))
    text = ','.join(GSDC_COLUMNS) + '\n' + '\n'.join(rows) + '\n'
    return text.encode('ascii'), expected


@given(case=synthetic_gsdc())
@fuzz_settings(100)
def test_synthetic_gsdc_reads_as_written(fuzz_dir, case):
    data, expected = case
    path = fuzz_dir / 'device_gnss.csv'
    path.write_bytes(data)
    epochs = gsdc.read_device_gnss(path)
    check_gsdc(epochs)
    assert [(e.utc_ms, e.t_rx, e.sats, list(e.pr)) for e in epochs] == expected


@given(case=synthetic_gsdc(), ops=OPS)
@fuzz_settings(150)
def test_synthetic_gsdc_mutated(fuzz_dir, case, ops):
    fuzz_once('gsdc', case[0], ops, fuzz_dir / 'device_gnss_mutated.csv')


@st.composite
def synthetic_truth(draw):
    n = draw(st.integers(1, 8))
    t0 = draw(st.integers(1_600_000_000_000, 1_700_000_000_000))
    lat = draw(st.lists(st.floats(-90, 90), min_size=n, max_size=n))
    lon = draw(st.lists(st.floats(-180, 180), min_size=n, max_size=n))
    alt = draw(st.lists(st.floats(-500, 9000), min_size=n, max_size=n))
    lines = ['MessageType,Provider,LatitudeDegrees,LongitudeDegrees,AltitudeMeters,'
             'UnixTimeMillis']
    lines += [f'Fix,GT,{a!r},{b!r},{c!r},{t0 + 1000 * k}'
              for k, (a, b, c) in enumerate(zip(lat, lon, alt))]
    return ('\n'.join(lines) + '\n').encode('ascii'), t0, lat, lon, alt


@given(case=synthetic_truth(), ops=st.lists(TEXT_OPS, max_size=3))
@fuzz_settings(120)
def test_synthetic_ground_truth(fuzz_dir, case, ops):
    """Intact (no mutation): read as written; mutated: a result or a clean refusal."""
    data, t0, lat, lon, alt = case
    truth = fuzz_once('truth', data, ops, fuzz_dir / 'ground_truth.csv')
    if not ops:
        assert list(truth['utc_ms']) == [t0 + 1000 * k for k in range(len(lat))]
        np.testing.assert_array_equal(truth['lat'], np.radians(lat))
        np.testing.assert_array_equal(truth['lon'], np.radians(lon))
        np.testing.assert_array_equal(truth['h'], alt)
