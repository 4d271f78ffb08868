/*
 * rg_carrier.c -- the carrier-resolving stepper (fidelity "carrier"; docs/model.md sections 5-6).
 *
 * Integrates Eqs. 12-13 (rg_model.h) with an exponential time-differencing Runge-Kutta scheme of
 * order 4 (ETDRK4, Cox & Matthews, J. Comput. Phys. 176 (2002) 430-455):
 *
 *     dx/dt = L x + u(t) + N(x, t),     N = f(x, t) - L x - u(t),
 *
 * where L is the linearised oscillator (mass, damping, stiffness, mean electrostatic stiffness,
 * Coriolis at a reference rate) and u(t) = B (cos phi, sin phi) the first harmonic of the drive force
 * at q = 0 (plus the forcer's, scaled by the controller); f is the full right-hand side. The forced
 * linear oscillator x' = L x + u is propagated exactly (matrix exponentials precomputed in Python,
 * ringgyro_ros.physics.etd, on a grid of rates and interpolated linearly here); only the small
 * remainder is treated by the explicit ETDRK4 stages.
 *
 * After every step A and B are mixed with the drive reference (cos, sin of the drive phase) and passed
 * through a one-drive-cycle boxcar (exact rejection of the carrier harmonics when the step is
 * 1/steps_per_cycle of the drive period); the boxcar outputs are accumulated for the output samples.
 * The controller (rg_controller.h) runs every tick_steps steps on the interval's mean envelopes.
 */
#include <math.h>
#include <pthread.h>
#include <string.h>

#include "rg_controller.h"
#include "rg_model.h"
#include "rg_pool.h"
#include "rg_rng.h"
#include "rg_steppers.h"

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

/* y = m n for a 4x4 row-major m and n = (0, n[0], 0, n[1]) (a remainder from etd_remainder()) */
static inline void matvec13(const double *m, const double *n, double *y)
{
    for (int i = 0; i < 4; ++i)
        y[i] = m[4 * i + 1] * n[0] + m[4 * i + 3] * n[1];
}

/*
 * The full right-hand side minus L x and minus the exactly propagated force, at drive phase
 * (cph, sph) with the electrode weights wt there. Rows 0 and 2 of L are (0, 1, 0, 0) and (0, 0, 0, 1)
 * and the force acts on the velocities (ringgyro_ros.kernel checks it), so only the velocity
 * components are nonzero: out = (n1, n3). Returns the smallest gap.
 */
static inline double etd_remainder(const double *x, double cph, double sph, const double *wt, double omega,
                               double omega_dot, const rg_params *p, const rg_electrode *el, int ne,
                               const double *shift, const double *mats, double *out)
{
    double acc[2];
    const double gmin = rg_accel(x, wt, omega, omega_dot, p, el, ne, shift, acc);
    const double *bf = mats + RG_OFF_B;
    const double *l1 = mats + 4, *l3 = mats + 12;
    out[0] = acc[0] - (l1[0] * x[0] + l1[1] * x[1] + l1[2] * x[2] + l1[3] * x[3]) - (bf[2] * cph + bf[3] * sph);
    out[1] = acc[1] - (l3[0] * x[0] + l3[1] * x[1] + l3[2] * x[2] + l3[3] * x[3]) - (bf[6] * cph + bf[7] * sph);
    return gmin;
}

