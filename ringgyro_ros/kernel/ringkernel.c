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
    IO_N
};
/* matrices, each 4x4 row-major, then three 4x2 row-major blocks (offsets in doubles):
 * B: the drive force u(t) = B (cos phi, sin phi) that is propagated exactly;
 * P, P2: its exact forced response over h and h/2 from phase phi: P (cos phi, sin phi) */
enum { MAT_L = 0, MAT_E, MAT_E2, MAT_Q, MAT_F1, MAT_F2, MAT_F3, MAT_N };
enum { OFF_B = 16 * MAT_N, OFF_P = OFF_B + 8, OFF_P2 = OFF_P + 8, MATS_LEN = OFF_P2 + 8 };

enum { ST_OK = 0, ST_PULL_IN = 3, ST_NONFINITE = 4 };

/* a snapshot row of the demodulator, taken after the step count given in marks:
 * the 4 accumulated boxcar sums, their count, the state (4) and the smallest gap since the
 * last snapshot; the accumulators and the gap are then reset */
enum { SNAP_COLS = 10 };

#define TWO_PI 6.283185307179586476925286766559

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

/*
 * Full right-hand side f(x) minus L x, at drive phase (cph, sph) and rate omega,
 * angular acceleration omega_dot. Returns the smallest gap.
 */
static double rg_remainder(const double *x, double cph, double sph, double omega, double omega_dot,
                           const double *p, const double *el, Py_ssize_t ne, const double *lmat,
                           double *out)
{
    const double A = x[0], Ad = x[1], B = x[2], Bd = x[3];
    const double kappa = p[P_KAPPA];
    const double q2 = A * A + B * B;
    double qa = 0.0, qb = 0.0, gmin = INFINITY;

    for (Py_ssize_t i = 0; i < ne; ++i) {
        const double *e = el + i * E_NCOL;
        const double ur = A * e[E_C] + B * e[E_S] - 0.5 * kappa * q2;
        const double g = e[E_GAP] - ur;
        /* cos(phase + phase_i) */
        const double cv = cph * e[E_CPH] - sph * e[E_SPH];
        double w;
        if (p[P_PHYSICAL] != 0.0) {
            const double v = e[E_VDC] + e[E_VAC] * cv;
            w = v * v;
        } else {
            w = e[E_VAC] * e[E_VAC] * cv;
        }
        const double f = e[E_COEF] * w / (g * g);
        qa += f * (e[E_C] - kappa * A);
        qb += f * (e[E_S] - kappa * B);
        if (g < gmin)
            gmin = g;
    }
    if (p[P_QB] == 0.0)
        qb = 0.0;

    const double kl = p[P_K] + p[P_KCF] * omega * omega;
    const double knl = p[P_K3] * q2 + p[P_KV] * (Ad * Ad + Bd * Bd);
    const double ra = -p[P_C] * Ad - (kl + knl) * A + p[P_G1] * omega * Bd + p[P_G2] * omega_dot * B + qa;
    const double rb = -p[P_C] * Bd - (kl + knl) * B - p[P_G1] * omega * Ad - p[P_G2] * omega_dot * A + qb;
    /* state-dependent mass matrix m0 I + kv q q^T (solve the 2x2 system) */
    const double m0 = p[P_M0], kv = p[P_KV];
    const double det = m0 * m0 + m0 * kv * q2;
    const double add = ((m0 + kv * B * B) * ra - kv * A * B * rb) / det;
    const double bdd = ((m0 + kv * A * A) * rb - kv * A * B * ra) / det;

    double lx[4];
    const double *bf = lmat + OFF_B; /* mats: L first, the force block at OFF_B */
    matvec(lmat, x, lx);
    out[0] = Ad - lx[0] - (bf[0] * cph + bf[1] * sph);
    out[1] = add - lx[1] - (bf[2] * cph + bf[3] * sph);
    out[2] = Bd - lx[2] - (bf[4] * cph + bf[5] * sph);
    out[3] = bdd - lx[3] - (bf[6] * cph + bf[7] * sph);
    return gmin;
}

/*
 * Advance nsteps. Returns the status; *done receives the number of completed steps.
 */
