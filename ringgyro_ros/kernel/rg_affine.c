/*
 * rg_affine.c -- the envelope's fast path (docs/model.md section 8): an exact step of the ring's
 * affine model over a control interval, for rg_env_step (rg_envelope.h).
 *
 * Between two evaluations of the full averaged slope F (an "anchor": z_N, F_N = F(z_N) at the controls,
 * drive frequency and rate then), the slope is taken as
 *
 *     F(z, t) = F_N + L (z - z_N) + B_u (u - u_N) + B_w (w - w_N) + B_W(z) (Omega(t) - Omega_N)
 *               + B_D(z) (Omega' - Omega'_N),
 *
 * L = dF/dz and B_u = dF/du by central differences of F at a linearisation point, u the controller's
 * outputs (rg_ctrl_controls: the drive's phasor -- V_ac, or a whole-angle mode's turning u_A -- and the
 * forcer phasor),
 * B_w = -i z (the drive frame's rotation), B_W(z) = k_c (b, -a) (Coriolis) and B_D(z) the Euler force,
 * both at the state at the interval's start. With the controls held over the interval (zero-order
 * hold) and the rate linear in it, that model is integrated exactly: z(T) = z_N + E y + T phi1(LT) g0
 * + T^2 phi2(LT) g1 (y = z - z_N). Its error is second order in the distance from the anchor, so a new
 * anchor is taken whenever the state, the drive's voltages or the drive frequency moved more than
 * ANCHOR_* from it (and every ANCHOR_MAX_INTERVALS); L itself is taken again when the anchor has moved
 * LINEARISE_* from the linearisation point. In steady operation one full evaluation of F serves tens
 * of intervals, where an RK4 step costs five (docs/performance.md).
 */
#include <math.h>
#include <string.h>

#include "rg_controller.h"
#include "rg_envelope.h"
#include "rg_model.h"

/* (the state's and the voltages' regions are these times the mode's factor, rg_ctrl_linear's region) */
#define ANCHOR_STATE 1e-4          /* the state's distance from the anchor, over the drive amplitude */
#define ANCHOR_VOLTAGE 1e-4        /* the drive voltages' relative change (rg_ctrl_controls' measured ones) */
#define ANCHOR_ROTATION 1e-4       /* the drive frequency's change times the interval [rad] */
#define LINEARISE_STATE 1e-2       /* the anchor's distance from the linearisation point, relative */
#define LINEARISE_FREQUENCY 1.0    /* the drive frequency's change [rad/s] */
#define LINEARISE_VOLTAGE 1e-2     /* the drive voltages' relative change */
#define LINEARISE_RATE 1.0         /* the rate's change [rad/s]: L holds the Coriolis coupling at its rate */
#define FAST_NORM_MAX 0.5          /* ||L T||_1 above this: no fast path (Taylor series of phi_k) */
#define TRANSLATION_STEP_M 1e-10   /* central-difference step of B_d [m]: 2e-5 of the 5 um gap */
#define ANCHOR_TRANSLATION_M 1e-10 /* a new anchor once the translation has moved this far [m] */

static double norm4(const double *v)
{
    return fmax(fmax(fabs(v[0]), fabs(v[1])), fmax(fabs(v[2]), fabs(v[3])));
}

static void matvec4(const double *m, const double *x, double *y)
{
    for (int i = 0; i < 4; ++i)
        y[i] = m[4 * i] * x[0] + m[4 * i + 1] * x[1] + m[4 * i + 2] * x[2] + m[4 * i + 3] * x[3];
}

/* the controller's outputs the slope is linearised in (rg_ctrl_controls; 0 for one the mode does not
 * have) into u, and what the fast path's rules take of them */
static void controls_of(const rg_ctrl *c, double *u, rg_ctrl_linear *lc)
{
    rg_ctrl_controls(c, lc);
    for (int j = 0; j < RG_CTRL_NU; ++j)
        u[j] = lc->field[j] >= 0 ? ((const double *)c)[lc->field[j]] : 0.0;
}

