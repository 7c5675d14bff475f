"""Property-based fuzz tests of the input readers (hypothesis, seeded: ``derandomize=True``).

* the observation table (`gnss.obs_table.decode`/`encode`,
  `obs_cloud.obs_table_from_pointcloud2`): valid tables round-trip bit for bit; mutated
  layouts and data are decoded or refused with a ValueError (a reason), exactly as the
  decoder's documented rules say;
* `GnssRaw.from_table` on decoded tables with any float values in the rows;
* the RINEX observation and navigation readers and the GSDC reader, on slices of the real
  files of ../shared/data and on synthetic files, intact (they parse to what was written) and
  mutated (truncated, lines deleted/duplicated/swapped, characters replaced, garbage lines, no
  header body, non-UTF-8 bytes, CRLF): a result with numbers where the format guarantees
  them, or a ValueError/OSError naming the file, never another exception.
"""

import dataclasses
import functools
import math
import random
import re
import types

import numpy as np
import pytest
from hypothesis import HealthCheck, event, given, settings, strategies as st

from conftest import SHARED_DATA
from gnss_ins_fusion.msgs import obs_cloud
from gnss_ins_fusion.core.nav import earth
from gnss_ins_fusion.core.aiding.gnss import antenna_lla
from gnss_ins_fusion.core.aiding.gnss_raw import GnssRaw, RawSettings
from gnss_ins_fusion.core.nav.attitude import euler_to_quat
from gnss_ins_fusion.core.gnss import gnss_time, gsdc, obs_table, rinex_nav, rinex_obs
from gnss_ins_fusion.core.gnss.ephemeris import C_LIGHT, MAX_AGE, EphemerisStore
from gnss_ins_fusion.core.nav.state import NavState, StateIndex
from gnss_ins_fusion.core.nav.units import deg


def _settings(n, shared=False):
    """Seeded, no deadline, no example database (the same examples every run)."""
    checks = [HealthCheck.too_slow, HealthCheck.data_too_large]
    if shared:      # the shared_data fixture only returns a constant path
        checks.append(HealthCheck.function_scoped_fixture)
    return settings(max_examples=n, derandomize=True, deadline=None, database=None,
                    suppress_health_check=checks)


@pytest.fixture(scope='module')
def fuzz_dir(tmp_path_factory):
    """A directory for the files one example writes (each example overwrites its file)."""
    return tmp_path_factory.mktemp('fuzz')


def _bits_equal(a, b):
    """Tables equal byte for byte (NaN payloads included)."""
    assert a.dtype == obs_table.DTYPE and b.dtype == obs_table.DTYPE and len(a) == len(b)
    for name in obs_table.DTYPE.names:
        np.testing.assert_array_equal(a[name], b[name], err_msg=name)     # NaN == NaN here
    assert a.tobytes() == b.tobytes()


# ================================================================ observation table

_F8 = st.floats(width=64)             # NaN and +-Inf included
_F4 = st.floats(width=32)
_INT_RANGE = {'u1': (0, 255), 'u2': (0, 65535)}


@st.composite
def tables(draw, max_rows=6):
    """A valid table: any values, the schema version this decoder reads."""
    n = draw(st.integers(0, max_rows))
    t = obs_table.empty(n)
    for name in obs_table.DTYPE.names:
        dt = obs_table.DTYPE[name]
        if name == 'schema_version':
            continue
        if dt.kind == 'f':
            t[name] = draw(st.lists(_F4 if dt.itemsize == 4 else _F8, min_size=n, max_size=n))
        else:
            lo, hi = _INT_RANGE[dt.str[1:]]
            t[name] = draw(st.lists(st.integers(lo, hi), min_size=n, max_size=n))
    return t


def _container(data, kind):
    """The data bytes as the message libraries give them (rclpy array, rosbags ndarray...)."""
    import array
    return {'bytes': bytes(data), 'bytearray': bytearray(data),
            'array': array.array('B', data), 'ndarray': np.frombuffer(data, np.uint8).copy(),
            'list': list(data)}[kind]


_CONTAINERS = st.sampled_from(['bytes', 'bytearray', 'array', 'ndarray', 'list'])


def _msg(fields, step, data, width, height=1, is_bigendian=False):
    """A PointCloud2-like object (`obs_table_from_pointcloud2` reads only attributes)."""
    return types.SimpleNamespace(
        fields=[types.SimpleNamespace(name=n, offset=o, datatype=d, count=c)
                for n, o, d, c in fields],
        point_step=step, data=data, width=width, height=height, is_bigendian=is_bigendian,
        header=types.SimpleNamespace(stamp=types.SimpleNamespace(sec=1, nanosec=0),
                                     frame_id='gnss'))


@given(table=tables(), kind=_CONTAINERS)
@_settings(200)
def test_obs_table_round_trip(table, kind):
    fields, step, data, width = obs_table.encode(table)
    assert step == obs_table.DTYPE.itemsize and width == len(table)
    assert len(data) == width * step
    _bits_equal(obs_table.decode(fields, step, _container(data, kind), width), table)
    back, why = obs_cloud.obs_table_from_pointcloud2(_msg(fields, step, _container(data, kind), width))
    assert why == ''
    _bits_equal(back, table)


_OPTIONAL = [n for n in obs_table.DTYPE.names if n not in obs_table.REQUIRED]
_NARROWER_INTS = {'u1': ['u1', 'i1'], 'u2': ['u1', 'i1', 'u2', 'i2']}


@st.composite
def layouts(draw):
    """A foreign but valid layout: any subset of the optional fields, any order, narrower
    integer types, unknown fields, gaps and padding; (name, numpy type) in point order."""
    names = list(obs_table.REQUIRED) + draw(st.lists(st.sampled_from(_OPTIONAL), unique=True))
    out = []
    for name in names:
        want = obs_table.DTYPE[name]
        if want.kind == 'f':
            out.append((name, want.newbyteorder('=').str))
        else:
            out.append((name, draw(st.sampled_from(_NARROWER_INTS[want.str[1:]]))))
    n_extra = draw(st.integers(0, 3))
    out += [(f'extra_{k}', draw(st.sampled_from(['u1', 'i4', 'f4', 'f8'])))
            for k in range(n_extra)]
    return draw(st.permutations(out))


