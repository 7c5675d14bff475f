"""Shared helpers for the benchmarks: results folder, parallel map, JSON output."""

import json
import multiprocessing
import os
import pathlib
import sys

ROOT = pathlib.Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
RESULTS = ROOT / 'bench' / 'results'

# the land-vehicle configuration used by the drive benchmarks (stated in every report)
CAR_PARAMS = {'states.scale_factors': True, 'nhc.enable': True, 'zupt.enable': True}
# GNSS aiding only, no NHC or ZUPT (vehicle.kind ground turns both on by default): the
# configurations the benchmarks measured as 'GNSS only' before vehicle.kind
GNSS_ONLY = {'vehicle.kind': 'free'}


def pmap(fn, args, jobs=None):
    """Map ``fn`` over ``args`` on ``jobs`` processes (default: all cores)."""
    jobs = jobs or os.cpu_count() or 1
    if jobs == 1:
        return [fn(a) for a in args]
    with multiprocessing.get_context('fork').Pool(jobs) as pool:
        return pool.map(fn, args, chunksize=1)


def write(name, data):
    """Write ``data`` to bench/results/<name>.json and return the path."""
    RESULTS.mkdir(parents=True, exist_ok=True)
    path = RESULTS / f'{name}.json'
    path.write_text(json.dumps(data, indent=2, default=float))
    return path
