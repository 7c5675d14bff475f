"""
The named scenario set: what a robot team meets in its first hour, one builder per name.

    sc = build('rover_hills', seed=3)      # a `Scenario`
    names()                                # every name, in table order

Each builder(seed) returns the IMU samples as recorded (mounted frame, vibration, IMU clock,
dropouts: `imu_record`), the GNSS measurements with honest nominal covariances in arrival
order on the IMU's clock, the truth (the vehicle's reference point, where the IMU sits, on
the true = GNSS clock) and what a user would configure (IMU grade, lever arm).  The IMU runs
at 100 Hz; every run is 60-180 s.  Seeds drive every random draw (numpy Generators from
``SeedSequence``); the same seed gives the same scenario.

Mounting: ``mount_known`` says whether a user would know the IMU's mounting (and configure
it); in the tilted and yawed scenarios nobody measured it: the engine has to find it.
Glitch windows (true clock) are where the GNSS disagrees with the truth by design.
"""

import dataclasses
import math

from gnss_ins_fusion.core.aiding.gnss import GnssPosition, GnssVelocity
from gnss_ins_fusion.core.nav import units
from gnss_ins_fusion.core.nav.imu_grades import preset
from gnss_ins_fusion.sim import glitches
from gnss_ins_fusion.sim.gnss_sim import GnssConfig, simulate_gnss
from gnss_ins_fusion.sim.imu_record import record_imu
from gnss_ins_fusion.sim.rover import rover_truth
from gnss_ins_fusion.sim.trajectory import generate_truth, Segment
from gnss_ins_fusion.sim.vibration import Vibration
import numpy as np

IMU_RATE = 100.0
# car: engine idle at rest (the cars: 0.04-0.15 m/s^2), 0.24 m/s^2 at 15 m/s; white
# noise 4x the IMU's own at 15 m/s
CAR_VIBRATION = Vibration(accel_idle=0.06, accel_per_speed=0.012, accel_max=0.3,
                          gyro_idle=0.002, gyro_per_speed=0.0004, gyro_max=0.01,
                          white_gain_per_speed=0.2, white_gain_max=4.0)
# electric rover on rough ground: quiet at rest, 0.15 m/s^2 and 0.3 deg/s band-limited at
# 0.4 m/s; white noise 4x the IMU's own (the rover: 3-5x)
ROVER_VIBRATION = Vibration(accel_idle=0.005, accel_per_speed=0.35, accel_max=0.3,
                            gyro_idle=0.0005, gyro_per_speed=0.012, gyro_max=0.02,
                            white_gain_per_speed=7.5, white_gain_max=4.0)
CAR_GNSS = GnssConfig(rate=5.0, sigma_h=1.5, sigma_v=3.0, sigma_vel=0.1,
                      lever_arm=(1.2, 0.0, -1.4))
ROVER_GNSS = GnssConfig(rate=1.0, sigma_h=3.0, sigma_v=5.0, sigma_vel=0.1,
                        lever_arm=(0.2, 0.0, -0.6))
PARKED_GNSS = CAR_GNSS.replace(rate=1.0)


@dataclasses.dataclass
class Scenario:
    """
    One scenario run.

    name, description; truth (`Truth`, true clock); imu (`imu_record.ImuRecord`: stamps
    ``imu.t`` on the IMU clock, samples in the IMU frame); gnss (`GnssData`, true clock);
    measurements: [(arrival time on the IMU clock, GnssPosition | GnssVelocity)];
    grade: the IMU grade a user configures; lever_arm (3,) FRD [m] of the antenna;
    mount_rpy_deg: the IMU's mounting in the vehicle frame; mount_known: whether a user would
    configure it; clock_offset: IMU stamp minus true time [s]; gaps: ((t0, t1), ...) true-time
    windows without any data; glitches: ((t0, t1, label), ...) true-time windows where the
    GNSS disagrees with the truth; doppler: whether the GNSS velocity is the receiver's own
    (False: fix differences); info: scenario-specific figures; seed; tags: the effects in
    it ('vibration', 'slip' (the rover), 'clock', 'mount', 'gap', 'dropout', 'fix_diff',
    'glitch').
    """

    name: str
    description: str
    truth: object
    imu: object
    gnss: object
    measurements: list
    grade: str
    lever_arm: tuple
    mount_rpy_deg: tuple = (0.0, 0.0, 0.0)
    mount_known: bool = True
    clock_offset: float = 0.0
    gaps: tuple = ()
    glitches: tuple = ()
    doppler: bool = True
    info: dict = dataclasses.field(default_factory=dict)
    seed: int = 0
    tags: tuple = ()


