/* A host process of isolated FMU instances: loads the FMUs' real binaries and serves the shim's
 * messages for the instances of its slots (protocol.h) until the last of them is freed or the
 * parent dies. The instances of one host may be of several binaries (the members of an
 * algebraic loop share a host: README.md); each slot calls its own binary's functions.
 *
 * usage: gridsync-fmu-host SHM_FD BINARY LABEL   (the first instance's binary, loaded at once;
 *        LABEL: its FMU file's name, for messages; the others name theirs when instantiated)
 */
#define _GNU_SOURCE
#include <dlfcn.h>
#include <math.h>
#include <signal.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/mman.h>
#include <sys/prctl.h>

#include "futex.h"
#include "protocol.h"

typedef fmi2Component (*Instantiate_t)(const char *, int, const char *, const char *,
                                       const fmi2CallbackFunctions *, int, int);
typedef void (*Free_t)(fmi2Component);
typedef fmi2Status (*SetDebug_t)(fmi2Component, int, size_t, const char *const *);
typedef fmi2Status (*Setup_t)(fmi2Component, int, double, double, int, double);
typedef fmi2Status (*Plain_t)(fmi2Component);
typedef fmi2Status (*GetR_t)(fmi2Component, const uint32_t *, size_t, double *);
typedef fmi2Status (*SetR_t)(fmi2Component, const uint32_t *, size_t, const double *);
typedef fmi2Status (*GetI_t)(fmi2Component, const uint32_t *, size_t, int32_t *);
typedef fmi2Status (*SetI_t)(fmi2Component, const uint32_t *, size_t, const int32_t *);
typedef fmi2Status (*Der_t)(fmi2Component, const uint32_t *, size_t, const int32_t *, double *);
typedef fmi2Status (*DoStep_t)(fmi2Component, double, double, int);
typedef fmi2Status (*GetS_t)(fmi2Component, const uint32_t *, size_t, const char **);
typedef fmi2Status (*SetS_t)(fmi2Component, const uint32_t *, size_t, const char *const *);
typedef fmi2Status (*GetSt_t)(fmi2Component, void **);
typedef fmi2Status (*SetSt_t)(fmi2Component, void *);
typedef fmi2Status (*Size_t)(fmi2Component, void *, size_t *);
typedef fmi2Status (*Ser_t)(fmi2Component, void *, char *, size_t);
typedef fmi2Status (*DeSer_t)(fmi2Component, const char *, size_t, void **);

typedef struct {
    Instantiate_t Instantiate; Free_t FreeInstance; SetDebug_t SetDebugLogging; Setup_t SetupExperiment;
    Plain_t EnterInitializationMode, ExitInitializationMode, Terminate, Reset;
    GetR_t GetReal; SetR_t SetReal; GetI_t GetInteger, GetBoolean; SetI_t SetInteger, SetBoolean;
    Der_t SetRealInputDerivatives, GetRealOutputDerivatives; DoStep_t DoStep;
    GetS_t GetString; SetS_t SetString;
    GetSt_t GetFMUstate, FreeFMUstate; SetSt_t SetFMUstate; Size_t SerializedFMUstateSize;
    Ser_t SerializeFMUstate; DeSer_t DeSerializeFMUstate;
} Fmi;

typedef struct Binary {
    struct Binary *next;
    char path[4096];
    char error[1024];                /* why it could not be loaded ("": it was) */
    Fmi f;
} Binary;
static Binary *binaries;             /* every binary this host has loaded (or failed to) */
static const Fmi *FN[GSI_SLOTS];     /* per slot: its instance's binary */
#define FMI(i) (*FN[i])

static void *R;                      /* the shared region: header and slots */
static gsi_hdr *H;
static fmi2Component C[GSI_SLOTS];
static int initialized[GSI_SLOTS];   /* past fmi2ExitInitializationMode: outputs can be read */
static fmi2CallbackFunctions CB[GSI_SLOTS];
static int live;                     /* instances created and not freed */
static char preload_error[1024];     /* the embedded Python's runtime could not be loaded */

