/* The isolation shim: an FMI 2.0 co-simulation binary that runs the real FMU in host processes.
 *
 * The parent loads this library in place of the FMU's own binary. Instances of one group (by
 * default one FMU binary; the members of an algebraic loop, whatever their binaries) share a
 * host process (host.c) and its shared region (protocol.h), up to GSI_SLOTS of them;
 * an instance configured `exclusive` (an FMU that can be instantiated only once per process, or
 * the user's choice) gets a host of its own. Before fmi2Instantiate, the loader calls
 * gsiso_configure with the host executable, the real binary and what to cache: the outputs, the
 * inputs and which outputs depend on which inputs (ModelStructure).
 *
 * Calls are pipelined: fmi2SetReal, fmi2SetInteger, fmi2SetBoolean, fmi2SetRealInputDerivatives
 * and fmi2DoStep are queued and return at once; the first call that needs an answer (a read the cache cannot serve, or any
 * other call) sends one message to every host with queued work, then collects the replies. Each
 * queue's reply carries the values the master reads after a step: the outputs (and their first
 * derivatives), plus the other variables it was seen reading once initialized, so fmi2GetReal is
 * answered locally until a set of an input the value depends on invalidates it.
 *
 * A queued call that fails is reported by the call that flushed it: that call returns the
 * failure's status, and gsiso_blame names the instance, the function and the step, so that the
 * master reports it as the failure of that call. A host that dies or overruns the call timeout
 * makes the call return fmi2Fatal with a logged message naming the FMU file, the process, the
 * signal or exit status and the instance it was running; every instance of that host is lost.
 * Every entry point holds one lock: instances may be called from several threads.
 *
 * An iterated algebraic loop whose calls all go to instances of one host is iterated in that
 * host (gsiso_loop_define, gsiso_loop_run: one message per point instead of one per read).
 */
#define _GNU_SOURCE
#include <fcntl.h>
#include <pthread.h>
#include <signal.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/mman.h>
#include <sys/wait.h>

#include "futex.h"
#include "protocol.h"

#define EXPORT __attribute__((visibility("default")))
#define LEARN_MAX 256                /* variables an instance learns to read after each step */

enum { ALIVE = 0, SIGNALLED = 1, EXITED = 2, TIMED_OUT = 3 };

typedef struct { uint32_t vr, index; } Slot;

typedef struct {
    char host[4096], binary[4096], label[1024];
    double timeout;
    uint32_t n_out, n_in;
    uint32_t *out_vr, *in_vr;
    unsigned char *dep;              /* n_out x n_in: output i depends on input j */
    int want_derivs;
    int exclusive;                   /* a host of its own */
    char group[128];                 /* instances with the same group may share a host */
} Config;

typedef struct Host Host;

typedef struct {
    Host *host;
    uint32_t idx;                    /* its slot in the host */
    gsi_slot *S;
    Config cfg;
    char name[512];
    fmi2CallbackFunctions cb;
    Slot *outs, *ins;                /* sorted by vr; outs: the refreshed values (n_cached) */
    uint32_t n_cached;               /* cfg.n_out outputs, then learned variables */
    unsigned char *valid, *dvalid;   /* per cached value: value / first derivative usable */
    int queued;                      /* has an entry in the host's queue */
    int initialized;                 /* past fmi2ExitInitializationMode */
    char *strings;                   /* fmi2GetString's values, valid until the next call */
    double deadline, run_timeout;    /* CLOCK_MONOTONIC s when the run's time is up (0: never) */
} Inst;

#define ADAPT_BLOCK 16
#define ADAPT_MEASURE 256
#define ADAPT_RUN 4096
#define ADAPT_RUN_ASLEEP 2048
#define SLEEP_WINS 0.8

struct Host {
    Host *next;
    char label[1024], group[128];   /* the first instance's FMU; who may share the host */
    int exclusive;
    void *R;
    gsi_hdr *H;
    pid_t pid;
    int state, detail;               /* detail: the signal or the exit status */
    Inst *inst[GSI_SLOTS];           /* NULL: a free slot */
    int live;
    int abandoned;                   /* an instance was discarded: its FMU is never freed */
    uint32_t queue[GSI_SLOTS];       /* slots with queued work, in the order it was queued */
    uint32_t nqueue;
    uint32_t sent;                   /* entries of the message in flight (0: none) */
    int nsteps;                      /* instances with a queued step */
    uint32_t old_seq;
    double timeout;
    gsi_spin spin;
    struct HostLoop *loops;          /* the algebraic loops iterated in this host */
    int adaptive;                    /* measure whether spinning pays (adapt) */
    int stepping;                    /* an instance has stepped: the run's loop has begun */
    uint32_t adapt_count;
    double adapt_t0;
    double adapt_block[2][ADAPT_MEASURE / ADAPT_BLOCK / 2];   /* wall of the blocks that spun / slept */
    uint32_t decisions, spins;       /* decisions taken, how many for spinning */
};

static pthread_mutex_t lock = PTHREAD_RECURSIVE_MUTEX_INITIALIZER_NP;
static Host *hosts;
static Config pending;
static int have_pending;
static int failed_state, failed_detail;   /* how the host of the last failed fmi2Instantiate ended */
/* A plant's host waits for the master's value pass (tens to a few hundred us at N = 200), the
 * master for the host's steps (about 2 us per vendor converter); sleeping instead costs two
 * wake-ups a point, 7-120 us each in the virtual machine this was measured on. Whether the
 * spin pays at all is measured (adapt). */
static const double SPIN_S = 300e-6;  /* max spin of a host; $GRIDSYNC_ISOLATION_SPIN_US */
static const double MASTER_SPIN = 7;  /* the master's, in SPIN_S; $GRIDSYNC_ISOLATION_WAIT_US */
static const long long SLICE_NS = 20000000LL;   /* how often a silent host is checked on */

static uint64_t messages;           /* sent to hosts, for the benchmarks */
static int profiling = -1;          /* $GRIDSYNC_ISOLATION_PROFILE: time the messages (-1: unread) */
static struct {                     /* the master's side of the timings (gsiso_profile) */
    double ahead, wait, reply, count, sleeps;
    double wake, work, host_sleeps;  /* the hosts' sums of the hosts already gone */
    double decisions, spins;         /* adapt's decisions, and those for spinning */
} prof;

/* the first failure of a queued call (or a host's death), until its instance goes */

static struct {
    Inst *inst;
    int op, status;
    double t, h;
    int step;                        /* t, h: the step of that call */
} blame;

#define LOCKED(type, call)                  \
    do {                                    \
        pthread_mutex_lock(&lock);          \
        type r_ = call;                     \
        pthread_mutex_unlock(&lock);        \
        return r_;                          \
    } while (0)

static int by_vr(const void *a, const void *b) {
    uint32_t x = ((const Slot *)a)->vr, y = ((const Slot *)b)->vr;
    return x < y ? -1 : x > y;
}

static Slot *find(Slot *slots, uint32_t n, uint32_t vr) {
    Slot key = {vr, 0};
    return n ? bsearch(&key, slots, n, sizeof(Slot), by_vr) : NULL;
}

static void say(Inst *I, fmi2Status status, const char *fmt, ...) {
    char text[2048];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(text, sizeof text, fmt, ap);
    va_end(ap);
    if (I && I->cb.logger) I->cb.logger(I->cb.componentEnvironment, I->name, status, "isolation", "%s", text);
}

static void replay(Inst *I) {
    gsi_slot *S = I->S;
    uint32_t end = __atomic_load_n(&S->log_len, __ATOMIC_SEQ_CST), off = 0;
    if (end > GSI_LOG) end = GSI_LOG;
    while (off + 6 <= end) {
        int32_t st;
        memcpy(&st, S->log + off, 4);
        const char *cat = S->log + off + 4;
        size_t lc = strnlen(cat, end - off - 4);
        if (off + 4 + lc + 1 >= end) break;
        const char *text = cat + lc + 1;
        size_t lt = strnlen(text, end - (off + 4 + lc + 1));
        if (I->cb.logger) I->cb.logger(I->cb.componentEnvironment, I->name, st, cat, "%s", text);
        off += 4 + lc + 1 + lt + 1;
    }
    S->log_len = 0;
}

static void invalidate_all(Inst *I) {
    memset(I->valid, 0, I->n_cached + 1);
    memset(I->dvalid, 0, I->n_cached + 1);
}

/* A set of Real `vr`: the cached values of the outputs that depend on it directly (all of them
 * if it is no input) and every learned value, and every cached derivative: an output's time
 * derivative follows the state derivatives, which may depend on any input. */
