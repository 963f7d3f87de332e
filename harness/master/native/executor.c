/* The master's native executor: runs the schedule that harness.master.schedule built, with the
 * same calls in the same order and the same floating-point operations as the Python loop
 * (harness/master/engine.py, actions.py, derivatives.py, recording.py), so both give
 * bit-identical results. Compiled with -ffp-contract=off: no fused multiply-add.
 *
 * Python binds everything (function pointers, handles, value references, buffers) once; this
 * file only walks arrays of actions. A span runs communication points until the run's end,
 * an event point (stepped, not yet resolved: Python applies the events, then calls
 * gs_finish_point), a full row buffer, or a point/wall-time limit; control then returns to
 * Python (rows to disk, progress, Ctrl-C).
 *
 * With a thread pool (gs_pool_create, `[simulation] threads` > 1) the calls of one level (calls
 * that touch neither the same instance nor the same memory: binding.levels) run on the pool's
 * threads, partitioned by their measured cost; each FMU sees the same calls with the same
 * values in the same order as on one thread, so the results are bit-identical. Calls of FMUs
 * not known to be safe to call from several threads are pinned to the calling thread. A point
 * without an event is one list (point_pl); between two pooled ones, the last level of the
 * first runs with the first level of the next as one level (wrap_pl, gs_span's `open`), so a
 * plant's point synchronizes the pool twice. GRIDSYNC_POOL_TRACE in the environment when a pool
 * starts keeps the pool's own timing per level (gs_pool_trace).
 */
#define _GNU_SOURCE
#include <linux/futex.h>
#include <math.h>
#include <pthread.h>
#include <signal.h>
#include <stddef.h>
#include <stdint.h>
#include <stdlib.h>
#include <sys/syscall.h>
#include <time.h>
#include <unistd.h>

#define EXPORT __attribute__((visibility("default")))

typedef int (*get_real_t)(void *, const unsigned *, size_t, double *);
typedef int (*set_real_t)(void *, const unsigned *, size_t, const double *);
typedef int (*get_int_t)(void *, const unsigned *, size_t, int *);
typedef int (*get_der_t)(void *, const unsigned *, size_t, const int *, double *);
typedef int (*set_der_t)(void *, const unsigned *, size_t, const int *, const double *);
typedef int (*do_step_t)(void *, double, double, int);

enum { GET_REAL = 0, SET_REAL = 1, GET_DER = 2, SET_DER = 3, GET_INT = 4 };

/* return codes of gs_span / gs_finish_point */
enum { GS_OK = 0, GS_DONE = 1, GS_EVENT = 2, GS_FULL = 3, GS_LIMIT = 4,
       GS_FMU_ERROR = -1, GS_LOOP = -2, GS_NONFINITE = -3 };

typedef struct {
    void *fn;
    void *handle;
    const unsigned *vrs;
    size_t n;
    const int *orders;          /* derivative calls: all 1 */
    double *ptr;                /* the FMU reads (set) or writes (get) n values here */
    /* before a set: dst[i] = srcbuf[src[i]] * a[i] + b[i] (a NULL: plain gather; b NULL: none) */
    const double *srcbuf;
    const intptr_t *src;        /* NULL: no copy */
    double *dst;
    const double *a;
    const double *b;
    int *ibuf;                  /* GET_INT: the FMU writes here, dst gets the doubles */
    int kind;
    int id;                     /* Python's index of this call (instance, function name) */
    int slot;                   /* GET_REAL: first slot in values, checked for finiteness; -1 no */
    int pad;
} gs_action;

typedef struct {
    int loop;                   /* 0 plain, 1 an algebraic loop */
    int torn0, ntorn, body0, nbody;
} gs_segment;

typedef struct {
    void *fn;
    void *handle;
    int id;
    int pad;
} gs_stepper;

typedef struct {
    gs_action *actions;         /* every action of every list below */
    gs_segment *segments;       /* value pass */
    int nsegments;
    gs_segment *dsegments;      /* derivative pass */
    int ndsegments;
    int jsets0, njsets, jgets0, njgets;      /* Jacobi lists (ranges of actions) */
    int jdsets0, njdsets, jdgets0, njdgets;
    int extras0, nextras;                    /* recording-only reads */
    gs_stepper *steppers;
    int nsteppers;
    int ncols;                  /* recorded row */
    const intptr_t *row_idx;
    const double *row_scale;    /* NULL: rows are values[row_idx] as they are */
    const double *row_offset;
    const double *values;
    double *times;              /* row buffer: times[cap], rows[cap][ncols] */
    double *rows;
    int row_cap;
    int pad;
    struct gs_pool *pool;       /* NULL: every call on the calling thread, in list order */
    struct gs_plist *plists;    /* the leveled lists below index into these */
    int nplists;
    int steppers_pl;            /* the steppers' list */
    const int *seg_pl;          /* per value segment: its list, -1 when run in order */
    const int *dseg_pl;         /* per derivative segment */
    int jsets_pl, jgets_pl, jdsets_pl, jdgets_pl;
    int point_pl;               /* a point's steppers, value and derivative passes as one list
                                 * (-1: none; used at points without an event) */
    int wrap_pl;                /* the point list's last level and its first as one level
                                 * (-1: none), run between two points on the pool: */
    int wrap_split;             /* its calls of rank < wrap_split are the earlier point's */
    int pad3;
    const int *wrap_from;       /* per wrap list position (chain heads): the point list's
                                 * heads of the same instance, in its last and first level
                                 * (-1: none), whose costs make the chain's */
} gs_program;

/* One list of calls (actions and steppers) in levels: the chains of a level are independent.
 * A chain is calls on one instance that run one after the other on one thread (consecutive
 * dependency levels fused: binding.fuse), so a level needs one synchronization, not one per
 * dependency level. Level l is positions level0[l] .. level0[l + 1] of `order`, chain by chain;
 * part / part0 say which thread runs which chain (written by partition). */
typedef struct gs_plist {
    int nlevels;
    int pad;
    const int *level0;          /* nlevels + 1 */
    const int *order;           /* per position: the task, an action (>= 0) or stepper -1 - task */
    const int *chain;           /* per position: at a chain's first call its length, else 0 */
    const int *rank;            /* per position: its place in the unfused level order */
    const int *pinned;          /* per position (chain heads): 1 = always on the calling thread */
    double *cost;               /* per chain head: its fastest point while calibrating (s) */
    double *cost_total;         /* per chain head: cost x points, summed over the calibrations */
    int *part;                  /* chain heads, level by level, thread by thread */
    int *part0;                 /* per level, nthreads + 2 offsets into part and the
                                 * chains per claim (partition) */
    int *spread;                /* per level: 1 = dispatch to the pool, 0 = run on the caller */
} gs_plist;

