/*
 * ringkernel.c -- fixed-step carrier-resolving integrator for one ring gyroscope.
 *
 * Integrates the two-mode ring equations (paper Eqs. 12-13 with the electrode forces of
 * Eq. 15, see docs/model.md) with an exponential time-differencing Runge-Kutta scheme of
 * order 4 (ETDRK4, Cox & Matthews, J. Comput. Phys. 176 (2002) 430-455):
 *
 *     dx/dt = L x + u(t) + N(x, t),     N = f(x, t) - L x - u(t),
 *
 * where L is the linearised oscillator (mass, damping, stiffness, mean electrostatic
 * stiffness, Coriolis at a reference rate) and u(t) = B (cos phi, sin phi) the first
 * harmonic of the drive force at q = 0; f is the full right-hand side. The forced linear
 * oscillator x' = L x + u is propagated exactly (matrix exponentials of L and of the
 * system augmented with the drive oscillator, precomputed in Python): no numerical
 * damping of Q, energy held, no quadrature error on the drive. Only the small remainder
 * (geometric nonlinearity, electrostatic nonlinearity and parametric terms, Coriolis
 * away from the reference rate) is treated by the explicit ETDRK4 stages.
 *
 * After every step the sense and drive coordinates are mixed with the drive reference
 * (cos, sin of the drive phase) and passed through a one-drive-cycle boxcar (exact
 * rejection of the carrier harmonics when the step is 1/steps_per_cycle of a drive
 * period); the boxcar outputs are accumulated for the caller's decimator.
 *
 * This file takes only buffers and scalars; Python (ringgyro_ros.kernel) allocates,
 * fixes dtypes and checks shapes. Units are SI throughout.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <math.h>
#include <stdint.h>
#include <string.h>

/* ---- layout of the buffers (mirrored in ringgyro_ros/kernel/__init__.py) ---------- */
/* model parameters */
enum {
    P_M0 = 0,      /* modal mass coefficient */
    P_C,           /* damping coefficient */
    P_K,           /* linear (elastic + support) stiffness */
    P_KCF,         /* centrifugal stiffness coefficient (multiplies Omega^2) */
    P_K3,          /* cubic stiffness coefficient */
    P_KV,          /* nonlinear inertia coefficient 2 m0 kappa^2 */
    P_G1,          /* Coriolis coefficient 2 m0 / n */
    P_G2,          /* angular-acceleration coefficient m0 / n */
    P_KAPPA,       /* n gamma / (2 r) [1/m] */
    P_PHYSICAL,    /* 1: force ~ (Vdc + Vac cos)^2; 0: paper form Vac^2 cos */
    P_QB,          /* 1: project electrode forces on B too; 0: paper (f_Nes2 = 0) */
    P_DKC, P_DKS,  /* stiffness mismatch: K += [[dkc, dks], [dks, -dkc]] */
    P_DCC, P_DCS,  /* damping mismatch: C += [[dcc, dcs], [dcs, -dcc]] */
    P_NPARAM
};
/* per-electrode columns */
enum {
    E_C = 0,       /* cos(n theta_i) */
    E_S,           /* sin(n theta_i) */
    E_GAP,         /* nominal gap d_i [m] */
    E_GMIN,        /* gap below which the ring is declared pulled in [m] */
    E_COEF,        /* eps0 * area_i / 2 [F m] */
    E_VDC,         /* [V] */
    E_VAC,         /* [V] */
    E_CPH,         /* cos(phase_i) */
    E_SPH,         /* sin(phase_i) */
    E_NCOL
};
/* io scalars */
enum {
    IO_T = 0,      /* time [s] (in/out) */
    IO_H,          /* step [s] */
    IO_WD,         /* drive angular frequency [rad/s] */
    IO_PHASE,      /* drive phase [rad] in [0, 2 pi) (in/out) */
    IO_OMEGA,      /* input rate at IO_T [rad/s] (in/out) */
    IO_OMEGA_DOT,  /* input angular acceleration over this call [rad/s^2] */
    IO_RINGPOS,    /* write position in the boxcar ring buffer (in/out) */
    IO_MINGAP,     /* smallest gap seen (in/out; caller resets) [m] */
    IO_ACC,        /* 4 accumulated boxcar outputs: A cos, A sin, B cos, B sin */
    IO_COUNT = IO_ACC + 4, /* number of accumulated samples */
    IO_NOISE_V,    /* thermomechanical velocity kick per step, standard deviation [m/s]; 0: off */
    IO_RNG,        /* 4 slots: the xoshiro256** state (uint64 bit patterns, in/out) */
    IO_N = IO_RNG + 4
};
/* matrices, each 4x4 row-major, then three 4x2 row-major blocks (offsets in doubles):
 * B: the drive force u(t) = B (cos phi, sin phi) that is propagated exactly;
 * P, P2: its exact forced response over h and h/2 from phase phi: P (cos phi, sin phi) */
enum { MAT_L = 0, MAT_E, MAT_E2, MAT_Q, MAT_F1, MAT_F2, MAT_F3, MAT_N };
enum { OFF_B = 16 * MAT_N, OFF_P = OFF_B + 8, OFF_P2 = OFF_P + 8, OFF_UR = OFF_P2 + 8, OFF_UI = OFF_UR + 24,
       MATS_LEN = OFF_UI + 24 };
/* OFF_UR, OFF_UI: the same three blocks (B, P, P2) for a unit force phasor on B, real and
 * imaginary (0, 0, 0, 1) and (0, 0, 0, i): the forcer's force k_f u is propagated exactly too,
 * as k_f (Re u [UR] + Im u [UI]) added to the drive's blocks (scaled by V_ac / V_ac_ref) */

enum { ST_OK = 0, ST_PULL_IN = 3, ST_NONFINITE = 4 };

/* a snapshot row of the demodulator, taken after the step count given in marks:
 * the 4 accumulated boxcar sums, their count, the state (4) and the smallest gap since the
 * last snapshot; the accumulators and the gap are then reset */
enum { SNAP_OUT = 10, SNAP_LOCK = 15, SNAP_SAT = 16, SNAP_COLS = 17 };
/* with a controller: columns SNAP_OUT.. hold the integrals of the rebalance command (rate,
 * quadrature) [rad], of V_ac [V s] and of the drive frequency [rad] since the last snapshot and
 * their span [s]; then the lock flag and the saturation bits at the snapshot */

#define TWO_PI 6.283185307179586476925286766559

/* ---- random numbers: xoshiro256** (Blackman & Vigna, 2018) and Marsaglia's polar method ---- */

static inline uint64_t rotl64(uint64_t x, int k)
{
    return (x << k) | (x >> (64 - k));
}

static inline uint64_t xoshiro_next(uint64_t *s)
{
    const uint64_t result = rotl64(s[1] * 5, 7) * 9;
    const uint64_t t = s[1] << 17;
    s[2] ^= s[0];
    s[3] ^= s[1];
    s[1] ^= s[2];
    s[0] ^= s[3];
    s[2] ^= t;
    s[3] = rotl64(s[3], 45);
    return result;
}

/* two independent standard normal deviates */
static inline void normal_pair(uint64_t *s, double *z1, double *z2)
{
    double u, v, q;
    do {
        u = (double)(xoshiro_next(s) >> 11) * 0x1.0p-52 - 1.0;
        v = (double)(xoshiro_next(s) >> 11) * 0x1.0p-52 - 1.0;
        q = u * u + v * v;
    } while (q >= 1.0 || q == 0.0);
    const double f = sqrt(-2.0 * log(q) / q);
    *z1 = u * f;
    *z2 = v * f;
}

static inline void matvec(const double *m, const double *x, double *y)
{
    for (int i = 0; i < 4; ++i)
        y[i] = m[4 * i] * x[0] + m[4 * i + 1] * x[1] + m[4 * i + 2] * x[2] + m[4 * i + 3] * x[3];
}

/* y += m (c, s) for a 4x2 row-major block m */
static inline void add_forced(const double *m, double c, double s, double *y)
{
    for (int i = 0; i < 4; ++i)
        y[i] += m[2 * i] * c + m[2 * i + 1] * s;
}

/* eps0 a_i / 2 times the squared voltage of electrode i at drive phase (cph, sph): the
 * electrode's force is this over its gap squared */
static inline double electrode_weight(const double *e, double cph, double sph, const double *p)
{
    /* cos(phase + phase_i) */
    const double cv = cph * e[E_CPH] - sph * e[E_SPH];
    if (p[P_PHYSICAL] != 0.0) {
        const double v = e[E_VDC] + e[E_VAC] * cv;
        return e[E_COEF] * v * v;
    }
    return e[E_COEF] * e[E_VAC] * e[E_VAC] * cv;
}

/*
 * Full acceleration (d2A/dt2, d2B/dt2) of Eqs. 12-13 at state x = (A, A', B, B'), rate
 * omega and angular acceleration omega_dot, with the electrode weights wt[i] (from
 * electrode_weight at the drive phase). Returns the smallest gap; *margin (if not NULL)
 * receives the smallest gap minus its pull-in limit.
 */
