"""
Property-based fuzz tests of the observation table (hypothesis, seeded).

`gnss.obs_table.decode`/`encode` and `obs_cloud.obs_table_from_pointcloud2`: valid tables
round-trip bit for bit; mutated layouts and data are decoded or refused with a ValueError (a
reason), exactly as the decoder's documented rules say.
"""

import re
import types

from fuzz_helpers import fuzz_settings
from gnss_ins_fusion.core.gnss import obs_table
from gnss_ins_fusion.msgs import obs_cloud
from hypothesis import event, given, strategies as st
import numpy as np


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
    """Draw a valid table: any values, the schema version this decoder reads."""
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
    """Give the data bytes as the message libraries do (rclpy array, rosbags ndarray...)."""
    import array
    return {'bytes': bytes(data), 'bytearray': bytearray(data),
            'array': array.array('B', data), 'ndarray': np.frombuffer(data, np.uint8).copy(),
            'list': list(data)}[kind]


_CONTAINERS = st.sampled_from(['bytes', 'bytearray', 'array', 'ndarray', 'list'])


def _msg(fields, step, data, width, height=1, is_bigendian=False):
    """Make a PointCloud2-like object (`obs_table_from_pointcloud2` reads only attributes)."""
    return types.SimpleNamespace(
        fields=[types.SimpleNamespace(name=n, offset=o, datatype=d, count=c)
                for n, o, d, c in fields],
        point_step=step, data=data, width=width, height=height, is_bigendian=is_bigendian,
        header=types.SimpleNamespace(stamp=types.SimpleNamespace(sec=1, nanosec=0),
                                     frame_id='gnss'))


@given(table=tables(), kind=_CONTAINERS)
@fuzz_settings(200)
def test_obs_table_round_trip(table, kind):
    fields, step, data, width = obs_table.encode(table)
    assert step == obs_table.DTYPE.itemsize and width == len(table)
    assert len(data) == width * step
    _bits_equal(obs_table.decode(fields, step, _container(data, kind), width), table)
    back, why = obs_cloud.obs_table_from_pointcloud2(
        _msg(fields, step, _container(data, kind), width))
    assert why == ''
    _bits_equal(back, table)


_OPTIONAL = [n for n in obs_table.DTYPE.names if n not in obs_table.REQUIRED]
_NARROWER_INTS = {'u1': ['u1', 'i1'], 'u2': ['u1', 'i1', 'u2', 'i2']}


@st.composite
def layouts(draw):
    """
    Draw a foreign but valid layout: (name, numpy type) in point order.

    Any subset of the optional fields, any order, narrower integer types, unknown fields,
    gaps and padding.
    """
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
@fuzz_settings(150)
def test_obs_table_foreign_layouts_decode(table, layout, data):
    """
    Fields are found by name: any order, unknown fields, narrower integers, padding.

    An absent optional field is NaN (0 for integers, the schema version 1).
    """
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
    """
    Tell whether `obs_table.decode` must accept the layout, as it documents.

    False when the table must be refused (big-endian, a bad point step or data size, a
    missing required field, a field of a wrong type or count, beyond the point, or a newer
    schema version), else True.
    """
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
@fuzz_settings(300)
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
