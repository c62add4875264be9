//! x86-64 SIMD tiles of the direct sum: each lane is a different target, and every lane runs the same
//! instructions over the sources in their given order, so a target's result does not depend on its
//! lane or on the other targets of the tile.
//!
//! These functions are compiled for AVX2+FMA or AVX-512F with `#[target_feature]` and must only be
//! called after run-time detection (see `Simd::available`).

use std::arch::x86_64::*;

use super::INV_TWO_PI;

/// Vectors of 8 targets per AVX-512 tile: enough independent chains to keep both FMA ports busy,
/// few enough (4 × (x, y, u, v) = 16 of 32 registers) that nothing spills.
const AVX512_VECS: usize = 4;
pub const AVX512_TILE: usize = 8 * AVX512_VECS;

/// Vectors of 4 targets per AVX2 tile (16 ymm registers only). For the two-way tiles one vector was
/// 5–15 % slower (AMD Zen 3); there, vector j of a tile writes lanes 4j … 4j + 3 of the 8 partial
/// sums per source of `mutual_avx2`, so there are at most 2.
const AVX2_VECS: usize = 2;
const _: () = assert!(AVX2_VECS == 1 || AVX2_VECS == 2);
pub const AVX2_TILE: usize = 4 * AVX2_VECS;

/// The targets of a tile, padded with copies of the last one (so padding lanes compute a finite,
/// discarded result).
#[inline(always)]
fn padded<const T: usize>(t: &[f64]) -> [f64; T] {
    let mut p = [t[t.len() - 1]; T];
    p[..t.len()].copy_from_slice(t);
    p
}

/// Γ/r² for 8 lanes to ~1 ulp, without a division: a 14-bit reciprocal estimate x₀, one Newton step
/// x₁ = x₀ + x₀(1 − r² x₀) (relative error ≲ 2⁻²⁸), the quotient q = Γ x₁, and one residual step
/// q + x₁(Γ − r² q), whose error is ≲ 2⁻⁵⁶ plus the final rounding. Lanes with r² = 0 give 0.
///
/// Needs r² = 0 or within [2⁻⁹⁰⁴, 2⁹⁶⁴] (checked by the caller's range test).
#[target_feature(enable = "avx512f")]
#[inline]
fn quotient_rcp(g: __m512d, r2: __m512d, one: __m512d, nonzero: __mmask8) -> __m512d {
    // With an all-ones mask the compiler drops the masking (the regularised case).
    let x0 = _mm512_rcp14_pd(r2);
    let x1 = _mm512_fmadd_pd(x0, _mm512_fnmadd_pd(r2, x0, one), x0);
    let q = _mm512_mul_pd(g, x1);
    let res = _mm512_fnmadd_pd(r2, q, g);
    _mm512_maskz_fmadd_pd(nonzero, x1, res, q)
}

/// One tile (at most [`AVX512_TILE`] targets) against all sources; `RCP` selects the reciprocal
/// refinement over exact division. With δ² > 0 every r² is positive, so the 0/0 mask is skipped
/// (one compare fewer per 8 pairs); the arithmetic of each lane is the same either way.
///
/// # Safety
/// The CPU must support AVX-512F. `u`, `v` must be as long as `tx`, `ty` (1 ..= AVX512_TILE), and
/// `sy`, `g` as long as `sx`.
#[target_feature(enable = "avx512f")]
#[allow(clippy::too_many_arguments)]
pub unsafe fn tile_avx512<const RCP: bool>(
    tx: &[f64],
    ty: &[f64],
    sx: &[f64],
    sy: &[f64],
    g: &[f64],
    delta2: f64,
    u: &mut [f64],
    v: &mut [f64],
) {
    // Only as many vectors as the tile needs: a short tile (few targets, or the last one) pads at most
    // 7 lanes. The arithmetic of a lane is the same for every vector count.
    tile_avx512_dispatch::<RCP, false>(tx, ty, sx, sy, g, delta2, u, v)
}