static double rg_accel_w(const double *x, const double *wt, double omega, double omega_dot, const double *p,
                         const double *el, Py_ssize_t ne, double *acc, double *margin)
{
    const double A = x[0], Ad = x[1], B = x[2], Bd = x[3];
    const double kappa = p[P_KAPPA];
    const double q2 = A * A + B * B;
    const double u0 = 0.5 * kappa * q2, ka = kappa * A, kb = kappa * B;
    double qa = 0.0, qb = 0.0, gmin = INFINITY, mmin = INFINITY;

    for (Py_ssize_t i = 0; i < ne; ++i) {
        const double *e = el + i * E_NCOL;
        const double g = e[E_GAP] + u0 - A * e[E_C] - B * e[E_S];
        const double f = wt[i] / (g * g);
        qa += f * (e[E_C] - ka);
        qb += f * (e[E_S] - kb);
        if (g < gmin)
            gmin = g;
        if (margin && g - e[E_GMIN] < mmin)
            mmin = g - e[E_GMIN];
    }
    if (p[P_QB] == 0.0)
        qb = 0.0;

    const double kl = p[P_K] + p[P_KCF] * omega * omega;
    const double knl = p[P_K3] * q2 + p[P_KV] * (Ad * Ad + Bd * Bd);
    const double ra = -p[P_C] * Ad - (kl + knl) * A + p[P_G1] * omega * Bd + p[P_G2] * omega_dot * B + qa
                      - (p[P_DKC] * A + p[P_DKS] * B + p[P_DCC] * Ad + p[P_DCS] * Bd);
    const double rb = -p[P_C] * Bd - (kl + knl) * B - p[P_G1] * omega * Ad - p[P_G2] * omega_dot * A + qb
                      - (p[P_DKS] * A - p[P_DKC] * B + p[P_DCS] * Ad - p[P_DCC] * Bd);
    /* state-dependent mass matrix m0 I + kv q q^T (solve the 2x2 system) */
    const double m0 = p[P_M0], kv = p[P_KV];
    const double inv_det = 1.0 / (m0 * m0 + m0 * kv * q2);
    acc[0] = ((m0 + kv * B * B) * ra - kv * A * B * rb) * inv_det;
    acc[1] = ((m0 + kv * A * A) * rb - kv * A * B * ra) * inv_det;
    if (margin)
        *margin = mmin;
    return gmin;
}

/* the electrode weights at drive phase (cph, sph) into wt (ne values) */
static inline void electrode_weights(const double *el, Py_ssize_t ne, double cph, double sph, const double *p,
                                     double *wt)
{
    for (Py_ssize_t i = 0; i < ne; ++i)
        wt[i] = electrode_weight(el + i * E_NCOL, cph, sph, p);
}

/*
 * Full right-hand side f(x) minus L x and minus the exactly propagated drive force, at
 * drive phase (cph, sph) with the electrode weights wt there, rate omega, angular
 * acceleration omega_dot. Returns the smallest gap.
 *
 * Rows 0 and 2 of L are (0, 1, 0, 0) and (0, 0, 0, 1) and the force acts on the velocities
 * (linear.LinearModel.state_matrix; ringgyro_ros.kernel.run checks it), so the remainder's
 * position components are exactly zero: only out[1] and out[3] are computed and returned as
 * (n1, n3) = (out[1], out[3]); products with the remainder use matvec13.
 */
static double rg_remainder(const double *x, double cph, double sph, const double *wt, double omega,
                           double omega_dot, const double *p, const double *el, Py_ssize_t ne,
                           const double *lmat, double *out)
{
    double acc[2];
    const double gmin = rg_accel_w(x, wt, omega, omega_dot, p, el, ne, acc, NULL);
    const double *bf = lmat + OFF_B; /* mats: L first, the force block at OFF_B */
    const double *l1 = lmat + 4, *l3 = lmat + 12;
    out[0] = acc[0] - (l1[0] * x[0] + l1[1] * x[1] + l1[2] * x[2] + l1[3] * x[3]) - (bf[2] * cph + bf[3] * sph);
    out[1] = acc[1] - (l3[0] * x[0] + l3[1] * x[1] + l3[2] * x[2] + l3[3] * x[3]) - (bf[6] * cph + bf[7] * sph);
    return gmin;
}

/* y = m n for a 4x4 row-major m and n = (0, n[0], 0, n[1]) (a remainder from rg_remainder) */
static inline void matvec13(const double *m, const double *n, double *y)
{
    for (int i = 0; i < 4; ++i)
        y[i] = m[4 * i + 1] * n[0] + m[4 * i + 3] * n[1];
}

/* ---- closed loops: drive PLL and AGC, force-to-rebalance (docs/model.md section 11) ------ */
/*
 * One controller per ring, shared by both fidelities. Every control interval (an integer
 * number of drive cycles) the integrator hands it the mean complex envelopes a, b of A and B
 * over the interval (A = Re(a e^{i phi})); it updates, for the next interval (zero-order hold):
 *   PLL:  phase error eps = arg(i a conj(F)) (0 when the pickoff lags the drive force F by
 *         90 degrees, i.e. at resonance), wd = wc + I + Kp eps, I += Ki eps T;
 *   AGC:  relative amplitude error ea = (A_set - |a|) / A_set, V_ac = V0 (I + Kp ea), I += Ki ea T;
 *   FTR:  e = -(b / a) / kc (kc = g1 / (2 m0)), the rebalance command r = I + Kp e, I += Ki e T
 *         (complex: rate and quadrature), applied as the forcer voltage phasor
 *         u = i wd (g1 / m0) r a / kf, so that the forcer's first-harmonic force on B cancels the
 *         Coriolis force when r equals the rate.
 * Limits: the PLL range, V_ac in [0, V_ac_max], |u| <= u_max; an output at its limit freezes
 * its integrator (conditional integration, no windup) and sets a bit of C_SAT.
 */
enum {
    C_DRIVE_ON = 0,   /* 1: PLL and AGC run */
    C_SENSE_ON,       /* 1: force-to-rebalance runs */
    C_TICK_S,         /* control interval T [s] */
    C_TICK_STEPS,     /* carrier: integrator steps per interval */
    C_TICK_POS,       /* carrier: steps into the current interval */
    C_T_NEXT,         /* envelope: time of the next update [s] (inf: no loop runs) */
    C_ACC,            /* 4: integral of a (re, im), b (re, im) over the interval [m s] */
    C_ACC_T = C_ACC + 4, /* its span [s] */
    C_WD,             /* drive frequency now [rad/s] (the PLL's output; fixed open loop) */
    C_WC,             /* PLL centre frequency [rad/s] */
    C_WRANGE,         /* PLL range |wd - wc| [rad/s] */
    C_PLL_KP,         /* [rad/s per rad] */
    C_PLL_KI,         /* [rad/s^2 per rad] */
    C_PLL_I,          /* integrator [rad/s] */
    C_FC, C_FS,       /* cos, sin of the argument of the drive force phasor on A */
    C_A_SET,          /* drive amplitude set point [m] */
    C_AGC_KP,         /* [-] */
    C_AGC_KI,         /* [1/s] */
    C_AGC_I,          /* integrator [-] */
    C_V0,             /* V_ac that holds A_set by the design [V] */
    C_VAC,            /* drive AC amplitude now [V] */
    C_VAC_REF,        /* the V_ac the carrier's exactly propagated force assumes [V] */
    C_VAC_MAX,        /* [V] */
    C_FTR_KP,         /* [1/s] */
    C_FTR_KI,         /* [1/s^2] */
    C_FTR_I,          /* 2: integrator (rate, quadrature) [rad/s] */
    C_R = C_FTR_I + 2, /* 2: rebalance command (rate, quadrature) [rad/s] */
    C_U = C_R + 2,    /* 2: forcer voltage phasor (re, im) [V]: v = Re(u e^{i phi}) */
    C_KC = C_U + 2,   /* g1 / (2 m0) [-] */
    C_G1M,            /* g1 / m0 [-] */
    C_KF,             /* forcer gain: B acceleration per forcer volt [m/s^2/V] */
    C_UMAX,           /* forcer AC amplitude limit [V] */
    C_DRIVE_MASK,     /* bit i: electrode row i is a drive electrode */
    C_FORCER_MASK,    /* bit i: electrode row i is a forcer */
    C_LOCK_PHASE,     /* lock: |eps| below this [rad] ... */
    C_LOCK_AMP,       /* ... and |ea| below this ... */
    C_LOCK_HOLD_S,    /* ... for this long [s] */
    C_LOCK_TIME,      /* time in lock so far [s] */
    C_LOCKED,         /* 1 while locked */
    C_T_LOCKED,       /* time the lock was last acquired [s] (-1: not yet) */
    C_PHERR,          /* last phase error [rad] */
    C_AMPERR,         /* last relative amplitude error [-] */
    C_SAT,            /* bits: 1 AGC at its limit, 2 forcer at its limit, 4 PLL at its range */
    C_OUT,            /* 4: integrals since the last sample: r (re, im) [rad], V_ac [V s], wd [rad] */
    C_OUT_T = C_OUT + 4, /* their span [s] */
    C_T_LOST,         /* time the lock was last lost (or acquisition began) [s] */
    C_PHERR_F,        /* the phase error low-passed over C_LOCK_HOLD_S / 4: what the lock detector sees */
    C_AMPERR_F,       /* the amplitude error, likewise */
    C_NOISE_SD,       /* readout noise of each component of the interval's mean a, b [m] (0: off) */
    C_RNG,            /* 4: its xoshiro256** state (uint64 bit patterns) */
    C_N = C_RNG + 4
};
/* the PLL measures a phase only once the drive amplitude exceeds this fraction of the set point */
#define PLL_MIN_AMPLITUDE 1e-3

