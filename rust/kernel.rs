//! Regularised point-vortex kernel (Krasny) and direct O(M·N) sums, parallel over targets.
//!
//! Convention (MODEL.md): circulation is positive clockwise. A vortex of strength Γ at r0 induces at r
//!
//! ```text
//! u =  Γ Δy / (2π (|Δ|² + δ²)),   v = −Γ Δx / (2π (|Δ|² + δ²)),   Δ = r − r0
//! ```
//!
//! δ = 0 is the singular kernel. A source that coincides with a target contributes nothing (its
//! numerator vanishes, and the 0/0 is defined as 0), so the self-term of a set is 0 for every δ.
//!
//! Speed: the sums run in SIMD across targets (each lane is a different target, every lane runs the
//! same operations over the sources in their given order), chosen at run time from what the CPU has
//! ([`Simd`]): AVX-512 with a 14-bit reciprocal refined by Newton and residual steps to full
//! precision, AVX2+FMA with exact division, or the plain scalar formula. No build flag is needed, so
//! wheels run on any x86-64.
//!
//! Determinism: a target's velocity depends only on that target, the sources and the SIMD path, never
//! on its lane, its tile or how rayon splits the targets, so results are bit-identical for any number
//! of threads. The path is fixed per process (and per call by the range check in
//! [`induced_velocity_with`]); different CPUs may differ in the last bits (all paths agree with the
//! plain formula to ~1e-15 relative per pair).

use rayon::prelude::*;
use std::sync::OnceLock;

#[cfg(target_arch = "x86_64")]
mod x86;

/// 1/(2π).
pub const INV_TWO_PI: f64 = 0.159_154_943_091_895_35;

/// Below this many pair interactions the sum runs on the calling thread (rayon costs more than it saves).
const SERIAL_PAIRS: usize = 1 << 15;

/// Rayon tasks per thread: enough to balance uneven progress of 2+ shared cores, few enough to
/// amortise scheduling. With 120 targets on 2 threads this gives 8 tasks of 16 targets.
const TASKS_PER_THREAD: usize = 4;

/// The instruction-set path of the direct sums.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum Simd {
    /// The plain formula, one target at a time ([`velocity_at`]).
    Scalar,
    /// 4 targets per vector (AVX2 + FMA), exact division.
    Avx2,
    /// 8 targets per vector (AVX-512F), exact division.
    Avx512Div,
    /// 8 targets per vector (AVX-512F), reciprocal estimate plus Newton and residual steps.
    Avx512,
}

impl Simd {
    /// Every path, slowest first.
    pub const ALL: [Simd; 4] = [Simd::Scalar, Simd::Avx2, Simd::Avx512Div, Simd::Avx512];

    /// Whether this path runs on AVX-512F (either division flavour).
    pub fn is_avx512(self) -> bool {
        matches!(self, Simd::Avx512Div | Simd::Avx512)
    }

    /// Short name, also accepted by the `AEROHARVEST_SIMD` environment variable.
    pub fn name(self) -> &'static str {
        match self {
            Simd::Scalar => "scalar",
            Simd::Avx2 => "avx2",
            Simd::Avx512Div => "avx512-div",
            Simd::Avx512 => "avx512",
        }
    }

    /// Whether this CPU can run the path.
    pub fn available(self) -> bool {
        match self {
            Simd::Scalar => true,
            #[cfg(target_arch = "x86_64")]
            Simd::Avx2 => is_x86_feature_detected!("avx2") && is_x86_feature_detected!("fma"),
            #[cfg(target_arch = "x86_64")]
            Simd::Avx512Div | Simd::Avx512 => is_x86_feature_detected!("avx512f"),
            #[cfg(not(target_arch = "x86_64"))]
            _ => false,
        }
    }

    /// Targets per tile, the unit of work of one call of the inner kernel: (wide, narrow). Wide tiles
    /// keep more independent chains in flight; narrow ones (one vector) split few targets finely.
    fn tiles(self) -> (usize, usize) {
        match self {
            Simd::Scalar => (8, 1),
            #[cfg(target_arch = "x86_64")]
            Simd::Avx2 => (x86::AVX2_TILE, 4),
            #[cfg(target_arch = "x86_64")]
            Simd::Avx512Div | Simd::Avx512 => (x86::AVX512_TILE, 8),
            #[cfg(not(target_arch = "x86_64"))]
            _ => (8, 1),
        }
    }
}

/// The fastest path this CPU runs, capped by the environment variable `AEROHARVEST_SIMD`
/// (`scalar`, `avx2`, `avx512-div` or `avx512`; for tests and benchmarks). Read once per process.
pub fn active() -> Simd {
    static ACTIVE: OnceLock<Simd> = OnceLock::new();
    *ACTIVE.get_or_init(|| {
        let cap = std::env::var("AEROHARVEST_SIMD")
            .ok()
            .and_then(|s| Simd::ALL.into_iter().find(|p| p.name() == s.trim()))
            .unwrap_or(Simd::Avx512);
        Simd::ALL
            .into_iter()
            .filter(|p| *p <= cap && p.available())
            .max()
            .unwrap_or(Simd::Scalar)
    })
}

/// Name of the active path (for `aeroharvest info`).
pub fn simd_level() -> &'static str {
    active().name()
}

/// Velocity induced at one target by all sources, summed in source order (the plain formula).
#[inline]
pub fn velocity_at(
    tx: f64,
    ty: f64,
    sx: &[f64],
    sy: &[f64],
    gamma: &[f64],
    delta2: f64,
) -> (f64, f64) {
    let mut u = 0.0;
    let mut v = 0.0;
    for k in 0..sx.len() {
        let dx = tx - sx[k];
        let dy = ty - sy[k];
        let r2 = dx * dx + dy * dy + delta2;
        // 0/0 (coincident point, singular kernel) is defined as no contribution.
        let w = if r2 > 0.0 { gamma[k] / r2 } else { 0.0 };
        u += w * dy;
        v -= w * dx;
    }
    (u * INV_TWO_PI, v * INV_TWO_PI)
}