def _layout_dtype(layout, gaps, pad):
    names, formats, offsets, off = [], [], [], 0
    for (name, fmt), gap in zip(layout, gaps):
        off += gap
        names.append(name)
        formats.append(np.dtype(fmt).newbyteorder('<'))
        offsets.append(off)
        off += np.dtype(fmt).itemsize
    return np.dtype({'names': names, 'formats': formats, 'offsets': offsets,
                     'itemsize': off + pad})


def _pointfield(dtype):
    return [(name, dtype.fields[name][1],
             obs_table.POINTFIELD_TYPES[dtype[name].newbyteorder('=')], 1)
            for name in dtype.names]


@given(table=tables(), layout=layouts(), data=st.data())
@_settings(150)
def test_obs_table_foreign_layouts_decode(table, layout, data):
    """Fields are found by name: any order, unknown fields, narrower integers, padding; an
    absent optional field is NaN (0 for integers, the schema version 1)."""
    gaps = data.draw(st.lists(st.integers(0, 3), min_size=len(layout), max_size=len(layout)))
    dtype = _layout_dtype(layout, gaps, data.draw(st.integers(0, 8)))
    raw = np.zeros(len(table), dtype=dtype)
    for name in dtype.names:
        if name in obs_table.DTYPE.names:
            raw[name] = table[name]                       # integers wrap as numpy casts
    expected = obs_table.empty(len(table))
    for name in dtype.names:
        if name in obs_table.DTYPE.names:
            expected[name] = raw[name]
    got = obs_table.decode(_pointfield(dtype), dtype.itemsize, raw.tobytes(), len(table))
    _bits_equal(got, expected)


def _contract(fields, step, data, width, height, bigendian):
    """What `obs_table.decode` documents: False when the table must be refused (big-endian,
    a bad point step or data size, a missing required field, a field of a wrong type or
    count, beyond the point, or a newer schema version), else True."""
    n = width * height
    if bigendian or (step <= 0 and n) or len(data) != n * step:
        return False
    got = {name: (off, dt, cnt) for name, off, dt, cnt in fields}
    if any(f not in got for f in obs_table.REQUIRED):
        return False
    for name, (off, dt, cnt) in got.items():
        if name not in obs_table.DTYPE.names:
            continue
        want, have = obs_table.DTYPE[name], obs_table._NUMPY_OF.get(dt)
        if have is None or cnt != 1:
            return False
        if want.kind == 'f' and have != want.newbyteorder('='):
            return False
        if want.kind in 'iu' and (have.kind not in 'iu' or have.itemsize > want.itemsize):
            return False
        if off < 0 or off + have.itemsize > step:
            return False
    if 'schema_version' in got:
        off = got['schema_version'][0]            # a one-byte field: any byte above 1 is
        raw = bytes(data)                         # newer (an int8 -1 reads as 255)
        if any(raw[off + k * step] > obs_table.SCHEMA_VERSION for k in range(n)):
            return False
    return True


_MUTATIONS = st.one_of(
    st.tuples(st.just('drop'), st.integers(0, 99)),
    st.tuples(st.just('datatype'), st.integers(0, 99), st.integers(0, 10)),
    st.tuples(st.just('count'), st.integers(0, 99), st.integers(0, 3)),
    st.tuples(st.just('offset'), st.integers(0, 99),
              st.integers(-8, 200) | st.sampled_from([2 ** 31, 2 ** 40])),
    st.tuples(st.just('duplicate'), st.integers(0, 99)),
    st.tuples(st.just('truncate'), st.integers(1, 64)),
    st.tuples(st.just('extend'), st.binary(min_size=1, max_size=64)),
    st.tuples(st.just('zero_points'),),
    st.tuples(st.just('width'), st.integers(0, 12)),
    st.tuples(st.just('height'), st.integers(0, 4)),
    st.tuples(st.just('point_step'), st.integers(-4, 200)),
    st.tuples(st.just('bigendian'),),
    st.tuples(st.just('random_data'), st.randoms(use_true_random=False)),
    st.tuples(st.just('schema'), st.integers(0, 255)),
    st.tuples(st.just('random_bytes'), st.binary(max_size=300)),
)


def _mutate_table(fields, step, data, width, height, ops):
    fields, data, bigendian = list(fields), bytearray(data), False
    for op in ops:
        kind = op[0]
        k = op[1] % len(fields) if fields and len(op) > 1 and isinstance(op[1], int) else None
        if kind == 'drop' and fields:
            del fields[k]
        elif kind in ('datatype', 'count', 'offset') and fields:
            name, off, dt, cnt = fields[k]
            pos = {'offset': 1, 'datatype': 2, 'count': 3}[kind]
            new = [name, off, dt, cnt]
            new[pos] = op[2]
            fields[k] = tuple(new)
        elif kind == 'duplicate' and fields:
            fields.append(fields[k])
        elif kind == 'truncate':
            del data[-op[1]:]
        elif kind == 'extend':
            data += op[1]
        elif kind == 'zero_points':
            width, data = 0, bytearray()
        elif kind == 'width':
            width = op[1]
        elif kind == 'height':
            height = op[1]
        elif kind == 'point_step':
            step = op[1]
        elif kind == 'bigendian':
            bigendian = True
        elif kind == 'random_data':
            data = bytearray(op[1].getrandbits(8) for _ in range(len(data)))
        elif kind == 'schema':
            off = next((f[1] for f in fields if f[0] == 'schema_version'), None)
            if off is not None and 0 <= off and step > 0:
                for j in range(off, len(data), step):
                    data[j] = op[1]
        elif kind == 'random_bytes':
            data = bytearray(op[1])
    return fields, step, bytes(data), width, height, bigendian


@given(table=tables(), ops=st.lists(_MUTATIONS, min_size=1, max_size=4), kind=_CONTAINERS)
@_settings(300)
def test_obs_table_mutations_decode_or_refuse_with_a_reason(table, ops, kind):
    fields, step, data, width = obs_table.encode(table)
    fields, step, data, width, height, big = _mutate_table(fields, step, data, width, 1, ops)
    try:
        got = obs_table.decode(fields, step, _container(data, kind), width, height, big)
        event('decoded')
    except ValueError as exc:
        assert str(exc).startswith('observation table: ') and len(str(exc)) > 20
        event('refused: ' + re.sub(r'[\d\[\]\' ,]+', ' ', str(exc)[19:]).split(' is ')[0][:30])
        got = None
    names = [f[0] for f in fields]
    if len(set(names)) == len(names):       # (a repeated name: which one counts is unsaid)
        assert (got is not None) == _contract(fields, step, data, width, height, big)
    if got is not None:
        assert got.dtype == obs_table.DTYPE and len(got) == width * height
        assert np.all(got['schema_version'] <= obs_table.SCHEMA_VERSION)
        if fields == list(obs_table.encode(table)[0]) and step == obs_table.DTYPE.itemsize:
            assert got.tobytes() == data                   # the standard layout: the bytes
    # the message wrapper: (table, '') or (None, the same non-empty reason)
    back, why = obs_cloud.obs_table_from_pointcloud2(
        _msg(fields, step, _container(data, kind), width, height, big))
    if got is None:
        assert back is None and why.startswith('observation table: ')
    else:
        assert why == ''
        _bits_equal(back, got)