/// As [`tile_avx512`], but adding the raw sums Σ Γ Δy/r² to `u` and −Σ Γ Δx/r² to `v` (no 1/2π):
/// the near field of the FMM, one source cell at a time. Each lane's sum continues from the value
/// it is given, so the result is the same as one call over the concatenated sources.
///
/// # Safety
/// As for [`tile_avx512`].
#[target_feature(enable = "avx512f")]
#[allow(clippy::too_many_arguments)]
pub unsafe fn accumulate_avx512<const RCP: bool>(
    tx: &[f64],
    ty: &[f64],
    sx: &[f64],
    sy: &[f64],
    g: &[f64],
    delta2: f64,
    u: &mut [f64],
    v: &mut [f64],
) {
    tile_avx512_dispatch::<RCP, true>(tx, ty, sx, sy, g, delta2, u, v)
}

#[target_feature(enable = "avx512f")]
#[allow(clippy::too_many_arguments)]
#[inline]
unsafe fn tile_avx512_dispatch<const RCP: bool, const ACC: bool>(
    tx: &[f64],
    ty: &[f64],
    sx: &[f64],
    sy: &[f64],
    g: &[f64],
    delta2: f64,
    u: &mut [f64],
    v: &mut [f64],
) {
    macro_rules! go {
        ($mask:expr) => {
            match tx.len().div_ceil(8) {
                1 => tile_avx512_core::<RCP, $mask, ACC, 1>(tx, ty, sx, sy, g, delta2, u, v),
                2 => tile_avx512_core::<RCP, $mask, ACC, 2>(tx, ty, sx, sy, g, delta2, u, v),
                3 => tile_avx512_core::<RCP, $mask, ACC, 3>(tx, ty, sx, sy, g, delta2, u, v),
                _ => tile_avx512_core::<RCP, $mask, ACC, AVX512_VECS>(
                    tx, ty, sx, sy, g, delta2, u, v,
                ),
            }
        };
    }
    if delta2 > 0.0 {
        go!(false)
    } else {
        go!(true)
    }
}

#[target_feature(enable = "avx512f")]
#[allow(clippy::too_many_arguments)]
#[inline]
unsafe fn tile_avx512_core<const RCP: bool, const MASK: bool, const ACC: bool, const V: usize>(
    tx: &[f64],
    ty: &[f64],
    sx: &[f64],
    sy: &[f64],
    g: &[f64],
    delta2: f64,
    u: &mut [f64],
    v: &mut [f64],
) {
    let m = tx.len();
    debug_assert!(m >= 1 && m <= 8 * V && ty.len() == m && u.len() == m && v.len() == m);
    let px = padded::<AVX512_TILE>(tx);
    let py = padded::<AVX512_TILE>(ty);
    let zero = _mm512_setzero_pd();
    let one = _mm512_set1_pd(1.0);
    let d2 = _mm512_set1_pd(delta2);
    let mut x = [zero; V];
    let mut y = [zero; V];
    let mut au = [zero; V];
    let mut av = [zero; V];
    for j in 0..V {
        x[j] = _mm512_loadu_pd(px.as_ptr().add(8 * j));
        y[j] = _mm512_loadu_pd(py.as_ptr().add(8 * j));
    }
    if ACC {
        let (pu, pv) = (padded::<AVX512_TILE>(u), padded::<AVX512_TILE>(v));
        for j in 0..V {
            au[j] = _mm512_loadu_pd(pu.as_ptr().add(8 * j));
            av[j] = _mm512_loadu_pd(pv.as_ptr().add(8 * j));
        }
    }
    for ((&a, &b), &c) in sx.iter().zip(sy).zip(g) {
        let (bx, by, bg) = (_mm512_set1_pd(a), _mm512_set1_pd(b), _mm512_set1_pd(c));
        for j in 0..V {
            let dx = _mm512_sub_pd(x[j], bx);
            let dy = _mm512_sub_pd(y[j], by);
            let r2 = _mm512_fmadd_pd(dx, dx, _mm512_fmadd_pd(dy, dy, d2));
            // 0/0 (coincident point, singular kernel) is defined as no contribution.
            let nonzero = if MASK {
                _mm512_cmp_pd_mask::<_CMP_GT_OQ>(r2, zero)
            } else {
                0xff
            };
            let w = if RCP {
                quotient_rcp(bg, r2, one, nonzero)
            } else {
                _mm512_maskz_div_pd(nonzero, bg, r2)
            };
            au[j] = _mm512_fmadd_pd(w, dy, au[j]);
            av[j] = _mm512_fnmadd_pd(w, dx, av[j]);
        }
    }
    let scale = _mm512_set1_pd(if ACC { 1.0 } else { INV_TWO_PI });
    let mut ou = [0.0; AVX512_TILE];
    let mut ov = [0.0; AVX512_TILE];
    for j in 0..V {
        let (su, sv) = if ACC {
            (au[j], av[j])
        } else {
            (_mm512_mul_pd(au[j], scale), _mm512_mul_pd(av[j], scale))
        };
        _mm512_storeu_pd(ou.as_mut_ptr().add(8 * j), su);
        _mm512_storeu_pd(ov.as_mut_ptr().add(8 * j), sv);
    }
    u.copy_from_slice(&ou[..m]);
    v.copy_from_slice(&ov[..m]);
}