/// Velocity induced at targets (tx, ty) by point vortices (sx, sy, gamma) with Krasny core `delta`.
///
/// Writes into `u`, `v` (length of the targets). Panics only on mismatched lengths, which the
/// bindings check first.
#[allow(clippy::too_many_arguments)]
pub fn induced_velocity(
    tx: &[f64],
    ty: &[f64],
    sx: &[f64],
    sy: &[f64],
    gamma: &[f64],
    delta: f64,
    u: &mut [f64],
    v: &mut [f64],
) {
    induced_velocity_with(active(), tx, ty, sx, sy, gamma, delta, u, v);
}

/// Self-induced velocity of a set of point vortices (the self-term is 0).
///
/// From [`MUTUAL_MIN`] to [`MUTUAL_MAX`] points, on a SIMD path, for points in range
/// ([`reciprocal_safe`]), each pair is summed once for both
/// directions (the two-way tiles of the FMM's near field, [`mutual_tile`]): half the divisions of
/// [`induced_velocity`] with the targets as sources. The points are cut into blocks of
/// [`MUTUAL_BLOCK`] in their given order, every pair of blocks is one task with its own buffer, and
/// each point's partial sums are added in block order, so the result does not depend on the
/// threads. It differs from the one-way sum's only by round-off (another order of summation).
pub fn self_induced_velocity(
    x: &[f64],
    y: &[f64],
    gamma: &[f64],
    delta: f64,
    u: &mut [f64],
    v: &mut [f64],
) {
    let n = x.len();
    if (MUTUAL_MIN..=MUTUAL_MAX).contains(&n) {
        assert!(y.len() == n && gamma.len() == n && u.len() == n && v.len() == n);
        // The two-way tiles form 1/(r² + δ²) before the products with Γ, which overflows where
        // the one-way quotient Γ/(r² + δ²) does not: only for points in range.
        if reciprocal_safe(x, y, x, y, gamma, delta) {
            if let Some(path) = accumulate_path(true, false) {
                self_induced_mutual(path, x, y, gamma, delta * delta, u, v);
                return;
            }
        }
    }
    induced_velocity(x, y, x, y, gamma, delta, u, v);
}

/// Points per block of the two-way self-sum (a multiple of [`ACC_TILE`]); measured (examples/
/// direct_probe.rs, two threads): 256 gave 1.08–1.13× over the one-way sum, 384 1.02–1.27×, 512
/// 1.18–1.25× for N = 1,000–10,000.
pub(crate) const MUTUAL_BLOCK: usize = 512;
const _: () = assert!(MUTUAL_BLOCK.is_multiple_of(ACC_TILE));

/// Fewest points for the two-way self-sum: two blocks, so that both threads of a two-core machine
/// have a task (one block alone is one serial task, slower than the one-way sum on two threads).
pub(crate) const MUTUAL_MIN: usize = 768;

/// Most points for the two-way self-sum: its block pairs' buffers hold about 2N²/[`MUTUAL_BLOCK`]
/// values (8.4 MB at this N); above it the one-way sum, which needs none. (The simulator and
/// method="auto" take the FMM above `fmm::AUTO_CROSSOVER` or `fmm::AUTO_CROSSOVER_CORE` points;
/// this is for method="direct".)
pub(crate) const MUTUAL_MAX: usize = 16_384;

/// The two-way self-sum of [`self_induced_velocity`] on `path`.
fn self_induced_mutual(
    path: NearPath,
    x: &[f64],
    y: &[f64],
    g: &[f64],
    delta2: f64,
    u: &mut [f64],
    v: &mut [f64],
) {
    let n = x.len();
    let nb = n.div_ceil(MUTUAL_BLOCK);
    let block = |i: usize| i * MUTUAL_BLOCK..((i + 1) * MUTUAL_BLOCK).min(n);
    // Task (i, j), i ≤ j, row by row; its buffer holds (u, v) at block i, then (u, v) at block j
    // if j > i.
    let task = |i: usize, j: usize| i * nb - i * (i + 1) / 2 + j;
    let pairs: Vec<(usize, usize)> = (0..nb).flat_map(|i| (i..nb).map(move |j| (i, j))).collect();
    let bufs: Vec<Vec<f64>> = pairs
        .par_iter()
        .with_max_len(1)
        .map_init(Vec::new, |lanes, &(i, j)| {
            let (bi, bj) = (block(i), block(j));
            let (ni, nj) = (bi.len(), bj.len());
            let mut out = vec![0.0; 2 * ni + if j > i { 2 * nj } else { 0 }];
            let (front, back) = out.split_at_mut(2 * ni);
            let (ui, vi) = front.split_at_mut(ni);
            let (xi, yi, gi) = (&x[bi.clone()], &y[bi.clone()], &g[bi]);
            if i == j {
                within_block(path, xi, yi, gi, delta2, ui, vi, lanes);
            } else {
                let (uj, vj) = back.split_at_mut(nj);
                let (xj, yj, gj) = (&x[bj.clone()], &y[bj.clone()], &g[bj]);
                let (ti, tj) = ((xi, yi, gi), (xj, yj, gj));
                between_blocks(path, ti, tj, delta2, (ui, vi), (uj, vj), lanes);
            }
            out
        })
        .collect();
    // Each block's sums from every task that holds it, in block order.
    u.par_chunks_mut(MUTUAL_BLOCK)
        .zip(v.par_chunks_mut(MUTUAL_BLOCK))
        .enumerate()
        .for_each(|(k, (uk, vk))| {
            let nk = uk.len();
            uk.fill(0.0);
            vk.fill(0.0);
            for j in 0..nb {
                let (buf, at) = if k <= j {
                    (&bufs[task(k, j)], 0)
                } else {
                    (&bufs[task(j, k)], 2 * block(j).len())
                };
                let (pu, pv) = (&buf[at..at + nk], &buf[at + nk..at + 2 * nk]);
                for i in 0..nk {
                    uk[i] += pu[i];
                    vk[i] += pv[i];
                }
            }
            for i in 0..nk {
                uk[i] *= INV_TWO_PI;
                vk[i] *= INV_TWO_PI;
            }
        });
}