# ================================================================ GnssRaw.from_table

_SYSTEMS = 'GEC'
_RAW = RawSettings(systems=_SYSTEMS, elevation_mask_deg=-90.0)
_ODD = [math.nan, math.inf, -math.inf, 1e300, -1e300, 0.0, -0.0, -2.2e7, 5e-324,
        1.7976931348623157e308, 604800.0, -1.0]
_ODD_VALUES = st.one_of(st.sampled_from(_ODD), st.floats(), st.floats(-1e8, 1e8))
_ROW_FLOATS = ['pseudorange', 'pseudorange_sigma', 'pseudorange_rate',
               'pseudorange_rate_sigma', 'carrier_phase', 'cn0', 'lock_time', 'sat_x',
               'sat_y', 'sat_z', 'sat_vx', 'sat_vy', 'sat_vz', 'sat_clock_bias',
               'sat_clock_drift', 'iono_delay', 'tropo_delay']
_WEEK, _TOW = 2150, 300000.0


def _nav():
    nav = NavState(t=10.0, lat=deg(47.4), lon=deg(8.55), h=420.0,
                   vel_ned=np.array([12.0, -5.0, 0.7]),
                   quat_nb=euler_to_quat(deg(6.0), deg(-9.0), deg(130.0)),
                   lever_arm=np.array([1.2, -0.4, -0.9]), clock_bias=3.0e5, clock_drift=40.0,
                   isb=np.array([12.0, -7.0]))
    nav.omega_ib_b = np.array([0.01, -0.02, 0.03])
    return nav


@functools.lru_cache(maxsize=None)
def _plausible_table(n=9):
    """``n`` satellites (GPS, Galileo, BeiDou) above the antenna of `_nav`, with states,
    pseudoranges near the truth and no delays (the models give them)."""
    nav = _nav()
    rng = np.random.default_rng(7)
    r_a = earth.lla_to_ecef(*antenna_lla(nav, nav.lever_arm))
    up = r_a / np.linalg.norm(r_a)
    t = obs_table.empty(n)
    for k in range(n):
        d = rng.normal(size=3)
        d = d / np.linalg.norm(d) + 1.5 * up
        p = r_a + 2.2e7 * d / np.linalg.norm(d)
        t['constellation'][k] = ord(_SYSTEMS[k % 3])
        t['svid'][k] = k + 1
        t['band'][k], t['attribute'][k] = 1, ord('C')
        t['sat_x'][k], t['sat_y'][k], t['sat_z'][k] = p
        t['sat_vx'][k], t['sat_vy'][k], t['sat_vz'][k] = rng.normal(scale=2500.0, size=3)
        t['sat_clock_bias'][k], t['sat_clock_drift'][k] = 30.0 * k, 0.01 * k
        t['pseudorange'][k] = np.linalg.norm(p - r_a) + nav.clock_bias + rng.normal()
        t['pseudorange_rate'][k] = rng.normal(scale=500.0)
        t['cn0'][k] = 40.0
    t['gps_week'], t['gps_tow'] = _WEEK, _TOW
    return t


_CORRUPTIONS = st.lists(st.tuples(st.integers(0, 8), st.sampled_from(_ROW_FLOATS),
                                  _ODD_VALUES), max_size=14)


@st.composite
def odd_tables(draw, states=True):
    """The plausible table (with or without satellite states) with rows corrupted by odd
    values, some rows flagged, some of other systems; and the corrupted row indices."""
    t = _plausible_table().copy()
    if not states:
        for name in obs_table._SAT_FIELDS:
            t[name] = np.nan
    touched = set()
    with np.errstate(all='ignore'):                   # 1e300 -> float32 cn0 is Inf
        for k, name, value in draw(_CORRUPTIONS):
            t[name][k] = value
            touched.add(k)
    for k in draw(st.lists(st.integers(0, 8), max_size=3)):
        t['integrity_flags'][k] = draw(st.sampled_from([1, 3, 2, 255]))
        touched.add(k)
    for k in draw(st.lists(st.integers(0, 8), max_size=2)):
        t['constellation'][k] = draw(st.sampled_from([ord('R'), ord('S'), 0, 255]))
        touched.add(k)
    if draw(st.booleans()):
        t['gps_tow'] = draw(st.sampled_from([math.nan, math.inf, -math.inf, 0.0, 604799.9]))
    # through the decoder, as the node receives it
    fields, step, data, width = obs_table.encode(t)
    return obs_table.decode(fields, step, data, width), touched


def _usable(table):
    """Rows `GnssRaw.check` counts (finite positive pseudorange, not excluded, finite satellite
    position and clock), from the table itself."""
    pr = table['pseudorange']
    pos = np.column_stack([table['sat_x'], table['sat_y'], table['sat_z']])
    with np.errstate(invalid='ignore'):
        ok = np.isfinite(pr) & (pr > 0) & ~(table['integrity_flags'] & 1).astype(bool)
    return ok & np.isfinite(pos).all(axis=1) & np.isfinite(table['sat_clock_bias'])


