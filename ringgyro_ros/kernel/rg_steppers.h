/*
 * rg_steppers.h -- the two steppers' entry points: N rings per call, struct-of-arrays buffers
 * (rg_fields.h), one shared piecewise-linear body-rate input and one shared list of sample times.
 *
 * The input is a list of breakpoints (t_k, w_k), w_k the body rate (x, y, z) [rad/s], linear between
 * them, held beyond the last; two breakpoints with the same time are a jump (the later value holds
 * from that time on). Each ring senses rg_axis_rate of it.
 *
 * Every ring is advanced from its own time to t_end; for every sample time in marks it writes one
 * rg_row (rows: n rings x nmarks rows), including samples that fall after the ring stopped (then
 * before_stop = 0). Functions return 0, or a negative RG_ERR_* code for inconsistent buffers.
 */
#ifndef RG_STEPPERS_H
#define RG_STEPPERS_H

#include <math.h>
#include <stddef.h>

#include "rg_fields.h"
#include "rg_pool.h"

/* the carrier's exactly propagated matrices (docs/model.md section 6), MATS_LEN doubles per rate:
 * L, E, E2, Q, F1, F2, F3 (4x4 row-major each), then three 4x2 blocks B, P, P2 of the drive force
 * (u(t) = B (cos phi, sin phi) and its exact forced response over h and h/2), then the same three
 * blocks for the unit force phasors (0, 0, 0, 1) and (0, 0, 0, i) on B (the forcer's, scaled by k_f u) */
enum { RG_MAT_L = 0, RG_MAT_E, RG_MAT_E2, RG_MAT_Q, RG_MAT_F1, RG_MAT_F2, RG_MAT_F3, RG_MAT_N };
enum {
    RG_OFF_B = 16 * RG_MAT_N,
    RG_OFF_P = RG_OFF_B + 8,
    RG_OFF_P2 = RG_OFF_P + 8,
    RG_OFF_UR = RG_OFF_P2 + 8,
    RG_OFF_UI = RG_OFF_UR + 24,
    RG_MATS_LEN = RG_OFF_UI + 24
};

enum {
    RG_ERR_PROPAGATOR = -1, /* a ring's rate left the propagators it was given */
    RG_ERR_INPUT = -2,      /* breakpoints not ordered, or not finite */
    RG_ERR_STATE = -3,      /* a stepper or controller state out of its range */
};

/* the largest change of the input rate within one carrier propagator [rad/s] (docs/model.md
 * section 6): a change inside it is treated by the explicit ETD stages */
#define RG_CHUNK_RATE_CHANGE 0.1

typedef struct {
    const double *t; /* (n,) breakpoint times [s], non-decreasing */
    const double *w; /* (n, 3) body rates there [rad/s] */
    const double *f; /* (n, 3) body specific force there [m/s^2], or NULL: none */
    ptrdiff_t n;
} rg_input;

/* the most electrodes a ring may have (the kernels' per-electrode scratch arrays are this long) */
#define RG_MAX_ELECTRODES 64

/* whether the input's breakpoint times are finite and non-decreasing (else a call refuses it: RG_ERR_INPUT) */
static inline int rg_input_ordered(const rg_input *in)
{
    for (ptrdiff_t k = 0; k < in->n; ++k) {
        if (!(isfinite(in->t[k]) && (k == 0 || in->t[k] >= in->t[k - 1])))
            return 0;
    }
    return 1;
}

typedef struct {
    const double *t; /* (n,) sample times [s], increasing */
    ptrdiff_t n;
} rg_marks;

/*
 * Carrier (one step per 1 / steps_per_cycle of the drive period, ETDRK4). Per ring i:
 * params, state, ctrl: SoA (fields, n); electrodes (n, ne) rows; boxcar (n, spc + 1, 4) the one-cycle
 * demodulator buffer; mats (n, nkey_max, RG_MATS_LEN) the propagators at the rates
 * (state.key0 + j) * state.spacing, j < state.nkey; rows (n, marks.n). raw (optional, n x raw_cap x 5)
 * receives (t, A, A', B, B') after every step, raw_n (n) how many. Up to threads (at most RG_MAX_THREADS)
 * threads share the rings (rg_pool.h); the results do not depend on how many. A ring found out of its
 * range refuses the call before any ring moves; a ring that fails on the way (its rate left its
 * propagators) stops its thread's share there, and the call returns the failure of the lowest such ring.
 */
int rg_carrier_advance(ptrdiff_t n, const double *params, const double *electrodes, ptrdiff_t ne,
                       double *state, double *boxcar, ptrdiff_t spc, double *ctrl, const double *mats,
                       ptrdiff_t nkey_max, rg_input input, double t_end, rg_marks marks, double *rows,
                       double *raw, ptrdiff_t raw_cap, double *raw_n, int threads);

