/*
 * rg_compose.c -- envelope steps over several control intervals (docs/model.md section 8), for the
 * driver (rg_envelope_driver.c).
 *
 * On the fast path one control interval maps the ring's full state x -- the envelopes z, their
 * integrals since the last sample, the integrals of the loop outputs, the input rate and its slope, and
 * the controller's state fields -- to the next: x1 = Phi(x0) + G w, w the interval's 8 unit normals
 * (thermomechanical on z, readout on the controller's means). Phi is the one-interval fast step
 * itself: rg_affine_propagate, the step's integral and rg_ctrl_update on copies of the ring. So a new
 * mode's update and its fields come with it: its state fields are found as the fields of the controller
 * that Phi changes (the stepper's own accumulators, the noise streams and the status fields locked and
 * sat aside).
 *
 * J = dPhi/dx and G are taken by central differences once per affine linearisation (rg_affine.c). A
 * span of K intervals from x0 is then
 *
 *     x_K = x0 + S_K (Phi(x0) - x0) + C_K zeta,      S_K = sum_{j<K} J^j,
 *
 * the first-order expansion of the K-fold composition about x0 (Phi evaluated once at x0 per span), and
 * C_K the lower factor of the noise's covariance over the span, Q_K = sum_{j<K} J^j G G^T J^jT: the
 * exact discretisation of the linearised interval map driven by its per-interval noise (the discrete
 * counterpart of Van Loan's integral), so that the span's single Gaussian increment has the covariance
 * of the K intervals' noises as the fast path propagates them, including its cross-covariance with the
 * envelopes' integrals (the sample's mean). S_K and C_K are kept for a few K per linearisation.
 *
 * The input's rate enters as its line over the span plus its departures from it at each interval
 * (their response J^(K-1-j) B, B the input's columns of J); a translating ring's translation must be on
 * its line. A span is taken only where the one-interval fast path holds at its start, Phi keeps the
 * status there and in every difference, nothing saturates, the envelopes' noise-free drift over it is
 * small (SPAN_DRIFT) and its end lies near the anchor (SPAN_END_PART); otherwise the driver steps the
 * intervals one by one.
 */
#include <math.h>
#include <string.h>

#include "rg_controller.h"
#include "rg_envelope.h"
#include "rg_model.h"
#include "rg_rng.h"

/* the components of x before the controller's fields */
enum { X_Z = 0, X_ACC = 4, X_OUT = 8, X_OM = 12, X_OMD = 13, X_D = 14, X_DD = 16, X_CTRL = 18 };
#define NIN 6   /* the input's components: rate, its slope, the translation (2) and its slope (2) */

#define CTRL_INDEX(name) ((int)(offsetof(rg_ctrl, name) / sizeof(double)))

/* J is taken afresh once the envelopes have moved this far from where it was taken, over their
 * amplitude (the modes' Jacobians move with the state: force-to-rebalance's with b / a) */
#define RELINEARISE_STATE 1e-3

/* a span's drift -- the envelopes' change over it, noise aside -- at most this over their amplitude,
 * beyond their noise's spread over it: the one-interval map moves with its anchor (the drive
 * frequency's and the rate's offsets from the anchor's multiply the state in its slope) and with the
 * modes' own nonlinearity, which J, taken at one point, does not follow; the error that brings is of
 * the order of the drift times that change of J, so a span is taken where the state moves little
 * across it (settled loops; a transient goes interval by interval) */
#define SPAN_DRIFT 1e-5

/* a span starts from a new anchor unless the state lies within this part of its anchor's region (so
 * that its end, the noise's spread on, rarely leaves it) */
#define SPAN_ANCHOR_PART 0.5

/* a span's end may lie up to this many times the anchor's region from it (noise moves it there: the
 * affine model's error, quadratic in the distance, is then 4 times that at the region's edge, of order
 * 1e-8 of the amplitude) */
#define SPAN_END_PART 2.0