static void invalidate_for(Inst *I, uint32_t vr) {
    memset(I->dvalid, 0, I->n_cached + 1);
    Slot *in = find(I->ins, I->cfg.n_in, vr);
    if (!in) {
        memset(I->valid, 0, I->n_cached + 1);
        return;
    }
    for (uint32_t o = 0; o < I->cfg.n_out; o++)
        if (I->cfg.dep[(size_t)o * I->cfg.n_in + in->index]) I->valid[o] = 0;
    if (I->n_cached > I->cfg.n_out) memset(I->valid + I->cfg.n_out, 0, I->n_cached - I->cfg.n_out);
}

static const char *signal_name(int sig) {
    switch (sig) {
    case SIGSEGV: return "SIGSEGV"; case SIGBUS: return "SIGBUS"; case SIGFPE: return "SIGFPE";
    case SIGILL: return "SIGILL"; case SIGABRT: return "SIGABRT"; case SIGKILL: return "SIGKILL";
    case SIGTERM: return "SIGTERM"; case SIGINT: return "SIGINT"; case SIGPIPE: return "SIGPIPE";
    default: return "signal";
    }
}

static const char *OPS[] = {"a flush", "fmi2Instantiate", "fmi2FreeInstance", "fmi2SetDebugLogging",
                            "fmi2SetupExperiment", "fmi2EnterInitializationMode",
                            "fmi2ExitInitializationMode", "fmi2Terminate", "fmi2Reset", "fmi2GetReal",
                            "fmi2GetInteger", "fmi2SetInteger", "fmi2GetBoolean", "fmi2SetBoolean",
                            "fmi2GetRealOutputDerivatives", "fmi2DoStep", "fmi2SetReal",
                            "fmi2SetRealInputDerivatives", "fmi2GetString", "fmi2SetString",
                            "fmi2GetFMUstate", "fmi2SetFMUstate", "fmi2FreeFMUstate",
                            "fmi2SerializedFMUstateSize", "fmi2SerializeFMUstate",
                            "fmi2DeSerializeFMUstate", "the definition of an algebraic loop",
                            "an algebraic loop's iteration", "fmi2SetInteger", "fmi2SetBoolean"};

static const char *op_name(int op) {
    return op >= 0 && op < (int)(sizeof OPS / sizeof OPS[0]) ? OPS[op] : "a call";
}

static fmi2Status dead(Inst *I) {
    say(I, 4, "the process of %s is gone; no further calls are possible", I->cfg.label);
    return 4;
}

static void set_blame(Inst *I, int op, int status) {
    if (blame.inst) return;
    blame.inst = I;
    blame.op = op;
    blame.status = status;
    blame.step = op == GSI_DO_STEP;
    blame.t = I->S->step_t;
    blame.h = I->S->step_h;
}

/* The instance whose call was running in h when it ended (else `fallback`). */
static Inst *culprit(Host *h, Inst *fallback, int *op) {
    int32_t c = __atomic_load_n(&h->H->current, __ATOMIC_SEQ_CST);
    if (c >= 0 && c < GSI_SLOTS && h->inst[c]) {
        *op = h->H->current_op;
        return h->inst[c];
    }
    return fallback;
}

/* the FMU the failing call was made to (a host may serve instances of several binaries) */
static const char *label_of(const Host *h, const Inst *who) {
    return who ? who->cfg.label : h->label;
}

static void lost(Host *h, Inst *who) {
    if (h->live > 1)
        say(who, 4, "all %d instances served by that process are lost with it", h->live);
}

static void ended(Host *h, int st, Inst *fallback, int fallback_op) {
    int op = fallback_op;
    Inst *who = culprit(h, fallback, &op);
    if (WIFSIGNALED(st)) {
        h->state = SIGNALLED;
        h->detail = WTERMSIG(st);
        say(who, 4, "the process running %s (pid %d) was killed by signal %d (%s: %s) during %s "
            "of %s", label_of(h, who), (int)h->pid, h->detail, signal_name(h->detail),
            strsignal(h->detail), op_name(op), who ? who->name : "?");
    } else {
        h->state = EXITED;
        h->detail = WIFEXITED(st) ? WEXITSTATUS(st) : -1;
        say(who, 4, "the process running %s (pid %d) exited with status %d during %s of %s",
            label_of(h, who), (int)h->pid, h->detail, op_name(op), who ? who->name : "?");
    }
    lost(h, who);
    if (who) set_blame(who, op, 4);
}

/* Whether spinning pays, measured like the native pool's threads (executor.c): spinning saves
 * the wake-ups when each side has a core, and costs the other side its core when the machine
 * has none to spare. Every ADAPT_RUN messages, ADAPT_MEASURE messages alternate in blocks of
 * ADAPT_BLOCK between spinning (both sides, bounded by gsi_spin) and sleeping at once, timed
 * from post to post (the whole cycle: the master's work, the host's, both wake-ups); the
 * rest runs the way whose median block was faster (sleeping: only when faster by a fifth, and
 * then measured again after ADAPT_RUN_ASLEEP messages). Counted from the first fmi2DoStep: the
 * messages of instantiation and initialization are apart by the master's Python. */

static int by_value(const void *a, const void *b) {
    double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}

