/*
 * rg_envelope_driver.c -- one envelope call (rg_envelope_advance, rg_steppers.h): each ring from its
 * time to t_end in steps of rg_env_step (rg_envelope.c), the rings shared among the thread pool.
 *
 * The steps: at most STEP_PHASE_MAX over the fastest rate of the envelope, ending at every control
 * update, and halved (up to MAX_REFINEMENTS times) where the input departs from linear across a step
 * by more than RATE_CURVATURE (RK4 sees the input at a step's ends and middle).
 */
#include <math.h>
#include <string.h>

#include "rg_controller.h"
#include "rg_envelope.h"
#include "rg_model.h"
#include "rg_pool.h"
#include "rg_rng.h"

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

#define TRANSLATION_CURVATURE_M 1e-12 /* a step is halved while the translation departs more from linear [m] */

/* the body rate about the ring's axis at t */
static inline double axis_rate(const rg_params *p, const rg_input *in, double t, ptrdiff_t *hint)
{
    double w[3];
    rg_input_at(in, t, hint, w);
    return rg_axis_rate(p, w);
}

/* the rate about the ring's axis and the ring's translation (zeros if it cannot move) at t */
static inline void axis_input(const rg_env_ring *r, const rg_input *in, double t, ptrdiff_t *hint, double *omega,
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
static int refined_step(rg_env_ring *r, const rg_input *in, double ta, double tb, ptrdiff_t *hint)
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
        const int stop = rg_env_step(r, a, b - a, ra, rm, rb, da, dm, db);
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
static void fill_unreached(rg_env_ring *r, double before_stop)
{
    rg_envelope *st = r->st;
    while (r->mi < r->mk->n) {
        rg_row *row = r->rows + r->mi++;
        row->a_re = row->a_im = row->b_re = row->b_im = 0.0;
        row->span = 0.0;
        row->min_gap = INFINITY;
        rg_env_finish_row(r, row, &st->ar, st->phase, before_stop);
    }
}

static int advance_ring(rg_env_ring *r, const rg_input *in, double t_end)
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
    rg_env_nodes(r->cs, r->K);
    rg_env_weights(r->el, r->ne, r->cs, r->K, p->physical, r->wtab);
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
        rg_env_rhs(&st->ar, r->wd, axis_rate(p, in, t0, &hint), 0.0, p, r->el, r->ne, r->cs, r->K, r->wtab, r->s0,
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
    double ku = 1.0, kt = 0.0, last_merged = t0, prev = t0, pending = t0, pending_k = -1.0;
    int have_pending = 0, stop = RG_STOP_running;
    ptrdiff_t after = 0;   /* the first input breakpoint after prev (for the spans) */
    const int compose = r->loops && st->fast >= 2.0 && nuni == 1.0;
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
        double e, e_k = -1.0;
        if (tt < tu) {
            e = tt;
            e_k = tt == t_end ? -1.0 : kt;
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
            if (compose && pending_k >= 0.0 && st->span_wait > 0.0) {
                st->span_wait -= 1.0;   /* a refused span's wait (rg_compose.c): this interval alone */
            } else if (compose && pending_k >= 0.0) {
                /* whole control intervals from prev as one step: those ending before the next sample,
                 * the next input breakpoint and the call's end */
                double ends[RG_COMPOSE_MAX_INTERVALS], om[RG_COMPOSE_MAX_INTERVALS + 1];
                double dt[2 * RG_COMPOSE_MAX_INTERVALS + 2];
                while (after < in->n && in->t[after] <= prev)
                    ++after;
                axis_input(r, in, prev, &hint, om, dt);
                ptrdiff_t b = after;
                int nmax = 0;
                double ea = prev;
                while (nmax < RG_COMPOSE_MAX_INTERVALS && pending_k + nmax < nticks) {
                    const double ej = t_next0 + tick * (pending_k + nmax);
                    if (!(ej + tol < t_end) || (r->mi < r->mk->n && !(ej + 1e-6 * tick < r->mk->t[r->mi])))
                        break;
                    /* no jump in the interval, and the input as near linear across it as refined_step asks */
                    int inside = 0, jump = 0;
                    for (; b < in->n && in->t[b] <= ej; ++b) {
                        inside = 1;
                        jump |= b > 0 && in->t[b] == in->t[b - 1];
                    }
                    if (jump)
                        break;
                    double oj;
                    axis_input(r, in, ej, &hint, &oj, dt + 2 * (nmax + 1));
                    if (inside && fabs(axis_rate(p, in, 0.5 * (ea + ej), &hint) - 0.5 * (om[nmax] + oj)) > RATE_CURVATURE)
                        break;
                    ends[nmax++] = ej;
                    om[nmax] = oj;
                    ea = ej;
                }
                int taken = 0;
                if (nmax >= 2)
                    stop = rg_compose_span(r, ends, om, r->moving ? dt : NULL, nmax, &taken);
                if (taken > 0) {
                    prev = ends[taken - 1];
                    last_merged = prev;
                    kt = pending_k + taken;
                    have_pending = 0;
                    if (stop != RG_STOP_running)
                        break;
                    continue;
                }
            }
            stop = refined_step(r, in, prev, pending, &hint);
            if (stop != RG_STOP_running)
                break;
            prev = pending;
        }
        pending = e;
        pending_k = e_k;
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

/* one call's arguments, shared by the threads */
typedef struct {
    ptrdiff_t n, ne;
    const double *params, *electrodes;
    double *state, *ctrl, *cache, *rows, *counts;
    const rg_input *input;
    double t_end;
    const rg_marks *marks;
} env_call;

static int ring_ok(const env_call *a, ptrdiff_t i)
{
    rg_envelope st;
    rg_ctrl c;
    rg_load((double *)&st, a->state, RG_NENVELOPE, (size_t)a->n, (size_t)i);
    rg_load((double *)&c, a->ctrl, RG_NCTRL, (size_t)a->n, (size_t)i);
    return rg_ctrl_ok(&c, 0) && (st.nodes == 0.0 || (st.nodes >= RG_ENV_NODES_DEFAULT && st.nodes <= RG_ENV_NODES_MAX));
}

/* the rings [i0, i1) of the call (an rg_pool_work) */
static void advance_rings(void *arg, ptrdiff_t i0, ptrdiff_t i1)
{
    const env_call *a = arg;
    const ptrdiff_t n = a->n, ne = a->ne;
    for (ptrdiff_t i = i0; i < i1; ++i) {
        rg_params p;
        rg_envelope st;
        rg_ctrl c;
        rg_load((double *)&p, a->params, RG_NPARAM, (size_t)n, (size_t)i);
        rg_load((double *)&st, a->state, RG_NENVELOPE, (size_t)n, (size_t)i);
        rg_load((double *)&c, a->ctrl, RG_NCTRL, (size_t)n, (size_t)i);
        rg_env_ring r;
        r.st = &st;
        r.c = &c;
        r.p = &p;
        r.ne = (int)ne;
        r.loops = rg_ctrl_active(&c);
        memcpy(r.el, a->electrodes + i * ne * RG_NELECTRODE, sizeof(rg_electrode) * (size_t)ne);
        rg_ctrl_apply(&c, r.el, r.ne);
        r.wd = c.wd;
        r.K = RG_ENV_NODES_DEFAULT;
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
        r.compose_hold = -1;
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

int rg_envelope_advance(ptrdiff_t n, const double *params, const double *electrodes, ptrdiff_t ne,
                        double *state, double *ctrl, double *cache, rg_input input, double t_end, rg_marks marks,
                        double *rows, double *counts, int threads)
{
    if (ne > RG_MAX_ELECTRODES)
        return RG_ERR_STATE;
    if (!rg_input_ordered(&input))
        return RG_ERR_INPUT;
    env_call call = {n, ne, params, electrodes, state, ctrl, cache, rows, counts, &input, t_end, &marks};
    /* every ring checked before any moves: a refused call changes nothing */
    for (ptrdiff_t i = 0; i < n; ++i)
        if (!ring_ok(&call, i))
            return RG_ERR_STATE;
    /* the rings are independent: each thread steps a contiguous share, each ring exactly as alone */
    rg_pool_run(advance_rings, &call, n, threads);
    return 0;
}
