/*
 * rg_model.h -- the ring equations, once (docs/model.md sections 1-2).
 *
 * The two-mode ring of Gebrel and Asokanthan, Eqs. 12-13, with the electrode forces of Eq. 15 by
 * virtual work (q = (A, B), J = [[0, -1], [1, 0]]):
 *
 *     M(q) q'' + c q' + [k + kcf Omega^2 + k3 |q|^2 + kv |q'|^2] q + g1 Omega J q' + g2 Omega' J q
 *         + dK q + dC q' = Q(q, t),          M(q) = m0 I + kv q q^T
 *
 *     Q_A = sum_i F_i (cos n theta_i - kappa A),  Q_B = sum_i F_i (sin n theta_i - kappa B),
 *     F_i = eps0 a_i V_i(t)^2 / (2 g_i^2),        g_i = d_i - u_r(theta_i)   (rg_gap)
 *
 * Both steppers (rg_carrier.c, rg_envelope.c) evaluate the ring through these functions only; the
 * NumPy twin of the same equations is ringgyro_ros.physics.model.rhs (the kernel's test oracle).
 * Units are SI throughout.
 */
#ifndef RG_MODEL_H
#define RG_MODEL_H

#include <math.h>

#include "rg_fields.h"

#define RG_TWO_PI 6.283185307179586476925286766559

/* the gap of electrode e at modal coordinates (A, B): d - u_r(theta_e), u_r from Eq. 2 [m] */
static inline double rg_gap(const rg_electrode *e, double A, double B, double kappa)
{
    return e->gap - (A * e->c + B * e->s - 0.5 * kappa * (A * A + B * B));
}

/*
 * The ring's translation on its support (the n = 1 motion; docs/model.md section 13): the in-plane
 * displacement d = (d1, d2) of the ring's centre, along its drive axis and 90 degrees from it, moves
 * electrode i's gap by -shift_i, shift_i = d1 cos(theta_i) + d2 sin(theta_i). A row that merges the
 * electrodes at theta and theta + pi (pair = 1: equal to the modes for even n) holds both: their
 * gaps are g - shift and g + shift, and their summed force is
 *
 *     w+ / (g - shift)^2 + w- / (g + shift)^2 = (w+ + w-) (g^2 + shift^2 + 2 mu g shift) / (g^2 - shift^2)^2,
 *
 * mu = (w+ - w-) / (w+ + w-) their area asymmetry; a single electrode (pair = 0, mu = 1) gives w / (g - shift)^2.
 */

/* d (2) of the ring at body specific force f (3) [m/s^2] (quasi-static on its support, with the offset) */
static inline void rg_translation(const rg_params *p, const double *f, double *d)
{
    d[0] = p->off1 + p->tr1x * f[0] + p->tr1y * f[1] + p->tr1z * f[2];
    d[1] = p->off2 + p->tr2x * f[0] + p->tr2y * f[1] + p->tr2z * f[2];
}

/* whether a ring translates at all over breakpoints f (n, 3) [m/s^2] (NULL: none), starting from d1, d2:
 * an offset, a translation now, or a specific force that moves it (the z ring in gravity does not) */
static inline int rg_translates(const rg_params *p, const double *f, ptrdiff_t n, double d1, double d2)
{
    if (p->off1 != 0.0 || p->off2 != 0.0 || d1 != 0.0 || d2 != 0.0)
        return 1;
    if (f == NULL)
        return 0;
    for (ptrdiff_t k = 0; k < n; ++k) {
        double d[2];
        rg_translation(p, f + 3 * k, d);
        if (d[0] != 0.0 || d[1] != 0.0)
            return 1;
    }
    return 0;
}

/* every electrode's shift at translation d */
static inline void rg_shifts(const rg_electrode *el, int ne, const double *d, double *shift)
{
    for (int i = 0; i < ne; ++i)
        shift[i] = d[0] * el[i].c1 + d[1] * el[i].s1;
}

/* the nearer of a row's gaps once shifted (a pair's member that the shift closes) [m] */
static inline double rg_shifted_gap(const rg_electrode *e, double g, double shift)
{
    return g - (e->pair != 0.0 ? fabs(shift) : shift);
}

/* a lower bound of that gap over one drive cycle of the envelope state A = A0 + Re(a e^{i phi}),
 * B likewise (the kappa term only widens the gap, and is left out), at the electrode's shift [m] */
static inline double rg_gap_cycle_min(const rg_electrode *e, double a0, double b0, double ar, double ai,
                                      double br, double bi, double shift)
{
    const double re = ar * e->c + br * e->s, im = ai * e->c + bi * e->s;
    return rg_shifted_gap(e, e->gap - (a0 * e->c + b0 * e->s) - sqrt(re * re + im * im), shift);
}