static double median(double *v, int n) {
    qsort(v, (size_t)n, sizeof *v, by_value);
    return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

static void adapt(Host *h, double now) {
    enum { HALF = ADAPT_MEASURE / ADAPT_BLOCK / 2 };
    if (!h->stepping) return;        /* initialization's messages have Python between them */
    uint32_t k = h->adapt_count++;
    if (k < ADAPT_MEASURE) {
        if (k % ADAPT_BLOCK == 0) {
            uint32_t b = k / ADAPT_BLOCK;
            if (k > 0) h->adapt_block[(b - 1) % 2][(b - 1) / 2] = now - h->adapt_t0;
            h->adapt_t0 = now;
            gsi_store(&h->H->no_spin, b % 2);
        }
    } else if (k == ADAPT_MEASURE) {
        h->adapt_block[1][HALF - 1] = now - h->adapt_t0;
        /* medians: a block with a pause of the master's (Python between spans, a row chunk
         * written) says nothing about the waits; sleeping only when clearly faster: when both
         * are alike (the host not yet settled on a core of its own, the machine busy
         * meanwhile) a wrong choice of sleeping costs two wake-ups a message, of spinning at
         * most the spin limit */
        gsi_store(&h->H->no_spin,
                  median(h->adapt_block[1], HALF) < SLEEP_WINS * median(h->adapt_block[0], HALF));
        h->spins += h->H->no_spin == 0;
        h->decisions++;
    } else if (k >= ADAPT_MEASURE + (h->H->no_spin ? ADAPT_RUN_ASLEEP : ADAPT_RUN)) {
        h->adapt_count = 0;          /* a choice of sleeping is checked again soon */
    }
}

/* Send h's queue (and `req`'s request entry when req is not NULL). */
static void post(Host *h, Inst *req) {
    gsi_hdr *H = h->H;
    uint32_t n = 0;
    for (uint32_t k = 0; k < h->nqueue; k++) H->batch[n++] = h->queue[k];
    if (req) H->batch[n++] = req->idx | GSI_OP_ENTRY;
    H->nbatch = n;
    h->sent = n;
    h->old_seq = gsi_load(&H->rep_seq);
    messages++;
    double now = gsi_now();
    if (h->adaptive) adapt(h, now);
    if (H->profile) H->t_post = now;
    gsi_post(&H->req_seq, &H->req_waiting);
}

/* Wait for h's reply to what `post` sent, then take it in: logs, statuses, fresh caches.
 * `req`: the instance of the request entry (NULL: none); `op`: its request. */
static void collect(Host *h, Inst *req, int op) {
    gsi_hdr *H = h->H;
    gsi_spin *spin = h->H->no_spin ? NULL : &h->spin;
    Inst *first = req;               /* blamed when the host dies between calls */
    for (uint32_t k = 0; k < h->sent && !first; k++) first = h->inst[H->batch[k] & ~GSI_OP_ENTRY];
    if (!req && first) op = first->S->step_pending ? GSI_DO_STEP : GSI_SET_REAL;
    double t_collect = H->profile ? gsi_now() : 0;
    for (;;) {
        int how = gsi_wait(&H->rep_seq, &H->rep_waiting, h->old_seq, spin, SLICE_NS);
        if (how && H->profile) {
            double seen = gsi_now(), done = H->t_done;
            prof.ahead += t_collect - H->t_post;
            prof.wait += seen - t_collect;
            prof.reply += seen - (done > t_collect ? done : t_collect);
            prof.count += 1;
            prof.sleeps += how == 2;
        }
        if (how) break;
        spin = NULL;
        int st;
        if (waitpid(h->pid, &st, WNOHANG) == h->pid) {
            for (int i = 0; i < GSI_SLOTS; i++) if (h->inst[i]) replay(h->inst[i]);
            ended(h, st, first, op);
            break;
        }
        double now = gsi_now(), deadline = 0, run_timeout = 0;
        for (int i = 0; i < GSI_SLOTS; i++) {
            Inst *I = h->inst[i];
            if (I && I->deadline > 0 && (deadline == 0 || I->deadline < deadline))
                deadline = I->deadline, run_timeout = I->run_timeout;
        }
        int running = __atomic_load_n(&H->current, __ATOMIC_SEQ_CST) >= 0;
        int late = h->timeout > 0 && running && now - H->call_start > h->timeout;
        int over = deadline > 0 && now > deadline;
        if (late || over) {
            int cop = op;
            Inst *who = culprit(h, first, &cop);
            kill(h->pid, SIGKILL);
            waitpid(h->pid, &st, 0);
            for (int i = 0; i < GSI_SLOTS; i++) if (h->inst[i]) replay(h->inst[i]);
            h->state = TIMED_OUT;
            h->detail = SIGKILL;
            if (late)
                say(who, 4, "%s of %s did not return within the step_timeout of %g s; its process "
                    "(pid %d) was killed (SIGKILL)", op_name(cop), label_of(h, who), h->timeout,
                    (int)h->pid);
            else
                say(who, 4, "%s of %s had not returned when the run_timeout of %g s ran out; its "
                    "process (pid %d) was killed (SIGKILL)", op_name(cop), label_of(h, who), run_timeout,
                    (int)h->pid);
            lost(h, who);
            if (who) set_blame(who, cop, 4);
            break;
        }
    }
    int alive = h->state == ALIVE;
    for (uint32_t k = 0; k < h->sent; k++) {
        uint32_t e = H->batch[k], i = e & ~GSI_OP_ENTRY;
        Inst *I = h->inst[i];
        if (!I) continue;
        gsi_slot *S = I->S;
        if (!(e & GSI_OP_ENTRY)) {
            I->queued = 0;
            S->n_pset = S->n_pder = S->n_pint = S->n_pbool = S->step_pending = 0;
            if (!alive) continue;
            if (S->queue_status > 1) set_blame(I, S->queue_op, S->queue_status);
        }
        if (!alive) continue;
        if (S->fresh & GSI_FRESH_VALUES) memset(I->valid, 1, I->n_cached);
        if (S->fresh & GSI_FRESH_DERIVS) memset(I->dvalid, 1, I->cfg.n_out);
    }
    for (uint32_t k = 0; k < h->sent; k++) {        /* the logs, once per instance */
        Inst *I = h->inst[H->batch[k] & ~GSI_OP_ENTRY];
        if (I && I->S->log_len) replay(I);
    }
    if (req && h->inst[req->idx] == req && req->S->log_len) replay(req);
    h->nqueue = 0;
    h->sent = 0;
    h->nsteps = 0;
}

/* The reply to a message sent ahead (when every instance of I's host had queued its step) is
 * taken in before anything touches I's slot; a failure it reveals is this call's status. */
static fmi2Status settle(Inst *I) {
    Host *h = I->host;
    if (!h->sent) return 0;
    Inst *before = blame.inst;
    collect(h, NULL, GSI_NOP);
    if (h->state != ALIVE) return dead(I);
    if (blame.inst && blame.inst != before) return blame.status > 1 ? blame.status : 3;
    return 0;
}

/* One message to every host with queued work (and req's request `op`, op < 0: none), then the
 * replies. Returns req's status: its request's, else its queue's; a failure of another queued
 * call (or a host's death) that this flush revealed makes it that failure's status. */
static fmi2Status flush(Inst *req, int op) {
    Inst *before = blame.inst;
    Host *mine = req->host;
    for (Host *h = hosts; h; h = h->next)          /* the messages sent ahead */
        if (h->sent) collect(h, NULL, GSI_NOP);
    if (mine->state != ALIVE) return dead(req);
    if (op >= 0) req->S->op = op;
    int queued = req->queued;
    for (Host *h = hosts; h; h = h->next)
        if (h->state == ALIVE && (h->nqueue || (h == mine && op >= 0))) post(h, h == mine && op >= 0 ? req : NULL);
    for (Host *h = hosts; h; h = h->next)
        if (h->sent) collect(h, h == mine && op >= 0 ? req : NULL, op < 0 ? GSI_NOP : op);
    fmi2Status s = 0;
    if (mine->state != ALIVE) {
        s = 4;
    } else {
        if (queued && req->S->queue_status > s) s = req->S->queue_status;
        if (op >= 0 && (req->S->status > s || req->S->status == GSI_NOT_RUN)) s = req->S->status;
    }
    if (blame.inst && blame.inst != before && (s <= 1 || s == GSI_NOT_RUN))
        s = blame.status > 1 ? blame.status : 3;
    if (s == GSI_NOT_RUN) s = 3;
    return s;
}

static fmi2Status enqueue(Inst *I) {
    if (!I->queued) {
        Host *h = I->host;
        h->queue[h->nqueue++] = I->idx;
        I->queued = 1;
    }
    return 0;
}

/* ---------------------------------------------------------------------------------------- */

EXPORT int gsiso_configure(const char *host, const char *binary, const char *label, double timeout,
                           uint32_t n_out, const uint32_t *out_vr, uint32_t n_in,
                           const uint32_t *in_vr, const unsigned char *dep, int want_derivs,
                           int exclusive, const char *group) {
    pthread_mutex_lock(&lock);
    if (n_out + LEARN_MAX > GSI_MAXN || strlen(host) >= sizeof pending.host ||
        strlen(binary) >= sizeof pending.binary) {
        pthread_mutex_unlock(&lock);
        return 1;
    }
    if (have_pending) {
        free(pending.out_vr); free(pending.in_vr); free(pending.dep);
    }
    memset(&pending, 0, sizeof pending);
    strcpy(pending.host, host);
    strcpy(pending.binary, binary);
    snprintf(pending.label, sizeof pending.label, "%s", label);
    pending.timeout = timeout;
    pending.n_out = n_out;
    pending.n_in = n_in;
    pending.out_vr = malloc(sizeof(uint32_t) * (n_out + 1));
    pending.in_vr = malloc(sizeof(uint32_t) * (n_in + 1));
    pending.dep = calloc((size_t)n_out * n_in + 1, 1);
    memcpy(pending.out_vr, out_vr, sizeof(uint32_t) * n_out);
    memcpy(pending.in_vr, in_vr, sizeof(uint32_t) * n_in);
    memcpy(pending.dep, dep, (size_t)n_out * n_in);
    pending.want_derivs = want_derivs;
    pending.exclusive = exclusive;
    snprintf(pending.group, sizeof pending.group, "%s", group);
    have_pending = 1;
    pthread_mutex_unlock(&lock);
    return 0;
}

/* 0 alive, 1 killed by a signal, 2 exited, 3 killed after the timeout; `detail`: signal or status. */
EXPORT int gsiso_state(fmi2Component c, int *detail) {
    Inst *I = c;
    pthread_mutex_lock(&lock);
    if (detail) *detail = I->host->detail;
    int st = I->host->state;
    pthread_mutex_unlock(&lock);
    return st;
}

/* The run's wall-clock limit: a call still running at `deadline` (CLOCK_MONOTONIC s) is killed. */
EXPORT void gsiso_set_deadline(fmi2Component c, double deadline, double run_timeout) {
    pthread_mutex_lock(&lock);
    ((Inst *)c)->deadline = deadline;
    ((Inst *)c)->run_timeout = run_timeout;
    pthread_mutex_unlock(&lock);
}

/* gsiso_state of the host of the last fmi2Instantiate that failed (0: it did not die). */
EXPORT int gsiso_failed_state(int *detail) {
    if (detail) *detail = failed_detail;
    return failed_state;
}

EXPORT int gsiso_pid(fmi2Component c) { return (int)((Inst *)c)->host->pid; }

/* The first queued call that failed, or the call a host died in: its instance (NULL: none),
 * the function's name, its status, and for fmi2DoStep the step's t and h (step = 1). */
EXPORT fmi2Component gsiso_blame(const char **function, int *status, int *step, double *t,
                                 double *h) {
    pthread_mutex_lock(&lock);
    Inst *I = blame.inst;
    if (I) {
        *function = op_name(blame.op);
        *status = blame.status;
        *step = blame.step;
        *t = blame.t;
        *h = blame.h;
    }
    pthread_mutex_unlock(&lock);
    return I;
}

/* Messages sent to hosts so far. */
EXPORT uint64_t gsiso_messages(void) { return messages; }

/* How many instances the host of `c` serves now. */
EXPORT int gsiso_host_instances(fmi2Component c) { return ((Inst *)c)->host->live; }

/* ---------------------------------------------------------------- loops iterated in a host */

/* An algebraic loop whose calls all go to instances of one host: the master's iteration runs
 * in that host, one message per point (protocol.h GSI_LOOP_*). The loop's values live in the
 * master's buffers; `L` are the addresses of every value its calls read or write there (the
 * outputs its gets write, the sources of its sets), `D` those of the copies its sets make
 * (the master's staging buffer), both sent with each request and written back after it. */
typedef struct HostLoop {
    struct HostLoop *next;
    Host *host;
    Inst *first;                     /* the request goes to this instance's slot */
    uint64_t id;                     /* the host's number for it */
    uint32_t nL, nD;
    double **L, **D;
    unsigned char *written;          /* L entries the gets write */
    uint32_t ncalls;
    Inst **who;                      /* per call: its instance */
    int *set;                        /* per call: 1 fmi2SetReal, 0 fmi2GetReal */
    uint32_t nmembers;
    Inst **members;
    int outcome, failed;             /* of the last request: GSI_LOOP_*, the call that failed */
    int iterations;
    double residual;
} HostLoop;

static int by_addr(const void *a, const void *b) {
    uintptr_t x = (uintptr_t) * (double *const *)a, y = (uintptr_t) * (double *const *)b;
    return x < y ? -1 : x > y;
}

static uint32_t addr_index(double **sorted, uint32_t n, double *p) {
    double **hit = bsearch(&p, sorted, n, sizeof(double *), by_addr);
    return (uint32_t)(hit - sorted);
}

static uint32_t unique(double **v, uint32_t n) {
    qsort(v, n, sizeof(double *), by_addr);
    uint32_t m = 0;
    for (uint32_t k = 0; k < n; k++)
        if (m == 0 || v[m - 1] != v[k]) v[m++] = v[k];
    return m;
}

static void loop_free(HostLoop *lp) {
    if (!lp) return;
    free(lp->L); free(lp->D); free(lp->written); free(lp->who); free(lp->set); free(lp->members);
    free(lp);
}

/* One call of the loop as the master's binding describes it (harness/master/native/hostloop.py):
 * kind (0 get, 1 set), instance, value references, n, the pointer the FMU call gets, and for a
 * set that copies first: the source indices into the values buffer at `srcbuf`, the gains and
 * offsets (0: none). */
typedef struct {
    int64_t set;
    int64_t inst, vrs, n, ptr, src, srcbuf, a, b, check;
} LoopCallDesc;

static void put(char **p, const void *data, size_t bytes) {
    memcpy(*p, data, bytes);
    *p += bytes;
}

static HostLoop *define_loop(uint32_t ncalls, uint32_t ntorn, const LoopCallDesc *d,
                             double tolerance, int max_iterations) {
    if (ncalls == 0) return NULL;
    Host *h = ((Inst *)(uintptr_t)d[0].inst)->host;
    if (h->state != ALIVE) return NULL;
    size_t nv = 0, nd = 0, bytes = sizeof(gsi_loop_hdr);
    for (uint32_t k = 0; k < ncalls; k++) {
        Inst *I = (Inst *)(uintptr_t)d[k].inst;
        if (!I || I->host != h || d[k].n <= 0 || d[k].n > GSI_MAXN) return NULL;
        nv += (size_t)d[k].n;
        if (d[k].set && d[k].src) nd += (size_t)d[k].n;
        bytes += sizeof(gsi_loop_call) + 4 * (size_t)d[k].n;
        if (d[k].set && d[k].src)
            bytes += 4 * (size_t)d[k].n + 8 * (size_t)d[k].n * ((d[k].a != 0) + (d[k].b != 0));
    }
    if (bytes > GSI_STR || nv + nd > GSI_MAXN) return NULL;
    HostLoop *lp = calloc(1, sizeof(HostLoop));
    if (!lp) return NULL;
    lp->L = malloc(sizeof(double *) * (nv + 1));
    lp->D = malloc(sizeof(double *) * (nd + 1));
    lp->who = malloc(sizeof(Inst *) * ncalls);
    lp->set = malloc(sizeof(int) * ncalls);
    lp->members = malloc(sizeof(Inst *) * ncalls);
    if (!lp->L || !lp->D || !lp->who || !lp->set || !lp->members) {
        loop_free(lp);
        return NULL;
    }
    uint32_t nL = 0, nD = 0;
    for (uint32_t k = 0; k < ncalls; k++) {
        double *ptr = (double *)(uintptr_t)d[k].ptr;
        if (d[k].set && d[k].src) {
            const intptr_t *src = (const intptr_t *)(uintptr_t)d[k].src;
            double *base = (double *)(uintptr_t)d[k].srcbuf;
            for (int64_t i = 0; i < d[k].n; i++) lp->L[nL++] = base + src[i];
            for (int64_t i = 0; i < d[k].n; i++) lp->D[nD++] = ptr + i;
        } else {
            for (int64_t i = 0; i < d[k].n; i++) lp->L[nL++] = ptr + i;
        }
    }
    lp->nL = nL = unique(lp->L, nL);
    lp->nD = nD = unique(lp->D, nD);
    lp->written = calloc(nL + 1, 1);
    if (!lp->written) {
        loop_free(lp);
        return NULL;
    }
    Inst *first = (Inst *)(uintptr_t)d[0].inst;
    gsi_slot *S = first->S;
    char *p = S->str;
    gsi_loop_hdr hd = {(int32_t)ncalls, (int32_t)ntorn, (int32_t)nL, (int32_t)nD, max_iterations,
                       0, tolerance};
    put(&p, &hd, sizeof hd);
    for (uint32_t k = 0; k < ncalls; k++) {
        Inst *I = (Inst *)(uintptr_t)d[k].inst;
        double *ptr = (double *)(uintptr_t)d[k].ptr;
        int copy = d[k].set && d[k].src;
        gsi_loop_call c = {(int32_t)(d[k].set != 0), (int32_t)I->idx, (int32_t)d[k].n, 0, copy,
                           (int32_t)(!d[k].set && d[k].check), copy && d[k].a, copy && d[k].b};
        c.base = (int32_t)(copy ? addr_index(lp->D, nD, ptr) : addr_index(lp->L, nL, ptr));
        if (!copy && !d[k].set)
            for (int64_t i = 0; i < d[k].n; i++) lp->written[c.base + i] = 1;
        put(&p, &c, sizeof c);
        put(&p, (const void *)(uintptr_t)d[k].vrs, 4 * (size_t)d[k].n);
        if (copy) {
            const intptr_t *src = (const intptr_t *)(uintptr_t)d[k].src;
            double *base = (double *)(uintptr_t)d[k].srcbuf;
            for (int64_t i = 0; i < d[k].n; i++) {
                int32_t j = (int32_t)addr_index(lp->L, nL, base + src[i]);
                put(&p, &j, 4);
            }
            if (d[k].a) put(&p, (const void *)(uintptr_t)d[k].a, 8 * (size_t)d[k].n);
            if (d[k].b) put(&p, (const void *)(uintptr_t)d[k].b, 8 * (size_t)d[k].n);
        }
        lp->who[k] = I;
        lp->set[k] = (int)(d[k].set != 0);
        uint32_t m = 0;
        while (m < lp->nmembers && lp->members[m] != I) m++;
        if (m == lp->nmembers) lp->members[lp->nmembers++] = I;
    }
    lp->ncalls = ncalls;
    lp->host = h;
    lp->first = first;
    if (settle(first) > 1 || flush(first, GSI_LOOP_DEFINE) > 1) {
        loop_free(lp);
        return NULL;
    }
    lp->id = S->state;
    lp->next = h->loops;
    h->loops = lp;
    return lp;
}

/* The loop of these calls (`descs`: ncalls LoopCallDesc, the first ntorn the torn sets) iterated
 * in the host of their instances: NULL when they are not all in one live host, or the loop
 * does not fit a message (the master then iterates it call by call). */
EXPORT void *gsiso_loop_define(uint32_t ncalls, uint32_t ntorn, const int64_t *descs,
                               double tolerance, int max_iterations) {
    pthread_mutex_lock(&lock);
    HostLoop *lp = define_loop(ncalls, ntorn, (const LoopCallDesc *)descs, tolerance, max_iterations);
    pthread_mutex_unlock(&lock);
    return lp;
}

/* One iteration to convergence at the current point, with the FMI signature of fmi2GetReal so
 * that the executor calls it as one action (the arguments after the loop are unused). Returns
 * fmi2OK when it converged, or stopped at a non-finite value (the executor's finiteness checks
 * after it find it where the master's iteration would have stopped); a member's failure
 * returns its status, blamed on it (gsiso_blame); no convergence: fmi2Error, with
 * gsiso_loop_outcome saying so. The values end as the master's iteration leaves them. */
static fmi2Status loop_run(HostLoop *lp) {
    Inst *first = lp->first;
    Host *h = lp->host;
    if (h->state != ALIVE) return dead(first);
    { fmi2Status q_ = settle(first); if (q_ > 1) return q_; }
    gsi_slot *S = first->S;
    for (uint32_t k = 0; k < lp->nL; k++) S->rval[k] = *lp->L[k];
    for (uint32_t k = 0; k < lp->nD; k++) S->rval[lp->nL + k] = *lp->D[k];
    S->state = lp->id;
    S->flag1 = -1;
    S->flag2 = GSI_LOOP_FAILED;
    lp->outcome = GSI_LOOP_FAILED;
    lp->failed = -1;
    fmi2Status s = flush(first, GSI_LOOP_RUN);
    if (h->state != ALIVE) return s > 1 ? s : 4;
    for (uint32_t m = 0; m < lp->nmembers; m++)       /* a member's messages not yet replayed */
        if (lp->members[m]->S->log_len) replay(lp->members[m]);
    if (S->status == GSI_NOT_RUN) return s;          /* a queued call before it failed */
    for (uint32_t k = 0; k < lp->nL; k++) if (lp->written[k]) *lp->L[k] = S->rval[k];
    for (uint32_t k = 0; k < lp->nD; k++) *lp->D[k] = S->rval[lp->nL + k];
    lp->outcome = S->flag2;
    lp->failed = S->flag1;
    lp->iterations = (int)S->n;
    lp->residual = S->x;
    for (uint32_t m = 0; m < lp->nmembers; m++) {
        Inst *I = lp->members[m];
        invalidate_all(I);
        if (lp->outcome == GSI_LOOP_CONVERGED) {
            if (I->S->fresh & GSI_FRESH_VALUES) memset(I->valid, 1, I->n_cached);
            if (I->S->fresh & GSI_FRESH_DERIVS) memset(I->dvalid, 1, I->cfg.n_out);
        }
    }
    if (lp->outcome == GSI_LOOP_FAILED && lp->failed >= 0 && (uint32_t)lp->failed < lp->ncalls) {
        Inst *who = lp->who[lp->failed];
        set_blame(who, lp->set[lp->failed] ? GSI_SET_REAL : GSI_GET_REAL, S->status);
        return S->status > 1 ? S->status : 3;
    }
    if (lp->outcome == GSI_LOOP_NOT_CONVERGED) return 3;
    return s;
}

EXPORT fmi2Status gsiso_loop_run(void *loop, const uint32_t *vr, size_t n, double *value) {
    (void)vr; (void)n; (void)value;
    LOCKED(fmi2Status, loop_run(loop));
}

/* What the executor calls in place of each get of a loop iterated in a host: the value is
 * already where the get would have put it; the executor checks that it is finite. */
EXPORT fmi2Status gsiso_loop_read(void *c, const uint32_t *vr, size_t n, double *value) {
    (void)c; (void)vr; (void)n; (void)value;
    return 0;
}

/* The last request's outcome (GSI_LOOP_*), iterations and residual. */
EXPORT int gsiso_loop_outcome(void *loop, int *iterations, double *residual) {
    HostLoop *lp = loop;
    pthread_mutex_lock(&lock);
    int outcome = lp->outcome;
    *iterations = lp->iterations;
    *residual = lp->residual;
    pthread_mutex_unlock(&lock);
    return outcome;
}

/* Where the messages' time went, summed over all of them since the shim was loaded (with
 * $GRIDSYNC_ISOLATION_PROFILE=1, else zeros): out[0] messages timed, [1] from the post to the
 * host beginning it (its wake-up), [2] the host's work, [3] the master's own work between its
 * post and its wait for the reply, [4] the master's wait, [5] from the host's reply to the
 * master seeing it, [6] messages the host slept for, [7] replies the master slept for, [8]
 * decisions whether to spin (adapt), [9] of them for spinning. */
EXPORT void gsiso_profile(double *out) {
    pthread_mutex_lock(&lock);
    double wake = prof.wake, work = prof.work, sleeps = prof.host_sleeps;
    for (Host *h = hosts; h; h = h->next) {
        wake += h->H->sum_wake;
        work += h->H->sum_work;
        sleeps += h->H->host_sleeps;
    }
    out[0] = prof.count; out[1] = wake; out[2] = work; out[3] = prof.ahead; out[4] = prof.wait;
    out[5] = prof.reply; out[6] = sleeps; out[7] = prof.sleeps;
    double decisions = prof.decisions, spins = prof.spins;
    for (Host *h = hosts; h; h = h->next) decisions += h->decisions, spins += h->spins;
    out[8] = decisions; out[9] = spins;
    pthread_mutex_unlock(&lock);
}

static void host_release(Host *h) {
    for (Host **p = &hosts; *p; p = &(*p)->next)
        if (*p == h) {
            *p = h->next;
            break;
        }
    if (h->R) {
        prof.wake += h->H->sum_wake;
        prof.work += h->H->sum_work;
        prof.host_sleeps += h->H->host_sleeps;
        prof.decisions += h->decisions;
        prof.spins += h->spins;
        munmap(h->R, GSI_REGION_BYTES);
    }
    for (HostLoop *lp = h->loops, *next; lp; lp = next) {
        next = lp->next;
        loop_free(lp);
    }
    free(h);
}

static void reap(Host *h) {
    int st;
    for (int i = 0; i < 200; i++) {              /* up to 2 s for a clean exit */
        if (waitpid(h->pid, &st, WNOHANG) != 0) return;
        struct timespec ts = {0, 10000000L};
        nanosleep(&ts, NULL);
    }
    kill(h->pid, SIGKILL);
    waitpid(h->pid, &st, 0);
}

static void kill_host(Host *h) {
    if (h->state == ALIVE) {
        kill(h->pid, SIGKILL);
        waitpid(h->pid, NULL, 0);
        h->state = SIGNALLED;
        h->detail = SIGKILL;
    }
}

/* Forget I (its host keeps running for the others; the last one's host goes). */
static void release(Inst *I) {
    Host *h = I->host;
    if (blame.inst == I) blame.inst = NULL;
    if (h) {
        if (I->S && I->S->step_pending) h->nsteps--;
        if (I->queued) {
            uint32_t m = 0;
            for (uint32_t k = 0; k < h->nqueue; k++) if (h->queue[k] != I->idx) h->queue[m++] = h->queue[k];
            h->nqueue = m;
        }
        h->inst[I->idx] = NULL;
        if (--h->live <= 0) {
            if (h->abandoned) kill_host(h);
            else if (h->state == ALIVE) reap(h);
            host_release(h);
        }
    }
    free(I->cfg.out_vr); free(I->cfg.in_vr); free(I->cfg.dep);
    free(I->outs); free(I->ins); free(I->valid); free(I->dvalid); free(I->strings);
    free(I);
}

/* A new host process for `cf`'s binary; NULL (and a message) when it cannot start. */
static Host *spawn(Inst *I, Config *cf) {
    Host *h = calloc(1, sizeof(Host));
    if (!h) return NULL;
    snprintf(h->label, sizeof h->label, "%s", cf->label);
    snprintf(h->group, sizeof h->group, "%s", cf->group);
    h->exclusive = cf->exclusive;
    h->timeout = cf->timeout;
    int fd = memfd_create("gridsync-fmu", MFD_CLOEXEC);
    if (fd < 0 || ftruncate(fd, GSI_REGION_BYTES) != 0) {
        say(I, 3, "%s: cannot create the shared memory of the isolated process: %s", cf->label,
            strerror(errno));
        if (fd >= 0) close(fd);
        free(h);
        return NULL;
    }
    h->R = mmap(NULL, GSI_REGION_BYTES, PROT_READ | PROT_WRITE, MAP_SHARED, fd, 0);
    if (h->R == MAP_FAILED) {
        say(I, 3, "%s: cannot map the shared memory: %s", cf->label, strerror(errno));
        close(fd);
        free(h);
        return NULL;
    }
    h->H = h->R;
    const char *spin_env = getenv("GRIDSYNC_ISOLATION_SPIN_US");
    h->H->spin_s = spin_env && *spin_env ? atof(spin_env) * 1e-6 : SPIN_S;
    h->H->timed = cf->timeout > 0;
    /* $GRIDSYNC_ISOLATION_ADAPT=0: always spin (within gsi_spin's bounds) */
    const char *adapt_env = getenv("GRIDSYNC_ISOLATION_ADAPT");
    h->adaptive = !(adapt_env && strcmp(adapt_env, "0") == 0);
    h->H->current = -1;
    if (profiling < 0) {
        const char *p = getenv("GRIDSYNC_ISOLATION_PROFILE");
        profiling = p && *p && strcmp(p, "0") != 0;
    }
    h->H->profile = (uint32_t)profiling;
    /* the master waits for the host's work (a plant's converters: tens of microseconds) on a
     * core of its own, so it spins longer than the host waits for the master */
    const char *wait_env = getenv("GRIDSYNC_ISOLATION_WAIT_US");
    gsi_spin_init(&h->spin, wait_env && *wait_env ? atof(wait_env) * 1e-6
                                                  : h->H->spin_s * MASTER_SPIN);
    char fdtext[32];
    snprintf(fdtext, sizeof fdtext, "%d", fd);
    char *argv[] = {cf->host, fdtext, cf->binary, cf->label, NULL};
    pid_t parent = getpid();
    pid_t pid = fork();
    if (pid == 0) {                  /* only async-signal-safe calls until exec */
        fcntl(fd, F_SETFD, 0);
        if (getppid() != parent) _exit(126);
        execv(cf->host, argv);
        _exit(127);
    }
    close(fd);
    if (pid < 0) {
        say(I, 3, "%s: cannot start the isolated process: %s", cf->label, strerror(errno));
        munmap(h->R, GSI_REGION_BYTES);
        free(h);
        return NULL;
    }
    h->pid = pid;
    h->next = hosts;
    hosts = h;
    return h;
}

/* The host for an instance of `cf`: a live shared one of the same group (by default the same
 * binary, by content: each archive unpacks its own copy; the members of an algebraic loop
 * share one whatever their binaries) with a free slot. */
static Host *shared_host(const Config *cf) {
    if (cf->exclusive) return NULL;
    for (Host *h = hosts; h; h = h->next)
        if (!h->exclusive && h->state == ALIVE && h->live < GSI_SLOTS && h->timeout == cf->timeout &&
            strcmp(h->group, cf->group) == 0)
            return h;
    return NULL;
}

static fmi2Component instantiate(const char *name, int type, const char *guid, const char *res,
                                 const fmi2CallbackFunctions *functions, int visible,
                                 int loggingOn) {
    Inst *I = calloc(1, sizeof(Inst));
    failed_state = failed_detail = 0;
    if (!I) return NULL;
    snprintf(I->name, sizeof I->name, "%s", name ? name : "");
    if (functions) I->cb = *functions;
    if (!have_pending) {
        say(I, 3, "fmi2Instantiate of the isolation shim without gsiso_configure");
        free(I);
        return NULL;
    }
    I->cfg = pending;
    have_pending = 0;
    memset(&pending, 0, sizeof pending);
    Config *cf = &I->cfg;
    I->n_cached = cf->n_out;
    I->outs = malloc(sizeof(Slot) * (cf->n_out + LEARN_MAX + 1));
    I->ins = malloc(sizeof(Slot) * (cf->n_in + 1));
    I->valid = calloc(cf->n_out + LEARN_MAX + 1, 1);
    I->dvalid = calloc(cf->n_out + LEARN_MAX + 1, 1);
    for (uint32_t i = 0; i < cf->n_out; i++) I->outs[i] = (Slot){cf->out_vr[i], i};
    for (uint32_t i = 0; i < cf->n_in; i++) I->ins[i] = (Slot){cf->in_vr[i], i};
    qsort(I->outs, cf->n_out, sizeof(Slot), by_vr);
    qsort(I->ins, cf->n_in, sizeof(Slot), by_vr);
    if (type != 1) {
        say(I, 3, "%s: the isolation shim runs co-simulation instances only", cf->label);
        release(I);
        return NULL;
    }
    size_t ln = strlen(name ? name : "") + 1, lg = strlen(guid ? guid : "") + 1,
           lr = strlen(res ? res : "") + 1, lb = strlen(cf->binary) + 1, ll = strlen(cf->label) + 1;
    if (ln + lg + lr + lb + ll > GSI_STR) {
        say(I, 3, "%s: instance name, GUID and resource location are too long", cf->label);
        release(I);
        return NULL;
    }
    Host *h = shared_host(cf);
    if (!h && !(h = spawn(I, cf))) {
        release(I);
        return NULL;
    }
    uint32_t idx = 0;
    while (h->inst[idx]) idx++;
    I->host = h;
    I->idx = idx;
    h->inst[idx] = I;
    h->live++;
    gsi_slot *S = I->S = gsi_slot_at(h->R, idx);
    memset(S, 0, offsetof(gsi_slot, out_vr));
    S->n_out = cf->n_out;
    S->n_der = cf->n_out;
    S->want_derivs = (uint32_t)cf->want_derivs;
    memcpy(S->out_vr, cf->out_vr, sizeof(uint32_t) * cf->n_out);
    memcpy(S->str, name ? name : "", ln);
    memcpy(S->str + ln, guid ? guid : "", lg);
    memcpy(S->str + ln + lg, res ? res : "", lr);
    /* the host may serve instances of several binaries: each names its own */
    memcpy(S->str + ln + lg + lr, cf->binary, lb);
    memcpy(S->str + ln + lg + lr + lb, cf->label, ll);
    S->flag1 = visible;
    S->flag2 = loggingOn;
    if (flush(I, GSI_INSTANTIATE) > 1) {
        failed_state = h->state;
        failed_detail = h->detail;
        if (h->live == 1) kill_host(h);
        release(I);
        return NULL;
    }
    return I;
}

EXPORT fmi2Component fmi2Instantiate(const char *name, int type, const char *guid, const char *res,
                                     const fmi2CallbackFunctions *functions, int visible,
                                     int loggingOn) {
    LOCKED(fmi2Component, instantiate(name, type, guid, res, functions, visible, loggingOn));
}

EXPORT void fmi2FreeInstance(fmi2Component c) {
    Inst *I = c;
    if (!I) return;
    pthread_mutex_lock(&lock);
    if (I->host->state == ALIVE) flush(I, GSI_FREE);
    release(I);
    pthread_mutex_unlock(&lock);
}

/* Forgets the instance without calling its FMU (after fmi2Fatal nothing may be called): its host
 * process ends when no other instance uses it. */
EXPORT void gsiso_discard(fmi2Component c) {
    Inst *I = c;
    if (!I) return;
    pthread_mutex_lock(&lock);
    if (I->host->state == ALIVE) settle(I);
    if (I->host->live == 1) kill_host(I->host);
    I->host->abandoned = 1;
    release(I);
    pthread_mutex_unlock(&lock);
}

static fmi2Status set_debug(Inst *I, int loggingOn, size_t n, const char *const cats[]) {
    if (I->host->state != ALIVE) return dead(I);
    { fmi2Status q_ = settle(I); if (q_ > 1) return q_; }
    size_t off = 0;
    for (size_t i = 0; i < n; i++) {
        size_t l = strlen(cats[i]) + 1;
        if (off + l > GSI_STR || i >= 1024) {
            say(I, 3, "fmi2SetDebugLogging: too many categories");
            return 3;
        }
        memcpy(I->S->str + off, cats[i], l);
        off += l;
    }
    I->S->n = (uint32_t)n;
    I->S->flag1 = loggingOn;
    return flush(I, GSI_SET_DEBUG);
}

EXPORT fmi2Status fmi2SetDebugLogging(fmi2Component c, int loggingOn, size_t n, const char *const cats[]) {
    LOCKED(fmi2Status, set_debug(c, loggingOn, n, cats));
}

static fmi2Status setup(Inst *I, int tolDefined, double tol, double start, int stopDefined,
                        double stop) {
    { fmi2Status q_ = settle(I); if (q_ > 1) return q_; }
    I->S->flag1 = tolDefined; I->S->x = tol; I->S->t = start; I->S->flag2 = stopDefined; I->S->h = stop;
    invalidate_all(I);
    return flush(I, GSI_SETUP);
}

EXPORT fmi2Status fmi2SetupExperiment(fmi2Component c, int tolDefined, double tol, double start,
                                      int stopDefined, double stop) {
    LOCKED(fmi2Status, setup(c, tolDefined, tol, start, stopDefined, stop));
}

static fmi2Status plain(Inst *I, int op) {
    { fmi2Status q_ = settle(I); if (q_ > 1) return q_; }
    invalidate_all(I);
    fmi2Status s = flush(I, op);
    if (op == GSI_EXIT_INIT && s <= 1) I->initialized = 1;
    if (op == GSI_RESET || op == GSI_TERMINATE) I->initialized = 0;
    return s;
}

#define PLAIN(fname, op)                        \
    EXPORT fmi2Status fname(fmi2Component c) {  \
        LOCKED(fmi2Status, plain(c, op));       \
    }
PLAIN(fmi2EnterInitializationMode, GSI_ENTER_INIT)
PLAIN(fmi2ExitInitializationMode, GSI_EXIT_INIT)
PLAIN(fmi2Terminate, GSI_TERMINATE)
PLAIN(fmi2Reset, GSI_RESET)

static int too_many(Inst *I, size_t n, const char *fname) {
    if (n <= GSI_MAXN) return 0;
    say(I, 3, "%s: %zu values in one call; the isolated process takes at most %d", fname, n, GSI_MAXN);
    return 1;
}

/* Room in I's queue for a call that must follow everything queued so far: a queued step runs
 * last in its queue, so a set after it goes only after a flush. */
static fmi2Status make_room(Inst *I, uint32_t used, size_t n) {
    if (!I->S->step_pending && used + n <= GSI_MAXN) return 0;
    return flush(I, -1);
}

static fmi2Status set_real(Inst *I, const uint32_t vr[], size_t n, const double value[]) {
    gsi_slot *S = I->S;
    if (I->host->state != ALIVE) return dead(I);
    { fmi2Status q_ = settle(I); if (q_ > 1) return q_; }
    if (too_many(I, n, "fmi2SetReal")) return 3;
    fmi2Status s = make_room(I, S->n_pset, n);
    if (s > 1) return s;
    for (size_t i = 0; i < n; i++) {
        uint32_t k = 0;
        while (k < S->n_pset && S->pset_vr[k] != vr[i]) k++;
        S->pset_vr[k] = vr[i];
        S->pset_val[k] = value[i];
        if (k == S->n_pset) S->n_pset++;
        invalidate_for(I, vr[i]);
    }
    return enqueue(I);
}

EXPORT fmi2Status fmi2SetReal(fmi2Component c, const uint32_t vr[], size_t n, const double value[]) {
    LOCKED(fmi2Status, set_real(c, vr, n, value));
}

static fmi2Status set_der(Inst *I, const uint32_t vr[], size_t n, const int32_t order[],
                          const double value[]) {
    gsi_slot *S = I->S;
    if (I->host->state != ALIVE) return dead(I);
    { fmi2Status q_ = settle(I); if (q_ > 1) return q_; }
    if (too_many(I, n, "fmi2SetRealInputDerivatives")) return 3;
    fmi2Status s = make_room(I, S->n_pder, n);
    if (s > 1) return s;
    for (size_t i = 0; i < n; i++) {
        uint32_t k = 0;
        while (k < S->n_pder && (S->pder_vr[k] != vr[i] || S->pder_order[k] != order[i])) k++;
        S->pder_vr[k] = vr[i];
        S->pder_order[k] = order[i];
        S->pder_val[k] = value[i];
        if (k == S->n_pder) S->n_pder++;
    }
    memset(I->dvalid, 0, I->n_cached + 1);
    return enqueue(I);
}

EXPORT fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const uint32_t vr[], size_t n,
                                              const int32_t order[], const double value[]) {
    LOCKED(fmi2Status, set_der(c, vr, n, order, value));
}