/* write the loops' outputs (drive V_ac, forcer phasor) into a working electrode table */
static void ctrl_apply(const double *c, double *el, Py_ssize_t ne)
{
    const uint64_t dm = (uint64_t)c[C_DRIVE_MASK], fm = (uint64_t)c[C_FORCER_MASK];
    const double ur = c[C_U], ui = c[C_U + 1], mag = hypot(ur, ui);
    for (Py_ssize_t i = 0; i < ne && i < 64; ++i) {
        double *e = el + i * E_NCOL;
        if (c[C_DRIVE_ON] != 0.0 && (dm >> i & 1u))
            e[E_VAC] = c[C_VAC];
        if (c[C_SENSE_ON] != 0.0 && (fm >> i & 1u)) {
            e[E_VAC] = mag;
            e[E_CPH] = mag > 0.0 ? ur / mag : 1.0;
            e[E_SPH] = mag > 0.0 ? ui / mag : 0.0;
        }
    }
}

/* 1 if the controller buffer is usable: loops off, or intervals, set point and gains set up */
static int ctrl_ok(const double *c, int carrier)
{
    if (!(c[C_WD] > 0.0 && isfinite(c[C_WD])))
        return 0;
    if (c[C_DRIVE_ON] == 0.0 && c[C_SENSE_ON] == 0.0)
        return 1;
    return c[C_TICK_S] > 0.0 && (!carrier || c[C_TICK_STEPS] >= 1.0) && c[C_A_SET] > 0.0 && c[C_VAC_REF] > 0.0 &&
           c[C_KC] != 0.0 && c[C_KF] != 0.0 && (carrier || isfinite(c[C_T_NEXT]));
}

/* one control update from the interval's accumulators (see the block comment above) */
static void ctrl_update(double *c, double *el, Py_ssize_t ne, double t_end)
{
    const double T = c[C_ACC_T];
    if (!(T > 0.0))
        return;
    double ar = c[C_ACC] / T, ai = c[C_ACC + 1] / T, br = c[C_ACC + 2] / T, bi = c[C_ACC + 3] / T;
    for (int i = 0; i < 4; ++i)
        c[C_ACC + i] = 0.0;
    c[C_ACC_T] = 0.0;
    if (c[C_NOISE_SD] > 0.0) {
        /* the loops read the pickoffs, readout noise included */
        uint64_t rng[4];
        double z1, z2, z3, z4;
        memcpy(rng, c + C_RNG, sizeof rng);
        normal_pair(rng, &z1, &z2);
        normal_pair(rng, &z3, &z4);
        memcpy(c + C_RNG, rng, sizeof rng);
        ar += c[C_NOISE_SD] * z1;
        ai += c[C_NOISE_SD] * z2;
        br += c[C_NOISE_SD] * z3;
        bi += c[C_NOISE_SD] * z4;
    }
    const double amp = hypot(ar, ai);
    int sat = 0;
    if (c[C_DRIVE_ON] != 0.0) {
        const double aset = c[C_A_SET];
        const double ea = (aset - amp) / aset;
        double eps = 0.0;
        if (amp > PLL_MIN_AMPLITUDE * aset) {
            /* i a conj(F) = i (xr + i xi) = -xi + i xr */
            const double xr = ar * c[C_FC] + ai * c[C_FS], xi = ai * c[C_FC] - ar * c[C_FS];
            eps = atan2(xr, -xi);
            const double integ = c[C_PLL_I] + c[C_PLL_KI] * eps * T;
            double wd = c[C_WC] + integ + c[C_PLL_KP] * eps;
            const double lim = c[C_WRANGE];
            if (wd > c[C_WC] + lim || wd < c[C_WC] - lim) {
                const int high = wd > c[C_WC];
                wd = high ? c[C_WC] + lim : c[C_WC] - lim;
                sat |= 4;
                /* at the range: the integrator may only move back into it */
                if ((high && integ < c[C_PLL_I]) || (!high && integ > c[C_PLL_I]))
                    c[C_PLL_I] = integ;
            } else {
                c[C_PLL_I] = integ;
            }
            c[C_WD] = wd;
        } else {
            eps = M_PI; /* no phase to measure yet */
        }
        double ia = c[C_AGC_I] + c[C_AGC_KI] * ea * T;
        double v = c[C_V0] * (ia + c[C_AGC_KP] * ea);
        if (v > c[C_VAC_MAX]) {
            v = c[C_VAC_MAX];
            sat |= 1;
            if (ea > 0.0)
                ia = c[C_AGC_I];
        } else if (v < 0.0) {
            v = 0.0;
            sat |= 1;
            if (ea < 0.0)
                ia = c[C_AGC_I];
        }
        c[C_AGC_I] = ia;
        c[C_VAC] = v;
        c[C_PHERR] = eps;
        c[C_AMPERR] = ea;
        /* the lock detector looks at the errors low-passed (readout noise scatters single intervals) */
        const double kf = fmin(1.0, 4.0 * T / c[C_LOCK_HOLD_S]);
        c[C_PHERR_F] += kf * (eps - c[C_PHERR_F]);
        c[C_AMPERR_F] += kf * (ea - c[C_AMPERR_F]);
        if (fabs(c[C_PHERR_F]) < c[C_LOCK_PHASE] && fabs(c[C_AMPERR_F]) < c[C_LOCK_AMP]) {
            c[C_LOCK_TIME] += T;
            if (c[C_LOCKED] == 0.0 && c[C_LOCK_TIME] >= c[C_LOCK_HOLD_S]) {
                c[C_LOCKED] = 1.0;
                c[C_T_LOCKED] = t_end;
            }
        } else {
            if (c[C_LOCKED] != 0.0)
                c[C_T_LOST] = t_end;
            c[C_LOCK_TIME] = 0.0;
            c[C_LOCKED] = 0.0;
        }
    }
    if (c[C_SENSE_ON] != 0.0 && amp > 0.0) {
        const double inv = 1.0 / (amp * amp * c[C_KC]);
        /* e = -(b / a) / kc */
        const double er = -(br * ar + bi * ai) * inv, ei = -(bi * ar - br * ai) * inv;
        const double ir = c[C_FTR_I] + c[C_FTR_KI] * er * T, ii = c[C_FTR_I + 1] + c[C_FTR_KI] * ei * T;
        double rr = ir + c[C_FTR_KP] * er, ri = ii + c[C_FTR_KP] * ei;
        /* u = i s r a, s = wd g1m / kf: r a = (rr ar - ri ai) + i (rr ai + ri ar) */
        const double s = c[C_WD] * c[C_G1M] / c[C_KF];
        double ur = -s * (rr * ai + ri * ar), ui = s * (rr * ar - ri * ai);
        const double um = hypot(ur, ui);
        if (um > c[C_UMAX]) {
            const double k = c[C_UMAX] / um;
            ur *= k;
            ui *= k;
            rr *= k;
            ri *= k;
            sat |= 2;
        } else {
            c[C_FTR_I] = ir;
            c[C_FTR_I + 1] = ii;
        }
        c[C_R] = rr;
        c[C_R + 1] = ri;
        c[C_U] = ur;
        c[C_U + 1] = ui;
    }
    c[C_SAT] = (double)sat;
    ctrl_apply(c, el, ne);
}

/* the exactly propagated force blocks (B, P, P2) for the loops' present outputs: the drive's
 * scaled by V_ac / V_ac_ref, plus the forcer's k_f u */
static void ctrl_forced_blocks(const double *c, const double *mats_in, double *mats)
{
    const double kd = c[C_DRIVE_ON] != 0.0 ? c[C_VAC] / c[C_VAC_REF] : 1.0;
    const double fr = c[C_SENSE_ON] != 0.0 ? c[C_KF] * c[C_U] : 0.0;
    const double fi = c[C_SENSE_ON] != 0.0 ? c[C_KF] * c[C_U + 1] : 0.0;
    for (int j = 0; j < 24; ++j)
        mats[OFF_B + j] = kd * mats_in[OFF_B + j] + fr * mats_in[OFF_UR + j] + fi * mats_in[OFF_UI + j];
}

/*
 * Advance nsteps. Returns the status; *done receives the number of completed steps. With a
 * controller buffer c (enum C_*, may be NULL) the loops run every C_TICK_STEPS steps.
 */