static void append_log(gsi_slot *S, int status, const char *category, const char *text) {
    size_t lc = strlen(category) + 1, lt = strlen(text) + 1, used = S->log_len;
    if (used + 4 + lc + lt > GSI_LOG) return;        /* full: keep the first messages */
    int32_t st = status;
    memcpy(S->log + used, &st, 4);
    memcpy(S->log + used + 4, category, lc);
    memcpy(S->log + used + 4 + lc, text, lt);
    __atomic_store_n(&S->log_len, (uint32_t)(used + 4 + lc + lt), __ATOMIC_SEQ_CST);
}

/* the instance's environment is its slot number */
static void logger(void *env, const char *instance, fmi2Status status, const char *category,
                   const char *message, ...) {
    char text[8192];
    va_list ap;
    va_start(ap, message);
    vsnprintf(text, sizeof text, message ? message : "", ap);
    va_end(ap);
    (void)instance;
    uint32_t i = (uint32_t)(uintptr_t)env;
    if (i < GSI_SLOTS) append_log(gsi_slot_at(R, i), status, category ? category : "", text);
}

#define SYM(name, field, required)                                                            \
    do {                                                                                      \
        *(void **)&b->f.field = dlsym(lib, "fmi2" name);                                      \
        if (!b->f.field && required && !b->error[0])                                          \
            snprintf(b->error, sizeof b->error, "%s: the binary does not export fmi2%s", label, name); \
    } while (0)

/* The binary at `path` (loaded on first use; `label` names its FMU in messages); whether it
 * loaded is in its `error`. NULL: no memory for it. */
static Binary *load(const char *path, const char *label) {
    for (Binary *b = binaries; b; b = b->next)
        if (strcmp(b->path, path) == 0) return b;
    Binary *b = calloc(1, sizeof *b);
    if (!b) return NULL;
    b->next = binaries;
    binaries = b;
    snprintf(b->path, sizeof b->path, "%s", path);
    if (preload_error[0]) {
        snprintf(b->error, sizeof b->error, "%s", preload_error);
        return b;
    }
    void *lib = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (!lib) {
        snprintf(b->error, sizeof b->error, "%s: cannot load its linux64 binary: %s", label,
                 dlerror());
        return b;
    }
    SYM("Instantiate", Instantiate, 1); SYM("FreeInstance", FreeInstance, 1);
    SYM("SetDebugLogging", SetDebugLogging, 1); SYM("SetupExperiment", SetupExperiment, 1);
    SYM("EnterInitializationMode", EnterInitializationMode, 1);
    SYM("ExitInitializationMode", ExitInitializationMode, 1);
    SYM("Terminate", Terminate, 1); SYM("Reset", Reset, 1);
    SYM("GetReal", GetReal, 1); SYM("SetReal", SetReal, 1);
    SYM("GetInteger", GetInteger, 1); SYM("SetInteger", SetInteger, 1);
    SYM("GetBoolean", GetBoolean, 1); SYM("SetBoolean", SetBoolean, 1);
    SYM("DoStep", DoStep, 1);
    SYM("SetRealInputDerivatives", SetRealInputDerivatives, 0);
    SYM("GetRealOutputDerivatives", GetRealOutputDerivatives, 0);
    SYM("GetString", GetString, 0); SYM("SetString", SetString, 0);
    SYM("GetFMUstate", GetFMUstate, 0); SYM("SetFMUstate", SetFMUstate, 0);
    SYM("FreeFMUstate", FreeFMUstate, 0); SYM("SerializedFMUstateSize", SerializedFMUstateSize, 0);
    SYM("SerializeFMUstate", SerializeFMUstate, 0); SYM("DeSerializeFMUstate", DeSerializeFMUstate, 0);
    return b;
}