/* the exactly propagated force blocks (B, P, P2) for the controller's present outputs */
static void forced_blocks(const rg_ctrl *c, const double *base, double *mats)
{
    double kr, ki, fr, fi;
    rg_ctrl_forcing(c, &kr, &ki, &fr, &fi);
    if (ki == 0.0) {
        for (int j = 0; j < 24; ++j)
            mats[RG_OFF_B + j] = kr * base[RG_OFF_B + j] + fr * base[RG_OFF_UR + j] + fi * base[RG_OFF_UI + j];
        return;
    }
    /* the drive's phasor scaled by kr + i ki: each 4x2 block's row (m0, m1), which multiplies (cos, sin) of
     * the drive phase, becomes (kr m0 + ki m1, kr m1 - ki m0) */
    for (int j = 0; j < 24; j += 2) {
        const double m0 = base[RG_OFF_B + j], m1 = base[RG_OFF_B + j + 1];
        mats[RG_OFF_B + j] = kr * m0 + ki * m1 + fr * base[RG_OFF_UR + j] + fi * base[RG_OFF_UI + j];
        mats[RG_OFF_B + j + 1] = kr * m1 - ki * m0 + fr * base[RG_OFF_UR + j + 1] + fi * base[RG_OFF_UI + j + 1];
    }
}

/* the propagators at rate omega, linear between the grid rates around it (0, or RG_ERR_PROPAGATOR) */
static int interpolate(const rg_carrier *s, const double *table, double omega, double *out)
{
    const double pos = omega / s->spacing;
    const double key = floor(pos);
    const double w = pos - key;
    const ptrdiff_t j = (ptrdiff_t)(key - s->key0);
    const ptrdiff_t nkey = (ptrdiff_t)s->nkey;
    if (!(j >= 0 && j < nkey && (w == 0.0 || j + 1 < nkey)))
        return RG_ERR_PROPAGATOR;
    const double *lo = table + j * RG_MATS_LEN;
    if (w == 0.0) {
        memcpy(out, lo, sizeof(double) * RG_MATS_LEN);
        return 0;
    }
    const double *hi = lo + RG_MATS_LEN;
    for (int k = 0; k < RG_MATS_LEN; ++k)
        out[k] = lo[k] + w * (hi[k] - lo[k]);
    return 0;
}

/* close the demodulator interval into a row: means, span, state, smallest gap, the loops' means; the
 * accumulators restart */
static void close_row(rg_carrier *s, rg_ctrl *c, rg_row *row, double before_stop)
{
    const double count = s->count;
    if (count > 0.0) {
        row->a_re = 2.0 * (s->acc0 / count);
        row->a_im = -2.0 * (s->acc1 / count);
        row->b_re = 2.0 * (s->acc2 / count);
        row->b_im = -2.0 * (s->acc3 / count);
    } else {
        row->a_re = row->a_im = row->b_re = row->b_im = 0.0;
    }
    row->span = count * s->h;
    row->x0 = s->x0;
    row->x1 = s->x1;
    row->x2 = s->x2;
    row->x3 = s->x3;
    row->min_gap = s->mingap;
    s->acc0 = s->acc1 = s->acc2 = s->acc3 = 0.0;
    s->count = 0.0;
    s->mingap = INFINITY;
    rg_ctrl_row(c, row, before_stop);
}

/* what one call of steps() shares with the caller */
typedef struct {
    const rg_params *p;
    const rg_electrode *el_in;
    int ne;
    double *boxcar;
    int spc;
    double mats_in[RG_MATS_LEN]; /* this chunk's propagators (interpolated) */
    double *raw;           /* (cap, 5) or NULL */
    ptrdiff_t raw_cap, raw_n;
    int moving;            /* the ring translates (a specific force or an offset): shifted gaps */
} chunk_ctx;

/*
 * Advance nsteps at angular acceleration omega_dot; after step marks[j] (1-based, increasing) close
 * rows[j]. Returns the number of steps done; s->stop says why it stopped early.
 */
