"""
Fuzz tests of the readers on slices of the real files of ../shared/data (hypothesis, seeded).

The RINEX observation and navigation readers and the GSDC readers: a slice ending at a record
boundary reads as the start of the whole file; mutated, it gives a result with numbers where
the format guarantees them, or a ValueError/OSError naming the file.
"""

import functools
import re

from conftest import SHARED_DATA
from fuzz_helpers import fuzz_once, fuzz_settings, GRID_OPS, READERS, same
from hypothesis import given
import pytest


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
    """Return the first lines of a real file, about ``n``, ending before a record (bytes)."""
    lines = (SHARED_DATA / name).read_bytes().decode('ascii').splitlines()
    v3 = lines[0][:9].strip() >= '3'
    end = next((i for i in range(n, len(lines)) if _record_start(kind, v3, lines[i])),
               len(lines))
    return ('\n'.join(lines[:end]) + '\n').encode('ascii')


@pytest.mark.parametrize('kind, name, n', _REAL, ids=_REAL_IDS)
def test_real_slices_read_like_the_whole_file(shared_data, tmp_path, kind, name, n):
    """
    A slice ending at a record boundary reads as the start of the whole file.

    With LF or CRLF line ends and trailing blank lines.
    """
    reader, check = READERS[kind]
    data = _real_slice(kind, name, n)
    whole = reader(shared_data / name)
    for variant in (data, data.replace(b'\n', b'\r\n'), data + b'\n\n'):
        path = tmp_path / name.split('/')[-1]
        path.write_bytes(variant)
        part = reader(path)
        check(part)
        if kind == 'obs':
            same(part[0], whole[0])
            assert len(part[1]) >= 2
            same(part[1], whole[1][:len(part[1])])
        elif kind == 'nav':
            assert part.ephemerides or part.skipped
            same(part.iono, whole.iono)
            for sat, ephs in part.ephemerides.items():
                same(ephs, whole.ephemerides[sat][:len(ephs)])
        elif kind == 'gsdc':
            assert len(part) >= 2                 # the last epoch of the slice may be cut
            same(part[:-1], whole[:len(part) - 1])
        else:
            assert len(part['utc_ms']) == n - 1           # the column names line
            same(part, {k: v[:n - 1] for k, v in whole.items()})


@pytest.mark.parametrize('kind, name, n', _REAL, ids=_REAL_IDS)
@given(ops=GRID_OPS)
@fuzz_settings(100, shared=True)
def test_real_slices_mutated(shared_data, fuzz_dir, kind, name, n, ops):
    fuzz_once(kind, _real_slice(kind, name, n), ops, fuzz_dir / name.split('/')[-1])
