/*
 * rg_envelope.c -- the averaged (envelope) stepper (fidelity "envelope"; docs/model.md section 8).
 *
 * With A = A0 + Re(a e^{i phi}), A' = Re(i w a e^{i phi}) (phi the drive phase, w its rate) and the
 * same for B, averaging Eqs. 12-13 over one drive cycle gives
 *
 *     da/dt = (f1_A + w^2 a) / (2 i w),      db/dt = (f1_B + w^2 b) / (2 i w),
 *
 * f1 = (2/K) sum_j f(q(phi_j), q'(phi_j), phi_j) e^{-i phi_j} the first harmonic of the full
 * acceleration (rg_accel) by K-point quadrature over the cycle (every force of the carrier model,
 * electrodes of any layout included). The static offsets (A0, B0) are quasi-static: after every step
 * they move by the mean acceleration over w^2 (a Newton step of <f> = 0). Stepped by classical RK4
 * with the last slope reused (FSAL); the envelope's integral over each step (the demodulator's input)
 * is the fourth-order Hermite rule, and samples inside a step come from its cubic Hermite interpolant.
 *
 * The steps: at most STEP_PHASE_MAX over the fastest rate of the envelope, ending at every control
 * update, and halved (up to MAX_REFINEMENTS times) where the input departs from linear across a step
 * by more than RATE_CURVATURE (RK4 sees the input at a step's ends and middle).
 */
#include <math.h>
#include <pthread.h>
#include <string.h>

#include "rg_controller.h"
#include "rg_model.h"
#include "rg_rng.h"
#include "rg_steppers.h"

#define MAX_ELECTRODES 64
#define NODES_DEFAULT 6
#define NODES_MAX 24
/* the envelope's RK4 step is at most this over its fastest rate (decay, detuning, Coriolis, Duffing)
 * [rad]: the local error is then about 0.3^5 / 120 = 2e-5 of the change per step */
#define STEP_PHASE_MAX 0.3
/* largest departure of the input rate from linear across one step [rad/s]: a fast input (e.g. a
 * 60 Hz sine) refines the steps, so the envelope follows it as the carrier does */
#define RATE_CURVATURE 1e-5
#define MAX_REFINEMENTS 8

/* (excursion / gap below, nodes per cycle): the first-harmonic error of the electrode forces is
 * (u/d)^(K-2)-like: K = 6 at the default drive (u/d = 0.01), 12 and 24 toward pull-in (at u/d = 0.65,
 * K = 6 was off by 30 %, 12 by 3e-4) */
static const double NODE_LIMITS[3] = {0.1, 0.35, INFINITY};
static const int NODE_COUNTS[3] = {6, 12, 24};

/* cos, sin of the K quadrature nodes phi_j = 2 pi j / K */
static void env_nodes(double *cs, int K)
{
    for (int j = 0; j < K; ++j) {
        cs[2 * j] = cos(RG_TWO_PI * j / K);
        cs[2 * j + 1] = sin(RG_TWO_PI * j / K);
    }
}

/* the electrode weights at the K quadrature nodes (K x ne) */
static void env_weights(const rg_electrode *el, int ne, const double *cs, int K, double physical, double *wtab)
{
    for (int j = 0; j < K; ++j)
        rg_weights(el, ne, cs[2 * j], cs[2 * j + 1], physical, wtab + j * ne);
}

/* slope of (a, b) at the envelope state y = (ar, ai, br, bi, a0, b0); mean acceleration to *mean (2) */
static void env_rhs(const double *y, double wd, double omega, double omega_dot, const rg_params *p,
                    const rg_electrode *el, int ne, const double *cs, int K, const double *wtab, const double *shift,
                    double *dy, double *mean)
{
    double far = 0.0, fai = 0.0, fbr = 0.0, fbi = 0.0, ma = 0.0, mb = 0.0;
    for (int j = 0; j < K; ++j) {
        const double c = cs[2 * j], s = cs[2 * j + 1];
        double x[4], acc[2];
        x[0] = y[4] + y[0] * c - y[1] * s;
        x[1] = -wd * (y[0] * s + y[1] * c);
        x[2] = y[5] + y[2] * c - y[3] * s;
        x[3] = -wd * (y[2] * s + y[3] * c);
        rg_accel(x, wtab + j * ne, omega, omega_dot, p, el, ne, shift, acc);
        far += acc[0] * c;
        fai -= acc[0] * s;
        fbr += acc[1] * c;
        fbi -= acc[1] * s;
        ma += acc[0];
        mb += acc[1];
    }
    const double k2 = 2.0 / K, w2 = wd * wd, inv = 1.0 / (2.0 * wd);
    /* (f1 + w^2 a) / (2 i w) = -i z / (2 w): real part z_i / (2 w), imaginary -z_r / (2 w) */
    dy[0] = (k2 * fai + w2 * y[1]) * inv;
    dy[1] = -(k2 * far + w2 * y[0]) * inv;
    dy[2] = (k2 * fbi + w2 * y[3]) * inv;
    dy[3] = -(k2 * fbr + w2 * y[2]) * inv;
    mean[0] = ma / K;
    mean[1] = mb / K;
}

/* the smallest gap over the cycle of state y and its margin to pull-in (rg_gap_cycle_min) */
static void env_gaps(const double *y, const rg_electrode *el, int ne, const double *shift, double *gmin,
                     double *margin)
{
    double g = INFINITY, m = INFINITY;
    for (int i = 0; i < ne; ++i) {
        const double gi = rg_gap_cycle_min(el + i, y[4], y[5], y[0], y[1], y[2], y[3], shift ? shift[i] : 0.0);
        if (gi < g)
            g = gi;
        if (gi - el[i].gmin < m)
            m = gi - el[i].gmin;
    }
    *gmin = g;
    *margin = m;
}

/* integral from 0 to theta h of the cubic Hermite interpolant of y over a step h with end values y0,
 * y1 and slopes k0, k1 (component i), divided by h */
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

/* a phase >= 0 [rad] reduced to [0, 2 pi) (fmod's exact reduction costs 10x this; the error here is
 * an ulp of the phase, which is under a few hundred radians) */
static inline double wrap_phase(double phi)
{
    double w = phi - RG_TWO_PI * floor(phi * (1.0 / RG_TWO_PI));
    if (w >= RG_TWO_PI)
        w -= RG_TWO_PI;
    if (w < 0.0)
        w += RG_TWO_PI;
    return w;
}