static int run_steps(double *x, double *io, const double *p, const double *el_in, Py_ssize_t ne,
                     const double *mats_in, double *ring, Py_ssize_t spc, double *raw,
                     Py_ssize_t nsteps, const double *marks, Py_ssize_t nmarks, double *snaps,
                     Py_ssize_t *done, double *ctl)
{
    Py_ssize_t mi = 0;
    /* working copies: the loops set electrode voltages and scale the exactly propagated drive */
    double el[(ne > 0 ? ne : 1) * E_NCOL], mats[MATS_LEN];
    memcpy(el, el_in, sizeof(double) * (size_t)(ne * E_NCOL));
    memcpy(mats, mats_in, sizeof mats);
    const int loops = ctl != NULL && (ctl[C_DRIVE_ON] != 0.0 || ctl[C_SENSE_ON] != 0.0);
    if (ctl != NULL)
        ctrl_apply(ctl, el, ne);
    if (loops)
        ctrl_forced_blocks(ctl, mats_in, mats);
    const double *L = mats + 16 * MAT_L, *E = mats + 16 * MAT_E, *E2 = mats + 16 * MAT_E2;
    const double *Q = mats + 16 * MAT_Q, *F1 = mats + 16 * MAT_F1, *F2 = mats + 16 * MAT_F2;
    const double *F3 = mats + 16 * MAT_F3, *P = mats + OFF_P, *P2 = mats + OFF_P2;
    const double h = io[IO_H], omega_dot = io[IO_OMEGA_DOT];
    double wd = ctl != NULL ? ctl[C_WD] : io[IO_WD];
    const double t_start = io[IO_T], omega_start = io[IO_OMEGA];
    double phase = io[IO_PHASE];
    double mingap = io[IO_MINGAP];
    Py_ssize_t pos = (Py_ssize_t)io[IO_RINGPOS];
    double *sum = ring + 4 * spc; /* running sum of the ring buffer */
    double dphi_half = 0.5 * wd * h;
    const double inv_spc = 1.0 / (double)spc;
    const double kick = io[IO_NOISE_V];
    uint64_t rng[4];
    memcpy(rng, io + IO_RNG, sizeof rng);
    int status = ST_OK;
    Py_ssize_t k;

    /* drive reference by rotation: cos/sin once per call, then exact-angle rotations by
     * omega h / 2, renormalised every step (no trigonometric calls in the loop) */
    double cr = cos(dphi_half), sr = sin(dphi_half);
    double c0 = cos(phase), s0 = sin(phase);
    /* electrode weights at the step's start, middle and end phase; the end's are the next
     * step's start (each computed once per step) */
    double w0[ne > 0 ? ne : 1], wh[ne > 0 ? ne : 1], w1[ne > 0 ? ne : 1];
    electrode_weights(el, ne, c0, s0, p, w0);

    for (k = 0; k < nsteps; ++k) {
        const double t = t_start + (double)k * h;
        const double om0 = omega_start + omega_dot * (t - t_start);
        const double omh = om0 + omega_dot * 0.5 * h;
        const double om1 = om0 + omega_dot * h;
        const double ch = c0 * cr - s0 * sr, sh = s0 * cr + c0 * sr;
        double c1 = ch * cr - sh * sr, s1 = sh * cr + ch * sr;
        {
            const double norm = 0.5 * (3.0 - (c1 * c1 + s1 * s1));
            c1 *= norm;
            s1 *= norm;
        }
        double next_phase = phase + 2.0 * dphi_half;
        if (next_phase >= TWO_PI)
            next_phase -= TWO_PI;

        double nx[2], na[2], nb[2], nc[2], a[4], b[4], c[4], e2x[4], tmp[4], tmp2[2], xn[4];
        double g, margin;
        electrode_weights(el, ne, ch, sh, p, wh);
        electrode_weights(el, ne, c1, s1, p, w1);
        rg_remainder(x, c0, s0, w0, om0, omega_dot, p, el, ne, L, nx);
        matvec(E2, x, e2x);
        add_forced(P2, c0, s0, e2x);
        matvec13(Q, nx, tmp);
        for (int i = 0; i < 4; ++i)
            a[i] = e2x[i] + tmp[i];
        rg_remainder(a, ch, sh, wh, omh, omega_dot, p, el, ne, L, na);
        matvec13(Q, na, tmp);
        for (int i = 0; i < 4; ++i)
            b[i] = e2x[i] + tmp[i];
        rg_remainder(b, ch, sh, wh, omh, omega_dot, p, el, ne, L, nb);
        matvec(E2, a, c);
        add_forced(P2, ch, sh, c);
        for (int i = 0; i < 2; ++i)
            tmp2[i] = 2.0 * nb[i] - nx[i];
        matvec13(Q, tmp2, tmp);
        for (int i = 0; i < 4; ++i)
            c[i] += tmp[i];
        rg_remainder(c, c1, s1, w1, om1, omega_dot, p, el, ne, L, nc);

        matvec(E, x, xn);
        add_forced(P, c0, s0, xn);
        matvec13(F1, nx, tmp);
        for (int i = 0; i < 4; ++i)
            xn[i] += tmp[i];
        for (int i = 0; i < 2; ++i)
            tmp2[i] = na[i] + nb[i];
        matvec13(F2, tmp2, tmp);
        for (int i = 0; i < 4; ++i)
            xn[i] += 2.0 * tmp[i];
        matvec13(F3, nc, tmp);
        for (int i = 0; i < 4; ++i)
            xn[i] += tmp[i];

        if (kick > 0.0) {
            /* thermomechanical force noise: white, one-sided PSD 4 kB T c per mode, as one
             * velocity impulse per step (an iid impulse train is white at every frequency; the
             * linear response to it is propagated exactly) */
            double z1, z2;
            normal_pair(rng, &z1, &z2);
            xn[1] += kick * z1;
            xn[3] += kick * z2;
        }
        if (!isfinite(xn[0] + xn[1] + xn[2] + xn[3])) {
            status = ST_NONFINITE;
            break;
        }
        /* gaps at the new state */
        g = INFINITY;
        margin = INFINITY;
        {
            const double q2n = xn[0] * xn[0] + xn[2] * xn[2];
            for (Py_ssize_t i = 0; i < ne; ++i) {
                const double *e = el + i * E_NCOL;
                const double gi = e[E_GAP] - (xn[0] * e[E_C] + xn[2] * e[E_S] - 0.5 * p[P_KAPPA] * q2n);
                if (gi < g)
                    g = gi;
                if (gi - e[E_GMIN] < margin)
                    margin = gi - e[E_GMIN];
            }
        }
        memcpy(x, xn, sizeof xn);
        phase = next_phase;
        c0 = c1;
        s0 = s1;
        if (ne > 0)
            memcpy(w0, w1, sizeof(double) * (size_t)ne);
        if (g < mingap)
            mingap = g;

        /* demodulator: mix with the drive reference, one-cycle boxcar, accumulate */
        {
            double prod[4] = {x[0] * c1, x[0] * s1, x[2] * c1, x[2] * s1};
            double *slot = ring + 4 * pos;
            for (int i = 0; i < 4; ++i) {
                sum[i] += prod[i] - slot[i];
                slot[i] = prod[i];
            }
            if (++pos == spc) {
                /* refresh the running sum from the buffer once a cycle (no drift) */
                pos = 0;
                for (int i = 0; i < 4; ++i) {
                    double s = 0.0;
                    for (Py_ssize_t j = 0; j < spc; ++j)
                        s += ring[4 * j + i];
                    sum[i] = s;
                }
            }
            for (int i = 0; i < 4; ++i)
                io[IO_ACC + i] += sum[i] * inv_spc;
            io[IO_COUNT] += 1.0;
        }
        if (ctl != NULL) {
            /* what the loops applied over this step, for the output sample */
            ctl[C_OUT] += ctl[C_R] * h;
            ctl[C_OUT + 1] += ctl[C_R + 1] * h;
            ctl[C_OUT + 2] += ctl[C_VAC] * h;
            ctl[C_OUT + 3] += wd * h;
            ctl[C_OUT_T] += h;
        }
        if (mi < nmarks && (double)(k + 1) == marks[mi]) {
            double *row = snaps + SNAP_COLS * mi;
            for (int i = 0; i < 4; ++i) {
                row[i] = io[IO_ACC + i];
                io[IO_ACC + i] = 0.0;
                row[5 + i] = x[i];
            }
            row[4] = io[IO_COUNT];
            row[9] = mingap;
            io[IO_COUNT] = 0.0;
            mingap = INFINITY;
            if (ctl != NULL) {
                for (int i = 0; i < 5; ++i) {
                    row[SNAP_OUT + i] = ctl[C_OUT + i];
                    ctl[C_OUT + i] = 0.0;
                }
                row[SNAP_LOCK] = ctl[C_LOCKED];
                row[SNAP_SAT] = ctl[C_SAT];
            } else {
                for (int i = SNAP_OUT; i < SNAP_COLS; ++i)
                    row[i] = 0.0;
            }
            ++mi;
        }
        if (loops) {
            /* the control interval: envelopes a = 2 <A (cos - i sin)>, b likewise; whole drive
             * cycles, so the carrier cancels */
            ctl[C_ACC] += 2.0 * x[0] * c1 * h;
            ctl[C_ACC + 1] -= 2.0 * x[0] * s1 * h;
            ctl[C_ACC + 2] += 2.0 * x[2] * c1 * h;
            ctl[C_ACC + 3] -= 2.0 * x[2] * s1 * h;
            ctl[C_ACC_T] += h;
            ctl[C_TICK_POS] += 1.0;
            if (ctl[C_TICK_POS] >= ctl[C_TICK_STEPS]) {
                ctl[C_TICK_POS] = 0.0;
                ctrl_update(ctl, el, ne, t + h);
                ctrl_forced_blocks(ctl, mats_in, mats);
                if (ctl[C_DRIVE_ON] != 0.0) {
                    wd = ctl[C_WD];
                    dphi_half = 0.5 * wd * h;
                    cr = cos(dphi_half);
                    sr = sin(dphi_half);
                }
                /* the next step starts with the new voltages */
                electrode_weights(el, ne, c0, s0, p, w0);
            }
        }
        if (raw) {
            double *r = raw + 5 * k;
            r[0] = t + h;
            r[1] = x[0];
            r[2] = x[1];
            r[3] = x[2];
            r[4] = x[3];
        }
        if (margin < 0.0) {
            status = ST_PULL_IN;
            ++k;
            break;
        }
    }
    *done = k;
    memcpy(io + IO_RNG, rng, sizeof rng);
    io[IO_T] = t_start + (double)k * h;
    io[IO_OMEGA] = omega_start + omega_dot * (io[IO_T] - t_start);
    io[IO_PHASE] = phase;
    io[IO_RINGPOS] = (double)pos;
    io[IO_MINGAP] = mingap;
    return status;
}

