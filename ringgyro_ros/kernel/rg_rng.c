/*
 * rg_rng.c -- the ziggurat's tables and its rare cases (rg_rng.h; Doornik 2005, section 3).
 */
#include "rg_rng.h"

rg_zig_tables rg_zig;

void rg_rng_init(void)
{
    double f = exp(-0.5 * RG_ZIG_R * RG_ZIG_R);
    rg_zig.x[0] = RG_ZIG_V / f;
    rg_zig.x[1] = RG_ZIG_R;
    rg_zig.x[RG_ZIG_LAYERS] = 0.0;
    for (int i = 2; i < RG_ZIG_LAYERS; ++i) {
        rg_zig.x[i] = sqrt(-2.0 * log(RG_ZIG_V / rg_zig.x[i - 1] + f));
        f = exp(-0.5 * rg_zig.x[i] * rg_zig.x[i]);
    }
    for (int i = 0; i < RG_ZIG_LAYERS; ++i)
        rg_zig.ratio[i] = rg_zig.x[i + 1] / rg_zig.x[i];
}

double rg_normal_slow(uint64_t *s, unsigned i, double u, int *accepted)
{
    *accepted = 1;
    if (i == 0) {
        /* the base layer outside the rectangle: the tail beyond R (Marsaglia 1964) */
        double x, y;
        do {
            x = log(rg_uniform_open0(s)) / RG_ZIG_R;
            y = log(rg_uniform_open0(s));
        } while (-2.0 * y < x * x);
        return u < 0.0 ? x - RG_ZIG_R : RG_ZIG_R - x;
    }
    /* the wedge of layer i: accept x under the density */
    const double x = u * rg_zig.x[i];
    const double f0 = exp(-0.5 * (rg_zig.x[i] * rg_zig.x[i] - x * x));
    const double f1 = exp(-0.5 * (rg_zig.x[i + 1] * rg_zig.x[i + 1] - x * x));
    const double w = (double)(rg_xoshiro_next(s) >> 11) * 0x1.0p-53;
    if (f1 + w * (f0 - f1) < 1.0)
        return x;
    *accepted = 0;
    return 0.0;
}
