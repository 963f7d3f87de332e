/* The isolation shim: an FMI 2.0 co-simulation binary that runs the real FMU in a host process.
 *
 * The parent loads this library in place of the FMU's own binary; every instance gets its own
 * host process (host.c) and shared region (protocol.h). Before fmi2Instantiate, the loader calls
 * gsiso_configure with the host executable, the real binary and what to cache: the outputs, the
 * inputs and which outputs depend on which inputs (ModelStructure). fmi2SetReal and
 * fmi2SetRealInputDerivatives are queued and travel with the next request; each fmi2DoStep reply
 * carries all outputs (and their first derivatives), so fmi2GetReal of an output is answered
 * locally until a set of an input it depends on (or of anything else) invalidates it.
 * A host that dies or overruns the call timeout makes the call return fmi2Fatal with a logged
 * message naming the FMU file, the process, the signal or exit status; gsiso_state tells which.
 */
#define _GNU_SOURCE
#include <fcntl.h>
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

enum { ALIVE = 0, SIGNALLED = 1, EXITED = 2, TIMED_OUT = 3 };

typedef struct { uint32_t vr, index; } Slot;

typedef struct {
    char host[4096], binary[4096], label[1024];
    double timeout;
    uint32_t n_out, n_in;
    uint32_t *out_vr, *in_vr;
    unsigned char *dep;              /* n_out x n_in: output i depends on input j */
    int want_derivs;
} Config;

typedef struct {
    gsi_shm *S;
    pid_t pid;
    int state, detail;               /* detail: the signal or the exit status */
    Config cfg;
    char name[512];
    fmi2CallbackFunctions cb;
    Slot *outs, *ins;                /* sorted by vr */
    unsigned char *valid, *dvalid;   /* per output: cached value / first derivative usable */
    gsi_spin spin;
    double deadline, run_timeout;    /* CLOCK_MONOTONIC s when the run's time is up (0: never) */
} Inst;

static Config pending;
static int have_pending;
static int failed_state, failed_detail;   /* how the host of the last failed fmi2Instantiate ended */
static const double SPIN_S = 50e-6;   /* max spin of either side; $GRIDSYNC_ISOLATION_SPIN_US */
static const long long SLICE_NS = 20000000LL;   /* how often a silent host is checked on */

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
    gsi_shm *S = I->S;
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
    memset(I->valid, 0, I->cfg.n_out + 1);
    memset(I->dvalid, 0, I->cfg.n_out + 1);
}

/* A set of Real `vr`: the cached values of the outputs that depend on it directly (all of them
 * if it is no input), and every cached derivative: an output's time derivative follows the
 * state derivatives, which may depend on any input. */
static void invalidate_for(Inst *I, uint32_t vr) {
    memset(I->dvalid, 0, I->cfg.n_out + 1);
    Slot *in = find(I->ins, I->cfg.n_in, vr);
    if (!in) {
        memset(I->valid, 0, I->cfg.n_out + 1);
        return;
    }
    for (uint32_t o = 0; o < I->cfg.n_out; o++)
        if (I->cfg.dep[(size_t)o * I->cfg.n_in + in->index]) I->valid[o] = 0;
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
                            "fmi2GetRealOutputDerivatives", "fmi2DoStep"};

static fmi2Status dead(Inst *I) {
    say(I, 4, "the process of %s is gone; no further calls are possible", I->cfg.label);
    return 4;
}

static void ended(Inst *I, int st, int op) {
    if (WIFSIGNALED(st)) {
        I->state = SIGNALLED;
        I->detail = WTERMSIG(st);
        say(I, 4, "the process running %s (pid %d) was killed by signal %d (%s: %s) during %s",
            I->cfg.label, (int)I->pid, I->detail, signal_name(I->detail), strsignal(I->detail), OPS[op]);
    } else {
        I->state = EXITED;
        I->detail = WIFEXITED(st) ? WEXITSTATUS(st) : -1;
        say(I, 4, "the process running %s (pid %d) exited with status %d during %s", I->cfg.label,
            (int)I->pid, I->detail, OPS[op]);
    }
}

