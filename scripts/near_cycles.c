/* Cycles per source step of the FMM near field's AVX2 two-way loop (rust/kernel/x86.rs,
 * `mutual_avx2_group`: 8 targets in two ymm vectors against one source, so 8 pairs per step), and
 * of the variants that were weighed against it, for the "near field on AVX2" notes in BENCHMARKS.md.
 *
 *   gcc -O2 -mavx2 -mfma scripts/near_cycles.c -o /tmp/near_cycles && /tmp/near_cycles
 *
 * Variants, each on 32 targets (4 groups) against 384 sources, as a simulator leaf pair:
 *   two-way     the loop as it is: division, both directions (targets in registers, each source's
 *               8 lane sums loaded, updated and stored);
 *   no-division the same with the division replaced by a multiply: what the rest of the loop costs;
 *   one-way     targets only (the direct sum's tile): the divider's own bound for 2 divisions;
 *   paired-div  one division per two vectors, 1/(r0 r1), then r1·q and r0·q;
 *   lane-adds   the two vectors' source terms added in registers first, so each source takes one
 *               load-add-store per component instead of two;
 *   half-rcp    one vector divides, the other takes a single-precision estimate (vrcpps) and two
 *               Newton steps (≈ 2⁻⁴⁶), so that the divider and the multiply–add pipes share the work.
 * The clock and the times come from cpu_clock.h (a chain of dependent 1-cycle adds; thread CPU
 * times), best of 15 trials (the machine is shared). A measuring tool only, not part of the package. */
#include <immintrin.h>
#include <stdio.h>
#include <stdlib.h>
#include "cpu_clock.h"

#define NS 384
#define NT 32
static double sx[NS], sy[NS], sg[NS], us[8 * NS], vs[8 * NS];
static double tx[NT], ty[NT], tg[NT], tu[NT], tv[NT];

enum { TWO_WAY, NO_DIVISION, ONE_WAY, PAIRED_DIV, LANE_ADDS, HALF_RCP, MODES };
static const char *names[MODES] = {"two-way", "no-division", "one-way", "paired-div", "lane-adds", "half-rcp"};