static int run_steps(double *x, double *io, const double *p, const double *el, Py_ssize_t ne,
                     const double *mats, double *ring, Py_ssize_t spc, double *raw,
                     Py_ssize_t nsteps, const double *marks, Py_ssize_t nmarks, double *snaps,
                     Py_ssize_t *done)
{
    Py_ssize_t mi = 0;
    const double *L = mats + 16 * MAT_L, *E = mats + 16 * MAT_E, *E2 = mats + 16 * MAT_E2;
    const double *Q = mats + 16 * MAT_Q, *F1 = mats + 16 * MAT_F1, *F2 = mats + 16 * MAT_F2;
    const double *F3 = mats + 16 * MAT_F3, *P = mats + OFF_P, *P2 = mats + OFF_P2;
    const double h = io[IO_H], wd = io[IO_WD], omega_dot = io[IO_OMEGA_DOT];
    const double t_start = io[IO_T], omega_start = io[IO_OMEGA];
    double phase = io[IO_PHASE];
    double mingap = io[IO_MINGAP];
    Py_ssize_t pos = (Py_ssize_t)io[IO_RINGPOS];
    double *sum = ring + 4 * spc; /* running sum of the ring buffer */
    const double dphi_half = 0.5 * wd * h;
    int status = ST_OK;
    Py_ssize_t k;

    /* drive reference by rotation: cos/sin once per call, then exact-angle rotations by
     * omega h / 2, renormalised every step (no trigonometric calls in the loop) */
    const double cr = cos(dphi_half), sr = sin(dphi_half);
    double c0 = cos(phase), s0 = sin(phase);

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

        double nx[4], na[4], nb[4], nc[4], a[4], b[4], c[4], e2x[4], tmp[4], tmp2[4], xn[4];
        double g, margin;
        rg_remainder(x, c0, s0, om0, omega_dot, p, el, ne, L, nx);
        matvec(E2, x, e2x);
        add_forced(P2, c0, s0, e2x);
        matvec(Q, nx, tmp);
        for (int i = 0; i < 4; ++i)
            a[i] = e2x[i] + tmp[i];
        rg_remainder(a, ch, sh, omh, omega_dot, p, el, ne, L, na);
        matvec(Q, na, tmp);
        for (int i = 0; i < 4; ++i)
            b[i] = e2x[i] + tmp[i];
        rg_remainder(b, ch, sh, omh, omega_dot, p, el, ne, L, nb);
        matvec(E2, a, c);
        add_forced(P2, ch, sh, c);
        for (int i = 0; i < 4; ++i)
            tmp2[i] = 2.0 * nb[i] - nx[i];
        matvec(Q, tmp2, tmp);
        for (int i = 0; i < 4; ++i)
            c[i] += tmp[i];
        rg_remainder(c, c1, s1, om1, omega_dot, p, el, ne, L, nc);

        matvec(E, x, xn);
        add_forced(P, c0, s0, xn);
        matvec(F1, nx, tmp);
        for (int i = 0; i < 4; ++i)
            xn[i] += tmp[i];
        for (int i = 0; i < 4; ++i)
            tmp2[i] = na[i] + nb[i];
        matvec(F2, tmp2, tmp);
        for (int i = 0; i < 4; ++i)
            xn[i] += 2.0 * tmp[i];
        matvec(F3, nc, tmp);
        for (int i = 0; i < 4; ++i)
            xn[i] += tmp[i];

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
                io[IO_ACC + i] += sum[i] / (double)spc;
            io[IO_COUNT] += 1.0;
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
            ++mi;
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

PyDoc_STRVAR(run_doc,
"run(state, io, params, electrodes, mats, ring, raw, nsteps[, marks, snaps]) -> (status, steps_done)\n\n"
"Advance one ring by nsteps fixed steps (ETDRK4). All arrays are float64 and C-contiguous;\n"
"shapes are checked by ringgyro_ros.kernel, which is the supported entry point.");

static PyObject *py_run(PyObject *self, PyObject *args)
{
    PyObject *o_state, *o_io, *o_p, *o_el, *o_m, *o_ring, *o_raw, *o_marks = Py_None, *o_snaps = Py_None;
    Py_ssize_t nsteps, done = 0;
    Py_buffer b[9];
    int i_raw = -1, i_marks = -1, i_snaps = -1;
    int nb = 0, status = 0;
    PyObject *result = NULL;
    (void)self;

    if (!PyArg_ParseTuple(args, "OOOOOOOn|OO", &o_state, &o_io, &o_p, &o_el, &o_m, &o_ring, &o_raw,
                          &nsteps, &o_marks, &o_snaps))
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
    if (b[0].len != 4 * 8 || b[1].len != IO_N * 8 || b[2].len != P_NPARAM * 8 ||
        b[3].len % (E_NCOL * 8) != 0 || b[4].len != MATS_LEN * 8 || b[5].len % (4 * 8) != 0 ||
        b[5].len < 8 * 8 || nsteps < 0 || (i_raw >= 0 && b[i_raw].len < nsteps * 5 * 8) ||
        (i_marks >= 0 && b[i_snaps].len < (b[i_marks].len / 8) * SNAP_COLS * 8)) {
        PyErr_SetString(PyExc_ValueError, "ringkernel.run: buffer sizes do not match the layout");
        goto cleanup;
    }
    {
        const Py_ssize_t ne = b[3].len / (E_NCOL * 8);
        const Py_ssize_t spc = b[5].len / (4 * 8) - 1;
        double *raw = i_raw >= 0 ? (double *)b[i_raw].buf : NULL;
        const double *marks = i_marks >= 0 ? (const double *)b[i_marks].buf : NULL;
        double *snaps = i_snaps >= 0 ? (double *)b[i_snaps].buf : NULL;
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
                           (double *)b[5].buf, spc, raw, nsteps, marks, nmarks, snaps, &done);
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
    if (PyModule_AddIntConstant(m, "NPARAM", P_NPARAM) < 0 || PyModule_AddIntConstant(m, "ECOLS", E_NCOL) < 0 ||
        PyModule_AddIntConstant(m, "NIO", IO_N) < 0) {
        Py_DECREF(m);
        return NULL;
    }
    return m;
}
