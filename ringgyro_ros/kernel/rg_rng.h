/*
 * rg_rng.h -- the kernel's random numbers: xoshiro256** (D. Blackman and S. Vigna, "Scrambled linear
 * pseudorandom number generators", ACM TOMS 47 (2021) 36) and normal deviates by the ziggurat method
 * (G. Marsaglia and W. W. Tsang, "The ziggurat method for generating random variables", J. Stat.
 * Softw. 5(8) (2000)) in J. A. Doornik's form ("An improved ziggurat method to generate normal random
 * samples", 2005): 128 layers, the layer and the uniform taken from separate bits of one draw, the
 * tail by Marsaglia's method. Each noise stream keeps its 4-word state in four float64 slots as uint64
 * bit patterns. The layer tables are filled once, by rg_rng_init (the module's initialisation).
 */
#ifndef RG_RNG_H
#define RG_RNG_H

#include <math.h>
#include <stdint.h>
#include <string.h>

static inline uint64_t rg_rotl64(uint64_t x, int k)
{
    return (x << k) | (x >> (64 - k));
}

static inline uint64_t rg_xoshiro_next(uint64_t *s)
{
    const uint64_t result = rg_rotl64(s[1] * 5, 7) * 9;
    const uint64_t t = s[1] << 17;
    s[2] ^= s[0];
    s[3] ^= s[1];
    s[1] ^= s[2];
    s[0] ^= s[3];
    s[2] ^= t;
    s[3] = rg_rotl64(s[3], 45);
    return result;
}

#define RG_ZIG_LAYERS 128
#define RG_ZIG_R 3.442619855899              /* start of the tail */
#define RG_ZIG_V 9.91256303526217e-3         /* area of each layer */

/* x[i]: the layers' right edges (x[0] = V / f(R) for the base, x[1] = R, x[128] = 0);
 * ratio[i] = x[i + 1] / x[i], the part of layer i inside the next one up */
typedef struct {
    double x[RG_ZIG_LAYERS + 1];
    double ratio[RG_ZIG_LAYERS];
} rg_zig_tables;

extern rg_zig_tables rg_zig;
void rg_rng_init(void);

/* a uniform deviate in (0, 1] */
static inline double rg_uniform_open0(uint64_t *s)
{
    return (double)((rg_xoshiro_next(s) >> 11) + 1) * 0x1.0p-53;
}

/* the rare cases of rg_normal: layer i's wedge, or the tail beyond R (the base layer); -1 if rejected */
double rg_normal_slow(uint64_t *s, unsigned i, double u, int *accepted);

/* a standard normal deviate (about 99 % of the draws: one xoshiro output, a compare, a multiply) */
static inline double rg_normal(uint64_t *s)
{
    for (;;) {
        const uint64_t b = rg_xoshiro_next(s);
        const unsigned i = (unsigned)(b & 0x7F);                    /* the layer: the low 7 bits */
        const double u = (double)((int64_t)b >> 10) * 0x1.0p-53;  /* in [-1, 1): the top 54 */
        if (fabs(u) < rg_zig.ratio[i])
            return u * rg_zig.x[i];
        int accepted;
        const double z = rg_normal_slow(s, i, u, &accepted);
        if (accepted)
            return z;
    }
}

/* two independent standard normal deviates */
static inline void rg_normal_pair(uint64_t *s, double *z1, double *z2)
{
    *z1 = rg_normal(s);
    *z2 = rg_normal(s);
}

/* a generator's state from / to its four float64 slots (bit patterns) */
static inline void rg_rng_get(uint64_t *s, const double *slots)
{
    memcpy(s, slots, 4 * sizeof(uint64_t));
}

static inline void rg_rng_put(const uint64_t *s, double *slots)
{
    memcpy(slots, s, 4 * sizeof(uint64_t));
}

#endif