/// Points (x, y, Γ) of one block.
pub(crate) type Points<'a> = (&'a [f64], &'a [f64], &'a [f64]);
/// Raw sums (u, v) at the points of one block.
pub(crate) type Sums<'a> = (&'a mut [f64], &'a mut [f64]);

/// The raw sums of two disjoint blocks on each other, each pair once: added to the zeroed sums
/// `si` at block `a`'s points and `sj` at block `b`'s (also the FMM's two leaves on each other);
/// `lanes` is work space for the per-lane sums at `b`.
pub(crate) fn between_blocks(
    path: NearPath,
    a: Points,
    b: Points,
    delta2: f64,
    si: Sums,
    sj: Sums,
    lanes: &mut Vec<f64>,
) {
    let ((xi, yi, gi), (xj, yj, gj)) = (a, b);
    let ((ui, vi), (uj, vj)) = (si, sj);
    let (lu, lv) = zeroed_halves(lanes, LANES * xj.len());
    for i0 in (0..xi.len()).step_by(ACC_TILE) {
        let i1 = (i0 + ACC_TILE).min(xi.len());
        let (tx, ty, tg) = (&xi[i0..i1], &yi[i0..i1], &gi[i0..i1]);
        let (ut, vt) = (&mut ui[i0..i1], &mut vi[i0..i1]);
        mutual_tile(path, tx, ty, tg, xj, yj, gj, delta2, ut, vt, lu, lv);
    }
    add_lanes(lu, uj);
    add_lanes(lv, vj);
}

/// The raw sums of one block on itself, each pair once (also the FMM's leaf on itself): every tile
/// on itself (its own term is 0), then the tile and the rest of the block on each other.
#[allow(clippy::too_many_arguments)]
pub(crate) fn within_block(
    path: NearPath,
    x: &[f64],
    y: &[f64],
    g: &[f64],
    delta2: f64,
    u: &mut [f64],
    v: &mut [f64],
    lanes: &mut Vec<f64>,
) {
    let n = x.len();
    let (lu, lv) = zeroed_halves(lanes, LANES * n);
    for i0 in (0..n).step_by(ACC_TILE) {
        let i1 = (i0 + ACC_TILE).min(n);
        let (tx, ty, tg) = (&x[i0..i1], &y[i0..i1], &g[i0..i1]);
        let (ut, vt) = (&mut u[i0..i1], &mut v[i0..i1]);
        accumulate_tile(path, tx, ty, tx, ty, tg, delta2, ut, vt);
        if i1 < n {
            let (lur, lvr) = (&mut lu[LANES * i1..], &mut lv[LANES * i1..]);
            let (sx, sy, sg) = (&x[i1..], &y[i1..], &g[i1..]);
            mutual_tile(path, tx, ty, tg, sx, sy, sg, delta2, ut, vt, lur, lvr);
        }
    }
    add_lanes(lu, u);
    add_lanes(lv, v);
}

/// Two zeroed halves of `buf`, `n` values each (work space of the two-way tiles' lane sums).
pub(crate) fn zeroed_halves(buf: &mut Vec<f64>, n: usize) -> (&mut [f64], &mut [f64]) {
    buf.clear();
    buf.resize(2 * n, 0.0);
    buf.split_at_mut(n)
}

/// [`induced_velocity`] on a chosen path (falls back to scalar if the CPU lacks it).
///
/// The reciprocal path is exact to ~1 ulp per pair only while every r² stays far from the ends of
/// the double range, so it is taken only when all coordinates and δ are 0 or of magnitude in
/// [2⁻⁴⁰⁰, 2⁴⁸⁰] (and |Γ| ≤ 2⁶⁰): then every nonzero r² lies in [2⁻⁹⁰⁴, 2⁹⁶⁴]. Otherwise the call
/// divides exactly.
#[allow(clippy::too_many_arguments)]
pub fn induced_velocity_with(
    simd: Simd,
    tx: &[f64],
    ty: &[f64],
    sx: &[f64],
    sy: &[f64],
    gamma: &[f64],
    delta: f64,
    u: &mut [f64],
    v: &mut [f64],
) {
    induced_velocity_checked(simd, None, tx, ty, sx, sy, gamma, delta, u, v);
}

/// [`induced_velocity`] for sources whose half of the range check ([`sources_in_range`]) the
/// caller already knows (a source tree checks its sources once, when it is built).
#[allow(clippy::too_many_arguments)]
pub(crate) fn induced_velocity_known_sources(
    sources_in_range: bool,
    tx: &[f64],
    ty: &[f64],
    sx: &[f64],
    sy: &[f64],
    gamma: &[f64],
    delta: f64,
    u: &mut [f64],
    v: &mut [f64],
) {
    let known = Some(sources_in_range);
    induced_velocity_checked(active(), known, tx, ty, sx, sy, gamma, delta, u, v);
}

