/*
 * rg_envelope.h -- the envelope stepper's parts, shared by its three files (internal to the kernel):
 *
 *   rg_envelope.c          the averaged model (the cycle-averaged slope by quadrature) and the step: RK4
 *                          or the affine map, the noise, the Hermite dense output, the control update;
 *   rg_affine.c            the fast path: the ring's affine model over a control interval (anchors,
 *                          linearisations, the translation's Jacobian) and its exact step;
 *   rg_envelope_driver.c   the step ends of a call, the input at them, and the rings on the thread pool
 *                          (rg_envelope_advance, rg_steppers.h).
 */
#ifndef RG_ENVELOPE_H
#define RG_ENVELOPE_H

#include <math.h>
#include <stdint.h>

#include "rg_fields.h"
#include "rg_model.h"
#include "rg_steppers.h"

#define RG_ENV_NODES_DEFAULT 6
#define RG_ENV_NODES_MAX 24

/* one ring's working set during a call */
typedef struct {
    rg_envelope *st;
    rg_ctrl *c;
    const rg_params *p;
    rg_envlin *lin;
    rg_electrode el[RG_MAX_ELECTRODES];
    int ne, K, loops;
    int wstale;     /* the node weights are not the present voltages' (set by a fast step's control update) */
    double cs[2 * RG_ENV_NODES_MAX];
    double wtab[RG_ENV_NODES_MAX * RG_MAX_ELECTRODES];
    double wd;
    double noise_h, noise_sd;  /* the last step length [s] and its noise increment's deviation */
    int moving;     /* the ring translates: the shifts below hold (else they are NULL to the model) */
    /* the electrodes' shifts at this step's start, middle and end */
    double sh0[RG_MAX_ELECTRODES], shh[RG_MAX_ELECTRODES], sh1[RG_MAX_ELECTRODES];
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
    ptrdiff_t compose_hold;   /* no span is composed while mi is this (a span from here was refused) */
} rg_env_ring;

/* ---- the averaged model and the step (rg_envelope.c) ------------------------------------------ */

/* a phase >= 0 [rad] reduced to [0, 2 pi) (fmod's exact reduction costs 10x this; the error here is
 * an ulp of the phase, which is under a few hundred radians) */
static inline double rg_env_wrap_phase(double phi)
{
    double w = phi - RG_TWO_PI * floor(phi * (1.0 / RG_TWO_PI));
    if (w >= RG_TWO_PI)
        w -= RG_TWO_PI;
    if (w < 0.0)
        w += RG_TWO_PI;
    return w;
}

/* the smallest gap over the cycle of state y (6) and its margin to pull-in (rg_gap_cycle_min) */
void rg_env_gaps(const double *y, const rg_electrode *el, int ne, const double *shift, double *gmin, double *margin);


/* cos, sin of the K quadrature nodes phi_j = 2 pi j / K */
void rg_env_nodes(double *cs, int K);

/* the electrode weights at the K quadrature nodes (K x ne) */
void rg_env_weights(const rg_electrode *el, int ne, const double *cs, int K, double physical, double *wtab);

/* slope of (a, b) at the envelope state y = (ar, ai, br, bi, a0, b0); mean acceleration to *mean (2) */
void rg_env_rhs(const double *y, double wd, double omega, double omega_dot, const rg_params *p,
                const rg_electrode *el, int ne, const double *cs, int K, const double *wtab, const double *shift,
                double *dy, double *mean);

/* the node weights of the present voltages, if a fast step's control update left them stale */
void rg_env_fresh_weights(rg_env_ring *r);

/* a sample's loop means from the controller's integrals (which then restart) and its coordinates */
void rg_env_finish_row(rg_env_ring *r, rg_row *row, const double *y, double phi, double before_stop);

/* one step over [t, t + h] at rates om0, omh, om1 (start, middle, end) and translations dA, dH, dE, by
 * RK4 or on the fast path; then the noise, the samples inside it, the integrals and the control
 * update; RG_STOP_running, or the stop reason */
int rg_env_step(rg_env_ring *r, double t, double h, double om0, double omh, double om1, const double *dA,
                const double *dH, const double *dE);

/* ---- the affine fast path (rg_affine.c) -------------------------------------------------------- */

/* an anchor serves at most this many control intervals */
#define RG_ANCHOR_MAX_INTERVALS 64.0

/* 1 if the state, the drive voltage and frequency and the translation lie within the fraction part of
 * the anchor's region */
int rg_affine_near_anchor(const rg_env_ring *r, double h, double part);

/* whether the step [t, t + h] can take the fast path (linearising or anchoring as needed) */
int rg_affine_ready(rg_env_ring *r, double h, double om0, double omd);

/* the exact step of the affine model over h = the control interval: y1 (6), the inputs' terms g0, g1 */
void rg_affine_propagate(rg_env_ring *r, double h, double om0, double omd, double *y1, double *g0, double *g1);

/* the fast step's slopes at its two ends, k1s at z and k1n at y1 (for the dense output of a sample) */
void rg_affine_slopes(const rg_env_ring *r, const double *z, const double *y1, const double *g0, const double *g1,
                      double h, double *k1s, double *k1n);

/* k1s - k1n of the affine model over the step from z to y1, L (z - y1) - g1 h (all its integral needs) */
void rg_affine_slope_change(const rg_env_ring *r, const double *z, const double *y1, const double *g1, double h,
                            double *dk);

/* ---- steps over several control intervals (rg_compose.c) ------------------------------------- */

/* the next intervals of the fast path as one step: from the ring's time, up to nmax whole control
 * intervals ending at ends[0..nmax), the input rate om[0..nmax] at the start and those ends (the fast
 * path takes it as linear across each interval) and a translating ring's translation d[0..2 nmax + 2)
 * there (NULL: it does not move), with no sample, jump or the call's end inside; *taken the intervals
 * stepped (0: none, the driver steps them one by one); RG_STOP_running or the stop reason */
int rg_compose_span(rg_env_ring *r, const double *ends, const double *om, const double *d, int nmax, int *taken);

#endif
