/*
 * rg_rng.h -- the kernel's random numbers: xoshiro256** (D. Blackman and S. Vigna, "Scrambled linear
 * pseudorandom number generators", ACM TOMS 47 (2021) 36) and Marsaglia's polar method for normal
 * deviates. Each noise stream keeps its 4-word state in four float64 slots as uint64 bit patterns.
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

/* two independent standard normal deviates */
static inline void rg_normal_pair(uint64_t *s, double *z1, double *z2)
{
    double u, v, q;
    do {
        u = (double)(rg_xoshiro_next(s) >> 11) * 0x1.0p-52 - 1.0;
        v = (double)(rg_xoshiro_next(s) >> 11) * 0x1.0p-52 - 1.0;
        q = u * u + v * v;
    } while (q >= 1.0 || q == 0.0);
    const double f = sqrt(-2.0 * log(q) / q);
    *z1 = u * f;
    *z2 = v * f;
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