static ptrdiff_t steps(rg_carrier *s, rg_ctrl *c, chunk_ctx *x_, ptrdiff_t nsteps, double omega_dot,
                       const double *d_dot, const ptrdiff_t *marks, ptrdiff_t nmarks, rg_row *rows)
{
    const rg_params *p = x_->p;
    const int ne = x_->ne, spc = x_->spc;
    double *ring = x_->boxcar;
    ptrdiff_t mi = 0;
    /* working copies: the loops set electrode voltages and scale the exactly propagated drive */
    rg_electrode el[RG_MAX_ELECTRODES];
    double mats[RG_MATS_LEN];
    memcpy(el, x_->el_in, sizeof(rg_electrode) * (size_t)ne);
    memcpy(mats, x_->mats_in, sizeof mats);
    const int loops = rg_ctrl_active(c);
    rg_ctrl_apply(c, el, ne);
    if (loops)
        forced_blocks(c, x_->mats_in, mats);
    const double *E = mats + 16 * RG_MAT_E, *E2 = mats + 16 * RG_MAT_E2;
    const double *Q = mats + 16 * RG_MAT_Q, *F1 = mats + 16 * RG_MAT_F1, *F2 = mats + 16 * RG_MAT_F2;
    const double *F3 = mats + 16 * RG_MAT_F3, *P = mats + RG_OFF_P, *P2 = mats + RG_OFF_P2;
    const double h = s->h;
    double wd = c->wd;
    const double t_start = s->t, omega_start = s->omega;
    double phase = s->phase;
    double mingap = s->mingap;
    ptrdiff_t pos = (ptrdiff_t)s->ringpos;
    /* the running sum of the ring buffer (held here: the buffer's last row, written back at the end,
     * shares a cache line with the next ring's buffer, which another thread may be writing) */
    double sum[4];
    memcpy(sum, ring + 4 * spc, sizeof sum);
    double dphi_half = 0.5 * wd * h;
    const double inv_spc = 1.0 / (double)spc;
    const double kick = s->noise_v;
    uint64_t rng[4];
    rg_rng_get(rng, &s->rng0);
    double xs[4] = {s->x0, s->x1, s->x2, s->x3};
    double acc[4] = {s->acc0, s->acc1, s->acc2, s->acc3};
    double count = s->count;
    ptrdiff_t k;

    /* drive reference by rotation: cos/sin once per call, then exact-angle rotations by
     * omega h / 2, renormalised every step (no trigonometric calls in the loop) */
    double cr = cos(dphi_half), sr = sin(dphi_half);
    double c0 = cos(phase), s0 = sin(phase);
    /* electrode weights at the step's start, middle and end phase; the end's are the next
     * step's start (each computed once per step) */
    double w0[RG_MAX_ELECTRODES], wh[RG_MAX_ELECTRODES], w1[RG_MAX_ELECTRODES];
    rg_weights(el, ne, c0, s0, p->physical, w0);
    /* the electrodes' shifts from the translation, linear over the chunk: at its start and per second */
    const int moving = x_->moving;
    double shift0[RG_MAX_ELECTRODES], shift_rate[RG_MAX_ELECTRODES], sh0[RG_MAX_ELECTRODES],
        shh[RG_MAX_ELECTRODES], sh1[RG_MAX_ELECTRODES];
    if (moving) {
        const double d[2] = {s->d1, s->d2};
        rg_shifts(el, ne, d, shift0);
        rg_shifts(el, ne, d_dot, shift_rate);
    }
    const double *pa = moving ? sh0 : NULL, *ph = moving ? shh : NULL, *pe = moving ? sh1 : NULL;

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
        if (next_phase >= RG_TWO_PI)
            next_phase -= RG_TWO_PI;

        double nx[2], na[2], nb[2], nc[2], a[4], b[4], cc[4], e2x[4], tmp[4], tmp2[2], xn[4];
        rg_weights(el, ne, ch, sh, p->physical, wh);
        rg_weights(el, ne, c1, s1, p->physical, w1);
        if (moving) {
            const double tr = (double)k * h;
            for (int i = 0; i < ne; ++i) {
                sh0[i] = shift0[i] + shift_rate[i] * tr;
                shh[i] = shift0[i] + shift_rate[i] * (tr + 0.5 * h);
                sh1[i] = shift0[i] + shift_rate[i] * (tr + h);
            }
        }
        etd_remainder(xs, c0, s0, w0, om0, omega_dot, p, el, ne, pa, mats, nx);
        matvec(E2, xs, e2x);
        add_forced(P2, c0, s0, e2x);
        matvec13(Q, nx, tmp);
        for (int i = 0; i < 4; ++i)
            a[i] = e2x[i] + tmp[i];
        etd_remainder(a, ch, sh, wh, omh, omega_dot, p, el, ne, ph, mats, na);
        matvec13(Q, na, tmp);
        for (int i = 0; i < 4; ++i)
            b[i] = e2x[i] + tmp[i];
        etd_remainder(b, ch, sh, wh, omh, omega_dot, p, el, ne, ph, mats, nb);
        matvec(E2, a, cc);
        add_forced(P2, ch, sh, cc);
        for (int i = 0; i < 2; ++i)
            tmp2[i] = 2.0 * nb[i] - nx[i];
        matvec13(Q, tmp2, tmp);
        for (int i = 0; i < 4; ++i)
            cc[i] += tmp[i];
        etd_remainder(cc, c1, s1, w1, om1, omega_dot, p, el, ne, pe, mats, nc);

        matvec(E, xs, xn);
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
            rg_normal_pair(rng, &z1, &z2);
            xn[1] += kick * z1;
            xn[3] += kick * z2;
        }
        if (!isfinite(xn[0] + xn[1] + xn[2] + xn[3])) {
            s->stop = RG_STOP_nonfinite;
            break;
        }
        double g;
        const double margin = rg_pull_in_margin(el, ne, xn[0], xn[2], p->kappa, pe, &g);
        memcpy(xs, xn, sizeof xn);
        phase = next_phase;
        c0 = c1;
        s0 = s1;
        memcpy(w0, w1, sizeof(double) * (size_t)ne);
        if (g < mingap)
            mingap = g;

        /* demodulator: mix with the drive reference, one-cycle boxcar, accumulate */
        {
            double prod[4] = {xs[0] * c1, xs[0] * s1, xs[2] * c1, xs[2] * s1};
            double *slot = ring + 4 * pos;
            for (int i = 0; i < 4; ++i) {
                sum[i] += prod[i] - slot[i];
                slot[i] = prod[i];
            }
            if (++pos == spc) {
                /* refresh the running sum from the buffer once a cycle (no drift) */
                pos = 0;
                for (int i = 0; i < 4; ++i) {
                    double acc_sum = 0.0;
                    for (int j = 0; j < spc; ++j)
                        acc_sum += ring[4 * j + i];
                    sum[i] = acc_sum;
                }
            }
            for (int i = 0; i < 4; ++i)
                acc[i] += sum[i] * inv_spc;
            count += 1.0;
        }
        /* what the loops applied over this step, for the output sample */
        c->out_sense_re += c->sense_out_re * h;
        c->out_sense_im += c->sense_out_im * h;
        c->out_vac += c->vac * h;
        c->out_wd += wd * h;
        c->out_t += h;
        while (mi < nmarks && k + 1 == marks[mi]) {
            s->x0 = xs[0], s->x1 = xs[1], s->x2 = xs[2], s->x3 = xs[3];
            s->acc0 = acc[0], s->acc1 = acc[1], s->acc2 = acc[2], s->acc3 = acc[3];
            s->count = count;
            s->mingap = mingap;
            close_row(s, c, rows + mi, 1.0);
            acc[0] = acc[1] = acc[2] = acc[3] = 0.0;
            count = 0.0;
            mingap = INFINITY;
            ++mi;
        }
        if (loops) {
            /* the control interval: envelopes a = 2 <A (cos - i sin)>, b likewise; whole drive
             * cycles, so the carrier cancels */
            c->acc_ar += 2.0 * xs[0] * c1 * h;
            c->acc_ai -= 2.0 * xs[0] * s1 * h;
            c->acc_br += 2.0 * xs[2] * c1 * h;
            c->acc_bi -= 2.0 * xs[2] * s1 * h;
            c->acc_t += h;
            c->tick_pos += 1.0;
            if (c->tick_pos >= c->tick_steps) {
                c->tick_pos = 0.0;
                rg_ctrl_update(c, t + h, NULL);
                rg_ctrl_apply(c, el, ne);
                forced_blocks(c, x_->mats_in, mats);
                if (rg_ctrl_drive_active(c)) {
                    wd = c->wd;
                    dphi_half = 0.5 * wd * h;
                    cr = cos(dphi_half);
                    sr = sin(dphi_half);
                }
                /* the next step starts with the new voltages */
                rg_weights(el, ne, c0, s0, p->physical, w0);
            }
        }
        if (x_->raw != NULL && x_->raw_n < x_->raw_cap) {
            double *r = x_->raw + 5 * x_->raw_n++;
            r[0] = t + h;
            r[1] = xs[0];
            r[2] = xs[1];
            r[3] = xs[2];
            r[4] = xs[3];
        }
        if (margin < 0.0) {
            s->stop = RG_STOP_pull_in;
            ++k;
            break;
        }
    }
    rg_rng_put(rng, &s->rng0);
    memcpy(ring + 4 * spc, sum, sizeof sum);
    s->x0 = xs[0], s->x1 = xs[1], s->x2 = xs[2], s->x3 = xs[3];
    s->acc0 = acc[0], s->acc1 = acc[1], s->acc2 = acc[2], s->acc3 = acc[3];
    s->count = count;
    s->t = t_start + (double)k * h;
    s->omega = omega_start + omega_dot * (s->t - t_start);
    s->d1 += d_dot[0] * (s->t - t_start);
    s->d2 += d_dot[1] * (s->t - t_start);
    s->phase = phase;
    s->ringpos = (double)pos;
    s->mingap = mingap;
    if (s->stop != RG_STOP_running)
        s->t_stop = s->t;
    return k;
}

