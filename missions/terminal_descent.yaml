# A short mission for fast tests: the stage a few km up, falling engines-first at the speed a landing burn
# starts at (FALCON9.md: 280-320 m/s at 4.2-5 km), grid fins out, legs stowed, landing burn only.
name: terminal_descent
description: Landing burn only, from 5 km and 290 m/s, onto the drone ship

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
    gimbal_max_deg: 5.0             # FALCON9.md: about +-5 deg (public simulators)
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
    delta_max_deg: 20.0        # FALCON9.md: "up to about 20 deg" of steering
    alpha_eff_max_deg: 90.0    # table 3: alpha_max
    transonic_effectiveness: 0.10  # section 4.2.5 "nearly null effect" for 0.8 < M < 1.4 (errata: blend)
    rate_deg_s: 30.0           # assumption: FALCON9.md has no public deflection rate
    time_constant_s: 0.05      # assumption
    deploy_time_s: 2.0         # assumption
  legs:
    deploy_time_s: 3.0         # assumption
    footprint_radius_m: 9.0    # public: about 18 m leg span
    stowed_radius_m: 1.83      # the engine skirt, R_st

initial_state:
  alt_m: 5000
  pos_n_m: -150
  pos_e_m: 60
  mass_kg: 31000               # 8.8 t of propellant left for the landing burn (FALCON9.md: ~13 t examples)
  vel_ned_m_s: [15.0, -5.0, 290.0]
  euler_deg: [0.0, 88.0, 0.0]  # engines down, nose 2 deg off vertical
  omega_b_deg_s: [0.0, 0.0, 0.0]
  fins_deployed: true          # out since the entry burn, as on a real descent

environment:
  atmosphere: us76
  aerodynamics: true
  wind_profile:                # steady westerlies, a jet near 12 km (assumption: a fair recovery day; drone-ship
                               # landings are waived off in strong surface wind)
    - {alt_m: 0, speed_m_s: 4, from_direction_deg: 270}
    - {alt_m: 2000, speed_m_s: 8, from_direction_deg: 268}
    - {alt_m: 5000, speed_m_s: 12, from_direction_deg: 265}
    - {alt_m: 12000, speed_m_s: 28, from_direction_deg: 260}
    - {alt_m: 20000, speed_m_s: 8, from_direction_deg: 270}
    - {alt_m: 40000, speed_m_s: 3, from_direction_deg: 270}
  turbulence:
    # MIL-F-8785C's W20 is the mean wind 20 ft up: the turbulence of this seed's steady wind there (about 4 m/s,
    # under the standard's "light"). "Moderate", W20 = 15.4 m/s (30 kt), is the gusts of a 30-kt surface wind:
    # over a 4 m/s one it gave 11-12 m/s at the deck (--set environment.turbulence.w20_m_s=15.4 flies it).
    w20_m_s: steady
    probability_of_exceedance: 1.0e-3

sensors:
  imu:                         # tactical-grade IMU (assumption, typical datasheet values at 100 Hz)
    accel_noise_m_s2: 0.02
    accel_bias_m_s2: 0.02
    accel_bias_walk_m_s2_sqrt_s: 1.0e-4
    gyro_noise_rad_s: 1.0e-4
    gyro_bias_rad_s: 5.0e-5
    gyro_bias_walk_rad_s_sqrt_s: 1.0e-6
  gps: {rate_hz: 10, pos_noise_h_m: 1.5, pos_noise_v_m: 3.0, vel_noise_m_s: 0.05, latency_s: 0.1}
  barometer: {rate_hz: 50, noise_pa: 2.0, bias_pa: 10.0, latency_s: 0.02}
  # DISTANCE_SENSOR's uint16 centimetres cap the radar at 655 m.
  radar_altimeter: {rate_hz: 20, noise_m: 0.1, max_range_m: 600, max_tilt_deg: 30, latency_s: 0.05}
  reference: {lat_deg: 28.5, lon_deg: -77.5, alt_m: 0.0}   # a drone-ship station ~600 km downrange of the Cape

simulation:
  physics_rate_hz: 200
  time_limit_s: 120

fsw:
  rate_hz: 100
  controller: pid

target:
  name: drone ship
  accuracy_radius_m: 10.0      # FALCON9.md: accuracy goal about 10 m
  deck_radius_m: 26.0          # FALCON9.md: deck about 90 x 52 m

touchdown_limits:              # issue 3's soft touchdown; FALCON9.md: about 2 m/s vertical
  max_vertical_speed_m_s: 2.0
  max_horizontal_speed_m_s: 1.0
  max_tilt_deg: 5.0
  max_angular_rate_deg_s: 5.0

dispersions:
  initial_pos_m: 20
  initial_vel_m_s: 2.0
  initial_mass_kg: 200
  wind_speed_m_s: 1.0
