# One simulated ring of the ringgyro virtual gyroscope at one output sample.
# Units: SI throughout (m, m/s, rad, rad/s, Hz, V). Modal coordinates follow the paper's
# Eq. 2: radial displacement u_r(theta) = A cos(n theta) + B sin(n theta) - (n gamma / 4r)(A^2 + B^2).
# Each constant's and field's comment is its description in ringgyro_ros/physics/samples.py.

# Status codes (the worst condition wins).
uint8 STATUS_OK = 0           # a measurement
uint8 STATUS_SETTLING = 1     # a transient, a drive off its operating point or a loop not locked: the estimate is not yet a measurement
uint8 STATUS_SATURATED = 2    # the estimated rate beyond the configured range (clipped to it), or a rebalance forcer at its limit
uint8 STATUS_PULL_IN = 3      # an electrode gap collapsed below the safe fraction: the ring stopped
uint8 STATUS_NONFINITE = 4    # the integrator produced a non-finite state: the ring stopped

string axis                   # which body axis the ring senses ("x", "y" or "z")
geometry_msgs/Vector3 sensitive_axis  # its unit vector in the sensor frame [-]

# Raw modal state (instantaneous carrier-frequency values).
float64 a_m                   # drive coordinate A_n at the sample time [m]
float64 a_dot_m_s             # dA_n/dt at the sample time [m/s]
float64 b_m                   # sense coordinate B_n at the sample time [m]
float64 b_dot_m_s             # dB_n/dt at the sample time [m/s]

# Drive demodulator: A(t) = drive_amplitude_m * cos(drive phase(t) + drive_phase_rad).
float64 drive_amplitude_m     # drive demodulator: amplitude of A [m]
float64 drive_phase_rad       # drive demodulator: phase of A against the drive reference [rad]

# Sense demodulator: B resolved against the drive (per the linearised model, including any mode mismatch).
float64 sense_in_phase_m      # sense demodulator: B in the direction that rate produces [m]
float64 sense_quadrature_m    # sense demodulator: B 90 degrees from it [m]

float64 true_rate_rad_s       # input rate about sensitive_axis [rad/s]
float64 estimated_rate_rad_s  # the sensor's measurement [rad/s] (clipped to range when saturated)
float64 drive_frequency_hz    # electrical drive frequency, mean over the sample interval [Hz]
float64 min_gap_m             # smallest electrode gap in the sample interval [m]

# Closed loops (docs/model.md section 11).
float64 quadrature_rate_rad_s # quadrature, rate-equivalent [rad/s]
float64 drive_v_ac_v          # AC drive amplitude, mean over the sample interval [V]
bool drive_locked             # the drive loops are locked (always true open loop)

uint8 status                  # a STATUS_* code: the worst condition of the sample
string status_message         # why the status is not STATUS_OK (empty when it is)

# The vibration pattern (docs/whole_angle.md section 1; sense.mode whole_angle reads the rate from its angle).
float64 pattern_angle_rad     # the vibration pattern's antinode against the case, unwrapped: atan2(S, R) / (2 n) of the sample's mean envelopes [rad] (docs/whole_angle.md section 1)
float64 pattern_energy_m2     # the pattern's energy E = |a|^2 + |b|^2 of the sample's mean envelopes [m^2]
float64 pattern_quadrature_m2 # the pattern's quadrature Q = 2 Im(a conj(b)) [m^2]

# The sensor's clock (docs/timing.md): the message's header.stamp is this instant's stamp.
float64 sample_time_s         # the true sampling instant [s since the sensor's start]; header.stamp is its stamp (docs/timing.md)
