# gnss-ins-fusion stack: fusion_node and integrity_monitor from one file; generated
# (python -m gnss_ins_fusion.apps.config_doc stack > config/stack.yaml).  Units in [].
# What both nodes read (the GNSS models, the integrity settings, shared inputs):
/**:
  ros__parameters:
    gnss:
      lever_arm: [0.0, 0.0, 0.0]  # [m] GNSS antenna position relative to the IMU, measured in the vehicle frame (FRD, after input.imu_mount_rpy_deg): turned into the IMU axes by the mounting estimate (states.lever_arm: in the IMU axes); range [-100, 100]; 3 values
      lever_arm_sigma: 0.1  # [m] initial lever-arm sigma (lever-arm states); range [0, 10]
      mode: loose  # [-] loose: position/velocity fixes; tight: pseudoranges and rates (adds the receiver clock states); one of ['loose', 'tight']
      time_offset: 0.0  # [s] IMU clock minus GNSS clock: every GNSS stamp is used as t_imu = t_gnss + this (e.g. 4.6 when the IMU clock runs 4.6 s ahead); range [-10000, 10000]
      time_offset_estimate: apply  # [-] online estimate of the offset left after gnss.time_offset (GNSS course against IMU yaw, windowed): off, report it, or apply it when confident; one of ['off', 'report', 'apply']
      time_offset_window: 60.0  # [s] length of the window of GNSS course samples the estimate uses; range [10, 3600]
      time_offset_search: 10.0  # [s] largest offset the estimate searches, either sign; range [0.1, 100]
      time_offset_apply_sigma: 0.05  # [s] apply the estimate only when its sigma is below this and it is over 4 sigma and 3 times this; range [0.0001, 10]
      time_offset_sigma: 0.2  # [s] sigma of the offset left after gnss.time_offset while the online estimate has none: the initial sigma of the time-offset state, and speed x it in the effective R of a fix; range [0.0001, 10]
      time_offset_random_walk: 0.001  # [s/sqrt(s)] random walk of the time-offset state (a drifting or jittering clock); range [0, 1]
      time_offset_seed_state: true  # [bool] with gnss.time_offset_estimate: apply and no states.time_offset, lay out the time-offset state frozen (a 0.1 ms sigma, no random walk) until the online estimate applies a correction, then refine what that left in the filter (from the variance of that correction); loose coupling, not with states.lever_arm
    tight:
      systems: G  # [-] GNSS systems used in tight mode; the first is the clock reference, each other one gets an inter-system-bias state; one of ['G', 'E', 'C', 'GE', 'GC', 'GJ', 'EC', 'GEC', 'GEJ', 'GCJ', 'GECJ']
      elevation_mask_deg: 10.0  # [deg] satellites below are not used; range [0, 60]
      code_sigma_zenith: 1.0  # [m] pseudorange sigma at zenith where the table gives none (grows as 1/sin el); range [0.01, 100]
      rate_sigma_zenith: 0.1  # [m/s] pseudorange-rate sigma at zenith where the table gives none; range [0.001, 10]
      use_rate: true  # [bool] use the pseudorange rates (Doppler)
      iono_model_error: 0.5  # [-] ionosphere model error as a fraction of the modelled delay (1 sigma; Klobuchar removes about half); range [0, 2]
      tropo_model_error: 0.3  # [m] troposphere model error, scaled by 1/(sin el + 0.1) (1 sigma); range [0, 10]
      error_correlation_time: 120.0  # [s] correlation time of the atmosphere model errors: their variance is inflated by (1 + phi)/(1 - phi), phi = exp(-epoch_interval / this) (0: white); range [0, 3600]
      code_slow_share: 0.5  # [-] share of the code noise variance that varies slowly (multipath) rather than white: the integrity tests expect the filter to follow it (0: all white); range [0, 1]
      epoch_interval: 1.0  # [s] the receiver measurement interval; range [0.01, 60]
      clock_jump_m: 1000.0  # [m] a common pseudorange offset above this is a receiver clock jump, absorbed into the clock state (0: never); range [0, 1e+09]
    integrity:
      enable: false  # [bool] screen raw GNSS epochs in the engine: chi-square test, exclusion, windowed ramp test, protection levels (gnss.mode tight)
      p_fa: 1.0e-05  # [-] false-alarm probability per epoch; range [1e-12, 0.1]
      p_md: 0.001  # [-] missed-detection probability (protection levels); range [1e-12, 0.5]
      integrity_risk: 1.0e-07  # [-] fault-free share of the integrity risk (protection levels); range [1e-15, 0.1]
      max_exclusions: 1  # [-] satellites excluded per epoch at most; range [0, 10]
      ramp_window_short: 30.0  # [s] short window of the slow-ramp test (AIME-style windowed mean of each satellite's normalised innovations; 0: off); range [0, 3600]
      ramp_window_long: 60.0  # [s] long window of the slow-ramp test (0: off); range [0, 3600]
      ramp_p_fa: 1.0e-05  # [-] false-alarm probability of each windowed ramp test; range [1e-12, 0.1]
      ramp_correlation_time: 30.0  # [s] correlation time of the slowly varying share of the normalised innovations (multipath, atmosphere model errors), for the variance of the ramp test's windowed mean; 0 treats them as white, which makes the test false-alarm; range [0, 3600]
      ramp_correlated_share: 0.5  # [-] share of the normalised innovations' variance that is correlated (their autocorrelation at one epoch); measure both on fault-free data (on the simulator: 0.47 at 1 s, 0.24 at 20 s); range [0, 1]
      max_rejection_time: 10.0  # [s] when every GNSS epoch has been rejected whole (failed fixes, or raw epochs exclusion could not repair) for this long, the next is passed on with an alert: the INS prediction is then the likelier fault (0: never); range [0, 86400]
      hal: 40.0  # [m] horizontal alert limit; range [0.1, 10000]
      val: 50.0  # [m] vertical alert limit; range [0.1, 10000]
      max_speed: 70.0  # [m/s] NavSatFix jump test without an INS prediction: a step between two fixes longer than this speed allows is a jump; range [0.1, 10000]
    input:
      default_fix_sigma_m: [5.0, 10.0]  # [m] horizontal, vertical sigma for fixes with unknown covariance; range [0.001, 10000]; 2 values
      nav_file: ''  # [path] RINEX navigation file: satellite orbits and clocks in gnss.mode tight when the observation table carries none
    topics:
      fix: gnss/fix  # [-] sensor_msgs/NavSatFix input (gnss.mode loose)
      observations: gnss/observations  # [-] GNSS observation table input, sensor_msgs/PointCloud2 (gnss.mode tight)
    output:
      diagnostics_rate: 1.0  # [Hz] /diagnostics rate; range [0.01, 1000] (read by fusion_node, integrity_monitor, replay)
# the filter:
fusion_node:
  ros__parameters:
    imu:
      grade: industrial  # [-] IMU grade preset for noise and initial biases; one of ['consumer', 'industrial', 'tactical', 'navigation', 'perfect']
      # arw: 0.15  # [deg/sqrt(h)] gyro angle random walk (None: preset); range [0, 100] (default: from imu.grade; industrial shown)
      # vrw: 0.03  # [m/s/sqrt(h)] accel velocity random walk (None: preset); range [0, 100] (default: from imu.grade; industrial shown)
      # gyro_bias_instability: 2.0  # [deg/h] gyro bias Gauss-Markov sigma (None: preset); range [0, 100000] (default: from imu.grade; industrial shown)
      # gyro_bias_corr_time: 1000.0  # [s] gyro bias correlation time, inf = random constant (None: preset); range [0.001, inf] (default: from imu.grade; industrial shown)
      # gyro_bias_turn_on: 30.0  # [deg/h] initial gyro bias sigma (None: preset); range [0, 1e+06] (default: from imu.grade; industrial shown)
      # accel_bias_instability: 0.01  # [mg] accel bias Gauss-Markov sigma (None: preset); range [0, 1000] (default: from imu.grade; industrial shown)
      # accel_bias_corr_time: 1000.0  # [s] accel bias correlation time (None: preset); range [0.001, inf] (default: from imu.grade; industrial shown)
      # accel_bias_turn_on: 2.0  # [mg] initial accel bias sigma (None: preset); range [0, 10000] (default: from imu.grade; industrial shown)
      # gyro_scale_factor: 500.0  # [ppm] gyro scale-factor sigma (None: preset); range [0, 1e+06] (default: from imu.grade; industrial shown)
      # accel_scale_factor: 500.0  # [ppm] accel scale-factor sigma (None: preset); range [0, 1e+06] (default: from imu.grade; industrial shown)
      # gyro_range:  # [deg/s] gyro measurement range: a sample at it on any axis is saturated (flagged, its unknown excess added to the attitude covariance); None: unknown, then a value repeated exactly above 3 rad/s is taken as the rail; range [1, 100000] (default: unset)
      # accel_range:  # [g] accelerometer measurement range (saturation, as imu.gyro_range; None: a value repeated exactly above 2 g is taken as the rail); range [0.1, 10000] (default: unset)
    states:
      # scale_factors:  # [bool] estimate gyro and accel scale factors (true or false; unset: on when the gyro scale-factor sigma, imu.gyro_scale_factor or the grade preset, is at least 1000 ppm: the consumer grade, whose 3000 ppm leave 0.3 deg of heading error after a 120 deg turn) (default: unset)
      lever_arm: false  # [bool] estimate the GNSS antenna lever arm
      clock: false  # [bool] receiver clock bias and drift states
      odom_scale: true  # [bool] estimate the wheel-odometry scale factor k (speed read = (1 + k) x true, the rolling-radius error) as a filter state; only with input.use_wheel_odom (core.engine.odo_scale)
      mounting: true  # [bool] estimate the IMU-to-vehicle mounting (pitch, yaw; roll with mount.estimate_roll) online when NHC or wheel odometry is used (NHC: on by default, vehicle.kind ground)
      time_offset: false  # [bool] estimate the IMU-GNSS time offset left after gnss.time_offset (and the online course estimate) as a filter state, observed through the GNSS position (H = antenna velocity) and velocity (H = acceleration); loose coupling, not with states.lever_arm (an arm l_x at a steady speed u reads as l_x / u)
    clock:
      h0: 2.0e-19  # [-] receiver oscillator Allan coefficient h_0 (white frequency noise; TCXO 2e-19); range [0, 1e-15]
      h_2: 2.0e-20  # [-] receiver oscillator Allan coefficient h_-2 (random-walk frequency; TCXO 2e-20); range [0, 1e-15]
    filter:
      cov_interval: 0.1  # [s] covariance propagation interval (accumulated transition matrix); range [0.0001, 1]
      max_delay: 1.0  # [s] latest arrival of a measurement still applied at its own time; range [0, 10]
      imu_gap_warn: 0.05  # [s] IMU intervals longer than this are counted as gaps (imu_gap) and reported; set it above your IMU's own sample interval; range [0.001, 60]
      max_imu_gap: 0.5  # [s] IMU gap beyond which the interval is bridged with the last rates (counted); range [0.001, 60]
      imu_max_rate: 35.0  # [rad/s] IMU samples with a larger angular rate are rejected as corrupt (2000 deg/s); range [0.1, 10000]
      imu_max_accel: 1600.0  # [m/s^2] IMU samples with a larger specific force are rejected as corrupt (163 g); range [1, 1e+06]
      imu_gap_reset: 5.0  # [s] IMU gap beyond which the engine resets and aligns again; range [0.001, 3600]
      time_jump_reset: 1.0  # [s] IMU stamps going back by more than this reset the engine (a restarted clock); smaller steps back are rejected as out of order; range [0.001, 1e+06]
      nis_window: 10  # [-] window of accepted position fixes whose mean NIS tests the filter for overconfidence; above its chi-square bound the covariance is inflated (0: off); range [0, 1000]
      reset_after_rejections: 10  # [-] after this many consecutive rejected position fixes the position is reset to the fix (raw epochs: their single-point solution); if the rejections go on for as many again, the engine aligns again (0: never); range [0, 1000]
      max_lead: 2.0  # [s] measurements stamped further ahead of the latest IMU sample are rejected (a wrong clock), not queued; position fixes that stay this far ahead or behind it realign the GNSS clock (gnss_clock_realigned); range [0.01, 3600]
      max_speed: 1000.0  # [m/s] a navigation state faster than this is not physical: the engine aligns again; range [1, 100000]
      reset_confirm_time: 20.0  # [s] a position reset onto fixes that stepped away from the INS track (a jump the INS did not make) waits until they agree for this long; fixes that drift away consistently with an INS velocity error are followed at once; range [0, 3600]
    init:
      static_duration: 5.0  # [s] rest needed for gyrocompassing (levelling needs 0.5 s of rest, or none: levelling in motion); range [0.1, 600]
      min_speed: 0.1  # [m/s] floor of the speed at which the GNSS course may give the heading (creeping or turning on the spot, the course is not the heading); the test is the course sigma over several epochs (init.max_heading_sigma_deg), not the speed; range [0, 100]
      # heading_deg:  # [deg] known initial heading, clockwise from true north (None: unknown); range [-360, 360] (default: unset)
      heading_sigma_deg: 3.0  # [deg] sigma of a heading from GNSS velocity or from init.heading_deg; range [0.01, 180]
      max_heading_sigma_deg: 10.0  # [deg] start from a GNSS course only when its sigma is below this; range [0.1, 90]
      gyrocompass: auto  # [-] heading by gyrocompassing: auto uses it when the grade allows; one of ['auto', 'on', 'off']
      gyrocompass_max_sigma_deg: 2.0  # [deg] auto gyrocompassing only if its expected heading sigma is below this; range [0, 90]
      tilt_sigma_deg: 3.0  # [deg] roll/pitch sigma without static levelling; range [0.01, 90]
    nhc:
      # enable:  # [bool] non-holonomic constraint: no lateral or vertical velocity of the vehicle (true or false; unset: from vehicle.kind, on for ground) (default: unset)
      sigma_lateral: 0.1  # [m/s] NHC lateral velocity sigma (slip, a contact point off the IMU): the innovations' std was 0.045 m/s on a real car, 0.022 on a slipping skid-steer rover (simulated): per update NIS/dof 0.19 and 0.05, room for their time correlation; range [0.0001, 10]
      sigma_vertical: 0.1  # [m/s] NHC vertical velocity sigma (suspension, road): 0.070 m/s on the real car, NIS/dof 0.47; range [0.0001, 10]
      interval: 0.1  # [s] NHC update interval; range [0.001, 10]
      lever_arm: [0.0, 0.0, 0.0]  # [m] NHC contact point relative to the IMU, vehicle frame FRD; range [-100, 100]; 3 values
    odom:
      # sigma_speed:  # [m/s] wheel-odometry speed sigma; unset: from the message twist covariance; range [0.0001, 10] (default: unset)
      sigma_speed_rel: 0.02  # [-] speed sigma proportional to the speed (wheel slip, radius error), added in quadrature: message covariances rarely carry it; range [0, 1]
      use_yaw_rate: true  # [bool] use the odometry yaw rate (off for skid-steer robots, whose yaw rate slips)
      lever_arm: [0.0, 0.0, 0.0]  # [m] wheel (axle-centre) point the odometry speed refers to, relative to the IMU, vehicle frame FRD; range [-100, 100]; 3 values
      scale_sigma: 0.02  # [-] initial sigma of the odometry scale factor (a tyre radius known to 2 %); range [1e-05, 0.5]
      scale_random_walk: 0.0001  # [1/sqrt(s)] random walk of the odometry scale factor (tyre wear, pressure, load; 1e-4: 0.6 % in an hour; 0: a random constant); range [0, 0.1]
    ahrs:
      enable: false  # [bool] use the orientation in sensor_msgs/Imu when its covariance says it is valid
      heading_only: true  # [bool] use only the AHRS yaw (roll/pitch ignored)
      declination_deg: 0.0  # [deg] magnetic declination, positive east (true = magnetic + declination); range [-180, 180]
      yaw_offset_deg: 0.0  # [deg] extra AHRS yaw offset, added like the declination; range [-180, 180]
      max_sigma_deg: 10.0  # [deg] ignore the AHRS orientation when its sigma exceeds this; range [0.001, 180]
    zupt:
      # enable:  # [bool] zero-velocity and zero-rate updates when static (true or false; unset: from vehicle.kind, on for ground and pedestrian) (default: unset)
      sigma_velocity: 0.01  # [m/s] ZUPT velocity sigma; range [1e-05, 1]
      sigma_rate: 0.001  # [rad/s] ZARU angular-rate sigma; range [1e-07, 1]
      interval: 0.2  # [s] ZUPT/ZARU update interval while static; range [0.001, 10]
      max_speed: 0.5  # [m/s] ZUPT only while the estimated speed is below this; range [0.01, 10]
      accel_tol: 0.05  # [m/s^2] ZUPT only while the compensated IMU senses less acceleration than this; range [0.001, 10]
      window: 0.5  # [s] stationary detector window; range [0.02, 10]
      accel_std: 0.05  # [m/s^2] lowest stationary-detector accel-magnitude std threshold (the threshold is zupt.quiet_factor x the quiet level of the data itself, within this and zupt.accel_std_max); range [0.0001, 10]
      gyro_std: 0.005  # [rad/s] lowest stationary-detector gyro-magnitude std threshold (as zupt.accel_std); range [1e-06, 10]
      quiet_factor: 3.0  # [-] stationary-detector thresholds: this times the smallest windowed std of the last 2 minutes (the quiet level of the data itself); range [1, 100]
      accel_std_max: 0.3  # [m/s^2] highest accel std threshold: engine vibration at rest (0.04-0.15 on real cars) stays below it, a slow robot in motion (0.47 and up on the Husky bag) above; range [0.001, 10]
      gyro_std_max: 0.02  # [rad/s] highest gyro std threshold: vibration at rest stays below it; range [1e-05, 10]
    adapt:
      enable: true  # [bool] adapt the IMU white noise (VRW, ARW) to the innovations: Q x lambda, lambda in [1, adapt.max_scale] from the windowed NIS/dof (core.filter.adaptive)
      drivers: gnss  # [-] measurement kinds whose windowed NIS drives lambda: gnss (position, velocity and raw), gnss_vel (velocity only) or gnss_nhc (gnss and NHC); one of ['gnss', 'gnss_vel', 'gnss_nhc']
      max_scale: 25.0  # [-] largest scale of the white-noise densities (variance; 25 = 5x the sigma); range [1, 10000]
      window: 30.0  # [s] NIS window (also eng.health.nis_window); range [1, 600]
      interval: 5.0  # [s] lambda changes at most this often; the measurements of the first interval after a change are not used to judge it (settling); range [0.1, 600]
      doubling_time: 10.0  # [s] rate limit: lambda doubles (or halves) at most once in this time; range [0.1, 3600]
      min_samples: 20  # [-] measurements of a kind in the window needed before it drives lambda; range [1, 10000]
      nis_high: 1.5  # [-] windowed NIS/dof above which lambda grows; range [1, 100]
      nis_low: 0.7  # [-] windowed NIS/dof below which lambda decays toward 1; range [0.01, 1]
    lockout:
      enable: true  # [bool] detect the sustained rejection of a measurement kind (GNSS velocity, NHC, odometry, AHRS): inflate its states, then align again
      window: 5.0  # [s] window of the rejection share; range [0.1, 600]
      reject_share: 0.8  # [-] share of the window rejected that counts as a lock-out; range [0.05, 1]
      min_rejections: 10  # [-] rejections in the window needed for a lock-out by share (a kind rejected in a row for a whole window, at least three times, is locked out too); range [1, 10000]
    mount:
      rpy_deg: [0.0, 0.0, 0.0]  # [deg] IMU roll, pitch, yaw in the vehicle frame (FRD, x along the direction of travel), after input.imu_mount_rpy_deg: the mounting NHC and wheel odometry use, and the start value of the estimate; range [-180, 180]; 3 values
      estimate_roll: false  # [bool] also estimate the mounting roll (observable only through lever arms in turns)
      roll_sigma_deg: 2.0  # [deg] initial mounting roll sigma; range [0.01, 45]
      pitch_sigma_deg: 5.0  # [deg] initial mounting pitch sigma; range [0.01, 45]
      yaw_sigma_deg: 5.0  # [deg] initial mounting yaw sigma; range [0.01, 45]
      random_walk: 0.5  # [deg/sqrt(h)] random walk of the mounting angles (a mount that settles or flexes); range [0, 100]
      yaw_check: true  # [bool] detect a mounting yaw more than 45 deg off (INS against GNSS acceleration, the vehicle-frame velocity) and re-seed it, restarting the filter (counted mount_yaw_reseeded, /diagnostics mount_yaw_check)
    vehicle:
      kind: ground  # [-] what carries the IMU, for the switches left unset: ground (a wheeled car, rover or robot: nhc.enable and zupt.enable on, hence the mounting states), pedestrian (zupt.enable only, and the GNSS course is not taken for the heading at the start: a body-worn or handheld IMU does not point where its wearer walks), free (neither: drones, boats, handheld, the behaviour before this key); an explicit nhc.enable or zupt.enable wins; one of ['ground', 'pedestrian', 'free']
    fixcorr:
      enable: false  # [bool] inflate the GNSS position R by the correlated share of the fix errors learned from the open-loop residuals (the fixes count as fewer independent samples; core.filter.whiteness); off: the share is still learned and reported, and /diagnostics WARNs while it is not applied (off by default: learned late, it moved the Husky track 4 m and cost RMSE on drive slices; see the README)
      time_constant: 60.0  # [s] correlation time of the Gauss-Markov part of the fix errors (multipath, atmosphere); range [1, 3600]
      window: 600.0  # [s] window of fixes for the whiteness test and the correlated share; range [30, 7200]
      interval: 10.0  # [s] the statistics are evaluated this often; range [0.1, 600]
      lags: 10  # [-] lags of the whiteness (portmanteau) test; range [1, 100]
      min_fixes: 60  # [-] fixes in the window before anything is judged; range [10, 100000]
      min_share: 0.05  # [-] smallest correlated share of the reported variance that counts; range [0, 10]
      prior_share: 0.0  # [-] correlated share of the reported fix variance taken until the data tell (0: none; 0.2 for 2 m white + 1 m correlated single-point fixes with their marginal covariance); range [0, 10]
      max_inflation: 100.0  # [-] largest R inflation factor; range [1, 10000]
      states: adapt  # [-] carry the correlated part of the GNSS position fix error as 3 Gauss-Markov states (N, E, D; correlation time fixcorr.time_constant) observed by every single-point fix: never (the fixes taken as white), adapt (the share of the reported variance they carry measured online from the fixes against the GNSS velocity, core.filter.fix_share; 0, white, without a usable velocity), detect (the fixed share once the whiteness test of the innovations fires: it also fires on unmodelled INS errors), always (the fixed share from the start); the R inflation of fixcorr.enable is not applied to a fix that sees them; one of ['never', 'adapt', 'detect', 'always']
      state_share: 0.2  # [-] share of the reported fix variance carried by the Gauss-Markov states; the rest is the white R of the update (0.2: 2 m white + 1 m correlated single-point fixes with their marginal covariance); range [0, 0.95]
      state_min_sigma: 0.3  # [m] fixes whose reported horizontal sigma is below this (RTK, nearly white at cm) are taken as white and do not see the states; range [0, 100]
      prior_sigma: 0.1  # [-] fixcorr.states adapt: sigma of the prior share fixcorr.state_share (the correlated hypothesis; the measured share is its posterior mean); range [0.001, 10]
      max_share: 0.5  # [-] fixcorr.states adapt: largest share of the reported fix variance carried by the Gauss-Markov states; range [0, 0.95]
      prior_white: 0.5  # [-] fixcorr.states adapt: prior probability that the fixes are white (share 0); the rest spread over the shares as N(fixcorr.state_share, fixcorr.prior_sigma); range [0, 1]
    gate:
      gnss_pos:
        p_false_alarm: 0.001  # [-] gnss_pos: chi-square gate false-alarm probability (0: no gate); range [0, 0.5]
        robust: none  # [-] gnss_pos: robust weighting instead of hard rejection; one of ['none', 'huber', 'igg3']
      gnss_vel:
        p_false_alarm: 0.001  # [-] gnss_vel: chi-square gate false-alarm probability (0: no gate); range [0, 0.5]
        robust: none  # [-] gnss_vel: robust weighting instead of hard rejection; one of ['none', 'huber', 'igg3']
      gnss_raw:
        p_false_alarm: 0.001  # [-] gnss_raw: chi-square gate false-alarm probability (0: no gate); range [0, 0.5]
        robust: none  # [-] gnss_raw: robust weighting instead of hard rejection; one of ['none', 'huber', 'igg3']
      nhc:
        p_false_alarm: 0.0001  # [-] nhc: chi-square gate false-alarm probability (0: no gate); range [0, 0.5]
        robust: none  # [-] nhc: robust weighting instead of hard rejection; one of ['none', 'huber', 'igg3']
      zupt:
        p_false_alarm: 0.0001  # [-] zupt: chi-square gate false-alarm probability (0: no gate); range [0, 0.5]
        robust: none  # [-] zupt: robust weighting instead of hard rejection; one of ['none', 'huber', 'igg3']
      zaru:
        p_false_alarm: 0.0001  # [-] zaru: chi-square gate false-alarm probability (0: no gate); range [0, 0.5]
        robust: none  # [-] zaru: robust weighting instead of hard rejection; one of ['none', 'huber', 'igg3']
      odom:
        p_false_alarm: 0.0001  # [-] odom: chi-square gate false-alarm probability (0: no gate); range [0, 0.5]
        robust: none  # [-] odom: robust weighting instead of hard rejection; one of ['none', 'huber', 'igg3']
      attitude:
        p_false_alarm: 0.0001  # [-] attitude: chi-square gate false-alarm probability (0: no gate); range [0, 0.5]
        robust: none  # [-] attitude: robust weighting instead of hard rejection; one of ['none', 'huber', 'igg3']
      heading:
        p_false_alarm: 0.0001  # [-] heading: chi-square gate false-alarm probability (0: no gate); range [0, 0.5]
        robust: none  # [-] heading: robust weighting instead of hard rejection; one of ['none', 'huber', 'igg3']
    input:
      use_gnss_velocity: true  # [bool] read GNSS velocity (topics.vel) (read by fusion_node, replay)
      use_wheel_odom: false  # [bool] read wheel odometry (topics.wheel_odom, its forward speed) (read by fusion_node, replay)
      imu_queue_depth: 200  # [messages] Imu subscription queue (sensor-data QoS, best effort): 200 holds 0.2 s at 1 kHz through a pause of this process; range [1, 100000] (read by fusion_node)
      imu_mount_rpy_deg: [0.0, 0.0, 0.0]  # [deg] IMU orientation in the body frame (FLU): roll, pitch, yaw; range [-360, 360]; 3 values (read by fusion_node, replay, monitor)
      imu_frame_id: ''  # [-] frame_id the Imu messages must carry ("": the stream in use, see input.stream_switch_time); others are rejected, counted (read by fusion_node)
      gnss_frame_id: ''  # [-] frame_id of the NavSatFix or observation messages ("": the one in use) (read by fusion_node)
      vel_frame_id: ''  # [-] frame_id of the GNSS velocity messages ("": the one in use) (read by fusion_node)
      wheel_frame_id: ''  # [-] frame_id of the wheel odometry messages ("": the one in use) (read by fusion_node)
      max_stamp_ahead: 1.0  # [s] messages stamped further ahead of the node clock (in replay: the log time of the bag) are rejected (a wrong clock; sensors stamping in GPS time against a UTC recorder need 18 or more); range [0.001, 1e+06] (read by fusion_node, replay)
      imu_reorder_window: 0.05  # [s] IMU samples out of order by up to this are re-ordered: from the first one out of order on, the IMU is held this long (0: never re-order); range [0, 1] (read by fusion_node)
      stream_switch_time: 1.0  # [s] another IMU stream (stamps off the one in use, or another frame_id) takes over once the one in use is silent for this long of its stamps; another frame_id on the other inputs likewise; range [0.01, 60] (read by fusion_node)
      imu_timeout: 0.5  # [s] /diagnostics ERROR "IMU stopped" when no Imu message came for this long (node clock: wall or sim time); range [0.01, 60] (read by fusion_node)
      gnss_timeout: 3.0  # [s] /diagnostics WARN "GNSS stopped" when no fix came for this long (node clock; replay: the bag clock); range [0.01, 3600] (read by fusion_node, replay)
    topics:
      imu: imu/data  # [-] sensor_msgs/Imu input (a bag topic for replay: a relative name is taken from the root, /imu/data) (read by fusion_node, replay, monitor)
      vel: gnss/vel  # [-] geometry_msgs/TwistWithCovarianceStamped GNSS velocity input (read by fusion_node, replay)
      wheel_odom: wheel/odom  # [-] nav_msgs/Odometry wheel odometry input (read by fusion_node, replay)
    output:
      frame_id: map  # [-] frame of the published pose (local ENU about the datum) (read by fusion_node, replay)
      child_frame_id: base_link  # [-] the vehicle's body frame: the published orientation and twist are the vehicle's (the mounting estimate removed, its sigma in the orientation covariance) (read by fusion_node, replay)
      publish_rate: 0.0  # [Hz] odometry rate; 0 publishes at every IMU sample; range [0, 10000] (read by fusion_node, replay)
      fix_rate: 10.0  # [Hz] fused NavSatFix rate (at odometry stamps); 0: with every odometry message; range [0, 10000] (read by fusion_node, replay)
      # datum_lat_lon_h:  # [deg, deg, m] ENU datum of the odometry (unset: the first navigation solution); ranges [-90, 90], [-180, 180], [-10000, 1e+06]; 3 values (read by fusion_node, replay) (default: unset)
# the monitor:
integrity_monitor:
  ros__parameters:
    input:
      use_observations: true  # [bool] monitor: subscribe to topics.observations (raw table) (read by integrity_monitor)
      use_fix: true  # [bool] monitor: subscribe to topics.fix (NavSatFix) (read by integrity_monitor)
      # datum_lat_lon_h:  # [deg, deg, m] monitor: the odometry's ENU datum (unset: from gnss_ins/datum); ranges [-90, 90], [-180, 180], [-10000, 1e+06]; 3 values (read by integrity_monitor) (default: unset)
      max_prediction_age: 0.5  # [s] an odometry older than this before the epoch is no prediction (snapshot RAIM instead); range [0.001, 60] (read by integrity_monitor)
      prediction_wait: 0.25  # [s] how long an epoch waits (wall clock) for the odometry that passes its stamp; range [0, 10] (read by integrity_monitor)
    output:
      excluded_action: remove  # [-] monitor: 'remove' the excluded signals / failed fixes from the screened topics, or 'flag' them (integrity_flags; NavSatFix status NO_FIX); one of ['remove', 'flag'] (read by integrity_monitor)
