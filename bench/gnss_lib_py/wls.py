"""
gnss-lib-py's weighted least squares on a GSDC device_gnss.csv.

Run with the interpreter of the benchmark-only environment (`make bench-glp` creates it),
never imported by the package.

    .venv-glp/bin/python bench/gnss_lib_py/wls.py device_gnss.csv [--weighted] [SIGNAL ...]

Prints JSON: {"unix_millis": [...], "x": [...], "y": [...], "z": [...]}, the ECEF solution
per epoch.  With SIGNAL arguments (gnss-lib-py's names: l1 e1 b1i ...) only those signal types
are used; without, every measurement gnss-lib-py loads.  ``--weighted``: weights
1 / raw_pr_sigma_m^2 (the file's pseudorange uncertainty; gnss-lib-py's default is none).
"""

import json
import sys

import gnss_lib_py as glp
import numpy as np


def main():
    derived = glp.AndroidDerived2022(sys.argv[1])
    weighted = '--weighted' in sys.argv[2:]
    signals = [a for a in sys.argv[2:] if a != '--weighted']
    if signals:
        keep = np.isin(derived['signal_type'], signals)
        derived = derived.copy(cols=np.flatnonzero(keep))
    if weighted:
        derived['wls_weight'] = 1.0 / np.asarray(derived['raw_pr_sigma_m'], dtype=float) ** 2
    state = glp.solve_wls(derived, weight_type='wls_weight' if weighted else None)
    millis = glp.gps_to_unix_millis(state['gps_millis'])
    print(json.dumps({'unix_millis': np.rint(millis).astype(int).tolist(),
                      'x': state['x_rx_wls_m'].tolist(), 'y': state['y_rx_wls_m'].tolist(),
                      'z': state['z_rx_wls_m'].tolist()}))


if __name__ == '__main__':
    main()
