/*
 * rg_fields.h -- every buffer layout of the kernel, declared once.
 *
 * Each struct is an X-macro list X(name, "description [unit]"). From it come the C struct (rg_params,
 * rg_ctrl, ...), the index enum of its fields (RG_CTRL_wd, ...) and the name table that the binding
 * exports to Python (ringgyro_ros.kernel reads the names; no layout is written twice).
 *
 * Buffers hold N rings as a struct of arrays: a (nfields, N) float64 array, field f of ring i at
 * [f * N + i]. The numerics load one ring's fields into the C struct, work on named fields, and store
 * them back (rg_*_load / rg_*_store, generated below).
 */
#ifndef RG_FIELDS_H
#define RG_FIELDS_H

#include <stddef.h>

/* modal coefficients of one ring (Eqs. 12-13, docs/model.md section 1) and its input axis */
#define RG_PARAM_FIELDS(X)                                                                         \
    X(m0, "modal mass coefficient [kg] (paper formulation: kg/m^2)")                               \
    X(c, "damping coefficient [N s/m] (paper: 2 zeta omega0 [1/s], as printed)")                   \
    X(decay, "modal decay rate c / (2 m0) [1/s] (ModalCoefficients.decay_rate_per_s)")             \
    X(k, "linear elastic and support stiffness [N/m]")                                             \
    X(kcf, "centrifugal stiffness per Omega^2 [kg]")                                               \
    X(k3, "cubic stiffness [N/m^3]")                                                               \
    X(kv, "nonlinear inertia (2 m0 kappa^2 for the radial ring) [kg/m^2]")                         \
    X(g1, "Coriolis coefficient (2 m0 / n radial, 4 m_r / n full) [kg]")                           \
    X(g2, "angular-acceleration coefficient (m0 / n radial, 2 m_r / n full) [kg]")                  \
    X(kappa, "n gamma / (2 r) [1/m]")                                                              \
    X(physical, "1: electrode force ~ (Vdc + Vac cos)^2; 0: the paper's Vac^2 cos")                \
    X(project_b, "1: electrode forces act on B; 0: the paper's f_Nes2 = 0")                        \
    X(dk_c, "stiffness mismatch, cos part [N/m]: K += [[dk_c, dk_s], [dk_s, -dk_c]]")              \
    X(dk_s, "stiffness mismatch, sin part [N/m]")                                                  \
    X(dc_c, "damping mismatch, cos part [N s/m]: C += [[dc_c, dc_s], [dc_s, -dc_c]]")              \
    X(dc_s, "damping mismatch, sin part [N s/m]")                                                  \
    X(input_x, "rate about the ring's axis per body rate about x [-] (the axis' direction)")      \
    X(input_y, "... per body rate about y [-]")                                                    \
    X(input_z, "... per body rate about z [-]")                                                    \
    X(tr1x, "translation of the ring on its support along its plane's first axis (the drive axis) per "  \
            "body specific force along x [m per m/s^2] (-1/omega_s^2 times that axis' x component)")     \
    X(tr1y, "... per specific force along y [s^2]")                                                \
    X(tr1z, "... per specific force along z [s^2]")                                                \
    X(tr2x, "translation along the plane's second axis (90 deg from the drive axis), per f_x [s^2]") \
    X(tr2y, "... per f_y [s^2]")                                                                   \
    X(tr2z, "... per f_z [s^2]")                                                                   \
    X(off1, "the ring centre's offset from the electrodes' centre along the first axis [m]")       \
    X(off2, "... along the second axis [m]")