/* after a refused span the intervals go one by one for SPAN_BACKOFF_FIRST of them, and for twice as many after
 * each further refusal in a row, up to SPAN_BACKOFF_MAX: where spans keep failing (a noisy ring that leaves
 * its anchor's region every few intervals) the attempts, each a linearisation and a composition that is then
 * thrown away, stay a small share of the work (one ring of config/presets/consumer.yaml at 10 Hz ran 16x
 * slower than one interval a step without it) */
#define SPAN_BACKOFF_FIRST 8.0
#define SPAN_BACKOFF_MAX 1024.0

/* a span starts from a new anchor once the rate or the drive frequency is this far from the anchor's
 * [rad/s]: their offsets from the anchor's multiply the state in the one-interval map's slope (Coriolis,
 * the drive frame's rotation), so J, taken near an anchor, holds within h k_c 4e-2 and h 4e-2 of it */
#define SPAN_RATE_OFFSET 2e-2
#define SPAN_FREQUENCY_OFFSET 2e-2

/* a span's noise covariance pivot below this (relative to its diagonal) is taken as no noise there */
#define PIVOT_FLOOR 1e-12

/* the central-difference step of the translation [m] (as the fast path's B_d) */
#define TRANSLATION_STEP_M 1e-10

/* a translating ring's translation within this of its line over a span [m] (else the intervals one by one) */
#define TRANSLATION_LINE_M 1e-16

/* the controller fields that are not its state: the stepper's accumulators, schedule and noise, the
 * status (locked, sat: a span is taken only where they do not change) and the mode's constants (these
 * are found by Phi leaving them unchanged) */
static int excluded(int f)
{
    static const int ex[] = {
        CTRL_INDEX(drive_mode), CTRL_INDEX(sense_mode), CTRL_INDEX(tick_s), CTRL_INDEX(tick_steps),
        CTRL_INDEX(tick_pos), CTRL_INDEX(t_next), CTRL_INDEX(acc_ar), CTRL_INDEX(acc_ai), CTRL_INDEX(acc_br),
        CTRL_INDEX(acc_bi), CTRL_INDEX(acc_t), CTRL_INDEX(locked), CTRL_INDEX(sat), CTRL_INDEX(out_sense_re),
        CTRL_INDEX(out_sense_im), CTRL_INDEX(out_vac), CTRL_INDEX(out_wd), CTRL_INDEX(out_t),
        CTRL_INDEX(noise_sd), CTRL_INDEX(rng0), CTRL_INDEX(rng1), CTRL_INDEX(rng2), CTRL_INDEX(rng3),
    };
    for (size_t i = 0; i < sizeof ex / sizeof ex[0]; ++i)
        if (ex[i] == f)
            return 1;
    return 0;
}

static void load_x(const rg_envcomp *cp, int n, const rg_envelope *st, const rg_ctrl *c, const double *inp, double *x)
{
    const double *cv = (const double *)c;
    memcpy(x + X_Z, &st->ar, 4 * sizeof(double));
    memcpy(x + X_ACC, &st->acc0, 4 * sizeof(double));
    memcpy(x + X_OUT, &c->out_sense_re, 4 * sizeof(double));
    memcpy(x + X_OM, inp, NIN * sizeof(double));
    for (int i = X_CTRL; i < n; ++i)
        x[i] = cv[(int)cp->field[i]];
}

static void store_x(const rg_envcomp *cp, int n, const double *x, rg_envelope *st, rg_ctrl *c)
{
    double *cv = (double *)c;
    memcpy(&st->ar, x + X_Z, 4 * sizeof(double));
    memcpy(&st->acc0, x + X_ACC, 4 * sizeof(double));
    memcpy(&c->out_sense_re, x + X_OUT, 4 * sizeof(double));
    for (int i = X_CTRL; i < n; ++i)
        cv[(int)cp->field[i]] = x[i];
}

/* a composed control past its limit where it was not already: the composition is linear and does not clamp
 * as the loops' update does (rg_controller.c), so such a span is refused and its intervals clamp one by one */