def measurements(gnss, lever_arm, clock_offset=0.0):
    """(arrival on the IMU clock, Measurement) pairs; epochs without a velocity give none."""
    out = []
    for k in range(len(gnss.t)):
        t, a = float(gnss.t[k]), float(gnss.arrival_t[k]) + clock_offset
        out.append((a, GnssPosition(t, float(gnss.lat[k]), float(gnss.lon[k]),
                                    float(gnss.h[k]), gnss.pos_cov_ned[k], lever_arm)))
        if np.isfinite(gnss.vel_ned[k]).all():
            out.append((a, GnssVelocity(t, gnss.vel_ned[k], gnss.vel_cov_ned[k], lever_arm)))
    return out


def _seeds(seed, n):
    return [int(s.generate_state(1)[0]) for s in np.random.SeedSequence(int(seed)).spawn(n)]


def car_profile(seed, rest=10.0, duration=120.0, speeds=(8.0, 15.0), stand=0.0):
    """
    Car segments: ``rest`` s still, then straights and turns of random angles, a final stop.

    ``stand`` adds that many seconds standing before the rest (a vehicle that waits).
    """
    rng = np.random.default_rng(np.random.SeedSequence([int(seed), 1717]))
    S = Segment
    segs = [S('cruise', rest + stand),
            S('accelerate', 8.0, speed=float(rng.uniform(*speeds)))]
    total = rest + stand + 8.0
    while total < duration - 42.0:                 # the last turn ends >= 18 s before
        straight, turn = float(rng.uniform(6.0, 14.0)), float(rng.uniform(6.0, 10.0))
        angle = units.deg(rng.uniform(45.0, 120.0)) * (1.0 if rng.random() < 0.5 else -1.0)
        segs += [S('cruise', straight),
                 S('turn', turn, turn_angle=angle, speed=float(rng.uniform(*speeds)))]
        total += straight + turn
    segs += [S('cruise', max(duration - total - 17.0, 1.0)), S('stop', 10.0),
             S('cruise', 7.0)]
    return segs


def _assemble(name, description, truth, seed, grade, gnss_cfg, spec=None, vibration=None,
              mount_rpy_deg=(0.0, 0.0, 0.0), mount_known=True, clock_offset=0.0,
              dropouts=(), gaps=(), glitch_windows=(), doppler=True, null_island=None,
              info=None):
    """Record the IMU and the GNSS along ``truth`` and bundle a `Scenario`."""
    s_imu, s_gnss = _seeds(seed, 2)
    spec = spec or preset(grade)
    drop = tuple(dropouts) + tuple(gaps)
    imu = record_imu(truth, spec, s_imu, vibration=vibration, mount_rpy_deg=mount_rpy_deg,
                     clock_offset=clock_offset, dropouts=drop)
    gnss_cfg = gnss_cfg.replace(outages=tuple(gnss_cfg.outages) + tuple(gaps))
    gnss = simulate_gnss(truth, gnss_cfg, seed=s_gnss)
    if null_island is not None:
        gnss = glitches.null_island(gnss, *null_island)
    if not doppler:
        gnss = glitches.velocity_from_fixes(gnss)
    meas = measurements(gnss, gnss_cfg.lever_arm, clock_offset)
    tags = tuple(tag for tag, on in (
        ('vibration', vibration is not None), ('slip', truth.vehicle == 'rover'),
        ('clock', clock_offset != 0.0), ('mount', any(mount_rpy_deg)), ('gap', bool(gaps)),
        ('dropout', bool(dropouts)), ('fix_diff', not doppler),
        ('glitch', bool(glitch_windows))) if on)
    return Scenario(name=name, description=description, truth=truth, imu=imu, gnss=gnss,
                    measurements=meas, grade=grade, lever_arm=tuple(gnss_cfg.lever_arm),
                    mount_rpy_deg=tuple(mount_rpy_deg), mount_known=mount_known,
                    clock_offset=float(clock_offset), gaps=tuple(gaps),
                    glitches=tuple(glitch_windows), doppler=doppler, info=info or {},
                    seed=int(seed), tags=tags)