/* ---- Python binding ----------------------------------------------------------------- */

static int get_f64(PyObject *obj, Py_buffer *view, int writable, const char *name)
{
    int flags = PyBUF_C_CONTIGUOUS | PyBUF_FORMAT | (writable ? PyBUF_WRITABLE : 0);
    if (PyObject_GetBuffer(obj, view, flags) != 0)
        return -1;
    if (view->itemsize != 8 || !view->format || strcmp(view->format, "d") != 0) {
        PyErr_Format(PyExc_TypeError, "%s must be a C-contiguous float64 buffer", name);
        PyBuffer_Release(view);
        return -1;
    }
    return 0;
}

/* ---- envelope (averaged) model, docs/model.md section 8 --------------------------------
 *
 * With A = A0 + Re(a e^{i phi}), A' = Re(i w a e^{i phi}) (phi the drive phase, w its rate)
 * and the same for B, averaging Eqs. 12-13 over one drive cycle gives
 *
 *     da/dt = (f1_A + w^2 a) / (2 i w),      db/dt = (f1_B + w^2 b) / (2 i w),
 *
 * f1 = (2/K) sum_j f(q(phi_j), q'(phi_j), phi_j) e^{-i phi_j} the first harmonic of the full
 * acceleration by K-point quadrature over the cycle (every force of the carrier model,
 * electrodes of any layout included). The static offsets (A0, B0) are quasi-static: after
 * every step they move by the mean acceleration over w^2 (a Newton step of <f> = 0).
 * Stepped by classical RK4 with the last slope reused (FSAL); the envelope's integral over
 * each step (the demodulator's input) is the fourth-order Hermite rule.
 */
enum { ENV_K = 6, ENV_K_MAX = 24 };  /* quadrature nodes per drive cycle: default and largest */
/* envelope state: a (re, im), b (re, im), offsets A0, B0, the slope at the state (4) and its
 * flag, then the demodulator's running integral of (a, b) since the last sample [m s] (4),
 * its span [s] and the smallest gap since the last sample [m] */
enum { S_AR = 0, S_AI, S_BR, S_BI, S_A0, S_B0, S_K1, S_K1OK = S_K1 + 4, S_ACC, S_SPAN = S_ACC + 4, S_GMIN,
       S_NOISE, S_RNG, S_K = S_RNG + 4, S_PHASE, S_OMD, S_N };
/* S_NOISE: thermomechanical noise density of each envelope component [m/sqrt(s)] (0: off);
 * S_RNG: the xoshiro256** state (uint64 bit patterns); S_K: quadrature nodes per cycle
 * (ENV_K .. ENV_K_MAX; 0 = ENV_K), more where the electrode gap nonlinearity is strong */
/* S_PHASE: the drive phase phi [rad] in [0, 2 pi) at the state's time (it advances by the
 * controller's drive frequency C_WD); S_OMD: the angular acceleration [rad/s^2] the cached slope
 * S_K1 was taken with (the slope holds the angular-acceleration (Euler) force, which jumps where the
 * input's slope does: a step's first slope is corrected to its own) */
/* per-sample output row: the integral of a and b over the sample's interval [m s] (4), the
 * interval's length [s], the smallest gap in it [m], the state at the sample time (6), the
 * drive phase there [rad], then the controller's integrals over the interval as in a carrier
 * snapshot (SNAP_OUT..: r (2) [rad], V_ac [V s], wd [rad], their span [s]), lock flag, saturation */
enum { R_INT = 0, R_SPAN = 4, R_GMIN, R_STATE, R_PHASE = R_STATE + 6, R_OUT, R_OUT_T = R_OUT + 4, R_LOCK, R_SAT,
       R_N };

/* cos, sin of the K quadrature nodes phi_j = 2 pi j / K */
static void env_nodes(double *cs, int K)
{
    for (int j = 0; j < K; ++j) {
        cs[2 * j] = cos(TWO_PI * j / K);
        cs[2 * j + 1] = sin(TWO_PI * j / K);
    }
}

/* slope of (a, b) at envelope state y (uses y[0..5]); mean acceleration to *mean (2); with
 * gmin/margin, the smallest gap over the cycle and its margin to pull-in, analytically per
 * electrode: d - (A0 c + B0 s) - |a c + b s| (conservative: the kappa term only widens it) */
static void env_rhs(const double *y, double wd, double omega, double omega_dot, const double *p,
                    const double *el, Py_ssize_t ne, const double *cs, int K, const double *wtab, double *dy,
                    double *mean, double *gmin, double *margin)
{
    double far = 0.0, fai = 0.0, fbr = 0.0, fbi = 0.0, ma = 0.0, mb = 0.0;
    for (int j = 0; j < K; ++j) {
        const double c = cs[2 * j], s = cs[2 * j + 1];
        double x[4], acc[2];
        x[0] = y[S_A0] + y[S_AR] * c - y[S_AI] * s;
        x[1] = -wd * (y[S_AR] * s + y[S_AI] * c);
        x[2] = y[S_B0] + y[S_BR] * c - y[S_BI] * s;
        x[3] = -wd * (y[S_BR] * s + y[S_BI] * c);
        rg_accel_w(x, wtab + j * ne, omega, omega_dot, p, el, ne, acc, NULL);
        far += acc[0] * c;
        fai -= acc[0] * s;
        fbr += acc[1] * c;
        fbi -= acc[1] * s;
        ma += acc[0];
        mb += acc[1];
    }
    const double k2 = 2.0 / K, w2 = wd * wd, inv = 1.0 / (2.0 * wd);
    /* (f1 + w^2 a) / (2 i w) = -i z / (2 w): real part z_i / (2 w), imaginary -z_r / (2 w) */
    dy[0] = (k2 * fai + w2 * y[S_AI]) * inv;
    dy[1] = -(k2 * far + w2 * y[S_AR]) * inv;
    dy[2] = (k2 * fbi + w2 * y[S_BI]) * inv;
    dy[3] = -(k2 * fbr + w2 * y[S_BR]) * inv;
    mean[0] = ma / K;
    mean[1] = mb / K;
    if (gmin || margin) {
        double g = INFINITY, m = INFINITY;
        for (Py_ssize_t i = 0; i < ne; ++i) {
            const double *e = el + i * E_NCOL;
            const double re = y[S_AR] * e[E_C] + y[S_BR] * e[E_S], im = y[S_AI] * e[E_C] + y[S_BI] * e[E_S];
            const double gi = e[E_GAP] - (y[S_A0] * e[E_C] + y[S_B0] * e[E_S]) - sqrt(re * re + im * im);
            if (gi < g)
                g = gi;
            if (gi - e[E_GMIN] < m)
                m = gi - e[E_GMIN];
        }
        if (gmin)
            *gmin = g;
        if (margin)
            *margin = m;
    }
}

/* integral from 0 to theta h of the cubic Hermite interpolant of y over a step h with end
 * values y0, y1 and slopes k0, k1 (component i), divided by h */
static inline double hermite_integral(double th, double y0, double y1, double hk0, double hk1)
{
    const double t2 = th * th, t3 = t2 * th, t4 = t3 * th;
    return (0.5 * t4 - t3 + th) * y0 + (0.25 * t4 - 2.0 * t3 / 3.0 + 0.5 * t2) * hk0 + (t3 - 0.5 * t4) * y1 +
           (0.25 * t4 - t3 / 3.0) * hk1;
}

static inline double hermite_value(double th, double y0, double y1, double hk0, double hk1)
{
    const double t2 = th * th, t3 = t2 * th;
    return (2.0 * t3 - 3.0 * t2 + 1.0) * y0 + (t3 - 2.0 * t2 + th) * hk0 + (3.0 * t2 - 2.0 * t3) * y1 +
           (t3 - t2) * hk1;
}

/* the electrode weights at the K quadrature nodes (K x ne) */
static void env_weights(const double *el, Py_ssize_t ne, const double *cs, int K, const double *p, double *wtab)
{
    for (int j = 0; j < K; ++j)
        for (Py_ssize_t i = 0; i < ne; ++i)
            wtab[j * ne + i] = electrode_weight(el + i * E_NCOL, cs[2 * j], cs[2 * j + 1], p);
}