static inline int past_limit(double end, double start, double limit)
{
    return end > limit && end > start;
}

/* the amplitude of control phasor j (0: the drive's, 1: the forcer's) of rg_ctrl_controls [V] */
static double phasor_amplitude(const rg_ctrl *c, const rg_ctrl_linear *lc, int j)
{
    const double *cv = (const double *)c;
    const int re = lc->field[2 * j], im = lc->field[2 * j + 1];
    return hypot(re >= 0 ? cv[re] : 0.0, im >= 0 ? cv[im] : 0.0);
}

/* the controller's status: a span must not change it */
static inline double status_of(const rg_ctrl *c)
{
    return 8.0 * c->locked + c->sat;
}

/* Phi: one control interval h of the fast path from x (the first n components of the layout; the
 * ring's other fields as they are), with the noises w (8, scaled; NULL: none) -> xo; the controller
 * after the update to *cout (NULL: not wanted); returns its status */
static double phi(rg_env_ring *r, const rg_envcomp *cp, int n, const double *x, const double *w, double h,
                  double *xo, rg_ctrl *cout)
{
    rg_envelope st = *r->st;
    rg_ctrl c = *r->c;
    store_x(cp, n, x, &st, &c);
    rg_envelope *st_keep = r->st;
    rg_ctrl *c_keep = r->c;
    const double wd_keep = r->wd;
    r->st = &st;
    r->c = &c;
    r->wd = c.wd;
    const double om = x[X_OM], omd = x[X_OMD];
    const double d_keep[4] = {r->d0[0], r->d0[1], r->d1[0], r->d1[1]};
    r->d0[0] = x[X_D], r->d0[1] = x[X_D + 1];
    r->d1[0] = x[X_D] + h * x[X_DD], r->d1[1] = x[X_D + 1] + h * x[X_DD + 1];
    double y1[6], g0[4], g1[4], dk[4], si[4];
    rg_affine_propagate(r, h, om, omd, y1, g0, g1);
    if (w != NULL)
        for (int i = 0; i < 4; ++i)
            y1[i] += w[i];
    rg_affine_slope_change(r, &st.ar, y1, g1, h, dk);
    const double applied[4] = {c.sense_out_re, c.sense_out_im, c.vac, c.wd};
    double *acc = &st.acc0, *out = &c.out_sense_re;
    for (int i = 0; i < 4; ++i) {
        si[i] = 0.5 * h * ((&st.ar)[i] + y1[i]) + h * h / 12.0 * dk[i];
        acc[i] += si[i];
        out[i] += applied[i] * h;
    }
    memcpy(&st.ar, y1, 4 * sizeof(double));
    /* the readout noise on the interval's means: added to their integrals */
    c.acc_ar = si[0] + (w != NULL ? w[4] * h : 0.0);
    c.acc_ai = si[1] + (w != NULL ? w[5] * h : 0.0);
    c.acc_br = si[2] + (w != NULL ? w[6] * h : 0.0);
    c.acc_bi = si[3] + (w != NULL ? w[7] * h : 0.0);
    c.acc_t = h;
    c.noise_sd = 0.0;
    rg_ctrl_update(&c, st.t + h, NULL);
    const double next[NIN] = {om + omd * h, omd, r->d1[0], r->d1[1], x[X_DD], x[X_DD + 1]};
    load_x(cp, n, &st, &c, next, xo);
    r->d0[0] = d_keep[0], r->d0[1] = d_keep[1], r->d1[0] = d_keep[2], r->d1[1] = d_keep[3];
    r->st = st_keep;
    r->c = c_keep;
    r->wd = wd_keep;
    if (cout != NULL)
        *cout = c;
    return status_of(&c);
}

/* the central-difference step of component i at x [its unit]: 1e-4 of the envelopes' amplitude for
 * them, 1e-6 of the value (plus a unit's 1e-6) for the rest, whose Phi is affine but for the modes'
 * smooth nonlinearities */