def _car_truth(seed, **kw):
    segs = car_profile(seed, **kw)
    heading = float(np.random.default_rng(np.random.SeedSequence([int(seed), 99])).uniform(
        -math.pi, math.pi))
    return generate_truth(segs, 'car', rate=IMU_RATE, heading0=heading,
                          duration=kw.get('duration', 120.0))


def car_vibration(seed):
    """Car, industrial IMU, engine vibration (idle and speed), 10 s rest, 5 Hz GNSS."""
    return _assemble('car_vibration', car_vibration.__doc__, _car_truth(seed), seed,
                     'industrial', CAR_GNSS, vibration=CAR_VIBRATION)


def car_short_rest(seed):
    """Car, consumer IMU, vibration, only 1 s at rest before driving off."""
    return _assemble('car_short_rest', car_short_rest.__doc__, _car_truth(seed, rest=1.0),
                     seed, 'consumer', CAR_GNSS, vibration=CAR_VIBRATION)


def car_time_offset(seed):
    """Car, industrial IMU, vibration; the IMU clock 0.3 s ahead of the GNSS clock."""
    return _assemble('car_time_offset', car_time_offset.__doc__, _car_truth(seed), seed,
                     'industrial', CAR_GNSS, vibration=CAR_VIBRATION, clock_offset=0.3)


def car_tilted_imu(seed):
    """Car, industrial IMU pitched 10 deg in its mount (not configured), vibration."""
    return _assemble('car_tilted_imu', car_tilted_imu.__doc__, _car_truth(seed), seed,
                     'industrial', CAR_GNSS, vibration=CAR_VIBRATION,
                     mount_rpy_deg=(0.0, 10.0, 0.0), mount_known=False)


def car_yawed_imu(seed):
    """Car, industrial IMU yawed 5 deg from the direction of travel (not configured)."""
    return _assemble('car_yawed_imu', car_yawed_imu.__doc__, _car_truth(seed), seed,
                     'industrial', CAR_GNSS, vibration=CAR_VIBRATION,
                     mount_rpy_deg=(0.0, 0.0, 5.0), mount_known=False)


def car_logging_gap(seed):
    """Car, industrial IMU: 20 s with no data at all, then slow driving (2 m/s) with turns."""
    rng = np.random.default_rng(np.random.SeedSequence([int(seed), 2323]))
    S = Segment
    sign = 1.0 if rng.random() < 0.5 else -1.0
    segs = [S('cruise', 5.0), S('accelerate', 8.0, speed=10.0), S('cruise', 15.0),
            S('turn', 8.0, turn_angle=sign * math.pi / 2), S('cruise', 15.0),
            S('turn', 8.0, turn_angle=-sign * math.pi / 3), S('cruise', 10.0),
            S('accelerate', 8.0, speed=2.0), S('cruise', 25.0),
            S('turn', 15.0, turn_angle=sign * math.pi / 2), S('cruise', 20.0),
            S('turn', 15.0, turn_angle=-sign * math.pi / 2), S('cruise', 8.0)]
    truth = generate_truth(segs, 'car', rate=IMU_RATE,
                           heading0=float(rng.uniform(-math.pi, math.pi)))
    return _assemble('car_logging_gap', car_logging_gap.__doc__, truth, seed, 'industrial',
                     CAR_GNSS, vibration=CAR_VIBRATION, gaps=((75.0, 95.0),))


def stand_then_drive(seed):
    """Car, industrial IMU, engine idling: stands 120 s, then drives 60 s."""
    truth = _car_truth(seed, rest=5.0, stand=115.0, duration=180.0)
    return _assemble('stand_then_drive', stand_then_drive.__doc__, truth, seed, 'industrial',
                     CAR_GNSS, vibration=CAR_VIBRATION)


def _rover_spec():
    """Make a consumer IMU with the issue's rover's gyro bias: 600 deg/h per axis (~1000 total)."""
    return dataclasses.replace(preset('consumer'), gyro_bias_turn_on=600.0)


