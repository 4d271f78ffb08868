/*
 * rg_envelope.c -- the averaged (envelope) model and its step (fidelity "envelope"; docs/model.md
 * section 8). The call's step ends and the rings' threads are rg_envelope_driver.c's, the affine fast
 * path rg_affine.c's (rg_envelope.h).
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
 */
#include <math.h>
#include <string.h>

#include "rg_controller.h"
#include "rg_envelope.h"
#include "rg_model.h"
#include "rg_rng.h"

/* cos, sin of the K quadrature nodes phi_j = 2 pi j / K */
void rg_env_nodes(double *cs, int K)
{
    for (int j = 0; j < K; ++j) {
        cs[2 * j] = cos(RG_TWO_PI * j / K);
        cs[2 * j + 1] = sin(RG_TWO_PI * j / K);
    }
}

/* the electrode weights at the K quadrature nodes (K x ne) */
void rg_env_weights(const rg_electrode *el, int ne, const double *cs, int K, double physical, double *wtab)
{
    for (int j = 0; j < K; ++j)
        rg_weights(el, ne, cs[2 * j], cs[2 * j + 1], physical, wtab + j * ne);
}

/* slope of (a, b) at the envelope state y = (ar, ai, br, bi, a0, b0); mean acceleration to *mean (2) */
void rg_env_rhs(const double *y, double wd, double omega, double omega_dot, const rg_params *p,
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
void rg_env_gaps(const double *y, const rg_electrode *el, int ne, const double *shift, double *gmin,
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
void rg_env_finish_row(rg_env_ring *r, rg_row *row, const double *y, double phi, double before_stop)
{
    rg_ctrl *c = r->c;
    const double span = c->out_t;
    rg_ctrl_row(c, row, before_stop);
    coordinates(y, phi, span > 0.0 ? row->wd : c->wd, row);
}

/* the node weights of the present voltages, if a fast step's control update left them stale */
void rg_env_fresh_weights(rg_env_ring *r)
{
    if (r->wstale) {
        rg_env_weights(r->el, r->ne, r->cs, r->K, r->p->physical, r->wtab);
        r->wstale = 0;
    }
}

/* RK4 over h from the state: the end state y1 (6; offsets unchanged) and the slope at the start k1s */
static void rk4_propagate(rg_env_ring *r, double h, double om0, double omh, double om1, double omd, double *y1,
                          double *k1s)
{
    rg_envelope *st = r->st;
    const rg_params *p = r->p;
    const int ne = r->ne, K = r->K;
    double *stv = &st->ar; /* ar, ai, br, bi, a0, b0 */
    double *k1 = &st->k1_0;
    double mean[2];
    rg_env_fresh_weights(r);
    if (st->k1ok == 0.0) {
        rg_env_rhs(stv, r->wd, om0, 0.0, p, r->el, ne, r->cs, K, r->wtab, r->s0, k1, mean);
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
    rg_env_rhs(y, r->wd, omh, omd, p, r->el, ne, r->cs, K, r->wtab, r->sh, k2, mean);
    for (int i = 0; i < 4; ++i)
        y[i] = stv[i] + 0.5 * h * k2[i];
    rg_env_rhs(y, r->wd, omh, omd, p, r->el, ne, r->cs, K, r->wtab, r->sh, k3, mean);
    for (int i = 0; i < 4; ++i)
        y[i] = stv[i] + h * k3[i];
    rg_env_rhs(y, r->wd, om1, omd, p, r->el, ne, r->cs, K, r->wtab, r->s1, k4, mean);
    for (int i = 0; i < 4; ++i)
        y1[i] = stv[i] + h / 6.0 * (k1[i] + 2.0 * (k2[i] + k3[i]) + k4[i]);
    memcpy(k1s, k1, 4 * sizeof(double));
}

/* one step over [t, t + h] at rates om0, omh, om1 (start, middle, end), by RK4 or on the fast path;
 * then the noise, the samples inside it, the integrals and the control update; 0, or the stop reason */
int rg_env_step(rg_env_ring *r, double t, double h, double om0, double omh, double om1, const double *dA,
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
    const double decay = p->decay;
    double *stv = &st->ar; /* ar, ai, br, bi, a0, b0 */
    double *k1 = &st->k1_0;
    const double omd = (om1 - om0) / h;
    double y1[6], k1s[4], k1n[4], dk[4], mean[2] = {0.0, 0.0}, g0[4] = {0.0}, g1[4] = {0.0};
    const int fast = rg_affine_ready(r, h, om0, omd);
    if (fast)
        rg_affine_propagate(r, h, om0, omd, y1, g0, g1);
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
        /* the step's integral needs only k1s - k1n */
        rg_affine_slope_change(r, stv, y1, g1, h, dk);
        r->lin->since += 1.0;
        ++r->fast_steps;
    } else {
        rg_env_rhs(y1, r->wd, om1, omd, p, r->el, ne, r->cs, r->K, r->wtab, r->s1, k1n, mean);
        for (int i = 0; i < 4; ++i)
            dk[i] = k1s[i] - k1n[i];
    }
    rg_env_gaps(y1, r->el, ne, r->s1, &g, &m);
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
            rg_affine_slopes(r, stv, y1, g0, g1, h, k1s, k1n);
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
        rg_env_finish_row(r, row, ys, rg_env_wrap_phase(st->phase + r->wd * th * h), 1.0);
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
    st->phase = rg_env_wrap_phase(st->phase + r->wd * h);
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
                rg_env_weights(r->el, ne, r->cs, r->K, p->physical, r->wtab);
                rg_env_rhs(stv, r->wd, om1, omd, p, r->el, ne, r->cs, r->K, r->wtab, r->s1, k1, mean);
            }
        }
    }
    if (m < 0.0)
        return RG_STOP_pull_in;
    return RG_STOP_running;
}
