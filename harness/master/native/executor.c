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
 */
#define _POSIX_C_SOURCE 199309L
#include <math.h>
#include <stddef.h>
#include <stdint.h>
#include <time.h>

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
} gs_program;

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

static int run_actions(const gs_action *acts, int first, int count, gs_state *s)
{
    for (int j = first; j < first + count; j++) {
        const gs_action *x = &acts[j];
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
        double t0 = s->profile ? wall_now() : 0.0;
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
        if (s->profile) s->fmu_seconds += wall_now() - t0;
        if (status > 1) {
            s->err_status = status;
            s->err_id = x->id;
            return GS_FMU_ERROR;
        }
        if (x->kind == GET_REAL && x->slot >= 0 && s->check_finite) {
            for (size_t i = 0; i < x->n; i++) {
                if (!isfinite(x->ptr[i])) {
                    s->err_slot = x->slot + (int)i;
                    s->err_id = x->id;
                    return GS_NONFINITE;
                }
            }
        }
    }
    return GS_OK;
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

static int run_segments(const gs_program *p, const gs_segment *segs, int nsegs, gs_state *s,
                        int derivative)
{
    for (int g = 0; g < nsegs; g++) {
        const gs_segment *sg = &segs[g];
        int r;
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

/* After the FMUs stepped to s->time (and Python applied any events there): resolve the point,
 * its derivatives, and record it when a row is due. */
EXPORT int gs_finish_point(const gs_program *p, gs_state *s)
{
    int r;
    s->err_phase = 1;
    if (s->jacobi) {
        if ((r = run_actions(p->actions, p->jgets0, p->njgets, s))) return r;
        if (s->extrapolate && (r = run_actions(p->actions, p->jdgets0, p->njdgets, s))) return r;
    } else {
        if ((r = run_segments(p, p->segments, p->nsegments, s, 0))) return r;
        if (s->extrapolate && (r = run_segments(p, p->dsegments, p->ndsegments, s, 1))) return r;
    }
    if (s->record && s->time >= s->next_out - s->eps) {
        if ((r = gs_record_row(p, s))) return r;
        if (s->has_interval) {
            int64_t j = (int64_t)((s->time - s->start) / s->interval + s->same_point) + 1;
            s->next_out = s->start + (double)j * s->interval;
        }
    }
    return GS_OK;
}

/* Communication points until s->until, an event point, a full row buffer, s->max_points
 * points (counted in s->points), the time s->pause_at or s->wall_limit seconds. */
EXPORT int gs_span(const gs_program *p, gs_state *s)
{
    double started = s->wall_limit > 0 ? wall_now() : 0.0;
    int r;
    for (;;) {
        if (s->time >= s->until) return GS_DONE;
        double t = s->time, tn = next_time(s);
        double h = tn - t;
        s->t_from = t;
        s->t_to = tn;
        s->err_phase = 0;
        if (s->jacobi) {
            if ((r = run_actions(p->actions, p->jsets0, p->njsets, s))) return r;
            if (s->extrapolate && (r = run_actions(p->actions, p->jdsets0, p->njdsets, s)))
                return r;
        }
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
        s->time = tn;
        s->points += 1;
        if (s->events_on && s->has_event && s->te <= tn + s->eps) return GS_EVENT;
        if ((r = gs_finish_point(p, s))) return r;
        if (s->nrows >= p->row_cap) return GS_FULL;
        if (s->points >= s->max_points || s->time >= s->pause_at) return GS_LIMIT;
        /* the clock (~20 ns) every 16 points: a span ends at most 15 points late */
        if (s->wall_limit > 0 && (s->points & 15) == 0 && wall_now() - started > s->wall_limit)
            return GS_LIMIT;
    }
}

/* The layout Python must match (checked once after loading). */
EXPORT int gs_sizes(int64_t *out)
{
    out[0] = (int64_t)sizeof(gs_action);
    out[1] = (int64_t)sizeof(gs_segment);
    out[2] = (int64_t)sizeof(gs_stepper);
    out[3] = (int64_t)sizeof(gs_program);
    out[4] = (int64_t)sizeof(gs_state);
    return 5;
}
