"""
Run every benchmark in sequence (about 65 minutes on 2 cores); results in bench/results/.

    python bench/run_all.py

The timed benchmarks run first, one at a time, so that nothing else competes for the cores
while it is timed.  The soak (bench/soak.py, last: about 20 minutes, and about 7 GB of memory
to simulate its 1-hour 1 kHz drive) measures memory growth rather than speed.
"""

import pathlib
import subprocess
import sys

HERE = pathlib.Path(__file__).resolve().parent
STEPS = [['throughput.py'], ['replay_throughput.py'], ['live_latency.py'],
         ['live_latency.py', '--stack', '1'],
         ['live_latency.py', '--stack', '2'], ['free_inertial.py'], ['monte_carlo.py'],
         ['heading_init.py'], ['spp_static.py'], ['spp_gsdc.py'], ['tight_coupling.py'],
         ['integrity.py'], ['integrity_real.py'], ['allan.py'], ['soak.py']]


def main():
    for step in STEPS:
        print(f'=== {" ".join(step)}', flush=True)
        rc = subprocess.call([sys.executable, str(HERE / step[0]), *step[1:]])
        if rc:
            return rc
    return 0


if __name__ == '__main__':
    sys.exit(main())