def _raw_properties(table, touched, meas):
    ids = obs_table.sat_ids(table)
    mine = [k for k, s in enumerate(ids) if s[0] in _SYSTEMS]
    assert meas.sats == [ids[k] for k in mine]
    t_rx = _WEEK * 604800.0 + float(table['gps_tow'][0])
    usable = _usable(table)
    why = meas.check()
    event(f'check: {why or "ok"}')
    assert why == ('' if math.isfinite(t_rx) and usable[mine].any() else
                   'non-finite time' if not math.isfinite(t_rx) else
                   'no satellite with a usable pseudorange and position')
    if why or not 0.0 <= table['gps_tow'][0] < 604800.0:
        return            # the engine stops at check(); out-of-week times: see below
    nav, idx = _nav(), StateIndex.build(lever_arm=True, clock=True, n_isb=2)
    with np.errstate(all='ignore'):                    # 1e300 values overflow, as expected
        lin = meas.linearize(nav, idx)
    z, H, R = lin.z, lin.H, lin.R
    event(f'model: {len(lin.used)} of {len(meas.sats)} rows used')
    meas = lin                                          # used, used_rate of that model
    assert z.shape == (len(meas.used) + len(meas.used_rate),) and H.shape == (len(z), idx.dim)
    assert R.shape == (len(z), len(z))
    if len(set(ids)) == len(ids):
        rate_ok = np.isfinite(table['pseudorange_rate'])
        good = {ids[k] for k in mine if usable[k]}
        # non-finite, non-positive, excluded rows and rows without a state are never used
        assert set(meas.used) <= good and set(meas.used_rate) <= set(meas.used)
        assert set(meas.used_rate) <= {ids[k] for k in mine if rate_ok[k]}
        # the untouched rows are all used, with finite rows
        clean = [ids[k] for k in mine if k not in touched]
        assert set(clean) <= set(meas.used)
        rows = [j for j, s in enumerate(meas.used) if s in clean]
        assert np.isfinite(z[rows]).all() and np.isfinite(H[rows]).all()


@given(case=odd_tables())
@_settings(200)
def test_gnss_raw_from_table_with_odd_values(case):
    """Tables that carry satellite states (no ephemeris store, no Klobuchar)."""
    table, touched = case
    meas = GnssRaw.from_table(10.0, table, None, None, settings=_RAW,
                              lever_arm=np.array([1.2, -0.4, -0.9]))
    _raw_properties(table, touched, meas)


def _store():
    """GPS/Galileo/BeiDou ephemerides of the satellites of `_plausible_table`, Toe at its
    epoch (rough orbits: only the reading path matters here)."""
    toe = _WEEK * 604800.0 + _TOW
    ephs = {}
    for k in range(9):
        sat = f'{_SYSTEMS[k % 3]}{k + 1:02d}'
        ephs[sat] = [rinex_nav.KeplerEphemeris(
            sat=sat, toc=toe, af0=1e-5 * k, af1=1e-12, af2=0.0, iode=1.0, crs=10.0,
            delta_n=4e-9, m0=0.7 * k, cuc=1e-6, e=0.01, cus=1e-6,
            sqrt_a=5153.7 if k % 3 != 2 else 6493.0, toe=toe, toe_sow=_TOW, cic=1e-7,
            omega0=0.8 * k, cis=1e-7, i0=0.95, crc=200.0, omega=0.5, omega_dot=-8e-9,
            idot=1e-10, week=_WEEK, accuracy=2.0, health=0, tgd=1e-9, tgd2=math.nan,
            t_transmit=toe - 30.0)]
    return EphemerisStore(types.SimpleNamespace(ephemerides=ephs))


@given(case=odd_tables(states=False))
@_settings(150)
def test_gnss_raw_from_table_with_an_ephemeris_store(case):
    """Tables without satellite states: the store gives them at transmit time."""
    table, touched = case
    store = _store()
    klob = ([1.1e-8, 1.5e-8, -6e-8, -6e-8], [8.8e4, 1.6e4, -2e5, -1.3e5])
    meas = GnssRaw.from_table(10.0, table, store, klob, settings=_RAW)
    # the rows whose state the store gave (finite pseudorange, transmit time in the store's
    # validity) now carry one; the table's NaN stays for the others
    pos, toe = meas.sat_pos, _WEEK * 604800.0 + _TOW
    for j, sat in enumerate(meas.sats):
        k = obs_table.sat_ids(table).index(sat)
        pr = float(table['pseudorange'][k])
        t_sv = gnss_time.gpst_from_week_tow(_WEEK, float(table['gps_tow'][0])) - pr / C_LIGHT
        own = np.array([table[f'sat_{a}'][k] for a in 'xyz'])
        if np.isfinite(own).all() and math.isfinite(table['sat_clock_bias'][k]):
            np.testing.assert_array_equal(pos[j], own)          # the table's own state
        elif math.isfinite(pr) and abs(t_sv - toe) <= MAX_AGE[sat[0]]:
            assert np.isfinite(pos[j]).all() and np.linalg.norm(pos[j]) > 2e7
        elif not math.isnan(t_sv):
            np.testing.assert_array_equal(pos[j], own)          # none: as the table has it
    filled = table.copy()
    for j, sat in enumerate(meas.sats):
        k = obs_table.sat_ids(table).index(sat)
        filled['sat_x'][k], filled['sat_y'][k], filled['sat_z'][k] = pos[j]
        filled['sat_clock_bias'][k] = meas.sat_clock[j]
    _raw_properties(filled, touched, meas)


# Rows no receiver can produce are left out and counted (`GnssRaw._screen_rows`, found by
# the properties above: they used to reach the filter as they were).

@pytest.mark.parametrize('column, bad', [('pseudorange', 1e300), ('sat_clock_bias', 1e300),
                                         ('pseudorange_sigma', 1e300), ('iono_delay', 1e300),
                                         ('cn0', np.inf), ('pseudorange', -2e7)])
def test_gnss_raw_drops_absurd_rows(column, bad):
    t = _plausible_table().copy()
    t[column][0] = bad
    meas = GnssRaw.from_table(10.0, t, None, None, settings=_RAW)
    lin = meas.linearize(_nav(), StateIndex.build(clock=True, n_isb=2))
    z, R = lin.z, lin.R
    assert 'G01' not in lin.used and np.isfinite(z).all() and abs(z).max() < 1e7
    assert np.isfinite(R).all() and sum(meas.dropped.values()) == 1


def test_gnss_raw_rate_row_needs_the_satellite_velocity():
    t = _plausible_table().copy()
    t['sat_vx'][0] = t['sat_vy'][0] = t['sat_vz'][0] = np.nan
    meas = GnssRaw.from_table(10.0, t, None, None, settings=_RAW)
    lin = meas.linearize(_nav(), StateIndex.build(clock=True, n_isb=2))
    assert 'G01' not in lin.used_rate and 'G01' in lin.used
    assert meas.dropped == {'satellite velocity': 1}


@pytest.mark.parametrize('tow', [1e300, 3e11, -1.0, 604800.0])
def test_gnss_raw_time_far_outside_the_week(tow):
    t = _plausible_table().copy()
    t['gps_tow'] = tow
    meas = GnssRaw.from_table(10.0, t, None, None, settings=_RAW)
    assert meas.check() == 'non-finite time'