#define MARK_CHUNK 64

/* one ring from its time to t_end (see rg_carrier_advance) */
static int advance_ring(rg_carrier *s, rg_ctrl *c, chunk_ctx *x_, const double *table, const rg_input *in,
                        double t_end, const rg_marks *mk, rg_row *rows)
{
    const rg_params *p = x_->p;
    const double h = s->h;
    ptrdiff_t j = 0; /* next sample to fill */
    if (s->stop == RG_STOP_running && t_end > s->t) {
        /* the segments end at every breakpoint after the ring's time, and at t_end */
        ptrdiff_t b = 0;
        while (b < in->n && in->t[b] <= s->t)
            ++b;
        for (;;) {
            double seg_end, w[3], f[3] = {0.0, 0.0, 0.0};
            if (b < in->n && in->t[b] < t_end) {
                seg_end = in->t[b];
                memcpy(w, in->w + 3 * b, sizeof w);
                if (in->f != NULL)
                    memcpy(f, in->f + 3 * b, sizeof f);
                ++b;
            } else {
                ptrdiff_t hint = b > 0 ? b - 1 : 0;
                seg_end = t_end;
                rg_input_at(in, t_end, &hint, w);
                rg_force_at(in, t_end, hint, f);
                b = in->n;
            }
            const double omega_end = rg_axis_rate(p, w);
            double d_end[2];
            rg_translation(p, f, d_end);
            const double t0 = s->t, dt = seg_end - t0;
            if (dt > 0.0) {
                const double omega_dot = (omega_end - s->omega) / dt;
                const double d_dot[2] = {(d_end[0] - s->d1) / dt, (d_end[1] - s->d2) / dt};
                const ptrdiff_t total = (ptrdiff_t)floor(dt / h + 1e-9);
                if (total == 0) {
                    /* no step fits before the segment's end: the rate there is taken now (at most one
                     * step early), not spread over the next segment as a ramp */
                    s->omega = omega_end;
                    s->d1 = d_end[0];
                    s->d2 = d_end[1];
                }
                /* samples due in this segment, as step counts from its start */
                ptrdiff_t last = j;
                while (last < mk->n && mk->t[last] <= seg_end)
                    ++last;
                while (j < last && (ptrdiff_t)floor((mk->t[j] - t0) / h + 1e-9) <= 0)
                    close_row(s, c, rows + j++, 1.0); /* a sample due before the next step */
                ptrdiff_t done_total = 0;
                while (done_total < total && s->stop == RG_STOP_running) {
                    ptrdiff_t chunk = total - done_total < (1 << 16) ? total - done_total : (1 << 16);
                    const double drift = fabs(omega_dot) * h * (double)chunk;
                    if (drift > RG_CHUNK_RATE_CHANGE) {
                        chunk = (ptrdiff_t)((double)chunk * RG_CHUNK_RATE_CHANGE / drift);
                        if (chunk < 1)
                            chunk = 1;
                    }
                    ptrdiff_t rel[MARK_CHUNK], k = j;
                    while (k < last && k - j < MARK_CHUNK) {
                        const ptrdiff_t m = (ptrdiff_t)floor((mk->t[k] - t0) / h + 1e-9) - done_total;
                        if (m > chunk)
                            break;
                        rel[k - j] = m;
                        ++k;
                    }
                    if (k - j == MARK_CHUNK && k < last) {
                        /* more samples in the chunk than one pass takes: end the chunk at the last */
                        chunk = rel[MARK_CHUNK - 1];
                    }
                    const double mid = s->omega + 0.5 * omega_dot * (double)chunk * h;
                    if (interpolate(s, table, mid, x_->mats_in) != 0)
                        return RG_ERR_PROPAGATOR;
                    const ptrdiff_t done = steps(s, c, x_, chunk, omega_dot, d_dot, rel, k - j, rows + j);
                    /* rows reached in the chunk were closed by steps(); a sample at the stopping step
                     * lies after the stop */
                    ptrdiff_t reached = 0;
                    while (reached < k - j && rel[reached] <= done)
                        ++reached;
                    if (s->stop != RG_STOP_running) {
                        for (ptrdiff_t r = 0; r < reached; ++r)
                            rows[j + r].before_stop = rel[r] < done ? 1.0 : 0.0;
                    }
                    j += reached;
                    done_total += done;
                    if (s->stop != RG_STOP_running)
                        break;
                }
            }
            if (s->stop != RG_STOP_running || b >= in->n || seg_end >= t_end)
                break;
        }
    } else if (s->stop != RG_STOP_running && t_end > s->t) {
        s->t = t_end; /* a stopped ring's clock goes on (a restart is placed at the right time) */
    }
    /* samples not reached (the ring stopped): closed at the state where it stopped */
    while (j < mk->n)
        close_row(s, c, rows + j++, s->stop == RG_STOP_running ? 1.0 : 0.0);
    return 0;
}