/* One round trip: the queued sets and the request `op`; the reply's status. */
static fmi2Status rpc(Inst *I, int op) {
    gsi_shm *S = I->S;
    if (I->state != ALIVE) return dead(I);
    S->op = op;
    S->log_len = 0;
    uint32_t old = gsi_load(&S->rep_seq);
    gsi_post(&S->req_seq, &S->req_waiting);
    double start = gsi_now();
    gsi_spin *spin = &I->spin;
    for (;;) {
        if (gsi_wait(&S->rep_seq, &S->rep_waiting, old, spin, SLICE_NS)) break;
        spin = NULL;
        int st;
        if (waitpid(I->pid, &st, WNOHANG) == I->pid) {
            replay(I);
            ended(I, st, op);
            return 4;
        }
        double now = gsi_now();
        int late = I->cfg.timeout > 0 && now - start > I->cfg.timeout;
        int over = I->deadline > 0 && now > I->deadline;
        if (late || over) {
            kill(I->pid, SIGKILL);
            waitpid(I->pid, &st, 0);
            replay(I);
            I->state = TIMED_OUT;
            I->detail = SIGKILL;
            if (late)
                say(I, 4, "%s of %s did not return within the step_timeout of %g s; its process "
                    "(pid %d) was killed (SIGKILL)", OPS[op], I->cfg.label, I->cfg.timeout, (int)I->pid);
            else
                say(I, 4, "%s of %s had not returned when the run_timeout of %g s ran out; its "
                    "process (pid %d) was killed (SIGKILL)", OPS[op], I->cfg.label, I->run_timeout,
                    (int)I->pid);
            return 4;
        }
    }
    S->n_pset = S->n_pder = 0;
    replay(I);
    if (S->fresh & GSI_FRESH_VALUES) memset(I->valid, 1, I->cfg.n_out);
    if (S->fresh & GSI_FRESH_DERIVS) memset(I->dvalid, 1, I->cfg.n_out);
    return S->status;
}

/* ---------------------------------------------------------------------------------------- */

EXPORT int gsiso_configure(const char *host, const char *binary, const char *label, double timeout,
                           uint32_t n_out, const uint32_t *out_vr, uint32_t n_in,
                           const uint32_t *in_vr, const unsigned char *dep, int want_derivs) {
    if (n_out > GSI_MAXN || strlen(host) >= sizeof pending.host ||
        strlen(binary) >= sizeof pending.binary)
        return 1;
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
    have_pending = 1;
    return 0;
}

/* 0 alive, 1 killed by a signal, 2 exited, 3 killed after the timeout; `detail`: signal or status. */
EXPORT int gsiso_state(fmi2Component c, int *detail) {
    Inst *I = c;
    if (detail) *detail = I->detail;
    return I->state;
}

/* The run's wall-clock limit: a call still running at `deadline` (CLOCK_MONOTONIC s) is killed. */
EXPORT void gsiso_set_deadline(fmi2Component c, double deadline, double run_timeout) {
    ((Inst *)c)->deadline = deadline;
    ((Inst *)c)->run_timeout = run_timeout;
}

/* gsiso_state of the host of the last fmi2Instantiate that failed (0: it did not die). */
EXPORT int gsiso_failed_state(int *detail) {
    if (detail) *detail = failed_detail;
    return failed_state;
}

EXPORT int gsiso_pid(fmi2Component c) { return (int)((Inst *)c)->pid; }

static void release(Inst *I) {
    if (I->S) munmap(I->S, sizeof(gsi_shm));
    free(I->cfg.out_vr); free(I->cfg.in_vr); free(I->cfg.dep);
    free(I->outs); free(I->ins); free(I->valid); free(I->dvalid);
    free(I);
}

static void reap(Inst *I) {
    int st;
    for (int i = 0; i < 200; i++) {              /* up to 2 s for a clean exit */
        if (waitpid(I->pid, &st, WNOHANG) != 0) return;
        struct timespec ts = {0, 10000000L};
        nanosleep(&ts, NULL);
    }
    kill(I->pid, SIGKILL);
    waitpid(I->pid, &st, 0);
}