static int cached(Inst *I, const uint32_t vr[], size_t n, double value[]) {
    for (size_t i = 0; i < n; i++) {
        Slot *o = find(I->outs, I->n_cached, vr[i]);
        if (!o || !I->valid[o->index]) return 0;
        value[i] = I->S->out_val[o->index];
    }
    return 1;
}

/* Once initialized, the values read that are not cached yet join the refreshed ones. */
static void learn(Inst *I, const uint32_t vr[], size_t n) {
    if (!I->initialized) return;
    int added = 0;
    for (size_t i = 0; i < n && I->n_cached < I->cfg.n_out + LEARN_MAX; i++) {
        if (find(I->outs, I->n_cached, vr[i])) continue;
        uint32_t k = I->n_cached++;
        I->S->out_vr[k] = vr[i];
        I->valid[k] = I->dvalid[k] = 0;
        I->outs[k] = (Slot){vr[i], k};
        qsort(I->outs, I->n_cached, sizeof(Slot), by_vr);
        added = 1;
    }
    if (added) I->S->n_out = I->n_cached;
}

static fmi2Status get_real(Inst *I, const uint32_t vr[], size_t n, double value[]) {
    gsi_slot *S = I->S;
    if (I->host->state != ALIVE) return dead(I);
    { fmi2Status q_ = settle(I); if (q_ > 1) return q_; }
    if (cached(I, vr, n, value)) return 0;
    if (too_many(I, n, "fmi2GetReal")) return 3;
    int all_cached = 1;
    for (size_t i = 0; i < n && all_cached; i++) all_cached = find(I->outs, I->n_cached, vr[i]) != NULL;
    if (all_cached && I->queued) {           /* the queue's refresh answers it */
        fmi2Status s = flush(I, -1);
        if (s > 1) return s;
        if (cached(I, vr, n, value)) return s;
    }
    learn(I, vr, n);
    int any = 0;
    for (size_t i = 0; i < n && !any; i++) any = find(I->outs, I->n_cached, vr[i]) != NULL;
    memcpy(S->vr, vr, sizeof(uint32_t) * n);
    S->n = (uint32_t)n;
    S->flag1 = any;
    fmi2Status s = flush(I, GSI_GET_REAL);
    if (s <= 1) memcpy(value, S->rval, sizeof(double) * n);
    return s;
}