__attribute__((noinline)) static void group(int i0, int mode) {
    const __m256d d2 = _mm256_set1_pd(7e-5), one = _mm256_set1_pd(1.0);
    __m256d x0 = _mm256_loadu_pd(tx + i0), x1 = _mm256_loadu_pd(tx + i0 + 4);
    __m256d y0 = _mm256_loadu_pd(ty + i0), y1 = _mm256_loadu_pd(ty + i0 + 4);
    __m256d g0 = _mm256_loadu_pd(tg + i0), g1 = _mm256_loadu_pd(tg + i0 + 4);
    __m256d au0 = _mm256_setzero_pd(), au1 = au0, av0 = au0, av1 = au0;
    for (int k = 0; k < NS; k++) {
        __m256d bx = _mm256_set1_pd(sx[k]), by = _mm256_set1_pd(sy[k]), bg = _mm256_set1_pd(sg[k]);
        __m256d dx0 = _mm256_sub_pd(x0, bx), dy0 = _mm256_sub_pd(y0, by);
        __m256d dx1 = _mm256_sub_pd(x1, bx), dy1 = _mm256_sub_pd(y1, by);
        __m256d r0 = _mm256_fmadd_pd(dx0, dx0, _mm256_fmadd_pd(dy0, dy0, d2));
        __m256d r1 = _mm256_fmadd_pd(dx1, dx1, _mm256_fmadd_pd(dy1, dy1, d2));
        __m256d q0, q1;
        if (mode == NO_DIVISION) {
            q0 = _mm256_mul_pd(one, r0);
            q1 = _mm256_mul_pd(one, r1);
        } else if (mode == PAIRED_DIV) {
            __m256d q = _mm256_div_pd(one, _mm256_mul_pd(r0, r1));
            q0 = _mm256_mul_pd(r1, q);
            q1 = _mm256_mul_pd(r0, q);
        } else if (mode == HALF_RCP) {
            q0 = _mm256_div_pd(one, r0);
            __m256d x = _mm256_cvtps_pd(_mm_rcp_ps(_mm256_cvtpd_ps(r1)));
            x = _mm256_fmadd_pd(x, _mm256_fnmadd_pd(r1, x, one), x);
            q1 = _mm256_fmadd_pd(x, _mm256_fnmadd_pd(r1, x, one), x);
        } else {
            q0 = _mm256_div_pd(one, r0);
            q1 = _mm256_div_pd(one, r1);
        }
        __m256d w0 = _mm256_mul_pd(bg, q0), w1 = _mm256_mul_pd(bg, q1);
        au0 = _mm256_fmadd_pd(w0, dy0, au0);
        av0 = _mm256_fnmadd_pd(w0, dx0, av0);
        au1 = _mm256_fmadd_pd(w1, dy1, au1);
        av1 = _mm256_fnmadd_pd(w1, dx1, av1);
        if (mode == ONE_WAY) continue;
        __m256d s0 = _mm256_mul_pd(g0, q0), s1 = _mm256_mul_pd(g1, q1);
        double *pu = us + 8 * k, *pv = vs + 8 * k;
        if (mode == LANE_ADDS) {
            __m256d eu = _mm256_fmadd_pd(s1, dy1, _mm256_mul_pd(s0, dy0));
            __m256d ev = _mm256_fmadd_pd(s1, dx1, _mm256_mul_pd(s0, dx0));
            _mm256_storeu_pd(pu, _mm256_sub_pd(_mm256_loadu_pd(pu), eu));
            _mm256_storeu_pd(pv, _mm256_add_pd(_mm256_loadu_pd(pv), ev));
        } else {
            _mm256_storeu_pd(pu, _mm256_fnmadd_pd(s0, dy0, _mm256_loadu_pd(pu)));
            _mm256_storeu_pd(pv, _mm256_fmadd_pd(s0, dx0, _mm256_loadu_pd(pv)));
            _mm256_storeu_pd(pu + 4, _mm256_fnmadd_pd(s1, dy1, _mm256_loadu_pd(pu + 4)));
            _mm256_storeu_pd(pv + 4, _mm256_fmadd_pd(s1, dx1, _mm256_loadu_pd(pv + 4)));
        }
    }
    _mm256_storeu_pd(tu + i0, _mm256_add_pd(_mm256_loadu_pd(tu + i0), au0));
    _mm256_storeu_pd(tu + i0 + 4, _mm256_add_pd(_mm256_loadu_pd(tu + i0 + 4), au1));
    _mm256_storeu_pd(tv + i0, _mm256_add_pd(_mm256_loadu_pd(tv + i0), av0));
    _mm256_storeu_pd(tv + i0 + 4, _mm256_add_pd(_mm256_loadu_pd(tv + i0 + 4), av1));
}

int main(void) {
    srand(1);
    for (int k = 0; k < NS; k++) {
        sx[k] = rand() / (double)RAND_MAX;
        sy[k] = rand() / (double)RAND_MAX;
        sg[k] = 1.0;
    }
    for (int k = 0; k < NT; k++) {
        tx[k] = 2.0 + rand() / (double)RAND_MAX;
        ty[k] = rand() / (double)RAND_MAX;
        tg[k] = 1.0;
    }
    double hz = 0, best[MODES];
    for (int m = 0; m < MODES; m++) best[m] = 1e30;
    const long reps = 20000;
    for (int trial = 0; trial < 15; trial++) {
        double h = clock_hz();
        if (h > hz) hz = h;
        for (int m = 0; m < MODES; m++) {
            double t0 = now();
            for (long r = 0; r < reps; r++)
                for (int i0 = 0; i0 < NT; i0 += 8) group(i0, m);
            double dt = now() - t0;
            if (dt < best[m]) best[m] = dt;
        }
    }
    const double steps = reps * (NT / 8.0) * NS;
    printf("clock %.3f GHz; cycles per source step (8 pairs), best of 15:\n", hz / 1e9);
    for (int m = 0; m < MODES; m++) printf("  %-12s %6.2f\n", names[m], best[m] * hz / steps);
    if (tu[0] == 42.0 || us[0] == 42.0) printf("!");
    return 0;
}