/* FMU states: the host's pointers travel as opaque numbers; a serialized state in str[] */
static fmi2Status state_op(gsi_slot *S, uint32_t i) {
    fmi2Component c = C[i];
    void *p = (void *)(uintptr_t)S->state;
    size_t size = 0;
    fmi2Status r;
    const char *missing = NULL;
    switch (S->op) {
    case GSI_GET_STATE:
        if (!FMI(i).GetFMUstate) { missing = "fmi2GetFMUstate"; break; }
        r = FMI(i).GetFMUstate(c, &p);
        S->state = (uint64_t)(uintptr_t)p;
        return r;
    case GSI_SET_STATE:
        if (!FMI(i).SetFMUstate) { missing = "fmi2SetFMUstate"; break; }
        return FMI(i).SetFMUstate(c, p);
    case GSI_FREE_STATE:
        if (!FMI(i).FreeFMUstate) { missing = "fmi2FreeFMUstate"; break; }
        r = FMI(i).FreeFMUstate(c, &p);
        S->state = (uint64_t)(uintptr_t)p;
        return r;
    case GSI_STATE_SIZE:
        if (!FMI(i).SerializedFMUstateSize) { missing = "fmi2SerializedFMUstateSize"; break; }
        r = FMI(i).SerializedFMUstateSize(c, p, &size);
        S->bytes = size;
        return r;
    case GSI_SERIALIZE:
        if (!FMI(i).SerializeFMUstate) { missing = "fmi2SerializeFMUstate"; break; }
        if (S->bytes > GSI_STR) return 3;          /* the shim checked: not reached */
        return FMI(i).SerializeFMUstate(c, p, S->str, (size_t)S->bytes);
    case GSI_DESERIALIZE:
        if (!FMI(i).DeSerializeFMUstate) { missing = "fmi2DeSerializeFMUstate"; break; }
        if (S->bytes > GSI_STR) return 3;
        p = NULL;
        r = FMI(i).DeSerializeFMUstate(c, S->str, (size_t)S->bytes, &p);
        S->state = (uint64_t)(uintptr_t)p;
        return r;
    }
    char text[128];
    snprintf(text, sizeof text, "the binary does not export %s", missing ? missing : "that function");
    append_log(S, 3, "isolation", text);
    return 3;
}

static const char *strings[GSI_MAXN];

/* fmi2SetString: the shim wrote S->n strings one after the other into S->str (it checked that
 * they fit) */
static fmi2Status set_strings(gsi_slot *S, uint32_t i) {
    fmi2Component c = C[i];
    if (!FMI(i).SetString) {
        append_log(S, 3, "isolation", "the binary does not export fmi2SetString");
        return 3;
    }
    size_t off = 0, n = S->n < GSI_MAXN ? S->n : GSI_MAXN;
    for (size_t k = 0; k < n; k++) {
        if (off >= GSI_STR) return 3;
        strings[k] = S->str + off;
        off += strnlen(S->str + off, GSI_STR - off) + 1;
    }
    return FMI(i).SetString(c, S->vr, n, strings);
}

/* fmi2GetString: the values copied one after the other into S->str */
static fmi2Status get_strings(gsi_slot *S, uint32_t i) {
    fmi2Component c = C[i];
    if (!FMI(i).GetString) {
        append_log(S, 3, "isolation", "the binary does not export fmi2GetString");
        return 3;
    }
    size_t off = 0, n = S->n < GSI_MAXN ? S->n : GSI_MAXN;
    fmi2Status r = FMI(i).GetString(c, S->vr, n, strings);
    if (r > 1) return r;
    for (size_t k = 0; k < n; k++) {
        const char *v = strings[k] ? strings[k] : "";
        size_t l = strlen(v) + 1;
        if (off + l > GSI_STR) {
            append_log(S, 3, "isolation", "fmi2GetString: the values take more than the 64 KiB "
                                          "an isolated process can return in one call");
            return 3;
        }
        memcpy(S->str + off, v, l);
        off += l;
    }
    return r;
}