/// 1/r² for 8 lanes to about 1 ulp, without a division: the 14-bit estimate and two Newton steps
/// (relative error ≲ 2⁻⁵⁶ before the final rounding). Lanes outside `nonzero` give 0. Range as for
/// [`quotient_rcp`].
#[target_feature(enable = "avx512f")]
#[inline]
fn reciprocal_rcp(r2: __m512d, one: __m512d, nonzero: __mmask8) -> __m512d {
    let x0 = _mm512_rcp14_pd(r2);
    let x1 = _mm512_fmadd_pd(x0, _mm512_fnmadd_pd(r2, x0, one), x0);
    _mm512_maskz_fmadd_pd(nonzero, x1, _mm512_fnmadd_pd(r2, x1, one), x1)
}

/// 1/r² for 8 lanes to a relative error of at most 2⁻⁴² (before the final roundings), without a
/// division: the 14-bit estimate x₀ = (1 − e)/r² and one third-order step x₀(1 + e + e²) =
/// (1 − e³)/r², three operations against the four of [`reciprocal_rcp`]'s two Newton steps.
/// Lanes outside `nonzero` give 0. Range as for [`quotient_rcp`].
#[target_feature(enable = "avx512f")]
#[inline]
fn reciprocal_rcp3(r2: __m512d, one: __m512d, nonzero: __mmask8) -> __m512d {
    let x0 = _mm512_rcp14_pd(r2);
    let e = _mm512_fnmadd_pd(r2, x0, one);
    _mm512_maskz_fmadd_pd(nonzero, x0, _mm512_fmadd_pd(e, e, e), x0)
}

/// The near field of two point sets on each other, each pair once: the kernel is odd, so a pair's
/// two directions share one r² and one reciprocal. Adds to the targets' raw sums `u`, `v` as
/// [`accumulate_avx512`] does (Σ Γ_s Δy/r², −Σ Γ_s Δx/r², Δ = target − source), and the
/// targets' own sums at each source (−Σ Γ_t Δy/r², +Σ Γ_t Δx/r²) lane by lane to `us`, `vs`:
/// 8 partial sums per source (source k at 8k … 8k+7), which the caller adds up once all its tiles
/// are done. The targets are a tile (1 ..= AVX512_TILE) of circulations `tg`; padding lanes act
/// with Γ = 0. `RCP` selects the reciprocal over exact division, and `FAST` (with `RCP`) its
/// 2⁻⁴²-accurate form [`reciprocal_rcp3`] over the full-precision one.
///
/// # Safety
/// The CPU must support AVX-512F. `ty`, `tg`, `u`, `v` must be as long as `tx`
/// (1 ..= AVX512_TILE), `sy`, `sg` as long as `sx`, and `us`, `vs` 8 times as long.
#[target_feature(enable = "avx512f")]
#[allow(clippy::too_many_arguments)]
pub unsafe fn mutual_avx512<const RCP: bool, const FAST: bool>(
    tx: &[f64],
    ty: &[f64],
    tg: &[f64],
    sx: &[f64],
    sy: &[f64],
    sg: &[f64],
    delta2: f64,
    u: &mut [f64],
    v: &mut [f64],
    us: &mut [f64],
    vs: &mut [f64],
) {
    macro_rules! go {
        ($mask:expr) => {
            match tx.len().div_ceil(8) {
                1 => {
                    mutual_core::<RCP, FAST, $mask, 1>(tx, ty, tg, sx, sy, sg, delta2, u, v, us, vs)
                }
                2 => {
                    mutual_core::<RCP, FAST, $mask, 2>(tx, ty, tg, sx, sy, sg, delta2, u, v, us, vs)
                }
                3 => {
                    mutual_core::<RCP, FAST, $mask, 3>(tx, ty, tg, sx, sy, sg, delta2, u, v, us, vs)
                }
                _ => mutual_core::<RCP, FAST, $mask, AVX512_VECS>(
                    tx, ty, tg, sx, sy, sg, delta2, u, v, us, vs,
                ),
            }
        };
    }
    if delta2 > 0.0 {
        go!(false)
    } else {
        go!(true)
    }
}

