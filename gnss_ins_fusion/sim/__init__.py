"""
Simulator with ground truth: trajectories, IMU and GNSS error models, rosbag2 export.

Pure numpy; bags of a simulation are written by `gnss_ins_fusion.drivers.sim_bag`.
Conventions follow the package docstring: NED navigation frame, FRD body frame, SI units,
quaternions [w, x, y, z] with quat_nb body->NED.

    truth = car_drive()                            # truth.Truth at the IMU rate
    imu = simulate_imu(truth, preset('industrial'), seed=1)
    gnss = simulate_gnss(truth, GnssConfig(rate=5.0), seed=1)
    drivers.sim_bag.write_bag('out_bag', truth, imu, gnss)

The harder world of issue 15 (opt-in, defaults above unchanged): `scenario_set.build(name,
seed)` gives one of the named scenarios of `bench/scenarios.py` (vibration, clock offsets, a
slipping rover on hills, remounted IMUs, logging gaps, parked and standing vehicles, GNSS
glitches), built from `vibration`, `imu_record`, `motion`, `rover` and `glitches`.
"""

from gnss_ins_fusion.sim.gnss_raw_sim import RawGnssConfig, RawGnssData, simulate_raw_gnss
from gnss_ins_fusion.sim.gnss_sim import GnssConfig, GnssData, simulate_gnss
from gnss_ins_fusion.sim.imu_sim import ImuData, simulate_imu, static_recording
from gnss_ins_fusion.sim.scenarios import car_drive, car_segments, drone_flight, static
from gnss_ins_fusion.sim.trajectory import generate_truth, sample_times, Segment
from gnss_ins_fusion.sim.truth import Truth


__all__ = ['GnssConfig', 'GnssData', 'ImuData', 'RawGnssConfig', 'RawGnssData', 'Segment',
           'Truth', 'car_drive', 'car_segments', 'drone_flight', 'generate_truth',
           'sample_times', 'simulate_gnss', 'simulate_imu', 'simulate_raw_gnss', 'static',
           'static_recording']