static const char *STATUS[] = {"fmi2OK", "fmi2Warning", "fmi2Discard", "fmi2Error", "fmi2Fatal", "fmi2Pending"};

static const char *status_name(int s) { return s >= 0 && s <= 5 ? STATUS[s] : "an unknown status"; }

static void begin(int32_t slot, int32_t op) {
    H->current_op = op;
    if (H->timed) H->call_start = gsi_now();    /* a clock read per call costs a tiny FMU 20 % */
    __atomic_store_n(&H->current, slot, __ATOMIC_SEQ_CST);
}

/* The values the shim caches (outputs and what it learned to read, and the outputs' first
 * derivatives) after the queued work or a read. A failure only means there is nothing to
 * cache: its messages are dropped, the shim asks again. */
static uint32_t refresh(uint32_t i) {
    gsi_slot *S = gsi_slot_at(R, i);
    uint32_t fresh = 0, mark = S->log_len;
    if (S->n_out == 0) return GSI_FRESH_VALUES;
    begin((int32_t)i, GSI_GET_REAL);
    if (FMI(i).GetReal(C[i], S->out_vr, S->n_out, S->out_val) <= 1) fresh |= GSI_FRESH_VALUES;
    if (fresh && S->want_derivs && S->n_der && FMI(i).GetRealOutputDerivatives) {
        static int32_t ones[GSI_MAXN];
        for (uint32_t k = 0; k < S->n_der; k++) ones[k] = 1;
        begin((int32_t)i, GSI_GET_OUTDER);
        if (FMI(i).GetRealOutputDerivatives(C[i], S->out_vr, S->n_der, ones, S->out_der) <= 1)
            fresh |= GSI_FRESH_DERIVS;
    }
    S->log_len = mark;
    return fresh;
}

/* A queued call that failed: logged with how many values it carried; the slot's queue_op says
   which call it was, for the shim's error text. */
static fmi2Status queued_call_failed(gsi_slot *S, fmi2Status s, const char *call, uint32_t n,
                                     int32_t op) {
    char text[128];
    snprintf(text, sizeof text, "%s (of %u queued values) returned %s", call, n, status_name(s));
    append_log(S, s, "isolation", text);
    S->queue_op = op;
    return s;
}

/* A slot's queue: its real sets, input derivatives and deferred step, then the refresh. */
static fmi2Status serve_queue(uint32_t i) {
    gsi_slot *S = gsi_slot_at(R, i);
    fmi2Status s = 0, r;
    S->fresh = 0;
    S->queue_op = GSI_NOP;
    if (!C[i]) {
        append_log(S, 3, "isolation", "no instance");
        return 3;
    }
    if (S->n_pset) {
        begin((int32_t)i, GSI_SET_REAL);
        s = FMI(i).SetReal(C[i], S->pset_vr, S->n_pset, S->pset_val);
        if (s > 1) return queued_call_failed(S, s, "fmi2SetReal", S->n_pset, GSI_SET_REAL);
    }
    if (S->n_pint) {
        begin((int32_t)i, GSI_SET_INTEGER);
        r = FMI(i).SetInteger(C[i], S->pint_vr, S->n_pint, S->pint_val);
        if (r > 1) return queued_call_failed(S, r, "fmi2SetInteger", S->n_pint, GSI_SET_INTEGER_Q);
        if (r > s) s = r;
    }
    if (S->n_pbool) {
        begin((int32_t)i, GSI_SET_BOOLEAN);
        r = FMI(i).SetBoolean(C[i], S->pbool_vr, S->n_pbool, S->pbool_val);
        if (r > 1) return queued_call_failed(S, r, "fmi2SetBoolean", S->n_pbool, GSI_SET_BOOLEAN_Q);
        if (r > s) s = r;
    }
    if (S->n_pder) {
        S->queue_op = GSI_SET_DER;
        if (!FMI(i).SetRealInputDerivatives) {
            append_log(S, 3, "isolation", "the binary does not export fmi2SetRealInputDerivatives");
            return 3;
        }
        begin((int32_t)i, GSI_SET_DER);
        r = FMI(i).SetRealInputDerivatives(C[i], S->pder_vr, S->n_pder, S->pder_order, S->pder_val);
        if (r > 1) {
            char text[128];
            snprintf(text, sizeof text, "fmi2SetRealInputDerivatives returned %s", status_name(r));
            append_log(S, r, "isolation", text);
            return r;
        }
        if (r > s) s = r;
    }
    if (S->step_pending) {
        S->queue_op = GSI_DO_STEP;
        begin((int32_t)i, GSI_DO_STEP);
        r = FMI(i).DoStep(C[i], S->step_t, S->step_h, S->step_flag);
        if (r > 1) return r;
        if (r > s) s = r;
    }
    S->queue_op = GSI_NOP;
    if (initialized[i]) S->fresh = refresh(i);
    return s;
}

