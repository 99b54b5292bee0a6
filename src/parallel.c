/*
 * parallel.c -- the parallel-for behind hbl_parallel (issue 13): the host's runner, or
 * hexbl's own POSIX threads pulling indices from a shared counter, or a plain loop.
 *
 * Threads are started per call and joined before it returns: hexbl keeps no pool and no
 * global state (a host that wants one passes its runner). The calling thread works too,
 * and a thread that cannot be started leaves its share to the others, so the call never
 * fails. Tasks must write only their own data; the order they run in is not defined.
 */
#include "hbl_internal.h"

#include <pthread.h>
#include <stdlib.h>

enum { MAX_THREADS = 256 };

typedef struct pool {
    pthread_mutex_t mu;
    int64_t next, n;
    hbl_task_fn fn;
    void *user;
} pool;

static void *work(void *arg)
{
    pool *p = arg;
    for (;;) {
        pthread_mutex_lock(&p->mu);
        int64_t i = p->next++;
        pthread_mutex_unlock(&p->mu);
        if (i >= p->n) break;
        p->fn(p->user, i);
    }
    return NULL;
}

int hbli_parallel_active(const hbl_parallel *par)
{
    return par && (par->run || par->threads > 1);
}

void hbli_parallel_for(const hbl_parallel *par, int64_t n, hbl_task_fn fn, void *user)
{
    if (n <= 0) return;
    if (par && par->run) {
        par->run(par->host, n, fn, user);
        return;
    }
    int64_t t = par && par->threads > 1 ? par->threads : 1;
    if (t > MAX_THREADS) t = MAX_THREADS;
    if (t > n) t = n;
    if (t <= 1) {
        for (int64_t i = 0; i < n; i++) fn(user, i);
        return;
    }
    pool p;
    p.next = 0;
    p.n = n;
    p.fn = fn;
    p.user = user;
    if (pthread_mutex_init(&p.mu, NULL) != 0) {
        for (int64_t i = 0; i < n; i++) fn(user, i);
        return;
    }
    pthread_t th[MAX_THREADS];
    int started = 0;
    for (int64_t k = 1; k < t; k++) {
        if (pthread_create(&th[started], NULL, work, &p) != 0) break;
        started++;
    }
    work(&p);
    for (int k = 0; k < started; k++) pthread_join(th[k], NULL);
    pthread_mutex_destroy(&p.mu);
}

/* ---- log lines of concurrent tasks ------------------------------------------------------ */

struct hbli_diag_share {
    pthread_mutex_t mu;
    hbl_diag *parent;
};

static void shared_log(void *user, int level, const char *line)
{
    hbli_diag_share *sh = user;
    pthread_mutex_lock(&sh->mu);
    if (sh->parent && sh->parent->log) sh->parent->log(sh->parent->log_user, level, line);
    pthread_mutex_unlock(&sh->mu);
}

hbli_diag_share *hbli_diag_share_new(hbl_diag *parent)
{
    hbli_diag_share *sh = malloc(sizeof *sh);
    if (!sh) return NULL;
    if (pthread_mutex_init(&sh->mu, NULL) != 0) {
        free(sh);
        return NULL;
    }
    sh->parent = parent;
    return sh;
}

void hbli_diag_share_child(hbli_diag_share *sh, hbl_diag *child)
{
    memset(child, 0, sizeof *child);
    if (sh->parent && sh->parent->log) {
        child->log = shared_log;
        child->log_user = sh;
    }
}

void hbli_diag_share_free(hbli_diag_share *sh)
{
    if (!sh) return;
    pthread_mutex_destroy(&sh->mu);
    free(sh);
}
