/* Measured clock and AVX-512 FMA peak of one core, for the "fraction of peak" in BENCHMARKS.md.
 *
 *   gcc -O2 -mavx512f -mfma scripts/peak_flops.c -o /tmp/peak_flops && /tmp/peak_flops
 *
 * clock: a chain of dependent 1-cycle register-register integer adds (recent cores fold immediate
 * adds at rename, so the addend is a register); peak: 16 independent chains of vfmadd on zmm
 * registers (8 doubles × 2 flops each), enough to cover FMA latency on two ports. Times are thread
 * CPU times, so other processes on the shared machine do not count; each figure is still the
 * best of several trials, because the machine is shared. This is a measuring tool only; it is not
 * part of the package and is never built for wheels. */
#include <immintrin.h>
#include <stdio.h>
#include "cpu_clock.h"

static double fma_flops(void) {
    const long n = 20000000;
    __m512d b = _mm512_set1_pd(0.999999), c = _mm512_set1_pd(1e-7);
    __m512d a0 = b, a1 = b, a2 = b, a3 = b, a4 = b, a5 = b, a6 = b, a7 = b;
    __m512d a8 = b, a9 = b, a10 = b, a11 = b, a12 = b, a13 = b, a14 = b, a15 = b;
    double t0 = now();
    for (long i = 0; i < n; i++) {
        /* 16 independent chains: latency 4 × 2 ports needs at least 8. */
#define FMA8(r0, r1, r2, r3, r4, r5, r6, r7)                                                  \
    __asm__ volatile("vfmadd132pd %8,%9,%0\n\tvfmadd132pd %8,%9,%1\n\tvfmadd132pd %8,%9,%2\n\t" \
                     "vfmadd132pd %8,%9,%3\n\tvfmadd132pd %8,%9,%4\n\tvfmadd132pd %8,%9,%5\n\t" \
                     "vfmadd132pd %8,%9,%6\n\tvfmadd132pd %8,%9,%7"                             \
                     : "+v"(r0), "+v"(r1), "+v"(r2), "+v"(r3), "+v"(r4), "+v"(r5), "+v"(r6),     \
                       "+v"(r7)                                                                  \
                     : "v"(b), "v"(c))
        FMA8(a0, a1, a2, a3, a4, a5, a6, a7);
        FMA8(a8, a9, a10, a11, a12, a13, a14, a15);
    }
    double dt = now() - t0;
    __m512d a[16] = {a0, a1, a2, a3, a4, a5, a6, a7, a8, a9, a10, a11, a12, a13, a14, a15};
    double s = 0;
    for (int j = 0; j < 16; j++) s += _mm512_reduce_add_pd(a[j]);
    if (s == 42.0) printf("!");
    return n * 16.0 * 8 * 2 / dt;
}

int main(void) {
    double hz = 0, fl = 0;
    for (int t = 0; t < 5; t++) {
        double h = clock_hz(), f = fma_flops();
        if (h > hz) hz = h;
        if (f > fl) fl = f;
    }
    printf("clock %.3f GHz, AVX-512 FMA peak %.1f GFLOP/s per core = %.1f flop/cycle\n", hz / 1e9,
           fl / 1e9, fl / hz);
    return 0;
}