/* Algebraic loops iterated here: the calls of the master's fixed-point iteration
 * (harness/master/native/executor.c run_segments, actions.iterate) on the values in the
 * request slot's rval[], with the same floating-point operations in the same order (this
 * file is compiled with -ffp-contract=off), so the iterates are bit-identical. */
typedef struct {
    gsi_loop_call c;
    uint32_t *vr;
    int32_t *src;
    double *a, *b;
} LoopCall;

typedef struct {
    gsi_loop_hdr h;
    LoopCall *calls;
} Loop;

#define GSI_LOOPS 1024
static Loop *loops[GSI_LOOPS];
static int nloops;

static int take(const char **p, const char *end, void *out, size_t bytes) {
    if ((size_t)(end - *p) < bytes) return 0;
    memcpy(out, *p, bytes);
    *p += bytes;
    return 1;
}

static fmi2Status define_loop(gsi_slot *S) {
    const char *p = S->str, *end = S->str + GSI_STR;
    Loop *lp = calloc(1, sizeof(Loop));
    if (!lp || nloops >= GSI_LOOPS || !take(&p, end, &lp->h, sizeof lp->h) || lp->h.ncalls <= 0 ||
        lp->h.nL + lp->h.nD > GSI_MAXN || !(lp->calls = calloc((size_t)lp->h.ncalls, sizeof(LoopCall))))
        goto bad;
    for (int k = 0; k < lp->h.ncalls; k++) {
        LoopCall *c = &lp->calls[k];
        if (!take(&p, end, &c->c, sizeof c->c) || c->c.n <= 0 || c->c.n > GSI_MAXN ||
            c->c.slot < 0 || c->c.slot >= GSI_SLOTS)
            goto bad;
        size_t n = (size_t)c->c.n;
        c->vr = malloc(n * sizeof(uint32_t));
        if (!c->vr || !take(&p, end, c->vr, n * sizeof(uint32_t))) goto bad;
        if (c->c.set && c->c.copy) {
            c->src = malloc(n * sizeof(int32_t));
            if (!c->src || !take(&p, end, c->src, n * sizeof(int32_t))) goto bad;
            if (c->c.has_a && (!(c->a = malloc(n * sizeof(double))) ||
                               !take(&p, end, c->a, n * sizeof(double))))
                goto bad;
            if (c->c.has_b && (!(c->b = malloc(n * sizeof(double))) ||
                               !take(&p, end, c->b, n * sizeof(double))))
                goto bad;
        }
    }
    S->state = (uint64_t)nloops;
    loops[nloops++] = lp;
    return 0;
bad:
    append_log(S, 3, "isolation", "the definition of an algebraic loop is malformed");
    return 3;     /* the Loop leaks: the shim then never uses this host's loops */
}