/* one ring's working set during a call */
typedef struct {
    rg_envelope *st;
    rg_ctrl *c;
    const rg_params *p;
    rg_envlin *lin;
    rg_electrode el[MAX_ELECTRODES];
    int ne, K, loops;
    int wstale;     /* the node weights are not the present voltages' (set by a fast step's control update) */
    double cs[2 * NODES_MAX];
    double wtab[NODES_MAX * MAX_ELECTRODES];
    double wd;
    double noise_h, noise_sd;  /* the last step length [s] and its noise increment's deviation */
    int moving;     /* the ring translates: the shifts below hold (else they are NULL to the model) */
    double sh0[MAX_ELECTRODES], shh[MAX_ELECTRODES], sh1[MAX_ELECTRODES]; /* this step's start, middle, end */
    const double *s0, *sh, *s1;   /* those, or NULL */
    double d0[2], d1[2];          /* the translation at the step's start and end [m] */
    int in_valid;                 /* the input at in_t is cached (the last step's end) */
    double in_t, in_om, in_d[2];
    ptrdiff_t in_hint;
    uint64_t rng[4];
    uint64_t crng[4];   /* the loops' readout noise stream (ctrl rng0-3), held here during the call */
    const rg_marks *mk;
    rg_row *rows;
    ptrdiff_t mi;   /* next sample */
    ptrdiff_t nsteps, fast_steps, anchors, linearisations;
} env_ring;

/* the state (A, A', B, B') at drive phase phi from envelope state y, drive frequency w */
static void coordinates(const double *y, double phi, double w, rg_row *row)
{
    const double c = cos(phi), s = sin(phi);
    row->x0 = y[4] + y[0] * c - y[1] * s;
    row->x1 = -w * (y[0] * s + y[1] * c);
    row->x2 = y[5] + y[2] * c - y[3] * s;
    row->x3 = -w * (y[2] * s + y[3] * c);
}

/* a sample's loop means from the controller's integrals (which then restart) and its coordinates */
static void finish_row(env_ring *r, rg_row *row, const double *y, double phi, double before_stop)
{
    rg_ctrl *c = r->c;
    const double span = c->out_t;
    rg_ctrl_row(c, row, before_stop);
    coordinates(y, phi, span > 0.0 ? row->wd : c->wd, row);
}

/* the node weights of the present voltages, if a fast step's control update left them stale */
static void fresh_weights(env_ring *r)
{
    if (r->wstale) {
        env_weights(r->el, r->ne, r->cs, r->K, r->p->physical, r->wtab);
        r->wstale = 0;
    }
}

/* RK4 over h from the state: the end state y1 (6; offsets unchanged) and the slope at the start k1s */
static void rk4_propagate(env_ring *r, double h, double om0, double omh, double om1, double omd, double *y1,
                          double *k1s)
{
    rg_envelope *st = r->st;
    const rg_params *p = r->p;
    const int ne = r->ne, K = r->K;
    double *stv = &st->ar; /* ar, ai, br, bi, a0, b0 */
    double *k1 = &st->k1_0;
    double mean[2];
    fresh_weights(r);
    if (st->k1ok == 0.0) {
        env_rhs(stv, r->wd, om0, 0.0, p, r->el, ne, r->cs, K, r->wtab, r->s0, k1, mean);
        st->k1ok = 1.0;
        st->omd = 0.0;
    }
    if (omd != st->omd) {
        /* the Euler force's part of the cached slope, to this step's angular acceleration: it projects
         * as d(a, b)/dt += g (b_i, -b_r, -a_i, a_r), g = G2 d(omega') / (2 m0 w) (the state-dependent
         * mass coupling is left out: of order (kappa q)^2 of this) */
        const double g = p->g2 * (omd - st->omd) / (2.0 * p->m0 * r->wd);
        k1[0] += g * st->bi;
        k1[1] -= g * st->br;
        k1[2] -= g * st->ai;
        k1[3] += g * st->ar;
        st->omd = omd;
    }
    double y[6], k2[4], k3[4], k4[4];
    memcpy(y, stv, sizeof y);
    memcpy(y1, stv, 6 * sizeof(double));
    for (int i = 0; i < 4; ++i)
        y[i] = stv[i] + 0.5 * h * k1[i];
    env_rhs(y, r->wd, omh, omd, p, r->el, ne, r->cs, K, r->wtab, r->sh, k2, mean);
    for (int i = 0; i < 4; ++i)
        y[i] = stv[i] + 0.5 * h * k2[i];
    env_rhs(y, r->wd, omh, omd, p, r->el, ne, r->cs, K, r->wtab, r->sh, k3, mean);
    for (int i = 0; i < 4; ++i)
        y[i] = stv[i] + h * k3[i];
    env_rhs(y, r->wd, om1, omd, p, r->el, ne, r->cs, K, r->wtab, r->s1, k4, mean);
    for (int i = 0; i < 4; ++i)
        y1[i] = stv[i] + h / 6.0 * (k1[i] + 2.0 * (k2[i] + k3[i]) + k4[i]);
    memcpy(k1s, k1, 4 * sizeof(double));
}

/* ---- the fast path: an exact step of the ring's affine model over a control interval -----------
 *
 * Between two evaluations of the full averaged slope F (an "anchor": z_N, F_N = F(z_N) at the controls,
 * drive frequency and rate then), the slope is taken as
 *
 *     F(z, t) = F_N + L (z - z_N) + B_u (u - u_N) + B_w (w - w_N) + B_W(z) (Omega(t) - Omega_N)
 *               + B_D(z) (Omega' - Omega'_N),
 *
 * L = dF/dz and B_u = dF/d(V_ac, Re u, Im u) by central differences of F at a linearisation point,
 * B_w = -i z (the drive frame's rotation), B_W(z) = k_c (b, -a) (Coriolis) and B_D(z) the Euler force,
 * both at the state at the interval's start. With the controls held over the interval (zero-order
 * hold) and the rate linear in it, that model is integrated exactly: z(T) = z_N + E y + T phi1(LT) g0
 * + T^2 phi2(LT) g1 (y = z - z_N). Its error is second order in the distance from the anchor, so a new
 * anchor is taken whenever the state, the drive voltage or the drive frequency moved more than
 * ANCHOR_* from it (and every ANCHOR_MAX_INTERVALS); L itself is taken again when the anchor has moved
 * LINEARISE_* from the linearisation point. In steady operation one full evaluation of F serves tens
 * of intervals, where an RK4 step costs five (docs/performance.md). */
