/*
 * rg_pool.h -- the kernel's thread pool: N independent items (rings) shared among threads.
 *
 * rg_pool_run(work, ctx, n, threads) calls work(ctx, i0, i1) on contiguous shares [i0, i1) of the n
 * items, at most `threads` of them at once, and returns when every share is done. The caller's thread
 * takes the last share; the others run on worker threads that are started on first use and then wait
 * for the next call (a call costs a wake-up, not a thread's start). Each item must depend on nothing
 * another item writes: then the results are those of one thread, bit for bit, whatever `threads` is.
 *
 * A call made while another is using the pool (two Python threads in the kernel at once), or one for
 * which a worker cannot be had, runs the remaining shares on the caller's thread: slower, the same
 * results. A forked child starts with no workers (pthread_atfork) and makes its own on first use.
 */
#ifndef RG_POOL_H
#define RG_POOL_H

#include <stddef.h>

/* the most threads one call may use (the caller's included) */
#define RG_MAX_THREADS 64

typedef void (*rg_pool_work)(void *ctx, ptrdiff_t i0, ptrdiff_t i1);

/* work over the items [0, n) in up to `threads` contiguous shares (threads < 1 counts as 1) */
void rg_pool_run(rg_pool_work work, void *ctx, ptrdiff_t n, int threads);

#endif
