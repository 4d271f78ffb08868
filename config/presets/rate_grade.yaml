# Rate-grade ring gyro: the class of digital closed-loop silicon ring gyros for automotive and
# robotics (e.g. the Silicon Sensing CRG20 family, ~55 Hz bandwidth). Targets: ARW 0.3 deg/sqrt(h),
# bias instability 10 deg/h: representative of the class, not one datasheet.
#
# The ring: 6 mm diameter silicon (E 169 GPa, rho 2330 kg/m^3), 100 um x 100 um section, Q 5000,
# 15.06 kHz; 10 V bias, 1 V drive on a 10 um gap: 450 nm of drive, linear regime.
# The white electronics noise is carried by noise.pickoff_density_m_rthz (referred to the pickoff),
# the flicker by noise.bias_instability_rad_s; both chosen by `ringgyro_analyze match`, whose
# verification run is recorded below. Use: ros2 run ringgyro_ros ringgyro_node --ros-args
# --params-file <this file>, or ringgyro_sim --params-file <this file>.
#
# Loops: the drive runs its PLL and AGC; the sense is open loop (its 1.5 Hz bandwidth). The noise was
# matched before the loops existed (drive open too); with the PLL/AGC sigma(1 s) agrees within 0.5 %. Under sense.mode force_rebalance the white level is the same, but the readout
# noise, which carries most of it here, rises up to the loop's bandwidth: sigma(1 s) then reads
# about twice N (docs/model.md section 11): this ring's sense pole is low for that readout.
#
# ringgyro_analyze match --arw 0.3 --bias-instability 10 --rrw 0
# measured on static simulations (envelope, seed 1): N = 0.3031 deg/sqrt(h) over 600 s at 200 Hz, B = 10.17 deg/h over 22027 s at 10 Hz
# thermomechanical floor of this ring: 0.09641 deg/sqrt(h)
ring_gyro:
  ros__parameters:
    axes: ["x", "y", "z"]
    fidelity: "carrier"
    output_rate_hz: 200.0
    model:
      formulation: "consistent"
      nonlinear: true
    ring:
      radius_m: 0.003
      thickness_m: 0.0001
      height_m: 0.0001
      youngs_modulus_pa: 169000000000.0
      density_kg_m3: 2330.0
      damping_ratio: 0.0001
      mode_number: 2
      support_stiffness_n_m3: 0.0
    electrodes:
      layout: "push_pull"
      gap_m: 1.0e-05
      area_m2: 5.0e-08
      min_gap_fraction: 0.1
      custom:
        angle_deg: [0.0]
        v_dc_v: [0.0]
        v_ac_v: [0.0]
        phase_deg: [0.0]
    drive:
      mode: "pll_agc"
      v_dc: 10.0
      v_ac: 1.0
      frequency_hz: 0.0
    sense:
      mode: "open_loop"
      pickoff_bias_v: 10.0
      range_rad_s: 5.235987755982989
    integrator:
      steps_per_cycle: 8
    start:
      steady_state: true
    noise:
      enabled: true
      thermomechanical: true
      pickoff_density_m_rthz: 1.9661388902790297e-12
      seed: 0
      bias_instability_rad_s: 4.84813681109536e-05
      rate_random_walk_rad_s2_rthz: 0.0
    output:
      lowpass_hz: 0.0
      lsb_rad_s: 0.0
    temperature:
      k: 300.0
      reference_k: 300.0
      modulus_coefficient_per_k: -6.0e-05
      bias_coefficient_rad_s_per_k: 0.0
      scale_factor_coefficient_per_k: 0.0
    imperfection:
      frequency_split_hz: 0.0
      stiffness_axis_deg: 0.0
      damping_split_per_s: 0.0
      damping_axis_deg: 0.0
      demodulator_phase_error_rad: 0.0
    frame_id: "imu_link"
    hardware_id: "ringgyro"
    input:
      type: "vector3_stamped"
      timeout_s: 0.5
      stale_policy: "zero"
      interpolation: "linear"
      pass_linear_acceleration: true
    imu:
      angular_velocity_stddev_rad_s: 0.0
    tick_rate_hz: 200.0
    ring_state_rate_hz: 200.0
    diagnostics:
      period_s: 1.0
    max_catchup_s: 1.0
