"""
The engine through 2,000 seeded chaos cases (issue 16): no exception, navigating again.

    PYTHONPATH=.. python engine_chaos.py [--cases 2000] [--first 0] [--jobs 1]

Each case (`test/engine_chaos.py`, the generator the CI test runs 200 of): a clean start,
a burst of bad input (position resets through runs of far fixes, IMU samples stamped back,
late and duplicate fixes, NaN and inf fields, huge values, clock jumps, the state blown up
to v = 4e10 m/s and a sigma of 1e138), then clean input until the engine navigates on the
clean fixes again (25 s at most).  Prints the cases that raised (the failure), those that
recovered and how fast, those that navigate away from the fixes with the warning that
says so (a refused position reset), the numerical errors the state guard caught, and the
CPU time; writes bench/results/engine_chaos.json.
"""

import argparse
import collections
import sys
import time
import traceback

from _common import pmap, ROOT, write
import numpy as np

sys.path.insert(0, str(ROOT / 'test'))
import engine_chaos  # noqa: E402, I100  (the test's generator, from test/)


def _one(seed):
    try:
        return engine_chaos.run_case(seed)
    except Exception as exc:              # the failure this bench counts
        return {'seed': seed, 'raised': f'{type(exc).__name__}: {exc}',
                'where': traceback.format_exc().strip().splitlines()[-3].strip()}


def main():
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--cases', type=int, default=2000)
    ap.add_argument('--first', type=int, default=0)
    ap.add_argument('--jobs', type=int, default=1)
    args = ap.parse_args()
    t0 = time.process_time()
    results = pmap(_one, range(args.first, args.first + args.cases), args.jobs)
    cpu = time.process_time() - t0
    raised = [r for r in results if 'raised' in r]
    ok = [r for r in results if r.get('recovered')]
    away = [r for r in results if r.get('disagreement_reported')]
    stuck = [r for r in results if 'raised' not in r and not r['recovered']
             and not r['disagreement_reported']]
    rec = np.array([r['recovery_s'] for r in ok]) if ok else np.zeros(1)
    events = collections.Counter(e for r in results for e in r.get('events', ()))
    summary = {
        'cases': len(results), 'raised': len(raised), 'recovered': len(ok),
        'away_with_warning': len(away), 'stuck': len(stuck),
        'recovery_s_median': float(np.median(rec)), 'recovery_s_p95': float(
            np.percentile(rec, 95)), 'recovery_s_max': float(rec.max()),
        'numerical_errors': sum(r.get('numerical_errors', 0) for r in results),
        'cases_with_numerical_errors': sum(1 for r in results if r.get('numerical_errors')),
        'resets': sum(r.get('resets', 0) for r in results),
        'events': dict(sorted(events.items())), 'cpu_s': round(cpu, 1),
        'first_raised': raised[:5], 'stuck_seeds': [r['seed'] for r in stuck][:20],
        'away_seeds': [r['seed'] for r in away][:20],
    }
    for key in ('cases', 'raised', 'recovered', 'away_with_warning', 'stuck',
                'recovery_s_median', 'recovery_s_p95', 'recovery_s_max', 'numerical_errors',
                'cases_with_numerical_errors', 'resets', 'cpu_s'):
        print(f'{key:28s} {summary[key]}')
    for r in raised[:5]:
        print('raised:', r)
    print('written', write('engine_chaos', summary))
    return 1 if raised or stuck else 0


if __name__ == '__main__':
    sys.exit(main())