EXPORT fmi2Component fmi2Instantiate(const char *name, int type, const char *guid, const char *res,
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
    I->outs = malloc(sizeof(Slot) * (cf->n_out + 1));
    I->ins = malloc(sizeof(Slot) * (cf->n_in + 1));
    I->valid = calloc(cf->n_out + 1, 1);
    I->dvalid = calloc(cf->n_out + 1, 1);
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
           lr = strlen(res ? res : "") + 1;
    if (ln + lg + lr > GSI_STR) {
        say(I, 3, "%s: instance name, GUID and resource location are too long", cf->label);
        release(I);
        return NULL;
    }
    int fd = memfd_create("gridsync-fmu", MFD_CLOEXEC);
    if (fd < 0 || ftruncate(fd, sizeof(gsi_shm)) != 0) {
        say(I, 3, "%s: cannot create the shared memory of the isolated process: %s", cf->label,
            strerror(errno));
        if (fd >= 0) close(fd);
        release(I);
        return NULL;
    }
    I->S = mmap(NULL, sizeof(gsi_shm), PROT_READ | PROT_WRITE, MAP_SHARED, fd, 0);
    if (I->S == MAP_FAILED) {
        I->S = NULL;
        say(I, 3, "%s: cannot map the shared memory: %s", cf->label, strerror(errno));
        close(fd);
        release(I);
        return NULL;
    }
    gsi_shm *S = I->S;
    S->n_out = cf->n_out;
    S->want_derivs = (uint32_t)cf->want_derivs;
    const char *spin_env = getenv("GRIDSYNC_ISOLATION_SPIN_US");
    S->spin_s = spin_env && *spin_env ? atof(spin_env) * 1e-6 : SPIN_S;
    gsi_spin_init(&I->spin, S->spin_s);
    memcpy(S->out_vr, cf->out_vr, sizeof(uint32_t) * cf->n_out);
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
        release(I);
        return NULL;
    }
    I->pid = pid;
    memcpy(S->str, name ? name : "", ln);
    memcpy(S->str + ln, guid ? guid : "", lg);
    memcpy(S->str + ln + lg, res ? res : "", lr);
    S->flag1 = visible;
    S->flag2 = loggingOn;
    if (rpc(I, GSI_INSTANTIATE) > 1) {
        failed_state = I->state;
        failed_detail = I->detail;
        if (I->state == ALIVE) {
            kill(I->pid, SIGKILL);
            waitpid(I->pid, NULL, 0);
        }
        release(I);
        return NULL;
    }
    return I;
}

EXPORT void fmi2FreeInstance(fmi2Component c) {
    Inst *I = c;
    if (!I) return;
    if (I->state == ALIVE) {
        rpc(I, GSI_FREE);
        if (I->state == ALIVE) reap(I);
    }
    release(I);
}

/* Ends the host process without calling the FMU (after fmi2Fatal nothing may be called). */
EXPORT void gsiso_discard(fmi2Component c) {
    Inst *I = c;
    if (!I) return;
    if (I->state == ALIVE) {
        kill(I->pid, SIGKILL);
        waitpid(I->pid, NULL, 0);
    }
    release(I);
}

EXPORT fmi2Status fmi2SetDebugLogging(fmi2Component c, int loggingOn, size_t n, const char *const cats[]) {
    Inst *I = c;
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
    return rpc(I, GSI_SET_DEBUG);
}

EXPORT fmi2Status fmi2SetupExperiment(fmi2Component c, int tolDefined, double tol, double start,
                                      int stopDefined, double stop) {
    Inst *I = c;
    I->S->flag1 = tolDefined; I->S->x = tol; I->S->t = start; I->S->flag2 = stopDefined; I->S->h = stop;
    invalidate_all(I);
    return rpc(I, GSI_SETUP);
}