static double diff_step(int i, const double *x, double amp, double h)
{
    if (i < X_ACC)
        return 1e-4 * amp;
    if (i < X_OUT)
        return 1e-6 * (fabs(x[i]) + amp * h);
    if (i == X_OM || i == X_OMD)
        return 1e-3;
    if (i == X_D || i == X_D + 1)
        return TRANSLATION_STEP_M;
    if (i == X_DD || i == X_DD + 1)
        return TRANSLATION_STEP_M / h;
    return 1e-6 * (fabs(x[i]) + 1.0);
}

static void fill_key(const rg_env_ring *r, double th_sd, double rd_sd, double *key)
{
    const rg_envlin *lin = r->lin;
    key[0] = lin->T, key[1] = lin->K, key[2] = lin->wdL, key[3] = lin->omL;
    key[4] = lin->zL[0], key[5] = lin->zL[1], key[6] = lin->zL[2], key[7] = lin->zL[3];
    key[8] = lin->uL[0], key[9] = lin->uL[1], key[10] = lin->uL[2], key[11] = lin->uL[3];
    key[12] = lin->movL, key[13] = th_sd, key[14] = rd_sd;
}

/* J and G at the present state (inp the input, NIN), and the controller's state fields; 0 if no span
 * may be composed at this linearisation */
static int linearise_map(rg_env_ring *r, rg_envcomp *cp, double h, const double *inp, double th_sd, double rd_sd)
{
    enum { NX = RG_COMPOSE_NX };
    cp->valid = -1.0;
    fill_key(r, th_sd, rd_sd, cp->key);
    memcpy(cp->zJ, &r->st->ar, sizeof cp->zJ);   /* (a failed linearisation too: tried again once the state moved) */
    for (int s = 0; s < RG_COMPOSE_SLOTS; ++s)
        cp->slot_k[s] = 0.0;
    const double status0 = status_of(r->c);
    if (r->c->sat != 0.0)
        return 0;
    const double amp = fmax(fmax(fabs(r->st->ar), fabs(r->st->ai)), fmax(fabs(r->st->br), fabs(r->st->bi)));
    double x[NX], xp[NX], xm[NX];
    /* the controller's state: the fields Phi changes, at the state or as the envelopes move */
    int n = X_CTRL;
    load_x(cp, n, r->st, r->c, inp, x);
    rg_ctrl cb, cq;
    if (phi(r, cp, n, x, NULL, h, xp, &cb) != status0)
        return 0;
    const double *cin = (const double *)r->c, *cbv = (const double *)&cb, *cqv = (const double *)&cq;
    int moved[RG_NCTRL];
    for (int f = 0; f < RG_NCTRL; ++f)
        moved[f] = cbv[f] != cin[f];
    for (int k = 0; k < 4; ++k) {
        for (int sgn = -1; sgn <= 1; sgn += 2) {
            memcpy(xm, x, sizeof x);
            xm[k] += sgn * diff_step(k, x, amp, h);
            if (phi(r, cp, n, xm, NULL, h, xp, &cq) != status0)
                return 0;
            for (int f = 0; f < RG_NCTRL; ++f)
                moved[f] |= cqv[f] != cbv[f];
        }
    }
    for (int f = 0; f < RG_NCTRL; ++f) {
        if (moved[f] && !excluded(f)) {
            if (n >= NX)
                return 0;
            cp->field[n++] = (double)f;
        }
    }
    cp->n = (double)n;
    load_x(cp, n, r->st, r->c, inp, x);
    for (int i = 0; i < n; ++i) {
        if (i >= X_ACC && i < X_OM) {
            /* the integrals do not feed back: their columns are the identity (differences would put the
             * round-off of the large components, the drive phase's integral, in their place) */
            for (int k = 0; k < n; ++k)
                cp->J[n * k + i] = k == i ? 1.0 : 0.0;
            continue;
        }
        const double d = diff_step(i, x, amp, h);
        double xi[NX];
        memcpy(xi, x, sizeof x);
        xi[i] = x[i] + d;
        if (phi(r, cp, n, xi, NULL, h, xp, NULL) != status0)
            return 0;
        xi[i] = x[i] - d;
        if (phi(r, cp, n, xi, NULL, h, xm, NULL) != status0)
            return 0;
        for (int k = 0; k < n; ++k)
            cp->J[n * k + i] = (xp[k] - xm[k]) / (2.0 * d);
    }
    /* the loop outputs' integrals gain the outputs held over the interval, exactly */
    static const int held[4] = {CTRL_INDEX(sense_out_re), CTRL_INDEX(sense_out_im), CTRL_INDEX(vac), CTRL_INDEX(wd)};
    for (int a = 0; a < 4; ++a) {
        double *row = cp->J + n * (X_OUT + a);
        for (int k = 0; k < n; ++k)
            row[k] = k == X_OUT + a ? 1.0 : 0.0;
        for (int k = X_CTRL; k < n; ++k)
            if ((int)cp->field[k] == held[a])
                row[k] = h;
    }
    for (int j = 0; j < RG_COMPOSE_NW; ++j) {
        const double sd = j < 4 ? th_sd : rd_sd;
        double w[RG_COMPOSE_NW] = {0.0};
        if (!(sd > 0.0)) {
            for (int k = 0; k < n; ++k)
                cp->G[RG_COMPOSE_NW * k + j] = 0.0;
            continue;
        }
        w[j] = sd;
        if (phi(r, cp, n, x, w, h, xp, NULL) != status0)
            return 0;
        w[j] = -sd;
        if (phi(r, cp, n, x, w, h, xm, NULL) != status0)
            return 0;
        for (int k = 0; k < n; ++k)
            cp->G[RG_COMPOSE_NW * k + j] = 0.5 * (xp[k] - xm[k]);
    }
    cp->valid = 1.0;
    return 1;
}

