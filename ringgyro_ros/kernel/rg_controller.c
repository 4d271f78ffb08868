/*
 * rg_controller.c -- drive and sense modes of the closed loops (docs/model.md section 11).
 *
 *   PLL (drive pll_agc): phase error eps = arg(i a conj(F)) (0 when the pickoff lags the drive force F
 *        by 90 degrees, i.e. at resonance), wd = wc + I + Kp eps, I += Ki eps T;
 *   AGC (drive pll_agc): relative amplitude error ea = (A_set - |a|) / A_set, V_ac = V0 (I + Kp ea),
 *        I += Ki ea T;
 *   FTR (sense force_rebalance): e = -(b / a) / kc (kc = g1 / (2 m0)), the rebalance command
 *        r = I + Kp e, I += Ki e T (complex: rate and quadrature), applied as the forcer voltage phasor
 *        u = i wd (g1 / m0) r a / kf, so that the forcer's first-harmonic force on B cancels the
 *        Coriolis force when r equals the rate.
 * Limits: the PLL range, V_ac in [0, V_ac_max], |u| <= u_max; an output at its limit freezes its
 * integrator (conditional integration, no windup) and sets a bit of sat.
 *
 * A new mode is one more set of functions below and one more case in drive_ops or sense_ops.
 */
#include "rg_controller.h"

#include <math.h>

#include "rg_rng.h"

/* the PLL measures a phase only once the drive amplitude exceeds this fraction of the set point */
#define PLL_MIN_AMPLITUDE 1e-3

/* the interval's mean envelopes, as the modes see them */
typedef struct {
    double ar, ai, br, bi, amp, T, t_end;
} rg_means;

typedef struct {
    void (*update)(rg_ctrl *c, const rg_means *m, int *sat);
    void (*apply)(const rg_ctrl *c, rg_electrode *e); /* to an electrode whose role is the mode's */
    double (*forcing)(const rg_ctrl *c);             /* scale of the exactly propagated drive force */
    int (*ok)(const rg_ctrl *c);
} rg_drive_ops;

typedef struct {
    void (*update)(rg_ctrl *c, const rg_means *m, int *sat);
    void (*apply)(const rg_ctrl *c, rg_electrode *e);
    void (*forcing)(const rg_ctrl *c, double *re, double *im); /* the forcer's propagated force */
    int (*ok)(const rg_ctrl *c);
} rg_sense_ops;

enum { ROLE_DRIVE = 1, ROLE_FORCER = 2 };

/* ---- drive: open loop (fixed V_ac and frequency) ----------------------------------------------- */

static void open_drive_update(rg_ctrl *c, const rg_means *m, int *sat)
{
    (void)c, (void)m, (void)sat;
}

static void open_drive_apply(const rg_ctrl *c, rg_electrode *e)
{
    (void)c, (void)e;
}

static double open_drive_forcing(const rg_ctrl *c)
{
    (void)c;
    return 1.0;
}

static int always_ok(const rg_ctrl *c)
{
    (void)c;
    return 1;
}

/* ---- drive: PLL and AGC ------------------------------------------------------------------------ */

static void pll_agc_update(rg_ctrl *c, const rg_means *m, int *sat)
{
    const double aset = c->a_set, T = m->T;
    const double ea = (aset - m->amp) / aset;
    double eps;
    if (m->amp > PLL_MIN_AMPLITUDE * aset) {
        /* i a conj(F) = i (xr + i xi) = -xi + i xr */
        const double xr = m->ar * c->fc + m->ai * c->fs, xi = m->ai * c->fc - m->ar * c->fs;
        eps = atan2(xr, -xi);
        const double integ = c->pll_i + c->pll_ki * eps * T;
        double wd = c->wc + integ + c->pll_kp * eps;
        const double lim = c->wrange;
        if (wd > c->wc + lim || wd < c->wc - lim) {
            const int high = wd > c->wc;
            wd = high ? c->wc + lim : c->wc - lim;
            *sat |= RG_SAT_PLL;
            /* at the range: the integrator may only move back into it */
            if ((high && integ < c->pll_i) || (!high && integ > c->pll_i))
                c->pll_i = integ;
        } else {
            c->pll_i = integ;
        }
        c->wd = wd;
    } else {
        eps = 3.14159265358979323846; /* no phase to measure yet */
    }
    double ia = c->agc_i + c->agc_ki * ea * T;
    double v = c->v0 * (ia + c->agc_kp * ea);
    if (v > c->vac_max) {
        v = c->vac_max;
        *sat |= RG_SAT_AGC;
        if (ea > 0.0)
            ia = c->agc_i;
    } else if (v < 0.0) {
        v = 0.0;
        *sat |= RG_SAT_AGC;
        if (ea < 0.0)
            ia = c->agc_i;
    }
    c->agc_i = ia;
    c->vac = v;
    c->pherr = eps;
    c->amperr = ea;
    /* the lock detector looks at the errors low-passed (readout noise scatters single intervals) */
    const double kf = fmin(1.0, 4.0 * T / c->lock_hold_s);
    c->pherr_f += kf * (eps - c->pherr_f);
    c->amperr_f += kf * (ea - c->amperr_f);
    if (fabs(c->pherr_f) < c->lock_phase && fabs(c->amperr_f) < c->lock_amp) {
        c->lock_time += T;
        if (c->locked == 0.0 && c->lock_time >= c->lock_hold_s) {
            c->locked = 1.0;
            c->t_locked = m->t_end;
        }
    } else {
        if (c->locked != 0.0)
            c->t_lost = m->t_end;
        c->lock_time = 0.0;
        c->locked = 0.0;
    }
}