/* one call's arguments, shared by the threads, and its first failure */
typedef struct {
    ptrdiff_t n, ne, spc, nkey_max, raw_cap;
    const double *params, *electrodes, *mats;
    double *state, *boxcar, *ctrl, *rows, *raw, *raw_n;
    const rg_input *input;
    double t_end;
    const rg_marks *marks;
    int shared;             /* more than one thread: the lock below holds */
    pthread_mutex_t lock;   /* guards what follows */
    ptrdiff_t failed;       /* the lowest ring that failed (n: none) */
    int status;             /* and why */
} carrier_call;

static int ring_ok(const carrier_call *a, ptrdiff_t i)
{
    rg_carrier s;
    rg_ctrl c;
    rg_load((double *)&s, a->state, RG_NCARRIER, (size_t)a->n, (size_t)i);
    rg_load((double *)&c, a->ctrl, RG_NCTRL, (size_t)a->n, (size_t)i);
    return rg_ctrl_ok(&c, 1) && s.ringpos >= 0.0 && s.ringpos < (double)a->spc && s.h > 0.0 &&
           s.nkey <= (double)a->nkey_max;
}

/* the rings [i0, i1) of the call (an rg_pool_work); a share stops at its first failing ring */
static void advance_rings(void *arg, ptrdiff_t i0, ptrdiff_t i1)
{
    carrier_call *a = arg;
    const ptrdiff_t n = a->n, ne = a->ne, spc = a->spc;
    for (ptrdiff_t i = i0; i < i1; ++i) {
        rg_params p;
        rg_carrier s;
        rg_ctrl c;
        rg_load((double *)&p, a->params, RG_NPARAM, (size_t)n, (size_t)i);
        rg_load((double *)&s, a->state, RG_NCARRIER, (size_t)n, (size_t)i);
        rg_load((double *)&c, a->ctrl, RG_NCTRL, (size_t)n, (size_t)i);
        chunk_ctx x_ = {.p = &p, .el_in = (const rg_electrode *)a->electrodes + i * ne, .ne = (int)ne,
                        .boxcar = a->boxcar + i * (spc + 1) * 4, .spc = (int)spc,
                        .raw = a->raw != NULL ? a->raw + i * a->raw_cap * 5 : NULL, .raw_cap = a->raw_cap,
                        .raw_n = 0, .moving = rg_translates(&p, a->input->f, a->input->n, s.d1, s.d2)};
        const int status = advance_ring(&s, &c, &x_, a->mats + i * a->nkey_max * RG_MATS_LEN, a->input, a->t_end,
                                        a->marks, (rg_row *)a->rows + i * a->marks->n);
        if (a->raw_n != NULL)
            a->raw_n[i] = (double)x_.raw_n;
        rg_store((const double *)&s, a->state, RG_NCARRIER, (size_t)n, (size_t)i);
        rg_store((const double *)&c, a->ctrl, RG_NCTRL, (size_t)n, (size_t)i);
        if (status != 0) {
            if (a->shared)
                pthread_mutex_lock(&a->lock);
            if (i < a->failed) {
                a->failed = i;
                a->status = status;
            }
            if (a->shared)
                pthread_mutex_unlock(&a->lock);
            return;
        }
    }
}