#[allow(clippy::too_many_arguments)]
fn induced_velocity_checked(
    simd: Simd,
    known_sources: Option<bool>,
    tx: &[f64],
    ty: &[f64],
    sx: &[f64],
    sy: &[f64],
    gamma: &[f64],
    delta: f64,
    u: &mut [f64],
    v: &mut [f64],
) {
    let m = tx.len();
    assert!(ty.len() == m && u.len() == m && v.len() == m);
    assert!(sy.len() == sx.len() && gamma.len() == sx.len());
    if m == 0 {
        return;
    }
    if sx.is_empty() {
        u.fill(0.0);
        v.fill(0.0);
        return;
    }
    let mut simd = if simd.available() { simd } else { Simd::Scalar };
    let safe = || match known_sources {
        Some(sources) => sources && points_in_range(tx, ty, delta),
        None => reciprocal_safe(tx, ty, sx, sy, gamma, delta),
    };
    if simd == Simd::Avx512 && !safe() {
        simd = Simd::Avx512Div;
    }
    let delta2 = delta * delta;
    let threads = rayon::current_num_threads();
    let tasks = TASKS_PER_THREAD * threads;
    // Narrow tiles when wide ones would not give every thread TASKS_PER_THREAD tasks (e.g. 120 plate
    // points against a large wake). The tile size never changes what a target computes.
    let (wide, narrow) = simd.tiles();
    let tile = if m >= wide * tasks { wide } else { narrow };
    let body = |i0: usize, uc: &mut [f64], vc: &mut [f64]| {
        for (t, (ut, vt)) in uc.chunks_mut(tile).zip(vc.chunks_mut(tile)).enumerate() {
            let a = i0 + t * tile;
            let b = a + ut.len();
            tile_sum(simd, &tx[a..b], &ty[a..b], sx, sy, gamma, delta2, ut, vt);
        }
    };
    if m.saturating_mul(sx.len()) < SERIAL_PAIRS {
        body(0, u, v);
    } else {
        // Whole tiles per task, at least TASKS_PER_THREAD tasks per thread when there are enough
        // tiles. The split never changes what a target computes, only who computes it.
        let chunk = m.div_ceil(tile).div_ceil(tasks).max(1) * tile;
        u.par_chunks_mut(chunk)
            .zip(v.par_chunks_mut(chunk))
            .enumerate()
            .for_each(|(c, (uc, vc))| body(c * chunk, uc, vc));
    }
}

/// Whether every coordinate and δ is 0 or has a magnitude in [2⁻⁴⁰⁰, 2⁴⁸⁰], and |Γ| ≤ 2⁶⁰, so that every nonzero
/// r² = Δx² + Δy² + δ² lies in [2⁻⁹⁰⁴, 2⁹⁶⁴] (a nonzero difference of such numbers is a multiple
/// of 2⁻⁴⁵²) and the reciprocal estimate and its refinement neither overflow nor go subnormal.
fn reciprocal_safe(tx: &[f64], ty: &[f64], sx: &[f64], sy: &[f64], g: &[f64], delta: f64) -> bool {
    points_in_range(tx, ty, delta) && sources_in_range(sx, sy, g)
}

const RANGE_LO: f64 = 3.872_591_914_849_318e-121; // 2^-400
const RANGE_HI: f64 = 3.121_748_550_315_992_3e144; // 2^480
const GAMMA_HI: f64 = 1_152_921_504_606_846_976.0; // 2^60

/// Branch-free folds over blocks, so the scans vectorise (they run before every direct and
/// near-field sum); NaN fails every comparison, as it should.
fn all_pass(xs: &[f64], pass: impl Fn(f64) -> bool + Copy) -> bool {
    xs.chunks(1024)
        .all(|c| c.iter().fold(true, |ok, &a| ok & pass(a)))
}

#[allow(clippy::manual_range_contains)] // `&`, not the branching `&&` of `contains`
fn in_range(a: f64) -> bool {
    let a = a.abs();
    (a == 0.0) | ((a >= RANGE_LO) & (a <= RANGE_HI))
}

/// The target half of [`reciprocal_safe`]: coordinates and δ.
pub(crate) fn points_in_range(x: &[f64], y: &[f64], delta: f64) -> bool {
    in_range(delta) && all_pass(x, in_range) && all_pass(y, in_range)
}

/// The source half of [`reciprocal_safe`]: coordinates, and |Γ| ≤ 2⁶⁰ (Γ needs no lower bound: a
/// tiny Γ only makes the quotient tiny, as it does in the plain formula). A source tree checks its
/// sources once, when it is built.
pub(crate) fn sources_in_range(x: &[f64], y: &[f64], g: &[f64]) -> bool {
    all_pass(x, in_range) && all_pass(y, in_range) && all_pass(g, |a| a.abs() <= GAMMA_HI)
}

/// Targets per call of [`accumulate_tile`].
pub(crate) const ACC_TILE: usize = 32;
#[cfg(target_arch = "x86_64")]
const _: () = assert!(ACC_TILE == x86::AVX512_TILE);

/// The SIMD path of [`accumulate_tile`] and [`mutual_tile`]. Only [`accumulate_path`] makes one
/// outside this module (its field is private), so safe code elsewhere cannot send a CPU without
/// AVX-512 down an AVX-512 path.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) struct NearPath(Near);

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Near {
    /// Reciprocal estimate refined to full precision (only where [`reciprocal_safe`] holds).
    Reciprocal,
    /// As `Reciprocal`, but the two-way tiles ([`mutual_tile`]) refine it only to a relative
    /// error of 2⁻⁴² ([`NEAR_FAST_ERROR`]), one operation in fifteen fewer; for callers whose
    /// tolerance is far above that.
    ReciprocalFast,
    /// Exact division.
    Division,
    /// AVX2 and FMA, exact division.
    Avx2Division,
}

/// Proof that [`active`] chose an AVX-512 path: only [`avx512`] makes one (its field is private),
/// so the FMM's safe helpers that take it cannot run AVX-512 code on a CPU without it.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Avx512(());

/// An [`Avx512`] token when the active path is AVX-512, else None.
pub(crate) fn avx512() -> Option<Avx512> {
    active().is_avx512().then_some(Avx512(()))
}

/// Relative error bound of each reciprocal on the `Near::ReciprocalFast` path (the 14-bit
/// estimate's error cubed), before the final roundings.
pub(crate) const NEAR_FAST_ERROR: f64 = 2.273_736_754_432_320_6e-13; // 2^-42

