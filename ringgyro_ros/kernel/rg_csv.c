/*
 * rg_csv.c -- CSV text of numeric rows, the offline tools' writer (about 45 ns per value): printf's
 * %.9g and %.9f digits without printf (rg_csv.h).
 */
#include "rg_csv.h"

#include <math.h>
#include <string.h>


static double pow10_table[2 * 330 + 1]; /* 10^k for k in [-330, 330], filled at module init */

void rg_csv_init(void)
{
    for (int k = -330; k <= 330; ++k)
        pow10_table[k + 330] = pow(10.0, (double)k);
}

static inline double p10(int k)
{
    return (k >= -330 && k <= 330) ? pow10_table[k + 330] : pow(10.0, (double)k);
}

static char *put_uint(char *o, unsigned long long v, int min_digits)
{
    char buf[24];
    int n = 0;
    do {
        buf[n++] = (char)('0' + v % 10);
        v /= 10;
    } while (v || n < min_digits);
    while (n)
        *o++ = buf[--n];
    return o;
}

/* x times 10^(8 - e): its 9 significant digits as a number in [1e8, 1e9) (subnormals too) */
static inline double scale9(double x, int e)
{
    const int k = 8 - e;
    if (k > 300)
        return (x * 1e300) * p10(k - 300);
    return k >= 0 ? x * p10(k) : x / p10(-k);
}

/* x with 9 significant digits, as printf's %.9g would choose notation (trailing zeros cut) */
static char *put_sig9(char *o, double x)
{
    if (x != x) {
        memcpy(o, "nan", 3);
        return o + 3;
    }
    if (x < 0.0) {
        *o++ = '-';
        x = -x;
    }
    if (x == 0.0) {
        *o++ = '0';
        return o;
    }
    if (isinf(x)) {
        memcpy(o, "inf", 3);
        return o + 3;
    }
    /* decimal exponent from the binary one (frexp, no log10), corrected against the table */
    int e2;
    frexp(x, &e2);
    int e = (int)floor((double)(e2 - 1) * 0.30102999566398119521);
    if (x >= p10(e + 1))
        ++e;
    unsigned long long d = (unsigned long long)llround(scale9(x, e));
    if (d >= 1000000000ULL) {
        ++e;
        d = (unsigned long long)llround(scale9(x, e));
    } else if (d < 100000000ULL) {
        --e;
        d = (unsigned long long)llround(scale9(x, e));
    }
    if (d >= 1000000000ULL) { /* rounding carried to the next decade */
        d /= 10;
        ++e;
    }
    char dig[9];
    for (int i = 8; i >= 0; --i) {
        dig[i] = (char)('0' + d % 10);
        d /= 10;
    }
    int nd = 9;
    while (nd > 1 && dig[nd - 1] == '0')
        --nd;
    if (e >= -4 && e < 9) {
        if (e >= 0) {
            for (int i = 0; i <= e; ++i)
                *o++ = i < nd ? dig[i] : '0';
            if (nd > e + 1) {
                *o++ = '.';
                for (int i = e + 1; i < nd; ++i)
                    *o++ = dig[i];
            }
        } else {
            *o++ = '0';
            *o++ = '.';
            for (int i = 0; i < -e - 1; ++i)
                *o++ = '0';
            for (int i = 0; i < nd; ++i)
                *o++ = dig[i];
        }
        return o;
    }
    *o++ = dig[0];
    if (nd > 1) {
        *o++ = '.';
        for (int i = 1; i < nd; ++i)
            *o++ = dig[i];
    }
    *o++ = 'e';
    *o++ = e < 0 ? '-' : '+';
    return put_uint(o, (unsigned long long)(e < 0 ? -e : e), 2);
}

/* x with 9 decimals (%.9f) for |x| < 9e9; larger or non-finite values fall back to put_sig9 */
static char *put_fixed9(char *o, double x)
{
    if (!(fabs(x) < 9e9))
        return put_sig9(o, x);
    if (x < 0.0) {
        *o++ = '-';
        x = -x;
    }
    const long long v = llround(x * 1e9);
    o = put_uint(o, (unsigned long long)(v / 1000000000LL), 1);
    *o++ = '.';
    return put_uint(o, (unsigned long long)(v % 1000000000LL), 9);
}


/* one value in format fmt; names[k] (length name_len[k], k < nnames) for RG_FMT_NAME */
char *rg_csv_value(char *o, double x, int fmt, const char *const *names, const ptrdiff_t *name_len,
                   ptrdiff_t nnames)
{
    if (fmt == RG_FMT_NAME) {
        const ptrdiff_t k = (x >= 0.0 && x < (double)nnames) ? (ptrdiff_t)x : -1;
        if (k < 0) {
            *o++ = '?';
            return o;
        }
        memcpy(o, names[k], (size_t)name_len[k]);
        return o + name_len[k];
    }
    return fmt == RG_FMT_FIXED9 ? put_fixed9(o, x) : put_sig9(o, x);
}
