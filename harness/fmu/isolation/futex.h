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

/* How long a side spins before it sleeps, from how long its waits took: a sleeping process
 * takes tens of microseconds to wake up (more in a virtual machine, where the idle core is
 * halted), more than a small FMU's whole step, so a wait that is expected to end within the
 * spin limit spins, about 1.5 times the expected wait; a longer one (the other side's work, or
 * a machine whose cores are all taken, where spinning only delays the other side and the
 * measured waits grow) sleeps at once. `est` follows the measured waits (after a sleep:
 * including the wake-up), quickly down and more slowly up, so one long pause (the master
 * back in Python) does not stop the spinning for long. */
typedef struct { double est, max; unsigned sleeps; } gsi_spin;

static inline void gsi_spin_init(gsi_spin *sp, double max_s) {
    sp->max = max_s > 0 ? max_s : 0;
    sp->est = sp->max / 2;
    sp->sleeps = 0;
}

static inline void gsi_spin_learn(gsi_spin *sp, double waited) {
    if (waited < sp->est) sp->est = waited + (sp->est - waited) * 0.5;
    else sp->est += (waited - sp->est) * 0.25;
}

/* Wait until *seq != old, or `slice_ns` passed after the spin (0: no limit). 1 when it
 * changed while spinning, 2 when it changed after a sleep, 0 on timeout; `sp` NULL: no spin. */
static inline int gsi_wait(volatile uint32_t *seq, volatile uint32_t *waiting, uint32_t old,
                           gsi_spin *sp, long long slice_ns) {
    double t0 = 0;
    if (sp && sp->max > 0) {
        t0 = gsi_now();
        double budget = sp->est < sp->max ? 1.5 * sp->est + 2e-6 : 0;
        if (budget > sp->max) budget = sp->max;
        /* a probe now and then, spinning the whole limit: the waits measured after a sleep
         * include the wake-up, which alone may exceed the limit in a virtual machine, so a
         * side that sleeps would go on sleeping on its own wake-ups; a probe sees the wait
         * without them (a probe every 32 waits costs at most 1/32 of the limit each wait) */
        if (budget == 0 && ++sp->sleeps % 32 == 0) budget = sp->max;
        if (budget > 0) {
            double until = t0 + budget;
            for (;;) {
                for (int i = 0; i < 32; i++) {
                    if (gsi_load(seq) != old) {
                        gsi_spin_learn(sp, gsi_now() - t0);
                        return 1;
                    }
                    gsi_cpu_relax();
                }
                if (gsi_now() > until) break;
            }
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
    if (changed && sp && sp->max > 0) gsi_spin_learn(sp, gsi_now() - t0);
    return changed ? 2 : 0;
}

static inline double gsi_now(void) {
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

#endif