#define ANCHOR_STATE 1e-4          /* the state's distance from the anchor, over the drive amplitude */
#define ANCHOR_VOLTAGE 1e-4        /* the drive voltage's relative change */
#define ANCHOR_ROTATION 1e-4       /* the drive frequency's change times the interval [rad] */
#define ANCHOR_MAX_INTERVALS 64.0
#define LINEARISE_STATE 1e-2       /* the anchor's distance from the linearisation point, relative */
#define LINEARISE_FREQUENCY 1.0    /* the drive frequency's change [rad/s] */
#define LINEARISE_VOLTAGE 1e-2     /* the drive voltage's relative change */
#define LINEARISE_RATE 1.0         /* the rate's change [rad/s]: L holds the Coriolis coupling at its rate */
#define FAST_NORM_MAX 0.5          /* ||L T||_1 above this: no fast path (Taylor series of phi_k) */
#define TRANSLATION_STEP_M 1e-10   /* central-difference step of B_d [m]: 2e-5 of the 5 um gap */
#define ANCHOR_TRANSLATION_M 1e-10 /* a new anchor once the translation has moved this far [m] */
#define TRANSLATION_CURVATURE_M 1e-12 /* a step is halved while the translation departs more from linear [m] */

static double norm4(const double *v)
{
    return fmax(fmax(fabs(v[0]), fabs(v[1])), fmax(fabs(v[2]), fabs(v[3])));
}

static void matvec4(const double *m, const double *x, double *y)
{
    for (int i = 0; i < 4; ++i)
        y[i] = m[4 * i] * x[0] + m[4 * i + 1] * x[1] + m[4 * i + 2] * x[2] + m[4 * i + 3] * x[3];
}

/* phi_0 (= e^X), phi_1, phi_2 of a 4x4 X with ||X||_1 <= FAST_NORM_MAX, by their Taylor series
 * phi_k(X) = sum_j X^j / (j + k)! */
static void phi_functions(const double *x, double *p0, double *p1, double *p2)
{
    double pw[16] = {1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1}, next[16];
    double fj = 1.0, fj1 = 1.0, fj2 = 0.5; /* 1/j!, 1/(j+1)!, 1/(j+2)! */
    for (int k = 0; k < 16; ++k) {
        p0[k] = pw[k];
        p1[k] = pw[k];
        p2[k] = 0.5 * pw[k];
    }
    for (int j = 1; j < 30; ++j) {
        for (int a = 0; a < 4; ++a)
            for (int b = 0; b < 4; ++b) {
                double sum = 0.0;
                for (int k = 0; k < 4; ++k)
                    sum += pw[4 * a + k] * x[4 * k + b];
                next[4 * a + b] = sum;
            }
        memcpy(pw, next, sizeof pw);
        fj /= j;
        fj1 /= j + 1;
        fj2 /= j + 2;
        double big = 0.0;
        for (int k = 0; k < 16; ++k) {
            p0[k] += fj * pw[k];
            p1[k] += fj1 * pw[k];
            p2[k] += fj2 * pw[k];
            big = fmax(big, fabs(pw[k]));
        }
        if (big * fj < 1e-20)
            break;
    }
}

/* the full averaged slope at state y (6) with controller c's outputs applied to a copy of the table, the
 * electrodes shifted by shift (NULL: not) */
static void slope_with(env_ring *r, const rg_ctrl *c, const double *y, double om, const double *shift, double *f)
{
    rg_electrode el[MAX_ELECTRODES];
    double wtab[NODES_MAX * MAX_ELECTRODES], mean[2];
    memcpy(el, r->el, sizeof(rg_electrode) * (size_t)r->ne);
    rg_ctrl_apply(c, el, r->ne);
    env_weights(el, r->ne, r->cs, r->K, r->p->physical, wtab);
    env_rhs(y, c->wd, om, 0.0, r->p, el, r->ne, r->cs, r->K, wtab, shift, f, mean);
}

/* L, B_u and the interval's matrices at the present state; 0 if the fast path cannot hold here */
static int linearise(env_ring *r, double h, double om)
{
    rg_envelope *st = r->st;
    rg_envlin *lin = r->lin;
    const double *z = &st->ar;
    const double amp = norm4(z);
    lin->valid = 0.0;
    if (!(amp > 0.0))
        return 0;
    double y[6], fp[4], fm[4];
    rg_ctrl c = *r->c;
    c.wd = r->wd;
    for (int k = 0; k < 4; ++k) {
        const double d = 1e-2 * amp;
        memcpy(y, z, sizeof y);
        y[k] = z[k] + d;
        slope_with(r, &c, y, om, r->s0, fp);
        y[k] = z[k] - d;
        slope_with(r, &c, y, om, r->s0, fm);
        for (int i = 0; i < 4; ++i)
            lin->L[4 * i + k] = (fp[i] - fm[i]) / (2.0 * d);
    }
    /* the controls: V_ac of the drive, the forcer phasor (each linear in its force, but for V_ac^2) */
    double *ctl[3] = {&c.vac, &c.u_re, &c.u_im};
    const double steps[3] = {1e-2 * fmax(fabs(r->c->vac), 1e-3), 1e-3, 1e-3};
    for (int j = 0; j < 3; ++j) {
        const double keep = *ctl[j];
        *ctl[j] = keep + steps[j];
        slope_with(r, &c, z, om, r->s0, fp);
        *ctl[j] = keep - steps[j];
        slope_with(r, &c, z, om, r->s0, fm);
        *ctl[j] = keep;
        for (int i = 0; i < 4; ++i)
            lin->Bu[3 * i + j] = (fp[i] - fm[i]) / (2.0 * steps[j]);
    }
    /* the translation: B_d = dF/d(d1, d2), the ring's motion on its support */
    if (r->moving) {
        double shp[MAX_ELECTRODES], shm[MAX_ELECTRODES];
        for (int j = 0; j < 2; ++j) {
            double dp[2] = {r->d0[0], r->d0[1]}, dm[2] = {r->d0[0], r->d0[1]};
            dp[j] += TRANSLATION_STEP_M;
            dm[j] -= TRANSLATION_STEP_M;
            rg_shifts(r->el, r->ne, dp, shp);
            rg_shifts(r->el, r->ne, dm, shm);
            slope_with(r, &c, z, om, shp, fp);
            slope_with(r, &c, z, om, shm, fm);
            for (int i = 0; i < 4; ++i)
                lin->Bd[2 * i + j] = (fp[i] - fm[i]) / (2.0 * TRANSLATION_STEP_M);
        }
    } else {
        memset(lin->Bd, 0, sizeof lin->Bd);
    }
    double x[16], norm = 0.0;
    for (int k = 0; k < 16; ++k)
        x[k] = lin->L[k] * h;
    for (int col = 0; col < 4; ++col) {
        double sum = 0.0;
        for (int row = 0; row < 4; ++row)
            sum += fabs(x[4 * row + col]);
        norm = fmax(norm, sum);
    }
    lin->T = h;
    lin->movL = (double)r->moving;
    lin->wdL = r->wd;
    lin->K = r->K;
    lin->omL = om;
    if (!(norm <= FAST_NORM_MAX)) {
        lin->valid = -1.0;     /* not here: the RK4 path until the interval, nodes or drive change */
        return 0;
    }
    double p1[16], p2[16];
    phi_functions(x, lin->E, p1, p2);
    for (int k = 0; k < 16; ++k) {
        lin->P1[k] = h * p1[k];
        lin->P2[k] = h * h * p2[k];
    }
    memcpy(lin->zL, z, sizeof lin->zL);
    lin->vacL = r->c->vac;
    lin->valid = 1.0;
    lin->anchored = 0.0;
    ++r->linearisations;
    return 1;
}

