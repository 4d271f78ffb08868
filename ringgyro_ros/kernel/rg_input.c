/*
 * rg_input.c -- the piecewise-linear body input the steppers share: rates and specific force (rg_steppers.h).
 */
#include "rg_steppers.h"

void rg_input_at(const rg_input *in, double t, ptrdiff_t *hint, double *w)
{
    const ptrdiff_t n = in->n;
    if (n <= 0) {
        w[0] = w[1] = w[2] = 0.0;
        return;
    }
    ptrdiff_t j = *hint;
    if (j < 0)
        j = 0;
    if (j > n - 1)
        j = n - 1;
    /* j: the last breakpoint at or before t (the later of equal times), or -1 */
    while (j > 0 && in->t[j] > t)
        --j;
    if (j == 0 && in->t[0] > t)
        j = -1;
    while (j + 1 < n && in->t[j + 1] <= t)
        ++j;
    *hint = j < 0 ? 0 : j;
    if (j < 0) {
        for (int k = 0; k < 3; ++k)
            w[k] = in->w[k];
        return;
    }
    const double *w0 = in->w + 3 * j;
    if (j == n - 1) {
        for (int k = 0; k < 3; ++k)
            w[k] = w0[k];
        return;
    }
    const double *w1 = w0 + 3;
    const double f = (t - in->t[j]) / (in->t[j + 1] - in->t[j]);
    for (int k = 0; k < 3; ++k)
        w[k] = w0[k] + (w1[k] - w0[k]) * f;
}

void rg_force_at(const rg_input *in, double t, ptrdiff_t hint, double *f)
{
    const ptrdiff_t n = in->n;
    if (in->f == NULL || n <= 0) {
        f[0] = f[1] = f[2] = 0.0;
        return;
    }
    rg_input view = {in->t, in->f, NULL, n};
    rg_input_at(&view, t, &hint, f);
}