/* y += a x (n) */
static inline void axpy(int n, double a, const double *x, double *y)
{
    for (int i = 0; i < n; ++i)
        y[i] += a * x[i];
}

/* the lower factor of the positive semidefinite q (n x n), scaled to its diagonal first; a pivot at
 * most PIVOT_FLOOR of its diagonal is no noise in that direction (its column zero) */
static void factor_semidefinite(const double *q, int n, double *l)
{
    enum { NX = RG_COMPOSE_NX };
    double d[NX];
    memset(l, 0, sizeof(double) * (size_t)(n * n));
    for (int i = 0; i < n; ++i)
        d[i] = q[n * i + i] > 0.0 ? sqrt(q[n * i + i]) : 0.0;
    for (int j = 0; j < n; ++j) {
        if (!(d[j] > 0.0))
            continue;
        double s = 1.0;
        for (int k = 0; k < j; ++k)
            s -= l[n * j + k] * l[n * j + k];
        if (!(s > PIVOT_FLOOR))
            continue;
        const double ljj = sqrt(s);
        l[n * j + j] = ljj;
        for (int i = j + 1; i < n; ++i) {
            if (!(d[i] > 0.0))
                continue;
            double v = q[n * i + j] / (d[i] * d[j]);
            for (int k = 0; k < j; ++k)
                v -= l[n * i + k] * l[n * j + k];
            l[n * i + j] = v / ljj;
        }
    }
    /* back to the state's units */
    for (int i = 0; i < n; ++i)
        for (int j = 0; j <= i; ++j)
            l[n * i + j] *= d[i];
}

