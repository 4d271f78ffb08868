# One simulated ring of the ringgyro virtual gyroscope at one output sample.
# Units: SI throughout (m, m/s, rad, rad/s, Hz). Modal coordinates follow the paper's
# Eq. 2: radial displacement u_r(theta) = A cos(n theta) + B sin(n theta) - (n gamma / 4r)(A^2 + B^2).

# Status codes (the worst condition wins).
uint8 STATUS_OK = 0
uint8 STATUS_SETTLING = 1     # start-up transient: the estimate is not yet a measurement
uint8 STATUS_SATURATED = 2    # |true rate| beyond the configured range: estimate clipped
uint8 STATUS_PULL_IN = 3      # an electrode gap collapsed below the safe fraction: ring stopped
uint8 STATUS_NONFINITE = 4    # the integrator produced a non-finite state: ring stopped

# Which body axis the ring senses ("x", "y" or "z") and its unit vector in the sensor frame.
string axis
geometry_msgs/Vector3 sensitive_axis

# Raw modal state at the sample time (instantaneous carrier-frequency values).
float64 a_m            # drive coordinate A_n [m]
float64 a_dot_m_s      # dA_n/dt [m/s]
float64 b_m            # sense coordinate B_n [m]
float64 b_dot_m_s      # dB_n/dt [m/s]

# Drive demodulator: A(t) = drive_amplitude_m * cos(drive phase(t) + drive_phase_rad),
# relative to the drive-voltage reference.
float64 drive_amplitude_m
float64 drive_phase_rad

# Sense demodulator: B resolved against the drive. sense_in_phase_m is the component in
# the direction that rate produces (per the linearised model, including any mode
# mismatch); sense_quadrature_m is the component 90 degrees from it. Both in m.
float64 sense_in_phase_m
float64 sense_quadrature_m

float64 true_rate_rad_s       # input rate about sensitive_axis [rad/s] (what the ring was given)
float64 estimated_rate_rad_s  # the sensor's measurement [rad/s] (clipped to range when saturated)
float64 drive_frequency_hz    # electrical drive frequency, mean over the sample [Hz] (the PLL's with drive.mode pll_agc)
float64 min_gap_m             # smallest electrode gap at the sample time [m]

# Closed loops (docs/model.md section 11).
float64 quadrature_rate_rad_s # quadrature, rate-equivalent [rad/s]: force_rebalance the quadrature loop's command,
                              # open loop the sense quadrature over the rate scale factor
float64 drive_v_ac_v          # AC drive amplitude, mean over the sample [V] (the AGC's output with pll_agc)
bool drive_locked             # the drive PLL and AGC are locked (always true with drive.mode open_loop)

uint8 status
string status_message         # empty when status is STATUS_OK