#[target_feature(enable = "avx512f")]
#[allow(clippy::too_many_arguments)]
#[inline]
unsafe fn mutual_core<const RCP: bool, const FAST: bool, const MASK: bool, const V: usize>(
    tx: &[f64],
    ty: &[f64],
    tg: &[f64],
    sx: &[f64],
    sy: &[f64],
    sg: &[f64],
    delta2: f64,
    u: &mut [f64],
    v: &mut [f64],
    us: &mut [f64],
    vs: &mut [f64],
) {
    let m = tx.len();
    debug_assert!(m >= 1 && m <= 8 * V && ty.len() == m && tg.len() == m);
    debug_assert!(u.len() == m && v.len() == m);
    debug_assert!(sy.len() == sx.len() && sg.len() == sx.len());
    debug_assert!(us.len() == 8 * sx.len() && vs.len() == 8 * sx.len());
    let px = padded::<AVX512_TILE>(tx);
    let py = padded::<AVX512_TILE>(ty);
    let mut pg = [0.0; AVX512_TILE];
    pg[..m].copy_from_slice(tg);
    let (pu, pv) = (padded::<AVX512_TILE>(u), padded::<AVX512_TILE>(v));
    let zero = _mm512_setzero_pd();
    let one = _mm512_set1_pd(1.0);
    let d2 = _mm512_set1_pd(delta2);
    let (mut x, mut y, mut g) = ([zero; V], [zero; V], [zero; V]);
    let (mut au, mut av) = ([zero; V], [zero; V]);
    for j in 0..V {
        x[j] = _mm512_loadu_pd(px.as_ptr().add(8 * j));
        y[j] = _mm512_loadu_pd(py.as_ptr().add(8 * j));
        g[j] = _mm512_loadu_pd(pg.as_ptr().add(8 * j));
        au[j] = _mm512_loadu_pd(pu.as_ptr().add(8 * j));
        av[j] = _mm512_loadu_pd(pv.as_ptr().add(8 * j));
    }
    let lanes = us.chunks_exact_mut(8).zip(vs.chunks_exact_mut(8));
    for (((&a, &b), &c), (ou, ov)) in sx.iter().zip(sy).zip(sg).zip(lanes) {
        let (bx, by, bg) = (_mm512_set1_pd(a), _mm512_set1_pd(b), _mm512_set1_pd(c));
        let mut su = _mm512_loadu_pd(ou.as_ptr());
        let mut sv = _mm512_loadu_pd(ov.as_ptr());
        for j in 0..V {
            let dx = _mm512_sub_pd(x[j], bx);
            let dy = _mm512_sub_pd(y[j], by);
            let r2 = _mm512_fmadd_pd(dx, dx, _mm512_fmadd_pd(dy, dy, d2));
            // 0/0 (coincident points, singular kernel) is defined as no contribution.
            let nonzero = if MASK {
                _mm512_cmp_pd_mask::<_CMP_GT_OQ>(r2, zero)
            } else {
                0xff
            };
            let inv = if RCP && FAST {
                reciprocal_rcp3(r2, one, nonzero)
            } else if RCP {
                reciprocal_rcp(r2, one, nonzero)
            } else {
                _mm512_maskz_div_pd(nonzero, one, r2)
            };
            let wt = _mm512_mul_pd(bg, inv);
            au[j] = _mm512_fmadd_pd(wt, dy, au[j]);
            av[j] = _mm512_fnmadd_pd(wt, dx, av[j]);
            let ws = _mm512_mul_pd(g[j], inv);
            su = _mm512_fnmadd_pd(ws, dy, su);
            sv = _mm512_fmadd_pd(ws, dx, sv);
        }
        _mm512_storeu_pd(ou.as_mut_ptr(), su);
        _mm512_storeu_pd(ov.as_mut_ptr(), sv);
    }
    let (mut ou, mut ov) = ([0.0; AVX512_TILE], [0.0; AVX512_TILE]);
    for j in 0..V {
        _mm512_storeu_pd(ou.as_mut_ptr().add(8 * j), au[j]);
        _mm512_storeu_pd(ov.as_mut_ptr().add(8 * j), av[j]);
    }
    u.copy_from_slice(&ou[..m]);
    v.copy_from_slice(&ov[..m]);
}