/* a new anchor at the present state, controls, drive frequency and rate */
static void anchor(env_ring *r, double om, double omd)
{
    rg_envelope *st = r->st;
    rg_envlin *lin = r->lin;
    double mean[2];
    fresh_weights(r);
    /* (the offsets A0, B0 stay: the RK4 steps move them, the fast path runs where they have settled) */
    env_rhs(&st->ar, r->wd, om, omd, r->p, r->el, r->ne, r->cs, r->K, r->wtab, r->s0, lin->FN, mean);
    lin->dN[0] = r->d0[0];
    lin->dN[1] = r->d0[1];
    memcpy(lin->zN, &st->ar, sizeof lin->zN);
    lin->ampN = norm4(lin->zN);
    lin->vacN = r->c->vac;
    lin->urN = r->c->u_re;
    lin->uiN = r->c->u_im;
    lin->wdN = r->wd;
    lin->omN = om;
    lin->omdN = omd;
    lin->since = 0.0;
    lin->anchored = 1.0;
    ++r->anchors;
}

/* whether the step [t, t + h] can take the fast path (linearising or anchoring as needed) */
static int fast_ready(env_ring *r, double h, double om0, double omd)
{
    const rg_ctrl *c = r->c;
    rg_envlin *lin = r->lin;
    if (r->st->fast == 0.0 || !r->loops || !(fabs(h - c->tick_s) <= 1e-9 * c->tick_s))
        return 0;
    if (rg_ctrl_drive_active(c) && c->locked == 0.0)
        return 0;     /* acquiring: large, fast changes; the RK4 path */
    const double *z = &r->st->ar;
    const int same = fabs(lin->T - h) <= 1e-9 * h && lin->K == r->K && fabs(r->wd - lin->wdL) <= LINEARISE_FREQUENCY &&
                     lin->movL == (double)r->moving;
    if (lin->valid < 0.0 && same)
        return 0;
    if (lin->valid <= 0.0 || !same || fabs(c->vac - lin->vacL) > LINEARISE_VOLTAGE * fabs(lin->vacL) ||
        fabs(om0 - lin->omL) > LINEARISE_RATE) {
        if (!linearise(r, h, om0))
            return 0;
    }
    int stale = lin->anchored == 0.0 || lin->since >= ANCHOR_MAX_INTERVALS;
    if (!stale) {
        double d[4];
        for (int i = 0; i < 4; ++i)
            d[i] = z[i] - lin->zN[i];
        stale = norm4(d) > ANCHOR_STATE * lin->ampN || fabs(c->vac - lin->vacN) > ANCHOR_VOLTAGE * fabs(lin->vacN) ||
                fabs(r->wd - lin->wdN) * h > ANCHOR_ROTATION ||
                fmax(fabs(r->d0[0] - lin->dN[0]), fabs(r->d0[1] - lin->dN[1])) > ANCHOR_TRANSLATION_M;
    }
    if (stale) {
        /* a new anchor; L again first if the state has moved from where it was taken */
        double d[4];
        for (int i = 0; i < 4; ++i)
            d[i] = z[i] - lin->zL[i];
        if (norm4(d) > LINEARISE_STATE * norm4(lin->zL) && !linearise(r, h, om0))
            return 0;
        anchor(r, om0, omd);
    }
    return 1;
}

/* the affine model's slope at state z (4) for the present controls: F_N + L (z - z_N) + inputs */
static void affine_slope(const env_ring *r, const double *z, const double *g, double *s)
{
    const rg_envlin *lin = r->lin;
    double y[4], ly[4];
    for (int i = 0; i < 4; ++i)
        y[i] = z[i] - lin->zN[i];
    matvec4(lin->L, y, ly);
    for (int i = 0; i < 4; ++i)
        s[i] = ly[i] + g[i];
}