EXPORT fmi2Status fmi2GetReal(fmi2Component c, const uint32_t vr[], size_t n, double value[]) {
    LOCKED(fmi2Status, get_real(c, vr, n, value));
}

static int dcached(Inst *I, const uint32_t vr[], size_t n, const int32_t order[], double value[]) {
    for (size_t i = 0; i < n; i++) {
        Slot *o = find(I->outs, I->n_cached, vr[i]);
        if (!o || o->index >= I->cfg.n_out || order[i] != 1 || !I->dvalid[o->index]) return 0;
        value[i] = I->S->out_der[o->index];
    }
    return 1;
}

static fmi2Status get_der(Inst *I, const uint32_t vr[], size_t n, const int32_t order[],
                          double value[]) {
    gsi_slot *S = I->S;
    if (I->host->state != ALIVE) return dead(I);
    { fmi2Status q_ = settle(I); if (q_ > 1) return q_; }
    if (dcached(I, vr, n, order, value)) return 0;
    if (too_many(I, n, "fmi2GetRealOutputDerivatives")) return 3;
    if (I->queued && I->cfg.want_derivs) {
        fmi2Status s = flush(I, -1);
        if (s > 1) return s;
        if (dcached(I, vr, n, order, value)) return s;
    }
    memcpy(S->vr, vr, sizeof(uint32_t) * n);
    memcpy(S->ival, order, sizeof(int32_t) * n);
    S->n = (uint32_t)n;
    fmi2Status s = flush(I, GSI_GET_OUTDER);
    if (s <= 1) memcpy(value, S->rval, sizeof(double) * n);
    return s;
}