/* eps0 a_e / 2 times the squared voltage of electrode e at drive phase (cph, sph): its force is this
 * over its gap squared [N m^2]. physical = 0: the paper's sign-changing Vac^2 cos(phi + phi_e) */
static inline double rg_weight(const rg_electrode *e, double cph, double sph, double physical)
{
    const double cv = cph * e->cph - sph * e->sph; /* cos(phi + phi_e) */
    if (physical != 0.0) {
        const double v = e->vdc + e->vac * cv;
        return e->coef * v * v;
    }
    return e->coef * e->vac * e->vac * cv;
}

/* the weights of every electrode at one drive phase */
static inline void rg_weights(const rg_electrode *el, int ne, double cph, double sph, double physical,
                              double *wt)
{
    for (int i = 0; i < ne; ++i)
        wt[i] = rg_weight(el + i, cph, sph, physical);
}

/*
 * The full acceleration (A'', B'') of Eqs. 12-13 at x = (A, A', B, B'), rate omega [rad/s], angular
 * acceleration omega_dot [rad/s^2], with the electrode weights wt (rg_weights at the drive phase) and
 * the electrodes' shifts from the ring's translation (NULL: none). Returns the smallest gap [m].
 */
static inline double rg_accel(const double *x, const double *wt, double omega, double omega_dot,
                              const rg_params *p, const rg_electrode *el, int ne, const double *shift,
                              double *acc)
{
    const double A = x[0], Ad = x[1], B = x[2], Bd = x[3];
    const double kappa = p->kappa;
    const double q2 = A * A + B * B;
    const double ka = kappa * A, kb = kappa * B;
    double qa = 0.0, qb = 0.0, gmin = INFINITY;

    if (shift == NULL) {
        for (int i = 0; i < ne; ++i) {
            const double g = rg_gap(el + i, A, B, kappa);
            const double f = wt[i] / (g * g);
            qa += f * (el[i].c - ka);
            qb += f * (el[i].s - kb);
            if (g < gmin)
                gmin = g;
        }
    } else {
        /* the ring translated: each row's force at its shifted gaps (see rg_translation) */
        for (int i = 0; i < ne; ++i) {
            const double g = rg_gap(el + i, A, B, kappa), dd = shift[i];
            const double g2 = g * g, d2 = dd * dd, den = g2 - d2;
            const double f = wt[i] * (g2 + d2 + 2.0 * el[i].mu * g * dd) / (den * den);
            qa += f * (el[i].c - ka);
            qb += f * (el[i].s - kb);
            const double gi = rg_shifted_gap(el + i, g, dd);
            if (gi < gmin)
                gmin = gi;
        }
    }
    if (p->project_b == 0.0)
        qb = 0.0;

    const double kl = p->k + p->kcf * omega * omega;
    const double knl = p->k3 * q2 + p->kv * (Ad * Ad + Bd * Bd);
    const double ra = -p->c * Ad - (kl + knl) * A + p->g1 * omega * Bd + p->g2 * omega_dot * B + qa -
                      (p->dk_c * A + p->dk_s * B + p->dc_c * Ad + p->dc_s * Bd);
    const double rb = -p->c * Bd - (kl + knl) * B - p->g1 * omega * Ad - p->g2 * omega_dot * A + qb -
                      (p->dk_s * A - p->dk_c * B + p->dc_s * Ad - p->dc_c * Bd);
    /* the state-dependent mass matrix m0 I + kv q q^T, solved in closed form */
    const double m0 = p->m0, kv = p->kv;
    const double inv_det = 1.0 / (m0 * m0 + m0 * kv * q2);
    acc[0] = ((m0 + kv * B * B) * ra - kv * A * B * rb) * inv_det;
    acc[1] = ((m0 + kv * A * A) * rb - kv * A * B * ra) * inv_det;
    return gmin;
}

/* the smallest margin of any gap to its pull-in limit at (A, B) [m] (negative: pulled in), and the
 * smallest gap into *gmin */
static inline double rg_pull_in_margin(const rg_electrode *el, int ne, double A, double B, double kappa,
                                       const double *shift, double *gmin)
{
    double g = INFINITY, margin = INFINITY;
    for (int i = 0; i < ne; ++i) {
        const double gi = shift == NULL ? rg_gap(el + i, A, B, kappa)
                                        : rg_shifted_gap(el + i, rg_gap(el + i, A, B, kappa), shift[i]);
        if (gi < g)
            g = gi;
        if (gi - el[i].gmin < margin)
            margin = gi - el[i].gmin;
    }
    *gmin = g;
    return margin;
}

/* the input rate about a ring's axis from a body rate (x, y, z) [rad/s] */
static inline double rg_axis_rate(const rg_params *p, const double *w)
{
    return p->input_x * w[0] + p->input_y * w[1] + p->input_z * w[2];
}

#endif