/// One tile (at most [`AVX2_TILE`] targets) against all sources, with exact division.
///
/// # Safety
/// The CPU must support AVX2 and FMA; lengths as for [`tile_avx512`].
#[target_feature(enable = "avx2,fma")]
#[allow(clippy::too_many_arguments)]
pub unsafe fn tile_avx2(
    tx: &[f64],
    ty: &[f64],
    sx: &[f64],
    sy: &[f64],
    g: &[f64],
    delta2: f64,
    u: &mut [f64],
    v: &mut [f64],
) {
    tile_avx2_dispatch::<false>(tx, ty, sx, sy, g, delta2, u, v)
}

/// As [`accumulate_avx512`] with division, on AVX2 and FMA: adds the raw sums Σ Γ Δy/r² to `u` and
/// −Σ Γ Δx/r² to `v` for at most [`AVX512_TILE`] targets, in tiles of [`AVX2_TILE`], each lane
/// continuing its own sum in source order (0/0 gives 0).
///
/// # Safety
/// The CPU must support AVX2 and FMA. `ty`, `u`, `v` as long as `tx` (1 ..= AVX512_TILE), `sy`,
/// `g` as long as `sx`.
#[target_feature(enable = "avx2,fma")]
#[allow(clippy::too_many_arguments)]
pub unsafe fn accumulate_avx2(
    tx: &[f64],
    ty: &[f64],
    sx: &[f64],
    sy: &[f64],
    g: &[f64],
    delta2: f64,
    u: &mut [f64],
    v: &mut [f64],
) {
    debug_assert!(!tx.is_empty() && tx.len() <= AVX512_TILE);
    for (i0, (ut, vt)) in (0..tx.len())
        .step_by(AVX2_TILE)
        .zip(u.chunks_mut(AVX2_TILE).zip(v.chunks_mut(AVX2_TILE)))
    {
        let i1 = i0 + ut.len();
        tile_avx2_dispatch::<true>(&tx[i0..i1], &ty[i0..i1], sx, sy, g, delta2, ut, vt)
    }
}

#[target_feature(enable = "avx2,fma")]
#[allow(clippy::too_many_arguments)]
#[inline]
unsafe fn tile_avx2_dispatch<const ACC: bool>(
    tx: &[f64],
    ty: &[f64],
    sx: &[f64],
    sy: &[f64],
    g: &[f64],
    delta2: f64,
    u: &mut [f64],
    v: &mut [f64],
) {
    // With δ² > 0 every r² is positive and the 0/0 mask changes nothing, so it is skipped.
    match (tx.len() <= 4, delta2 > 0.0) {
        (true, true) => tile_avx2_core::<false, ACC, 1>(tx, ty, sx, sy, g, delta2, u, v),
        (true, false) => tile_avx2_core::<true, ACC, 1>(tx, ty, sx, sy, g, delta2, u, v),
        (false, true) => tile_avx2_core::<false, ACC, AVX2_VECS>(tx, ty, sx, sy, g, delta2, u, v),
        (false, false) => tile_avx2_core::<true, ACC, AVX2_VECS>(tx, ty, sx, sy, g, delta2, u, v),
    }
}

