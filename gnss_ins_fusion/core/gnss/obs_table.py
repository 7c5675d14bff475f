"""
The GNSS observation table: one receiver epoch, one row per satellite signal.

This is the public interface of the raw-observation topic (a sensor_msgs/PointCloud2 with
``height`` 1 and one point per signal; `gnss_ins_fusion.msgs.obs_cloud` wraps it in the message).
The header stamp is the measurement time on the robot's clock; ``gps_week`` and ``gps_tow``
give the receiver time in GPS time.  Schema version `SCHEMA_VERSION`, also a field, so that a
decoder can refuse a table it does not understand.

Fields (little-endian, in this order; the decoder finds them by name, so a producer may add
fields or reorder them):

    name              type     unit     meaning
    schema_version    uint8    -        `SCHEMA_VERSION`
    constellation     uint8    -        RINEX system letter as ASCII: G E C R J S I
    svid              uint8    -        satellite number (PRN; GLONASS slot; QZSS PRN - 192)
    band              uint8    -        RINEX frequency band digit: 1 2 5 6 7 8
    attribute         uint8    -        RINEX tracking attribute letter as ASCII: C W X I Q...
    gps_week          uint16   week     GPS week of the receiver time (no roll-over)
    gps_tow           float64  s        GPS seconds of week of the receiver time
    pseudorange       float64  m        code pseudorange
    pseudorange_sigma float64  m        its standard deviation (NaN: unknown)
    pseudorange_rate  float64  m/s      pseudorange rate (-wavelength x Doppler)
    pseudorange_rate_sigma float64 m/s
    carrier_phase     float64  cycles   accumulated carrier phase
    cn0               float32  dB-Hz    carrier-to-noise density
    lock_time         float32  s        continuous tracking time
    sat_x, sat_y, sat_z      float64 m     satellite ECEF position at transmit time
    sat_vx, sat_vy, sat_vz   float64 m/s   satellite ECEF velocity at transmit time
    sat_clock_bias    float64  m        c x satellite clock offset, group delay included
    sat_clock_drift   float64  m/s      c x satellite clock drift
    iono_delay        float64  m        modelled ionospheric delay of this signal
    tropo_delay       float64  m        modelled tropospheric delay
    integrity_flags   uint8    -        bit 0: excluded by an integrity monitor (do not use
                                        the signal); 0 from a receiver

Every float field is NaN when absent (the optional satellite, clock and delay fields in
particular: a receiver that gives them saves the ephemeris step; otherwise the node takes
satellite positions from a RINEX navigation file).
"""

import numpy as np

SCHEMA_VERSION = 1

# PointField datatypes (sensor_msgs/PointField constants)
POINTFIELD_TYPES = {np.dtype('int8'): 1, np.dtype('uint8'): 2, np.dtype('int16'): 3,
                    np.dtype('uint16'): 4, np.dtype('int32'): 5, np.dtype('uint32'): 6,
                    np.dtype('float32'): 7, np.dtype('float64'): 8}
_NUMPY_OF = {v: k for k, v in POINTFIELD_TYPES.items()}

_SAT_FIELDS = ('sat_x', 'sat_y', 'sat_z', 'sat_vx', 'sat_vy', 'sat_vz', 'sat_clock_bias',
               'sat_clock_drift', 'iono_delay', 'tropo_delay')
DTYPE = np.dtype([
    ('schema_version', 'u1'), ('constellation', 'u1'), ('svid', 'u1'), ('band', 'u1'),
    ('attribute', 'u1'), ('gps_week', '<u2'), ('gps_tow', '<f8'), ('pseudorange', '<f8'),
    ('pseudorange_sigma', '<f8'), ('pseudorange_rate', '<f8'),
    ('pseudorange_rate_sigma', '<f8'), ('carrier_phase', '<f8'), ('cn0', '<f4'),
    ('lock_time', '<f4')] + [(name, '<f8') for name in _SAT_FIELDS] + [
    ('integrity_flags', 'u1')])
