/* A hand-written FMI 2.0 co-simulation FMU standing in for a vendor's converter binary.
 *
 * y' = (u - y) / T (explicit Euler, ACME_SUBSTEPS substeps per step, 10 unless the build says
 * otherwise: a costlier model is a different binary), z = k u (direct feedthrough).
 * Misbehaviour on demand, from parameters: crash_at (segfault in fmi2DoStep once t >= crash_at),
 * hang_at (never returns from fmi2DoStep), error_at (fmi2Error with a logged reason),
 * exit_at (the process exits), all off when negative; in fmi2GetReal of z once the FMU's time
 * t >= get_error_at (fmi2Error with a logged reason) or get_crash_at (a segfault); from
 * t >= k_at on, z = k_after u; $ACME_CRASH_ON_INSTANTIATE: a segfault
 * in fmi2Instantiate. Built with ACME_ONCE defined, its state is static, as in binaries that
 * declare canBeInstantiatedOnlyOncePerProcess: a second instance in one process is refused;
 * otherwise each instance has its own.
 */
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#define EXPORT __attribute__((visibility("default")))
#ifndef ACME_SUBSTEPS
#define ACME_SUBSTEPS 10
#endif
typedef void *fmi2Component;
typedef int fmi2Status;
typedef struct {
    void (*logger)(void *, const char *, fmi2Status, const char *, const char *, ...);
    void *(*allocateMemory)(size_t, size_t);
    void (*freeMemory)(void *);
    void (*stepFinished)(void *, fmi2Status);
    void *componentEnvironment;
} fmi2CallbackFunctions;

enum { U, Y, Z, T, CRASH_AT, HANG_AT, ERROR_AT, K, EXIT_AT, GET_ERROR_AT, GET_CRASH_AT, K_AT,
       K_AFTER, NV };

enum { MODE, NI };          /* Integer variables */
enum { ENABLE, NB };        /* Boolean variables */

typedef struct {
    int used;
    double v[NV];
    int iv[NI], bv[NB];
    double time;
    fmi2CallbackFunctions cb;
    char name[256];
} Acme;

static Acme single;
static __thread Acme *cur = &single;   /* the instance of the call in progress on this thread */
#define M (*cur)

static void say(fmi2Status s, const char *cat, const char *fmt, ...) {
    char text[512];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(text, sizeof text, fmt, ap);
    va_end(ap);
    if (M.cb.logger) M.cb.logger(M.cb.componentEnvironment, M.name, s, cat, "%s", text);
}

EXPORT const char *fmi2GetTypesPlatform(void) { return "default"; }
EXPORT const char *fmi2GetVersion(void) { return "2.0"; }

EXPORT fmi2Component fmi2Instantiate(const char *name, int type, const char *guid, const char *res,
                                     const fmi2CallbackFunctions *cb, int visible, int logging) {
    (void)type; (void)guid; (void)res; (void)visible; (void)logging;
    if (getenv("ACME_CRASH_ON_INSTANTIATE")) *(volatile int *)0 = 1;
#ifdef ACME_ONCE
    if (single.used) {
        if (cb && cb->logger)
            cb->logger(cb->componentEnvironment, name, 3, "logStatusError",
                       "acme: only one instance per process (static state)");
        return NULL;
    }
    cur = &single;
#else
    if (!(cur = calloc(1, sizeof(Acme)))) return NULL;
#endif
    memset(&M, 0, sizeof M);
    M.used = 1;
    M.cb = *cb;
    snprintf(M.name, sizeof M.name, "%s", name);
    M.v[T] = 0.01; M.v[CRASH_AT] = -1; M.v[HANG_AT] = -1; M.v[ERROR_AT] = -1; M.v[K] = 2.0;
    M.v[EXIT_AT] = -1; M.v[GET_ERROR_AT] = -1; M.v[GET_CRASH_AT] = -1; M.v[K_AT] = -1;
    M.v[K_AFTER] = 2.0;
    return cur;
}

