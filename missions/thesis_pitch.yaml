# Thesis section 6 set-up: the controller commands the resultant body force and moment directly
# (`ideal_wrench`), the plant is reduced to gravity and aerodynamics, and the run starts from the body
# velocity (u, v, w) = (2000, 0, 1000) m/s of section 6.2.1 (2121.3 m/s horizontal, 707.1 m/s climbing).
name: thesis_pitch
description: Thesis section 6 pitch-control set-up with ideal force and moment actuators

vehicle:
  length_m: 47.50              # table 2 (errata reading)
  diameter_m: 3.66             # table 2
  dry_mass_kg: 22200           # table 2
  x_cm_full_m: 16.62           # section 5.1 / eq. 37 (errata): at m0
  x_cm_empty_m: 14.90          # section 5.1: at the dry mass
  mass_full_kg: 228000         # table 3: m0
  aero:
    reference_area_m2: 173.85  # table 3: S_ref
    cl0: -0.2070               # eq. 20
    cl_alpha_per_rad: 1.676    # eq. 20
    cd0: 0.07854               # eq. 20
    cd_alpha_per_rad: -0.3529  # eq. 20
    cd_alpha2_per_rad2: 2.040  # eq. 20
    x_cp_m: 14.0               # section 5.1: centre of pressure from the base
  engines:
    thrust_per_engine_n: 854000     # section 3.2 / table 4: 854 kN sea level per Merlin 1D
    isp_s: 282.0                    # table 3
    min_throttle: 0.40              # FALCON9.md: 39-40 % of full thrust
    throttle_time_constant_s: 0.10  # assumption: no public figure
    throttle_rate_per_s: 0.5        # assumption: full range in 2 s
    ignition_delay_s: 1.5           # assumption: TEA-TEB start sequence
    gimbal_max_deg: 10.0            # table 4
    gimbal_rate_deg_s: 20.0         # assumption
    gimbal_time_constant_s: 0.05    # assumption
    x_m: 0.0                        # section 4.2.2: thrust applied at the base
  cold_gas:
    thrust_max_n: 1500.0       # table 4: T_N2 per pod
    x_m: 42.00                 # table 3: d_TN2 = 42.00 - x_cm
    radius_m: 1.83             # table 3: R_st
    time_constant_s: 0.02      # assumption: solenoid valve
  grid_fins:
    x_m: 41.00                 # table 3: d_fin = 41.00 - x_cm
    radial_arm_m: 5.33         # table 3: r_fin
    thickness_m: 1.50          # table 3: t
    chord_m: 7.00              # table 3: c
    reference_area_m2: 21.00   # table 3: S_ref,fin
    wet_area_m2: 25.00         # table 3: S_wet,fins
    intersections_np: 66       # table 3: np
    cn_alpha_per_deg: 0.067    # table 3 (per degree, errata)
    cn_delta_per_deg: 0.020    # table 3 (per degree, errata)
    delta_max_deg: 25.0        # table 3 / table 4
    alpha_eff_max_deg: 90.0    # table 3: alpha_max
    transonic_effectiveness: 0.10  # section 4.2.5 "nearly null effect" for 0.8 < M < 1.4 (errata: blend)
    rate_deg_s: 30.0           # assumption: FALCON9.md has no public deflection rate
    time_constant_s: 0.05      # assumption
    deploy_time_s: 2.0         # assumption
  legs:
    deploy_time_s: 3.0         # assumption
    footprint_radius_m: 9.0    # public: about 18 m leg span
    stowed_radius_m: 1.83      # the engine skirt, R_st
  actuators: ideal_wrench
  ideal_wrench:
    # Section 6: the PID's moments reach ~1e7 N m (kp 3.066e6 per rad); the velocity loop's forces must
    # cancel the weight of 228 t (2.2e6 N) and brake ~2 km/s. Limits with margin, not from the thesis.
    force_max_n: [2.0e7, 2.0e7, 2.0e7]
    moment_max_n_m: [1.0e8, 1.0e8, 1.0e8]

initial_state:                 # table 3 and section 6.2.1
  alt_m: 80000
  # The thesis has no landing target; ours lies where the velocity profile's horizontal braking at TP_ACC_H
  # (10 m/s2) stops the 2121.3 m/s: 2121.3^2 / (2 x 10) = 225 km downrange (north, the initial heading).
  pos_n_m: -225000.0
  mass_kg: 228000
  vel_body_m_s: [2000.0, 0.0, 1000.0]
  euler_deg: [0.0, 45.0, 0.0]
  omega_b_deg_s: [0.0, -0.30, 0.0]

environment:
  atmosphere: us76
  aerodynamics: true
  disturbance_moment_b_n_m: [0.0, 0.0, 0.0]   # section 6.2.5 sets 1e4 N m here (booster compare --disturbance)

sensors:                       # the thesis has no sensors: tactical-grade assumptions, as in f9_downrange.yaml
  imu: {accel_noise_m_s2: 0.02, accel_bias_m_s2: 0.02, accel_bias_walk_m_s2_sqrt_s: 1.0e-4,
        gyro_noise_rad_s: 1.0e-4, gyro_bias_rad_s: 5.0e-5, gyro_bias_walk_rad_s_sqrt_s: 1.0e-6}
  gps: {rate_hz: 10, pos_noise_h_m: 1.5, pos_noise_v_m: 3.0, vel_noise_m_s: 0.05, latency_s: 0.1}
  barometer: {rate_hz: 50, noise_pa: 2.0, bias_pa: 10.0, latency_s: 0.02}
  radar_altimeter: {rate_hz: 20, noise_m: 0.1, max_range_m: 600, max_tilt_deg: 30, latency_s: 0.05}
  reference: {lat_deg: 28.5, lon_deg: -77.5, alt_m: 0.0}

simulation:
  physics_rate_hz: 100
  time_limit_s: 600

fsw:
  rate_hz: 100
  controller: pid

touchdown_limits:              # the thesis's 2 m/s (section 6.2.3); tilt and rate from issue 3
  max_vertical_speed_m_s: 2.0
  max_horizontal_speed_m_s: 1.0
  max_tilt_deg: 5.0
  max_angular_rate_deg_s: 5.0