def rover_hills(seed):
    """Skid-steer rover at 0.4 m/s, slip, +-12 deg terrain, consumer IMU ~1000 deg/h, 1 s rest."""
    truth, info = rover_truth(seed, rate=IMU_RATE)
    return _assemble('rover_hills', rover_hills.__doc__, truth, seed, 'consumer', ROVER_GNSS,
                     spec=_rover_spec(), vibration=ROVER_VIBRATION, info=info)


def rover_offset(seed):
    """Make the hills rover with the IMU clock 4.6 s ahead, GNSS velocity from fix differences."""
    truth, info = rover_truth(seed, rate=IMU_RATE)
    return _assemble('rover_offset', rover_offset.__doc__, truth, seed, 'consumer', ROVER_GNSS,
                     spec=_rover_spec(), vibration=ROVER_VIBRATION, clock_offset=4.6,
                     doppler=False, info=info)


# the glitches, on the true clock; each (t, kind) list is the same parked and driving
def _glitch_plan(rate):
    plan = [glitches.spike(40.0, (500.0, 500.0, 0.0), rate),          # |707| m horizontal
            glitches.spike(82.0, (30.0, 0.0, 0.0), rate),             # after the dropout
            glitches.step(110.0, 10.0, (0.0, 50.0, 0.0))]
    windows = ((40.0, 41.0, 'spike 707 m'), (82.0, 83.0, 'spike 30 m after 1 s IMU dropout'),
               (110.0, 120.0, 'step 50 m for 10 s'), (140.0, 155.0, 'null island 15 s'))
    return plan, windows


def parked_glitches(seed):
    """Parked car, engine idling, consumer IMU, 1 Hz GNSS: spike, dropout+spike, step, (0,0,0)."""
    rng = np.random.default_rng(np.random.SeedSequence([int(seed), 31]))
    truth = generate_truth([], 'car', duration=180.0, rate=IMU_RATE,
                           heading0=float(rng.uniform(-math.pi, math.pi)))
    plan, windows = _glitch_plan(PARKED_GNSS.rate)
    return _assemble('parked_glitches', parked_glitches.__doc__, truth, seed, 'consumer',
                     PARKED_GNSS.replace(steps=tuple(plan)), vibration=CAR_VIBRATION,
                     dropouts=((80.5, 81.5),), glitch_windows=windows,
                     null_island=(140.0, 155.0))


def drive_glitches(seed):
    """Car driving, industrial IMU, 5 Hz GNSS, the same glitches as parked_glitches."""
    plan, windows = _glitch_plan(CAR_GNSS.rate)
    return _assemble('drive_glitches', drive_glitches.__doc__,
                     _car_truth(seed, duration=180.0), seed, 'industrial',
                     CAR_GNSS.replace(steps=tuple(plan)), vibration=CAR_VIBRATION,
                     dropouts=((80.5, 81.5),), glitch_windows=windows,
                     null_island=(140.0, 155.0))


def car_correlated_fixes(seed):
    """Car, consumer IMU, 300 s, 1 Hz fixes: 2 m white (reported) + 1 m 60 s Gauss-Markov."""
    gnss = CAR_GNSS.replace(rate=1.0, sigma_h=2.0, sigma_v=3.0, gm_sigma_h=1.0, gm_sigma_v=1.5,
                            gm_time=60.0)
    return _assemble('car_correlated_fixes', car_correlated_fixes.__doc__,
                     _car_truth(seed, duration=300.0), seed, 'consumer', gnss,
                     vibration=CAR_VIBRATION)


SCENARIOS = {f.__name__: f for f in (
    car_vibration, car_short_rest, car_time_offset, car_tilted_imu, car_yawed_imu,
    car_logging_gap, stand_then_drive, rover_hills, rover_offset, parked_glitches,
    drive_glitches, car_correlated_fixes)}


def names():
    """Every scenario name, in table order."""
    return list(SCENARIOS)


def build(name, seed=0):
    """Build scenario ``name`` for ``seed`` (a `Scenario`)."""
    try:
        return SCENARIOS[name](seed)
    except KeyError:
        raise ValueError(f'unknown scenario {name!r}; choose one of {names()}') from None