# ================================================================ text-file mutations

def _h(body, label):
    """One header line: body in columns 1-60, label in 61-80."""
    return body.ljust(60)[:60] + label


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
                     ' ' * 28 + '4  1\n' + _h('     x    C1    L1', '# / TYPES OF OBSERV'),
                     ' ' * 28 + '4  1\n' + _h('     3    C1    L1', '# / TYPES OF OBSERV'),
                     '> 2020 05 21 21 22 20.0000000  4  1\n'
                     + _h('G  xx C1C', 'SYS / # / OBS TYPES'),
                     '> 2020 05 21 21 22 20.0000000  4  1\n'
                     + _h('       C1C', 'SYS / # / OBS TYPES'),
                     _h('       C1C L1C', 'SYS / # / OBS TYPES')]))
_IDX = st.integers(0, 2 ** 16)
_TEXT_OPS = st.one_of(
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
_OPS = st.lists(_TEXT_OPS, min_size=1, max_size=4)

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
_GRID_OPS = st.lists(st.sampled_from([True, True, False]).flatmap(
    lambda grid: _GRID_OP if grid else _TEXT_OPS), min_size=1, max_size=4)


def _mutate_text(data, ops, grids=()):
    """Apply the mutations (one of `_TEXT_OPS` each, or 'grid': one field of ``grids``) to
    the bytes of a text file."""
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
    """The reader's result, or None after a clean refusal: a ValueError or OSError with a
    message that names the file (never a UnicodeError, which is a ValueError too)."""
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


def _check_obs(result):
    """A RINEX observation result: numbers where the format has them (epoch time; header
    position, antenna offset and interval when given); observations NaN when blank, never
    Inf; consistent shapes."""
    header, epochs = result
    assert isinstance(header, rinex_obs.ObsHeader)
    assert 2.0 <= header.version <= 3.05 and header.systems in 'GRECJSIM'
    assert header.approx_position_ecef is None or (header.approx_position_ecef.shape == (3,)
                                                   and _finite(header.approx_position_ecef))
    assert header.antenna_delta_hen.shape == (3,) and _finite(header.antenna_delta_hen)
    assert header.interval is None or math.isfinite(header.interval)
    assert header.time_system in rinex_obs._TS_OFFSET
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


def _check_nav(nav):
    """A RINEX navigation result: every ephemeris number finite (D19.12 fields; blank is 0),
    but the tgd2 of GPS/QZSS (NaN: none); finite ionosphere coefficients."""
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


def _check_gsdc(epochs):
    """GSDC device_gnss epochs: a finite receiver time (integer TimeNanos/FullBiasNanos and
    BiasNanos: always given), consistent shapes, a state for every satellite."""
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


_READERS = {'obs': (rinex_obs.read_obs, _check_obs), 'nav': (rinex_nav.read_nav, _check_nav),
            'gsdc': (gsdc.read_device_gnss, _check_gsdc),
            'truth': (gsdc.read_ground_truth, _check_truth)}


def _fuzz_once(kind, data, ops, path):
    """Mutate, write, read; a result must pass the reader's checks."""
    path.write_bytes(_mutate_text(data, ops, _GRIDS.get(kind, ())))
    reader, check = _READERS[kind]
    result = _read(reader, path)
    if result is not None:
        check(result)
    return result


# ---------------------------------------------------------------- real files, sliced

# (reader, file under ../shared/data, about how many lines: cut at the next record start)
_REAL = [('obs', 'rinex/07590920.05o', 60), ('obs', 'rinex3/rinex_obs_mixed_types.20o', 60),
         ('nav', 'rinex/07590920.05n', 52), ('nav', 'gsdc2022/brdc1190.21n', 48),
         ('nav', 'rinex3/BRDM00DLR_S_20230730000_01D_MN.rnx', 80),
         ('nav', 'rinex3/BRDC00WRD_S_20230730000_01D_MN.rnx', 160),
         ('gsdc', 'gsdc2022/device_gnss.csv', 90), ('truth', 'gsdc2022/ground_truth.csv', 30)]
_REAL_IDS = [f.split('/')[-1] for _, f, _ in _REAL]


def _record_start(kind, v3, line):
    if kind == 'obs':
        return line.startswith('>') if v3 else bool(
            re.match(r' [ \d]\d [ \d]\d [ \d]\d [ \d]\d [ \d]\d ', line))
    if kind == 'nav':
        return line[:1] not in (' ', '') if v3 else line[:2].strip() != ''
    return True


@functools.lru_cache(maxsize=None)
def _real_slice(kind, name, n):
    """The first lines of a real file, about ``n``, ending before a record (bytes)."""
    lines = (SHARED_DATA / name).read_bytes().decode('ascii').splitlines()
    v3 = lines[0][:9].strip() >= '3'
    end = next((i for i in range(n, len(lines)) if _record_start(kind, v3, lines[i])),
               len(lines))
    return ('\n'.join(lines[:end]) + '\n').encode('ascii')


def _same(a, b, where='result'):
    """Recursive equality of reader results (dataclasses, dicts, lists, arrays; NaN == NaN)."""
    if dataclasses.is_dataclass(a):
        assert type(a) is type(b), where
        for f in dataclasses.fields(a):
            _same(getattr(a, f.name), getattr(b, f.name), f'{where}.{f.name}')
    elif isinstance(a, dict):
        assert a.keys() == b.keys(), where
        for k in a:
            _same(a[k], b[k], f'{where}[{k!r}]')
    elif isinstance(a, (list, tuple)) and not (a and isinstance(a[0], (int, float))):
        assert len(a) == len(b), where
        for k, (x, y) in enumerate(zip(a, b)):
            _same(x, y, f'{where}[{k}]')
    elif isinstance(a, (np.ndarray, list, tuple, float)):
        np.testing.assert_array_equal(a, b, err_msg=where)
    else:
        assert a == b, where


@pytest.mark.parametrize('kind, name, n', _REAL, ids=_REAL_IDS)
def test_real_slices_read_like_the_whole_file(shared_data, tmp_path, kind, name, n):
    """A slice ending at a record boundary reads as the start of the whole file, with LF or
    CRLF line ends and trailing blank lines."""
    reader, check = _READERS[kind]
    data = _real_slice(kind, name, n)
    whole = reader(shared_data / name)
    for variant in (data, data.replace(b'\n', b'\r\n'), data + b'\n\n'):
        path = tmp_path / name.split('/')[-1]
        path.write_bytes(variant)
        part = reader(path)
        check(part)
        if kind == 'obs':
            _same(part[0], whole[0])
            assert len(part[1]) >= 2
            _same(part[1], whole[1][:len(part[1])])
        elif kind == 'nav':
            assert part.ephemerides or part.skipped
            _same(part.iono, whole.iono)
            for sat, ephs in part.ephemerides.items():
                _same(ephs, whole.ephemerides[sat][:len(ephs)])
        elif kind == 'gsdc':
            assert len(part) >= 2                 # the last epoch of the slice may be cut
            _same(part[:-1], whole[:len(part) - 1])
        else:
            assert len(part['utc_ms']) == n - 1           # the column names line
            _same(part, {k: v[:n - 1] for k, v in whole.items()})


@pytest.mark.parametrize('kind, name, n', _REAL, ids=_REAL_IDS)
@given(ops=_GRID_OPS)
@_settings(100, shared=True)
def test_real_slices_mutated(shared_data, fuzz_dir, kind, name, n, ops):
    _fuzz_once(kind, _real_slice(kind, name, n), ops, fuzz_dir / name.split('/')[-1])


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
        lines = [_h('     3.04           OBSERVATION DATA    M', 'RINEX VERSION / TYPE')]
        for s, codes in types3.items():
            for k in range(0, len(codes), 13):
                head = f'{s}  {len(codes):3d}' if k == 0 else ' ' * 6
                lines.append(_h(head + ''.join(f' {c}' for c in codes[k:k + 13]),
                                'SYS / # / OBS TYPES'))
        layout = {s: [(i, c) for i, c in enumerate(codes)] for s, codes in types3.items()}
    else:
        types2 = draw(st.lists(st.sampled_from(_TYPES2), min_size=1, max_size=12, unique=True))
        lines = [_h('     2.11           OBSERVATION DATA    ' + systems,
                    'RINEX VERSION / TYPE')]
        for k in range(0, len(types2), 9):
            head = f'{len(types2):6d}' if k == 0 else ' ' * 6
            lines.append(_h(head + ''.join(f'{t:>6s}' for t in types2[k:k + 9]),
                            '# / TYPES OF OBSERV'))
        layout = {s: [(i, rinex_obs.RINEX2_TO_3[s][t]) for i, t in enumerate(types2)
                      if t in rinex_obs.RINEX2_TO_3[s]] for s in sys_list}
        used = [s for s in sys_list if layout[s]]
        if not used:
            used = ['G']
    pos = draw(st.lists(st.floats(-7e6, 7e6).map(lambda x: round(x, 4)), min_size=3,
                        max_size=3))
    lines.append(_h(''.join(f'{x:14.4f}' for x in pos), 'APPROX POSITION XYZ'))
    lines.append(_h('    30.000', 'INTERVAL'))
    lines.append(_h('', 'END OF HEADER'))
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
@_settings(100)
def test_synthetic_rinex_obs_reads_as_written(fuzz_dir, case):
    data, pos, expected = case
    path = fuzz_dir / 'synthetic.obs'
    path.write_bytes(data)
    header, epochs = rinex_obs.read_obs(path)
    _check_obs((header, epochs))
    if pos.any():
        np.testing.assert_array_equal(header.approx_position_ecef, pos)
    else:
        assert header.approx_position_ecef is None
    _same(epochs, expected, 'epochs')


@given(case=synthetic_obs(), ops=_GRID_OPS)
@_settings(200)
def test_synthetic_rinex_obs_mutated(fuzz_dir, case, ops):
    _fuzz_once('obs', case[0], ops, fuzz_dir / 'synthetic_mutated.obs')


# ---------------------------------------------------------------- synthetic RINEX nav

def _d19(x):
    """A D19.12 field (exponent of two digits: |x| < 1e99)."""
    return f'{x:19.12E}'.replace('E', 'D')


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
                         + _d19(1e-5) * 3)
            lines += ['    ' + _d19(1.0) * 4 for _ in range(3)]
            skipped[system] = skipped.get(system, 0) + 1
            continue
        vals = [draw(_NAV_VALUE) for _ in range(31)]
        week, health = draw(st.integers(0, 4000)), draw(st.integers(0, 63))
        vals[21], vals[24] = float(week), float(health)          # orbit 5.3, orbit 6.2
        if v3:
            first = f'{sat} {y:4d} {mo:02d} {d:02d} {h:02d} {mi:02d} {s:02d}'
        else:
            first = f'{prn:2d} {y % 100:02d} {mo:2d} {d:2d} {h:2d} {mi:2d}{float(s):5.1f}'
        lines.append(first + ''.join(_d19(v) for v in vals[:3]))
        lead = '    ' if v3 else '   '
        lines += [lead + ''.join(_d19(v) for v in vals[3 + 4 * k:7 + 4 * k]) for k in range(7)]
        toc = gnss_time.gpst_from_calendar(y, mo, d, h, mi, s) + (14.0 if system == 'C' else 0)
        parsed = [float(_d19(v).replace('D', 'E')) for v in vals]
        expected.setdefault(sat, []).append((toc, week, health, parsed))
    return ('\n'.join(lines) + '\n').encode('ascii'), alpha, expected, skipped