static void pll_agc_apply(const rg_ctrl *c, rg_electrode *e)
{
    e->vac = c->vac;
}

static double pll_agc_forcing(const rg_ctrl *c)
{
    return c->vac / c->vac_ref;
}

static int pll_agc_ok(const rg_ctrl *c)
{
    return c->a_set > 0.0 && c->vac_ref > 0.0;
}

/* ---- sense: open loop (the rate is read from the sense motion, in Python) ---------------------- */

static void open_sense_update(rg_ctrl *c, const rg_means *m, int *sat)
{
    (void)c, (void)m, (void)sat;
}

static void open_sense_apply(const rg_ctrl *c, rg_electrode *e)
{
    (void)c, (void)e;
}

static void open_sense_forcing(const rg_ctrl *c, double *re, double *im)
{
    (void)c;
    *re = 0.0;
    *im = 0.0;
}

/* ---- sense: force-to-rebalance ----------------------------------------------------------------- */

static void ftr_update(rg_ctrl *c, const rg_means *m, int *sat)
{
    if (!(m->amp > 0.0))
        return;
    const double ar = m->ar, ai = m->ai, br = m->br, bi = m->bi, T = m->T;
    const double inv = 1.0 / (m->amp * m->amp * c->kc);
    /* e = -(b / a) / kc */
    const double er = -(br * ar + bi * ai) * inv, ei = -(bi * ar - br * ai) * inv;
    const double ir = c->ftr_ir + c->ftr_ki * er * T, ii = c->ftr_ii + c->ftr_ki * ei * T;
    double rr = ir + c->ftr_kp * er, ri = ii + c->ftr_kp * ei;
    /* u = i s r a, s = wd g1m / kf: r a = (rr ar - ri ai) + i (rr ai + ri ar) */
    const double s = c->wd * c->g1m / c->kf;
    double ur = -s * (rr * ai + ri * ar), ui = s * (rr * ar - ri * ai);
    const double um = sqrt(ur * ur + ui * ui);  /* (no overflow at volts: not hypot, 5x slower) */
    if (um > c->umax) {
        const double k = c->umax / um;
        ur *= k;
        ui *= k;
        rr *= k;
        ri *= k;
        *sat |= RG_SAT_FORCER;
    } else {
        c->ftr_ir = ir;
        c->ftr_ii = ii;
    }
    c->sense_out_re = rr;
    c->sense_out_im = ri;
    c->u_re = ur;
    c->u_im = ui;
}

static void ftr_apply(const rg_ctrl *c, rg_electrode *e)
{
    const double mag = sqrt(c->u_re * c->u_re + c->u_im * c->u_im);
    e->vac = mag;
    e->cph = mag > 0.0 ? c->u_re / mag : 1.0;
    e->sph = mag > 0.0 ? c->u_im / mag : 0.0;
}

static void ftr_forcing(const rg_ctrl *c, double *re, double *im)
{
    *re = c->kf * c->u_re;
    *im = c->kf * c->u_im;
}

static int ftr_ok(const rg_ctrl *c)
{
    return c->a_set > 0.0 && c->kc != 0.0 && c->kf != 0.0;
}

/* ---- the one switch per family ----------------------------------------------------------------- */