static int env_steps(double *st, const double *p, const double *el_in, Py_ssize_t ne, double *ctl, double t0,
                     const double *hs, const double *rates, Py_ssize_t nsteps, const double *marks,
                     Py_ssize_t nmarks, double *rows, Py_ssize_t *done, Py_ssize_t *marks_done)
{
    const int K = st[S_K] >= ENV_K && st[S_K] <= ENV_K_MAX ? (int)st[S_K] : ENV_K;
    double cs[2 * ENV_K_MAX], mean[2], g, m;
    double wtab[ENV_K_MAX * (ne > 0 ? ne : 1)];
    double el[(ne > 0 ? ne : 1) * E_NCOL];
    int status = ST_OK;
    Py_ssize_t k, mi = 0;
    double t = t0;
    const double noise = st[S_NOISE], decay = p[P_C] / (2.0 * p[P_M0]);
    const int loops = ctl[C_DRIVE_ON] != 0.0 || ctl[C_SENSE_ON] != 0.0;
    double wd = ctl[C_WD], phase = st[S_PHASE];
    uint64_t rng[4];
    memcpy(rng, st + S_RNG, sizeof rng);
    memcpy(el, el_in, sizeof(double) * (size_t)(ne * E_NCOL));
    ctrl_apply(ctl, el, ne);
    env_nodes(cs, K);
    env_weights(el, ne, cs, K, p, wtab);
    if (st[S_K1OK] == 0.0) {
        env_rhs(st, wd, rates[0], 0.0, p, el, ne, cs, K, wtab, st + S_K1, mean, NULL, NULL);
        st[S_K1OK] = 1.0;
        st[S_OMD] = 0.0;
    }
    for (k = 0; k < nsteps; ++k) {
        const double h = hs[k];
        const double om0 = rates[2 * k], omh = rates[2 * k + 1], om1 = rates[2 * k + 2];
        const double omd = (om1 - om0) / h;
        if (omd != st[S_OMD]) {
            /* the Euler force's part of the cached slope, to this step's angular acceleration: it
             * projects as d(a, b)/dt += g (b_i, -b_r, -a_i, a_r), g = G2 d(omega') / (2 m0 w) (the
             * state-dependent mass coupling is left out: of order (kappa q)^2 of this) */
            const double g = p[P_G2] * (omd - st[S_OMD]) / (2.0 * p[P_M0] * wd);
            st[S_K1] += g * st[S_BI];
            st[S_K1 + 1] -= g * st[S_BR];
            st[S_K1 + 2] -= g * st[S_AI];
            st[S_K1 + 3] += g * st[S_AR];
            st[S_OMD] = omd;
        }
        const double *k1 = st + S_K1;
        double y[6], k2[4], k3[4], k4[4], y1[6], k1n[4];
        memcpy(y, st, sizeof y);
        memcpy(y1, st, sizeof y1);
        for (int i = 0; i < 4; ++i)
            y[i] = st[i] + 0.5 * h * k1[i];
        env_rhs(y, wd, omh, omd, p, el, ne, cs, K, wtab, k2, mean, NULL, NULL);
        for (int i = 0; i < 4; ++i)
            y[i] = st[i] + 0.5 * h * k2[i];
        env_rhs(y, wd, omh, omd, p, el, ne, cs, K, wtab, k3, mean, NULL, NULL);
        for (int i = 0; i < 4; ++i)
            y[i] = st[i] + h * k3[i];
        env_rhs(y, wd, om1, omd, p, el, ne, cs, K, wtab, k4, mean, NULL, NULL);
        for (int i = 0; i < 4; ++i)
            y1[i] = st[i] + h / 6.0 * (k1[i] + 2.0 * (k2[i] + k3[i]) + k4[i]);
        if (noise > 0.0) {
            /* thermomechanical noise projected on the envelopes: complex white, each component
             * of density noise; the increment over the step has the exact variance of the
             * decaying envelope, noise^2 (1 - e^{-2 lambda h}) / (2 lambda) */
            const double var = decay > 0.0 ? -expm1(-2.0 * decay * h) / (2.0 * decay) : h;
            const double sd = noise * sqrt(var);
            double z1, z2, z3, z4;
            normal_pair(rng, &z1, &z2);
            normal_pair(rng, &z3, &z4);
            y1[0] += sd * z1;
            y1[1] += sd * z2;
            y1[2] += sd * z3;
            y1[3] += sd * z4;
        }
        env_rhs(y1, wd, om1, omd, p, el, ne, cs, K, wtab, k1n, mean, &g, &m);
        if (!isfinite(y1[0] + y1[1] + y1[2] + y1[3] + k1n[0] + k1n[1] + k1n[2] + k1n[3] + mean[0] + mean[1])) {
            status = ST_NONFINITE;
            break;
        }
        if (g < st[S_GMIN])
            st[S_GMIN] = g;
        /* samples inside this step: Hermite interpolation of the envelope (dense output) */
        const double t1 = t + h;
        double done_theta = 0.0, done_int[4] = {0.0, 0.0, 0.0, 0.0};
        const double applied[4] = {ctl[C_R], ctl[C_R + 1], ctl[C_VAC], wd};
        while (mi < nmarks && marks[mi] <= t1 + 1e-6 * h) {
            double th = (marks[mi] - t) / h;
            if (th > 1.0)
                th = 1.0;
            if (th < 0.0)
                th = 0.0;
            double *row = rows + R_N * mi;
            for (int i = 0; i < 4; ++i) {
                const double ii = h * hermite_integral(th, st[i], y1[i], h * k1[i], h * k1n[i]);
                row[R_INT + i] = st[S_ACC + i] + ii - done_int[i];
                done_int[i] = ii;
                st[S_ACC + i] = 0.0;
                row[R_STATE + i] = hermite_value(th, st[i], y1[i], h * k1[i], h * k1n[i]);
            }
            const double dth = th - done_theta;
            row[R_SPAN] = st[S_SPAN] + dth * h;
            st[S_SPAN] = 0.0;
            done_theta = th;
            row[R_GMIN] = st[S_GMIN];
            st[S_GMIN] = g;
            row[R_STATE + 4] = st[S_A0];
            row[R_STATE + 5] = st[S_B0];
            row[R_PHASE] = fmod(phase + wd * th * h, TWO_PI);
            for (int i = 0; i < 4; ++i) {
                row[R_OUT + i] = ctl[C_OUT + i] + applied[i] * dth * h;
                ctl[C_OUT + i] = 0.0;
            }
            row[R_OUT_T] = ctl[C_OUT_T] + dth * h;
            ctl[C_OUT_T] = 0.0;
            row[R_LOCK] = ctl[C_LOCKED];
            row[R_SAT] = ctl[C_SAT];
            ++mi;
        }
        double step_int[4];
        for (int i = 0; i < 4; ++i) {
            step_int[i] = 0.5 * h * (st[i] + y1[i]) + h * h / 12.0 * (k1[i] - k1n[i]);
            st[S_ACC + i] += step_int[i] - done_int[i];
            ctl[C_OUT + i] += applied[i] * (1.0 - done_theta) * h;
        }
        ctl[C_OUT_T] += (1.0 - done_theta) * h;
        st[S_SPAN] += (1.0 - done_theta) * h;
        if (done_theta == 1.0)
            st[S_GMIN] = INFINITY;
        /* quasi-static offsets: one Newton step of <f>(A0, B0) = 0 per step */
        y1[S_A0] += mean[0] / (wd * wd);
        y1[S_B0] += mean[1] / (wd * wd);
        memcpy(st, y1, sizeof y1);
        memcpy(st + S_K1, k1n, sizeof k1n);
        st[S_OMD] = omd;
        t = t1;
        phase = fmod(phase + wd * h, TWO_PI);
        if (loops) {
            for (int i = 0; i < 4; ++i)
                ctl[C_ACC + i] += step_int[i];
            ctl[C_ACC_T] += h;
            if (t1 >= ctl[C_T_NEXT] - 1e-6 * ctl[C_TICK_S]) {
                /* a control update (the caller puts every update time on a step end) */
                ctrl_update(ctl, el, ne, t1);
                ctl[C_T_NEXT] += ctl[C_TICK_S];
                wd = ctl[C_WD];
                env_weights(el, ne, cs, K, p, wtab);
                env_rhs(st, wd, om1, omd, p, el, ne, cs, K, wtab, st + S_K1, mean, NULL, NULL);
            }
        }
        if (m < 0.0) {
            status = ST_PULL_IN;
            ++k;
            break;
        }
    }
    *done = k;
    *marks_done = mi;
    memcpy(st + S_RNG, rng, sizeof rng);
    st[S_PHASE] = phase;
    return status;
}

PyDoc_STRVAR(envelope_run_doc,
"envelope_run(state, params, electrodes, ctrl, t0, hs, rates, marks, rows)\n"
"    -> (status, steps_done, marks_done)\n\n"
"Advance one ring's averaged (envelope) model from time t0 [s] by len(hs) RK4 steps of the\n"
"given lengths [s]; rates holds the input rate at the start, middle and end of every step\n"
"(2 len(hs) + 1 values, rad/s). For every sample time in marks (increasing, within the\n"
"steps) a row of rows (len(marks), 12) receives the envelope integral since the previous\n"
"sample, its span, the smallest gap, the state and drive phase at the sample time and the\n"
"controller's outputs over the interval. ctrl (enum C_*) holds the drive frequency and the\n"
"loops (which run at C_T_NEXT + k C_TICK_S; those times must be step ends).");