EXPORT fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const uint32_t vr[], size_t n,
                                               const int32_t order[], double value[]) {
    LOCKED(fmi2Status, get_der(c, vr, n, order, value));
}

static fmi2Status get_int(Inst *I, int op, const uint32_t vr[], size_t n, int32_t value[]) {
    if (I->host->state != ALIVE) return dead(I);
    { fmi2Status q_ = settle(I); if (q_ > 1) return q_; }
    if (too_many(I, n, op_name(op))) return 3;
    memcpy(I->S->vr, vr, sizeof(uint32_t) * n);
    I->S->n = (uint32_t)n;
    fmi2Status s = flush(I, op);
    if (s <= 1) memcpy(value, I->S->ival, sizeof(int32_t) * n);
    return s;
}

/* Queued like fmi2SetReal (the queue runs the Real, then the Integer, then the Boolean sets):
 * the order among variables of different types is not observable before the next call that
 * needs an answer, which flushes them all. */
static fmi2Status set_int(Inst *I, int op, const uint32_t vr[], size_t n, const int32_t value[]) {
    gsi_slot *S = I->S;
    if (I->host->state != ALIVE) return dead(I);
    { fmi2Status q_ = settle(I); if (q_ > 1) return q_; }
    if (too_many(I, n, op_name(op))) return 3;
    int boolean = op == GSI_SET_BOOLEAN;
    uint32_t *count = boolean ? &S->n_pbool : &S->n_pint;
    fmi2Status s = make_room(I, *count, n);
    if (s > 1) return s;
    uint32_t *qvr = boolean ? S->pbool_vr : S->pint_vr;
    int32_t *qval = boolean ? S->pbool_val : S->pint_val;
    for (size_t i = 0; i < n; i++) {
        uint32_t k = 0;
        while (k < *count && qvr[k] != vr[i]) k++;
        qvr[k] = vr[i];
        qval[k] = value[i];
        if (k == *count) (*count)++;
    }
    invalidate_all(I);       /* value references are unique per type only: no Real input lookup */
    return enqueue(I);
}

