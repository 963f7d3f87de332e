/* Waiting for the other process's counter: spin a little, then sleep on its futex. */
#ifndef GSI_FUTEX_H
#define GSI_FUTEX_H

#include <errno.h>
#include <linux/futex.h>
#include <stdint.h>
#include <sys/syscall.h>
#include <time.h>
#include <unistd.h>

static inline uint32_t gsi_load(volatile uint32_t *p) { return __atomic_load_n(p, __ATOMIC_SEQ_CST); }
static inline void gsi_store(volatile uint32_t *p, uint32_t v) { __atomic_store_n(p, v, __ATOMIC_SEQ_CST); }

static inline void gsi_cpu_relax(void) {
#if defined(__x86_64__) || defined(__i386__)
    __builtin_ia32_pause();
#elif defined(__aarch64__)
    __asm__ __volatile__("yield");
#endif
}

/* Post: publish the new counter, wake the other side only if it sleeps. */
static inline void gsi_post(volatile uint32_t *seq, volatile uint32_t *waiting) {
    __atomic_add_fetch(seq, 1, __ATOMIC_SEQ_CST);
    if (gsi_load(waiting))
        syscall(SYS_futex, (uint32_t *)seq, FUTEX_WAKE, 1, NULL, NULL, 0);
}

static inline double gsi_now(void);

/* How long a side spins before it sleeps, adapted to what spinning achieved: a sleeping process
 * takes tens of microseconds to wake up, more than a small FMU's whole step, but on a machine
 * with no idle core spinning only delays the other side, so the budget halves after each spin
 * that was in vain and grows after each that caught the answer (with an occasional probe from
 * zero). */
typedef struct { double budget, max; unsigned misses; } gsi_spin;

static inline void gsi_spin_init(gsi_spin *sp, double max_s) {
    sp->budget = sp->max = max_s > 0 ? max_s : 0;
    sp->misses = 0;
}

/* Wait until *seq != old, or `slice_ns` passed after the spin (0: no limit). 1 when it
 * changed, 0 on timeout; `sp` NULL: no spin. */
static inline int gsi_wait(volatile uint32_t *seq, volatile uint32_t *waiting, uint32_t old,
                           gsi_spin *sp, long long slice_ns) {
    if (sp && sp->max > 0) {
        double budget = sp->budget;
        if (budget == 0 && ++sp->misses % 64 == 0) budget = 2e-6;
        if (budget > 0) {
            double until = gsi_now() + budget;
            for (;;) {
                for (int i = 0; i < 32; i++) {
                    if (gsi_load(seq) != old) {
                        budget = budget * 2 + 1e-6;
                        sp->budget = budget < sp->max ? budget : sp->max;
                        return 1;
                    }
                    gsi_cpu_relax();
                }
                if (gsi_now() > until) break;
            }
            sp->budget = budget < 1e-6 ? 0 : budget / 2;
        }
    }
    gsi_store(waiting, 1);
    int changed = 1;
    while (gsi_load(seq) == old) {
        struct timespec ts, *tp = NULL;
        if (slice_ns > 0) {
            ts.tv_sec = slice_ns / 1000000000LL;
            ts.tv_nsec = slice_ns % 1000000000LL;
            tp = &ts;
        }
        long r = syscall(SYS_futex, (uint32_t *)seq, FUTEX_WAIT, old, tp, NULL, 0);
        if (r == -1 && errno == ETIMEDOUT) {
            changed = gsi_load(seq) != old;
            break;
        }
    }
    gsi_store(waiting, 0);
    return changed;
}

static inline double gsi_now(void) {
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

#endif