/* one electrode (a row of a ring's electrode table) */
#define RG_ELECTRODE_FIELDS(X)                                                                     \
    X(c, "cos(n theta_i) [-]")                                                                     \
    X(s, "sin(n theta_i) [-]")                                                                     \
    X(gap, "nominal gap d_i [m]")                                                                  \
    X(gmin, "gap below which the ring is declared pulled in [m]")                                  \
    X(coef, "eps0 area_i / 2 [F m]")                                                               \
    X(vdc, "DC voltage [V]")                                                                       \
    X(vac, "AC amplitude [V]")                                                                     \
    X(cph, "cos(phase_i) [-]")                                                                     \
    X(sph, "sin(phase_i) [-]")                                                                     \
    X(role, "what the controller may set: 0 fixed, 1 drive (V_ac), 2 forcer (V_ac and phase)")    \
    X(c1, "cos(theta_i): the electrode's direction in the ring's plane (a pair: its + member's) [-]") \
    X(s1, "sin(theta_i) [-]")                                                                      \
    X(mu, "area asymmetry of a pair (w+ - w-) / (w+ + w-) [-]; 1 for a single electrode")          \
    X(pair, "1: the row is two electrodes at theta and theta + pi (equal to the modes); 0: one")

/* the closed loops of one ring (docs/model.md section 11): the fields every mode shares (with the PLL's and
 * the forcers', which more than one mode uses), then each mode's own block, named for the mode (a new mode
 * adds its block here and to RG_CTRL_FIELDS); the modes are enum rg_drive_mode, rg_sense_mode */
#define RG_CTRL_COMMON_FIELDS(X)                                                                   \
    X(drive_mode, "drive mode (rg_drive_mode)")                                                    \
    X(sense_mode, "sense mode (rg_sense_mode)")                                                    \
    X(tick_s, "control interval T [s]")                                                            \
    X(tick_steps, "carrier: integrator steps per interval")                                        \
    X(tick_pos, "carrier: steps into the current interval")                                        \
    X(t_next, "envelope: time of the next update [s] (inf: no loop runs)")                         \
    X(acc_ar, "integral of Re a over the interval [m s]")                                          \
    X(acc_ai, "integral of Im a [m s]")                                                            \
    X(acc_br, "integral of Re b [m s]")                                                            \
    X(acc_bi, "integral of Im b [m s]")                                                            \
    X(acc_t, "the interval's span so far [s]")                                                     \
    X(wd, "drive frequency now [rad/s] (the drive loop's output; fixed open loop)")                \
    X(a_set, "drive amplitude set point [m]")                                                      \
    X(vac, "drive AC amplitude now [V]")                                                           \
    X(sense_out_re, "the sense mode's output held over the interval, rate part [rad/s] (force-to-rebalance: " \
                    "its command)")                                                                \
    X(sense_out_im, "... quadrature part [rad/s]")                                                 \
    X(u_re, "forcer voltage phasor, real part [V]: v = Re(u e^{i phi})")                           \
    X(u_im, "forcer voltage phasor, imaginary part [V]")                                           \
    X(locked, "1 while locked")                                                                    \
    X(sat, "bits: 1 AGC at its limit, 2 forcer at its limit, 4 PLL at its range")                  \
    X(out_sense_re, "integral of sense_out_re since the last sample [rad]")                        \
    X(out_sense_im, "integral of sense_out_im since the last sample [rad]")                        \
    X(out_vac, "integral of V_ac since the last sample [V s]")                                     \
    X(out_wd, "integral of wd since the last sample [rad]")                                        \
    X(out_t, "span of those integrals [s]")                                                        \
    X(noise_sd, "readout noise of each component of an interval's mean a, b [m] (0: off)")        \
    X(rng0, "xoshiro256** state of the readout noise (uint64 bit patterns)")                       \
    X(rng1, "")                                                                                    \
    X(rng2, "")                                                                                    \
    X(rng3, "")                                                                                    \
    RG_CTRL_PLL_FIELDS(X) RG_CTRL_FORCER_FIELDS(X)

/* the PLL on the ring's phase, its lock detector and the drive electrodes' limits: shared by the modes that run
 * the drive electrodes (drive pll_agc; sense whole_angle, which runs them itself) */
