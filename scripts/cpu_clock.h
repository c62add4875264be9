/* Thread CPU time and the measured core clock, shared by the measuring tools peak_flops.c and
 * near_cycles.c (not part of the package).
 *
 * clock: a chain of dependent 1-cycle register-register integer adds (recent cores fold immediate
 * adds at rename, so the addend is a register). Times are thread CPU times, so other processes on
 * the shared machine do not count. */
#ifndef AEROHARVEST_CPU_CLOCK_H
#define AEROHARVEST_CPU_CLOCK_H
#include <time.h>

static double now(void) {
    struct timespec t;
    clock_gettime(CLOCK_THREAD_CPUTIME_ID, &t); /* CPU time: immune to other processes */
    return t.tv_sec + 1e-9 * t.tv_nsec;
}

static double clock_hz(void) {
    const long n = 200000000;
    long x = 0, one = 1;
    double t0 = now();
    for (long i = 0; i < n; i += 10)
        __asm__ volatile("add %1,%0\n\tadd %1,%0\n\tadd %1,%0\n\tadd %1,%0\n\tadd %1,%0\n\t"
                         "add %1,%0\n\tadd %1,%0\n\tadd %1,%0\n\tadd %1,%0\n\tadd %1,%0"
                         : "+r"(x)
                         : "r"(one));
    return n / (now() - t0);
}
#endif