FLAG_EXCLUDED = 1       # integrity_flags bit: excluded by an integrity monitor
# the fields a decoder needs; the rest default to NaN / 0 when a producer leaves them out
REQUIRED = ('constellation', 'svid', 'gps_week', 'gps_tow', 'pseudorange')


def empty(n):
    """Return a table of ``n`` rows, every float NaN, the schema version set."""
    table = np.zeros(n, dtype=DTYPE)
    for name in DTYPE.names:
        if DTYPE[name].kind == 'f':
            table[name] = np.nan
    table['schema_version'] = SCHEMA_VERSION
    return table


def sat_ids(table):
    """Return the RINEX 3 satellite ids of the rows ('G05', ...)."""
    return [f'{chr(c)}{s:02d}' for c, s in zip(table['constellation'], table['svid'])]


def pointcloud_fields(dtype=DTYPE):
    """(name, offset, PointField datatype, count) of each field, and the point step [bytes]."""
    return ([(name, dtype.fields[name][1], POINTFIELD_TYPES[dtype[name].newbyteorder('=')], 1)
             for name in dtype.names], dtype.itemsize)


def encode(table):
    """Return the table's PointCloud2 content: (fields, point_step, data bytes, width)."""
    table = np.ascontiguousarray(table, dtype=DTYPE)
    fields, step = pointcloud_fields()
    return fields, step, table.tobytes(), len(table)


def decode(fields, point_step, data, width, height=1, is_bigendian=False):
    """
    Decode a table (`DTYPE`) from PointCloud2 content.

    ``fields``: (name, offset, datatype, count) tuples.  Fields are found by name; missing
    optional fields are NaN (0 for integers).  Raises ValueError for a table this decoder
    cannot read: big-endian data, a missing required field, a field of the wrong type or
    beyond the point, a data size that does not match, an unknown schema version.  Zero
    points is a valid, empty table.
    """
    if is_bigendian:
        raise ValueError('observation table: big-endian data is not supported')
    n = int(width) * int(height)
    if point_step <= 0 and n:
        raise ValueError(f'observation table: point_step {point_step}')
    if len(data) != n * point_step:
        raise ValueError(f'observation table: {len(data)} data bytes for {n} points of '
                         f'{point_step} bytes')
    got = {}
    for name, offset, datatype, count in fields:
        got[name] = (int(offset), int(datatype), int(count))
    missing = [f for f in REQUIRED if f not in got]
    if missing:
        raise ValueError(f'observation table: missing fields {missing}')
    names, formats, offsets = [], [], []
    for name in DTYPE.names:
        if name not in got:
            continue
        offset, datatype, count = got[name]
        want = DTYPE[name].newbyteorder('=')
        have = _NUMPY_OF.get(datatype)
        # floats exactly as declared (a float32 pseudorange would lose metres); integers of
        # any signedness up to the declared width
        float_ok = have is not None and want.kind == 'f' and have == want
        int_ok = (have is not None and want.kind in 'iu' and have.kind in 'iu'
                  and have.itemsize <= want.itemsize)
        if count != 1 or not (float_ok or int_ok):
            got_name = have.name if have is not None else f'PointField type {datatype}'
            raise ValueError(f'observation table: field {name} is {got_name} x{count}, '
                             f'expected {want.name} x1')
        if offset < 0 or offset + have.itemsize > point_step:
            raise ValueError(f'observation table: field {name} at offset {offset} is beyond '
                             f'the {point_step}-byte point')
        names.append(name)
        formats.append(have.newbyteorder('<'))
        offsets.append(offset)
    raw = np.frombuffer(bytes(data), dtype=np.dtype({'names': names, 'formats': formats,
                                                     'offsets': offsets,
                                                     'itemsize': point_step}), count=n)
    table = empty(n)
    for name in names:
        table[name] = raw[name]
    if 'schema_version' in got and n and np.any(table['schema_version'] > SCHEMA_VERSION):
        raise ValueError(f'observation table: schema version '
                         f'{int(table["schema_version"].max())} is newer than this decoder '
                         f'({SCHEMA_VERSION})')
    return table