#define RG_CTRL_PLL_FIELDS(X)                                                                      \
    X(wc, "PLL centre frequency [rad/s]")                                                          \
    X(wrange, "PLL range |wd - wc| [rad/s]")                                                       \
    X(pll_kp, "PLL proportional gain [rad/s per rad]")                                             \
    X(pll_ki, "PLL integral gain [rad/s^2 per rad]")                                               \
    X(pll_i, "PLL integrator [rad/s]")                                                             \
    X(vac_max, "largest V_ac the drive loop may apply [V]")                                        \
    X(vac_ref, "the V_ac the carrier's exactly propagated drive force assumes [V]")                \
    X(lock_phase, "lock: |phase error| below this [rad] ...")                                      \
    X(lock_amp, "... and |relative amplitude error| below this ...")                               \
    X(lock_hold_s, "... for this long [s]")                                                        \
    X(lock_time, "time in lock so far [s]")                                                        \
    X(t_locked, "time the lock was last acquired [s] (-1: not yet)")                               \
    X(t_lost, "time the lock was last lost, or acquisition began [s]")                             \
    X(pherr, "last phase error [rad]")                                                             \
    X(amperr, "last relative amplitude error [-]")                                                 \
    X(pherr_f, "phase error low-passed over lock_hold_s / 4: what the lock detector sees [rad]")   \
    X(amperr_f, "amplitude error, likewise [-]")

/* drive pll_agc: the AGC on the drive amplitude, the PLL's reference the drive force */
#define RG_CTRL_PLL_AGC_FIELDS(X)                                                                  \
    X(fc, "cos of the argument of the drive force phasor on A [-]")                                \
    X(fs, "sin of it [-]")                                                                         \
    X(agc_kp, "AGC proportional gain [-]")                                                         \
    X(agc_ki, "AGC integral gain [1/s]")                                                           \
    X(agc_i, "AGC integrator [-]")                                                                 \
    X(v0, "V_ac that holds a_set by the design [V]")

/* the forcers at the sense antinodes: shared by the sense modes that drive them (force_rebalance, whole_angle, and
 * any mode that rebalances the sense motion: kc scales its error e = -(b / a) / kc) */
#define RG_CTRL_FORCER_FIELDS(X)                                                                   \
    X(kf, "forcer gain: B acceleration per forcer volt [m/s^2/V]")                                 \
    X(umax, "forcer AC amplitude limit [V]")                                                       \
    X(g1m, "g1 / m0 [-]")                                                                          \
    X(kc, "g1 / (2 m0) [-]")

/* sense force_rebalance: the PI on e = -(b / a) / kc whose output is the rebalance command */
#define RG_CTRL_FORCE_REBALANCE_FIELDS(X)                                                          \
    X(ftr_kp, "force-to-rebalance proportional gain [1/s]")                                        \
    X(ftr_ki, "force-to-rebalance integral gain [1/s^2]")                                          \
    X(ftr_ir, "rebalance integrator, rate part [rad/s]")                                           \
    X(ftr_ii, "rebalance integrator, quadrature part [rad/s]")

/* sense rate_rebalance: force-to-rebalance's PI on the rate part of e alone (the quadrature left open) */
#define RG_CTRL_RATE_REBALANCE_FIELDS(X)                                                           \
    X(rr_kp, "rate loop proportional gain [1/s]")                                                  \
    X(rr_ki, "rate loop integral gain [1/s^2]")                                                    \
    X(rr_i, "rate loop integrator [rad/s]")

/* sense whole_angle: the pattern precesses freely; an energy loop, a quadrature loop and the PLL (its
 * fields above, designed with no plant pole) run on the pattern's frame (docs/whole_angle.md section 6);
 * the B side's forcers reuse kf and umax, the drive electrodes' limit vac_max */