/* the exact step of the affine model over h = the control interval: y1 (6), slopes at both ends */
static void fast_propagate(env_ring *r, double h, double om0, double omd, double *y1, double *g0, double *g1)
{
    const rg_envelope *st = r->st;
    const rg_ctrl *c = r->c;
    const rg_envlin *lin = r->lin;
    const double *z = &st->ar;
    const double du[3] = {c->vac - lin->vacN, c->u_re - lin->urN, c->u_im - lin->uiN};
    const double dw = r->wd - lin->wdN;
    const double kc = st->coriolis, ge = r->p->g2 / (2.0 * r->p->m0 * r->wd);
    const double bw[4] = {z[1], -z[0], z[3], -z[2]};                  /* -i z */
    const double bo[4] = {kc * z[2], kc * z[3], -kc * z[0], -kc * z[1]}; /* Coriolis */
    const double bd[4] = {ge * z[3], -ge * z[2], -ge * z[1], ge * z[0]}; /* Euler force */
    /* the translation: from the anchor's at the start, and its ramp over the step */
    const double dd[2] = {r->d0[0] - lin->dN[0], r->d0[1] - lin->dN[1]};
    const double dr[2] = {(r->d1[0] - r->d0[0]) / h, (r->d1[1] - r->d0[1]) / h};
    const int ramp = omd != 0.0 || dr[0] != 0.0 || dr[1] != 0.0;
    for (int i = 0; i < 4; ++i) {
        g0[i] = lin->FN[i] + lin->Bu[3 * i] * du[0] + lin->Bu[3 * i + 1] * du[1] + lin->Bu[3 * i + 2] * du[2] +
                bw[i] * dw + bo[i] * (om0 - lin->omN) + bd[i] * (omd - lin->omdN) + lin->Bd[2 * i] * dd[0] +
                lin->Bd[2 * i + 1] * dd[1];
        g1[i] = bo[i] * omd + lin->Bd[2 * i] * dr[0] + lin->Bd[2 * i + 1] * dr[1];
    }
    double y[4], ey[4], p1[4], p2[4] = {0.0, 0.0, 0.0, 0.0};
    for (int i = 0; i < 4; ++i)
        y[i] = z[i] - lin->zN[i];
    matvec4(lin->E, y, ey);
    matvec4(lin->P1, g0, p1);
    if (ramp)
        matvec4(lin->P2, g1, p2);
    memcpy(y1, z, 6 * sizeof(double));
    for (int i = 0; i < 4; ++i)
        y1[i] = lin->zN[i] + ey[i] + p1[i] + p2[i];
}

/* the fast step's slopes at its two ends, k1s at z and k1n at y1 (for the dense output of a sample) */
static void fast_slopes(const env_ring *r, const double *z, const double *y1, const double *g0, const double *g1,
                        double h, double *k1s, double *k1n)
{
    double gend[4];
    for (int i = 0; i < 4; ++i)
        gend[i] = g0[i] + g1[i] * h;
    affine_slope(r, z, g0, k1s);
    affine_slope(r, y1, gend, k1n);
}

/* one step over [t, t + h] at rates om0, omh, om1 (start, middle, end), by RK4 or on the fast path;
 * then the noise, the samples inside it, the integrals and the control update; 0, or the stop reason */
static int env_step(env_ring *r, double t, double h, double om0, double omh, double om1, const double *dA,
                    const double *dH, const double *dE)
{
    if (r->moving) {
        /* the electrodes' shifts at the step's start, middle and end */
        rg_shifts(r->el, r->ne, dA, r->sh0);
        rg_shifts(r->el, r->ne, dH, r->shh);
        rg_shifts(r->el, r->ne, dE, r->sh1);
        r->d0[0] = dA[0], r->d0[1] = dA[1];
        r->d1[0] = dE[0], r->d1[1] = dE[1];
    }
    rg_envelope *st = r->st;
    rg_ctrl *c = r->c;
    const rg_params *p = r->p;
    const int ne = r->ne;
    const double decay = p->c / (2.0 * p->m0);
    double *stv = &st->ar; /* ar, ai, br, bi, a0, b0 */
    double *k1 = &st->k1_0;
    const double omd = (om1 - om0) / h;
    double y1[6], k1s[4], k1n[4], dk[4], mean[2] = {0.0, 0.0}, g0[4] = {0.0}, g1[4] = {0.0};
    const int fast = fast_ready(r, h, om0, omd);
    if (fast)
        fast_propagate(r, h, om0, omd, y1, g0, g1);
    else
        rk4_propagate(r, h, om0, omh, om1, omd, y1, k1s);
    if (st->noise > 0.0) {
        /* thermomechanical noise projected on the envelopes: complex white, each component of density
         * st->noise; the increment over the step has the exact variance of the decaying envelope,
         * noise^2 (1 - e^{-2 lambda h}) / (2 lambda) */
        if (fabs(h - r->noise_h) > 1e-9 * h) {   /* (the steps are mostly control intervals: computed once for them) */
            const double var = decay > 0.0 ? -expm1(-2.0 * decay * h) / (2.0 * decay) : h;
            r->noise_h = h;
            r->noise_sd = st->noise * sqrt(var);
        }
        const double sd = r->noise_sd;
        double z1, z2, z3, z4;
        rg_normal_pair(r->rng, &z1, &z2);
        rg_normal_pair(r->rng, &z3, &z4);
        y1[0] += sd * z1;
        y1[1] += sd * z2;
        y1[2] += sd * z3;
        y1[3] += sd * z4;
    }
    double g, m;
    int slopes = !fast;  /* k1s, k1n known: the fast path forms them only for a sample inside the step */
    if (fast) {
        /* k1s - k1n of the affine model, L (z - y1) - g1 h: the step's integral needs only that */
        double d[4], ld[4];
        for (int i = 0; i < 4; ++i)
            d[i] = stv[i] - y1[i];
        matvec4(r->lin->L, d, ld);
        for (int i = 0; i < 4; ++i)
            dk[i] = ld[i] - g1[i] * h;
        r->lin->since += 1.0;
        ++r->fast_steps;
    } else {
        env_rhs(y1, r->wd, om1, omd, p, r->el, ne, r->cs, r->K, r->wtab, r->s1, k1n, mean);
        for (int i = 0; i < 4; ++i)
            dk[i] = k1s[i] - k1n[i];
    }
    env_gaps(y1, r->el, ne, r->s1, &g, &m);
    if (!isfinite(y1[0] + y1[1] + y1[2] + y1[3] + dk[0] + dk[1] + dk[2] + dk[3] + mean[0] + mean[1]))
        return RG_STOP_nonfinite;
    if (g < st->gmin)
        st->gmin = g;
    /* samples inside this step: Hermite interpolation of the envelope (dense output) */
    const double t1 = t + h;
    double done_theta = 0.0, done_int[4] = {0.0, 0.0, 0.0, 0.0};
    const double applied[4] = {c->sense_out_re, c->sense_out_im, c->vac, r->wd};
    double *acc = &st->acc0;
    double *out = &c->out_sense_re; /* out_sense_re, out_sense_im, out_vac, out_wd */
    while (r->mi < r->mk->n && r->mk->t[r->mi] <= t1 + 1e-6 * h) {
        double th = (r->mk->t[r->mi] - t) / h;
        if (th > 1.0)
            th = 1.0;
        if (th < 0.0)
            th = 0.0;
        rg_row *row = r->rows + r->mi;
        double ys[6];
        if (!slopes) {
            fast_slopes(r, stv, y1, g0, g1, h, k1s, k1n);
            slopes = 1;
        }
        double integral[4];
        for (int i = 0; i < 4; ++i) {
            const double ii = h * hermite_integral(th, stv[i], y1[i], h * k1s[i], h * k1n[i]);
            integral[i] = acc[i] + ii - done_int[i];
            done_int[i] = ii;
            acc[i] = 0.0;
            ys[i] = hermite_value(th, stv[i], y1[i], h * k1s[i], h * k1n[i]);
        }
        ys[4] = st->a0;
        ys[5] = st->b0;
        const double dth = th - done_theta;
        const double span = st->span + dth * h;
        st->span = 0.0;
        done_theta = th;
        row->span = span;
        row->a_re = span > 0.0 ? integral[0] / span : 0.0;
        row->a_im = span > 0.0 ? integral[1] / span : 0.0;
        row->b_re = span > 0.0 ? integral[2] / span : 0.0;
        row->b_im = span > 0.0 ? integral[3] / span : 0.0;
        row->min_gap = st->gmin;
        st->gmin = g;
        for (int i = 0; i < 4; ++i)
            out[i] += applied[i] * dth * h;
        c->out_t += dth * h;
        finish_row(r, row, ys, wrap_phase(st->phase + r->wd * th * h), 1.0);
        ++r->mi;
    }
    double step_int[4];
    for (int i = 0; i < 4; ++i) {
        step_int[i] = 0.5 * h * (stv[i] + y1[i]) + h * h / 12.0 * dk[i];
        acc[i] += step_int[i] - done_int[i];
        out[i] += applied[i] * (1.0 - done_theta) * h;
    }
    c->out_t += (1.0 - done_theta) * h;
    st->span += (1.0 - done_theta) * h;
    if (done_theta == 1.0)
        st->gmin = INFINITY;
    /* quasi-static offsets: one Newton step of <f>(A0, B0) = 0 per RK4 step (the fast path's anchors
     * take theirs) */
    y1[4] += mean[0] / (r->wd * r->wd);
    y1[5] += mean[1] / (r->wd * r->wd);
    memcpy(stv, y1, sizeof y1);
    if (!fast)
        memcpy(k1, k1n, sizeof k1n);
    st->k1ok = fast ? 0.0 : 1.0;       /* after a fast step the slope is taken afresh when needed */
    st->omd = omd;
    st->phase = wrap_phase(st->phase + r->wd * h);
    st->t = t1;
    st->omega = om1;
    st->d1 = r->d1[0];
    st->d2 = r->d1[1];
    ++r->nsteps;
    if (r->loops) {
        c->acc_ar += step_int[0];
        c->acc_ai += step_int[1];
        c->acc_br += step_int[2];
        c->acc_bi += step_int[3];
        c->acc_t += h;
        if (t1 >= c->t_next - 1e-6 * c->tick_s) {
            /* a control update (every update time is a step end) */
            rg_ctrl_update(c, t1, r->crng);
            c->t_next += c->tick_s;
            r->wd = c->wd;
            rg_ctrl_apply(c, r->el, ne);
            if (fast) {
                r->wstale = 1;   /* the fast path takes the new outputs through B_u */
            } else {
                env_weights(r->el, ne, r->cs, r->K, p->physical, r->wtab);
                env_rhs(stv, r->wd, om1, omd, p, r->el, ne, r->cs, r->K, r->wtab, r->s1, k1, mean);
            }
        }
    }
    if (m < 0.0)
        return RG_STOP_pull_in;
    return RG_STOP_running;
}