/* the mode's factor on the state's and the voltages' regions (rg_ctrl_linear) */
static double region_of(const rg_ctrl *c)
{
    rg_ctrl_linear lc;
    rg_ctrl_controls(c, &lc);
    return lc.region;
}

/* 1 if the controls moved from ref over the voltage rules' components by more than the fraction part
 * (before the mode's region) of ref's magnitude there */
static int controls_moved(const rg_ctrl *c, const double *ref, double part)
{
    rg_ctrl_linear lc;
    double u[RG_CTRL_NU], du = 0.0, mag = 0.0;
    controls_of(c, u, &lc);
    for (int j = 0; j < lc.measured; ++j) {
        du += (u[j] - ref[j]) * (u[j] - ref[j]);
        mag += ref[j] * ref[j];
    }
    part *= lc.region;
    return du > part * part * mag;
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

/* ---- the noise over a fast step: the exact discretisation of the affine model driven by white noise -- */

#define NOISE_DIM 8   /* z (4) and its mean over the step (4) */
#define VAN_LOAN_DIM (2 * NOISE_DIM)

/* e^X of a VAN_LOAN_DIM square X with ||X||_1 of order 1, by its Taylor series (the terms fall below
 * 1e-22 of the first by j = 30 for norms up to 2) */
static void expm_taylor(const double *x, double *e)
{
    enum { N = VAN_LOAN_DIM };
    double term[N * N], next[N * N];
    for (int k = 0; k < N * N; ++k)
        e[k] = term[k] = (k % (N + 1) == 0) ? 1.0 : 0.0;
    for (int j = 1; j < 40; ++j) {
        double big = 0.0;
        for (int a = 0; a < N; ++a)
            for (int b = 0; b < N; ++b) {
                double sum = 0.0;
                for (int k = 0; k < N; ++k)
                    sum += term[N * a + k] * x[N * k + b];
                next[N * a + b] = sum / j;
                big = fmax(big, fabs(next[N * a + b]));
            }
        memcpy(term, next, sizeof term);
        for (int k = 0; k < N * N; ++k)
            e[k] += term[k];
        if (big < 1e-22)
            break;
    }
}

/*
 * The noise of a fast step over T (Van Loan, "Computing integrals involving the matrix exponential",
 * IEEE Trans. Autom. Control 23 (1978) 395-404): each component of z' = L z + ... + w driven by white
 * noise of unit density, the joint covariance Q of the noise's part of z(T) and of z's mean over [0, T]
 * is Phi F12, where F = e^C, C = T [[-A, G G^T], [0, A^T]], Phi = F22^T, A = [[L, 0], [I / T, 0]] (the
 * mean's running integral) and G = [I; 0]. Its lower Cholesky factor S (S S^T = Q, 8 x 8 row-major) into
 * s; 0 if Q is not positive definite.
 */
int rg_affine_noise_factor(const double *L, double T, double *s)
{
    enum { N = VAN_LOAN_DIM, M = NOISE_DIM };
    double c[N * N] = {0.0}, f[N * N], q[M * M];
    for (int i = 0; i < 4; ++i) {
        for (int j = 0; j < 4; ++j) {
            c[N * i + j] = -L[4 * i + j] * T;            /* -A T: its L block */
            c[N * (M + j) + M + i] = L[4 * i + j] * T;   /* A^T T */
        }
        c[N * (4 + i) + i] = -1.0;                       /* -A T: the mean's I / T block */
        c[N * (M + i) + M + 4 + i] = 1.0;                /* A^T T */
        c[N * i + M + i] = T;                            /* G G^T T */
    }
    expm_taylor(c, f);
    /* Q = F22^T F12 */
    for (int a = 0; a < M; ++a)
        for (int b = 0; b < M; ++b) {
            double sum = 0.0;
            for (int k = 0; k < M; ++k)
                sum += f[N * (M + k) + M + a] * f[N * k + M + b];
            q[M * a + b] = sum;
        }
    memset(s, 0, sizeof(double) * M * M);
    for (int a = 0; a < M; ++a) {
        for (int b = 0; b <= a; ++b) {
            double sum = 0.5 * (q[M * a + b] + q[M * b + a]);
            for (int k = 0; k < b; ++k)
                sum -= s[M * a + k] * s[M * b + k];
            if (a == b) {
                if (!(sum > 0.0))
                    return 0;
                s[M * a + a] = sqrt(sum);
            } else {
                s[M * a + b] = sum / s[M * b + b];
            }
        }
    }
    return 1;
}

/* the full averaged slope at state y (6) with controller c's outputs applied to a copy of the table, the
 * electrodes shifted by shift (NULL: not) */
static void slope_with(rg_env_ring *r, const rg_ctrl *c, const double *y, double om, const double *shift, double *f)
{
    rg_electrode el[RG_MAX_ELECTRODES];
    double wtab[RG_ENV_NODES_MAX * RG_MAX_ELECTRODES], mean[2];
    memcpy(el, r->el, sizeof(rg_electrode) * (size_t)r->ne);
    rg_ctrl_apply(c, el, r->ne);
    rg_env_weights(el, r->ne, r->cs, r->K, r->p->physical, wtab);
    rg_env_rhs(y, c->wd, om, 0.0, r->p, el, r->ne, r->cs, r->K, wtab, shift, f, mean);
}

/* L, B_u and the interval's matrices at the present state; 0 if the fast path cannot hold here */
static int linearise(rg_env_ring *r, double h, double om)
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
    /* the controls: the drive's phasor, the forcer phasor (each linear in its force, but for the square
     * of the voltage); the drive's steps 1e-2 of its magnitude, as its voltage rules */
    rg_ctrl_linear lc;
    rg_ctrl_controls(&c, &lc);
    const int *field = lc.field;
    double *cv = (double *)&c;
    const double drive = field[1] >= 0 ? hypot(cv[field[0]], cv[field[1]]) : fabs(cv[field[0]]);
    const double steps[RG_CTRL_NU] = {1e-2 * fmax(drive, 1e-3), 1e-2 * fmax(drive, 1e-3), 1e-3, 1e-3};
    for (int j = 0; j < RG_CTRL_NU; ++j) {
        if (field[j] < 0) {
            for (int i = 0; i < 4; ++i)
                lin->Bu[RG_CTRL_NU * i + j] = 0.0;
            continue;
        }
        double *ctl = cv + field[j];
        const double keep = *ctl;
        *ctl = keep + steps[j];
        slope_with(r, &c, z, om, r->s0, fp);
        *ctl = keep - steps[j];
        slope_with(r, &c, z, om, r->s0, fm);
        *ctl = keep;
        for (int i = 0; i < 4; ++i)
            lin->Bu[RG_CTRL_NU * i + j] = (fp[i] - fm[i]) / (2.0 * steps[j]);
    }
    /* the translation: B_d = dF/d(d1, d2), the ring's motion on its support */
    if (r->moving) {
        double shp[RG_MAX_ELECTRODES], shm[RG_MAX_ELECTRODES];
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
    controls_of(r->c, lin->uL, &lc);
    lin->valid = 1.0;
    lin->anchored = 0.0;
    ++r->linearisations;
    return 1;
}

/* a new anchor at the present state, controls, drive frequency and rate */
static void anchor(rg_env_ring *r, double om, double omd)
{
    rg_envelope *st = r->st;
    rg_envlin *lin = r->lin;
    double mean[2];
    rg_env_fresh_weights(r);
    /* (the offsets A0, B0 stay: the RK4 steps move them, the fast path runs where they have settled) */
    rg_env_rhs(&st->ar, r->wd, om, omd, r->p, r->el, r->ne, r->cs, r->K, r->wtab, r->s0, lin->FN, mean);
    lin->dN[0] = r->d0[0];
    lin->dN[1] = r->d0[1];
    memcpy(lin->zN, &st->ar, sizeof lin->zN);
    lin->ampN = norm4(lin->zN);
    rg_ctrl_linear lc;
    controls_of(r->c, lin->uN, &lc);
    lin->wdN = r->wd;
    lin->omN = om;
    lin->omdN = omd;
    lin->since = 0.0;
    lin->anchored = 1.0;
    ++r->anchors;
}

/* 1 if the state, the drive's voltages and frequency and the translation lie within the fraction part of
 * the anchor's region (ANCHOR_*), for an interval h */
int rg_affine_near_anchor(const rg_env_ring *r, double h, double part)
{
    const rg_envlin *lin = r->lin;
    const double *z = &r->st->ar;
    double d[4];
    for (int i = 0; i < 4; ++i)
        d[i] = z[i] - lin->zN[i];
    return !(norm4(d) > part * region_of(r->c) * ANCHOR_STATE * lin->ampN ||
             controls_moved(r->c, lin->uN, part * ANCHOR_VOLTAGE) ||
             fabs(r->wd - lin->wdN) * h > part * ANCHOR_ROTATION ||
             fmax(fabs(r->d0[0] - lin->dN[0]), fabs(r->d0[1] - lin->dN[1])) > part * ANCHOR_TRANSLATION_M);
}

/* whether the step [t, t + h] can take the fast path (linearising or anchoring as needed) */
int rg_affine_ready(rg_env_ring *r, double h, double om0, double omd)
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
    if (lin->valid <= 0.0 || !same || controls_moved(c, lin->uL, LINEARISE_VOLTAGE) ||
        fabs(om0 - lin->omL) > LINEARISE_RATE) {
        if (!linearise(r, h, om0))
            return 0;
    }
    int stale = lin->anchored == 0.0 || lin->since >= RG_ANCHOR_MAX_INTERVALS;
    if (!stale)
        stale = !rg_affine_near_anchor(r, h, 1.0);
    if (stale) {
        /* a new anchor; L again first if the state has moved from where it was taken */
        double d[4];
        for (int i = 0; i < 4; ++i)
            d[i] = z[i] - lin->zL[i];
        if (norm4(d) > region_of(c) * LINEARISE_STATE * norm4(lin->zL) && !linearise(r, h, om0))
            return 0;
        anchor(r, om0, omd);
    }
    return 1;
}