int rg_carrier_advance(ptrdiff_t n, const double *params, const double *electrodes, ptrdiff_t ne,
                       double *state, double *boxcar, ptrdiff_t spc, double *ctrl, const double *mats,
                       ptrdiff_t nkey_max, rg_input input, double t_end, rg_marks marks, double *rows,
                       double *raw, ptrdiff_t raw_cap, double *raw_n, int threads)
{
    if (ne > RG_MAX_ELECTRODES || spc < 2)
        return RG_ERR_STATE;
    if (!rg_input_ordered(&input))
        return RG_ERR_INPUT;
    carrier_call call = {.n = n, .ne = ne, .spc = spc, .nkey_max = nkey_max, .raw_cap = raw_cap, .params = params,
                         .electrodes = electrodes, .mats = mats, .state = state, .boxcar = boxcar, .ctrl = ctrl,
                         .rows = rows, .raw = raw, .raw_n = raw_n, .input = &input, .t_end = t_end,
                         .marks = &marks, .failed = n, .status = 0};
    /* every ring checked before any moves: a refused call changes nothing */
    for (ptrdiff_t i = 0; i < n; ++i)
        if (!ring_ok(&call, i))
            return RG_ERR_STATE;
    call.shared = threads > 1 && n > 1 && pthread_mutex_init(&call.lock, NULL) == 0;
    /* the rings are independent: each thread steps a contiguous share, each ring exactly as alone */
    rg_pool_run(advance_rings, &call, n, call.shared ? threads : 1);
    if (call.shared)
        pthread_mutex_destroy(&call.lock);
    return call.status;
}
