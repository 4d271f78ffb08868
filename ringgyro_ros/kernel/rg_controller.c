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
 *   rate rebalance (sense rate_rebalance): force-to-rebalance's PI on Re e alone, r = I + Kp Re e; the
 *        quadrature runs free (read from the sense motion, in Python).
 *   WA (sense whole_angle, docs/whole_angle.md section 6): the pattern precesses freely; from the means
 *        the ring's phase eps = arg(-(a^2 + b^2)) / 2 (the PLL's error, phi0 = eps - pi / 2), the
 *        antinode's unit vector e = Re(e^{-i phi0} w) / |.| turned by the last interval's turn of the
 *        pattern, E = |a|^2 + |b|^2, Q = 2 Im(a conj b); the energy loop's velocity-phased force along e,
 *        the quadrature loop's displacement-phased force across it (J e), the virtual precession's
 *        Coriolis force -i wd g1 Omega_v J w; the mode runs the drive electrodes itself (A) and the
 *        forcers (B).
 * Limits: the PLL range, V_ac in [0, V_ac_max], |u| <= u_max; an output at its limit freezes its
 * integrator (conditional integration, no windup) and sets a bit of sat.
 *
 * A new mode is one more set of functions below and one more case in drive_ops or sense_ops.
 */
#include "rg_controller.h"

#include <math.h>
#include <stddef.h>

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
    /* a mode that runs the drive electrodes itself (NULL: the drive mode does): their voltages, and the
     * complex scale of the exactly propagated drive force; the drive mode's update does not run */
    void (*apply_drive)(const rg_ctrl *c, rg_electrode *e);
    void (*drive_forcing)(const rg_ctrl *c, double *re, double *im);
    /* 1: the pattern's force is shared between the drive electrodes and the forcers (rg_ctrl_linear) */
    int shared;
    double region; /* the envelope fast path's regions over their defaults (rg_ctrl_linear) */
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

#define NO_PHASE 3.14159265358979323846 /* the phase error reported while there is no phase to measure */
#define TWO_PI 6.28318530717958647693

/* the PLL's frequency from phase error eps [rad]: wd = wc + I + Kp eps within the range (conditional
 * integration at its edge) */
static void pll_step(rg_ctrl *c, double eps, double T, int *sat)
{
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
}