#define PLAIN(fname, op)                        \
    EXPORT fmi2Status fname(fmi2Component c) {  \
        invalidate_all((Inst *)c);              \
        return rpc((Inst *)c, op);              \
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

EXPORT fmi2Status fmi2SetReal(fmi2Component c, const uint32_t vr[], size_t n, const double value[]) {
    Inst *I = c;
    gsi_shm *S = I->S;
    if (I->state != ALIVE) return dead(I);
    if (too_many(I, n, "fmi2SetReal")) return 3;
    if (S->n_pset + n > GSI_MAXN) {
        fmi2Status s = rpc(I, GSI_NOP);
        if (s > 1) return s;
    }
    for (size_t i = 0; i < n; i++) {
        uint32_t k = 0;
        while (k < S->n_pset && S->pset_vr[k] != vr[i]) k++;
        S->pset_vr[k] = vr[i];
        S->pset_val[k] = value[i];
        if (k == S->n_pset) S->n_pset++;
        invalidate_for(I, vr[i]);
    }
    return 0;
}

EXPORT fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const uint32_t vr[], size_t n,
                                              const int32_t order[], const double value[]) {
    Inst *I = c;
    gsi_shm *S = I->S;
    if (I->state != ALIVE) return dead(I);
    if (too_many(I, n, "fmi2SetRealInputDerivatives")) return 3;
    if (S->n_pder + n > GSI_MAXN) {
        fmi2Status s = rpc(I, GSI_NOP);
        if (s > 1) return s;
    }
    for (size_t i = 0; i < n; i++) {
        uint32_t k = 0;
        while (k < S->n_pder && (S->pder_vr[k] != vr[i] || S->pder_order[k] != order[i])) k++;
        S->pder_vr[k] = vr[i];
        S->pder_order[k] = order[i];
        S->pder_val[k] = value[i];
        if (k == S->n_pder) S->n_pder++;
    }
    memset(I->dvalid, 0, I->cfg.n_out + 1);
    return 0;
}

EXPORT fmi2Status fmi2GetReal(fmi2Component c, const uint32_t vr[], size_t n, double value[]) {
    Inst *I = c;
    gsi_shm *S = I->S;
    if (I->state != ALIVE) return dead(I);
    size_t i;
    int any_output = 0;
    for (i = 0; i < n; i++) {
        Slot *o = find(I->outs, I->cfg.n_out, vr[i]);
        if (!o || !I->valid[o->index]) break;
        value[i] = S->out_val[o->index];
    }
    if (i == n) return 0;
    if (too_many(I, n, "fmi2GetReal")) return 3;
    for (i = 0; i < n; i++) any_output |= find(I->outs, I->cfg.n_out, vr[i]) != NULL;
    memcpy(S->vr, vr, sizeof(uint32_t) * n);
    S->n = (uint32_t)n;
    S->flag1 = any_output;
    fmi2Status s = rpc(I, GSI_GET_REAL);
    if (s <= 1) memcpy(value, S->rval, sizeof(double) * n);
    return s;
}

EXPORT fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const uint32_t vr[], size_t n,
                                               const int32_t order[], double value[]) {
    Inst *I = c;
    gsi_shm *S = I->S;
    if (I->state != ALIVE) return dead(I);
    size_t i;
    for (i = 0; i < n; i++) {
        Slot *o = find(I->outs, I->cfg.n_out, vr[i]);
        if (!o || order[i] != 1 || !I->dvalid[o->index]) break;
        value[i] = S->out_der[o->index];
    }
    if (i == n) return 0;
    if (too_many(I, n, "fmi2GetRealOutputDerivatives")) return 3;
    memcpy(S->vr, vr, sizeof(uint32_t) * n);
    memcpy(S->ival, order, sizeof(int32_t) * n);
    S->n = (uint32_t)n;
    fmi2Status s = rpc(I, GSI_GET_OUTDER);
    if (s <= 1) memcpy(value, S->rval, sizeof(double) * n);
    return s;
}