#define RG_CTRL_WHOLE_ANGLE_FIELDS(X)                                                              \
    X(wa_kpE, "energy loop proportional gain over the decay rate [-]")                             \
    X(wa_kiE, "energy loop integral gain over the decay rate [1/s]")                               \
    X(wa_iE, "energy loop integrator [-] (1: the force f0)")                                       \
    X(wa_kpQ, "quadrature loop proportional gain [1/s]")                                           \
    X(wa_kiQ, "quadrature loop integral gain [1/s^2]")                                             \
    X(wa_iQ, "quadrature loop integrator [rad/s]")                                                 \
    X(wa_quad_on, "1: the quadrature loop runs; 0: its command is held at -wa_iQ (0 from the start)")   \
    X(wa_f0, "the force that holds a_set against the damping, over m0 [m/s^2]")                    \
    X(wa_kA_re, "drive electrodes' modal acceleration of A per volt of their common phasor, real "  \
                "part [m/s^2 per V]")                                                              \
    X(wa_kA_im, "... imaginary part [m/s^2 per V]")                                                \
    X(wa_nlA, "3 / (4 d^2) of the drive electrodes' gap d [1/m^2]: their force's gain grows as "   \
              "(1 + 2 nl |a|^2) V + nl a^2 conj(V) with the pattern (the gap's 3 u^2 / d^2 term)")   \
    X(wa_nlB, "... of the forcers, with b [1/m^2]")                                                \
    X(wa_muA, "1 / (V_dc d) of the drive electrodes [1/(V m)]: the v^2 2u/d term, mu (|v|^2 x / 2 + "   \
              "v^2 conj(x) / 4)")                                                                  \
    X(wa_muB, "... of the forcers [1/(V m)]")                                                      \
    X(wa_vrate, "virtual precession rate Omega_v [rad/s]")                                         \
    X(wa_psi2, "twice the modal angle of the last interval's means, unwrapped [rad]")              \
    X(wa_started, "1 once wa_psi2 holds an interval's angle")                                      \
    X(uA_re, "drive electrodes' common voltage phasor, real part [V]")                             \
    X(uA_im, "... imaginary part [V]")

#define RG_CTRL_FIELDS(X)                                                                          \
    RG_CTRL_COMMON_FIELDS(X) RG_CTRL_PLL_AGC_FIELDS(X) RG_CTRL_FORCE_REBALANCE_FIELDS(X)          \
    RG_CTRL_WHOLE_ANGLE_FIELDS(X) RG_CTRL_RATE_REBALANCE_FIELDS(X)

/* the carrier stepper's state of one ring (docs/model.md sections 5-6) */
#define RG_CARRIER_FIELDS(X)                                                                       \
    X(x0, "A [m]")                                                                                 \
    X(x1, "A' [m/s]")                                                                              \
    X(x2, "B [m]")                                                                                 \
    X(x3, "B' [m/s]")                                                                              \
    X(t, "time [s]")                                                                               \
    X(h, "step [s] (1 / steps_per_cycle of the nominal drive period)")                             \
    X(phase, "drive phase [rad] in [0, 2 pi)")                                                     \
    X(omega, "input rate about the ring's axis at t [rad/s]")                                      \
    X(d1, "the ring's translation at t along its plane's first axis [m] (rg_translation)")          \
    X(d2, "... along the second axis [m]")                                                         \
    X(ringpos, "write position in the boxcar ring buffer")                                         \
    X(mingap, "smallest gap since the last sample [m]")                                            \
    X(acc0, "accumulated boxcar outputs since the last sample: A cos")                            \
    X(acc1, "A sin")                                                                               \
    X(acc2, "B cos")                                                                               \
    X(acc3, "B sin")                                                                               \
    X(count, "number of accumulated steps")                                                        \
    X(noise_v, "thermomechanical velocity kick per step, standard deviation [m/s] (0: off)")       \
    X(rng0, "xoshiro256** state of the thermomechanical noise (uint64 bit patterns)")              \
    X(rng1, "")                                                                                    \
    X(rng2, "")                                                                                    \
    X(rng3, "")                                                                                    \
    X(stop, "why the ring stopped (rg_stop); 0: running")                                          \
    X(t_stop, "time of the step at which it stopped [s]")                                          \
    X(key0, "rate grid key of the first propagator passed with a call")                            \
    X(nkey, "number of propagators passed")                                                        \
    X(spacing, "rate grid spacing of those propagators [rad/s]")

