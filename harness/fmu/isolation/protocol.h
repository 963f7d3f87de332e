/* The shared-memory protocol between the isolation shim (parent) and a host process (child).
 *
 * One region per host process, created by the shim with memfd_create and inherited by the host:
 * a header, then GSI_SLOTS instance slots (the pages of unused slots are never touched). A host
 * serves every instance of one FMU binary (or a single one: see the README), one round trip per
 * message: the parent writes the slots' work and the batch (which slots, in which order), bumps
 * req_seq; the child runs the batch and bumps rep_seq. Each side spins briefly, then sleeps on
 * the futex of the counter it waits for (the *_waiting flags tell the other side whether a
 * futex wake is needed).
 * A slot's queued work (real, integer and boolean sets, input derivatives, one deferred fmi2DoStep) is run at the
 * slot's entry in the batch, followed by a refresh of the outputs it reads; a slot whose call
 * needs an answer has a second entry, last, that runs its request `op`. The batch stops at the
 * first entry that fails (a status above fmi2Warning): later entries get GSI_NOT_RUN, except
 * fmi2FreeInstance, which always runs. A loop's iteration is a request (GSI_LOOP_RUN) of its
 * first member's slot that calls the other members' instances too.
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
#define GSI_STR 65536           /* strings of a request (instantiate, debug categories, String values) */
#define GSI_LOG 65536           /* log messages of one call: [int32 status][category\0][text\0] */
#define GSI_SLOTS 256           /* instances one host process serves */
#define GSI_OP_ENTRY 0x80000000u    /* batch entry flag: the slot's request op (else its queue) */
#define GSI_NOT_RUN (-1)        /* status of a batch entry after an earlier one failed */

enum {
    GSI_NOP = 0, GSI_INSTANTIATE, GSI_FREE, GSI_SET_DEBUG, GSI_SETUP, GSI_ENTER_INIT, GSI_EXIT_INIT,
    GSI_TERMINATE, GSI_RESET, GSI_GET_REAL, GSI_GET_INTEGER, GSI_SET_INTEGER, GSI_GET_BOOLEAN,
    GSI_SET_BOOLEAN, GSI_GET_OUTDER, GSI_DO_STEP,
    GSI_SET_REAL, GSI_SET_DER,         /* queue entries only: which queued call failed */
    GSI_GET_STRING, GSI_SET_STRING,    /* vr[], n; the strings one after the other in str[] */
    /* FMU states stay in the host; `state` is the host's fmi2FMUstate, opaque to the shim */
    GSI_GET_STATE, GSI_SET_STATE, GSI_FREE_STATE, GSI_STATE_SIZE, GSI_SERIALIZE, GSI_DESERIALIZE,
    /* an algebraic loop iterated in the host (its members all in this host): the definition
     * travels once in str[] (gsi_loop_* below), `state` is the loop's number; each iteration
     * request carries the loop's values in rval[] (the nL sources and outputs, then the nD
     * copied inputs) and gets them back converged, with n = iterations, x = the last residual,
     * flag2 = GSI_LOOP_*, flag1 = the index of the call that failed or read a non-finite value */
    GSI_LOOP_DEFINE, GSI_LOOP_RUN,
    GSI_SET_INTEGER_Q, GSI_SET_BOOLEAN_Q   /* queue entries only: which queued call failed */
};

enum { GSI_LOOP_CONVERGED = 0, GSI_LOOP_NOT_CONVERGED, GSI_LOOP_FAILED, GSI_LOOP_NONFINITE };

/* A loop's definition in str[]: the header, then per call a gsi_loop_call followed by its n
 * value references (uint32), and for a set with a copy its n source indices into the values
 * (int32), then n gains and n offsets (double) when has_a / has_b. Calls are the torn sets
 * (the first ntorn), then the body, in the master's order. */
typedef struct {
    int32_t ncalls, ntorn, nL, nD, max_iterations, pad;
    double tolerance;
} gsi_loop_hdr;

typedef struct {
    int32_t set;                     /* 1 fmi2SetReal, 0 fmi2GetReal */
    int32_t slot, n;
    int32_t base;                    /* get, direct set: first of values; set with copy: of copies */
    int32_t copy, check;             /* check: a get's values must be finite */
    int32_t has_a, has_b;
} gsi_loop_call;