static PyObject *py_envelope_run(PyObject *self, PyObject *args)
{
    PyObject *o_st, *o_p, *o_el, *o_ctl, *o_hs, *o_rates, *o_marks, *o_rows;
    double t0;
    Py_buffer b[8];
    int nb = 0, status = 0;
    Py_ssize_t done = 0, mdone = 0;
    PyObject *result = NULL;
    (void)self;

    if (!PyArg_ParseTuple(args, "OOOOdOOOO", &o_st, &o_p, &o_el, &o_ctl, &t0, &o_hs, &o_rates, &o_marks, &o_rows))
        return NULL;
    if (get_f64(o_st, &b[nb], 1, "state") < 0) goto cleanup;
    ++nb;
    if (get_f64(o_p, &b[nb], 0, "params") < 0) goto cleanup;
    ++nb;
    if (get_f64(o_el, &b[nb], 0, "electrodes") < 0) goto cleanup;
    ++nb;
    if (get_f64(o_hs, &b[nb], 0, "hs") < 0) goto cleanup;
    ++nb;
    if (get_f64(o_rates, &b[nb], 0, "rates") < 0) goto cleanup;
    ++nb;
    if (get_f64(o_marks, &b[nb], 0, "marks") < 0) goto cleanup;
    ++nb;
    if (get_f64(o_rows, &b[nb], 1, "rows") < 0) goto cleanup;
    ++nb;
    if (get_f64(o_ctl, &b[nb], 1, "ctrl") < 0) goto cleanup;
    ++nb;
    {
        const Py_ssize_t nsteps = b[3].len / 8, nmarks = b[5].len / 8;
        if (b[0].len != S_N * 8 || b[1].len != P_NPARAM * 8 || b[2].len % (E_NCOL * 8) != 0 ||
            b[4].len != (2 * nsteps + 1) * 8 || b[6].len < nmarks * R_N * 8 || b[7].len != C_N * 8 ||
            b[2].len > 64 * E_NCOL * 8 || !ctrl_ok((const double *)b[7].buf, 0) || !isfinite(t0)) {
            PyErr_SetString(PyExc_ValueError, "ringkernel.envelope_run: buffer sizes do not match the layout");
            goto cleanup;
        }
        const double *hs = (const double *)b[3].buf, *marks = (const double *)b[5].buf;
        for (Py_ssize_t k = 0; k < nsteps; ++k) {
            if (!(hs[k] > 0.0 && isfinite(hs[k]))) {
                PyErr_SetString(PyExc_ValueError, "ringkernel.envelope_run: step lengths must be positive");
                goto cleanup;
            }
        }
        for (Py_ssize_t j = 0; j < nmarks; ++j) {
            if (!(marks[j] >= t0 && (j == 0 || marks[j] >= marks[j - 1]))) {
                PyErr_SetString(PyExc_ValueError, "ringkernel.envelope_run: marks must increase from t0");
                goto cleanup;
            }
        }
        const Py_ssize_t ne = b[2].len / (E_NCOL * 8);
        Py_BEGIN_ALLOW_THREADS
        status = env_steps((double *)b[0].buf, (const double *)b[1].buf, (const double *)b[2].buf, ne,
                           (double *)b[7].buf, t0,
                           hs, (const double *)b[4].buf, nsteps, marks, nmarks, (double *)b[6].buf, &done,
                           &mdone);
        Py_END_ALLOW_THREADS
    }
    result = Py_BuildValue("inn", status, done, mdone);
cleanup:
    while (nb > 0)
        PyBuffer_Release(&b[--nb]);
    return result;
}

/* ---- CSV text of numeric rows (the offline tools' writer) ----------------------------- */

enum { FMT_SIG9 = 0, FMT_FIXED9 = 1, FMT_NAME = 2 };
static double pow10_table[2 * 330 + 1]; /* 10^k for k in [-330, 330], filled at module init */

static void init_pow10(void)
{
    for (int k = -330; k <= 330; ++k)
        pow10_table[k + 330] = pow(10.0, (double)k);
}

static inline double p10(int k)
{
    return (k >= -330 && k <= 330) ? pow10_table[k + 330] : pow(10.0, (double)k);
}

static char *put_uint(char *o, unsigned long long v, int min_digits)
{
    char buf[24];
    int n = 0;
    do {
        buf[n++] = (char)('0' + v % 10);
        v /= 10;
    } while (v || n < min_digits);
    while (n)
        *o++ = buf[--n];
    return o;
}

/* x times 10^(8 - e): its 9 significant digits as a number in [1e8, 1e9) (subnormals too) */
static inline double scale9(double x, int e)
{
    const int k = 8 - e;
    if (k > 300)
        return (x * 1e300) * p10(k - 300);
    return k >= 0 ? x * p10(k) : x / p10(-k);
}

/* x with 9 significant digits, as printf's %.9g would choose notation (trailing zeros cut) */
static char *put_sig9(char *o, double x)
{
    if (x != x) {
        memcpy(o, "nan", 3);
        return o + 3;
    }
    if (x < 0.0) {
        *o++ = '-';
        x = -x;
    }
    if (x == 0.0) {
        *o++ = '0';
        return o;
    }
    if (isinf(x)) {
        memcpy(o, "inf", 3);
        return o + 3;
    }
    /* decimal exponent from the binary one (frexp, no log10), corrected against the table */
    int e2;
    frexp(x, &e2);
    int e = (int)floor((double)(e2 - 1) * 0.30102999566398119521);
    if (x >= p10(e + 1))
        ++e;
    unsigned long long d = (unsigned long long)llround(scale9(x, e));
    if (d >= 1000000000ULL) {
        ++e;
        d = (unsigned long long)llround(scale9(x, e));
    } else if (d < 100000000ULL) {
        --e;
        d = (unsigned long long)llround(scale9(x, e));
    }
    if (d >= 1000000000ULL) { /* rounding carried to the next decade */
        d /= 10;
        ++e;
    }
    char dig[9];
    for (int i = 8; i >= 0; --i) {
        dig[i] = (char)('0' + d % 10);
        d /= 10;
    }
    int nd = 9;
    while (nd > 1 && dig[nd - 1] == '0')
        --nd;
    if (e >= -4 && e < 9) {
        if (e >= 0) {
            for (int i = 0; i <= e; ++i)
                *o++ = i < nd ? dig[i] : '0';
            if (nd > e + 1) {
                *o++ = '.';
                for (int i = e + 1; i < nd; ++i)
                    *o++ = dig[i];
            }
        } else {
            *o++ = '0';
            *o++ = '.';
            for (int i = 0; i < -e - 1; ++i)
                *o++ = '0';
            for (int i = 0; i < nd; ++i)
                *o++ = dig[i];
        }
        return o;
    }
    *o++ = dig[0];
    if (nd > 1) {
        *o++ = '.';
        for (int i = 1; i < nd; ++i)
            *o++ = dig[i];
    }
    *o++ = 'e';
    *o++ = e < 0 ? '-' : '+';
    return put_uint(o, (unsigned long long)(e < 0 ? -e : e), 2);
}

/* x with 9 decimals (%.9f) for |x| < 9e9; larger or non-finite values fall back to put_sig9 */
static char *put_fixed9(char *o, double x)
{
    if (!(fabs(x) < 9e9))
        return put_sig9(o, x);
    if (x < 0.0) {
        *o++ = '-';
        x = -x;
    }
    const long long v = llround(x * 1e9);
    o = put_uint(o, (unsigned long long)(v / 1000000000LL), 1);
    *o++ = '.';
    return put_uint(o, (unsigned long long)(v % 1000000000LL), 9);
}

PyDoc_STRVAR(format_rows_doc,
"format_rows(values, formats, names) -> bytes\n\n"
"CSV text of values (n, m) float64, one line per row: column j as formats[j] says\n"
"(0: 9 significant digits like %.9g; 1: 9 decimals like %.9f; 2: names[int(value)]).");