_KEPLER_ORDER = ['af0', 'af1', 'af2', 'iode', 'crs', 'delta_n', 'm0', 'cuc', 'e', 'cus',
                 'sqrt_a', 'toe_sow', 'cic', 'omega0', 'cis', 'i0', 'crc', 'omega',
                 'omega_dot', 'idot']


@given(case=synthetic_nav())
@_settings(100)
def test_synthetic_rinex_nav_reads_as_written(fuzz_dir, case):
    data, alpha, expected, skipped = case
    path = fuzz_dir / 'synthetic.nav'
    path.write_bytes(data)
    nav = rinex_nav.read_nav(path)
    _check_nav(nav)
    np.testing.assert_allclose(nav.iono['GPSA'], alpha, rtol=1e-4, atol=1e-15)
    assert nav.leap_seconds == 18.0 and nav.skipped == skipped
    assert nav.ephemerides.keys() == expected.keys()
    for sat, want in expected.items():
        for e, (toc, week, health, vals) in zip(nav.ephemerides[sat], want, strict=True):
            assert (e.toc, e.week, e.health) == (toc, week, health)
            assert [getattr(e, f) for f in _KEPLER_ORDER] == vals[:20]
            assert e.accuracy == vals[23]


@given(case=synthetic_nav(), ops=_GRID_OPS)
@_settings(200)
def test_synthetic_rinex_nav_mutated(fuzz_dir, case, ops):
    _fuzz_once('nav', case[0], ops, fuzz_dir / 'synthetic_mutated.nav')