/* the lock detector on the phase error eps [rad] and the relative amplitude error ea */
static void lock_detect(rg_ctrl *c, double eps, double ea, const rg_means *m)
{
    const double T = m->T;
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

static void pll_agc_update(rg_ctrl *c, const rg_means *m, int *sat)
{
    const double aset = c->a_set, T = m->T;
    const double ea = (aset - m->amp) / aset;
    double eps;
    if (m->amp > PLL_MIN_AMPLITUDE * aset) {
        /* i a conj(F) = i (xr + i xi) = -xi + i xr */
        const double xr = m->ar * c->fc + m->ai * c->fs, xi = m->ai * c->fc - m->ar * c->fs;
        eps = atan2(xr, -xi);
        pll_step(c, eps, T, sat);
    } else {
        eps = NO_PHASE;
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
    lock_detect(c, eps, ea, m);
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

/* ---- the forcers' command, shared by the rebalance modes ----------------------------------------- */

/* e = -(b / a) / kc of the interval's means [rad]: the sense motion against the drive's, over the Coriolis
 * coupling (its real part the rate's, its imaginary part the quadrature's) */
static void rebalance_error(const rg_ctrl *c, const rg_means *m, double *er, double *ei)
{
    const double inv = 1.0 / (m->amp * m->amp * c->kc);
    *er = -(m->br * m->ar + m->bi * m->ai) * inv;
    *ei = -(m->bi * m->ar - m->br * m->ai) * inv;
}

/* the forcer voltage phasor u = i s r a (s = wd g1m / kf) that rebalances the command r = rr + i ri at the
 * drive's mean phasor a, limited to umax (the command scaled with it and the forcer bit set: returns 0; else 1,
 * the caller's integrators may move) */
static int forcer_command(rg_ctrl *c, const rg_means *m, double *rr, double *ri, int *sat)
{
    /* r a = (rr ar - ri ai) + i (rr ai + ri ar) */
    const double s = c->wd * c->g1m / c->kf;
    double ur = -s * (*rr * m->ai + *ri * m->ar), ui = s * (*rr * m->ar - *ri * m->ai);
    const double um = sqrt(ur * ur + ui * ui);  /* (no overflow at volts: not hypot, 5x slower) */
    int free = 1;
    if (um > c->umax) {
        const double k = c->umax / um;
        ur *= k;
        ui *= k;
        *rr *= k;
        *ri *= k;
        *sat |= RG_SAT_FORCER;
        free = 0;
    }
    c->u_re = ur;
    c->u_im = ui;
    return free;
}

static void forcer_apply(const rg_ctrl *c, rg_electrode *e)
{
    const double mag = sqrt(c->u_re * c->u_re + c->u_im * c->u_im);
    e->vac = mag;
    e->cph = mag > 0.0 ? c->u_re / mag : 1.0;
    e->sph = mag > 0.0 ? c->u_im / mag : 0.0;
}

static void forcer_forcing(const rg_ctrl *c, double *re, double *im)
{
    *re = c->kf * c->u_re;
    *im = c->kf * c->u_im;
}

static int rebalance_ok(const rg_ctrl *c)
{
    return c->a_set > 0.0 && c->kc != 0.0 && c->kf != 0.0;
}

/* ---- sense: force-to-rebalance ----------------------------------------------------------------- */

static void ftr_update(rg_ctrl *c, const rg_means *m, int *sat)
{
    if (!(m->amp > 0.0))
        return;
    double er, ei;
    rebalance_error(c, m, &er, &ei);
    const double T = m->T;
    const double ir = c->ftr_ir + c->ftr_ki * er * T, ii = c->ftr_ii + c->ftr_ki * ei * T;
    double rr = ir + c->ftr_kp * er, ri = ii + c->ftr_kp * ei;
    if (forcer_command(c, m, &rr, &ri, sat)) {
        c->ftr_ir = ir;
        c->ftr_ii = ii;
    }
    c->sense_out_re = rr;
    c->sense_out_im = ri;
}

/* ---- sense: rate rebalance (the quadrature left open) ---------------------------------------- */

static void rr_update(rg_ctrl *c, const rg_means *m, int *sat)
{
    if (!(m->amp > 0.0))
        return;
    double er, ei;
    rebalance_error(c, m, &er, &ei);
    const double ir = c->rr_i + c->rr_ki * er * m->T;
    double rr = ir + c->rr_kp * er, ri = 0.0;
    if (forcer_command(c, m, &rr, &ri, sat))
        c->rr_i = ir;
    c->sense_out_re = rr;
    c->sense_out_im = 0.0;   /* the quadrature is the sense motion's, read as the open loop reads it */
}

/* ---- sense: whole-angle ------------------------------------------------------------------------ */

/* the voltage phasor that makes the force of v at zero displacement, to first order in its corrections, on
 * electrodes whose force's first harmonic, per volt of the linear term, is
 *     v (1 + 2 nl |x|^2) + nl x^2 conj(v) + mu (|v|^2 x / 2 + v^2 conj(x) / 4)
 * at displacement phasor x (the gap's 3 u^2 / d^2 on 2 V_dc v, and its 2 u / d on v^2) */
static void linearise_gap(double *gr, double *gi, double xr, double xi, double nl, double mu)
{
    const double vr = *gr, vi = *gi;
    const double x2 = xr * xr + xi * xi, sr = xr * xr - xi * xi, si = 2.0 * xr * xi;
    const double v2 = vr * vr + vi * vi, wr = vr * vr - vi * vi, wi = 2.0 * vr * vi;
    /* g = v - 2 nl |x|^2 v - nl x^2 conj(v) - mu (|v|^2 x / 2 + v^2 conj(x) / 4) */
    *gr = vr * (1.0 - 2.0 * nl * x2) - nl * (sr * vr + si * vi) - mu * (0.5 * v2 * xr + 0.25 * (wr * xr + wi * xi));
    *gi = vi * (1.0 - 2.0 * nl * x2) - nl * (si * vr - sr * vi) - mu * (0.5 * v2 * xi + 0.25 * (wi * xr - wr * xi));
}

static void wa_update(rg_ctrl *c, const rg_means *m, int *sat)
{
    const double ar = m->ar, ai = m->ai, br = m->br, bi = m->bi, T = m->T;
    const double e2 = ar * ar + ai * ai + br * br + bi * bi;
    const double amp = sqrt(e2);
    const double aset = c->a_set;
    const double ea = (aset - amp) / aset;
    if (!(amp > PLL_MIN_AMPLITUDE * aset)) {
        lock_detect(c, NO_PHASE, ea, m);
        return;
    }
    /* the ring's phase: eps = arg(-(a^2 + b^2)) / 2 = phi0 + pi / 2 */
    const double z2r = ar * ar - ai * ai + br * br - bi * bi, z2i = 2.0 * (ar * ai + br * bi);
    const double eps = 0.5 * atan2(-z2i, -z2r);
    pll_step(c, eps, T, sat);
    /* the pattern: 2 psi = atan2(S, R), unwrapped; its turn over the last interval */
    const double psi2 = atan2(2.0 * (ar * br + ai * bi), ar * ar + ai * ai - br * br - bi * bi);
    double turn = 0.0;
    if (c->wa_started != 0.0) {
        const double d = remainder(psi2 - c->wa_psi2, TWO_PI);
        c->wa_psi2 += d;
        turn = 0.5 * d;
    } else {
        c->wa_psi2 = psi2;
        c->wa_started = 1.0;
    }
    /* the frame at the measured phase phi0 = eps - pi / 2, turned one interval ahead (where the force
     * acts): e^{-i phi0} w = a0 e - i q0 J e */
    const double cp = sin(eps), sp = -cos(eps);          /* cos phi0, sin phi0 */
    double ex = cp * ar + sp * ai, ey = cp * br + sp * bi;
    const double en = sqrt(ex * ex + ey * ey);
    if (!(en > 0.0))
        return;
    const double ct = cos(turn), st = sin(turn);
    const double ux = (ct * ex - st * ey) / en, uy = (st * ex + ct * ey) / en;
    ex = ux;
    ey = uy;
    /* energy: velocity-phased along e */
    const double iE = c->wa_iE + c->wa_kiE * ea * T;
    const double fE = c->wa_f0 * (iE + c->wa_kpE * ea);
    /* quadrature: displacement-phased across e, e_Q = Q / (2 E) */
    const double eq = (ai * br - ar * bi) / e2;
    const double iQ = c->wa_quad_on != 0.0 ? c->wa_iQ + c->wa_kiQ * eq * T : c->wa_iQ;
    const double rq = -(iQ + (c->wa_quad_on != 0.0 ? c->wa_kpQ * eq : 0.0));
    const double sq = 2.0 * c->wd * amp * rq;
    /* F / m0 = e^{i phi0} (i fE e + sq J e), J e = (-ey, ex) */
    const double pa_r = -sq * ey, pa_i = fE * ex, pb_r = sq * ex, pb_i = fE * ey;
    double fa_r = cp * pa_r - sp * pa_i, fa_i = sp * pa_r + cp * pa_i;
    double fb_r = cp * pb_r - sp * pb_i, fb_i = sp * pb_r + cp * pb_i;
    /* virtual precession: -i wd (g1 / m0) Omega_v J w of the turned w, J w = (-b, a) */
    if (c->wa_vrate != 0.0) {
        const double g = c->wd * c->g1m * c->wa_vrate;
        const double tar = ct * ar - st * br, tai = ct * ai - st * bi;
        const double tbr = st * ar + ct * br, tbi = st * ai + ct * bi;
        /* A: i g b; B: -i g a */
        fa_r += -g * tbi;
        fa_i += g * tbr;
        fb_r += g * tai;
        fb_i += -g * tar;
    }
    /* the voltages: u_A = F_A / kA on the drive electrodes, u = F_B / kf on the forcers, each linearised
     * for its gap's terms at the pattern's displacement there (a on the drive electrodes, b on the forcers;
     * turned one interval ahead): unequal on the two, the 3 u^2 / d^2 term's gain drags the pattern at
     * -(3/16) lambda (a0/d)^2 sin 4n theta, and the v^2 2u/d term turns part of the quadrature force into
     * a drag (docs/whole_angle.md section 8) */
    const double kn = c->wa_kA_re * c->wa_kA_re + c->wa_kA_im * c->wa_kA_im;
    double uar = (fa_r * c->wa_kA_re + fa_i * c->wa_kA_im) / kn, uai = (fa_i * c->wa_kA_re - fa_r * c->wa_kA_im) / kn;
    double ubr = fb_r / c->kf, ubi = fb_i / c->kf;
    {
        const double tar = ct * ar - st * br, tai = ct * ai - st * bi;
        const double tbr = st * ar + ct * br, tbi = st * ai + ct * bi;
        linearise_gap(&uar, &uai, tar, tai, c->wa_nlA, c->wa_muA);
        linearise_gap(&ubr, &ubi, tbr, tbi, c->wa_nlB, c->wa_muB);
    }
    const double uam = sqrt(uar * uar + uai * uai), ubm = sqrt(ubr * ubr + ubi * ubi);
    int held_e = 0, held_q = 0;
    if (uam > c->vac_max) {
        uar *= c->vac_max / uam;
        uai *= c->vac_max / uam;
        *sat |= RG_SAT_AGC;
        held_e = held_q = 1;
    }
    if (ubm > c->umax) {
        ubr *= c->umax / ubm;
        ubi *= c->umax / ubm;
        *sat |= RG_SAT_FORCER;
        held_e = held_q = 1;
    }
    if (!held_e)
        c->wa_iE = iE;
    if (!held_q)
        c->wa_iQ = iQ;
    c->uA_re = uar;
    c->uA_im = uai;
    c->vac = sqrt(uar * uar + uai * uai);
    c->u_re = ubr;
    c->u_im = ubi;
    c->sense_out_re = 0.0;
    c->sense_out_im = rq;
    lock_detect(c, eps, ea, m);
}

/* the drive electrodes: |u_A| at the row's own phase (push-pull: 0 where cos n theta = +1, pi where -1)
 * composed with arg u_A */
static void wa_apply_drive(const rg_ctrl *c, rg_electrode *e)
{
    const double mag = sqrt(c->uA_re * c->uA_re + c->uA_im * c->uA_im);
    const double sign = e->c >= 0.0 ? 1.0 : -1.0;
    e->vac = mag;
    e->cph = sign * (mag > 0.0 ? c->uA_re / mag : 1.0);
    e->sph = sign * (mag > 0.0 ? c->uA_im / mag : 0.0);
}

/* the drive blocks were propagated for vac_ref at the rows' own phases: the scale is u_A / vac_ref */
static void wa_drive_forcing(const rg_ctrl *c, double *re, double *im)
{
    *re = c->uA_re / c->vac_ref;
    *im = c->uA_im / c->vac_ref;
}

/* the envelope fast path's anchor and linearisation regions for whole-angle, over their defaults
 * (rg_affine.c). Whole-angle's envelopes move along the pattern's turn, 2.4e-4 of the amplitude per
 * control interval at 1 rad/s: at the defaults that is a new anchor on every interval and, from 10 rad/s
 * on, L again every few (at 30 rad/s on two of three: dearer than RK4). Along the turn the ring's slope
 * is equivariant but for its anisotropy (the electrodes' layout, the splits), so the affine model's error
 * there stays far below its second-order bound in the distance. Against RK4 on every interval, noise
 * off, 10x changed the pattern angle's error by at most 3e-8 rad over 4 s (4e-8 at 10 and 30 rad/s, 2.3e-7
 * over 8 s at 1 rad/s) and the rate's by 2e-7 rad/s on a 1 rad/s + 0.5 rad/s 2 Hz sine (2.0e-6); 100x on
 * the anchor's region raised that sine's to 3.6e-5 rad/s */
#define WA_FAST_REGION 10.0

static int wa_ok(const rg_ctrl *c)
{
    return c->a_set > 0.0 && c->kf != 0.0 && c->vac_ref > 0.0 && (c->wa_kA_re != 0.0 || c->wa_kA_im != 0.0) &&
           c->drive_mode == RG_DRIVE_pll_agc;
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
    static const rg_sense_ops open = {open_sense_update, open_sense_apply, open_sense_forcing, always_ok,
                                      NULL, NULL, 0, 1.0};
    static const rg_sense_ops ftr = {ftr_update, forcer_apply, forcer_forcing, rebalance_ok, NULL, NULL, 0, 1.0};
    static const rg_sense_ops rate = {rr_update, forcer_apply, forcer_forcing, rebalance_ok, NULL, NULL, 0, 1.0};
    static const rg_sense_ops wa = {wa_update, forcer_apply, forcer_forcing, wa_ok, wa_apply_drive, wa_drive_forcing, 1,
                                    WA_FAST_REGION};
    switch ((int)mode) {
    case RG_SENSE_open_loop:
        return &open;
    case RG_SENSE_force_rebalance:
        return &ftr;
    case RG_SENSE_whole_angle:
        return &wa;
    case RG_SENSE_rate_rebalance:
        return &rate;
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
    const rg_sense_ops *s = sense_ops(c->sense_mode);
    if (s->apply_drive == NULL)
        drive_ops(c->drive_mode)->update(c, &m, &sat);
    s->update(c, &m, &sat);
    c->sat = (double)sat;
}

void rg_ctrl_apply(const rg_ctrl *c, rg_electrode *el, int ne)
{
    const rg_drive_ops *d = drive_ops(c->drive_mode);
    const rg_sense_ops *s = sense_ops(c->sense_mode);
    for (int i = 0; i < ne; ++i) {
        if (el[i].role == ROLE_DRIVE && s->apply_drive != NULL)
            s->apply_drive(c, el + i);
        else if (el[i].role == ROLE_DRIVE)
            d->apply(c, el + i);
        else if (el[i].role == ROLE_FORCER)
            s->apply(c, el + i);
    }
}

void rg_ctrl_forcing(const rg_ctrl *c, double *drive_re, double *drive_im, double *forcer_re, double *forcer_im)
{
    const rg_sense_ops *s = sense_ops(c->sense_mode);
    if (s->drive_forcing != NULL) {
        s->drive_forcing(c, drive_re, drive_im);
    } else {
        *drive_re = drive_ops(c->drive_mode)->forcing(c);
        *drive_im = 0.0;
    }
    s->forcing(c, forcer_re, forcer_im);
}

#define CTRL_FIELD(name) ((int)(offsetof(rg_ctrl, name) / sizeof(double)))

void rg_ctrl_controls(const rg_ctrl *c, rg_ctrl_linear *lc)
{
    const rg_sense_ops *s = sense_ops(c->sense_mode);
    if (s->apply_drive != NULL) {
        /* (every mode that runs the drive electrodes itself holds their phasor in uA) */
        lc->field[0] = CTRL_FIELD(uA_re);
        lc->field[1] = CTRL_FIELD(uA_im);
    } else {
        lc->field[0] = CTRL_FIELD(vac);
        lc->field[1] = -1;
    }
    lc->field[2] = CTRL_FIELD(u_re);
    lc->field[3] = CTRL_FIELD(u_im);
    lc->measured = s->shared ? RG_CTRL_NU : 2;
    lc->region = s->region;
    lc->limit[0] = c->vac_max;
    lc->limit[1] = c->umax;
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