EXPORT void fmi2FreeInstance(fmi2Component c) {
    cur = c;
    M.used = 0;
#ifndef ACME_ONCE
    free(c);
    cur = &single;
#endif
}
EXPORT fmi2Status fmi2SetDebugLogging(fmi2Component c, int on, size_t n, const char *const *cats) {
    cur = c; (void)on; (void)n; (void)cats; return 0;
}
EXPORT fmi2Status fmi2SetupExperiment(fmi2Component c, int td, double tol, double start, int sd, double stop) {
    cur = c; (void)td; (void)tol; (void)sd; (void)stop; M.time = start; return 0;
}
EXPORT fmi2Status fmi2EnterInitializationMode(fmi2Component c) { cur = c; return 0; }
EXPORT fmi2Status fmi2ExitInitializationMode(fmi2Component c) { cur = c; return 0; }
EXPORT fmi2Status fmi2Terminate(fmi2Component c) { cur = c; return 0; }
EXPORT fmi2Status fmi2Reset(fmi2Component c) { cur = c; return 0; }

static int due(int which, double t);

EXPORT fmi2Status fmi2GetReal(fmi2Component c, const unsigned *vr, size_t n, double *value) {
    cur = c;
    for (size_t i = 0; i < n; i++) {
        if (vr[i] >= NV) return 3;
        if (vr[i] == Z && due(GET_CRASH_AT, M.time)) *(volatile int *)0 = 1;
        if (vr[i] == Z && due(GET_ERROR_AT, M.time)) {
            say(3, "logStatusError", "acme: output stage fault at t = %g s", M.time);
            return 3;
        }
        value[i] = vr[i] == Z ? (due(K_AT, M.time) ? M.v[K_AFTER] : M.v[K]) * M.v[U] : M.v[vr[i]];
    }
    return 0;
}
EXPORT fmi2Status fmi2SetReal(fmi2Component c, const unsigned *vr, size_t n, const double *value) {
    cur = c;
    for (size_t i = 0; i < n; i++) {
        if (vr[i] >= NV || vr[i] == Y || vr[i] == Z) return 3;
        M.v[vr[i]] = value[i];
    }
    return 0;
}
/* Integer `mode` and Boolean `enable`: stored and read back; another value reference is an
 * error with a logged reason */
static fmi2Status ints(int *store, int count, const char *what, const unsigned *vr, size_t n,
                       int *get, const int *set) {
    for (size_t i = 0; i < n; i++) {
        if (vr[i] >= (unsigned)count) {
            say(3, "logStatusError", "acme: no %s variable with value reference %u", what, vr[i]);
            return 3;
        }
        if (get) get[i] = store[vr[i]];
        else store[vr[i]] = set[i];
    }
    return 0;
}
EXPORT fmi2Status fmi2GetInteger(fmi2Component c, const unsigned *vr, size_t n, int *v) {
    cur = c; return ints(M.iv, NI, "Integer", vr, n, v, NULL);
}
EXPORT fmi2Status fmi2SetInteger(fmi2Component c, const unsigned *vr, size_t n, const int *v) {
    cur = c; return ints(M.iv, NI, "Integer", vr, n, NULL, v);
}
EXPORT fmi2Status fmi2GetBoolean(fmi2Component c, const unsigned *vr, size_t n, int *v) {
    cur = c; return ints(M.bv, NB, "Boolean", vr, n, v, NULL);
}
EXPORT fmi2Status fmi2SetBoolean(fmi2Component c, const unsigned *vr, size_t n, const int *v) {
    cur = c; return ints(M.bv, NB, "Boolean", vr, n, NULL, v);
}

static int due(int which, double t) { return M.v[which] >= 0 && t >= M.v[which] - 1e-12; }

EXPORT fmi2Status fmi2DoStep(fmi2Component c, double t, double h, int noSetPrior) {
    cur = c; (void)noSetPrior;
    if (due(CRASH_AT, t)) *(volatile int *)0 = 1;
    if (due(HANG_AT, t)) for (;;) sleep(1);
    if (due(EXIT_AT, t)) exit(7);
    if (due(ERROR_AT, t)) {
        say(3, "logStatusError", "acme: DC-link overvoltage trip at t = %g s", t);
        return 3;
    }
    double dt = h / ACME_SUBSTEPS;
    for (int i = 0; i < ACME_SUBSTEPS; i++) M.v[Y] += dt * (M.v[U] - M.v[Y]) / M.v[T];
    M.time = t + h;
    return 0;
}
