# Parameters of the ringgyro virtual gyroscope (node ring_gyro).
# The node reads this with  --ros-args --params-file config/ringgyro.yaml ;
# ringgyro_sim and the other offline tools read the same file with --params-file.
# Units are in the names (SI); drive.v_dc / drive.v_ac are volts.
# Ring: the paper's section 4.1 parameters. Electrodes: docs/model.md, "Electrodes".
ring_gyro:
  ros__parameters:
    axes: ["x", "y", "z"]
    fidelity: carrier             # or: envelope (cycle-averaged, ~50x faster; docs/model.md section 8)
    output_rate_hz: 200.0
    model:
      formulation: consistent     # or: paper (Eqs. 12, 13, 15 exactly as printed)
      nonlinear: true             # false: gamma = 0 (linear model)
      inertia: radial             # or: full (with the tangential inertia; docs/full_inertia.md)
    ring:
      radius_m: 500.0e-6
      thickness_m: 12.5e-6
      height_m: 30.0e-6
      youngs_modulus_pa: 210.0e+9
      density_kg_m3: 8800.0
      damping_ratio: 1.0e-4       # Q = 5000
      mode_number: 2
      support_stiffness_n_m3: 0.0
      translation_stiffness_n_m: 200.0   # the support against in-plane translation: 22 kHz, 0.51 nm sag in 1 g
      support_stiffness_n_m: 0.0         # the suspension on each n-th mode (0: the paper's free ring)
    electrodes:
      layout: push_pull           # 4 push-pull drive electrodes + 4 biased pickoffs
      gap_m: 5.0e-6
      area_m2: 4.5e-9             # 30 um x 150 um
      min_gap_fraction: 0.1
    drive:
      v_dc: 5.0                   # V
      v_ac: 0.1                   # V: about 52 nm drive amplitude, linear regime
      frequency_hz: 0.0           # 0 = drive-mode resonance at the operating amplitude (pll_agc: the PLL's start)
      mode: pll_agc               # or: open_loop (fixed V_ac and frequency, the paper's operation)
      amplitude_m: 0.0            # AGC set point [m]; 0 = what v_ac gives (about 52 nm)
      pll_bandwidth_hz: 20.0
      agc_bandwidth_hz: 10.0
      v_ac_max_v: 1.0             # the AGC's limit [V]
    sense:
      mode: force_rebalance       # or: open_loop (rate from the sense motion, 3.9 Hz bandwidth)
      bandwidth_hz: 50.0          # closed-loop bandwidth of force-to-rebalance (docs/model.md section 11)
      forcer_v_max_v: 2.0         # forcer AC limit [V] (300 deg/s needs 21 mV)
      pickoff_bias_v: 5.0
      range_rad_s: 5.235987755982989   # 300 deg/s
    integrator:
      steps_per_cycle: 8             # rate error 2e-6, amplitude 3e-8 at the default drive (docs/performance.md)
    start:
      steady_state: true
    acceleration:                 # IEEE 1431 parametric layer (the physics of section 13 acts anyway)
      g_sensitivity_rad_s_per_m_s2: [0.0, 0.0, 0.0,  0.0, 0.0, 0.0,  0.0, 0.0, 0.0]
      g2_sensitivity_rad_s_per_m2_s4: [0.0, 0.0, 0.0,  0.0, 0.0, 0.0,  0.0, 0.0, 0.0]
    vibration:                    # added to the specific force (gravity when none is given)
      sine_hz: [0.0]                          # 0 = none
      sine_amplitude_m_s2: [0.0, 0.0, 0.0]    # x, y, z per frequency
      random_psd_m2_s4_hz: [0.0, 0.0, 0.0]    # one-sided PSD per axis
      random_band_hz: [20.0, 2000.0]
    triad:                        # how the rings sit, per axis x, y, z (docs/model.md section 13)
      misalignment: [0.0, 0.0, 0.0,  0.0, 0.0, 0.0,  0.0, 0.0, 0.0]   # M [rad]: measured = (I + M) rate
      scale_factor_error: [0.0, 0.0, 0.0]     # 0.001 = +0.1 %
      turn_on_bias_rad_s: [0.0, 0.0, 0.0]     # 1 sigma, drawn at each start from noise.seed
    temperature:                  # docs/model.md section 10
      k: 300.0                    # resonator temperature: noise bath and tempcos
      reference_k: 300.0          # the ring.* values and the rate scaling are this temperature's
      modulus_coefficient_per_k: -60.0e-6
      time_constant_s: 30.0       # the die behind the ambient temperature input (0: none)
    pressure:                     # the gas around the ring (docs/model.md section 10)
      pa: 101325.0                # the cavity's (sealed) or the ambient (unsealed) pressure; pressure_cmd sets it
      gas_damping_ratio: 0.0      # the gas's share of ring.damping_ratio at reference_pa (0: the pressure has no effect)
    noise:                        # docs/model.md section 9
      enabled: true
      thermomechanical: true      # Brownian force noise 4 k_B T c per mode
      pickoff_density_m_rthz: 1.0e-14   # readout noise on A and B; 0 = off
      seed: 0                     # 0 = fresh from the OS (logged); > 0 repeats a run exactly