/* the envelope stepper's state of one ring (docs/model.md section 8) */
#define RG_ENVELOPE_FIELDS(X)                                                                      \
    X(ar, "Re a [m] (A = A0 + Re(a e^{i phi}))")                                                   \
    X(ai, "Im a [m]")                                                                              \
    X(br, "Re b [m]")                                                                              \
    X(bi, "Im b [m]")                                                                              \
    X(a0, "static offset A0 [m]")                                                                  \
    X(b0, "static offset B0 [m]")                                                                  \
    X(k1_0, "cached slope at the state (FSAL) [m/s]")                                              \
    X(k1_1, "")                                                                                    \
    X(k1_2, "")                                                                                    \
    X(k1_3, "")                                                                                    \
    X(k1ok, "1 while the cached slope is valid (clear after changing anything else)")              \
    X(acc0, "integral of Re a since the last sample [m s]")                                        \
    X(acc1, "Im a")                                                                                \
    X(acc2, "Re b")                                                                                \
    X(acc3, "Im b")                                                                                \
    X(span, "span of that integral [s]")                                                           \
    X(gmin, "smallest gap since the last sample [m]")                                              \
    X(noise, "thermomechanical noise density of each envelope component [m/sqrt(s)] (0: off)")     \
    X(rng0, "xoshiro256** state of the thermomechanical noise (uint64 bit patterns)")              \
    X(rng1, "")                                                                                    \
    X(rng2, "")                                                                                    \
    X(rng3, "")                                                                                    \
    X(nodes, "quadrature nodes per drive cycle (0: chosen from the excursion over the gap)")       \
    X(fast, "1: locked control intervals on the fast path (the affine model); 2: and those between two " \
            "samples composed into one step (rg_compose.c); 0: RK4 on every step")                 \
    X(span_wait, "control intervals still to step one by one before a span is tried again [-]")    \
    X(span_backoff, "the wait the last refused span set, doubled by each refusal in a row up to "   \
                    "SPAN_BACKOFF_MAX [intervals] (0: the last span tried was taken)")             \
    X(phase, "drive phase at t [rad] in [0, 2 pi)")                                                \
    X(omd, "angular acceleration the cached slope was taken with [rad/s^2]")                       \
    X(t, "time [s]")                                                                               \
    X(omega, "input rate about the ring's axis at t [rad/s]")                                      \
    X(d1, "the ring's translation at t along its plane's first axis [m] (rg_translation)")          \
    X(d2, "... along the second axis [m]")                                                         \
    X(rate_floor, "fastest rate of the envelope apart from Coriolis and Duffing [1/s]")            \
    X(coriolis, "Coriolis coupling of the envelope per rad/s of input [-]")                        \
    X(duffing, "Duffing frequency shift per squared envelope amplitude [1/(s m^2)]")               \
    X(stop, "why the ring stopped (rg_stop); 0: running")                                          \
    X(t_stop, "end of the step at which it stopped [s]")