/* the affine model's slope at state z (4) for the present controls: F_N + L (z - z_N) + inputs */
static void affine_slope(const rg_env_ring *r, const double *z, const double *g, double *s)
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
void rg_affine_propagate(rg_env_ring *r, double h, double om0, double omd, double *y1, double *g0, double *g1)
{
    const rg_envelope *st = r->st;
    const rg_ctrl *c = r->c;
    const rg_envlin *lin = r->lin;
    const double *z = &st->ar;
    double du[RG_CTRL_NU];
    rg_ctrl_linear lc;
    controls_of(c, du, &lc);
    for (int j = 0; j < RG_CTRL_NU; ++j)
        du[j] -= lin->uN[j];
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
        const double *bu = lin->Bu + RG_CTRL_NU * i;
        g0[i] = lin->FN[i] + bu[0] * du[0] + bu[1] * du[1] + bu[2] * du[2] + bu[3] * du[3] + bw[i] * dw +
                bo[i] * (om0 - lin->omN) + bd[i] * (omd - lin->omdN) + lin->Bd[2 * i] * dd[0] +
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
void rg_affine_slopes(const rg_env_ring *r, const double *z, const double *y1, const double *g0, const double *g1,
                      double h, double *k1s, double *k1n)
{
    double gend[4];
    for (int i = 0; i < 4; ++i)
        gend[i] = g0[i] + g1[i] * h;
    affine_slope(r, z, g0, k1s);
    affine_slope(r, y1, gend, k1n);
}

/* k1s - k1n of the affine model over the step from z to y1, L (z - y1) - g1 h */
void rg_affine_slope_change(const rg_env_ring *r, const double *z, const double *y1, const double *g1, double h,
                            double *dk)
{
    double d[4], ld[4];
    for (int i = 0; i < 4; ++i)
        d[i] = z[i] - y1[i];
    matvec4(r->lin->L, d, ld);
    for (int i = 0; i < 4; ++i)
        dk[i] = ld[i] - g1[i] * h;
}
