/*
 * rg_pool.c -- the kernel's thread pool (rg_pool.h).
 *
 * Workers are started on first use and kept: each waits on its own condition variable for a share,
 * runs it, and reports to the caller, which runs the last share itself and then waits for the rest.
 * One call uses the pool at a time (the busy lock); a call that finds it taken runs on its own thread.
 * Workers start with every signal blocked: signals go to the process's own threads (Python's main thread).
 */
#define _POSIX_C_SOURCE 200809L
#include <pthread.h>
#include <signal.h>

#include "rg_pool.h"

typedef struct {
    pthread_cond_t wake; /* a share was given */
    int has_share;       /* 1 from the caller's handing out a share to the worker's finishing it */
    rg_pool_work work;
    void *ctx;
    ptrdiff_t i0, i1;
} worker;

static struct {
    pthread_mutex_t busy;  /* held by the call that uses the workers */
    pthread_mutex_t lock;  /* guards what follows */
    pthread_cond_t done;   /* a worker finished its share */
    int pending;           /* shares of this call still running on workers */
    int nworkers;          /* workers started */
    worker w[RG_MAX_THREADS - 1];
} pool = {.busy = PTHREAD_MUTEX_INITIALIZER, .lock = PTHREAD_MUTEX_INITIALIZER, .done = PTHREAD_COND_INITIALIZER};

static pthread_once_t fork_once = PTHREAD_ONCE_INIT;

/* in a forked child only the forking thread exists: no workers, nothing held */
static void reset_in_child(void)
{
    pthread_mutex_init(&pool.busy, NULL);
    pthread_mutex_init(&pool.lock, NULL);
    pthread_cond_init(&pool.done, NULL);
    pool.pending = 0;
    pool.nworkers = 0;
}

static void register_fork_handler(void)
{
    pthread_atfork(NULL, NULL, reset_in_child);
}

static void *worker_main(void *arg)
{
    worker *me = arg;
    pthread_mutex_lock(&pool.lock);
    for (;;) {
        while (!me->has_share)
            pthread_cond_wait(&me->wake, &pool.lock);
        const rg_pool_work work = me->work;
        void *ctx = me->ctx;
        const ptrdiff_t i0 = me->i0, i1 = me->i1;
        pthread_mutex_unlock(&pool.lock);
        work(ctx, i0, i1);
        pthread_mutex_lock(&pool.lock);
        me->has_share = 0;
        if (--pool.pending == 0)
            pthread_cond_signal(&pool.done);
    }
    return NULL;
}

/* start workers up to `want` (pool.lock held); the number there is (more, if an earlier call wanted more) */
static int start_workers(int want)
{
    if (pool.nworkers >= want)
        return pool.nworkers;
    sigset_t all, before;
    sigfillset(&all);
    pthread_sigmask(SIG_BLOCK, &all, &before);   /* inherited by the workers started here */
    while (pool.nworkers < want) {
        worker *w = &pool.w[pool.nworkers];
        pthread_cond_init(&w->wake, NULL);
        w->has_share = 0;
        pthread_attr_t attr;
        pthread_t tid;
        int failed = pthread_attr_init(&attr) != 0;
        if (!failed) {
            pthread_attr_setdetachstate(&attr, PTHREAD_CREATE_DETACHED);
            failed = pthread_create(&tid, &attr, worker_main, w) != 0;
            pthread_attr_destroy(&attr);
        }
        if (failed) {
            pthread_cond_destroy(&w->wake);
            break;
        }
        ++pool.nworkers;
    }
    pthread_sigmask(SIG_SETMASK, &before, NULL);
    return pool.nworkers;
}

void rg_pool_run(rg_pool_work work, void *ctx, ptrdiff_t n, int threads)
{
    if (threads > RG_MAX_THREADS)
        threads = RG_MAX_THREADS;
    if ((ptrdiff_t)threads > n)
        threads = (int)n;
    if (threads <= 1 || pthread_once(&fork_once, register_fork_handler) != 0 ||
        pthread_mutex_trylock(&pool.busy) != 0) {
        if (n > 0)
            work(ctx, 0, n);
        return;
    }
    /* shares [n t / threads, n (t + 1) / threads); workers take the first ones, this thread the rest */
    pthread_mutex_lock(&pool.lock);
    const int started = start_workers(threads - 1);
    const int given = started < threads - 1 ? started : threads - 1;   /* (an earlier call may have started more) */
    for (int t = 0; t < given; ++t) {
        worker *w = &pool.w[t];
        w->work = work;
        w->ctx = ctx;
        w->i0 = n * t / threads;
        w->i1 = n * (t + 1) / threads;
        w->has_share = 1;
        pthread_cond_signal(&w->wake);
    }
    pool.pending = given;
    pthread_mutex_unlock(&pool.lock);
    /* (a share no worker could be had for runs here too) */
    work(ctx, n * given / threads, n);
    pthread_mutex_lock(&pool.lock);
    while (pool.pending > 0)
        pthread_cond_wait(&pool.done, &pool.lock);
    pthread_mutex_unlock(&pool.lock);
    pthread_mutex_unlock(&pool.busy);
}