/// The path for raw near-field sums, or None on the scalar path (the caller then uses its own
/// loop). On AVX-512: the reciprocal one when [`reciprocal_safe`] holds for the points
/// (`in_range`: the caller's [`points_in_range`] of the targets and δ and [`sources_in_range`] of
/// the sources; its 2⁻⁴² form if `fast`), else division. On AVX2: division.
pub(crate) fn accumulate_path(in_range: bool, fast: bool) -> Option<NearPath> {
    match active() {
        Simd::Avx512 if in_range => Some(if fast {
            NearPath(Near::ReciprocalFast)
        } else {
            NearPath(Near::Reciprocal)
        }),
        Simd::Avx512 | Simd::Avx512Div => Some(NearPath(Near::Division)),
        Simd::Avx2 => Some(NearPath(Near::Avx2Division)),
        Simd::Scalar => None,
    }
}

/// Add the raw sums Σ Γ Δy/(r² + δ²) to `u` and −Σ Γ Δx/(r² + δ²) to `v` (no 1/2π) for at most
/// [`ACC_TILE`] targets, on a path from [`accumulate_path`]. Each lane continues its own sum, in
/// source order, so splitting the sources over calls changes nothing.
#[allow(clippy::too_many_arguments)]
pub(crate) fn accumulate_tile(
    path: NearPath,
    tx: &[f64],
    ty: &[f64],
    sx: &[f64],
    sy: &[f64],
    g: &[f64],
    delta2: f64,
    u: &mut [f64],
    v: &mut [f64],
) {
    assert!(tx.len() <= ACC_TILE && !tx.is_empty());
    assert!(ty.len() == tx.len() && u.len() == tx.len() && v.len() == tx.len());
    assert!(sy.len() == sx.len() && g.len() == sx.len());
    // SAFETY: `accumulate_path` only returns an AVX-512 path when `active` found AVX-512F on this
    // CPU, and an AVX2 one when it found AVX2 and FMA; the lengths were checked above (ACC_TILE =
    // AVX512_TILE).
    #[cfg(target_arch = "x86_64")]
    unsafe {
        match path {
            // The one-way tiles keep the full-precision reciprocal on either path.
            NearPath(Near::Reciprocal) | NearPath(Near::ReciprocalFast) => {
                x86::accumulate_avx512::<true>(tx, ty, sx, sy, g, delta2, u, v)
            }
            NearPath(Near::Division) => {
                x86::accumulate_avx512::<false>(tx, ty, sx, sy, g, delta2, u, v)
            }
            NearPath(Near::Avx2Division) => x86::accumulate_avx2(tx, ty, sx, sy, g, delta2, u, v),
        }
    }
    #[cfg(not(target_arch = "x86_64"))]
    unreachable!("accumulate_path returns no path off x86-64: {path:?}");
}

/// Partial sums per source of [`mutual_tile`].
pub(crate) const LANES: usize = 8;

/// The sum of [`LANES`] partial sums, in a fixed order (a pairwise tree, the same on every path).
#[inline(always)]
pub(crate) fn lane_sum(l: &[f64; LANES]) -> f64 {
    ((l[0] + l[4]) + (l[2] + l[6])) + ((l[1] + l[5]) + (l[3] + l[7]))
}

/// Add each source's [`LANES`] partial sums (source k at LANES·k …) to `out[k]`, in a fixed order.
pub(crate) fn add_lanes(lanes: &[f64], out: &mut [f64]) {
    assert!(lanes.len() == LANES * out.len());
    for (o, l) in out.iter_mut().zip(lanes.chunks_exact(LANES)) {
        *o += lane_sum(l.try_into().expect("chunks of LANES"));
    }
}

/// The near field of two disjoint point sets on each other, each pair once (see
/// `x86::mutual_avx512`): adds to the raw sums `u`, `v` of at most [`ACC_TILE`] targets (of
/// circulation `tg`) as [`accumulate_tile`] does, and the targets' own sums at the sources to
/// `us`, `vs` as [`LANES`] partial sums per source (add them up with [`add_lanes`]). On a path
/// from [`accumulate_path`].
#[allow(clippy::too_many_arguments)]
pub(crate) fn mutual_tile(
    path: NearPath,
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
    assert!(tx.len() <= ACC_TILE && !tx.is_empty());
    assert!(ty.len() == tx.len() && tg.len() == tx.len());
    assert!(u.len() == tx.len() && v.len() == tx.len());
    assert!(sy.len() == sx.len() && sg.len() == sx.len());
    assert!(us.len() == LANES * sx.len() && vs.len() == LANES * sx.len());
    // SAFETY: as for `accumulate_tile`; the lengths were checked above.
    #[cfg(target_arch = "x86_64")]
    unsafe {
        match path {
            NearPath(Near::Reciprocal) => {
                x86::mutual_avx512::<true, false>(tx, ty, tg, sx, sy, sg, delta2, u, v, us, vs)
            }
            NearPath(Near::ReciprocalFast) => {
                x86::mutual_avx512::<true, true>(tx, ty, tg, sx, sy, sg, delta2, u, v, us, vs)
            }
            NearPath(Near::Division) => {
                x86::mutual_avx512::<false, false>(tx, ty, tg, sx, sy, sg, delta2, u, v, us, vs)
            }
            NearPath(Near::Avx2Division) => {
                x86::mutual_avx2(tx, ty, tg, sx, sy, sg, delta2, u, v, us, vs)
            }
        }
    }
    #[cfg(not(target_arch = "x86_64"))]
    unreachable!("accumulate_path returns no path off x86-64: {path:?}");
}

