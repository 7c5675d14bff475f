"""
The registry's filter keys: filter, start-up, vehicle constraints, adaptation, gates.

Also the mounting, the time offset, the vehicle kind and the fix-error correlation.

Declarations only; `gnss_ins_fusion.core.params` assembles the registry and says which
programs read them.
"""

from gnss_ins_fusion.core.param_spec import ParamSpec

# the measurement kinds, each with its gate.<kind>.* keys
KINDS = ('gnss_pos', 'gnss_vel', 'gnss_raw', 'nhc', 'zupt', 'zaru', 'odom', 'attitude',
         'heading')
_ROBUST = ('none', 'huber', 'igg3')
# vehicle.kind: the value of each switch left unset (None) for each kind
VEHICLE_SWITCHES = {'ground': {'nhc.enable': True, 'zupt.enable': True},
                    'pedestrian': {'nhc.enable': False, 'zupt.enable': True},
                    'free': {'nhc.enable': False, 'zupt.enable': False}}

FILTER_SPECS = [
    ParamSpec('filter.cov_interval', 0.1, 's',
              'covariance propagation interval (accumulated transition matrix)', 1e-4, 1.0),
    ParamSpec('filter.max_delay', 1.0, 's',
              'latest arrival of a measurement still applied at its own time', 0, 10),
    ParamSpec('filter.imu_gap_warn', 0.05, 's',
              'IMU intervals longer than this are counted as gaps (imu_gap) and reported; '
              "set it above your IMU's own sample interval", 1e-3, 60),
    ParamSpec('filter.max_imu_gap', 0.5, 's',
              'IMU gap beyond which the interval is bridged with the last rates (counted)',
              1e-3, 60),
    ParamSpec('filter.imu_max_rate', 35.0, 'rad/s',
              'IMU samples with a larger angular rate are rejected as corrupt (2000 deg/s)',
              0.1, 1e4),
    ParamSpec('filter.imu_max_accel', 1600.0, 'm/s^2',
              'IMU samples with a larger specific force are rejected as corrupt (163 g)',
              1.0, 1e6),
    ParamSpec('filter.imu_gap_reset', 5.0, 's',
              'IMU gap beyond which the engine resets and aligns again', 1e-3, 3600),
    ParamSpec('filter.time_jump_reset', 1.0, 's',
              'IMU stamps going back by more than this reset the engine (a restarted clock); '
              'smaller steps back are rejected as out of order', 1e-3, 1e6),
    ParamSpec('filter.nis_window', 10, '-',
              'window of accepted position fixes whose mean NIS tests the filter for '
              'overconfidence; above its chi-square bound the covariance is inflated (0: off)',
              0, 1000),
    ParamSpec('filter.reset_after_rejections', 10, '-',
              'after this many consecutive rejected position fixes the position is reset to '
              'the fix (raw epochs: their single-point solution); if the rejections go on for '
              'as many again, the engine aligns again (0: never)', 0, 1000),
    ParamSpec('filter.max_lead', 2.0, 's',
              'measurements stamped further ahead of the latest IMU sample are rejected (a '
              'wrong clock), not queued; position fixes that stay this far ahead or behind '
              'it realign the GNSS clock (gnss_clock_realigned)', 0.01, 3600),
    ParamSpec('filter.max_speed', 1000.0, 'm/s',
              'a navigation state faster than this is not physical: the engine aligns again',
              1.0, 1e5),
    ParamSpec('init.static_duration', 5.0, 's',
              'rest needed for gyrocompassing (levelling needs 0.5 s of rest, or none: '
              'levelling in motion)', 0.1, 600),
    ParamSpec('init.min_speed', 0.1, 'm/s',
              'floor of the speed at which the GNSS course may give the heading (creeping or '
              'turning on the spot, the course is not the heading); the test is the course '
              'sigma over several epochs (init.max_heading_sigma_deg), not the speed', 0, 100),
    ParamSpec('init.heading_deg', None, 'deg',
              'known initial heading, clockwise from true north (None: unknown)', -360, 360),
    ParamSpec('init.heading_sigma_deg', 3.0, 'deg',
              'sigma of a heading from GNSS velocity or from init.heading_deg', 0.01, 180),
    ParamSpec('init.max_heading_sigma_deg', 10.0, 'deg',
              'start from a GNSS course only when its sigma is below this', 0.1, 90),
    ParamSpec('init.gyrocompass', 'auto', '-',
              'heading by gyrocompassing: auto uses it when the grade allows', choices=(
                  'auto', 'on', 'off')),
    ParamSpec('init.gyrocompass_max_sigma_deg', 2.0, 'deg',
              'auto gyrocompassing only if its expected heading sigma is below this', 0, 90),
    ParamSpec('init.tilt_sigma_deg', 3.0, 'deg', 'roll/pitch sigma without static levelling',
              0.01, 90),
    ParamSpec('nhc.enable', None, 'bool',
              'non-holonomic constraint: no lateral or vertical velocity of the vehicle '
              '(true or false; unset: from vehicle.kind, on for ground)',
              value_type='bool'),
    ParamSpec('nhc.sigma_lateral', 0.1, 'm/s',
              'NHC lateral velocity sigma (slip, a contact point off the IMU): the '
              "innovations' std was 0.045 m/s on a real car, 0.022 on a slipping skid-steer "
              'rover (simulated): per update NIS/dof 0.19 and 0.05, room for their time '
              'correlation', 1e-4, 10),
    ParamSpec('nhc.sigma_vertical', 0.1, 'm/s',
              'NHC vertical velocity sigma (suspension, road): 0.070 m/s on the real car, '
              'NIS/dof 0.47', 1e-4, 10),
    ParamSpec('nhc.interval', 0.1, 's', 'NHC update interval', 1e-3, 10),
    ParamSpec('nhc.lever_arm', [0.0, 0.0, 0.0], 'm',
              'NHC contact point relative to the IMU, vehicle frame FRD', -100, 100, length=3),
    ParamSpec('odom.sigma_speed', None, 'm/s',
              'wheel-odometry speed sigma; unset: from the message twist covariance', 1e-4, 10),
    ParamSpec('odom.sigma_speed_rel', 0.02, '-',
              'speed sigma proportional to the speed (wheel slip, radius error), added in '
              'quadrature: message covariances rarely carry it', 0.0, 1.0),
    ParamSpec('odom.use_yaw_rate', True, 'bool',
              'use the odometry yaw rate (off for skid-steer robots, whose yaw rate slips)'),
    ParamSpec('odom.lever_arm', [0.0, 0.0, 0.0], 'm',
              'wheel (axle-centre) point the odometry speed refers to, relative to the IMU, '
              'vehicle frame FRD',
              -100, 100, length=3),
    # --- wheel-odometry scale factor as an error state (ODOSF, issue 15 item 6) ---
    ParamSpec('states.odom_scale', True, 'bool',
              'estimate the wheel-odometry scale factor k (speed read = (1 + k) x true, the '
              'rolling-radius error) as a filter state; only with input.use_wheel_odom '
              '(core.engine.odo_scale)'),
    ParamSpec('odom.scale_sigma', 0.02, '-',
              'initial sigma of the odometry scale factor (a tyre radius known to 2 %)',
              1e-5, 0.5),
    ParamSpec('odom.scale_random_walk', 1e-4, '1/sqrt(s)',
              'random walk of the odometry scale factor (tyre wear, pressure, load; 1e-4: '
              '0.6 % in an hour; 0: a random constant)', 0.0, 0.1),
    ParamSpec('ahrs.enable', False, 'bool',
              'use the orientation in sensor_msgs/Imu when its covariance says it is valid'),
    ParamSpec('ahrs.heading_only', True, 'bool', 'use only the AHRS yaw (roll/pitch ignored)'),
    ParamSpec('ahrs.declination_deg', 0.0, 'deg',
              'magnetic declination, positive east (true = magnetic + declination)', -180, 180),
    ParamSpec('ahrs.yaw_offset_deg', 0.0, 'deg', 'extra AHRS yaw offset, added like the '
              'declination', -180, 180),
    ParamSpec('ahrs.max_sigma_deg', 10.0, 'deg',
              'ignore the AHRS orientation when its sigma exceeds this', 0.001, 180),
    ParamSpec('zupt.enable', None, 'bool',
              'zero-velocity and zero-rate updates when static (true or false; unset: from '
              'vehicle.kind, on for ground and pedestrian)', value_type='bool'),
    ParamSpec('zupt.sigma_velocity', 0.01, 'm/s', 'ZUPT velocity sigma', 1e-5, 1),
    ParamSpec('zupt.sigma_rate', 1e-3, 'rad/s', 'ZARU angular-rate sigma', 1e-7, 1),
    ParamSpec('zupt.interval', 0.2, 's', 'ZUPT/ZARU update interval while static', 1e-3, 10),
    ParamSpec('zupt.max_speed', 0.5, 'm/s',
              'ZUPT only while the estimated speed is below this', 0.01, 10),
    ParamSpec('zupt.accel_tol', 0.05, 'm/s^2',
              'ZUPT only while the compensated IMU senses less acceleration than this', 1e-3, 10),
    ParamSpec('zupt.window', 0.5, 's', 'stationary detector window', 0.02, 10),
    ParamSpec('zupt.accel_std', 0.05, 'm/s^2',
              'lowest stationary-detector accel-magnitude std threshold (the threshold is '
              'zupt.quiet_factor x the quiet level of the data itself, within this and '
              'zupt.accel_std_max)', 1e-4, 10),
    ParamSpec('zupt.gyro_std', 0.005, 'rad/s',
              'lowest stationary-detector gyro-magnitude std threshold (as zupt.accel_std)',
              1e-6, 10),
    # --- adaptive process noise, lock-out and reset plausibility (issue 15, items 2-3) ---
    ParamSpec('adapt.enable', True, 'bool',
              'adapt the IMU white noise (VRW, ARW) to the innovations: Q x lambda, '
              'lambda in [1, adapt.max_scale] from the windowed NIS/dof '
              '(core.filter.adaptive)'),
    ParamSpec('adapt.drivers', 'gnss', '-',
              'measurement kinds whose windowed NIS drives lambda: gnss (position, velocity '
              'and raw), gnss_vel (velocity only) or gnss_nhc (gnss and NHC)',
              choices=('gnss', 'gnss_vel', 'gnss_nhc')),
    ParamSpec('adapt.max_scale', 25.0, '-',
              'largest scale of the white-noise densities (variance; 25 = 5x the sigma)',
              1.0, 1e4),
    ParamSpec('adapt.window', 30.0, 's', 'NIS window (also eng.health.nis_window)', 1.0, 600),
    ParamSpec('adapt.interval', 5.0, 's',
              'lambda changes at most this often; the measurements of the first interval '
              'after a change are not used to judge it (settling)', 0.1, 600),
    ParamSpec('adapt.doubling_time', 10.0, 's',
              'rate limit: lambda doubles (or halves) at most once in this time', 0.1, 3600),
    ParamSpec('adapt.min_samples', 20, '-',
              'measurements of a kind in the window needed before it drives lambda', 1, 10000),
    ParamSpec('adapt.nis_high', 1.5, '-', 'windowed NIS/dof above which lambda grows',
              1.0, 100),
    ParamSpec('adapt.nis_low', 0.7, '-',
              'windowed NIS/dof below which lambda decays toward 1', 0.01, 1.0),
    ParamSpec('lockout.enable', True, 'bool',
              'detect the sustained rejection of a measurement kind (GNSS velocity, NHC, '
              'odometry, AHRS): inflate its states, then align again'),
    ParamSpec('lockout.window', 5.0, 's', 'window of the rejection share', 0.1, 600),
    ParamSpec('lockout.reject_share', 0.8, '-',
              'share of the window rejected that counts as a lock-out', 0.05, 1.0),
    ParamSpec('lockout.min_rejections', 10, '-',
              'rejections in the window needed for a lock-out by share (a kind rejected in '
              'a row for a whole window, at least three times, is locked out too)', 1, 10000),
    ParamSpec('filter.reset_confirm_time', 20.0, 's',
              'a position reset onto fixes that stepped away from the INS track (a jump the '
              'INS did not make) waits until they agree for this long; fixes that drift away '
              'consistently with an INS velocity error are followed at once', 0.0, 3600),
    # --- IMU-to-vehicle mounting and IMU-GNSS time offset (issue 15 items 4 and 7) ---
    ParamSpec('states.mounting', True, 'bool',
              'estimate the IMU-to-vehicle mounting (pitch, yaw; roll with '
              'mount.estimate_roll) online when NHC or wheel odometry is used (NHC: on by '
              'default, vehicle.kind ground)'),
    ParamSpec('mount.rpy_deg', [0.0, 0.0, 0.0], 'deg',
              'IMU roll, pitch, yaw in the vehicle frame (FRD, x along the direction of '
              'travel), after input.imu_mount_rpy_deg: the mounting NHC and wheel odometry '
              'use, and the start value of the estimate', -180, 180, length=3),
    ParamSpec('mount.estimate_roll', False, 'bool',
              'also estimate the mounting roll (observable only through lever arms in turns)'),
    ParamSpec('mount.roll_sigma_deg', 2.0, 'deg', 'initial mounting roll sigma', 0.01, 45),
    ParamSpec('mount.pitch_sigma_deg', 5.0, 'deg', 'initial mounting pitch sigma', 0.01, 45),
    ParamSpec('mount.yaw_sigma_deg', 5.0, 'deg', 'initial mounting yaw sigma', 0.01, 45),
    ParamSpec('mount.random_walk', 0.5, 'deg/sqrt(h)',
              'random walk of the mounting angles (a mount that settles or flexes)', 0, 100),
    # mounting yaw in the wrong quadrant (issue 15 item 7: an IMU mounted backwards, sideways)
    ParamSpec('mount.yaw_check', True, 'bool',
              'detect a mounting yaw more than 45 deg off (INS against GNSS acceleration, '
              'the vehicle-frame velocity) and re-seed it, restarting the filter (counted '
              'mount_yaw_reseeded, /diagnostics mount_yaw_check)'),
    ParamSpec('gnss.time_offset', 0.0, 's',
              'IMU clock minus GNSS clock: every GNSS stamp is used as t_imu = t_gnss + '
              'this (e.g. 4.6 when the IMU clock runs 4.6 s ahead)', -1e4, 1e4),
    ParamSpec('gnss.time_offset_estimate', 'apply', '-',
              'online estimate of the offset left after gnss.time_offset (GNSS course '
              'against IMU yaw, windowed): off, report it, or apply it when confident',
              choices=('off', 'report', 'apply')),
    ParamSpec('gnss.time_offset_window', 60.0, 's',
              'length of the window of GNSS course samples the estimate uses', 10, 3600),
    ParamSpec('gnss.time_offset_search', 10.0, 's',
              'largest offset the estimate searches, either sign', 0.1, 100),
    ParamSpec('gnss.time_offset_apply_sigma', 0.05, 's',
              'apply the estimate only when its sigma is below this and it is over 4 sigma '
              'and 3 times this', 1e-4, 10),
    # --- IMU-GNSS time offset as an error state of the filter (issue 15 item 4) ---
    ParamSpec('states.time_offset', False, 'bool',
              'estimate the IMU-GNSS time offset left after gnss.time_offset (and the online '
              'course estimate) as a filter state, observed through the GNSS position '
              '(H = antenna velocity) and velocity (H = acceleration); loose coupling, '
              'not with states.lever_arm (an arm l_x at a steady speed u reads as l_x / u)'),
    ParamSpec('gnss.time_offset_sigma', 0.2, 's',
              'sigma of the offset left after gnss.time_offset while the online estimate '
              'has none: the initial sigma of the time-offset state, and speed x it in the '
              'effective R of a fix', 1e-4, 10),
    ParamSpec('gnss.time_offset_random_walk', 1e-3, 's/sqrt(s)',
              'random walk of the time-offset state (a drifting or jittering clock)', 0, 1),
    # --- the time-offset state seeded by the online estimate's first correction (issue 15) ---
    ParamSpec('gnss.time_offset_seed_state', True, 'bool',
              'with gnss.time_offset_estimate: apply and no states.time_offset, lay out the '
              'time-offset state frozen (a 0.1 ms sigma, no random walk) until the online '
              'estimate applies a correction, then refine what that left in the filter '
              '(from the variance of that correction); loose coupling, not with states.lever_arm'),
    # start-up and stationary detection (issue 15): thresholds from the data's quiet level
    ParamSpec('zupt.quiet_factor', 3.0, '-',
              'stationary-detector thresholds: this times the smallest windowed std of the '
              'last 2 minutes (the quiet level of the data itself)', 1.0, 100),
    ParamSpec('zupt.accel_std_max', 0.3, 'm/s^2',
              'highest accel std threshold: engine vibration at rest (0.04-0.15 on real cars) '
              'stays below it, a slow robot in motion (0.47 and up on the Husky bag) above',
              1e-3, 10),
    ParamSpec('zupt.gyro_std_max', 0.02, 'rad/s',
              'highest gyro std threshold: vibration at rest stays below it', 1e-5, 10),
    # --- vehicle kind: the constraints a default run uses (issue 15, defaults must work) ---
    ParamSpec('vehicle.kind', 'ground', '-',
              'what carries the IMU, for the switches left unset: ground (a wheeled car, '
              'rover or robot: nhc.enable and zupt.enable on, hence the mounting states), '
              'pedestrian (zupt.enable only, and the GNSS course is not taken for the '
              'heading at the start: a body-worn or handheld IMU does not point where its '
              'wearer walks), free (neither: drones, boats, handheld, the behaviour before '
              'this key); an explicit nhc.enable or zupt.enable wins',
              choices=tuple(VEHICLE_SWITCHES)),
    # --- correlated GNSS position errors: whiteness test, effective R (issue 15 item 2) ---
    ParamSpec('fixcorr.enable', False, 'bool',
              'inflate the GNSS position R by the correlated share of the fix errors learned '
              'from the open-loop residuals (the fixes count as fewer independent samples; '
              'core.filter.whiteness); off: the share is still learned and reported, and '
              '/diagnostics WARNs while it is not applied (off by default: learned late, it '
              'moved the Husky track 4 m and cost RMSE on drive slices; see the README)'),
    ParamSpec('fixcorr.time_constant', 60.0, 's',
              'correlation time of the Gauss-Markov part of the fix errors (multipath, '
              'atmosphere)',
              1.0, 3600),
    ParamSpec('fixcorr.window', 600.0, 's',
              'window of fixes for the whiteness test and the correlated share', 30.0, 7200),
    ParamSpec('fixcorr.interval', 10.0, 's', 'the statistics are evaluated this often',
              0.1, 600),
    ParamSpec('fixcorr.lags', 10, '-', 'lags of the whiteness (portmanteau) test', 1, 100),
    ParamSpec('fixcorr.min_fixes', 60, '-', 'fixes in the window before anything is judged',
              10, 100000),
    ParamSpec('fixcorr.min_share', 0.05, '-',
              'smallest correlated share of the reported variance that counts', 0.0, 10),
    ParamSpec('fixcorr.prior_share', 0.0, '-',
              'correlated share of the reported fix variance taken until the data tell '
              '(0: none; 0.2 for 2 m white + 1 m correlated single-point fixes with their '
              'marginal covariance)', 0.0, 10),
    ParamSpec('fixcorr.max_inflation', 100.0, '-', 'largest R inflation factor', 1.0, 1e4),
    # --- correlated GNSS position errors as filter states (GPOS, core.filter.fix_error) ---
    ParamSpec('fixcorr.states', 'adapt', '-',
              'carry the correlated part of the GNSS position fix error as 3 Gauss-Markov '
              'states (N, E, D; correlation time fixcorr.time_constant) observed by every '
              'single-point fix: never (the fixes taken as white), adapt (the share of the '
              'reported variance they carry measured online from the fixes against the GNSS '
              'velocity, core.filter.fix_share; 0, white, without a usable velocity), '
              'detect (the fixed share once the whiteness test of the innovations fires: '
              'it also fires on unmodelled INS errors), always (the fixed share from the '
              'start); the R inflation of fixcorr.enable is not applied to a fix that sees '
              'them',
              choices=('never', 'adapt', 'detect', 'always')),
    ParamSpec('fixcorr.state_share', 0.2, '-',
              'share of the reported fix variance carried by the Gauss-Markov states; the '
              'rest is the white R of the update (0.2: 2 m white + 1 m correlated '
              'single-point fixes with their marginal covariance)', 0.0, 0.95),
    ParamSpec('fixcorr.state_min_sigma', 0.3, 'm',
              'fixes whose reported horizontal sigma is below this (RTK, nearly white at cm) '
              'are taken as white and do not see the states', 0.0, 100.0),
    # --- correlated GNSS fix errors: the share measured online (core.filter.fix_share) ---
    ParamSpec('fixcorr.prior_sigma', 0.1, '-',
              'fixcorr.states adapt: sigma of the prior share fixcorr.state_share (the '
              'correlated hypothesis; the measured share is its posterior mean)', 1e-3, 10.0),
    ParamSpec('fixcorr.max_share', 0.5, '-',
              'fixcorr.states adapt: largest share of the reported fix variance carried by '
              'the Gauss-Markov states', 0.0, 0.95),
    ParamSpec('fixcorr.prior_white', 0.5, '-',
              'fixcorr.states adapt: prior probability that the fixes are white (share 0); '
              'the rest spread over the shares as N(fixcorr.state_share, fixcorr.prior_sigma)',
              0.0, 1.0),
] + [
    spec for k in KINDS for spec in (
        ParamSpec(f'gate.{k}.p_false_alarm', 1e-3 if k.startswith('gnss') else 1e-4, '-',
                  f'{k}: chi-square gate false-alarm probability (0: no gate)', 0, 0.5),
        ParamSpec(f'gate.{k}.robust', 'none', '-',
                  f'{k}: robust weighting instead of hard rejection', choices=_ROBUST))
]