typedef struct {
    double time, grid_t0, step, eps, end, until;
    int64_t k;
    int events_on, has_event;
    double te;                  /* the next event's time (has_event) */
    int record, has_interval;
    double start, interval, next_out, same_point;
    int iterate, max_iterations;
    double tolerance;
    int jacobi, extrapolate, check_finite, nrows;
    double wall_limit;          /* s of wall time per span (<= 0: none) */
    int64_t points, max_points; /* points stepped in this call; the limit */
    double pause_at;            /* return once the time reaches this (progress reports) */
    int profile, pad2;          /* profile: add the wall time inside FMU calls to fmu_seconds */
    double fmu_seconds;
    /* the failure, when a call returns < 0 */
    int err_status, err_id, err_phase, err_segment;   /* phase 0: the step, 1: after it */
    int err_slot, err_derivative;
    double err_residual, t_from, t_to;
} gs_state;

static double wall_now(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

/* One action: its copy, the FMI call, the finiteness check. `fmu_s` (NULL: not timed) gets the
 * wall time of the call; on failure `status` / `slot` say which. */
static int call_action(const gs_action *x, int check_finite, int *status_out, int *slot_out,
                       double *fmu_s)
{
    int status;
    if (x->src != NULL) {
        const intptr_t *src = x->src;
        double *dst = x->dst;
        const double *sb = x->srcbuf;
        if (x->a == NULL) {
            for (size_t i = 0; i < x->n; i++) dst[i] = sb[src[i]];
        } else if (x->b == NULL) {
            for (size_t i = 0; i < x->n; i++) dst[i] = sb[src[i]] * x->a[i];
        } else {
            for (size_t i = 0; i < x->n; i++) {
                double v = sb[src[i]] * x->a[i];
                dst[i] = v + x->b[i];
            }
        }
    }
    double t0 = fmu_s != NULL ? wall_now() : 0.0;
    switch (x->kind) {
    case GET_REAL:
        status = ((get_real_t)x->fn)(x->handle, x->vrs, x->n, x->ptr);
        break;
    case SET_REAL:
        status = ((set_real_t)x->fn)(x->handle, x->vrs, x->n, x->ptr);
        break;
    case GET_DER:
        status = ((get_der_t)x->fn)(x->handle, x->vrs, x->n, x->orders, x->ptr);
        break;
    case SET_DER:
        status = ((set_der_t)x->fn)(x->handle, x->vrs, x->n, x->orders, x->ptr);
        break;
    default: /* GET_INT */
        status = ((get_int_t)x->fn)(x->handle, x->vrs, x->n, x->ibuf);
        if (status <= 1)
            for (size_t i = 0; i < x->n; i++) x->dst[i] = (double)x->ibuf[i];
        break;
    }
    if (fmu_s != NULL) *fmu_s += wall_now() - t0;
    if (status > 1) {
        *status_out = status;
        return GS_FMU_ERROR;
    }
    if (x->kind == GET_REAL && x->slot >= 0 && check_finite) {
        for (size_t i = 0; i < x->n; i++) {
            if (!isfinite(x->ptr[i])) {
                *slot_out = x->slot + (int)i;
                return GS_NONFINITE;
            }
        }
    }
    return GS_OK;
}

static int run_actions(const gs_action *acts, int first, int count, gs_state *s)
{
    for (int j = first; j < first + count; j++) {
        int r = call_action(&acts[j], s->check_finite, &s->err_status, &s->err_slot,
                            s->profile ? &s->fmu_seconds : NULL);
        if (r) {
            s->err_id = acts[j].id;
            return r;
        }
    }
    return GS_OK;
}

/* ======================================================================== the thread pool */
#define GS_MAX_THREADS 64
/* A period of the pool: CALIBRATE_POINTS points with every chain timed (on the calling thread,
 * in level order; a chain's cost is its fastest of them: a call the machine preempted does not
 * count), then the partition; with `adaptive`, MEASURE_POINTS points alternately in
 * order and on the pool (blocks of MEASURE_BLOCK, so that a change of the machine's load hits
 * both alike), their wall times compared: the rest of the period (CALIBRATE_EVERY points; an
 * FMU's cost changes, e.g. through a fault, and so does the load) runs the faster way. While
 * the pool loses, the period doubles (to CALIBRATE_MOST): measuring costs the slow half. */
#define CALIBRATE_POINTS 8
#define MEASURE_POINTS 256
#define MEASURE_BLOCK 16
#define MEASURE_EARLY 32        /* ... ended after this many points when the pool is clearly */
#define MEASURE_CLEAR 1.25      /* slower: by this factor (a busy machine: often 2-4) */
#define MEASURE_EARLY_WIN 64    /* ... and after this many when the pool is clearly faster */
#define MEASURE_SKIP 3          /* measurements skipped after the pool won by MEASURE_CLEAR */
#define CALIBRATE_EVERY 4096
#define CALIBRATE_MOST (16 * CALIBRATE_EVERY)   /* the period doubles while the pool loses */
/* A waiting thread spins SPIN_SLACK times the longest stretch of levels run on the caller
 * alone (the network's calls between the converters' levels), at most SPIN_MOST seconds: a
 * futex wake-up costs tens of microseconds on a busy machine, more than most such stretches. */
#define SPIN_SLACK 2.0
#define SPIN_MOST 200e-6
enum { PH_CALIBRATE, PH_MEASURE, PH_RUN };

#define LOAD(x) __atomic_load_n((x), __ATOMIC_SEQ_CST)
#define STORE(x, v) __atomic_store_n((x), (v), __ATOMIC_SEQ_CST)
#define ADD(x, v) __atomic_add_fetch((x), (v), __ATOMIC_SEQ_CST)

typedef struct {
    int code, pos, status, id, slot, phase;    /* pos: the failing call's rank; phase 0: a step */
} gs_err;

/* The pool's own timing (GRIDSYNC_POOL_TRACE in the environment when the pool is created; off:
 * one predictable branch per level): per level index of the lists run, summed over the run. */
#define TR_LEVELS 16
enum { TR_POOLED,       /* times the level ran on the pool */
       TR_SETUP,        /* caller: publishing the job (claims, futex wake when a worker sleeps) */
       TR_OWN,          /* caller: its pinned chains and its claims */
       TR_SPIN,         /* caller: waiting for the others, spinning */
       TR_SLEEP,        /* caller: waiting for the others, asleep (and its count) */
       TR_NSLEEP,
       TR_CALLER_CHAINS,
       TR_WAKE,         /* worker: from the job's publication to its first claim */
       TR_WORK,         /* worker: claiming and running */
       TR_WORKER_CHAINS,
       TR_WORKER_SLEPT, /* worker: jobs it was asleep for */
       TR_LAG,          /* caller's wait that was the worker finishing after the caller */
       TR_SERIAL,       /* the level run on the caller alone (its count: TR_NSERIAL) */
       TR_NSERIAL,
       TR_IDLE,         /* worker: from its last claims to this job's publication (> 0 only) */
       TR_IDLE_LONG,    /* ... the jobs it had waited more than 50 us for */
       TR_FIELDS };

/* The job is one level: the caller runs its pinned calls, then every thread (the caller too)
 * claims the calls of its own share a few at a time (the partition keeps an instance on the
 * same thread from point to point: its state stays in that core's cache), in partition's
 * order, then those left in the others' shares (claim_calls). A thread that wakes late finds its share taken and costs
 * the caller nothing: only a call in progress is ever waited for. */
typedef struct gs_pool {
    int nthreads;
    int started;
    pthread_t threads[GS_MAX_THREADS];
    struct gs_worker { struct gs_pool *pool; int index; } workers[GS_MAX_THREADS];
    uint32_t gen;               /* futex: a new job (the workers sleep on it) */
    uint32_t done;              /* futex: claimed calls of the job finished (the caller waits) */
    int sleepers, waiting, quit;
    uint32_t jobs;
    double spin_s;              /* how long a waiting thread spins before it sleeps */
    double spin_least;          /* spin_s at least (the longest serial stretch sets it above) */
    double dispatch_s;          /* a level goes to the pool only when that saves more per point */
    /* per thread's share, job << 32 | calls << 16 | next: a call is claimed by moving `next`
     * on, and only while the word still names the job (its fields were written before it) */
    uint64_t claim[GS_MAX_THREADS][8];
    const gs_program *p;
    const gs_plist *pl;
    int level, check_finite, profile;
    uint32_t total;             /* calls of the job's shares */
    uint32_t chunk;             /* chains per claim (the level's: partition) */
    double t, h;
    int err_lock, pad2;
    gs_err err;                 /* the failure at the lowest position of the job */
    double fmu_s[GS_MAX_THREADS][8];   /* profile: time inside FMU calls, per thread (padded) */
    int calibrating;            /* > 0: every call is timed, on the caller (PH_CALIBRATE) */
    int phase, adaptive, pooled;     /* pooled: the levels with spread go to the pool */
    int64_t left;               /* points left in the phase */
    double last_tick, measured[2];   /* wall of the points measured in order / on the pool */
    int64_t samples[2];
    int64_t points_pooled, points_all;
    int64_t points_wrapped;     /* points whose first level ran with the last one's (wrap) */
    int any_spread;             /* the partition sends at least one level to the pool */
    int64_t period;             /* points from one calibration to the next */
    int64_t calibrated;         /* points timed call by call, in all (cost_total's) */
    int skip, measuring;        /* measurements still to skip; this period measured */
    int trace, tlevel;          /* GRIDSYNC_POOL_TRACE set: the figures below are kept (the
                                 * job's at tr[tlevel]) */
    double bumped;              /* trace: when the caller published the job */
    double worker_end;          /* trace: when a worker last finished its claims */
    double tr[TR_LEVELS][TR_FIELDS];   /* trace: per level of a list, summed (gs_pool_trace) */
} gs_pool;

#define CLAIM_MAX 0xFFFF        /* calls per level a pool can take (more: the level runs in order) */
#define CLAIM_S 1e-6            /* s of calls per claim of a thread (partition's chunk) */

static void futex_wait(uint32_t *word, uint32_t value)
{
    syscall(SYS_futex, word, FUTEX_WAIT_PRIVATE, value, NULL, NULL, 0);
}

static void futex_wake(uint32_t *word, int n)
{
    syscall(SYS_futex, word, FUTEX_WAKE_PRIVATE, n, NULL, NULL, 0);
}

static inline void cpu_relax(void)
{
#if defined(__x86_64__) || defined(__i386__)
    __builtin_ia32_pause();
#elif defined(__aarch64__)
    __asm__ __volatile__("yield");
#endif
}

/* Spin until *word != value or spin_s seconds passed; returns whether it changed. A gap of
 * more than PREEMPTED between two looks at the clock was this thread not running (the machine's
 * other load took the core): it does not count, so a preempted thread spins on when it runs
 * again instead of going to sleep and costing the caller a futex wake-up. */
#define PREEMPTED 20e-6
static int spin_while(uint32_t *word, uint32_t value, double spin_s)
{
    double until = 0.0, last = 0.0;
    for (int n = 1;; n++) {
        if (LOAD(word) != value) return 1;
        cpu_relax();
        if ((n & 63) == 0) {
            double now = wall_now();
            if (until == 0.0) until = now + spin_s;
            else if (now - last > PREEMPTED) until += now - last;
            else if (now > until) return 0;
            last = now;
        }
    }
}

static int run_one(const gs_program *p, const gs_plist *pl, int pos, double t, double h,
                   int check_finite, double *fmu_s, gs_err *e)
{
    int task = pl->order[pos];
    if (task < 0) {
        const gs_stepper *x = &p->steppers[-1 - task];
        double t0 = fmu_s != NULL ? wall_now() : 0.0;
        int status = ((do_step_t)x->fn)(x->handle, t, h, 1);
        if (fmu_s != NULL) *fmu_s += wall_now() - t0;
        if (status > 1) {
            e->code = GS_FMU_ERROR, e->status = status, e->id = x->id, e->pos = pl->rank[pos];
            e->phase = 0;
            return GS_FMU_ERROR;
        }
        return GS_OK;
    }
    const gs_action *x = &p->actions[task];
    int r = call_action(x, check_finite, &e->status, &e->slot, fmu_s);
    if (r) e->code = r, e->id = x->id, e->pos = pl->rank[pos], e->phase = 1;
    return r;
}

/* The chain that starts at position `pos`, in order; it stops at its first failure. */
static int run_task(const gs_program *p, const gs_plist *pl, int pos, double t, double h,
                    int check_finite, double *fmu_s, gs_err *e)
{
    int end = pos + pl->chain[pos];
    for (int k = pos; k < end; k++) {
        int r = run_one(p, pl, k, t, h, check_finite, fmu_s, e);
        if (r) return r;
    }
    return GS_OK;
}

static void record_error(gs_pool *P, const gs_err *e)
{
    while (__atomic_exchange_n(&P->err_lock, 1, __ATOMIC_ACQUIRE)) cpu_relax();
    if (!P->err.code || e->pos < P->err.pos) P->err = *e;
    __atomic_store_n(&P->err_lock, 0, __ATOMIC_RELEASE);
}

/* Claim and run chains of the current job until none is left (thread i): its own share from
 * the front, then the others' from the back (so a share's owner and a thief meet in its
 * middle, and the owner keeps the instances it ran at the last point, in its core's cache),
 * `chunk` chains per claim (one atomic per ~1 us of calls, not one per converter's 50 ns
 * derivative set). The chains run are counted once per job, not one atomic add per chain. */
static uint32_t claim_calls(gs_pool *P, int i)
{
    uint32_t ran = 0, job = 0, total = 0;
    for (int d = 0; d < P->nthreads; d++) {
        int j = (i + d) % P->nthreads;
        uint64_t *word = &P->claim[j][0];
        for (;;) {
            uint64_t w = LOAD(word);
            uint32_t n = (uint32_t)(w >> 16) & CLAIM_MAX, next = (uint32_t)w & CLAIM_MAX;
            if (next >= n) break;
            const gs_program *p = P->p;
            const gs_plist *pl = P->pl;
            int level = P->level, check_finite = P->check_finite, profile = P->profile;
            uint32_t t_total = P->total, chunk = P->chunk;
            double t = P->t, h = P->h;
            uint32_t first, last;               /* the chains claimed: first .. last - 1 */
            uint64_t mine;
            if (d == 0) {
                first = next, last = n - next > chunk ? next + chunk : n;
                mine = (w & ~(uint64_t)CLAIM_MAX) | last;
            } else {
                last = n, first = n - next > chunk ? n - chunk : next;
                mine = (w & ~((uint64_t)CLAIM_MAX << 16)) | ((uint64_t)first << 16);
            }
            if (!__atomic_compare_exchange_n(word, &w, mine, 0, __ATOMIC_SEQ_CST,
                                             __ATOMIC_SEQ_CST))
                continue;
            if ((uint32_t)(w >> 32) != job) {       /* cannot happen with ran > 0: see below */
                job = (uint32_t)(w >> 32), total = t_total;
            }
            const int *off = pl->part0 + (size_t)level * (size_t)(P->nthreads + 3);
            for (uint32_t c = first; c < last; c++) {
                gs_err e;
                e.code = 0;
                if (run_task(p, pl, pl->part[off[1 + j] + (int)c], t, h, check_finite,
                             profile ? &P->fmu_s[i][0] : NULL, &e))
                    record_error(P, &e);
            }
            ran += last - first;
        }
    }
    /* the job cannot end (nor a next one start) before this add: claimed chains all belong to it */
    if (ran && ADD(&P->done, ran) == total && LOAD(&P->waiting)) futex_wake(&P->done, 1);
    return ran;
}

static double spin_of(gs_pool *P)
{
    double v;
    __atomic_load(&P->spin_s, &v, __ATOMIC_RELAXED);
    return v;
}

static void *worker(void *arg)
{
    gs_pool *P = ((struct gs_worker *)arg)->pool;
    int i = ((struct gs_worker *)arg)->index;
    uint32_t seen = 0;
    double ended = 0.0;                 /* trace: when its last claims ended */
    for (;;) {
        int slept = 0;
        if (!spin_while(&P->gen, seen, spin_of(P))) {
            slept = 1;
            for (;;) {
                ADD(&P->sleepers, 1);
                if (LOAD(&P->gen) == seen) futex_wait(&P->gen, seen);
                ADD(&P->sleepers, -1);
                if (LOAD(&P->gen) != seen) break;
            }
        }
        seen = LOAD(&P->gen);
        if (LOAD(&P->quit)) return NULL;
        if (!P->trace) {
            claim_calls(P, i);
            continue;
        }
        double t0 = wall_now(), bumped;
        __atomic_load(&P->bumped, &bumped, __ATOMIC_ACQUIRE);
        int level = P->tlevel;
        uint32_t ran = claim_calls(P, i);
        double t1 = wall_now();
        if (ran && level < TR_LEVELS) {        /* only a worker that took part writes these */
            double *tr = P->tr[level];
            tr[TR_WAKE] += t0 - bumped, tr[TR_WORK] += t1 - t0;
            tr[TR_WORKER_CHAINS] += ran, tr[TR_WORKER_SLEPT] += slept;
            if (ended > 0.0 && bumped > ended) {
                tr[TR_IDLE] += bumped - ended;
                tr[TR_IDLE_LONG] += bumped - ended > 50e-6;
            }
            ended = t1;
            __atomic_store(&P->worker_end, &t1, __ATOMIC_RELEASE);
        }
    }
}

/* Level l of pl on the pool (this thread among it); the failure reported is the one of the
 * lowest rank, as when the level runs unfused in order. */
static int run_level_pooled(const gs_program *p, const gs_plist *pl, int l, int tl, double t,
                            double h, gs_state *s, int *phase, int *rank)
{
    gs_pool *P = p->pool;
    int T = P->nthreads;
    const int *off = pl->part0 + (size_t)l * (size_t)(T + 3);
    uint32_t n = (uint32_t)(off[T + 1] - off[1]);
    P->p = p, P->pl = pl, P->level = l, P->tlevel = tl, P->t = t, P->h = h, P->total = n;
    P->chunk = off[T + 2] > 0 ? (uint32_t)off[T + 2] : 1;
    P->check_finite = s->check_finite, P->profile = s->profile;
    P->err.code = 0;
    STORE(&P->done, 0);
    P->jobs += 1;
    for (int j = 0; j < T; j++)
        STORE(&P->claim[j][0], ((uint64_t)P->jobs << 32) |
                               ((uint64_t)(off[2 + j] - off[1 + j]) << 16));
    double t0 = 0.0, t1 = 0.0, t2 = 0.0, t3 = 0.0;
    int slept = 0;
    if (P->trace) {
        t0 = wall_now();
        double zero = 0.0;
        __atomic_store(&P->worker_end, &zero, __ATOMIC_RELAXED);
        __atomic_store(&P->bumped, &t0, __ATOMIC_RELEASE);
    }
    ADD(&P->gen, 1);
    if (LOAD(&P->sleepers)) futex_wake(&P->gen, GS_MAX_THREADS);
    if (P->trace) t1 = wall_now();
    uint32_t mine = 0;
    for (int k = off[0]; k < off[1]; k++) {           /* the pinned chains, here */
        gs_err e;
        e.code = 0;
        if (run_task(p, pl, pl->part[k], t, h, s->check_finite,
                     s->profile ? &P->fmu_s[0][0] : NULL, &e))
            record_error(P, &e);
    }
    mine += claim_calls(P, 0);
    if (P->trace) t2 = t3 = wall_now();
    for (;;) {
        uint32_t v = LOAD(&P->done);
        if (v == n) break;
        if (spin_while(&P->done, v, P->spin_s)) continue;
        if (P->trace) t3 = wall_now();
        slept = 1;
        STORE(&P->waiting, 1);
        while ((v = LOAD(&P->done)) != n) futex_wait(&P->done, v);
        STORE(&P->waiting, 0);
        break;
    }
    if (P->trace && tl < TR_LEVELS) {
        double t4 = wall_now(), *tr = P->tr[tl], wend;
        if (!slept) t3 = t4;
        __atomic_load(&P->worker_end, &wend, __ATOMIC_ACQUIRE);
        tr[TR_POOLED] += 1, tr[TR_SETUP] += t1 - t0, tr[TR_OWN] += t2 - t1;
        tr[TR_SPIN] += t3 - t2, tr[TR_SLEEP] += t4 - t3, tr[TR_NSLEEP] += slept;
        tr[TR_CALLER_CHAINS] += (double)(off[1] - off[0]) + mine;
        if (wend > t2) tr[TR_LAG] += wend - t2;
    }
    if (s->profile)
        for (int i = 0; i < P->nthreads; i++) s->fmu_seconds += P->fmu_s[i][0], P->fmu_s[i][0] = 0.0;
    if (!P->err.code) return GS_OK;
    s->err_status = P->err.status;
    s->err_id = P->err.id;
    s->err_slot = P->err.slot;
    if (phase != NULL) *phase = P->err.phase;
    if (rank != NULL) *rank = P->err.pos;
    return P->err.code;
}

/* Levels from .. to - 1 of the list in order, each on the pool or here chain by chain; a
 * failure ends the level's chain, the level's other chains still run and the lowest rank is
 * reported (as from the pool). `phase` (NULL: not asked) gets the failure's phase (0: a step,
 * 1: after), `rank` (NULL: not asked) its rank. */
static int run_levels(const gs_program *p, int index, int from, int to, double t, double h,
                      gs_state *s, int *phase, int *rank)
{
    gs_pool *P = p->pool;
    gs_plist *pl = &p->plists[index];
    for (int l = from; l < to; l++) {
        int a = pl->level0[l], b = pl->level0[l + 1];
        if (a == b) continue;
        int tl = index == p->wrap_pl ? TR_LEVELS - 1 : l;       /* the trace's slot */
        if (P->pooled && pl->spread[l]) {
            int r = run_level_pooled(p, pl, l, tl, t, h, s, phase, rank);
            if (r) return r;
            continue;
        }
        gs_err first;
        first.code = 0;
        int traced = P->trace && P->pooled && !P->calibrating && tl < TR_LEVELS;
        double ts = traced ? wall_now() : 0.0;
        for (int pos = a; pos < b; pos += pl->chain[pos]) {
            gs_err e;
            double t0 = P->calibrating > 0 ? wall_now() : 0.0;
            int r = run_task(p, pl, pos, t, h, s->check_finite,
                             s->profile ? &s->fmu_seconds : NULL, &e);
            if (P->calibrating > 0) {
                double d = wall_now() - t0;
                if (d < pl->cost[pos]) pl->cost[pos] = d;
            }
            if (r && (!first.code || e.pos < first.pos)) first = e;
        }
        if (traced) {
            P->tr[tl][TR_SERIAL] += wall_now() - ts;
            P->tr[tl][TR_NSERIAL] += 1;
        }
        if (first.code) {
            s->err_status = first.status, s->err_id = first.id, s->err_slot = first.slot;
            if (phase != NULL) *phase = first.phase;
            if (rank != NULL) *rank = first.pos;
            return first.code;
        }
    }
    return GS_OK;
}

static int run_plist(const gs_program *p, int index, double t, double h, gs_state *s,
                     int *phase)
{
    return run_levels(p, index, 0, p->plists[index].nlevels, t, h, s, phase, NULL);
}

typedef struct { double cost; int pos, pad; } gs_item;

static int by_cost(const void *a, const void *b)
{
    const gs_item *x = a, *y = b;
    if (x->cost != y->cost) return x->cost > y->cost ? -1 : 1;
    return x->pos - y->pos;
}

/* Each level's layout for the pool (nthreads + 2 offsets, then the chains per claim: about
 * CLAIM_S of calls): its pinned chains (the caller's),
 * then each thread's share of the others, in the order they are claimed in. The chains that
 * are large against a thread's share (the network's step) are dealt first, costliest first to
 * the least loaded thread; the many small ones (the converters') then fill the threads up to
 * an equal load in list order, so that each thread's converters are a contiguous run: their
 * slots in the shared buffers (values, their inputs' copies) are then written by one core, not
 * by both in turn in every cache line. A level goes to the pool when that schedule saves at
 * least dispatch_s per point against running it in order. */
static void partition(int nthreads, gs_plist *pl, double dispatch_s)
{
    int n = pl->level0[pl->nlevels];
    gs_item *items = malloc(sizeof(gs_item) * (size_t)(n > 0 ? n : 1));
    int *owner = malloc(sizeof(int) * (size_t)(n > 0 ? n : 1));
    if (items == NULL || owner == NULL) {                 /* no partition: all on the caller */
        for (int l = 0; l < pl->nlevels; l++) pl->spread[l] = 0;
        free(items), free(owner);
        return;
    }
    double load[GS_MAX_THREADS];
    for (int l = 0; l < pl->nlevels; l++) {
        int a = pl->level0[l], b = pl->level0[l + 1], m = 0, k = a;
        double total = 0.0;
        for (int t = 0; t < nthreads; t++) load[t] = 0.0;
        for (int pos = a; pos < b; pos += pl->chain[pos]) {
            double c = isfinite(pl->cost[pos]) ? pl->cost[pos] : 0.0;
            total += c;
            if (pl->pinned[pos]) {
                pl->part[k++] = pos;
                load[0] += c;
            } else {
                items[m].cost = c, items[m].pos = pos, m++;
            }
        }
        int *off = pl->part0 + (size_t)l * (size_t)(nthreads + 3);
        off[0] = a;
        /* large: more than a quarter of a thread's share, dealt first (`sorted`: the large
         * ones' indices by cost; items stay in list order); owner[j]: item j's thread */
        double large = 0.25 * total / nthreads, small = 0.0;
        int nlarge = 0;
        for (int j = 0; j < m; j++) owner[j] = -1;
        gs_item *sorted = malloc(sizeof(gs_item) * (size_t)(m > 0 ? m : 1));
        if (sorted == NULL) {
            for (int q = 0; q < pl->nlevels; q++) pl->spread[q] = 0;
            free(items), free(owner);
            return;
        }
        for (int j = 0; j < m; j++) {
            if (items[j].cost > large) sorted[nlarge].cost = items[j].cost, sorted[nlarge++].pos = j;
            else small += items[j].cost;
        }
        qsort(sorted, (size_t)nlarge, sizeof(gs_item), by_cost);
        for (int q = 0; q < nlarge; q++) {
            int best = 0;
            for (int t = 1; t < nthreads; t++) if (load[t] < load[best]) best = t;
            load[best] += sorted[q].cost + 1e-12;          /* equal costs dealt in turn */
            owner[sorted[q].pos] = best;
        }
        free(sorted);
        /* the small ones in list order: thread t takes them while the midpoint of the next
         * one is below its equal share, the last thread what is left */
        double level_s = 0.0;
        for (int t = 0; t < nthreads; t++) level_s += load[t];
        double share = (level_s + small) / nthreads;
        int t = 0;
        for (int j = 0; j < m; j++) {
            if (owner[j] >= 0) continue;
            while (t < nthreads - 1 && load[t] + 0.5 * items[j].cost > share) t++;
            owner[j] = t;
            load[t] += items[j].cost;
        }
        for (int u = 0; u < nthreads; u++) {          /* the large first, then the run */
            off[1 + u] = k;
            for (int j = 0; j < m; j++)
                if (owner[j] == u && items[j].cost > large) pl->part[k++] = items[j].pos;
            for (int j = 0; j < m; j++)
                if (owner[j] == u && !(items[j].cost > large)) pl->part[k++] = items[j].pos;
        }
        off[nthreads + 1] = k;
        /* chains per claim: about CLAIM_S of the small ones' calls, at most an eighth of a
         * share (a thread preempted holding a claim holds the others up) */
        int nsmall = m - nlarge;
        double mean = nsmall > 0 ? small / nsmall : 0.0;
        int chunk = mean > 0.0 ? (int)(CLAIM_S / mean) : 1;
        int eighth = nsmall / (8 * nthreads);
        if (chunk > eighth) chunk = eighth;
        off[nthreads + 2] = chunk < 1 ? 1 : chunk;
        double most = 0.0;
        for (int u = 0; u < nthreads; u++) if (load[u] > most) most = load[u];
        pl->spread[l] = m >= 1 && m <= CLAIM_MAX && k - a >= 2 && total - most >= dispatch_s;
    }
    free(items), free(owner);
}

static void set_phase(const gs_program *p, int phase)
{
    gs_pool *P = p->pool;
    P->phase = phase;
    P->calibrating = phase == PH_CALIBRATE;
    P->last_tick = 0.0;
    switch (phase) {
    case PH_CALIBRATE:
        for (int i = 0; i < p->nplists; i++) {
            gs_plist *pl = &p->plists[i];
            for (int pos = 0; pos < pl->level0[pl->nlevels]; pos++) pl->cost[pos] = INFINITY;
        }
        P->pooled = 0, P->left = CALIBRATE_POINTS;
        break;
    case PH_MEASURE:
        P->measuring = 1;
        P->pooled = 0, P->left = MEASURE_POINTS;
        P->measured[0] = P->measured[1] = 0.0, P->samples[0] = P->samples[1] = 0;
        break;
    default: {          /* PH_RUN: pooled unless measured slower (no measure: the costs' word) */
        if (P->adaptive && P->any_spread) {
            P->pooled = !(P->samples[0] > 0 && P->samples[1] > 0 &&
                          P->measured[1] / (double)P->samples[1] >=
                          P->measured[0] / (double)P->samples[0]);
            /* measuring costs the slower way's half of MEASURE_POINTS: rarer while it loses */
            P->period = P->pooled ? CALIBRATE_EVERY
                                  : (P->period * 2 < CALIBRATE_MOST ? P->period * 2 : CALIBRATE_MOST);
            /* and the next few calibrations skip it after a clear win (its serial half costs
             * 2-3 % of the points; the costs are still timed and dealt again every period) */
            if (P->measuring)
                P->skip = P->measuring == 1 && P->pooled && P->samples[0] > 0 && P->samples[1] > 0 &&
                          P->measured[0] / (double)P->samples[0] >=
                          MEASURE_CLEAR * P->measured[1] / (double)P->samples[1] ? MEASURE_SKIP : 0;
        } else {
            P->pooled = P->any_spread;
            P->period = CALIBRATE_EVERY;
        }
        int64_t used = CALIBRATE_POINTS + (P->measuring ? MEASURE_POINTS : 0);
        P->measuring = 0;
        P->left = P->period > used ? P->period - used : 1;
    }
    }
}

/* After each point: the wall time since the last one (within a span) for the measurement,
 * the phase counted down. */
static void pool_tick(const gs_program *p)
{
    gs_pool *P = p->pool;
    P->points_all += 1;
    P->points_pooled += P->pooled && P->any_spread;
    if (P->phase == PH_MEASURE) {
        double now = wall_now();
        int k = P->pooled;
        if (P->last_tick > 0.0) P->measured[k] += now - P->last_tick, P->samples[k] += 1;
        P->last_tick = now;
    }
    if (--P->left > 0) {
        if (P->phase != PH_MEASURE || P->left % MEASURE_BLOCK != 0) return;
        /* a clear loss after MEASURE_EARLY points ends the measurement (its slow half costs),
         * so does a clear win after MEASURE_EARLY_WIN (then no measurement is skipped) */
        int64_t seen = MEASURE_POINTS - P->left;
        double in_order = P->samples[0] > 0 ? P->measured[0] / (double)P->samples[0] : 0.0;
        double pooled = P->samples[1] > 0 ? P->measured[1] / (double)P->samples[1] : 0.0;
        int lost = seen >= MEASURE_EARLY && in_order > 0 && pooled > MEASURE_CLEAR * in_order;
        int won = seen >= MEASURE_EARLY_WIN && pooled > 0 && in_order > MEASURE_CLEAR * pooled;
        if (!lost && !won) {
            P->pooled = !P->pooled;
            P->last_tick = 0.0;         /* the first point of a block belongs to neither */
            return;
        }
        if (won) P->measuring = 2;      /* ended early: PH_RUN skips no measurement */
    }
    switch (P->phase) {
    case PH_CALIBRATE: {
        P->any_spread = 0;
        double serial = 0.0;
        if (p->wrap_pl >= 0) {      /* the wrap list runs only pooled: its chains' costs are the
                                     * point list's chains it joins */
            gs_plist *w = &p->plists[p->wrap_pl];
            const gs_plist *pt = &p->plists[p->point_pl];
            for (int pos = 0; pos < w->level0[w->nlevels]; pos++) {
                double c = 0.0;
                int known = 0;
                for (int j = 0; j < 2; j++) {
                    int from = p->wrap_from[2 * pos + j];
                    if (from >= 0 && isfinite(pt->cost[from])) c += pt->cost[from], known = 1;
                }
                w->cost[pos] = known ? c : INFINITY;
            }
        }
        for (int i = 0; i < p->nplists; i++) {
            gs_plist *pl = &p->plists[i];
            partition(P->nthreads, pl, P->dispatch_s);
            if (i == p->wrap_pl) continue;              /* its costs are counted above */
            for (int pos = 0; pos < pl->level0[pl->nlevels]; pos++)
                if (isfinite(pl->cost[pos])) pl->cost_total[pos] += pl->cost[pos] * CALIBRATE_POINTS;
            /* the longest stretch of levels on the caller between two on the pool */
            double run = 0.0;
            for (int l = 0; l < pl->nlevels; l++) {
                P->any_spread |= pl->spread[l];
                if (pl->spread[l]) {
                    run = 0.0;
                    continue;
                }
                for (int pos = pl->level0[l]; pos < pl->level0[l + 1]; pos++)
                    if (isfinite(pl->cost[pos])) run += pl->cost[pos];
                if (run > serial) serial = run;
            }
        }
        P->calibrated += CALIBRATE_POINTS;
        /* the pool's threads spin through such a stretch rather than sleep and be woken */
        double spin = SPIN_SLACK * serial;
        spin = spin < P->spin_least ? P->spin_least : spin > SPIN_MOST ? SPIN_MOST : spin;
        __atomic_store(&P->spin_s, &spin, __ATOMIC_RELAXED);     /* the workers read it */
        if (P->adaptive && P->any_spread && P->skip > 0 && P->samples[0] > 0 && P->samples[1] > 0) {
            P->skip -= 1;
            set_phase(p, PH_RUN);           /* the last measurement's word stands */
        } else {
            set_phase(p, P->adaptive && P->any_spread ? PH_MEASURE : PH_RUN);
        }
        break;
    }
    case PH_MEASURE: set_phase(p, PH_RUN); break;
    default: set_phase(p, PH_CALIBRATE);
    }
}

/* points stepped in all, on the pool (the levels that go to it), timed call by call (the
 * plists' cost_total); the spin (ns); points wrapped (their first level joined the last
 * point's last: gs_span) */
EXPORT void gs_pool_stats(const gs_pool *P, int64_t *out)
{
    out[4] = P->points_wrapped;
    out[0] = P->points_all;
    out[1] = P->points_pooled;
    out[2] = P->calibrated;
    out[3] = (int64_t)(P->spin_s * 1e9);
}

/* The trace (TR_LEVELS x TR_FIELDS doubles; zeros when not traced), and whether it is on. */
EXPORT int gs_pool_trace(const gs_pool *P, double *out)
{
    for (int l = 0; l < TR_LEVELS; l++)
        for (int f = 0; f < TR_FIELDS; f++) out[l * TR_FIELDS + f] = P->tr[l][f];
    return P->trace;
}

EXPORT void gs_pool_destroy(gs_pool *P)
{
    if (P == NULL) return;
    STORE(&P->quit, 1);
    ADD(&P->gen, 1);
    futex_wake(&P->gen, GS_MAX_THREADS);
    for (int i = 1; i < P->started; i++) pthread_join(P->threads[i], NULL);
    free(P);
}

/* A pool of nthreads (the caller and nthreads - 1 workers, which block every signal: Ctrl-C
 * stays with the caller); NULL when a thread cannot be started. */
EXPORT gs_pool *gs_pool_create(int nthreads, double spin_s, double dispatch_s, int adaptive)
{
    if (nthreads < 2 || nthreads > GS_MAX_THREADS) return NULL;
    gs_pool *P = calloc(1, sizeof(gs_pool));
    if (P == NULL) return NULL;
    P->nthreads = nthreads;
    P->spin_s = P->spin_least = spin_s;
    P->dispatch_s = dispatch_s;
    P->adaptive = adaptive;
    const char *trace = getenv("GRIDSYNC_POOL_TRACE");
    P->trace = trace != NULL && *trace != '\0' && *trace != '0';
    P->phase = PH_CALIBRATE, P->calibrating = 1, P->left = CALIBRATE_POINTS;
    P->period = CALIBRATE_EVERY / 2;   /* doubled at the first decision when the pool loses */
    P->started = 1;
    sigset_t all, old;
    sigfillset(&all);
    pthread_sigmask(SIG_SETMASK, &all, &old);
    for (int i = 1; i < nthreads; i++) {
        P->workers[i].pool = P, P->workers[i].index = i;
        if (pthread_create(&P->threads[i], NULL, worker, &P->workers[i]) != 0) break;
        P->started = i + 1;
    }
    pthread_sigmask(SIG_SETMASK, &old, NULL);
    if (P->started < nthreads) {
        gs_pool_destroy(P);
        return NULL;
    }
    return P;
}

/* The largest relative change of a loop's torn inputs: the value the sources give now against
 * the one set at the start of the iteration (actions.iterate / derivatives.iterate_derivatives). */
static double torn_residual(const gs_action *acts, int first, int count)
{
    double residual = 0.0;
    for (int j = first; j < first + count; j++) {
        const gs_action *x = &acts[j];
        if (x->src == NULL) continue;
        for (size_t i = 0; i < x->n; i++) {
            double v = x->srcbuf[x->src[i]];
            if (x->a != NULL) {
                v = v * x->a[i];
                if (x->b != NULL) v = v + x->b[i];
            }
            double m = fabs(v);
            double err = fabs(v - x->dst[i]) / (m > 1.0 || m != m ? m : 1.0);
            if (err > residual) residual = err;
        }
    }
    return residual;
}

static int run_segments(const gs_program *p, const gs_segment *segs, int nsegs,
                        const int *seg_pl, gs_state *s, int derivative)
{
    for (int g = 0; g < nsegs; g++) {
        const gs_segment *sg = &segs[g];
        int r;
        if (p->pool != NULL && seg_pl[g] >= 0) {
            if ((r = run_plist(p, seg_pl[g], 0.0, 0.0, s, NULL))) return r;
            continue;
        }
        if (!sg->loop || !s->iterate) {
            if ((r = run_actions(p->actions, sg->torn0, sg->ntorn, s))) return r;
            if ((r = run_actions(p->actions, sg->body0, sg->nbody, s))) return r;
            continue;
        }
        double residual = INFINITY;
        int ok = 0;
        for (int it = 0; it < s->max_iterations; it++) {
            if ((r = run_actions(p->actions, sg->torn0, sg->ntorn, s))) return r;
            if ((r = run_actions(p->actions, sg->body0, sg->nbody, s))) return r;
            residual = torn_residual(p->actions, sg->torn0, sg->ntorn);
            if (residual <= s->tolerance) { ok = 1; break; }
        }
        if (!ok) {
            s->err_segment = g;
            s->err_residual = residual;
            s->err_derivative = derivative;
            return GS_LOOP;
        }
    }
    return GS_OK;
}

/* A Jacobi list: leveled on the pool, or in order. */
static int run_list(const gs_program *p, int pl, int first, int count, gs_state *s)
{
    if (p->pool != NULL && pl >= 0) return run_plist(p, pl, 0.0, 0.0, s, NULL);
    return run_actions(p->actions, first, count, s);
}

static double next_time(gs_state *s)
{
    double t_grid = s->grid_t0 + (double)(s->k + 1) * s->step;
    if (t_grid > s->end - s->eps) t_grid = s->end;
    if (s->events_on && s->has_event) {
        if (s->te < t_grid - s->eps) return s->te;    /* a split step: the point is the event */
        if (s->te <= t_grid + s->eps) t_grid = s->te;
    }
    s->k += 1;
    return t_grid;
}

/* The row at the current time into the row buffer (the caller checks there is room). */
EXPORT int gs_record_row(const gs_program *p, gs_state *s)
{
    int r = run_actions(p->actions, p->extras0, p->nextras, s);
    if (r) return r;
    double *row = p->rows + (size_t)s->nrows * (size_t)p->ncols;
    for (int j = 0; j < p->ncols; j++) row[j] = p->values[p->row_idx[j]];
    if (p->row_scale != NULL) {
        for (int j = 0; j < p->ncols; j++) row[j] = row[j] * p->row_scale[j];
        for (int j = 0; j < p->ncols; j++) row[j] = row[j] + p->row_offset[j];
    }
    p->times[s->nrows] = s->time;
    s->nrows += 1;
    return GS_OK;
}

/* The row of the resolved point at s->time, when one is due. */
static int record_due(const gs_program *p, gs_state *s)
{
    int r;
    if (s->record && s->time >= s->next_out - s->eps) {
        if ((r = gs_record_row(p, s))) return r;
        if (s->has_interval) {
            int64_t j = (int64_t)((s->time - s->start) / s->interval + s->same_point) + 1;
            s->next_out = s->start + (double)j * s->interval;
        }
    }
    return GS_OK;
}

/* After the FMUs stepped to s->time (and Python applied any events there): resolve the point,
 * its derivatives, and record it when a row is due. */
EXPORT int gs_finish_point(const gs_program *p, gs_state *s)
{
    int r;
    s->err_phase = 1;
    if (s->jacobi) {
        if ((r = run_list(p, p->jgets_pl, p->jgets0, p->njgets, s))) return r;
        if (s->extrapolate && (r = run_list(p, p->jdgets_pl, p->jdgets0, p->njdgets, s)))
            return r;
    } else {
        if ((r = run_segments(p, p->segments, p->nsegments, p->seg_pl, s, 0))) return r;
        if (s->extrapolate &&
            (r = run_segments(p, p->dsegments, p->ndsegments, p->dseg_pl, s, 1)))
            return r;
    }
    return record_due(p, s);
}

/* Whether a pooled point leaves its last level (the converters' derivative sets) open, to run
 * as one level with the next point's first (its steps and first reads: the wrap list), so
 * that a point synchronizes the pool once less. Each FMU still sees its calls in the same
 * order; a row due at the point, an event point next, the span's end or a change of the
 * pool's phase first closes the open level on its own. */
static int wrapping(const gs_program *p)
{
    return p->pool != NULL && p->wrap_pl >= 0 && p->pool->pooled && !p->pool->calibrating;
}

/* The open level: the point list's last, at the point s->time (failures are after its step). */
static int close_point(const gs_program *p, gs_state *s)
{
    int phase = 1, nl = p->plists[p->point_pl].nlevels;
    int r = run_levels(p, p->point_pl, nl - 1, nl, 0.0, 0.0, s, &phase, NULL);
    if (r) s->err_phase = 1;
    return r;
}

static int row_due(const gs_state *s)
{
    return s->record && s->time >= s->next_out - s->eps;
}

/* Communication points until s->until, an event point, a full row buffer, s->max_points
 * points (counted in s->points), the time s->pause_at or s->wall_limit seconds. */
EXPORT int gs_span(const gs_program *p, gs_state *s)
{
    double started = s->wall_limit > 0 ? wall_now() : 0.0;
    int r, open = 0;            /* open: the last point's last level is still to run */
#define CLOSE() do { if (open) { open = 0; if ((r = close_point(p, s))) return r; } } while (0)
    if (p->pool != NULL) p->pool->last_tick = 0.0;   /* Python's time between spans is not a point's */
    for (;;) {
        if (s->time >= s->until) {
            CLOSE();
            return GS_DONE;
        }
        int64_t k0 = s->k;
        double t = s->time, tn = next_time(s);
        double h = tn - t;
        int plain = p->pool != NULL && p->point_pl >= 0 &&
                    !(s->events_on && s->has_event && s->te <= tn + s->eps);
        if (open && !(plain && wrapping(p))) {
            open = 0;
            if ((r = close_point(p, s))) {
                s->k = k0;
                return r;
            }
        }
        s->t_from = t;
        s->t_to = tn;
        s->err_phase = 0;
        if (plain) {
            /* no event here: the step and the point's passes as one list (fewer barriers) */
            int phase = 0, rank = 0, first = 0, nl = p->plists[p->point_pl].nlevels;
            r = GS_OK;
            if (open) {
                open = 0, first = 1;
                p->pool->points_wrapped += 1;
                r = run_levels(p, p->wrap_pl, 0, 1, t, h, s, &phase, &rank);
                if (r && rank < p->wrap_split) {    /* a call of the last point failed */
                    s->k = k0;
                    s->err_phase = 1;
                    return r;
                }
            }
            int leave = nl >= 2 && wrapping(p);
            if (!r) r = run_levels(p, p->point_pl, first, leave ? nl - 1 : nl, t, h, s, &phase, NULL);
            if (r == GS_OK || phase == 1) s->time = tn, s->points += 1, s->err_phase = 1;
            if (r) return r;
            open = leave;
            pool_tick(p);
            if (row_due(s)) CLOSE();
            if ((r = record_due(p, s))) return r;
            goto next;
        }
        if (s->jacobi) {
            if ((r = run_list(p, p->jsets_pl, p->jsets0, p->njsets, s))) return r;
            if (s->extrapolate && (r = run_list(p, p->jdsets_pl, p->jdsets0, p->njdsets, s)))
                return r;
        }
        if (p->pool != NULL && p->steppers_pl >= 0) {
            if ((r = run_plist(p, p->steppers_pl, t, h, s, NULL))) return r;
        } else {
            double t0 = s->profile ? wall_now() : 0.0;
            for (int i = 0; i < p->nsteppers; i++) {
                int status = ((do_step_t)p->steppers[i].fn)(p->steppers[i].handle, t, h, 1);
                if (status > 1) {
                    s->err_status = status;
                    s->err_id = p->steppers[i].id;
                    return GS_FMU_ERROR;
                }
            }
            if (s->profile) s->fmu_seconds += wall_now() - t0;
        }
        s->time = tn;
        s->points += 1;
        if (p->pool != NULL) pool_tick(p);
        if (s->events_on && s->has_event && s->te <= tn + s->eps) return GS_EVENT;
        if ((r = gs_finish_point(p, s))) return r;
    next:
        if (s->nrows >= p->row_cap || s->points >= s->max_points || s->time >= s->pause_at ||
            /* the clock (~20 ns) every 16 points: a span ends at most 15 points late */
            (s->wall_limit > 0 && (s->points & 15) == 0 && wall_now() - started > s->wall_limit)) {
            CLOSE();
            return s->nrows >= p->row_cap ? GS_FULL : GS_LIMIT;
        }
    }
#undef CLOSE
}

/* The layout Python must match (checked once after loading). */
EXPORT int gs_sizes(int64_t *out)
{
    out[0] = (int64_t)sizeof(gs_action);
    out[1] = (int64_t)sizeof(gs_segment);
    out[2] = (int64_t)sizeof(gs_stepper);
    out[3] = (int64_t)sizeof(gs_program);
    out[4] = (int64_t)sizeof(gs_state);
    out[5] = (int64_t)sizeof(gs_plist);
    return 6;
}