/// One tile of targets (at most `simd.tiles()`) against all sources.
#[allow(clippy::too_many_arguments)]
#[inline]
fn tile_sum(
    simd: Simd,
    tx: &[f64],
    ty: &[f64],
    sx: &[f64],
    sy: &[f64],
    g: &[f64],
    delta2: f64,
    u: &mut [f64],
    v: &mut [f64],
) {
    match simd {
        // SAFETY: `induced_velocity_with` only selects a SIMD path that `Simd::available` confirmed
        // on this CPU, and the tile functions accept any tile length up to their tile size.
        #[cfg(target_arch = "x86_64")]
        Simd::Avx512 => unsafe { x86::tile_avx512::<true>(tx, ty, sx, sy, g, delta2, u, v) },
        #[cfg(target_arch = "x86_64")]
        Simd::Avx512Div => unsafe { x86::tile_avx512::<false>(tx, ty, sx, sy, g, delta2, u, v) },
        #[cfg(target_arch = "x86_64")]
        Simd::Avx2 => unsafe { x86::tile_avx2(tx, ty, sx, sy, g, delta2, u, v) },
        _ => {
            for i in 0..tx.len() {
                (u[i], v[i]) = velocity_at(tx[i], ty[i], sx, sy, g, delta2);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cloud(n: usize, seed: u64) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
        // A small LCG so the tests need no crate; values in [-1, 1).
        let mut s = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        let mut next = || {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((s >> 11) as f64) / ((1u64 << 53) as f64) * 2.0 - 1.0
        };
        let x = (0..n).map(|_| next()).collect();
        let y = (0..n).map(|_| next()).collect();
        let g = (0..n).map(|_| next()).collect();
        (x, y, g)
    }

    fn paths() -> Vec<Simd> {
        Simd::ALL.into_iter().filter(|p| p.available()).collect()
    }

    #[test]
    fn unit_vortex_convention() {
        // A unit clockwise vortex at the origin gives v = −1/2π at (1, 0) and u = +1/2π at (0, 1).
        for p in paths() {
            let (mut u, mut v) = (vec![0.0; 2], vec![0.0; 2]);
            induced_velocity_with(
                p,
                &[1.0, 0.0],
                &[0.0, 1.0],
                &[0.0],
                &[0.0],
                &[1.0],
                0.0,
                &mut u,
                &mut v,
            );
            assert!(
                (v[0] + INV_TWO_PI).abs() < 1e-16 && u[0].abs() < 1e-16,
                "{p:?}"
            );
            assert!(
                (u[1] - INV_TWO_PI).abs() < 1e-16 && v[1].abs() < 1e-16,
                "{p:?}"
            );
        }
    }

    #[test]
    fn self_term_is_zero_for_singular_kernel() {
        for p in paths() {
            let (mut u, mut v) = (vec![0.0; 3], vec![0.0; 3]);
            let x = [0.3, 0.3, 1.3];
            let y = [0.2, 0.2, 0.2];
            // Two coincident vortices and one 1 m to the right: the coincident pair adds nothing.
            induced_velocity_with(p, &x, &y, &x, &y, &[5.0, 7.0, 1.0], 0.0, &mut u, &mut v);
            assert_eq!(u[0], 0.0, "{p:?}");
            assert!((v[0] - INV_TWO_PI).abs() < 1e-16, "{p:?}");
            assert_eq!(
                (u[0].to_bits(), v[0].to_bits()),
                (u[1].to_bits(), v[1].to_bits())
            );
        }
    }

    #[test]
    fn every_path_matches_plain_formula() {
        let (x, y, g) = cloud(301, 7);
        let (tx, ty, _) = cloud(77, 8);
        for delta in [0.0, 1e-3, 0.3] {
            for p in paths() {
                let (mut u, mut v) = (vec![0.0; 77], vec![0.0; 77]);
                induced_velocity_with(p, &tx, &ty, &x, &y, &g, delta, &mut u, &mut v);
                for i in 0..77 {
                    let (a, b) = velocity_at(tx[i], ty[i], &x, &y, &g, delta * delta);
                    // Scale: the sum of the magnitudes of the terms.
                    let s: f64 = (0..301)
                        .map(|k| {
                            let (dx, dy) = (tx[i] - x[k], ty[i] - y[k]);
                            g[k].abs() * dx.hypot(dy) / (dx * dx + dy * dy + delta * delta)
                        })
                        .sum::<f64>()
                        * INV_TWO_PI;
                    assert!((a - u[i]).abs() <= 1e-14 * s, "{p:?} {i} {a} {}", u[i]);
                    assert!((b - v[i]).abs() <= 1e-14 * s, "{p:?} {i} {b} {}", v[i]);
                }
            }
        }
    }

    #[test]
    fn single_pair_is_within_1e15_of_plain_formula() {
        let (sx, sy, g) = cloud(4000, 11);
        let (tx, ty, _) = cloud(4000, 12);
        for p in paths() {
            for delta in [0.0, 0.05] {
                let mut worst: f64 = 0.0;
                for k in 0..4000 {
                    let (mut u, mut v) = ([0.0], [0.0]);
                    let s = (&sx[k..k + 1], &sy[k..k + 1], &g[k..k + 1]);
                    induced_velocity_with(
                        p,
                        &tx[k..k + 1],
                        &ty[k..k + 1],
                        s.0,
                        s.1,
                        s.2,
                        delta,
                        &mut u,
                        &mut v,
                    );
                    let (a, b) = velocity_at(tx[k], ty[k], s.0, s.1, s.2, delta * delta);
                    worst = worst
                        .max(((a - u[0]) / a).abs())
                        .max(((b - v[0]) / b).abs());
                }
                assert!(
                    worst <= 1e-15,
                    "{p:?} delta={delta}: worst relative {worst:e}"
                );
            }
        }
    }

    #[test]
    fn result_does_not_depend_on_lane_tile_or_threads() {
        let n = 3001;
        let (x, y, g) = cloud(n, 3);
        for p in paths() {
            let run_m = |threads: usize, m: usize| {
                let pool = rayon::ThreadPoolBuilder::new()
                    .num_threads(threads)
                    .build()
                    .unwrap();
                let (mut u, mut v) = (vec![0.0; m], vec![0.0; m]);
                pool.install(|| {
                    induced_velocity_with(p, &x[..m], &y[..m], &x, &y, &g, 0.01, &mut u, &mut v)
                });
                (u, v)
            };
            let run = |threads: usize| run_m(threads, n);
            // 300 targets take wide tiles on 1 thread and narrow ones on 3.
            let (a1, b1) = run_m(1, 300);
            let (a3, b3) = run_m(3, 300);
            for i in 0..300 {
                assert_eq!(a1[i].to_bits(), a3[i].to_bits(), "{p:?} {i}");
                assert_eq!(b1[i].to_bits(), b3[i].to_bits(), "{p:?} {i}");
            }
            let (u1, v1) = run(1);
            let (u2, v2) = run(2);
            let (u3, v3) = run(3);
            for i in 0..n {
                assert_eq!(u1[i].to_bits(), u2[i].to_bits());
                assert_eq!(v1[i].to_bits(), v2[i].to_bits());
                assert_eq!(u1[i].to_bits(), u3[i].to_bits());
                assert_eq!(v1[i].to_bits(), v3[i].to_bits());
            }
            // The same targets alone, or shifted by one lane, give the same bits.
            for i0 in [0usize, 1, 5, 2990] {
                let len = 11.min(n - i0);
                let (mut u, mut v) = (vec![0.0; len], vec![0.0; len]);
                let (a, b) = (i0, i0 + len);
                induced_velocity_with(p, &x[a..b], &y[a..b], &x, &y, &g, 0.01, &mut u, &mut v);
                for j in 0..len {
                    assert_eq!(u[j].to_bits(), u1[a + j].to_bits(), "{p:?} {}", a + j);
                    assert_eq!(v[j].to_bits(), v1[a + j].to_bits(), "{p:?} {}", a + j);
                }
            }
        }
    }

    /// The two-way self-sum on one path, on `threads` threads.
    fn self_mutual(
        path: NearPath,
        threads: usize,
        x: &[f64],
        y: &[f64],
        g: &[f64],
        delta: f64,
    ) -> (Vec<f64>, Vec<f64>) {
        let n = x.len();
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        let (mut u, mut v) = (vec![0.0; n], vec![0.0; n]);
        pool.install(|| self_induced_mutual(path, x, y, g, delta * delta, &mut u, &mut v));
        (u, v)
    }

    #[test]
    fn two_way_self_sum_matches_the_plain_formula() {
        for path in near_paths() {
            for (n, delta) in [(512, 0.01), (513, 0.0), (1000, 0.3), (2049, 0.01)] {
                let (mut x, mut y, g) = cloud(n, 7 + n as u64);
                // coincident points (0/0 with the singular kernel counts as nothing)
                x[n - 1] = x[3];
                y[n - 1] = y[3];
                let (u, v) = self_mutual(path, 2, &x, &y, &g, delta);
                let plain: Vec<(f64, f64)> = (0..n)
                    .map(|i| velocity_at(x[i], y[i], &x, &y, &g, delta * delta))
                    .collect();
                let scale = plain
                    .iter()
                    .map(|p| p.0.abs().max(p.1.abs()))
                    .fold(0.0, f64::max);
                for i in 0..n {
                    assert!(u[i].is_finite() && v[i].is_finite(), "{path:?} {n} {i}");
                    let e = (u[i] - plain[i].0).abs().max((v[i] - plain[i].1).abs());
                    assert!(
                        e <= 1e-13 * scale,
                        "{path:?} n={n} δ={delta} i={i}: {e:e} of {scale:e}"
                    );
                }
            }
        }
    }

    #[test]
    fn self_induction_takes_the_two_way_sum_from_mutual_min_to_mutual_max() {
        for n in [MUTUAL_MIN - 1, MUTUAL_MIN, MUTUAL_MAX, MUTUAL_MAX + 1] {
            let (x, y, g) = cloud(n, 5);
            let (mut u, mut v) = (vec![0.0; n], vec![0.0; n]);
            self_induced_velocity(&x, &y, &g, 0.01, &mut u, &mut v);
            let (mut u1, mut v1) = (vec![0.0; n], vec![0.0; n]);
            induced_velocity(&x, &y, &x, &y, &g, 0.01, &mut u1, &mut v1);
            let path = accumulate_path(reciprocal_safe(&x, &y, &x, &y, &g, 0.01), false);
            let two_way = (MUTUAL_MIN..=MUTUAL_MAX).contains(&n) && path.is_some();
            let (eu, ev) = match (two_way, path) {
                (true, Some(p)) => self_mutual(p, 2, &x, &y, &g, 0.01),
                _ => (u1.clone(), v1.clone()),
            };
            for i in 0..n {
                assert_eq!(u[i].to_bits(), eu[i].to_bits(), "n={n} {i}");
                assert_eq!(v[i].to_bits(), ev[i].to_bits(), "n={n} {i}");
            }
            if two_way {
                // another order of summation: the one-way sum differs, by round-off only
                assert!(u.iter().zip(&u1).any(|(a, b)| a != b), "n={n}");
            }
        }
    }

    #[test]
    fn two_way_self_sum_does_not_depend_on_threads() {
        let n = 2600; // blocks of 512 and a short last one
        let (x, y, g) = cloud(n, 11);
        for path in near_paths() {
            let (u1, v1) = self_mutual(path, 1, &x, &y, &g, 0.01);
            for threads in [2, 3] {
                let (u, v) = self_mutual(path, threads, &x, &y, &g, 0.01);
                for i in 0..n {
                    assert_eq!(u[i].to_bits(), u1[i].to_bits(), "{path:?} {threads} {i}");
                    assert_eq!(v[i].to_bits(), v1[i].to_bits(), "{path:?} {threads} {i}");
                }
            }
        }
    }

    #[test]
    fn reciprocal_path_guards_the_double_range() {
        // Inputs near the ends of the range take the exact-division path and still match the
        // plain formula exactly in the trivial cases.
        for (tx, sx) in [(1e-300, 0.0), (1e200, -1e200), (1.0, 1.0 + f64::EPSILON)] {
            for p in paths() {
                let (mut u, mut v) = ([0.0], [0.0]);
                induced_velocity_with(p, &[tx], &[0.0], &[sx], &[0.0], &[1.0], 0.0, &mut u, &mut v);
                let (a, b) = velocity_at(tx, 0.0, &[sx], &[0.0], &[1.0], 0.0);
                assert_eq!(u[0], a, "{p:?} {tx}");
                assert!(
                    (b == v[0]) || ((b - v[0]) / b).abs() <= 1e-15,
                    "{p:?} {tx}: {b} vs {}",
                    v[0]
                );
            }
        }
        assert!(!reciprocal_safe(
            &[1e-300],
            &[0.0],
            &[0.0],
            &[0.0],
            &[1.0],
            0.0
        ));
        assert!(!reciprocal_safe(
            &[1.0],
            &[0.0],
            &[0.0],
            &[0.0],
            &[1.0],
            1e-200
        ));
        assert!(reciprocal_safe(
            &[1.0],
            &[0.0],
            &[0.0],
            &[-3.0],
            &[1.0],
            1e-3
        ));
    }

    #[test]
    fn empty_sources_give_zero() {
        for p in paths() {
            let (mut u, mut v) = ([1.0, 2.0], [3.0, 4.0]);
            induced_velocity_with(
                p,
                &[0.0, 1.0],
                &[0.0, 1.0],
                &[],
                &[],
                &[],
                0.1,
                &mut u,
                &mut v,
            );
            assert_eq!((u, v), ([0.0, 0.0], [0.0, 0.0]));
        }
    }

    /// Plain raw sums at (x, y): Σ Γ Δy/(r² + δ²), −Σ Γ Δx/(r² + δ²) (0 where r² + δ² = 0).
    fn raw(x: f64, y: f64, sx: &[f64], sy: &[f64], g: &[f64], d2: f64) -> (f64, f64) {
        let (mut u, mut v) = (0.0, 0.0);
        for k in 0..sx.len() {
            let (dx, dy) = (x - sx[k], y - sy[k]);
            let r2 = dx * dx + dy * dy + d2;
            if r2 > 0.0 {
                u += g[k] * dy / r2;
                v -= g[k] * dx / r2;
            }
        }
        (u, v)
    }

    /// Every near-field path this CPU runs (whatever `AEROHARVEST_SIMD` says).
    fn near_paths() -> Vec<NearPath> {
        let mut out = Vec::new();
        if Simd::Avx512.available() {
            out.extend([
                NearPath(Near::Reciprocal),
                NearPath(Near::ReciprocalFast),
                NearPath(Near::Division),
            ]);
        }
        if Simd::Avx2.available() {
            out.push(NearPath(Near::Avx2Division));
        }
        out
    }

    #[test]
    fn mutual_tile_gives_both_directions_of_the_plain_sums() {
        for path in near_paths() {
            mutual_tile_check(path);
        }
    }

    #[test]
    fn accumulate_tile_continues_the_plain_sums() {
        let (ax, ay, _) = cloud(ACC_TILE, 15);
        let (mut bx, mut by, bg) = cloud(29, 16);
        (bx[4], by[4]) = (ax[9], ay[9]);
        for path in near_paths() {
            for &d2 in &[0.0, 0.05] {
                for m in [1, 5, 8, 13, ACC_TILE] {
                    let (mut u, mut v) = (vec![0.5; m], vec![-0.25; m]);
                    accumulate_tile(path, &ax[..m], &ay[..m], &bx, &by, &bg, d2, &mut u, &mut v);
                    let scale = 1.0 + 1.0 / d2.max(1e-3);
                    for i in 0..m {
                        let (a, b) = raw(ax[i], ay[i], &bx, &by, &bg, d2);
                        assert!(
                            (u[i] - 0.5 - a).abs() <= 1e-13 * scale,
                            "{path:?} {d2} {m} {i}"
                        );
                        assert!(
                            (v[i] + 0.25 - b).abs() <= 1e-13 * scale,
                            "{path:?} {d2} {m} {i}"
                        );
                    }
                }
            }
        }
    }

    fn mutual_tile_check(path: NearPath) {
        // Each term to 1 ulp, or to 2⁻⁴² on the fast path.
        let rel = if path == NearPath(Near::ReciprocalFast) {
            4e-12
        } else {
            1e-13
        };
        let (ax, ay, ag) = cloud(ACC_TILE, 5);
        let (mut bx, mut by, bg) = cloud(37, 6);
        // A source on a target: the singular kernel must give it (and it) nothing.
        (bx[3], by[3]) = (ax[2], ay[2]);
        for &d2 in &[0.0, 0.05] {
            for m in [1, 7, 8, 9, 31, ACC_TILE] {
                let (tx, ty, tg) = (&ax[..m], &ay[..m], &ag[..m]);
                let (mut u, mut v) = (vec![0.5; m], vec![-0.25; m]);
                let n = bx.len();
                let (mut lu, mut lv) = (vec![0.0; LANES * n], vec![0.0; LANES * n]);
                mutual_tile(
                    path, tx, ty, tg, &bx, &by, &bg, d2, &mut u, &mut v, &mut lu, &mut lv,
                );
                let (mut us, mut vs) = (vec![1.0; n], vec![2.0; n]);
                add_lanes(&lu, &mut us);
                add_lanes(&lv, &mut vs);
                let scale = 1.0 + 1.0 / d2.max(1e-3);
                for i in 0..m {
                    let (a, b) = raw(tx[i], ty[i], &bx, &by, &bg, d2);
                    assert!(
                        (u[i] - 0.5 - a).abs() <= rel * scale,
                        "{path:?} {d2} {m} {i}"
                    );
                    assert!(
                        (v[i] + 0.25 - b).abs() <= rel * scale,
                        "{path:?} {d2} {m} {i}"
                    );
                }
                for k in 0..n {
                    let (a, b) = raw(bx[k], by[k], tx, ty, tg, d2);
                    assert!(
                        (us[k] - 1.0 - a).abs() <= rel * scale,
                        "{path:?} {d2} {m} {k}"
                    );
                    assert!(
                        (vs[k] - 2.0 - b).abs() <= rel * scale,
                        "{path:?} {d2} {m} {k}"
                    );
                }
            }
        }
    }
}