/* the slot holding S_K (and C_K if noisy) for span k, made if none does */
static int slot_for(rg_envcomp *cp, int k, int noisy)
{
    enum { NX = RG_COMPOSE_NX, NW = RG_COMPOSE_NW };
    const int n = (int)cp->n;
    cp->age += 1.0;
    int oldest = 0;
    for (int s = 0; s < RG_COMPOSE_SLOTS; ++s) {
        if (cp->slot_k[s] == (double)k) {
            cp->slot_age[s] = cp->age;
            return s;
        }
        if (cp->slot_age[s] < cp->slot_age[oldest])
            oldest = s;
    }
    double *S = cp->S[oldest], *C = cp->C[oldest], *D = cp->D[oldest];
    double P[NX * NX], next[NX * NX], Q[NX * NX], W[NX * NW], B[2 * NX];
    /* the input's columns of J, without the input's own rows: a departure of one interval's input */
    for (int a = 0; a < n; ++a) {
        const int own = a == X_OM || a == X_OMD;
        B[2 * a] = own ? 0.0 : cp->J[n * a + X_OM];
        B[2 * a + 1] = own ? 0.0 : cp->J[n * a + X_OMD];
    }
    memset(P, 0, sizeof(double) * (size_t)(n * n));
    for (int i = 0; i < n; ++i)
        P[n * i + i] = 1.0;
    memset(S, 0, sizeof(double) * (size_t)(n * n));
    memset(Q, 0, sizeof(double) * (size_t)(n * n));
    /* (S, D and C are kept by columns: the span's products then run down contiguous columns) */
    for (int j = 0; j < k; ++j) {
        for (int a = 0; a < n; ++a)
            for (int b = 0; b < n; ++b)
                S[n * b + a] += P[n * a + b];
        const int col = 2 * (k - 1 - j);
        for (int a = 0; a < n; ++a) {
            double s0 = 0.0, s1 = 0.0;
            for (int m = 0; m < n; ++m) {
                s0 += P[n * a + m] * B[2 * m];
                s1 += P[n * a + m] * B[2 * m + 1];
            }
            D[n * col + a] = s0;
            D[n * (col + 1) + a] = s1;
        }
        if (noisy) {
            for (int a = 0; a < n; ++a)
                for (int b = 0; b < NW; ++b) {
                    double sum = 0.0;
                    for (int m = 0; m < n; ++m)
                        sum += P[n * a + m] * cp->G[NW * m + b];
                    W[NW * a + b] = sum;
                }
            for (int a = 0; a < n; ++a)
                for (int b = 0; b <= a; ++b) {
                    double sum = 0.0;
                    for (int m = 0; m < NW; ++m)
                        sum += W[NW * a + m] * W[NW * b + m];
                    Q[n * a + b] += sum;
                    if (b != a)
                        Q[n * b + a] += sum;
                }
        }
        if (j + 1 < k) {
            for (int a = 0; a < n; ++a)
                for (int b = 0; b < n; ++b) {
                    double sum = 0.0;
                    for (int m = 0; m < n; ++m)
                        sum += cp->J[n * a + m] * P[n * m + b];
                    next[n * a + b] = sum;
                }
            memcpy(P, next, sizeof(double) * (size_t)(n * n));
        }
    }
    if (noisy) {
        factor_semidefinite(Q, n, next);
        for (int a = 0; a < n; ++a)
            for (int b = 0; b < n; ++b)
                C[n * b + a] = next[n * a + b];
    }
    cp->slot_k[oldest] = (double)k;
    cp->slot_age[oldest] = cp->age;
    return oldest;
}

/* a span from here was refused: none is tried again before the next sample, nor for the backoff's intervals */
static int refuse(rg_env_ring *r)
{
    rg_envelope *st = r->st;
    st->span_backoff = st->span_backoff > 0.0 ? fmin(2.0 * st->span_backoff, SPAN_BACKOFF_MAX) : SPAN_BACKOFF_FIRST;
    st->span_wait = st->span_backoff;
    r->compose_hold = r->mi;
    return RG_STOP_running;
}