# ---------------------------------------------------------------- synthetic GSDC files

_GSDC_COLUMNS = ['MessageType', 'utcTimeMillis', 'TimeNanos', 'FullBiasNanos', 'BiasNanos',
                 'Svid', 'Cn0DbHz', 'PseudorangeRateMetersPerSecond', 'ConstellationType',
                 'RawPseudorangeMeters', 'SignalType', 'SvPositionXEcefMeters',
                 'SvPositionYEcefMeters', 'SvPositionZEcefMeters',
                 'SvVelocityXEcefMetersPerSecond', 'SvVelocityYEcefMetersPerSecond',
                 'SvVelocityZEcefMetersPerSecond', 'SvClockBiasMeters',
                 'SvClockDriftMetersPerSecond', 'IsrbMeters', 'IonosphericDelayMeters',
                 'TroposphericDelayMeters', 'WlsPositionXEcefMeters', 'WlsPositionYEcefMeters',
                 'WlsPositionZEcefMeters']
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
            for col in _GSDC_COLUMNS:
                values.setdefault(col, draw(_NUM))
            if not has_state:
                values['SvPositionXEcefMeters'] = ''
            rows.append(','.join(values[c] for c in _GSDC_COLUMNS))
            system = gsdc.CONSTELLATION.get(ctype)
            if system and signal in gsdc.REFERENCE_SIGNALS and has_state:
                if t_rx is None:
                    t_rx = (time_nanos - full_bias) * 1e-9 - bias * 1e-9
                sats.append(f'{system}{svid - 192 if system == "J" else svid:02d}')
                prs.append(pr)
        if sats:
            expected.append((utc, t_rx, sats, prs))
    text = ','.join(_GSDC_COLUMNS) + '\n' + '\n'.join(rows) + '\n'
    return text.encode('ascii'), expected


@given(case=synthetic_gsdc())
@_settings(100)
def test_synthetic_gsdc_reads_as_written(fuzz_dir, case):
    data, expected = case
    path = fuzz_dir / 'device_gnss.csv'
    path.write_bytes(data)
    epochs = gsdc.read_device_gnss(path)
    _check_gsdc(epochs)
    assert [(e.utc_ms, e.t_rx, e.sats, list(e.pr)) for e in epochs] == expected


@given(case=synthetic_gsdc(), ops=_OPS)
@_settings(150)
def test_synthetic_gsdc_mutated(fuzz_dir, case, ops):
    _fuzz_once('gsdc', case[0], ops, fuzz_dir / 'device_gnss_mutated.csv')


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


@given(case=synthetic_truth(), ops=st.lists(_TEXT_OPS, max_size=3))
@_settings(120)
def test_synthetic_ground_truth(fuzz_dir, case, ops):
    """Intact (no mutation): read as written; mutated: a result or a clean refusal."""
    data, t0, lat, lon, alt = case
    truth = _fuzz_once('truth', data, ops, fuzz_dir / 'ground_truth.csv')
    if not ops:
        assert list(truth['utc_ms']) == [t0 + 1000 * k for k in range(len(lat))]
        np.testing.assert_array_equal(truth['lat'], np.radians(lat))
        np.testing.assert_array_equal(truth['lon'], np.radians(lon))
        np.testing.assert_array_equal(truth['h'], alt)


# ---------------------------------------------------------------- the bugs found, pinned

_OBS3 = [_h('     3.04           OBSERVATION DATA    M', 'RINEX VERSION / TYPE'),
         _h('G    2 C1C L1C', 'SYS / # / OBS TYPES'), _h('', 'END OF HEADER'),
         '> 2020 05 21 21 22 20.4435980  0  1', 'G02  20832141.28024     38129.73024']
_OBS2 = [_h('     2.11           OBSERVATION DATA    G', 'RINEX VERSION / TYPE'),
         _h('     2    C1    L1', '# / TYPES OF OBSERV'),
         _h(' -3976219.5082  3382372.5671  3652512.9849', 'APPROX POSITION XYZ'),
         _h('    30.000', 'INTERVAL'), _h('', 'END OF HEADER'),
         ' 05  4  2  0  0  0.0000000  0  1G 3', '  23407378.219    14018464.8094']
_NAV2 = [_h('     2.10           N: GPS NAV DATA', 'RINEX VERSION / TYPE'),
         _h('    1.1180D-08  1.4900D-08 -5.9600D-08 -5.9600D-08', 'ION ALPHA'),
         _h('    13', 'LEAP SECONDS'), _h('', 'END OF HEADER'),
         ' 1 05  4  2  2  0  0.0' + _d19(3.9e-4) + _d19(1.7e-12) + _d19(0.0)]
_NAV2 += ['   ' + _d19(1.0) * 4] * 7
_NAV3 = [_h('     3.04           N: GNSS NAV DATA    M', 'RINEX VERSION / TYPE'),
         _h('GPSA   1.1180E-08  1.4900E-08 -5.9600E-08 -5.9600E-08', 'IONOSPHERIC CORR'),
         _h('', 'END OF HEADER'), 'G01 2023 03 14 00 00 00' + _d19(1e-4) * 3]