/* the body rate about the ring's axis at t */
static inline double axis_rate(const rg_params *p, const rg_input *in, double t, ptrdiff_t *hint)
{
    double w[3];
    rg_input_at(in, t, hint, w);
    return rg_axis_rate(p, w);
}

/* the rate about the ring's axis and the ring's translation (zeros if it cannot move) at t */
static inline void axis_input(const env_ring *r, const rg_input *in, double t, ptrdiff_t *hint, double *omega,
                              double *d)
{
    double w[3];
    rg_input_at(in, t, hint, w);
    *omega = rg_axis_rate(r->p, w);
    if (r->moving) {
        double f[3];
        rg_force_at(in, t, *hint, f);
        rg_translation(r->p, f, d);
    } else {
        d[0] = d[1] = 0.0;
    }
}

/* one step [ta, tb], halved where the input departs from linear (depth-first, at most MAX_REFINEMENTS
 * halvings); 0 or the stop reason */
static int refined_step(env_ring *r, const rg_input *in, double ta, double tb, ptrdiff_t *hint)
{
    double lo[MAX_REFINEMENTS + 2], hi[MAX_REFINEMENTS + 2];
    int depth[MAX_REFINEMENTS + 2], top = 0;
    lo[0] = ta;
    hi[0] = tb;
    depth[0] = 0;
    while (top >= 0) {
        const double a = lo[top], b = hi[top];
        const int d = depth[top];
        --top;
        const double mid = 0.5 * (a + b);
        double ra, rm, rb, da[2], dm[2], db[2];
        /* the input at the start: the last step's end where this one begins there */
        ptrdiff_t at_a;
        if (r->in_valid && a == r->in_t) {
            ra = r->in_om, da[0] = r->in_d[0], da[1] = r->in_d[1];
            at_a = r->in_hint;
        } else {
            axis_input(r, in, a, hint, &ra, da);
            at_a = *hint;
        }
        axis_input(r, in, b, hint, &rb, db);
        r->in_valid = 1, r->in_t = b, r->in_om = rb, r->in_d[0] = db[0], r->in_d[1] = db[1], r->in_hint = *hint;
        /* no breakpoint inside: the input is linear across the step (its middle is the mean of its ends) */
        const ptrdiff_t next = in->n > 0 && in->t[at_a] <= a ? at_a + 1 : at_a;   /* the first breakpoint after a */
        const int linear = next >= in->n || in->t[next] >= b;
        if (linear) {
            if (next < in->n && in->t[next] == b && next + 1 < in->n && in->t[next + 1] == b) {
                /* a jump at the step's end: the step ends at the value before it (the next starts after) */
                rb = rg_axis_rate(r->p, in->w + 3 * next);
                if (r->moving) {
                    double f[3] = {0.0, 0.0, 0.0};
                    if (in->f != NULL)
                        memcpy(f, in->f + 3 * next, sizeof f);
                    rg_translation(r->p, f, db);
                }
            }
            rm = 0.5 * (ra + rb);
            dm[0] = 0.5 * (da[0] + db[0]);
            dm[1] = 0.5 * (da[1] + db[1]);
        } else {
            ptrdiff_t h_mid = at_a;
            axis_input(r, in, mid, &h_mid, &rm, dm);
            const double bend = fmax(fabs(dm[0] - 0.5 * (da[0] + db[0])), fabs(dm[1] - 0.5 * (da[1] + db[1])));
            if (d < MAX_REFINEMENTS && (fabs(rm - 0.5 * (ra + rb)) > RATE_CURVATURE || bend > TRANSLATION_CURVATURE_M)) {
                /* the second half first onto the stack, so that the first half runs next */
                ++top;
                lo[top] = mid, hi[top] = b, depth[top] = d + 1;
                ++top;
                lo[top] = a, hi[top] = mid, depth[top] = d + 1;
                r->in_valid = 0;
                *hint = at_a;
                continue;
            }
        }
        const int stop = env_step(r, a, b - a, ra, rm, rb, da, dm, db);
        if (stop != RG_STOP_running)
            return stop;
    }
    return RG_STOP_running;
}