static PyObject *py_format_rows(PyObject *self, PyObject *args)
{
    PyObject *o_v, *o_f, *o_names, *result = NULL;
    Py_buffer bv, bf;
    int have_v = 0, have_f = 0;
    const char **names = NULL;
    Py_ssize_t *name_len = NULL, nnames = 0;
    (void)self;
    if (!PyArg_ParseTuple(args, "OOO!", &o_v, &o_f, &PyTuple_Type, &o_names))
        return NULL;
    if (get_f64(o_v, &bv, 0, "values") < 0) goto cleanup;
    have_v = 1;
    if (get_f64(o_f, &bf, 0, "formats") < 0) goto cleanup;
    have_f = 1;
    nnames = PyTuple_GET_SIZE(o_names);
    names = PyMem_Malloc(sizeof(char *) * (size_t)(nnames + 1));
    name_len = PyMem_Malloc(sizeof(Py_ssize_t) * (size_t)(nnames + 1));
    if (!names || !name_len) {
        PyErr_NoMemory();
        goto cleanup;
    }
    Py_ssize_t longest = 0;
    for (Py_ssize_t i = 0; i < nnames; ++i) {
        names[i] = PyUnicode_AsUTF8AndSize(PyTuple_GET_ITEM(o_names, i), &name_len[i]);
        if (!names[i]) goto cleanup;
        if (name_len[i] > longest) longest = name_len[i];
    }
    {
        const Py_ssize_t m = bf.len / 8;
        if (m == 0 || bv.len % (m * 8) != 0) {
            PyErr_SetString(PyExc_ValueError, "format_rows: values must have as many columns as formats");
            goto cleanup;
        }
        const Py_ssize_t n = bv.len / (m * 8);
        const double *v = bv.buf, *f = bf.buf;
        for (Py_ssize_t j = 0; j < m; ++j) {
            if (!(f[j] == FMT_SIG9 || f[j] == FMT_FIXED9 || f[j] == FMT_NAME)) {
                PyErr_SetString(PyExc_ValueError, "format_rows: unknown column format");
                goto cleanup;
            }
        }
        const Py_ssize_t per = 32 > longest + 2 ? 32 : longest + 2;
        result = PyBytes_FromStringAndSize(NULL, n * m * per + 1);
        if (!result) goto cleanup;
        char *o = PyBytes_AS_STRING(result);
        for (Py_ssize_t r = 0; r < n; ++r) {
            for (Py_ssize_t j = 0; j < m; ++j) {
                const double x = v[r * m + j];
                if (j)
                    *o++ = ',';
                if (f[j] == FMT_NAME) {
                    const Py_ssize_t k = (x >= 0.0 && x < (double)nnames) ? (Py_ssize_t)x : -1;
                    if (k < 0) {
                        memcpy(o, "?", 1);
                        ++o;
                    } else {
                        memcpy(o, names[k], (size_t)name_len[k]);
                        o += name_len[k];
                    }
                } else if (f[j] == FMT_FIXED9) {
                    o = put_fixed9(o, x);
                } else {
                    o = put_sig9(o, x);
                }
            }
            *o++ = '\n';
        }
        if (_PyBytes_Resize(&result, o - PyBytes_AS_STRING(result)) < 0)
            result = NULL;
    }
cleanup:
    PyMem_Free(names);
    PyMem_Free(name_len);
    if (have_f) PyBuffer_Release(&bf);
    if (have_v) PyBuffer_Release(&bv);
    return result;
}

PyDoc_STRVAR(run_doc,
"run(state, io, params, electrodes, mats, ring, raw, nsteps[, marks, snaps]) -> (status, steps_done)\n\n"
"Advance one ring by nsteps fixed steps (ETDRK4). All arrays are float64 and C-contiguous;\n"
"shapes are checked by ringgyro_ros.kernel, which is the supported entry point.");

static PyObject *py_run(PyObject *self, PyObject *args)
{
    PyObject *o_state, *o_io, *o_p, *o_el, *o_m, *o_ring, *o_raw, *o_marks = Py_None, *o_snaps = Py_None;
    PyObject *o_ctl = Py_None;
    Py_ssize_t nsteps, done = 0;
    Py_buffer b[10];
    int i_raw = -1, i_marks = -1, i_snaps = -1, i_ctl = -1;
    int nb = 0, status = 0;
    PyObject *result = NULL;
    (void)self;

    if (!PyArg_ParseTuple(args, "OOOOOOOn|OOO", &o_state, &o_io, &o_p, &o_el, &o_m, &o_ring, &o_raw,
                          &nsteps, &o_marks, &o_snaps, &o_ctl))
        return NULL;
    if (get_f64(o_state, &b[nb], 1, "state") < 0) goto cleanup;
    ++nb;
    if (get_f64(o_io, &b[nb], 1, "io") < 0) goto cleanup;
    ++nb;
    if (get_f64(o_p, &b[nb], 0, "params") < 0) goto cleanup;
    ++nb;
    if (get_f64(o_el, &b[nb], 0, "electrodes") < 0) goto cleanup;
    ++nb;
    if (get_f64(o_m, &b[nb], 0, "mats") < 0) goto cleanup;
    ++nb;
    if (get_f64(o_ring, &b[nb], 1, "ring") < 0) goto cleanup;
    ++nb;
    if (o_raw != Py_None) {
        if (get_f64(o_raw, &b[nb], 1, "raw") < 0) goto cleanup;
        i_raw = nb++;
    }
    if (o_marks != Py_None) {
        if (get_f64(o_marks, &b[nb], 0, "marks") < 0) goto cleanup;
        i_marks = nb++;
        if (o_snaps == Py_None) {
            PyErr_SetString(PyExc_ValueError, "ringkernel.run: marks need a snaps buffer");
            goto cleanup;
        }
        if (get_f64(o_snaps, &b[nb], 1, "snaps") < 0) goto cleanup;
        i_snaps = nb++;
    }
    if (o_ctl != Py_None) {
        if (get_f64(o_ctl, &b[nb], 1, "ctrl") < 0) goto cleanup;
        i_ctl = nb++;
    }
    if (b[0].len != 4 * 8 || b[1].len != IO_N * 8 || b[2].len != P_NPARAM * 8 ||
        b[3].len % (E_NCOL * 8) != 0 || b[4].len != MATS_LEN * 8 || b[5].len % (4 * 8) != 0 ||
        b[5].len < 8 * 8 || nsteps < 0 || (i_raw >= 0 && b[i_raw].len < nsteps * 5 * 8) ||
        (i_marks >= 0 && b[i_snaps].len < (b[i_marks].len / 8) * SNAP_COLS * 8) ||
        (i_ctl >= 0 && (b[i_ctl].len != C_N * 8 || b[3].len > 64 * E_NCOL * 8))) {
        PyErr_SetString(PyExc_ValueError, "ringkernel.run: buffer sizes do not match the layout");
        goto cleanup;
    }
    {
        const Py_ssize_t ne = b[3].len / (E_NCOL * 8);
        const Py_ssize_t spc = b[5].len / (4 * 8) - 1;
        double *raw = i_raw >= 0 ? (double *)b[i_raw].buf : NULL;
        const double *marks = i_marks >= 0 ? (const double *)b[i_marks].buf : NULL;
        double *snaps = i_snaps >= 0 ? (double *)b[i_snaps].buf : NULL;
        double *ctl = i_ctl >= 0 ? (double *)b[i_ctl].buf : NULL;
        if (ctl != NULL && !ctrl_ok(ctl, 1)) {
            PyErr_SetString(PyExc_ValueError, "ringkernel.run: controller buffer not configured");
            goto cleanup;
        }
        const Py_ssize_t nmarks = i_marks >= 0 ? b[i_marks].len / 8 : 0;
        for (Py_ssize_t j = 0; j < nmarks; ++j) {
            if (!(marks[j] >= 1.0 && marks[j] <= (double)nsteps && (j == 0 || marks[j] > marks[j - 1]))) {
                PyErr_SetString(PyExc_ValueError, "ringkernel.run: marks must increase within 1..nsteps");
                goto cleanup;
            }
        }
        const double pos = ((double *)b[1].buf)[IO_RINGPOS];
        if (!(pos >= 0.0 && pos < (double)spc)) {
            PyErr_SetString(PyExc_ValueError, "ringkernel.run: ring position out of range");
            goto cleanup;
        }
        Py_BEGIN_ALLOW_THREADS
        status = run_steps((double *)b[0].buf, (double *)b[1].buf, (const double *)b[2].buf,
                           (const double *)b[3].buf, ne, (const double *)b[4].buf,
                           (double *)b[5].buf, spc, raw, nsteps, marks, nmarks, snaps, &done, ctl);
        Py_END_ALLOW_THREADS
    }
    result = Py_BuildValue("in", status, done);
cleanup:
    while (nb > 0)
        PyBuffer_Release(&b[--nb]);
    return result;
}

static PyMethodDef methods[] = {
    {"run", py_run, METH_VARARGS, run_doc},
    {"envelope_run", py_envelope_run, METH_VARARGS, envelope_run_doc},
    {"format_rows", py_format_rows, METH_VARARGS, format_rows_doc},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {
    PyModuleDef_HEAD_INIT, "_ringkernel",
    "ETDRK4 carrier integrator of the ring gyroscope (see ringgyro_ros.kernel).", -1, methods,
    NULL, NULL, NULL, NULL,
};

PyMODINIT_FUNC PyInit__ringkernel(void)
{
    PyObject *m = PyModule_Create(&module);
    if (m == NULL)
        return NULL;
    init_pow10();
    if (PyModule_AddIntConstant(m, "NPARAM", P_NPARAM) < 0 || PyModule_AddIntConstant(m, "ECOLS", E_NCOL) < 0 ||
        PyModule_AddIntConstant(m, "NIO", IO_N) < 0 || PyModule_AddIntConstant(m, "ENV_NSTATE", S_N) < 0 ||
        PyModule_AddIntConstant(m, "ENV_NROW", R_N) < 0 || PyModule_AddIntConstant(m, "ENV_K", ENV_K) < 0 ||
        PyModule_AddIntConstant(m, "ENV_K_MAX", ENV_K_MAX) < 0 || PyModule_AddIntConstant(m, "NCTRL", C_N) < 0 ||
        PyModule_AddIntConstant(m, "SNAP_COLS", SNAP_COLS) < 0) {
        Py_DECREF(m);
        return NULL;
    }
    return m;
}