_NAV3 += ['    ' + _d19(1.0) * 4] * 7
_CSV = [','.join(_GSDC_COLUMNS),
        ','.join({'MessageType': 'Raw', 'utcTimeMillis': '1619735725999',
                  'TimeNanos': '2122186000000', 'FullBiasNanos': '-1303768821813692247',
                  'BiasNanos': '0.5', 'Svid': '2', 'ConstellationType': '1',
                  'SignalType': 'GPS_L1'}.get(c, '1.5') for c in _GSDC_COLUMNS)]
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
    ('obs3-negative-sat', 'obs', _edit(_OBS3, 4, 1, '-2'), r", line 5: bad satellite id"),
    ('obs2-negative-sat', 'obs', _edit(_OBS2, 5, 33, '-3'), r", line 6: .*bad satellite id"),
    ('obs3-lower-case-system', 'obs', _edit(_OBS3, 4, 0, 'g'), r", line 5: bad satellite id"),
    ('obs3-inf-observation', 'obs', _edit(_OBS3, 4, 3, '           inf'),
     r", line 5: bad C1C observation"),
    ('obs3-nan-seconds', 'obs', _edit(_OBS3, 3, 18, '        nan'),
     r", line 4: malformed epoch record: not a finite number"),
    ('obs2-inf-seconds', 'obs', _edit(_OBS2, 5, 15, '        inf'),
     r", line 6: malformed epoch record: not a finite number"),
    ('obs3-inf-clock', 'obs', [*_OBS3[:3], _OBS3[3] + '      ' + '            inf', _OBS3[4]],
     r", line 4: malformed epoch record: not a finite number"),
    ('obs2-nan-position', 'obs', _edit(_OBS2, 2, 0, '           nan'),
     r", line 3: bad APPROX POSITION XYZ record: not a finite number"),
    ('obs2-inf-interval', 'obs', _edit(_OBS2, 3, 0, '       inf'),
     r", line 4: bad INTERVAL record: not a finite number"),
    ('obs2-event-bad-type-count', 'obs',
     [*_OBS2, ' ' * 28 + '4  1', _h('     x    C1    L1', '# / TYPES OF OBSERV')],
     r", line 9: bad # / TYPES OF OBSERV record"),
    ('obs3-event-bad-type-count', 'obs',
     [*_OBS3, '> 2020 05 21 21 22 21.0000000  4  1', _h('G  xx C1C', 'SYS / # / OBS TYPES')],
     r", line 7: bad SYS / # / OBS TYPES record"),
    ('obs3-bad-system', 'obs', _edit(_OBS3, 0, 40, 'N'),
     r", line 1: unsupported RINEX 3 satellite system 'N'"),
    ('obs3-continuation-first', 'obs', [_OBS3[0], _h('       C1C', 'SYS / # / OBS TYPES'),
                                        *_OBS3[1:]],
     r", line 2: bad SYS / # / OBS TYPES record: a continuation line before"),
    ('nav2-bad-ion-alpha', 'nav', _edit(_NAV2, 1, 4, '1.1180D-0x'),
     r":2: bad ION ALPHA record"),
    ('nav3-bad-ionospheric-corr', 'nav', _edit(_NAV3, 1, 7, '1 1180E-08'),
     r":2: bad IONOSPHERIC CORR record"),
    ('nav2-bad-leap-seconds', 'nav', _edit(_NAV2, 2, 0, '    xx'),
     r":3: bad LEAP SECONDS record"),
    ('nav2-month-13', 'nav', _edit(_NAV2, 4, 5, '13'), r":5: bad epoch"),
    ('nav3-month-13', 'nav', _edit(_NAV3, 3, 9, '13'), r":4: bad epoch"),
    ('nav2-nan-seconds', 'nav', _edit(_NAV2, 4, 17, '  nan'), r":5: bad epoch"),
    ('nav2-nan-orbit', 'nav', _edit(_NAV2, 5, 3, 'nan'.rjust(19)), r":6: not a number"),
    ('nav2-inf-week', 'nav', _edit(_NAV2, 9, 22, 'inf'.rjust(19)), r":10: not a number"),
    ('nav2-negative-prn', 'nav', _edit(_NAV2, 4, 0, '-1'), r":5: not a navigation record"),
    ('gsdc-not-utf8', 'gsdc', [_CSV[0], _CSV[1].replace('GPS_L1', 'GPS_L\x80')],
     r": not UTF-8 text"),
    ('gsdc-bad-svid', 'gsdc', _cell(_CSV, 1, 'Svid', 'x'), r", line 2: Svid: not an integer"),
    ('gsdc-bad-number', 'gsdc', _cell(_CSV, 1, 'Cn0DbHz', '4 0'),
     r", line 2: Cn0DbHz: not a number"),
    ('gsdc-huge-integer', 'gsdc', _cell(_CSV, 1, 'TimeNanos', '9' * 20),
     r", line 2: TimeNanos: .* not a 64-bit integer"),
    ('gsdc-no-bias', 'gsdc', _cell(_CSV, 1, 'BiasNanos', ''),
     r", line 2: BiasNanos: not a number"),
    ('truth-not-utf8', 'truth', [_TRUTH[0], _TRUTH[1].replace('GT', 'G\xff')],
     r": not UTF-8 text"),
    ('truth-short-row', 'truth', [*_TRUTH, 'Fix,GT,37.3'], r", line 3: .*not an integer"),
    ('truth-missing-column', 'truth', [_TRUTH[0].replace('Latitude', 'Lat'), _TRUTH[1]],
     r": not a GSDC ground_truth.csv"),
    ('truth-nan-position', 'truth', _cell(_TRUTH, 1, 'LatitudeDegrees', 'nan'),
     r", line 2: no position"),
    ('truth-huge-time', 'truth', _cell(_TRUTH, 1, 'UnixTimeMillis', '9' * 20),
     r", line 2: UnixTimeMillis: .* not a 64-bit integer"),
]


@pytest.mark.parametrize('kind, lines, message', [f[1:] for f in _FOUND],
                         ids=[f[0] for f in _FOUND])
def test_found_bugs_are_clean_errors(tmp_path, kind, lines, message):
    """The bugs found while writing these tests (by the fuzzing, or by reading the readers
    and then by the fuzzing), as minimal inputs: now a ValueError naming the file and line."""
    path = tmp_path / f'found.{kind}'
    text = '\n'.join(lines) + '\n'
    path.write_bytes(text.encode('utf-8').replace(b'\xc2\x80', b'\x80')
                     .replace(b'\xc3\xbf', b'\xff'))          # the raw non-UTF-8 bytes
    with pytest.raises(ValueError) as info:
        _READERS[kind][0](path)
    assert type(info.value) is ValueError
    assert re.match(re.escape(str(path)) + message, str(info.value)), str(info.value)


@pytest.mark.parametrize('kind, lines', [(k, x) for k, x in (
    ('obs', _OBS3), ('obs', _OBS2), ('nav', _NAV2), ('nav', _NAV3), ('gsdc', _CSV),
    ('truth', _TRUTH))], ids=['obs3', 'obs2', 'nav2', 'nav3', 'gsdc', 'truth'])
def test_found_bugs_bases_read(tmp_path, kind, lines):
    """The unbroken inputs of `_FOUND` read (the errors there are the edits')."""
    path = tmp_path / f'base.{kind}'
    path.write_text('\n'.join(lines) + '\n')
    reader, check = _READERS[kind]
    check(reader(path))
