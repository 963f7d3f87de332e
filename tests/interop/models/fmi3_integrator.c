/* A small FMI 3.0 co-simulation FMU written by hand for the tests: x' = u integrated exactly over
 * each step (u held), y = s * k * u with s = -1 when `negate`, and an Int32 counter of steps.
 * Variables (value references): 0 time, 1 k (Float64 parameter), 2 negate (Boolean parameter),
 * 3 u (Float64 input), 4 y (Float64 output, depends on u), 5 x (Float64 output, no feedthrough),
 * 6 steps (Int32 output). */
#include <stdbool.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#define EXPORT __attribute__((visibility("default")))
typedef void *fmi3Instance;
typedef uint32_t fmi3ValueReference;
typedef enum { fmi3OK, fmi3Warning, fmi3Discard, fmi3Error, fmi3Fatal } fmi3Status;
typedef void (*fmi3LogMessageCallback)(void *, fmi3Status, const char *, const char *);

typedef struct {
    double time, k, u, x;
    bool negate;
    int32_t steps;
    void *env;
    fmi3LogMessageCallback log;
} M;

static double y_of(const M *m) { return (m->negate ? -1.0 : 1.0) * m->k * m->u; }

EXPORT fmi3Instance fmi3InstantiateCoSimulation(const char *name, const char *token, const char *res,
                                                bool visible, bool logging, bool eventMode,
                                                bool early, const fmi3ValueReference req[], size_t nreq,
                                                void *env, fmi3LogMessageCallback log, void *update) {
    M *m = calloc(1, sizeof *m);
    if (!m) return NULL;
    m->k = 2.0;
    m->env = env;
    m->log = log;
    if (res == NULL || res[0] == '\0' || res[strlen(res) - 1] != '/') {
        if (log) log(env, fmi3Error, "error", "resourcePath must end in '/'");
        free(m);
        return NULL;
    }
    return m;
}
EXPORT void fmi3FreeInstance(fmi3Instance i) { free(i); }
EXPORT fmi3Status fmi3SetDebugLogging(fmi3Instance i, bool on, size_t n, const char *const c[]) { return fmi3OK; }
EXPORT fmi3Status fmi3EnterInitializationMode(fmi3Instance i, bool tolDef, double tol, double start,
                                              bool stopDef, double stop) {
    ((M *)i)->time = start;
    return fmi3OK;
}
EXPORT fmi3Status fmi3ExitInitializationMode(fmi3Instance i) { return fmi3OK; }
EXPORT fmi3Status fmi3Terminate(fmi3Instance i) { return fmi3OK; }
EXPORT fmi3Status fmi3Reset(fmi3Instance i) { M *m = i; m->x = 0; m->steps = 0; return fmi3OK; }

EXPORT fmi3Status fmi3GetFloat64(fmi3Instance i, const fmi3ValueReference vr[], size_t n, double v[], size_t nv) {
    M *m = i;
    for (size_t j = 0; j < n; ++j) {
        switch (vr[j]) {
        case 0: v[j] = m->time; break;
        case 1: v[j] = m->k; break;
        case 3: v[j] = m->u; break;
        case 4: v[j] = y_of(m); break;
        case 5: v[j] = m->x; break;
        default: return fmi3Error;
        }
    }
    return fmi3OK;
}
EXPORT fmi3Status fmi3SetFloat64(fmi3Instance i, const fmi3ValueReference vr[], size_t n, const double v[], size_t nv) {
    M *m = i;
    for (size_t j = 0; j < n; ++j) {
        if (vr[j] == 1) m->k = v[j];
        else if (vr[j] == 3) m->u = v[j];
        else return fmi3Error;
    }
    return fmi3OK;
}
EXPORT fmi3Status fmi3GetInt32(fmi3Instance i, const fmi3ValueReference vr[], size_t n, int32_t v[], size_t nv) {
    for (size_t j = 0; j < n; ++j) {
        if (vr[j] != 6) return fmi3Error;
        v[j] = ((M *)i)->steps;
    }
    return fmi3OK;
}
EXPORT fmi3Status fmi3SetInt32(fmi3Instance i, const fmi3ValueReference vr[], size_t n, const int32_t v[], size_t nv) { return fmi3Error; }
EXPORT fmi3Status fmi3GetBoolean(fmi3Instance i, const fmi3ValueReference vr[], size_t n, bool v[], size_t nv) {
    for (size_t j = 0; j < n; ++j) {
        if (vr[j] != 2) return fmi3Error;
        v[j] = ((M *)i)->negate;
    }
    return fmi3OK;
}
EXPORT fmi3Status fmi3SetBoolean(fmi3Instance i, const fmi3ValueReference vr[], size_t n, const bool v[], size_t nv) {
    for (size_t j = 0; j < n; ++j) {
        if (vr[j] != 2) return fmi3Error;
        ((M *)i)->negate = v[j];
    }
    return fmi3OK;
}
EXPORT fmi3Status fmi3DoStep(fmi3Instance i, double t, double h, bool noSet, bool *event, bool *term,
                             bool *early, double *last) {
    M *m = i;
    m->x += m->u * h;
    m->steps += 1;
    m->time = t + h;
    *event = false; *term = false; *early = false; *last = t + h;
    return fmi3OK;
}