/* quadrature nodes per cycle from the largest excursion over the gap (NODE_LIMITS) */
static void choose_nodes(rg_envelope *st, const rg_electrode *el, int ne)
{
    double gap = INFINITY;
    for (int i = 0; i < ne; ++i)
        if (el[i].gap < gap)
            gap = el[i].gap;
    const double excursion = fabs(st->ar) + fabs(st->ai) + fabs(st->br) + fabs(st->bi) + fabs(st->a0) +
                             fabs(st->b0);
    const double ratio = excursion / gap;
    int k = NODE_COUNTS[2];
    for (int i = 0; i < 3; ++i) {
        if (ratio < NODE_LIMITS[i]) {
            k = NODE_COUNTS[i];
            break;
        }
    }
    if (st->nodes != (double)k) {
        st->nodes = (double)k;
        st->k1ok = 0.0;
    }
}

/* rows for samples a stopped ring (or one with nothing to do) does not reach: no step, the state now */
static void fill_unreached(env_ring *r, double before_stop)
{
    rg_envelope *st = r->st;
    while (r->mi < r->mk->n) {
        rg_row *row = r->rows + r->mi++;
        row->a_re = row->a_im = row->b_re = row->b_im = 0.0;
        row->span = 0.0;
        row->min_gap = INFINITY;
        finish_row(r, row, &st->ar, st->phase, before_stop);
    }
}

static int advance_ring(env_ring *r, const rg_input *in, double t_end)
{
    rg_envelope *st = r->st;
    rg_ctrl *c = r->c;
    const rg_params *p = r->p;
    const double t0 = st->t;
    if (st->stop != RG_STOP_running || !(t_end > t0)) {
        if (st->stop != RG_STOP_running && t_end > t0)
            st->t = t_end; /* a stopped ring's clock goes on */
        fill_unreached(r, st->stop == RG_STOP_running ? 1.0 : 0.0);
        return 0;
    }
    choose_nodes(st, r->el, r->ne);
    r->K = (int)st->nodes;
    env_nodes(r->cs, r->K);
    env_weights(r->el, r->ne, r->cs, r->K, p->physical, r->wtab);
    ptrdiff_t hint = 0;
    r->s0 = r->sh = r->s1 = NULL;
    if (r->moving) {
        double om;
        axis_input(r, in, t0, &hint, &om, r->d0);
        rg_shifts(r->el, r->ne, r->d0, r->sh0);
        r->d1[0] = r->d0[0], r->d1[1] = r->d0[1];
        r->s0 = r->sh0, r->sh = r->shh, r->s1 = r->sh1;
    }
    if (st->k1ok == 0.0) {
        double mean[2];
        env_rhs(&st->ar, r->wd, axis_rate(p, in, t0, &hint), 0.0, p, r->el, r->ne, r->cs, r->K, r->wtab, r->s0,
                &st->k1_0, mean);
        st->k1ok = 1.0;
        st->omd = 0.0;
    }
    /* the longest step for the fastest rate of the call */
    double omega_max = fmax(fabs(axis_rate(p, in, t0, &hint)), fabs(axis_rate(p, in, t_end, &hint)));
    for (ptrdiff_t k = 0; k < in->n; ++k) {
        if (in->t[k] > t0 && in->t[k] < t_end) {
            const double a = fabs(rg_axis_rate(p, in->w + 3 * k));
            if (a > omega_max)
                omega_max = a;
        }
    }
    const double amp2 = st->ar * st->ar + st->ai * st->ai + st->br * st->br + st->bi * st->bi;
    const double hmax = STEP_PHASE_MAX / (st->rate_floor + st->coriolis * omega_max + st->duffing * amp2);
    double nuni = ceil((t_end - t0) / hmax - 1e-9);
    if (nuni < 1.0 || (r->loops && c->tick_s <= hmax))
        nuni = 1.0;   /* the control updates are edges closer than the longest step: no others */
    /* the step ends: nuni uniform edges and every control update in (t0, t_end] (the loops update at
     * step ends), merged where two lie within tol of each other; the last is t_end */
    const double tick = c->tick_s, tol = 1e-6 * tick, t_next0 = c->t_next;
    double nticks = 0.0;
    if (r->loops) {
        nticks = floor((t_end + tol - t_next0) / tick) + 1.0;
        if (nticks < 0.0)
            nticks = 0.0;
    }
    double ku = 1.0, kt = 0.0, last_merged = t0, prev = t0, pending = t0;
    int have_pending = 0, stop = RG_STOP_running;
    hint = 0;
    for (;;) {
        const double tu = ku < nuni ? t0 + (t_end - t0) * ku / nuni : (ku == nuni ? t_end : INFINITY);
        double tt = INFINITY;
        if (kt < nticks) {
            tt = t_next0 + tick * kt;
            if (kt == nticks - 1.0 && fabs(tt - t_end) <= tol)
                tt = t_end;
        }
        if (!(tu < INFINITY) && !(tt < INFINITY))
            break;
        double e;
        if (tt < tu) {
            e = tt;
            kt += 1.0;
        } else {
            e = tu;
            ku += 1.0;
        }
        const int keep = e - last_merged > tol;
        last_merged = e;
        if (!keep)
            continue;
        if (have_pending) {
            stop = refined_step(r, in, prev, pending, &hint);
            if (stop != RG_STOP_running)
                break;
            prev = pending;
        }
        pending = e;
        have_pending = 1;
    }
    if (stop == RG_STOP_running && have_pending)
        stop = refined_step(r, in, prev, t_end, &hint); /* the last edge is t_end */
    if (stop != RG_STOP_running) {
        st->stop = stop;
        st->t_stop = st->t;
        /* a sample at or after the end of the step at which the ring stopped lies after the stop */
        for (ptrdiff_t j = 0; j < r->mi; ++j)
            if (r->mk->t[j] >= st->t_stop)
                r->rows[j].before_stop = 0.0;
    }
    if (st->stop == RG_STOP_running) {
        st->t = t_end;
        st->omega = axis_rate(p, in, t_end, &hint);
    }
    fill_unreached(r, st->stop == RG_STOP_running ? 1.0 : 0.0);
    return 0;
}