/* what both steppers write per output sample */
#define RG_ROW_FIELDS(X)                                                                           \
    X(a_re, "mean complex envelope of A over the sample's interval, real part [m]")                \
    X(a_im, "imaginary part [m]")                                                                  \
    X(b_re, "mean complex envelope of B, real part [m]")                                           \
    X(b_im, "imaginary part [m]")                                                                  \
    X(span, "length of the interval the means cover [s] (0: no step in it)")                       \
    X(x0, "A at the sample time [m]")                                                              \
    X(x1, "A' [m/s]")                                                                              \
    X(x2, "B [m]")                                                                                 \
    X(x3, "B' [m/s]")                                                                              \
    X(min_gap, "smallest electrode gap in the interval [m]")                                       \
    X(sense_out_re, "mean of the sense mode's output over the interval, rate part [rad/s]")        \
    X(sense_out_im, "... quadrature part [rad/s]")                                                 \
    X(vac, "mean drive AC amplitude [V]")                                                          \
    X(wd, "mean drive frequency [rad/s]")                                                          \
    X(loop_span, "span of the loop means [s] (0: none)")                                           \
    X(locked, "the drive loop's lock flag at the sample")                                          \
    X(sat, "the controller's saturation bits at the sample")                                       \
    X(before_stop, "1: the sample lies before the step at which the ring stopped (or it did not)")

/* ---- what follows is generated from the lists above ---------------------------------------- */

#define RG_DECLARE(name, doc) double name;
#define RG_INDEX(prefix, name) prefix##name
typedef struct { RG_PARAM_FIELDS(RG_DECLARE) } rg_params;
typedef struct { RG_ELECTRODE_FIELDS(RG_DECLARE) } rg_electrode;
typedef struct { RG_CTRL_FIELDS(RG_DECLARE) } rg_ctrl;
typedef struct { RG_CARRIER_FIELDS(RG_DECLARE) } rg_carrier;
typedef struct { RG_ENVELOPE_FIELDS(RG_DECLARE) } rg_envelope;
typedef struct { RG_ROW_FIELDS(RG_DECLARE) } rg_row;

#define RG_COUNT_FIELDS(T) (sizeof(T) / sizeof(double))
enum {
    RG_NPARAM = RG_COUNT_FIELDS(rg_params),
    RG_NELECTRODE = RG_COUNT_FIELDS(rg_electrode),
    RG_NCTRL = RG_COUNT_FIELDS(rg_ctrl),
    RG_NCARRIER = RG_COUNT_FIELDS(rg_carrier),
    RG_NENVELOPE = RG_COUNT_FIELDS(rg_envelope),
    RG_NROW = RG_COUNT_FIELDS(rg_row),
};

/* one ring's fields from / to a struct-of-arrays buffer of n rings (field f of ring i at f * n + i) */
static inline void rg_load(double *dst, const double *soa, size_t nfields, size_t n, size_t i)
{
    for (size_t f = 0; f < nfields; ++f)
        dst[f] = soa[f * n + i];
}

static inline void rg_store(const double *src, double *soa, size_t nfields, size_t n, size_t i)
{
    for (size_t f = 0; f < nfields; ++f)
        soa[f * n + i] = src[f];
}

/* drive and sense modes, and why a ring stopped: the names are exported with their values */
#define RG_DRIVE_MODES(X) X(open_loop, 0) X(pll_agc, 1)
#define RG_SENSE_MODES(X) X(open_loop, 0) X(force_rebalance, 1) X(whole_angle, 2) X(rate_rebalance, 3)
#define RG_STOPS(X) X(running, 0) X(pull_in, 1) X(nonfinite, 2)
#define RG_ENUM_ENTRY_DRIVE(name, value) RG_DRIVE_##name = value,
#define RG_ENUM_ENTRY_SENSE(name, value) RG_SENSE_##name = value,
#define RG_ENUM_ENTRY_STOP(name, value) RG_STOP_##name = value,
enum rg_drive_mode { RG_DRIVE_MODES(RG_ENUM_ENTRY_DRIVE) };
enum rg_sense_mode { RG_SENSE_MODES(RG_ENUM_ENTRY_SENSE) };
enum rg_stop { RG_STOPS(RG_ENUM_ENTRY_STOP) };

/* the controller's saturation bits */
enum { RG_SAT_AGC = 1, RG_SAT_FORCER = 2, RG_SAT_PLL = 4 };

#endif