EXPORT fmi2Status fmi2GetInteger(fmi2Component c, const uint32_t vr[], size_t n, int32_t value[]) {
    LOCKED(fmi2Status, get_int(c, GSI_GET_INTEGER, vr, n, value));
}
EXPORT fmi2Status fmi2GetBoolean(fmi2Component c, const uint32_t vr[], size_t n, int32_t value[]) {
    LOCKED(fmi2Status, get_int(c, GSI_GET_BOOLEAN, vr, n, value));
}
EXPORT fmi2Status fmi2SetInteger(fmi2Component c, const uint32_t vr[], size_t n, const int32_t value[]) {
    LOCKED(fmi2Status, set_int(c, GSI_SET_INTEGER, vr, n, value));
}
EXPORT fmi2Status fmi2SetBoolean(fmi2Component c, const uint32_t vr[], size_t n, const int32_t value[]) {
    LOCKED(fmi2Status, set_int(c, GSI_SET_BOOLEAN, vr, n, value));
}

/* Deferred: returns at once; its status comes with the call that flushes it. */
static fmi2Status do_step(Inst *I, double t, double h, int noSetPrior) {
    gsi_slot *S = I->S;
    if (I->host->state != ALIVE) return dead(I);
    { fmi2Status q_ = settle(I); if (q_ > 1) return q_; }
    if (S->step_pending) {
        fmi2Status s = flush(I, -1);
        if (s > 1) return s;
    }
    S->step_t = t;
    S->step_h = h;
    S->step_flag = noSetPrior;
    S->step_pending = 1;
    if (!I->host->stepping) {
        /* both sides' waits so far were initialization's, apart by the master's Python:
         * the estimates start afresh for the run's, and so does the spin decision (adapt) */
        I->host->stepping = 1;
        gsi_spin_init(&I->host->spin, I->host->spin.max);
        gsi_store(&I->host->H->spin_epoch, gsi_load(&I->host->H->spin_epoch) + 1);
    }
    invalidate_all(I);
    enqueue(I);
    /* the host's last instance to step: its message goes now, the host steps them all while
     * the master goes on (other FMUs' steps); the reply is taken in at the next call. A host
     * that iterates a loop keeps them for the loop's message: the loop needs them first */
    if (++I->host->nsteps == I->host->live && !I->host->loops) post(I->host, NULL);
    return 0;
}

