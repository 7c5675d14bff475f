# Settings for ../shared/data/rosbag1/test1.bag (Clearpath Husky, robot_localization test
# data), the same for the node and for replay, no other option needed:
#   gnss-ins-fusion replay test1.bag --out OUT --config config/husky_test1.yaml
#   fusion_node --ros-args --params-file config/husky_test1.yaml   (with the bag played)
# The IMU (a low-cost AHRS at ~30 Hz) is mounted with its y axis up, hence the 90 deg roll.
# Its noise is well above the consumer preset, so the random walks and bias instabilities
# are set here; the SBAS fixes' altitude wanders by tens of metres against a reported 1.8 m
# sigma, so the position gate is opened to a 1e-5 false-alarm probability.  The magnetometer
# heading disagrees with the GNSS course by 100-150 deg in this bag: ahrs stays off.
# Wheel odometry (--odom-topic /husky_velocity_controller/odom): the skid-steer speed is
# about 14 % below the GNSS-aided speed (median; 0.98 to 1.36 from minute to minute) while
# its covariance claims 0.03 m/s, and its yaw rate slips in turns; so the speed gets a 20 %
# relative sigma and the yaw rate is not used (input.use_wheel_odom: true switches it on).
# NHC stays off although the Husky is a ground robot (vehicle.kind ground, the default, would
# turn it on): with it the replay travelled 385 m instead of 484 m, 16 fixes were rejected and
# a position reset made a 4.9 m step; the 30 Hz AHRS gyro leaves the heading so loose that
# the INS's body velocity points 40 deg (median) off its x axis without NHC, and NHC then
# drags the mounting yaw estimate to 69 deg.  ZUPT/ZARU stay on (no effect on the result).
/**:
  ros__parameters:
    input:
      imu_mount_rpy_deg: [90.0, 0.0, 0.0]  # [deg] IMU y axis up
      use_gnss_velocity: false      # the bag has no GNSS velocity
    topics:
      imu: /imu/data
      fix: /fix
      wheel_odom: /husky_velocity_controller/odom
    imu:
      grade: consumer
      arw: 1.0                      # [deg/sqrt(h)]
      vrw: 0.5                      # [m/s/sqrt(h)]
      gyro_bias_instability: 50.0   # [deg/h]
      accel_bias_instability: 2.0   # [mg]
    init:
      min_speed: 0.5                # [m/s] the robot drives at about 1 m/s
      max_heading_sigma_deg: 25.0   # [deg] course from 2.5 Hz fixes at 1 m/s is noisy
    gate:
      gnss_pos:
        p_false_alarm: 1.0e-5       # [-]
    odom:
      sigma_speed_rel: 0.2          # [-] skid-steer slip and scale error
      use_yaw_rate: false
    nhc:
      enable: false                 # see above