/* one call's shared arguments, and the rings [i0, i1) a worker steps */
typedef struct {
    ptrdiff_t n, ne;
    const double *params, *electrodes;
    double *state, *ctrl, *cache, *rows, *counts;
    const rg_input *input;
    double t_end;
    const rg_marks *marks;
    ptrdiff_t i0, i1;
} env_call;

static int ring_ok(const env_call *a, ptrdiff_t i)
{
    rg_envelope st;
    rg_ctrl c;
    rg_load((double *)&st, a->state, RG_NENVELOPE, (size_t)a->n, (size_t)i);
    rg_load((double *)&c, a->ctrl, RG_NCTRL, (size_t)a->n, (size_t)i);
    return rg_ctrl_ok(&c, 0) && (st.nodes == 0.0 || (st.nodes >= NODES_DEFAULT && st.nodes <= NODES_MAX));
}

static void advance_rings(const env_call *a)
{
    const ptrdiff_t n = a->n, ne = a->ne;
    for (ptrdiff_t i = a->i0; i < a->i1; ++i) {
        rg_params p;
        rg_envelope st;
        rg_ctrl c;
        rg_load((double *)&p, a->params, RG_NPARAM, (size_t)n, (size_t)i);
        rg_load((double *)&st, a->state, RG_NENVELOPE, (size_t)n, (size_t)i);
        rg_load((double *)&c, a->ctrl, RG_NCTRL, (size_t)n, (size_t)i);
        env_ring r;
        r.st = &st;
        r.c = &c;
        r.p = &p;
        r.ne = (int)ne;
        r.loops = rg_ctrl_active(&c);
        memcpy(r.el, a->electrodes + i * ne * RG_NELECTRODE, sizeof(rg_electrode) * (size_t)ne);
        rg_ctrl_apply(&c, r.el, r.ne);
        r.wd = c.wd;
        r.K = NODES_DEFAULT;
        r.mk = a->marks;
        r.rows = (rg_row *)a->rows + i * a->marks->n;
        r.mi = 0;
        r.nsteps = r.fast_steps = r.anchors = r.linearisations = 0;
        r.lin = (rg_envlin *)a->cache + i;
        r.wstale = 0;
        r.noise_h = -1.0;
        r.moving = rg_translates(&p, a->input->f, a->input->n, st.d1, st.d2);
        r.d0[0] = r.d0[1] = r.d1[0] = r.d1[1] = 0.0;
        r.in_valid = 0;
        r.s0 = r.sh = r.s1 = NULL;
        rg_rng_get(r.rng, &st.rng0);
        rg_rng_get(r.crng, &c.rng0);
        advance_ring(&r, a->input, a->t_end);
        rg_rng_put(r.rng, &st.rng0);
        rg_rng_put(r.crng, &c.rng0);
        if (a->counts != NULL) {
            a->counts[4 * i] = (double)r.nsteps;
            a->counts[4 * i + 1] = (double)r.fast_steps;
            a->counts[4 * i + 2] = (double)r.anchors;
            a->counts[4 * i + 3] = (double)r.linearisations;
        }
        rg_store((const double *)&st, a->state, RG_NENVELOPE, (size_t)n, (size_t)i);
        rg_store((const double *)&c, a->ctrl, RG_NCTRL, (size_t)n, (size_t)i);
    }
}

static void *advance_worker(void *arg)
{
    advance_rings((const env_call *)arg);
    return NULL;
}

int rg_envelope_advance(ptrdiff_t n, const double *params, const double *electrodes, ptrdiff_t ne,
                        double *state, double *ctrl, double *cache, rg_input input, double t_end, rg_marks marks,
                        double *rows, double *counts, int threads)
{
    if (ne > MAX_ELECTRODES)
        return RG_ERR_STATE;
    for (ptrdiff_t k = 0; k < input.n; ++k) {
        if (!(isfinite(input.t[k]) && (k == 0 || input.t[k] >= input.t[k - 1])))
            return RG_ERR_INPUT;
    }
    env_call call = {n, ne, params, electrodes, state, ctrl, cache, rows, counts, &input, t_end, &marks, 0, n};
    /* every ring checked before any moves: a refused call changes nothing */
    for (ptrdiff_t i = 0; i < n; ++i)
        if (!ring_ok(&call, i))
            return RG_ERR_STATE;
    /* the rings are independent: each worker steps a contiguous share, each ring exactly as alone */
    if (threads > RG_MAX_THREADS)
        threads = RG_MAX_THREADS;
    if (threads > n)
        threads = (int)n;
    if (threads <= 1) {
        advance_rings(&call);
        return 0;
    }
    pthread_t tid[RG_MAX_THREADS];
    env_call part[RG_MAX_THREADS];
    int started = 0;
    for (int t = 0; t < threads; ++t) {
        part[t] = call;
        part[t].i0 = n * t / threads;
        part[t].i1 = n * (t + 1) / threads;
        if (t == threads - 1 || pthread_create(&tid[t], NULL, advance_worker, &part[t]) != 0) {
            /* the last share (or any a thread could not be had for) on this thread */
            part[t].i1 = n;
            advance_rings(&part[t]);
            break;
        }
        ++started;
    }
    for (int t = 0; t < started; ++t)
        pthread_join(tid[t], NULL);
    return 0;
}