EXPORT fmi2Status fmi2DoStep(fmi2Component c, double t, double h, int noSetPrior) {
    LOCKED(fmi2Status, do_step(c, t, h, noSetPrior));
}

/* Strings travel one after the other in the slot's str[] (GSI_STR bytes in all). A set is a
 * request like fmi2SetInteger: the flush runs the instance's queued real sets before it. */
static fmi2Status get_str(Inst *I, const uint32_t vr[], size_t n, const char *value[]) {
    if (I->host->state != ALIVE) return dead(I);
    { fmi2Status q_ = settle(I); if (q_ > 1) return q_; }
    if (too_many(I, n, "fmi2GetString")) return 3;
    if (!I->strings && !(I->strings = malloc(GSI_STR))) {
        say(I, 3, "fmi2GetString: out of memory");
        return 3;
    }
    memcpy(I->S->vr, vr, sizeof(uint32_t) * n);
    I->S->n = (uint32_t)n;
    fmi2Status s = flush(I, GSI_GET_STRING);
    if (s > 1) return s;
    memcpy(I->strings, I->S->str, GSI_STR);
    size_t off = 0;
    for (size_t k = 0; k < n; k++) {
        value[k] = I->strings + off;
        off += strnlen(I->strings + off, GSI_STR - off) + 1;
    }
    return s;
}

static fmi2Status set_str(Inst *I, const uint32_t vr[], size_t n, const char *const value[]) {
    if (I->host->state != ALIVE) return dead(I);
    { fmi2Status q_ = settle(I); if (q_ > 1) return q_; }
    if (too_many(I, n, "fmi2SetString")) return 3;
    size_t off = 0;
    for (size_t k = 0; k < n; k++) {
        if (!value[k]) {
            say(I, 3, "fmi2SetString: value %zu (value reference %u) is NULL", k, vr[k]);
            return 3;
        }
        size_t l = strlen(value[k]) + 1;
        if (off + l > GSI_STR) {
            say(I, 3, "fmi2SetString: the values take more than the %d bytes an isolated process "
                      "takes in one call", GSI_STR);
            return 3;
        }
        memcpy(I->S->str + off, value[k], l);
        off += l;
    }
    memcpy(I->S->vr, vr, sizeof(uint32_t) * n);
    I->S->n = (uint32_t)n;
    invalidate_all(I);
    return flush(I, GSI_SET_STRING);
}

EXPORT fmi2Status fmi2GetString(fmi2Component c, const uint32_t *vr, size_t n, const char **v) {
    LOCKED(fmi2Status, get_str(c, vr, n, v));
}
EXPORT fmi2Status fmi2SetString(fmi2Component c, const uint32_t *vr, size_t n, const char *const *v) {
    LOCKED(fmi2Status, set_str(c, vr, n, v));
}

/* FMU states stay in the host process: the shim's fmi2FMUstate is the host's pointer, which it
 * never dereferences (a state belongs to its instance's host). Requests, in order with the
 * queued calls; a serialized state travels in the slot's string area (GSI_STR bytes at most). */
static fmi2Status state_call(Inst *I, int op, void **state, size_t *bytes, char *buf) {
    gsi_slot *S = I->S;
    if (I->host->state != ALIVE) return dead(I);
    { fmi2Status q_ = settle(I); if (q_ > 1) return q_; }
    S->state = (uint64_t)(uintptr_t)(state ? *state : NULL);
    S->bytes = bytes ? *bytes : 0;
    if ((op == GSI_SERIALIZE || op == GSI_DESERIALIZE) && S->bytes > GSI_STR) {
        say(I, 3, "%s: a state of %zu bytes; an isolated process takes at most %d", op_name(op),
            (size_t)S->bytes, GSI_STR);
        return 3;
    }
    if (op == GSI_DESERIALIZE) memcpy(S->str, buf, (size_t)S->bytes);
    if (op == GSI_SET_STATE) invalidate_all(I);
    fmi2Status s = flush(I, op);
    if (s > 1) return s;
    if (op == GSI_GET_STATE || op == GSI_FREE_STATE || op == GSI_DESERIALIZE)
        *state = (void *)(uintptr_t)S->state;
    if (op == GSI_STATE_SIZE) *bytes = (size_t)S->bytes;
    if (op == GSI_SERIALIZE) memcpy(buf, S->str, (size_t)S->bytes);
    return s;
}

EXPORT fmi2Status fmi2GetFMUstate(fmi2Component c, void **s) {
    LOCKED(fmi2Status, state_call(c, GSI_GET_STATE, s, NULL, NULL));
}
EXPORT fmi2Status fmi2SetFMUstate(fmi2Component c, void *s) {
    LOCKED(fmi2Status, state_call(c, GSI_SET_STATE, &s, NULL, NULL));
}
EXPORT fmi2Status fmi2FreeFMUstate(fmi2Component c, void **s) {
    if (!s || !*s) return 0;
    LOCKED(fmi2Status, state_call(c, GSI_FREE_STATE, s, NULL, NULL));
}
EXPORT fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, void *s, size_t *n) {
    LOCKED(fmi2Status, state_call(c, GSI_STATE_SIZE, &s, n, NULL));
}
EXPORT fmi2Status fmi2SerializeFMUstate(fmi2Component c, void *s, char *b, size_t n) {
    LOCKED(fmi2Status, state_call(c, GSI_SERIALIZE, &s, &n, b));
}
EXPORT fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const char *b, size_t n, void **s) {
    LOCKED(fmi2Status, state_call(c, GSI_DESERIALIZE, s, &n, (char *)b));
}

/* The rest of FMI 2.0 co-simulation, not forwarded (the harness does not call them). */
EXPORT const char *fmi2GetTypesPlatform(void) { return "default"; }
EXPORT const char *fmi2GetVersion(void) { return "2.0"; }

static fmi2Status unsupported(fmi2Component c, const char *fname) {
    say(c, 3, "%s is not available for an FMU run in its own process", fname);
    return 3;
}

EXPORT fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const uint32_t *a, size_t na,
                                               const uint32_t *b, size_t nb, const double *x, double *y) {
    (void)a; (void)na; (void)b; (void)nb; (void)x; (void)y;
    return unsupported(c, "fmi2GetDirectionalDerivative");
}
EXPORT fmi2Status fmi2CancelStep(fmi2Component c) { return unsupported(c, "fmi2CancelStep"); }
EXPORT fmi2Status fmi2GetStatus(fmi2Component c, int k, int *v) { (void)k; (void)v; return unsupported(c, "fmi2GetStatus"); }
EXPORT fmi2Status fmi2GetRealStatus(fmi2Component c, int k, double *v) { (void)k; (void)v; return unsupported(c, "fmi2GetRealStatus"); }
EXPORT fmi2Status fmi2GetIntegerStatus(fmi2Component c, int k, int *v) { (void)k; (void)v; return unsupported(c, "fmi2GetIntegerStatus"); }
EXPORT fmi2Status fmi2GetBooleanStatus(fmi2Component c, int k, int *v) { (void)k; (void)v; return unsupported(c, "fmi2GetBooleanStatus"); }
EXPORT fmi2Status fmi2GetStringStatus(fmi2Component c, int k, const char **v) { (void)k; (void)v; return unsupported(c, "fmi2GetStringStatus"); }