/* The largest relative change of the torn inputs (executor.c torn_residual). */
static double torn_residual(const Loop *lp, const double *L, const double *D) {
    double residual = 0.0;
    for (int k = 0; k < lp->h.ntorn; k++) {
        const LoopCall *c = &lp->calls[k];
        if (!c->c.set || !c->c.copy) continue;
        for (int i = 0; i < c->c.n; i++) {
            double v = L[c->src[i]];
            if (c->a != NULL) {
                v = v * c->a[i];
                if (c->b != NULL) v = v + c->b[i];
            }
            double m = fabs(v);
            double err = fabs(v - D[c->c.base + i]) / (m > 1.0 || m != m ? m : 1.0);
            if (err > residual) residual = err;
        }
    }
    return residual;
}

static fmi2Status run_loop(gsi_slot *S) {
    if (S->state >= (uint64_t)nloops) {
        append_log(S, 3, "isolation", "no such algebraic loop");
        return 3;
    }
    const Loop *lp = loops[S->state];
    double *L = S->rval, *D = S->rval + lp->h.nL;
    double residual = INFINITY;
    int it;
    S->flag1 = -1;
    S->flag2 = GSI_LOOP_NOT_CONVERGED;
    for (it = 0; it < lp->h.max_iterations; it++) {
        for (int k = 0; k < lp->h.ncalls; k++) {
            const LoopCall *c = &lp->calls[k];
            uint32_t i = (uint32_t)c->c.slot;
            fmi2Status r;
            if (!C[i]) {
                append_log(gsi_slot_at(R, i), 3, "isolation", "no instance");
                r = 3;
            } else if (c->c.set) {
                const double *v = L + c->c.base;
                if (c->c.copy) {
                    double *dst = D + c->c.base;
                    if (c->a == NULL) {
                        for (int j = 0; j < c->c.n; j++) dst[j] = L[c->src[j]];
                    } else if (c->b == NULL) {
                        for (int j = 0; j < c->c.n; j++) dst[j] = L[c->src[j]] * c->a[j];
                    } else {
                        for (int j = 0; j < c->c.n; j++) {
                            double x = L[c->src[j]] * c->a[j];
                            dst[j] = x + c->b[j];
                        }
                    }
                    v = dst;
                }
                begin((int32_t)i, GSI_SET_REAL);
                r = FMI(i).SetReal(C[i], c->vr, (size_t)c->c.n, v);
            } else {
                begin((int32_t)i, GSI_GET_REAL);
                r = FMI(i).GetReal(C[i], c->vr, (size_t)c->c.n, L + c->c.base);
                if (r <= 1 && c->c.check)
                    for (int j = 0; j < c->c.n; j++)
                        if (!isfinite(L[c->c.base + j])) {
                            S->flag1 = k;
                            S->flag2 = GSI_LOOP_NONFINITE;
                            S->n = (uint32_t)it + 1;
                            return 0;
                        }
            }
            if (r > 1) {
                S->flag1 = k;
                S->flag2 = GSI_LOOP_FAILED;
                S->n = (uint32_t)it + 1;
                return r;
            }
        }
        residual = torn_residual(lp, L, D);
        if (residual <= lp->h.tolerance) {
            S->flag2 = GSI_LOOP_CONVERGED;
            it++;
            break;
        }
    }
    S->n = (uint32_t)it;
    S->x = residual;
    if (S->flag2 == GSI_LOOP_CONVERGED) {       /* the members' cached values, as after a step */
        static unsigned char done[GSI_SLOTS];
        memset(done, 0, sizeof done);
        for (int k = 0; k < lp->h.ncalls; k++) {
            uint32_t i = (uint32_t)lp->calls[k].c.slot;
            if (done[i]) continue;
            done[i] = 1;
            gsi_slot_at(R, i)->fresh = C[i] && initialized[i] ? refresh(i) : 0;
        }
    }
    return 0;
}