static const rg_drive_ops *drive_ops(double mode)
{
    static const rg_drive_ops open = {open_drive_update, open_drive_apply, open_drive_forcing, always_ok};
    static const rg_drive_ops pll_agc = {pll_agc_update, pll_agc_apply, pll_agc_forcing, pll_agc_ok};
    switch ((int)mode) {
    case RG_DRIVE_open_loop:
        return &open;
    case RG_DRIVE_pll_agc:
        return &pll_agc;
    default:
        return NULL;
    }
}

static const rg_sense_ops *sense_ops(double mode)
{
    static const rg_sense_ops open = {open_sense_update, open_sense_apply, open_sense_forcing, always_ok};
    static const rg_sense_ops ftr = {ftr_update, ftr_apply, ftr_forcing, ftr_ok};
    switch ((int)mode) {
    case RG_SENSE_open_loop:
        return &open;
    case RG_SENSE_force_rebalance:
        return &ftr;
    default:
        return NULL;
    }
}

/* ---- what the steppers call -------------------------------------------------------------------- */

void rg_ctrl_update(rg_ctrl *c, double t_end, uint64_t *rng_state)
{
    const double T = c->acc_t;
    if (!(T > 0.0))
        return;
    const double inv_t = 1.0 / T;
    rg_means m = {c->acc_ar * inv_t, c->acc_ai * inv_t, c->acc_br * inv_t, c->acc_bi * inv_t, 0.0, T, t_end};
    c->acc_ar = c->acc_ai = c->acc_br = c->acc_bi = 0.0;
    c->acc_t = 0.0;
    if (c->noise_sd > 0.0) {
        /* the loops read the pickoffs, readout noise included (from the caller's working copy of the
         * stream where it keeps one, else from the slots) */
        uint64_t own[4];
        uint64_t *rng = rng_state;
        double z1, z2, z3, z4;
        if (rng == NULL) {
            rg_rng_get(own, &c->rng0);
            rng = own;
        }
        rg_normal_pair(rng, &z1, &z2);
        rg_normal_pair(rng, &z3, &z4);
        if (rng == own)
            rg_rng_put(own, &c->rng0);
        m.ar += c->noise_sd * z1;
        m.ai += c->noise_sd * z2;
        m.br += c->noise_sd * z3;
        m.bi += c->noise_sd * z4;
    }
    m.amp = sqrt(m.ar * m.ar + m.ai * m.ai);   /* [m]: no overflow, hypot not needed */
    int sat = 0;
    drive_ops(c->drive_mode)->update(c, &m, &sat);
    sense_ops(c->sense_mode)->update(c, &m, &sat);
    c->sat = (double)sat;
}

void rg_ctrl_apply(const rg_ctrl *c, rg_electrode *el, int ne)
{
    const rg_drive_ops *d = drive_ops(c->drive_mode);
    const rg_sense_ops *s = sense_ops(c->sense_mode);
    for (int i = 0; i < ne; ++i) {
        if (el[i].role == ROLE_DRIVE)
            d->apply(c, el + i);
        else if (el[i].role == ROLE_FORCER)
            s->apply(c, el + i);
    }
}

void rg_ctrl_forcing(const rg_ctrl *c, double *drive, double *forcer_re, double *forcer_im)
{
    *drive = drive_ops(c->drive_mode)->forcing(c);
    sense_ops(c->sense_mode)->forcing(c, forcer_re, forcer_im);
}

int rg_ctrl_ok(const rg_ctrl *c, int carrier)
{
    const rg_drive_ops *d = drive_ops(c->drive_mode);
    const rg_sense_ops *s = sense_ops(c->sense_mode);
    if (d == NULL || s == NULL || !(c->wd > 0.0 && isfinite(c->wd)))
        return 0;
    if (!rg_ctrl_active(c))
        return 1;
    return c->tick_s > 0.0 && (!carrier || c->tick_steps >= 1.0) && (carrier || isfinite(c->t_next)) &&
           d->ok(c) && s->ok(c);
}

void rg_ctrl_row(rg_ctrl *c, rg_row *row, double before_stop)
{
    const double span = c->out_t;
    row->loop_span = span;
    row->sense_out_re = span > 0.0 ? c->out_sense_re / span : 0.0;
    row->sense_out_im = span > 0.0 ? c->out_sense_im / span : 0.0;
    row->vac = span > 0.0 ? c->out_vac / span : 0.0;
    row->wd = span > 0.0 ? c->out_wd / span : 0.0;
    c->out_sense_re = c->out_sense_im = c->out_vac = c->out_wd = c->out_t = 0.0;
    row->locked = c->locked;
    row->sat = c->sat;
    row->before_stop = before_stop;
}