int rg_compose_span(rg_env_ring *r, const double *ends, const double *om, const double *d, int nmax, int *taken)
{
    enum { NX = RG_COMPOSE_NX };
    rg_envelope *st = r->st;
    rg_ctrl *c = r->c;
    rg_envlin *lin = r->lin;
    rg_envcomp *cp = &lin->comp;
    *taken = 0;
    const double t0 = st->t, h = c->tick_s;
    int k = nmax < RG_COMPOSE_MAX_INTERVALS ? nmax : RG_COMPOSE_MAX_INTERVALS;
    if (k < 2 || st->fast < 2.0 || !r->loops || (r->moving && d == NULL) || c->acc_t != 0.0 || c->sat != 0.0 ||
        r->compose_hold == r->mi || !(fabs(ends[0] - t0 - h) <= 1e-9 * h))
        return RG_STOP_running;
    /* the translation: on its line over the span (a constant specific force, or a linear one) */
    double inp[NIN] = {0.0};
    if (r->moving) {
        const double span = ends[k - 1] - t0;
        for (int a = 0; a < 2; ++a) {
            inp[2 + a] = d[a];
            inp[4 + a] = (d[2 * k + a] - d[a]) / span;
            for (int j = 1; j < k; ++j)
                if (fabs(d[2 * j + a] - (d[a] + inp[4 + a] * (ends[j - 1] - t0))) > TRANSLATION_LINE_M)
                    return RG_STOP_running;
        }
        r->d0[0] = d[0], r->d0[1] = d[1];
        r->d1[0] = d[2], r->d1[1] = d[3];
        rg_shifts(r->el, r->ne, r->d0, r->sh0);
    }
    /* the span takes a new anchor rather than outliving this one (a span refused after this keeps the new
     * anchor: the intervals then go one by one from it, which differs from never having tried only at the
     * fast path's own error level) */
    if (lin->valid > 0.0 &&
        (lin->since + k > RG_ANCHOR_MAX_INTERVALS || !rg_affine_near_anchor(r, h, SPAN_ANCHOR_PART) ||
         fabs(om[0] - lin->omN) > SPAN_RATE_OFFSET || fabs(r->wd - lin->wdN) > SPAN_FREQUENCY_OFFSET))
        lin->anchored = 0.0;
    /* the input: its line through the span's ends, and its departures from it at the interval ends */
    const double om0 = om[0], omd = (om[k] - om[0]) / (ends[k - 1] - t0);
    inp[0] = om0;
    inp[1] = omd;
    double dev[RG_COMPOSE_MAX_INTERVALS + 1];
    int departs = 0;
    dev[0] = dev[k] = 0.0;
    for (int j = 1; j < k; ++j) {
        dev[j] = om[j] - (om0 + omd * (ends[j - 1] - t0));
        departs |= dev[j] != 0.0;
    }
    if (!rg_affine_ready(r, h, om0, omd))
        return RG_STOP_running;
    const double decay = r->p->decay;
    const double th_sd = st->noise > 0.0 ? st->noise * sqrt(decay > 0.0 ? -expm1(-2.0 * decay * h) / (2.0 * decay) : h)
                                         : 0.0;
    const double rd_sd = c->noise_sd > 0.0 ? c->noise_sd : 0.0;
    const int noisy = th_sd > 0.0 || rd_sd > 0.0;
    double key[15];
    fill_key(r, th_sd, rd_sd, key);
    const double *z = &st->ar;
    const double moved = fmax(fmax(fabs(z[0] - cp->zJ[0]), fabs(z[1] - cp->zJ[1])),
                              fmax(fabs(z[2] - cp->zJ[2]), fabs(z[3] - cp->zJ[3])));
    if (cp->valid == 0.0 || memcmp(key, cp->key, sizeof key) != 0 || moved > RELINEARISE_STATE * lin->ampN) {
        if (!linearise_map(r, cp, h, inp, th_sd, rd_sd))
            return refuse(r);
    }
    if (cp->valid < 0.0)
        return refuse(r);
    const int n = (int)cp->n;
    double x0[NX], x1[NX], dx[NX], xk[NX];
    load_x(cp, n, st, c, inp, x0);
    const double status0 = status_of(c);
    if (phi(r, cp, n, x0, NULL, h, x1, NULL) != status0)
        return refuse(r);
    for (int i = 0; i < n; ++i)
        dx[i] = x1[i] - x0[i];
    const double drift = k * fmax(fmax(fabs(dx[0]), fabs(dx[1])), fmax(fabs(dx[2]), fabs(dx[3])));
    if (drift > SPAN_DRIFT * lin->ampN + 4.0 * sqrt((double)k) * (th_sd + rd_sd))
        return refuse(r);
    const int s = slot_for(cp, k, noisy);
    const double *S = cp->S[s], *C = cp->C[s], *D = cp->D[s];
    uint64_t rng_keep[4];
    memcpy(rng_keep, r->rng, sizeof rng_keep);
    memcpy(xk, x0, sizeof(double) * (size_t)n);
    for (int m = 0; m < n; ++m) {
        if (m >= X_ACC && m < X_OM)
            xk[m] += k * dx[m];   /* an integral's column of S: k times its own (J's is the identity) */
        else if (dx[m] != 0.0)
            axpy(n, dx[m], S + n * m, xk);
    }
    if (departs) {
        /* interval j's input is the line's plus (dev_j, (dev_{j+1} - dev_j) / h) */
        for (int j = 0; j < k; ++j) {
            axpy(n, dev[j], D + n * (2 * j), xk);
            axpy(n, (dev[j + 1] - dev[j]) / h, D + n * (2 * j + 1), xk);
        }
    }
    if (noisy) {
        for (int j = 0; j < n; ++j)
            if (C[n * j + j] != 0.0)
                axpy(n - j, rg_normal(r->rng), C + n * j + j, xk + j);
    }
    /* the span's end: in the anchor's region, or the intervals one by one */
    const double wd_keep = r->wd;
    rg_ctrl_linear lc;
    rg_ctrl_controls(c, &lc);
    const double drive0 = phasor_amplitude(c, &lc, 0), forcer0 = phasor_amplitude(c, &lc, 1);
    store_x(cp, n, xk, st, c);
    const int past = past_limit(phasor_amplitude(c, &lc, 0), drive0, lc.limit[0]) ||
                     past_limit(phasor_amplitude(c, &lc, 1), forcer0, lc.limit[1]);
    r->wd = c->wd;
    if (r->moving) {
        r->d0[0] = r->d1[0] = d[2 * k];
        r->d0[1] = r->d1[1] = d[2 * k + 1];
        rg_shifts(r->el, r->ne, r->d1, r->sh1);
    }
    double g, m;
    rg_env_gaps(&st->ar, r->el, r->ne, r->s1, &g, &m);
    if (past || !rg_affine_near_anchor(r, h, SPAN_END_PART) || !isfinite(xk[0] + xk[1] + xk[2] + xk[3])) {
        store_x(cp, n, x0, st, c);   /* (x0 holds all that store_x wrote) */
        r->wd = wd_keep;
        memcpy(r->rng, rng_keep, sizeof rng_keep);
        return refuse(r);
    }
    const double t1 = ends[k - 1];
    st->span += t1 - t0;
    c->out_t += t1 - t0;
    for (int j = 0; j < k; ++j)
        c->t_next += h;
    st->phase = rg_env_wrap_phase(st->phase + (xk[X_OUT + 3] - x0[X_OUT + 3]));
    st->t = t1;
    st->omega = om[k];
    st->d1 = r->d1[0];
    st->d2 = r->d1[1];
    st->omd = omd;
    st->k1ok = 0.0;
    if (g < st->gmin)
        st->gmin = g;
    rg_ctrl_apply(c, r->el, r->ne);
    r->wstale = 1;
    r->in_valid = 0;
    lin->since += (double)k;
    ++r->nsteps;
    r->fast_steps += k;
    st->span_backoff = 0.0;
    *taken = k;
    return m < 0.0 ? RG_STOP_pull_in : RG_STOP_running;
}