/* A slot's request. */
static fmi2Status serve_op(uint32_t i) {
    gsi_slot *S = gsi_slot_at(R, i);
    fmi2Status r;
    S->fresh = 0;
    begin((int32_t)i, S->op);
    if (S->op == GSI_INSTANTIATE) {
        /* name, GUID, resource location, then the instance's binary and its FMU's label */
        const char *name = S->str, *guid = name + strlen(name) + 1, *res = guid + strlen(guid) + 1;
        const char *binary = res + strlen(res) + 1, *label = binary + strlen(binary) + 1;
        Binary *b = load(binary, label);
        if (!b || b->error[0]) {
            append_log(S, 3, "isolation", b ? b->error : "out of memory");
            return 3;
        }
        FN[i] = &b->f;
        CB[i].logger = logger;
        CB[i].allocateMemory = calloc;
        CB[i].freeMemory = free;
        CB[i].componentEnvironment = (void *)(uintptr_t)i;
        C[i] = FMI(i).Instantiate(name, 1, guid, res, &CB[i], S->flag1, S->flag2);
        initialized[i] = 0;
        if (C[i]) live++;
        return C[i] ? 0 : 3;
    }
    if (!C[i]) {
        append_log(S, 3, "isolation", "no instance");
        return 3;
    }
    switch (S->op) {
    case GSI_NOP: return 0;
    case GSI_FREE:
        FMI(i).FreeInstance(C[i]);
        C[i] = NULL;
        live--;
        return 0;
    case GSI_SET_DEBUG: {
        const char *cats[1024];
        size_t n = S->n < 1024 ? S->n : 1024, off = 0;
        for (size_t k = 0; k < n; k++) {
            cats[k] = S->str + off;
            off += strlen(S->str + off) + 1;
        }
        r = FMI(i).SetDebugLogging(C[i], S->flag1, n, n ? cats : NULL);
        break;
    }
    case GSI_SETUP: r = FMI(i).SetupExperiment(C[i], S->flag1, S->x, S->t, S->flag2, S->h); break;
    case GSI_ENTER_INIT: r = FMI(i).EnterInitializationMode(C[i]); break;
    case GSI_EXIT_INIT:
        r = FMI(i).ExitInitializationMode(C[i]);
        if (r <= 1) {
            initialized[i] = 1;
            S->fresh = refresh(i);
        }
        break;
    case GSI_TERMINATE: r = FMI(i).Terminate(C[i]); initialized[i] = 0; break;
    case GSI_RESET: r = FMI(i).Reset(C[i]); initialized[i] = 0; break;
    case GSI_GET_REAL:
        r = FMI(i).GetReal(C[i], S->vr, S->n, S->rval);
        if (r <= 1 && S->flag1) S->fresh = refresh(i);
        break;
    case GSI_GET_INTEGER: r = FMI(i).GetInteger(C[i], S->vr, S->n, S->ival); break;
    case GSI_SET_INTEGER: r = FMI(i).SetInteger(C[i], S->vr, S->n, S->ival); break;
    case GSI_GET_BOOLEAN: r = FMI(i).GetBoolean(C[i], S->vr, S->n, S->ival); break;
    case GSI_SET_BOOLEAN: r = FMI(i).SetBoolean(C[i], S->vr, S->n, S->ival); break;
    case GSI_GET_STRING: r = get_strings(S, i); break;
    case GSI_SET_STRING: r = set_strings(S, i); break;
    case GSI_GET_STATE: case GSI_FREE_STATE: case GSI_STATE_SIZE: case GSI_SERIALIZE:
        r = state_op(S, i);
        break;
    case GSI_SET_STATE: case GSI_DESERIALIZE:
        r = state_op(S, i);
        if (r <= 1 && S->op == GSI_SET_STATE && initialized[i]) S->fresh = refresh(i);
        break;
    case GSI_GET_OUTDER:
        if (!FMI(i).GetRealOutputDerivatives) {
            append_log(S, 3, "isolation", "the binary does not export fmi2GetRealOutputDerivatives");
            return 3;
        }
        r = FMI(i).GetRealOutputDerivatives(C[i], S->vr, S->n, S->ival, S->rval);
        break;
    case GSI_LOOP_DEFINE: r = define_loop(S); break;
    case GSI_LOOP_RUN: r = run_loop(S); break;
    case GSI_DO_STEP:
        r = FMI(i).DoStep(C[i], S->t, S->h, S->flag1);
        if (r <= 1) S->fresh = refresh(i);
        break;
    default:
        append_log(S, 3, "isolation", "unknown request");
        return 3;
    }
    return r;
}