/* reply flags: the cached outputs (and their first derivatives) were refreshed */
#define GSI_FRESH_VALUES 1u
#define GSI_FRESH_DERIVS 2u

typedef struct {
    uint32_t req_seq, rep_seq, req_waiting, rep_waiting;
    double spin_s;                   /* how long either side spins before it sleeps */
    uint32_t nbatch;                 /* entries in batch[] */
    int32_t current;                 /* the slot whose FMU call runs now (-1: none) */
    int32_t current_op;              /* ... and which call (GSI_*) */
    uint32_t spin_epoch;             /* the shim starts the host's wait estimate afresh when it changes */
    double call_start;               /* CLOCK_MONOTONIC s when that call began (when timed) */
    uint32_t timed;                  /* the shim checks calls against a step_timeout */
    uint32_t no_spin;                /* the shim measured that spinning loses: sleep at once */
    /* timings of the messages when the shim asks (gsiso_profile): CLOCK_MONOTONIC s when the
     * last one was posted, when the host began it and when it was done; the host's sums */
    uint32_t profile, host_sleeps;   /* host_sleeps: messages the host was asleep for (futex) */
    double t_post, t_start, t_done;
    double sum_wake, sum_work;       /* t_start - t_post, t_done - t_start */
    uint32_t batch[2 * GSI_SLOTS];   /* slot index | GSI_OP_ENTRY */
} gsi_hdr;

typedef struct {
    int32_t op, status;              /* the request entry's op and status */
    int32_t flag1, flag2;            /* DoStep: noSetFMUStatePriorToCurrentPoint; Setup: tol/stop defined */
    double t, h, x;                  /* DoStep: t, h; Setup: tolerance, start, stop */
    uint32_t n;                      /* value references in vr[] */
    uint32_t n_pset, n_pder;         /* queued real sets and input derivatives */
    uint32_t n_pint, n_pbool;        /* queued integer and boolean sets */
    uint32_t fresh;                  /* reply: GSI_FRESH_* */
    uint32_t log_len;                /* bytes used in log[] */
    uint32_t n_out;                  /* values refreshed after queued work: out_vr[] */
    uint32_t n_der;                  /* the first n_der of them are outputs (derivatives too) */
    uint32_t want_derivs;            /* refresh their first derivatives too */
    int32_t queue_status;            /* reply: status of the queue entry (GSI_NOT_RUN: not run) */
    int32_t queue_op;                /* reply: the call of the queue entry that failed */
    uint32_t step_pending;           /* a deferred fmi2DoStep at the end of the queue */
    int32_t step_flag;
    double step_t, step_h;
    uint64_t state;                  /* an FMU state of the host (GSI_*_STATE, serialize) */
    uint64_t bytes;                  /* serialized state: its size (in str[] when it fits) */
    uint32_t out_vr[GSI_MAXN];
    uint32_t vr[GSI_MAXN];
    int32_t ival[GSI_MAXN];
    double rval[GSI_MAXN];
    uint32_t pset_vr[GSI_MAXN];
    double pset_val[GSI_MAXN];
    uint32_t pder_vr[GSI_MAXN];
    int32_t pder_order[GSI_MAXN];
    double pder_val[GSI_MAXN];
    uint32_t pint_vr[GSI_MAXN];
    int32_t pint_val[GSI_MAXN];
    uint32_t pbool_vr[GSI_MAXN];
    int32_t pbool_val[GSI_MAXN];
    double out_val[GSI_MAXN];
    double out_der[GSI_MAXN];
    char str[GSI_STR];
    char log[GSI_LOG];
} gsi_slot;

/* the header takes whole pages, so that each slot starts on one */
#define GSI_HDR_BYTES ((sizeof(gsi_hdr) + 4095) & ~(size_t)4095)
#define GSI_SLOT_BYTES ((sizeof(gsi_slot) + 4095) & ~(size_t)4095)
#define GSI_REGION_BYTES (GSI_HDR_BYTES + GSI_SLOTS * GSI_SLOT_BYTES)

static inline gsi_slot *gsi_slot_at(void *region, uint32_t i) {
    return (gsi_slot *)((char *)region + GSI_HDR_BYTES + (size_t)i * GSI_SLOT_BYTES);
}

#endif
