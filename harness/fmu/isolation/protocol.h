/* The shared-memory protocol between the isolation shim (parent) and the host process (child).
 *
 * One region per FMU instance, created by the shim with memfd_create and inherited by the host.
 * A call is one round trip: the parent writes the request, bumps req_seq; the child answers and
 * bumps rep_seq. Each side spins briefly, then sleeps on the futex of the counter it waits for
 * (the *_waiting flags tell the other side whether a futex wake is needed).
 * Real sets (and input derivatives) are queued in pset/pder and applied by the child before the
 * request's own operation, so a step usually costs one round trip.
 */
#ifndef GSI_PROTOCOL_H
#define GSI_PROTOCOL_H

#include <stddef.h>
#include <stdint.h>

/* the FMI 2.0 types both sides use (the standard's headers are not needed for these) */
typedef void *fmi2Component;
typedef int fmi2Status;
typedef struct {
    void (*logger)(void *, const char *, fmi2Status, const char *, const char *, ...);
    void *(*allocateMemory)(size_t, size_t);
    void (*freeMemory)(void *);
    void (*stepFinished)(void *, fmi2Status);
    void *componentEnvironment;
} fmi2CallbackFunctions;

#define GSI_MAXN 16384          /* max value references in one call, queued sets, outputs */
#define GSI_STR 65536           /* strings of a request (instantiate, debug categories) */
#define GSI_LOG 65536           /* log messages of one call: [int32 status][category\0][text\0] */

enum {
    GSI_NOP = 0, GSI_INSTANTIATE, GSI_FREE, GSI_SET_DEBUG, GSI_SETUP, GSI_ENTER_INIT, GSI_EXIT_INIT,
    GSI_TERMINATE, GSI_RESET, GSI_GET_REAL, GSI_GET_INTEGER, GSI_SET_INTEGER, GSI_GET_BOOLEAN,
    GSI_SET_BOOLEAN, GSI_GET_OUTDER, GSI_DO_STEP
};

/* reply flags: the cached outputs (and their first derivatives) were refreshed */
#define GSI_FRESH_VALUES 1u
#define GSI_FRESH_DERIVS 2u

typedef struct {
    uint32_t req_seq, rep_seq, req_waiting, rep_waiting;
    int32_t op, status;
    int32_t flag1, flag2;            /* DoStep: noSetFMUStatePriorToCurrentPoint; Setup: tol/stop defined */
    double t, h, x;                  /* DoStep: t, h; Setup: tolerance, start, stop */
    uint32_t n;                      /* value references in vr[] */
    uint32_t n_pset, n_pder;         /* queued real sets and input derivatives */
    uint32_t fresh;                  /* reply: GSI_FRESH_* */
    uint32_t log_len;                /* bytes used in log[] */
    uint32_t n_out;                  /* outputs refreshed after a step (set at instantiation) */
    uint32_t want_derivs;            /* refresh their first derivatives too */
    uint32_t pad;
    double spin_s;                   /* how long either side spins before it sleeps */
    uint32_t out_vr[GSI_MAXN];
    uint32_t vr[GSI_MAXN];
    int32_t ival[GSI_MAXN];
    double rval[GSI_MAXN];
    uint32_t pset_vr[GSI_MAXN];
    double pset_val[GSI_MAXN];
    uint32_t pder_vr[GSI_MAXN];
    int32_t pder_order[GSI_MAXN];
    double pder_val[GSI_MAXN];
    double out_val[GSI_MAXN];
    double out_der[GSI_MAXN];
    char str[GSI_STR];
    char log[GSI_LOG];
} gsi_shm;

#endif