static fmi2Status get_int(Inst *I, int op, const uint32_t vr[], size_t n, int32_t value[]) {
    if (I->state != ALIVE) return dead(I);
    if (too_many(I, n, OPS[op])) return 3;
    memcpy(I->S->vr, vr, sizeof(uint32_t) * n);
    I->S->n = (uint32_t)n;
    fmi2Status s = rpc(I, op);
    if (s <= 1) memcpy(value, I->S->ival, sizeof(int32_t) * n);
    return s;
}

static fmi2Status set_int(Inst *I, int op, const uint32_t vr[], size_t n, const int32_t value[]) {
    if (I->state != ALIVE) return dead(I);
    if (too_many(I, n, OPS[op])) return 3;
    memcpy(I->S->vr, vr, sizeof(uint32_t) * n);
    memcpy(I->S->ival, value, sizeof(int32_t) * n);
    I->S->n = (uint32_t)n;
    invalidate_all(I);       /* value references are unique per type only: no Real input lookup */
    return rpc(I, op);
}

EXPORT fmi2Status fmi2GetInteger(fmi2Component c, const uint32_t vr[], size_t n, int32_t value[]) {
    return get_int(c, GSI_GET_INTEGER, vr, n, value);
}
EXPORT fmi2Status fmi2GetBoolean(fmi2Component c, const uint32_t vr[], size_t n, int32_t value[]) {
    return get_int(c, GSI_GET_BOOLEAN, vr, n, value);
}
EXPORT fmi2Status fmi2SetInteger(fmi2Component c, const uint32_t vr[], size_t n, const int32_t value[]) {
    return set_int(c, GSI_SET_INTEGER, vr, n, value);
}
EXPORT fmi2Status fmi2SetBoolean(fmi2Component c, const uint32_t vr[], size_t n, const int32_t value[]) {
    return set_int(c, GSI_SET_BOOLEAN, vr, n, value);
}

EXPORT fmi2Status fmi2DoStep(fmi2Component c, double t, double h, int noSetPrior) {
    Inst *I = c;
    gsi_shm *S = I->S;
    S->t = t;
    S->h = h;
    S->flag1 = noSetPrior;
    invalidate_all(I);
    return rpc(I, GSI_DO_STEP);
}

/* The rest of FMI 2.0 co-simulation, not forwarded (the harness does not call them). */
EXPORT const char *fmi2GetTypesPlatform(void) { return "default"; }
EXPORT const char *fmi2GetVersion(void) { return "2.0"; }

static fmi2Status unsupported(fmi2Component c, const char *fname) {
    say(c, 3, "%s is not available for an FMU run in its own process", fname);
    return 3;
}
EXPORT fmi2Status fmi2GetString(fmi2Component c, const uint32_t *vr, size_t n, const char **v) {
    (void)vr; (void)n; (void)v; return unsupported(c, "fmi2GetString");
}
EXPORT fmi2Status fmi2SetString(fmi2Component c, const uint32_t *vr, size_t n, const char *const *v) {
    (void)vr; (void)n; (void)v; return unsupported(c, "fmi2SetString");
}
EXPORT fmi2Status fmi2GetFMUstate(fmi2Component c, void **s) { (void)s; return unsupported(c, "fmi2GetFMUstate"); }
EXPORT fmi2Status fmi2SetFMUstate(fmi2Component c, void *s) { (void)s; return unsupported(c, "fmi2SetFMUstate"); }
EXPORT fmi2Status fmi2FreeFMUstate(fmi2Component c, void **s) { (void)s; return unsupported(c, "fmi2FreeFMUstate"); }
EXPORT fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, void *s, size_t *n) {
    (void)s; (void)n; return unsupported(c, "fmi2SerializedFMUstateSize");
}
EXPORT fmi2Status fmi2SerializeFMUstate(fmi2Component c, void *s, char *b, size_t n) {
    (void)s; (void)b; (void)n; return unsupported(c, "fmi2SerializeFMUstate");
}
EXPORT fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const char *b, size_t n, void **s) {
    (void)s; (void)b; (void)n; return unsupported(c, "fmi2DeSerializeFMUstate");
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