/* One message: the batch in order, stopping at the first failure (fmi2FreeInstance still runs:
 * the shim forgets the instance either way). */
static void serve_batch(void) {
    int failed = 0;
    uint32_t n = H->nbatch < 2 * GSI_SLOTS ? H->nbatch : 2 * GSI_SLOTS;
    for (uint32_t k = 0; k < n; k++) {
        uint32_t e = H->batch[k], i = e & ~GSI_OP_ENTRY;
        if (i >= GSI_SLOTS) continue;
        gsi_slot *S = gsi_slot_at(R, i);
        if (e & GSI_OP_ENTRY) {
            if (failed && S->op != GSI_FREE) {
                S->status = GSI_NOT_RUN;
                continue;
            }
            S->status = serve_op(i);
            failed |= S->status > 1;
        } else {
            if (failed) {
                S->queue_status = GSI_NOT_RUN;
            } else {
                S->queue_status = serve_queue(i);
                failed |= S->queue_status > 1;
            }
            S->n_pset = S->n_pder = S->n_pint = S->n_pbool = S->step_pending = 0;
        }
    }
    __atomic_store_n(&H->current, -1, __ATOMIC_SEQ_CST);
}

int main(int argc, char **argv) {
    if (argc != 4) {
        fprintf(stderr, "usage: %s SHM_FD BINARY LABEL\n", argv[0]);
        return 64;
    }
    prctl(PR_SET_PDEATHSIG, SIGKILL);
    /* Ctrl-C reaches the whole process group: the parent stops the run and frees us */
    signal(SIGINT, SIG_IGN);
    int fd = atoi(argv[1]);
    R = mmap(NULL, GSI_REGION_BYTES, PROT_READ | PROT_WRITE, MAP_SHARED, fd, 0);
    if (R == MAP_FAILED) {
        perror("gridsync-fmu-host: mmap");
        return 65;
    }
    H = R;
    close(fd);
    /* an FMU that embeds Python (pythonfmu) expects the interpreter's symbols in the process:
     * the parent names its libpython, loaded global before the FMU's binary */
    const char *preload = getenv("GRIDSYNC_HOST_PRELOAD");
    if (preload && *preload && !dlopen(preload, RTLD_NOW | RTLD_GLOBAL))
        snprintf(preload_error, sizeof preload_error, "%s: cannot load %s for its embedded Python: %s",
                 argv[3], preload, dlerror());
    load(argv[2], argv[3]);
    uint32_t seen = 0, epoch = 0;
    gsi_spin spin;
    gsi_spin_init(&spin, H->spin_s);
    for (;;) {
        if (gsi_load(&H->spin_epoch) != epoch) {      /* the run's stepping begins */
            epoch = gsi_load(&H->spin_epoch);
            gsi_spin_init(&spin, H->spin_s);
        }
        int how = gsi_wait(&H->req_seq, &H->req_waiting, seen,
                           gsi_load(&H->no_spin) ? NULL : &spin, 0);
        seen = gsi_load(&H->req_seq);
        int had = live;
        double t0 = H->profile ? gsi_now() : 0;
        serve_batch();
        if (H->profile) {
            H->t_start = t0;
            H->t_done = gsi_now();
            H->sum_wake += t0 - H->t_post;
            H->sum_work += H->t_done - t0;
            H->host_sleeps += how == 2;
        }
        int last = had > 0 && live == 0;
        gsi_post(&H->rep_seq, &H->rep_waiting);
        if (last) return 0;            /* the last instance was freed */
    }
}
