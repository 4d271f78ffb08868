/*
 * rg_csv.h -- CSV text of numbers (rg_csv.c).
 */
#ifndef RG_CSV_H
#define RG_CSV_H

#include <stddef.h>

enum { RG_FMT_SIG9 = 0, RG_FMT_FIXED9 = 1, RG_FMT_NAME = 2 };

/* the power-of-ten table; call once before writing */
void rg_csv_init(void);

/* x written at o in format fmt (9 significant digits as %.9g, 9 decimals as %.9f, or names[x]);
 * returns the end; at most 32 characters, or the name's length */
char *rg_csv_value(char *o, double x, int fmt, const char *const *names, const ptrdiff_t *name_len,
                   ptrdiff_t nnames);

#endif