#[target_feature(enable = "avx2,fma")]
#[allow(clippy::too_many_arguments)]
#[inline]
unsafe fn tile_avx2_core<const MASK: bool, const ACC: bool, const V: usize>(
    tx: &[f64],
    ty: &[f64],
    sx: &[f64],
    sy: &[f64],
    g: &[f64],
    delta2: f64,
    u: &mut [f64],
    v: &mut [f64],
) {
    let m = tx.len();
    debug_assert!(m >= 1 && m <= 4 * V && ty.len() == m && u.len() == m && v.len() == m);
    let px = padded::<AVX2_TILE>(tx);
    let py = padded::<AVX2_TILE>(ty);
    let zero = _mm256_setzero_pd();
    let d2 = _mm256_set1_pd(delta2);
    let mut x = [zero; V];
    let mut y = [zero; V];
    let mut au = [zero; V];
    let mut av = [zero; V];
    for j in 0..V {
        x[j] = _mm256_loadu_pd(px.as_ptr().add(4 * j));
        y[j] = _mm256_loadu_pd(py.as_ptr().add(4 * j));
    }
    if ACC {
        let (pu, pv) = (padded::<AVX2_TILE>(u), padded::<AVX2_TILE>(v));
        for j in 0..V {
            au[j] = _mm256_loadu_pd(pu.as_ptr().add(4 * j));
            av[j] = _mm256_loadu_pd(pv.as_ptr().add(4 * j));
        }
    }
    for ((&a, &b), &c) in sx.iter().zip(sy).zip(g) {
        let (bx, by, bg) = (_mm256_set1_pd(a), _mm256_set1_pd(b), _mm256_set1_pd(c));
        for j in 0..V {
            let dx = _mm256_sub_pd(x[j], bx);
            let dy = _mm256_sub_pd(y[j], by);
            let r2 = _mm256_fmadd_pd(dx, dx, _mm256_fmadd_pd(dy, dy, d2));
            let q = _mm256_div_pd(bg, r2);
            // All-ones where r² > 0; the AND turns 0/0 = NaN into +0.
            let w = if MASK {
                _mm256_and_pd(q, _mm256_cmp_pd::<_CMP_GT_OQ>(r2, zero))
            } else {
                q
            };
            au[j] = _mm256_fmadd_pd(w, dy, au[j]);
            av[j] = _mm256_fnmadd_pd(w, dx, av[j]);
        }
    }
    let scale = _mm256_set1_pd(INV_TWO_PI);
    let mut ou = [0.0; AVX2_TILE];
    let mut ov = [0.0; AVX2_TILE];
    for j in 0..V {
        let (su, sv) = if ACC {
            (au[j], av[j])
        } else {
            (_mm256_mul_pd(au[j], scale), _mm256_mul_pd(av[j], scale))
        };
        _mm256_storeu_pd(ou.as_mut_ptr().add(4 * j), su);
        _mm256_storeu_pd(ov.as_mut_ptr().add(4 * j), sv);
    }
    u.copy_from_slice(&ou[..m]);
    v.copy_from_slice(&ov[..m]);
}

/// As [`mutual_avx512`], on AVX2 and FMA: each pair of a tile (at most [`AVX512_TILE`] targets, in
/// tiles of [`AVX2_TILE`]) and the sources once for both directions, the sources' sums as 8
/// partial sums per source, target i of the tile into lane i mod 8 (the lanes of the AVX-512 tile),
/// with exact division. (A single-precision reciprocal estimate refined to 2⁻⁴⁵ was no faster than
/// the blocked loop this replaced, on AMD Zen 3: its four refinement steps load the two FMA pipes
/// that bound the loop; BENCHMARKS.md.)
///
/// # Safety
/// The CPU must support AVX2 and FMA; lengths as for [`mutual_avx512`].
#[target_feature(enable = "avx2,fma")]
#[allow(clippy::too_many_arguments)]
pub unsafe fn mutual_avx2(
    tx: &[f64],
    ty: &[f64],
    tg: &[f64],
    sx: &[f64],
    sy: &[f64],
    sg: &[f64],
    delta2: f64,
    u: &mut [f64],
    v: &mut [f64],
    us: &mut [f64],
    vs: &mut [f64],
) {
    debug_assert!(!tx.is_empty() && tx.len() <= AVX512_TILE);
    debug_assert!(us.len() == 8 * sx.len() && vs.len() == 8 * sx.len());
    for (i0, (ug, vg)) in (0..tx.len())
        .step_by(AVX2_TILE)
        .zip(u.chunks_mut(AVX2_TILE).zip(v.chunks_mut(AVX2_TILE)))
    {
        let i1 = i0 + ug.len();
        let (gx, gy, gg) = (&tx[i0..i1], &ty[i0..i1], &tg[i0..i1]);
        if delta2 > 0.0 {
            mutual_avx2_group::<false>(gx, gy, gg, sx, sy, sg, delta2, ug, vg, us, vs)
        } else {
            mutual_avx2_group::<true>(gx, gy, gg, sx, sy, sg, delta2, ug, vg, us, vs)
        }
    }
}