/* the envelope's steps over several control intervals (rg_compose.c): the one-interval map of the full
 * state x (RG_COMPOSE_NX at most: the envelopes, their integrals since the sample, the loop outputs'
 * integrals, the input rate and its slope, then the controller's state fields) differentiated at a point,
 * and for up to RG_COMPOSE_SLOTS spans of K intervals the sum of its powers, the responses to the input's
 * departures from its line over the span and the lower factor of the noise's covariance over it */
#define RG_COMPOSE_NX 36
#define RG_COMPOSE_NW 8      /* noise inputs per interval: 4 thermomechanical, 4 readout */
#define RG_COMPOSE_SLOTS 4
#define RG_COMPOSE_MAX_INTERVALS 16   /* the longest span of control intervals composed into one step */
typedef struct {
    double valid;                       /* 1: J and G hold; -1: not at this linearisation; 0: none yet */
    double key[15];                     /* the affine linearisation and noise scales they were made at */
    double zJ[4];                       /* the envelopes they were taken at [m] */
    double n;                           /* the state's dimension */
    double field[RG_COMPOSE_NX];        /* the controller field of each state component from X_CTRL on */
    double J[RG_COMPOSE_NX * RG_COMPOSE_NX];   /* d x1 / d x0, n x n row-major */
    double G[RG_COMPOSE_NX * RG_COMPOSE_NW];   /* d x1 / d (unit normals of the interval), n x 8 */
    double slot_k[RG_COMPOSE_SLOTS], slot_age[RG_COMPOSE_SLOTS], age;
    double S[RG_COMPOSE_SLOTS][RG_COMPOSE_NX * RG_COMPOSE_NX];  /* sum_{j<K} J^j */
    double C[RG_COMPOSE_SLOTS][RG_COMPOSE_NX * RG_COMPOSE_NX];  /* lower factor of sum_{j<K} J^j G G^T J^jT */
    double D[RG_COMPOSE_SLOTS][RG_COMPOSE_NX * 2 * RG_COMPOSE_MAX_INTERVALS]; /* J^(K-1-j) B, n x 2K */
} rg_envcomp;

/* the envelope's fast path (rg_affine.c): a ring's linearisation and its last anchor, kept between
 * calls; all zeros is "none yet" (Python allocates it and clears a ring's on any change of its design) */
typedef struct {
    double valid;                /* 1: the matrices hold; -1: no fast path here; 0: none yet */
    double T, wdL, K, omL, movL; /* the interval, drive frequency, nodes, rate and translating they were made at */
    double zL[4], uL[4];         /* where L and B_u were taken: the state and the controls (rg_ctrl_controls) */
    double L[16], E[16], P1[16], P2[16];
    double Bu[16];               /* dF/d(the controls of rg_ctrl_controls), 4 x 4 row-major */
    double Bd[8];                /* dF/d(d1, d2), the translation, 4 x 2 row-major */
    double anchored;             /* 1: the anchor below holds */
    double zN[4], FN[4], ampN;   /* its state, full slope and amplitude (largest component) */
    double dN[2];                /* the translation then [m] */
    double uN[4], wdN, omN, omdN; /* the controls, drive frequency, rate and its slope then */
    double since;                /* fast steps since */
    rg_envcomp comp;             /* the composed map (rg_compose.c) */
} rg_envlin;
enum { RG_ENVLIN_LEN = sizeof(rg_envlin) / sizeof(double) };

/*
 * Envelope (cycle-averaged amplitude equations, RK4 or the fast path). Per ring i: params, state, ctrl:
 * SoA; electrodes (n, ne) rows; cache (n, RG_ENVLIN_LEN) the fast path's; rows (n, marks.n). With a
 * non-NULL counts (n, 4): steps, fast steps, anchors and linearisations of the call. Up to threads
 * (at most RG_MAX_THREADS) threads share the rings (rg_pool.h); the results do not depend on how many.
 */
int rg_envelope_advance(ptrdiff_t n, const double *params, const double *electrodes, ptrdiff_t ne,
                        double *state, double *ctrl, double *cache, rg_input input, double t_end, rg_marks marks,
                        double *rows, double *counts, int threads);

/* the lower Cholesky factor s (8 x 8) of the joint covariance of the end state and the mean over T of
 * z' = L z + w, w unit white noise on each of z's 4 components (rg_affine.c): the continuous-time
 * noise of an envelope step spanning T on the affine model (not used by the steppers: the one-interval
 * fast step keeps the scalar variance, exact where L is the decay plus a rotation, and the spans of
 * rg_compose.c sum the intervals' noise as the fast step draws it, closed loop included) */
int rg_affine_noise_factor(const double *L, double T, double *s);

/* the body rate at t (x, y, z) from the breakpoints, starting the search at *hint (updated) */
void rg_input_at(const rg_input *in, double t, ptrdiff_t *hint, double *w);

/* the same for the specific force (3) [m/s^2] (zeros without one); *hint as rg_input_at leaves it */
void rg_force_at(const rg_input *in, double t, ptrdiff_t hint, double *f);

#endif