#[target_feature(enable = "avx2,fma")]
#[allow(clippy::too_many_arguments)]
#[inline]
unsafe fn mutual_avx2_group<const MASK: bool>(
    tx: &[f64],
    ty: &[f64],
    tg: &[f64],
    sx: &[f64],
    sy: &[f64],
    sg: &[f64],
    delta2: f64,
    u: &mut [f64],
    v: &mut [f64],
    us: &mut [f64],
    vs: &mut [f64],
) {
    const V: usize = AVX2_VECS;
    let m = tx.len();
    let (px, py) = (padded::<AVX2_TILE>(tx), padded::<AVX2_TILE>(ty));
    // Padding lanes act with Γ = 0 on the sources.
    let mut pg = [0.0; AVX2_TILE];
    pg[..m].copy_from_slice(tg);
    let (pu, pv) = (padded::<AVX2_TILE>(u), padded::<AVX2_TILE>(v));
    let zero = _mm256_setzero_pd();
    let one = _mm256_set1_pd(1.0);
    let d2 = _mm256_set1_pd(delta2);
    let (mut x, mut y, mut g) = ([zero; V], [zero; V], [zero; V]);
    let (mut au, mut av) = ([zero; V], [zero; V]);
    for j in 0..V {
        x[j] = _mm256_loadu_pd(px.as_ptr().add(4 * j));
        y[j] = _mm256_loadu_pd(py.as_ptr().add(4 * j));
        g[j] = _mm256_loadu_pd(pg.as_ptr().add(4 * j));
        au[j] = _mm256_loadu_pd(pu.as_ptr().add(4 * j));
        av[j] = _mm256_loadu_pd(pv.as_ptr().add(4 * j));
    }
    let lanes = us.chunks_exact_mut(8).zip(vs.chunks_exact_mut(8));
    for (((&a, &b), &c), (ou, ov)) in sx.iter().zip(sy).zip(sg).zip(lanes) {
        let (bx, by, bg) = (_mm256_set1_pd(a), _mm256_set1_pd(b), _mm256_set1_pd(c));
        for j in 0..V {
            let dx = _mm256_sub_pd(x[j], bx);
            let dy = _mm256_sub_pd(y[j], by);
            let r2 = _mm256_fmadd_pd(dx, dx, _mm256_fmadd_pd(dy, dy, d2));
            let inv = if MASK {
                // 0/0 (coincident points, singular kernel) is defined as no contribution.
                _mm256_and_pd(
                    _mm256_div_pd(one, r2),
                    _mm256_cmp_pd::<_CMP_GT_OQ>(r2, zero),
                )
            } else {
                _mm256_div_pd(one, r2)
            };
            let wt = _mm256_mul_pd(bg, inv);
            au[j] = _mm256_fmadd_pd(wt, dy, au[j]);
            av[j] = _mm256_fnmadd_pd(wt, dx, av[j]);
            let ws = _mm256_mul_pd(g[j], inv);
            let (pu, pv) = (ou.as_mut_ptr().add(4 * j), ov.as_mut_ptr().add(4 * j));
            _mm256_storeu_pd(pu, _mm256_fnmadd_pd(ws, dy, _mm256_loadu_pd(pu)));
            _mm256_storeu_pd(pv, _mm256_fmadd_pd(ws, dx, _mm256_loadu_pd(pv)));
        }
    }
    let (mut ou, mut ov) = ([0.0; AVX2_TILE], [0.0; AVX2_TILE]);
    for j in 0..V {
        _mm256_storeu_pd(ou.as_mut_ptr().add(4 * j), au[j]);
        _mm256_storeu_pd(ov.as_mut_ptr().add(4 * j), av[j]);
    }
    u.copy_from_slice(&ou[..m]);
    v.copy_from_slice(&ov[..m]);
}
