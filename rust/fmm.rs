//! Fast multipole method for the 2D point-vortex velocity, on complex variables.
//!
//! The field is `u − i v = i/(2π) Σ_k Γ_k / (z − z_k)` (clockwise-positive Γ, MODEL.md), so only the
//! analytic sum `f(z) = Σ Γ_k / (z − z_k)` is expanded: multipole moments `α_m = Σ Γ_k ((z_k − c)/r)^m`
//! and local coefficients `β_l` of `f = Σ β_l ((z − c)/r)^l`, both scaled by the cell radius r so that
//! every coefficient stays O(Σ|Γ|) whatever the units (no overflow on a 100 m wake or at 1e100 m).
//!
//! * Tree: adaptive, over tight bounding boxes. A cell is split in x and y (4 children) unless it is
//!   more than twice as long one way, when it is split across its long side only (2 children). So the
//!   cells of a long thin wake sheet stay squarish. Splitting stops at `leaf_size` points, at a zero
//!   extent (coincident points) or when a split would not separate the points.
//! * Interactions: a dual-tree traversal. A target/source cell pair is *far* when
//!   `r_t + r_s ≤ θ |c_t − c_s|`; far pairs use M2L (or M2P for a small target leaf). Near leaf pairs,
//!   and far pairs too close for the core correction (below), are summed directly with the same
//!   regularised kernel as [`crate::kernel`].
//! * Regularisation: for a source at distance r the Krasny kernel differs from the singular one by
//!   the relative amount δ²/(r² + δ²) ≤ δ²/r_min², r_min = |c_t − c_s| − r_t − r_s. A far pair
//!   with δ² ≤ [`DELTA_SAFETY`](crate::fmm::DELTA_SAFETY)·tol·r_min² uses the singular expansions
//!   alone. Otherwise it also takes the far-field expansion of the core itself (fmm/regular.rs: the
//!   series Σ_m (−δ²)^m w^−(m+1) w̄^−m, with moments in ζ and ζ̄), its terms and orders chosen per
//!   pair from a worst-case bound so that it adds at most DELTA_SAFETY·tol; a pair for which that
//!   costs more than the direct sum (or cannot converge, δ ≳ r_min) is split or summed directly.
//! * Order: the truncation error of a far pair with (r_t + r_s)/|c_t − c_s| = t ≤ θ is at most
//!   t^p/(1 − t) relative to Σ|Γ_s|/|c_t − c_s| in the worst case, and each pair takes the smallest
//!   order with `t^p ≤ tol`, at most that of the worst case t = θ
//!   (see [`order_for_tol`](crate::fmm::order_for_tol)).
//! * Near field: the direct sums run on the AVX-512 or AVX2 tiles of kernel.rs where the CPU has
//!   them (else a blocked loop), one source cell after another into the same per-target sums; the
//!   AVX-512 two-way tiles refine their reciprocals to 2⁻⁴² where that is ≤ 0.01·tol
//!   (`NEAR_FAST_SHARE`); the AVX2 tiles divide.
//!   The near field runs beside the far field (`rayon::join`).
//!
//! Determinism: the traversal is serial, every target's sums run in a fixed order, and rayon only
//! splits the work over cells (upward pass by level, downward pass by level, then target leaves), so
//! results are bit-identical for any number of threads.
//!
//! ```
//! use aeroharvest::fmm::self_induced_velocity_fmm;
//! use aeroharvest::kernel::self_induced_velocity;
//! let n = 4000;
//! let x: Vec<f64> = (0..n).map(|i| 1e-2 * i as f64).collect();
//! let y: Vec<f64> = (0..n).map(|i| 0.1 * (0.05 * i as f64).sin()).collect();
//! let g: Vec<f64> = (0..n).map(|i| (0.01 * i as f64).cos()).collect();
//! let (mut u, mut v) = (vec![0.0; n], vec![0.0; n]);
//! let (mut ud, mut vd) = (vec![0.0; n], vec![0.0; n]);
//! self_induced_velocity_fmm(&x, &y, &g, 0.0, 1e-10, &mut u, &mut v);
//! self_induced_velocity(&x, &y, &g, 0.0, &mut ud, &mut vd);
//! let scale = ud.iter().chain(&vd).fold(0.0f64, |a, b| a.max(b.abs()));
//! let err = (0..n).fold(0.0f64, |a, i| a.max((u[i] - ud[i]).abs()).max((v[i] - vd[i]).abs()));
//! assert!(err <= 1e-10 * scale);
//! ```

use crate::kernel::{self, INV_TWO_PI};
use rayon::prelude::*;
use std::ops::{Add, AddAssign, Mul, Neg, Sub};

/// Define a function whose body is compiled for AVX-512 and for AVX2 as well as for the baseline,
/// the version picked at run time by [`kernel::active`]. Rust never contracts a·b + c nor reorders
/// a sum, and an explicit `mul_add` rounds once on every path (an FMA instruction, or libm's fma on
/// the baseline), so every version gives the same bits (tests/test_fmm.py checks the scalar and
/// AVX2 paths).
macro_rules! wide {
    ($(#[$attr:meta])* $vis:vis fn $name:ident($($a:ident: $t:ty),* $(,)?) $body:block) => {
        $(#[$attr])*
        #[allow(clippy::too_many_arguments)]
        $vis fn $name($($a: $t),*) {
            #[inline(always)]
            #[allow(clippy::too_many_arguments)]
            fn imp($($a: $t),*) $body
            #[cfg(target_arch = "x86_64")]
            {
                #[target_feature(enable = "avx512f")]
                #[allow(clippy::too_many_arguments)]
                fn v512($($a: $t),*) {
                    imp($($a),*)
                }
                #[target_feature(enable = "avx2,fma")]
                #[allow(clippy::too_many_arguments)]
                fn v256($($a: $t),*) {
                    imp($($a),*)
                }
                match crate::kernel::active() {
                    // SAFETY: `active` only names a path this CPU has.
                    crate::kernel::Simd::Avx512 | crate::kernel::Simd::Avx512Div => {
                        return unsafe { v512($($a),*) };
                    }
                    crate::kernel::Simd::Avx2 => return unsafe { v256($($a),*) },
                    crate::kernel::Simd::Scalar => {}
                }
            }
            imp($($a),*)
        }
    };
}

/// Below this many sources, `method="auto"` uses the direct sum (measured with scripts/bench_fmm.py
/// on the wake-like cloud at tol 1e-10, δ = 0, against the SIMD direct sum; see BENCHMARKS.md).
pub const AUTO_CROSSOVER: usize = 2000;

/// As [`AUTO_CROSSOVER`], when the Krasny core matters across the cloud (the far field needs the
/// core correction); measured on simulator wakes, δ = spacing (scripts/bench_fmm_core.py and
/// `fmm_probe`, BENCHMARKS.md): equal at 3,000, the FMM 1.3× faster at 4,000.
pub const AUTO_CROSSOVER_CORE: usize = 3000;

/// Default number of points per leaf (measured on simulator wakes and the wake-like cloud,
/// BENCHMARKS.md).
pub const DEFAULT_LEAF_SIZE: usize = 128;

/// Default number of points per leaf with a Krasny core: larger, because the core correction makes
/// far pairs of small cells dear while the direct sum runs at full SIMD speed (and each pair once).
/// Scanned on the simulator's two-harvester wakes (N = 12,000 and 27,400, `fmm_probe`): 384 was
/// best or within noise of it at both; 256 was 3–10 % slower.
pub const DEFAULT_LEAF_SIZE_CORE: usize = 384;

/// Default separation ratio θ: a pair is far when r_t + r_s ≤ θ |c_t − c_s|.
pub const DEFAULT_THETA: f64 = 0.5;

/// Far pairs need δ² ≤ DELTA_SAFETY · tol · r_min² to use the singular kernel alone; otherwise the
/// Krasny-core correction of fmm/regular.rs is added, with an error budget of DELTA_SAFETY · tol.
pub const DELTA_SAFETY: f64 = 0.1;

/// A far pair takes the core correction (cost ≈ Σ_m Q_m³/3 multiply–adds, `regular::cost`)
/// instead of being split or summed directly (cost n_t·n_s) when CORR_COST·cost ≤ n_t·n_s.
pub const CORR_COST: f64 = 1.0;

/// The near field's two-way sums may use reciprocals accurate to kernel::NEAR_FAST_ERROR (2⁻⁴²)
/// when that is at most this fraction of tol: each term's error is then ≤ 0.01·tol of its size.
const NEAR_FAST_SHARE: f64 = 0.01;

/// Each truncation of a core-correction local expansion may drop terms worth this fraction of the
/// correction's error budget (a cell's expansion is truncated once per level on its way down).
const CORR_TRUNCATION: f64 = 0.01;

/// The order p satisfies θ^(P_RATE·p) ≤ P_SAFETY · tol: the worst-case truncation bound of a far
/// pair (θ^p relative to Σ|Γ_s|/|c_t − c_s|). Measured errors at this order are 10–1000× below tol
/// (BENCHMARKS.md); a faster assumed rate (P_RATE = 1.5) failed by 0.86·tol on one wake cloud.
pub const P_SAFETY: f64 = 1.0;

/// Assumed convergence rate exponent (see [`P_SAFETY`]).
pub const P_RATE: f64 = 1.0;

/// Smallest and largest expansion order.
pub const P_MIN: usize = 2;
pub const P_MAX: usize = 64;

/// Tolerances outside this range are clamped (the bindings reject them first).
pub const TOL_MIN: f64 = 1e-15;
pub const TOL_MAX: f64 = 1e-2;

/// Deepest level of the tree: only reached by clouds with points a few ulps apart.
const MAX_DEPTH: usize = 96;

/// A small target leaf evaluates far cells directly from their moments (M2P) when
/// its size times this factor is at most p: cheaper than M2L (p²) followed by L2P (size·p).
const M2P_FACTOR: usize = 2;

// ---------------------------------------------------------------------------------------------
// Complex arithmetic (just what the expansions need).

#[derive(Clone, Copy, Debug, Default, PartialEq)]
struct C64 {
    re: f64,
    im: f64,
}

const ZERO: C64 = C64 { re: 0.0, im: 0.0 };
const ONE: C64 = C64 { re: 1.0, im: 0.0 };

impl C64 {
    #[inline]
    fn new(re: f64, im: f64) -> C64 {
        C64 { re, im }
    }
    #[inline]
    fn scale(self, s: f64) -> C64 {
        C64::new(self.re * s, self.im * s)
    }
    /// 1/z, scaled first so that |z| near the overflow limit still gives a finite result.
    #[inline]
    fn recip(self) -> C64 {
        let s = self.re.abs().max(self.im.abs());
        if s.partial_cmp(&0.0) != Some(std::cmp::Ordering::Greater) || !s.is_finite() {
            return ZERO;
        }
        let (a, b) = (self.re / s, self.im / s);
        let d = (a * a + b * b) * s;
        C64::new(a / d, -b / d)
    }
}

impl Add for C64 {
    type Output = C64;
    #[inline]
    fn add(self, o: C64) -> C64 {
        C64::new(self.re + o.re, self.im + o.im)
    }
}
impl AddAssign for C64 {
    #[inline]
    fn add_assign(&mut self, o: C64) {
        self.re += o.re;
        self.im += o.im;
    }
}
impl Sub for C64 {
    type Output = C64;
    #[inline]
    fn sub(self, o: C64) -> C64 {
        C64::new(self.re - o.re, self.im - o.im)
    }
}
impl Neg for C64 {
    type Output = C64;
    #[inline]
    fn neg(self) -> C64 {
        C64::new(-self.re, -self.im)
    }
}
impl Mul for C64 {
    type Output = C64;
    #[inline]
    fn mul(self, o: C64) -> C64 {
        C64::new(
            self.re * o.re - self.im * o.im,
            self.re * o.im + self.im * o.re,
        )
    }
}

/// a / r for a length r ≥ 0, and 0 when r = 0 (all points of the cell sit at its centre).
#[inline]
fn over(a: C64, r: f64) -> C64 {
    if r > 0.0 {
        a.scale(1.0 / r)
    } else {
        ZERO
    }
}

#[inline]
fn ratio(a: f64, r: f64) -> f64 {
    if r > 0.0 {
        a / r
    } else {
        0.0
    }
}

// ---------------------------------------------------------------------------------------------
// Parameters.

/// Expansion order p for a relative tolerance `tol`: the smallest p with θ^(P_RATE·p) ≤ P_SAFETY·tol.
pub fn order_for_tol(tol: f64, theta: f64) -> usize {
    let tol = clamp_tol(tol);
    let theta = if theta > 0.0 && theta < 1.0 {
        theta
    } else {
        DEFAULT_THETA
    };
    let p = ((P_SAFETY * tol).ln() / (P_RATE * theta.ln())).ceil();
    (p.max(P_MIN as f64) as usize).min(P_MAX)
}

fn clamp_tol(tol: f64) -> f64 {
    if (TOL_MIN..=TOL_MAX).contains(&tol) {
        tol
    } else if tol > TOL_MAX {
        TOL_MAX
    } else {
        TOL_MIN // also NaN: the safe side
    }
}

/// Tuning knobs of the FMM; [`FmmParams::default`] is what the public functions use.
#[derive(Clone, Copy, Debug)]
pub struct FmmParams {
    /// Most points in a leaf (≥ 1).
    pub leaf_size: usize,
    /// Separation ratio θ in (0, 1).
    pub theta: f64,
    /// Fixed expansion order instead of the one from `tol` (for convergence studies).
    pub order: Option<usize>,
}

impl Default for FmmParams {
    fn default() -> Self {
        FmmParams {
            leaf_size: DEFAULT_LEAF_SIZE,
            theta: DEFAULT_THETA,
            order: None,
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Tree.

#[derive(Clone, Copy, Debug)]
struct Cell {
    /// Range of the cell's points in the tree's permuted arrays.
    begin: usize,
    end: usize,
    /// Expansion centre (the centre of the tight bounding box) and the largest distance of a point from it.
    cx: f64,
    cy: f64,
    radius: f64,
    parent: usize,
    first_child: usize,
    n_child: usize,
}

impl Cell {
    #[inline]
    fn is_leaf(&self) -> bool {
        self.n_child == 0
    }
    #[inline]
    fn count(&self) -> usize {
        self.end - self.begin
    }
    #[inline]
    fn children(&self) -> std::ops::Range<usize> {
        self.first_child..self.first_child + self.n_child
    }
}

const NO_PARENT: usize = usize::MAX;

/// Quadtree over a point set, cells in breadth-first order, so each level is a contiguous range.
struct Tree {
    x: Vec<f64>,
    y: Vec<f64>,
    /// perm[j] = index in the caller's arrays of the tree's point j.
    perm: Vec<usize>,
    cells: Vec<Cell>,
    levels: Vec<(usize, usize)>,
    leaves: Vec<usize>,
}

fn make_cell(x: &[f64], y: &[f64], begin: usize, end: usize, parent: usize) -> (Cell, [f64; 4]) {
    let (mut x0, mut x1, mut y0, mut y1) = (
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
    );
    for j in begin..end {
        x0 = x0.min(x[j]);
        x1 = x1.max(x[j]);
        y0 = y0.min(y[j]);
        y1 = y1.max(y[j]);
    }
    cell_in_box(x, y, begin, end, parent, [x0, x1, y0, y1])
}

/// The cell of points begin..end with bounding box `bbox` = [x0, x1, y0, y1].
fn cell_in_box(
    x: &[f64],
    y: &[f64],
    begin: usize,
    end: usize,
    parent: usize,
    bbox: [f64; 4],
) -> (Cell, [f64; 4]) {
    let [x0, x1, y0, y1] = bbox;
    // Halves first: no overflow for coordinates near f64::MAX.
    let cx = 0.5 * x0 + 0.5 * x1;
    let cy = 0.5 * y0 + 0.5 * y1;
    // The largest squared distance, in 8 lanes (one running max chained through every point kept
    // the loop serial; max is exact, so the lanes give the same value).
    let mut lanes = [0.0f64; 8];
    let (xs, ys) = (&x[begin..end], &y[begin..end]);
    let (xc, yc) = (xs.chunks_exact(8), ys.chunks_exact(8));
    let (xr, yr) = (xc.remainder(), yc.remainder());
    for (a, b) in xc.zip(yc) {
        for i in 0..8 {
            let (dx, dy) = (a[i] - cx, b[i] - cy);
            let d = dx * dx + dy * dy;
            lanes[i] = if d > lanes[i] { d } else { lanes[i] };
        }
    }
    for (i, (&a, &b)) in xr.iter().zip(yr).enumerate() {
        let (dx, dy) = (a - cx, b - cy);
        let d = dx * dx + dy * dy;
        lanes[i] = if d > lanes[i] { d } else { lanes[i] };
    }
    let r2 = lanes.iter().fold(0.0f64, |m, &l| if l > m { l } else { m });
    let cell = Cell {
        begin,
        end,
        cx,
        cy,
        radius: r2.sqrt(),
        parent,
        first_child: 0,
        n_child: 0,
    };
    (cell, bbox)
}

/// A new cell and its bounding box [x0, x1, y0, y1].
type Child = (Cell, [f64; 4]);

/// Partition one cell's points (its own slices) into up to 4 children, stably; no children if the
/// cell cannot be split (coincident points, or points too close for the midpoint to separate them).
fn split_cell(
    (x, y, perm): (&mut [f64], &mut [f64], &mut [usize]),
    (sx, sy, sp): (&mut [f64], &mut [f64], &mut [usize]),
    cell: &Cell,
    bbox: [f64; 4],
    index: usize,
) -> Vec<Child> {
    let [x0, x1, y0, y1] = bbox;
    let (w, h) = (x1 - x0, y1 - y0);
    // Split across a side only if it is at least half the other (squarish children).
    let split_x = w > 0.0 && 2.0 * w >= h;
    let split_y = h > 0.0 && 2.0 * h >= w;
    if !split_x && !split_y {
        return Vec::new();
    }
    let (mx, my) = (0.5 * x0 + 0.5 * x1, 0.5 * y0 + 0.5 * y1);
    let n = x.len();
    // Whether point j lies on the upper side of each split; its quadrant is bx + 2 by.
    let sides = |j: usize| {
        (
            (split_x && x[j] >= mx) as usize,
            (split_y && y[j] >= my) as usize,
        )
    };
    // Counts from three sums of flags (vectorises; incrementing counts[q] per point serialised on
    // the stores).
    let (mut nx, mut ny, mut nxy) = (0usize, 0usize, 0usize);
    for j in 0..n {
        let (bx, by) = sides(j);
        nx += bx;
        ny += by;
        nxy += bx & by;
    }
    let counts = [n - nx - ny + nxy, nx - nxy, ny - nxy, nxy];
    if counts.iter().filter(|&&k| k > 0).count() < 2 {
        return Vec::new();
    }
    let mut start = [0usize; 4];
    let mut acc = 0;
    for q in 0..4 {
        start[q] = acc;
        acc += counts[q];
    }
    // Scatter by quadrant into the scratch slices (sx, sy, sp), taking each child's bounding box on
    // the way (min and max are exact, so this is the box a separate pass would find).
    let mut bb = [[
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
    ]; 4];
    let mut next = start;
    for j in 0..n {
        let (bx, by) = sides(j);
        let q = bx + 2 * by;
        let k = next[q];
        next[q] += 1;
        let (a, b) = (x[j], y[j]);
        sx[k] = a;
        sy[k] = b;
        sp[k] = perm[j];
        // Plain comparisons, not f64::min/max (whose NaN handling tripled the work here); a NaN is
        // ignored either way.
        let c = &mut bb[q];
        if a < c[0] {
            c[0] = a;
        }
        if a > c[1] {
            c[1] = a;
        }
        if b < c[2] {
            c[2] = b;
        }
        if b > c[3] {
            c[3] = b;
        }
    }
    x.copy_from_slice(sx);
    y.copy_from_slice(sy);
    perm.copy_from_slice(sp);
    (0..4)
        .filter(|&q| counts[q] > 0)
        .map(|q| {
            let (mut ch, bb) = cell_in_box(x, y, start[q], start[q] + counts[q], index, bb[q]);
            ch.begin += cell.begin;
            ch.end += cell.begin;
            (ch, bb)
        })
        .collect()
}

/// The `len` items after the first `skip` of `rest`, leaving `rest` as what follows them.
fn take_range<'a, T>(rest: &mut &'a mut [T], skip: usize, len: usize) -> &'a mut [T] {
    let (_, r) = std::mem::take(rest).split_at_mut(skip);
    let (mine, r) = r.split_at_mut(len);
    *rest = r;
    mine
}

impl Tree {
    fn build(xs: &[f64], ys: &[f64], leaf_size: usize) -> Tree {
        let n = xs.len();
        let leaf_size = leaf_size.max(1);
        let mut x = xs.to_vec();
        let mut y = ys.to_vec();
        let mut perm: Vec<usize> = (0..n).collect();
        let mut cells = Vec::new();
        let mut boxes = Vec::new();
        let mut levels = Vec::new();
        if n == 0 {
            return Tree {
                x,
                y,
                perm,
                cells,
                levels,
                leaves: Vec::new(),
            };
        }
        // Scratch for the splits' scatter, one slice per cell like the points (no allocation, and
        // no page faults, per split).
        let (mut sx, mut sy, mut sp) = (vec![0.0; n], vec![0.0; n], vec![0usize; n]);
        let (root, bb) = make_cell(&x, &y, 0, n, NO_PARENT);
        cells.push(root);
        boxes.push(bb);
        let mut lo = 0;
        for depth in 0..=MAX_DEPTH {
            let hi = cells.len();
            levels.push((lo, hi));
            if depth == MAX_DEPTH {
                break;
            }
            // The level's cells own disjoint, increasing point ranges: hand each its own slices.
            let mut tasks = Vec::new();
            let (mut xr, mut yr, mut pr): (&mut [f64], &mut [f64], &mut [usize]) =
                (&mut x, &mut y, &mut perm);
            let (mut sxr, mut syr, mut spr): (&mut [f64], &mut [f64], &mut [usize]) =
                (&mut sx, &mut sy, &mut sp);
            let mut pos = 0;
            for (c, cell) in cells.iter().enumerate().take(hi).skip(lo) {
                if cell.count() <= leaf_size {
                    continue;
                }
                let (skip, len) = (cell.begin - pos, cell.count());
                let points = (
                    take_range(&mut xr, skip, len),
                    take_range(&mut yr, skip, len),
                    take_range(&mut pr, skip, len),
                );
                let scratch = (
                    take_range(&mut sxr, skip, len),
                    take_range(&mut syr, skip, len),
                    take_range(&mut spr, skip, len),
                );
                pos = cell.end;
                tasks.push((c, points, scratch));
            }
            let cells_ref = &cells;
            let boxes_ref = &boxes;
            let split: Vec<(usize, Vec<Child>)> = tasks
                .into_par_iter()
                .map(|(c, points, scratch)| {
                    (
                        c,
                        split_cell(points, scratch, &cells_ref[c], boxes_ref[c], c),
                    )
                })
                .collect();
            for (c, children) in split {
                if children.is_empty() {
                    continue;
                }
                cells[c].first_child = cells.len();
                cells[c].n_child = children.len();
                for (ch, bb) in children {
                    cells.push(ch);
                    boxes.push(bb);
                }
            }
            if cells.len() == hi {
                break;
            }
            lo = hi;
        }
        let leaves = (0..cells.len()).filter(|&c| cells[c].is_leaf()).collect();
        Tree {
            x,
            y,
            perm,
            cells,
            levels,
            leaves,
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Source tree: the tree plus the multipole moments.

/// Quadtree + multipole moments of a source set, built once and evaluated many times.
pub struct SourceTree {
    tree: Tree,
    gamma: Vec<f64>,
    delta2: f64,
    tol: f64,
    theta: f64,
    leaf_size: usize,
    p: usize,
    /// The order was given ([`FmmParams::order`]): every pair uses it.
    fixed_order: bool,
    /// Moments α_m of cell c at moments[c*p + m].
    moments: Vec<C64>,
    /// binom[n*p + k] = C(n, k) for n, k < p, and its transpose binom_t[k*p + n].
    binom: Vec<f64>,
    binom_t: Vec<f64>,
    /// m2l[l*p + m] = C(l + m, m).
    m2l: Vec<f64>,
    /// Σ|Γ| of each cell.
    gabs: Vec<f64>,
    /// The sources' part of the near field's reciprocal-path range check, done once
    /// (kernel::sources_in_range).
    sources_in_range: bool,
}

/// A unit of near-field work (cells are leaf indices of the target tree and the source tree).
#[derive(Clone, Copy)]
enum NearTask {
    /// Target leaf t on source leaf s, one direction.
    One(usize, usize),
    /// Leaves t and s of a self-evaluation on each other, both directions.
    Mutual(usize, usize),
    /// A leaf of a self-evaluation on itself, each pair of points once.
    Within(usize),
}

/// The near field's partial raw sums: `entry[t][k]` = (buffer, start) of the (u, v) sums that
/// serve entry k of leaf t's near list. The tasks a leaf makes share one buffer (tens of kB: a heap
/// block that is reused, where one buffer for all would be mapped and unmapped by the OS on every
/// call at large N).
struct NearSums {
    entry: Vec<Vec<(u32, usize)>>,
    bufs: Vec<Vec<f64>>,
}

impl NearSums {
    /// The raw near-field sums (u, v) at the `n` points of leaf `t`: its entries' partial sums,
    /// added in list order.
    fn sums(&self, t: usize, n: usize) -> (Vec<f64>, Vec<f64>) {
        let (mut un, mut vn) = (vec![0.0; n], vec![0.0; n]);
        for &(buf, start) in &self.entry[t] {
            let (pu, pv) = self.bufs[buf as usize][start..start + 2 * n].split_at(n);
            for i in 0..n {
                un[i] += pu[i];
                vn[i] += pv[i];
            }
        }
        (un, vn)
    }
}

/// Interaction lists per target cell, in traversal order.
struct Lists {
    /// Far pairs by M2L and by M2P: (source cell, expansion order for the pair).
    m2l: Vec<Vec<(u32, u8)>>,
    m2p: Vec<Vec<(u32, u8)>>,
    near: Vec<Vec<u32>>,
    /// Far pairs that also take the Krasny-core correction: (source cell, orders of its terms).
    corr: Vec<Vec<(u32, regular::Orders)>>,
}

/// Core-correction local expansions of the target cells (None where a cell has none), and the
/// total degree each keeps.
struct CorrLocals {
    loc: Vec<Option<Box<regular::Poly>>>,
    degree: Vec<usize>,
}

impl SourceTree {
    /// Build the tree and moments of point vortices (sx, sy) of circulation `gamma` (clockwise
    /// positive, m²/s), Krasny core `delta` (m), for relative tolerance `tol` (1e-13 … 1e-6 intended;
    /// clamped to [1e-15, 1e-2]); leaves of [`DEFAULT_LEAF_SIZE`], or [`DEFAULT_LEAF_SIZE_CORE`]
    /// with a core. Panics only on mismatched lengths.
    pub fn new(sx: &[f64], sy: &[f64], gamma: &[f64], delta: f64, tol: f64) -> SourceTree {
        let mut params = FmmParams::default();
        if delta != 0.0 {
            params.leaf_size = DEFAULT_LEAF_SIZE_CORE;
        }
        SourceTree::with_params(sx, sy, gamma, delta, tol, params)
    }

    /// As [`SourceTree::new`], with explicit leaf size, θ and (optionally) order.
    pub fn with_params(
        sx: &[f64],
        sy: &[f64],
        gamma: &[f64],
        delta: f64,
        tol: f64,
        params: FmmParams,
    ) -> SourceTree {
        assert!(sy.len() == sx.len() && gamma.len() == sx.len());
        let theta = if params.theta > 0.0 && params.theta < 1.0 {
            params.theta
        } else {
            DEFAULT_THETA
        };
        let tol = clamp_tol(tol);
        let p = match params.order {
            Some(p) => p.clamp(1, P_MAX),
            None => order_for_tol(tol, theta),
        };
        let leaf_size = params.leaf_size.max(1);
        let tree = Tree::build(sx, sy, leaf_size);
        let gamma: Vec<f64> = tree.perm.iter().map(|&k| gamma[k]).collect();
        let mut binom = vec![0.0; p * p];
        for n in 0..p {
            binom[n * p] = 1.0;
            for k in 1..=n {
                binom[n * p + k] =
                    binom[(n - 1) * p + k - 1] + if k < n { binom[(n - 1) * p + k] } else { 0.0 };
            }
        }
        let mut binom_t = vec![0.0; p * p];
        for n in 0..p {
            for k in 0..p {
                binom_t[k * p + n] = binom[n * p + k];
            }
        }
        // C(l+m, m) up to l + m = 2p − 2, from a Pascal row recurrence.
        let mut m2l = vec![0.0; p * p];
        for l in 0..p {
            for m in 0..p {
                m2l[l * p + m] = if l == 0 || m == 0 {
                    1.0
                } else {
                    m2l[(l - 1) * p + m] + m2l[l * p + m - 1]
                };
            }
        }
        let mut st = SourceTree {
            tree,
            gamma,
            delta2: delta * delta,
            tol,
            theta,
            leaf_size,
            p,
            fixed_order: params.order.is_some(),
            moments: Vec::new(),
            binom,
            binom_t,
            m2l,
            gabs: Vec::new(),
            sources_in_range: false,
        };
        st.sources_in_range = kernel::sources_in_range(&st.tree.x, &st.tree.y, &st.gamma);
        st.upward();
        st
    }

    /// Expansion order in use.
    pub fn order(&self) -> usize {
        self.p
    }

    /// Number of sources.
    pub fn len(&self) -> usize {
        self.gamma.len()
    }

    /// True if there are no sources.
    pub fn is_empty(&self) -> bool {
        self.gamma.is_empty()
    }

    /// Number of tree cells (diagnostics).
    pub fn cell_count(&self) -> usize {
        self.tree.cells.len()
    }

    /// Work counts of self-evaluation: (cells, M2L pairs, M2P pairs, direct pair interactions).
    #[doc(hidden)]
    pub fn self_work(&self) -> (usize, usize, usize, usize) {
        let tt = &self.tree;
        let lists = self.lists(tt, self.delta2);
        let m2l = lists.m2l.iter().map(Vec::len).sum();
        let m2p = lists.m2p.iter().map(Vec::len).sum();
        let direct = (0..tt.cells.len())
            .map(|t| {
                let nt = tt.cells[t].count();
                lists.near[t]
                    .iter()
                    .map(|&s| nt * self.tree.cells[s as usize].count())
                    .sum::<usize>()
            })
            .sum();
        (tt.cells.len(), m2l, m2p, direct)
    }

    /// The direct pair interactions of a self-evaluation that lie in leaf pairs the θ criterion
    /// separates (they are direct because the core correction could not meet the tolerance within
    /// Q_MAX, or cost more than the direct sum), as a count out of [`Self::self_work`]'s total.
    #[doc(hidden)]
    pub fn direct_in_separated_pairs(&self) -> usize {
        let tt = &self.tree;
        let lists = self.lists(tt, self.delta2);
        let mut n = 0;
        for (t, near) in lists.near.iter().enumerate() {
            let tc = &tt.cells[t];
            for &s in near {
                let sc = &tt.cells[s as usize];
                // As the traversal's test.
                let (dx, dy) = (tc.cx - sc.cx, tc.cy - sc.cy);
                let dist = (dx * dx + dy * dy).sqrt();
                if dist.is_finite() && dist > 0.0 && tc.radius + sc.radius <= self.theta * dist {
                    n += tc.count() * sc.count();
                }
            }
        }
        n
    }

    /// P2M at the leaves and M2M upwards, level by level from the deepest.
    fn upward(&mut self) {
        let p = self.p;
        let nc = self.tree.cells.len();
        let mut moments = vec![ZERO; nc * p];
        let tree = &self.tree;
        let gamma = &self.gamma;
        let binom_t = &self.binom_t;
        for &(lo, hi) in tree.levels.iter().rev() {
            let (head, children) = moments.split_at_mut(hi * p);
            let children: &[C64] = children;
            head[lo * p..]
                .par_chunks_mut(p)
                .enumerate()
                .for_each(|(k, out)| {
                    let c = lo + k;
                    let cell = &tree.cells[c];
                    if cell.is_leaf() {
                        p2m(tree, gamma, cell, out);
                    } else {
                        for ch in cell.children() {
                            let cc = &tree.cells[ch];
                            let a = &children[(ch - hi) * p..(ch - hi + 1) * p];
                            m2m(a, cc, cell, binom_t, out);
                        }
                    }
                });
        }
        self.moments = moments;
        // Σ|Γ| per cell, children before parents.
        let mut gabs = vec![0.0; nc];
        for c in (0..nc).rev() {
            let cell = &tree.cells[c];
            gabs[c] = if cell.is_leaf() {
                gamma[cell.begin..cell.end].iter().map(|g| g.abs()).sum()
            } else {
                cell.children().map(|ch| gabs[ch]).sum()
            };
        }
        self.gabs = gabs;
    }

    /// Velocities at arbitrary targets (targets may differ from sources). Writes `u`, `v` (m/s).
    /// Panics only on mismatched lengths.
    pub fn eval(&self, tx: &[f64], ty: &[f64], u: &mut [f64], v: &mut [f64]) {
        self.eval_targets(tx, ty, self.delta2, u, v);
    }

    /// As [`SourceTree::eval`], with Krasny core `delta` (m) instead of the one the tree was built
    /// with: the moments do not depend on δ, so one tree serves several cores (the simulator's
    /// singular plate points and regularised wake points).
    pub fn eval_core(&self, delta: f64, tx: &[f64], ty: &[f64], u: &mut [f64], v: &mut [f64]) {
        self.eval_targets(tx, ty, delta * delta, u, v);
    }

    /// As [`SourceTree::eval_core`], summed directly over the tree's sources (exact; cheaper than
    /// a traversal for a handful of targets, e.g. the vortices shed since the tree was built).
    pub fn eval_direct_core(
        &self,
        delta: f64,
        tx: &[f64],
        ty: &[f64],
        u: &mut [f64],
        v: &mut [f64],
    ) {
        let (t, known) = (&self.tree, self.sources_in_range);
        kernel::induced_velocity_known_sources(known, tx, ty, &t.x, &t.y, &self.gamma, delta, u, v);
    }

    fn eval_targets(&self, tx: &[f64], ty: &[f64], delta2: f64, u: &mut [f64], v: &mut [f64]) {
        let m = tx.len();
        assert!(ty.len() == m && u.len() == m && v.len() == m);
        if m == 0 {
            return;
        }
        if self.is_empty() {
            u.fill(0.0);
            v.fill(0.0);
            return;
        }
        let targets = Tree::build(tx, ty, self.leaf_size);
        self.evaluate(&targets, delta2, u, v);
    }

    /// As [`SourceTree::eval_self`], with Krasny core `delta` (see [`SourceTree::eval_core`]).
    pub fn eval_self_core(&self, delta: f64, u: &mut [f64], v: &mut [f64]) {
        assert!(u.len() == self.len() && v.len() == self.len());
        if self.is_empty() {
            return;
        }
        self.evaluate(&self.tree, delta * delta, u, v);
    }

    /// Velocities at the sources themselves, without the self-term (wake self-induction).
    /// Panics only on mismatched lengths.
    pub fn eval_self(&self, u: &mut [f64], v: &mut [f64]) {
        assert!(u.len() == self.len() && v.len() == self.len());
        if self.is_empty() {
            return;
        }
        // A point's own contribution in its leaf's direct sum is exactly 0 (zero numerator), and it
        // never lies in a far cell of its own leaf, so the self-term is excluded as in kernel.rs.
        self.evaluate(&self.tree, self.delta2, u, v);
    }

    /// Velocities at the targets of tree `tt` with core δ² = `delta2`.
    fn evaluate(&self, tt: &Tree, delta2: f64, u: &mut [f64], v: &mut [f64]) {
        let lists = self.lists(tt, delta2);
        let p = self.p;
        let st = &self.tree;
        let fast = kernel::NEAR_FAST_ERROR <= NEAR_FAST_SHARE * self.tol;
        // The sources were checked when the tree was built; targets that are the sources need δ
        // checked only.
        let (tx, ty): (&[f64], &[f64]) = if std::ptr::eq(tt, st) {
            (&[], &[])
        } else {
            (&tt.x, &tt.y)
        };
        let in_range = self.sources_in_range && kernel::points_in_range(tx, ty, delta2.sqrt());
        let near_path = kernel::accumulate_path(in_range, fast);
        // The far field goes level by level, with too few cells at some levels to keep every
        // thread busy; run beside it, the near field's tasks fill the gaps. Each result depends
        // only on its inputs, not on which thread computed it.
        let ((locals, corr), near) = rayon::join(
            || {
                let locals = self.downward(tt, &lists);
                (locals, self.correction(tt, &lists, delta2))
            },
            || self.near_field(tt, &lists, delta2, near_path, in_range),
        );
        // Leaves, in parallel; each returns its targets' velocities in tree order.
        let results: Vec<Vec<(f64, f64)>> = tt
            .leaves
            .par_iter()
            .map(|&t| {
                let cell = &tt.cells[t];
                let local = locals.as_ref().and_then(|(loc, has)| {
                    if has[t] {
                        Some(&loc[t * p..(t + 1) * p])
                    } else {
                        None
                    }
                });
                let mut out = Vec::with_capacity(cell.count());
                let (b0, nt) = (cell.begin, cell.count());
                let (un, vn) = near.sums(t, nt);
                for i0 in (0..nt).step_by(BLOCK) {
                    let nb = BLOCK.min(nt - i0);
                    let (bx, by) = padded_block(&tt.x, &tt.y, b0 + i0, cell.end);
                    // The far field of the block, lane by lane (independent chains that vectorise).
                    let mut f = Lanes::default();
                    for &(s, pp) in &lists.m2p[t] {
                        self.m2p_block(s as usize, &bx, &by, pp as usize, &mut f);
                    }
                    if let Some(loc) = local {
                        l2p_block(loc, cell, &bx, &by, &mut f);
                    }
                    if let Some(CorrLocals { loc, degree }) = &corr {
                        if let Some(lt) = &loc[t] {
                            regular::l2p_block(lt, degree[t], cell, &bx, &by, &mut f.re, &mut f.im);
                        }
                    }
                    for i in 0..nb {
                        let (un, vn) = (un[i0 + i], vn[i0 + i]);
                        // u − i v = (i/2π) f  ⇒  u = −Im f/2π, v = −Re f/2π.
                        out.push(((un - f.im[i]) * INV_TWO_PI, (vn - f.re[i]) * INV_TWO_PI));
                    }
                }
                out
            })
            .collect();
        for (&t, res) in tt.leaves.iter().zip(&results) {
            let cell = &tt.cells[t];
            for (j, &(a, b)) in (cell.begin..cell.end).zip(res) {
                let k = tt.perm[j];
                u[k] = a;
                v[k] = b;
            }
        }
    }

    /// The near field of the leaves of `tt`: one partial raw sum per entry of each leaf's near
    /// list. In a self-evaluation on a SIMD path, a pair of leaves that list each other is
    /// summed once for both ([`kernel::mutual_tile`]), and a leaf on itself once per pair of
    /// points. The partial sums are computed in parallel, into one buffer per leaf that makes the
    /// tasks, and a leaf adds its own in list order ([`NearSums::sums`]), so no result depends on
    /// the threads.
    fn near_field(
        &self,
        tt: &Tree,
        lists: &Lists,
        delta2: f64,
        path: Option<kernel::NearPath>,
        in_range: bool,
    ) -> NearSums {
        let st = &self.tree;
        // Both directions only when the targets are the sources themselves (same cells), and
        // only for points in range (`kernel::reciprocal_safe`): the two-way tiles form
        // 1/(r² + δ²) before the products with Γ, which overflows where Γ/(r² + δ²) does not.
        let mutual = path.is_some() && in_range && std::ptr::eq(tt, st);
        // entry[t][k]: the task (and which of its two sums) that serves entry k of near[t].
        const UNSET: (u32, bool) = (u32::MAX, false);
        let mut entry: Vec<Vec<(u32, bool)>> =
            lists.near.iter().map(|l| vec![UNSET; l.len()]).collect();
        let (mut tasks, mut starts) = (Vec::new(), Vec::with_capacity(tt.leaves.len() + 1));
        for &t in &tt.leaves {
            starts.push(tasks.len());
            for k in 0..lists.near[t].len() {
                if entry[t][k] != UNSET {
                    continue;
                }
                let s = lists.near[t][k] as usize;
                let id = tasks.len() as u32;
                entry[t][k] = (id, false);
                let back = if mutual && s != t {
                    lists.near[s].iter().position(|&c| c as usize == t)
                } else {
                    None
                };
                match back {
                    Some(kb) if entry[s][kb] == UNSET => {
                        entry[s][kb] = (id, true);
                        tasks.push(NearTask::Mutual(t, s));
                    }
                    _ if mutual && s == t => tasks.push(NearTask::Within(t)),
                    _ => tasks.push(NearTask::One(t, s)),
                }
            }
        }
        starts.push(tasks.len());
        // Each task's slice of its leaf's buffer: (u, v) at its target leaf, then (u, v) at its
        // source leaf if mutual.
        let mut at = vec![(0u32, 0usize, 0usize); tasks.len()]; // (buffer, start, length)
        let mut lens = Vec::with_capacity(starts.len());
        for (gi, w) in starts.windows(2).enumerate() {
            let mut len = 0;
            for i in w[0]..w[1] {
                let n = match tasks[i] {
                    NearTask::One(t, _) | NearTask::Within(t) => 2 * tt.cells[t].count(),
                    NearTask::Mutual(t, s) => 2 * (st.cells[t].count() + st.cells[s].count()),
                };
                at[i] = (gi as u32, len, n);
                len += n;
            }
            lens.push(len);
        }
        let bufs: Vec<Vec<f64>> = starts
            .windows(2)
            .zip(&lens)
            .collect::<Vec<_>>()
            .into_par_iter()
            // One leaf's tasks per piece: their costs differ by an order of magnitude, and larger
            // pieces left one thread with the tail (measured 6–8 % on a self-induction).
            .with_max_len(1)
            .map_init(Vec::new, |lanes, (w, &len)| {
                let mut buf = vec![0.0; len];
                for i in w[0]..w[1] {
                    let (_, start, n) = at[i];
                    let out = &mut buf[start..start + n];
                    self.near_task(tt, tasks[i], delta2, path, out, lanes);
                }
                buf
            })
            .collect();
        // Where each list entry's sums are: a mutual task's source-leaf half follows its target
        // leaf's 2·n_t values.
        let entry = entry
            .iter()
            .map(|l| {
                l.iter()
                    .map(|&(id, back)| {
                        let (buf, start, _) = at[id as usize];
                        let skip = match (back, tasks[id as usize]) {
                            (true, NearTask::Mutual(t, _)) => 2 * st.cells[t].count(),
                            _ => 0,
                        };
                        (buf, start + skip)
                    })
                    .collect()
            })
            .collect();
        NearSums { entry, bufs }
    }

    /// One near-field task, adding its raw sums into its zeroed slice `out` of its buffer;
    /// `lanes` is work space for the two-way tasks' per-lane sums at their sources.
    fn near_task(
        &self,
        tt: &Tree,
        task: NearTask,
        delta2: f64,
        path: Option<kernel::NearPath>,
        out: &mut [f64],
        lanes: &mut Vec<f64>,
    ) {
        let st = &self.tree;
        let g = &self.gamma;
        let tile = kernel::ACC_TILE;
        match (task, path) {
            (NearTask::Within(t), Some(path)) => {
                let c = &st.cells[t];
                let r = c.begin..c.end;
                let (u, v) = out.split_at_mut(c.count());
                let (x, y) = (&st.x[r.clone()], &st.y[r.clone()]);
                kernel::within_block(path, x, y, &g[r], delta2, u, v, lanes);
            }
            (NearTask::Mutual(t, s), Some(path)) => {
                let (ct, cs) = (&st.cells[t], &st.cells[s]);
                let (nt, ns) = (ct.count(), cs.count());
                let (front, back) = out.split_at_mut(2 * nt);
                let (rt, rs) = (ct.begin..ct.end, cs.begin..cs.end);
                let a = (&st.x[rt.clone()], &st.y[rt.clone()], &g[rt]);
                let b = (&st.x[rs.clone()], &st.y[rs.clone()], &g[rs]);
                let (ta, tb) = (front.split_at_mut(nt), back.split_at_mut(ns));
                kernel::between_blocks(path, a, b, delta2, ta, tb, lanes);
            }
            (NearTask::One(t, s), _) => {
                let c = &tt.cells[t];
                let (b0, nt) = (c.begin, c.count());
                let r = st.cells[s].begin..st.cells[s].end;
                let (sx, sy, sg) = (&st.x[r.clone()], &st.y[r.clone()], &g[r]);
                let (u, v) = out.split_at_mut(nt);
                match path {
                    Some(path) => {
                        for i0 in (0..nt).step_by(tile) {
                            let i1 = (i0 + tile).min(nt);
                            let (tx, ty) = (&tt.x[b0 + i0..b0 + i1], &tt.y[b0 + i0..b0 + i1]);
                            let (ui, vi) = (&mut u[i0..i1], &mut v[i0..i1]);
                            kernel::accumulate_tile(path, tx, ty, sx, sy, sg, delta2, ui, vi);
                        }
                    }
                    None => {
                        for i0 in (0..nt).step_by(BLOCK) {
                            let (bx, by) = padded_block(&tt.x, &tt.y, b0 + i0, c.end);
                            let (mut ub, mut vb) = ([0.0; BLOCK], [0.0; BLOCK]);
                            p2p_block(&bx, &by, sx, sy, sg, delta2, &mut ub, &mut vb);
                            let nb = BLOCK.min(nt - i0);
                            u[i0..i0 + nb].copy_from_slice(&ub[..nb]);
                            v[i0..i0 + nb].copy_from_slice(&vb[..nb]);
                        }
                    }
                }
            }
            (NearTask::Within(_) | NearTask::Mutual(..), None) => {
                unreachable!("two-way tasks are only made on a SIMD path")
            }
        }
    }

    /// Dual-tree traversal (serial, so the lists are in a fixed order).
    fn lists(&self, tt: &Tree, delta2: f64) -> Lists {
        let nt = tt.cells.len();
        let mut lists = Lists {
            m2l: vec![Vec::new(); nt],
            m2p: vec![Vec::new(); nt],
            near: vec![Vec::new(); nt],
            corr: vec![Vec::new(); nt],
        };
        if nt > 0 && !self.tree.cells.is_empty() {
            self.traverse(tt, 0, 0, delta2, &mut lists);
        }
        lists
    }

    fn traverse(&self, tt: &Tree, t: usize, s: usize, delta2: f64, lists: &mut Lists) {
        let tc = &tt.cells[t];
        let sc = &self.tree.cells[s];
        let (dx, dy) = (tc.cx - sc.cx, tc.cy - sc.cy);
        let dist = (dx * dx + dy * dy).sqrt();
        let rsum = tc.radius + sc.radius;
        if dist.is_finite() && dist > 0.0 && rsum <= self.theta * dist {
            let rmin = dist - rsum;
            let far = if delta2 == 0.0 || delta2 <= DELTA_SAFETY * self.tol * rmin * rmin {
                Some(None)
            } else {
                // The Krasny core still matters: add its correction if that is cheaper than the
                // direct sum of the two cells.
                regular::plan(rsum / dist, delta2 / (dist * dist), DELTA_SAFETY * self.tol)
                    .filter(|o| CORR_COST * regular::cost(o) <= (tc.count() * sc.count()) as f64)
                    .map(Some)
            };
            match far {
                Some(c) => {
                    let pp = self.pair_order(rsum / dist) as u8;
                    if tc.is_leaf() && tc.count() * M2P_FACTOR <= self.p {
                        lists.m2p[t].push((s as u32, pp));
                    } else {
                        lists.m2l[t].push((s as u32, pp));
                    }
                    if let Some(orders) = c {
                        lists.corr[t].push((s as u32, orders));
                    }
                    return;
                }
                None if tc.is_leaf() && sc.is_leaf() => {
                    lists.near[t].push(s as u32);
                    return;
                }
                // Otherwise split, as for a near pair: smaller cells may take the correction.
                None => {}
            }
        }
        match (tc.is_leaf(), sc.is_leaf()) {
            (true, true) => lists.near[t].push(s as u32),
            (false, true) => {
                for ch in tc.children() {
                    self.traverse(tt, ch, s, delta2, lists);
                }
            }
            (true, false) => {
                for ch in sc.children() {
                    self.traverse(tt, t, ch, delta2, lists);
                }
            }
            (false, false) => {
                if tc.radius >= sc.radius {
                    for ch in tc.children() {
                        self.traverse(tt, ch, s, delta2, lists);
                    }
                } else {
                    for ch in sc.children() {
                        self.traverse(tt, t, ch, delta2, lists);
                    }
                }
            }
        }
    }

    /// The Krasny-core correction: double moments of the source cells that the lists use (to the
    /// order they need), then its local expansions down the target tree. None if no pair takes it.
    fn correction(&self, tt: &Tree, lists: &Lists, delta2: f64) -> Option<CorrLocals> {
        let tables = regular::tables();
        if lists.corr.iter().all(Vec::is_empty) {
            return None;
        }
        let st = &self.tree;
        // Order of each source cell's moments: its own pairs', and at least its parent's (M2M).
        let mut need = vec![0usize; st.cells.len()];
        for pairs in &lists.corr {
            for &(s, o) in pairs {
                need[s as usize] = need[s as usize].max(o[0] as usize);
            }
        }
        for c in 0..st.cells.len() {
            let parent = st.cells[c].parent;
            if parent != NO_PARENT {
                need[c] = need[c].max(need[parent]);
            }
        }
        let mut moments: Vec<Option<Box<regular::Poly>>> = vec![None; st.cells.len()];
        for &(lo, hi) in st.levels.iter().rev() {
            let (head, children) = moments.split_at_mut(hi);
            let children: &[Option<Box<regular::Poly>>] = children;
            let level = head[lo..].par_iter_mut().enumerate();
            level.for_each_init(regular::Scratch::new, |ws, (k, out)| {
                let c = lo + k;
                let q = need[c];
                if q == 0 {
                    return;
                }
                let cell = &st.cells[c];
                let mut mom = regular::Poly::zero();
                if cell.is_leaf() {
                    regular::p2m(&st.x, &st.y, &self.gamma, cell, q, &mut mom);
                } else {
                    for ch in cell.children() {
                        if let Some(cm) = &children[ch - hi] {
                            regular::m2m(cm, &st.cells[ch], cell, q, tables, ws, &mut mom);
                        }
                    }
                }
                regular::mirror(&mut mom, q);
                *out = Some(mom);
            });
        }
        // Scale Σ Σ|Γ_s|/|D| of the pairs a target cell and its ancestors hold: the truncation of
        // its expansion gets a small share of the tolerance relative to it.
        let nt = tt.cells.len();
        let mut scale = vec![0.0f64; nt];
        for c in 0..nt {
            let tc = &tt.cells[c];
            if tc.parent != NO_PARENT {
                scale[c] = scale[tc.parent];
            }
            for &(s, _) in &lists.corr[c] {
                let sc = &st.cells[s as usize];
                scale[c] += self.gabs[s as usize] / (tc.cx - sc.cx).hypot(tc.cy - sc.cy);
            }
        }
        // Local expansions level by level from the root, each with the total degree it keeps.
        let mut loc: Vec<Option<Box<regular::Poly>>> = Vec::with_capacity(nt);
        let mut degree: Vec<usize> = Vec::with_capacity(nt);
        for &(lo, hi) in &tt.levels {
            let (done, done_deg): (&[Option<Box<regular::Poly>>], &[usize]) = (&loc, &degree);
            let level: Vec<(Option<Box<regular::Poly>>, usize)> = (lo..hi)
                .into_par_iter()
                .map_init(regular::Scratch::new, |ws, c| {
                    let cell = &tt.cells[c];
                    let parent = cell.parent;
                    let inherited = parent != NO_PARENT && done_deg[parent] > 0;
                    if !inherited && lists.corr[c].is_empty() {
                        return (None, 0);
                    }
                    let mut out = regular::Poly::zero();
                    let mut n = 0;
                    if inherited {
                        n = done_deg[parent];
                        let par = done[parent]
                            .as_ref()
                            .expect("a degree > 0 has coefficients");
                        regular::l2l(par, n, &tt.cells[parent], cell, tables, ws, &mut out);
                    }
                    for (s, o) in &lists.corr[c] {
                        let s = *s as usize;
                        let mom = moments[s].as_ref().expect("the pair's source has moments");
                        regular::m2l(mom, &st.cells[s], cell, delta2, o, tables, ws, &mut out);
                        n = n.max(o[0] as usize);
                    }
                    let eps = CORR_TRUNCATION * DELTA_SAFETY * self.tol * scale[c];
                    let n = regular::truncate(&out, n, eps);
                    if n == 0 {
                        (None, 0)
                    } else {
                        (Some(out), n)
                    }
                })
                .collect();
            for (l, n) in level {
                loc.push(l);
                degree.push(n);
            }
        }
        Some(CorrLocals { loc, degree })
    }

    /// Expansion order of a far pair with (r_t + r_s)/|c_t − c_s| = t ≤ θ: the smallest p with
    /// t^(P_RATE·p) ≤ P_SAFETY·tol, as [`order_for_tol`] for the worst case t = θ (a fixed order
    /// from [`FmmParams::order`] is kept for every pair).
    fn pair_order(&self, t: f64) -> usize {
        if self.fixed_order {
            return self.p;
        }
        if t.is_nan() || t <= 0.0 {
            return P_MIN.min(self.p);
        }
        let p = ((P_SAFETY * self.tol).ln() / (P_RATE * t.ln())).ceil();
        (p.max(P_MIN as f64) as usize).min(self.p)
    }

    /// M2L and L2L, level by level from the root. Returns None if no cell has a far field, else the
    /// local coefficients and which cells have any.
    fn downward(&self, tt: &Tree, lists: &Lists) -> Option<(Vec<C64>, Vec<bool>)> {
        let p = self.p;
        let nt = tt.cells.len();
        let mut has = vec![false; nt];
        for c in 0..nt {
            let parent = tt.cells[c].parent;
            has[c] = !lists.m2l[c].is_empty() || (parent != NO_PARENT && has[parent]);
        }
        if !has.iter().any(|&h| h) {
            return None;
        }
        let mut loc = vec![ZERO; nt * p];
        for &(lo, hi) in &tt.levels {
            let (done, cur) = loc.split_at_mut(lo * p);
            let done: &[C64] = done;
            cur[..(hi - lo) * p]
                .par_chunks_mut(p)
                .enumerate()
                .for_each(|(k, out)| {
                    let c = lo + k;
                    if !has[c] {
                        return;
                    }
                    let cell = &tt.cells[c];
                    if cell.parent != NO_PARENT && has[cell.parent] {
                        let par = &tt.cells[cell.parent];
                        l2l(
                            &done[cell.parent * p..(cell.parent + 1) * p],
                            par,
                            cell,
                            &self.binom,
                            out,
                        );
                    }
                    for &(s, pp) in &lists.m2l[c] {
                        self.m2l_into(s as usize, cell, pp as usize, out);
                    }
                });
        }
        Some((loc, has))
    }

    /// Add the local expansion about target cell `tc` of source cell `s`'s multipole.
    fn m2l_into(&self, s: usize, tc: &Cell, pp: usize, out: &mut [C64]) {
        let p = self.p;
        let alpha = &self.moments[s * p..(s + 1) * p];
        m2l_singular(alpha, &self.tree.cells[s], tc, pp, &self.m2l, p, out);
    }

    /// Add f(z) from the multipole of source cell `s` at each lane's z = (bx, by):
    /// (1/t) Σ α_m (r_s/t)^m, t = z − c_s (Horner over the first `pp` moments).
    fn m2p_block(&self, s: usize, bx: &[f64; BLOCK], by: &[f64; BLOCK], pp: usize, f: &mut Lanes) {
        let alpha = &self.moments[s * self.p..s * self.p + pp];
        m2p_lanes(alpha, &self.tree.cells[s], bx, by, f);
    }
}

/// Each lane's (z − c)/r for the cell's centre c and radius r, z = (bx, by).
#[inline(always)]
fn local_lanes(cell: &Cell, bx: &[f64; BLOCK], by: &[f64; BLOCK]) -> ([f64; BLOCK], [f64; BLOCK]) {
    let (mut wr, mut wi) = ([0.0; BLOCK], [0.0; BLOCK]);
    for i in 0..BLOCK {
        let w = over(
            C64::new(bx[i], by[i]) - C64::new(cell.cx, cell.cy),
            cell.radius,
        );
        (wr[i], wi[i]) = (w.re, w.im);
    }
    (wr, wi)
}

/// Σ_k c_k w^k at each lane's w = (wr, wi), by Horner (the lanes are independent chains).
#[inline(always)]
fn horner_lanes(c: &[C64], wr: &[f64; BLOCK], wi: &[f64; BLOCK]) -> ([f64; BLOCK], [f64; BLOCK]) {
    let (mut ar, mut ai) = ([0.0; BLOCK], [0.0; BLOCK]);
    for b in c.iter().rev() {
        for i in 0..BLOCK {
            let re = ar[i] * wr[i] - ai[i] * wi[i];
            let im = ar[i] * wi[i] + ai[i] * wr[i];
            (ar[i], ai[i]) = (re + b.re, im + b.im);
        }
    }
    (ar, ai)
}

wide! {
    /// The multipole `alpha` of cell `sc` at each lane's z = (bx, by), added to `f`.
    fn m2p_lanes(alpha: &[C64], sc: &Cell, bx: &[f64; BLOCK], by: &[f64; BLOCK], f: &mut Lanes) {
        let (mut tr, mut ti) = ([0.0; BLOCK], [0.0; BLOCK]);
        let (mut xr, mut xi) = ([0.0; BLOCK], [0.0; BLOCK]);
        for i in 0..BLOCK {
            let inv_t = (C64::new(bx[i], by[i]) - C64::new(sc.cx, sc.cy)).recip();
            let x = inv_t.scale(sc.radius);
            (tr[i], ti[i], xr[i], xi[i]) = (inv_t.re, inv_t.im, x.re, x.im);
        }
        let (ar, ai) = horner_lanes(alpha, &xr, &xi);
        for i in 0..BLOCK {
            f.re[i] += ar[i] * tr[i] - ai[i] * ti[i];
            f.im[i] += ar[i] * ti[i] + ai[i] * tr[i];
        }
    }
}

wide! {
    /// Add to `out` the local expansion about target cell `tc` of the first `pp` moments `alpha`
    /// of source cell `sc`; `m2l[m·p + l]` = C(l+m, m).
    fn m2l_singular(
        alpha: &[C64],
        sc: &Cell,
        tc: &Cell,
        pp: usize,
        m2l: &[f64],
        p: usize,
        out: &mut [C64],
    ) {
        // z − c_s = ζ_t + D, D = c_t − c_s:
        // β_l = (1/D) (−r_t/D)^l Σ_m C(l+m, m) α_m (r_s/D)^m.
        let inv_d = C64::new(tc.cx - sc.cx, tc.cy - sc.cy).recip();
        let x = inv_d.scale(sc.radius);
        let ny = -inv_d.scale(tc.radius);
        let mut a = [ZERO; P_MAX];
        let mut xp = ONE;
        for m in 0..pp {
            a[m] = alpha[m] * xp;
            xp = xp * x;
        }
        // b'_l = Σ_m C(l+m, m) a_m, accumulated m-outer so the l-loop vectorises.
        let mut b = [ZERO; P_MAX];
        for (m, &am) in a.iter().enumerate().take(pp) {
            let col = &m2l[m * p..m * p + pp]; // C(m+l, l) = C(l+m, m): symmetric
            for (bl, &c) in b[..pp].iter_mut().zip(col) {
                bl.re += c * am.re;
                bl.im += c * am.im;
            }
        }
        let mut yp = inv_d;
        for l in 0..pp {
            out[l] += yp * b[l];
            yp = yp * ny;
        }
    }
}

/// Targets per near-field block: the inner loop runs over the block, so it vectorises while each
/// target's sum still runs over the sources in order (thread-independent).
pub(crate) const BLOCK: usize = 8;

/// One complex number per target of a block, real and imaginary parts apart.
#[derive(Clone, Copy, Default)]
struct Lanes {
    re: [f64; BLOCK],
    im: [f64; BLOCK],
}

/// The targets begin..begin+BLOCK (clipped at `end`), a short block padded with copies of its first
/// target (their sums are discarded).
#[inline]
fn padded_block(x: &[f64], y: &[f64], begin: usize, end: usize) -> ([f64; BLOCK], [f64; BLOCK]) {
    let nb = BLOCK.min(end - begin);
    let (mut bx, mut by) = ([x[begin]; BLOCK], [y[begin]; BLOCK]);
    bx[..nb].copy_from_slice(&x[begin..begin + nb]);
    by[..nb].copy_from_slice(&y[begin..begin + nb]);
    (bx, by)
}

/// Raw near-field sums (times 2π) for a block of targets against a source range, with exactly the
/// kernel of kernel.rs: w = Γ/(r² + δ²) (0 if r² + δ² = 0), u += w Δy, v −= w Δx.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn p2p_block_impl(
    tx: &[f64; BLOCK],
    ty: &[f64; BLOCK],
    sx: &[f64],
    sy: &[f64],
    g: &[f64],
    delta2: f64,
    u: &mut [f64; BLOCK],
    v: &mut [f64; BLOCK],
) {
    let n = sx.len().min(sy.len()).min(g.len());
    for k in 0..n {
        let (xs, ys, gk) = (sx[k], sy[k], g[k]);
        for i in 0..BLOCK {
            let dx = tx[i] - xs;
            let dy = ty[i] - ys;
            let r2 = dx * dx + dy * dy + delta2;
            let w = if r2 > 0.0 { gk / r2 } else { 0.0 };
            u[i] += w * dy;
            v[i] -= w * dx;
        }
    }
}

/// The same loop compiled for AVX2. Rust never fuses a*b + c, so it rounds exactly like the
/// baseline build: the choice of path cannot change a result.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[allow(clippy::too_many_arguments)]
unsafe fn p2p_block_avx2(
    tx: &[f64; BLOCK],
    ty: &[f64; BLOCK],
    sx: &[f64],
    sy: &[f64],
    g: &[f64],
    delta2: f64,
    u: &mut [f64; BLOCK],
    v: &mut [f64; BLOCK],
) {
    p2p_block_impl(tx, ty, sx, sy, g, delta2, u, v)
}

#[inline]
#[allow(clippy::too_many_arguments)]
fn p2p_block(
    tx: &[f64; BLOCK],
    ty: &[f64; BLOCK],
    sx: &[f64],
    sy: &[f64],
    g: &[f64],
    delta2: f64,
    u: &mut [f64; BLOCK],
    v: &mut [f64; BLOCK],
) {
    #[cfg(target_arch = "x86_64")]
    {
        // The capped choice of kernel::active (AEROHARVEST_SIMD=scalar pins the baseline build).
        if kernel::active() >= kernel::Simd::Avx2 {
            // SAFETY: active() picks only paths the CPU has (Simd::available): AVX2 here.
            unsafe { p2p_block_avx2(tx, ty, sx, sy, g, delta2, u, v) };
            return;
        }
    }
    p2p_block_impl(tx, ty, sx, sy, g, delta2, u, v)
}

wide! {
    /// α_m = Σ Γ_k ((z_k − c)/r)^m over the leaf's points.
    fn p2m(tree: &Tree, gamma: &[f64], cell: &Cell, out: &mut [C64]) {
        const L: usize = kernel::LANES;
        let c = C64::new(cell.cx, cell.cy);
        // Eight points at a time, one per lane: independent power chains that vectorise.
        let (mut acc_re, mut acc_im) = (vec![[0.0; L]; out.len()], vec![[0.0; L]; out.len()]);
        let wide512 = kernel::avx512();
        for b in (cell.begin..cell.end).step_by(L) {
            let n = L.min(cell.end - b);
            let (mut wr, mut wi, mut pr, pi) = ([0.0; L], [0.0; L], [0.0; L], [0.0; L]);
            for i in 0..n {
                let w = over(C64::new(tree.x[b + i], tree.y[b + i]) - c, cell.radius);
                (wr[i], wi[i], pr[i]) = (w.re, w.im, gamma[b + i]);
            }
            power_sums(wide512, &mut acc_re, &mut acc_im, pr, pi, wr, wi);
        }
        // The lanes' sums, in a fixed order.
        let sum = kernel::lane_sum;
        for (o, (ar, ai)) in out.iter_mut().zip(acc_re.iter().zip(&acc_im)) {
            *o += C64::new(sum(ar), sum(ai));
        }
    }
}

/// acc[m] += (p w^m) lane by lane for every m, from p = (pr, pi) and w = (wr, wi): one complex
/// product per power, as mul, mul, sub / mul, mul, add, so every path rounds alike. With AVX-512
/// (`wide512`) by hand: left to itself the compiler kept the sums in memory lane by lane.
#[inline(always)]
fn power_sums(
    wide512: Option<kernel::Avx512>,
    acc_re: &mut [[f64; 8]],
    acc_im: &mut [[f64; 8]],
    mut pr: [f64; 8],
    mut pi: [f64; 8],
    wr: [f64; 8],
    wi: [f64; 8],
) {
    #[cfg(target_arch = "x86_64")]
    if wide512.is_some() {
        // SAFETY: only kernel::avx512() makes the token, when kernel::active() found AVX-512F.
        unsafe { power_sums_avx512(acc_re, acc_im, pr, pi, wr, wi) };
        return;
    }
    let _ = wide512;
    for (ar, ai) in acc_re.iter_mut().zip(acc_im.iter_mut()) {
        for i in 0..8 {
            ar[i] += pr[i];
            ai[i] += pi[i];
            let re = pr[i] * wr[i] - pi[i] * wi[i];
            pi[i] = pr[i] * wi[i] + pi[i] * wr[i];
            pr[i] = re;
        }
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
unsafe fn power_sums_avx512(
    acc_re: &mut [[f64; 8]],
    acc_im: &mut [[f64; 8]],
    pr: [f64; 8],
    pi: [f64; 8],
    wr: [f64; 8],
    wi: [f64; 8],
) {
    use std::arch::x86_64::*;
    let (mut r, mut i) = (_mm512_loadu_pd(pr.as_ptr()), _mm512_loadu_pd(pi.as_ptr()));
    let (xr, xi) = (_mm512_loadu_pd(wr.as_ptr()), _mm512_loadu_pd(wi.as_ptr()));
    for (ar, ai) in acc_re.iter_mut().zip(acc_im.iter_mut()) {
        _mm512_storeu_pd(
            ar.as_mut_ptr(),
            _mm512_add_pd(_mm512_loadu_pd(ar.as_ptr()), r),
        );
        _mm512_storeu_pd(
            ai.as_mut_ptr(),
            _mm512_add_pd(_mm512_loadu_pd(ai.as_ptr()), i),
        );
        let re = _mm512_sub_pd(_mm512_mul_pd(r, xr), _mm512_mul_pd(i, xi));
        i = _mm512_add_pd(_mm512_mul_pd(r, xi), _mm512_mul_pd(i, xr));
        r = re;
    }
}

/// acc[j] += (b[j] · s) c[j] for complex b (parts apart), complex s and real c, with the operations
/// of `(C64 b * C64 s).scale(c)` (so as the complex form rounds); the translations' inner loop.
#[inline(always)]
fn add_scaled_products(
    (br, bi): (&[f64], &[f64]),
    (sr, si): (f64, f64),
    c: &[f64],
    (ar, ai): (&mut [f64], &mut [f64]),
) {
    for j in 0..ar.len() {
        let re = br[j] * sr - bi[j] * si;
        let im = br[j] * si + bi[j] * sr;
        ar[j] += re * c[j];
        ai[j] += im * c[j];
    }
}

wide! {
    /// Add the child's moments, re-centred on the parent: (z_k − c0)/r0 = a (z_k − c1)/r1 + b,
    /// a = r1/r0, b = (c1 − c0)/r0, so α0_n = Σ_m C(n, m) b^(n−m) a^m α1_m.
    fn m2m(child: &[C64], cc: &Cell, pc: &Cell, binom_t: &[f64], out: &mut [C64]) {
        let p = out.len();
        let a = ratio(cc.radius, pc.radius);
        let b = over(C64::new(cc.cx - pc.cx, cc.cy - pc.cy), pc.radius);
        // Real and imaginary parts apart, so the loop over n vectorises (each α0_n still sums its
        // terms in order of m, with the same operations as the complex form).
        let (mut sr, mut si) = ([0.0; P_MAX], [0.0; P_MAX]);
        let (mut br, mut bi) = ([0.0; P_MAX], [0.0; P_MAX]);
        let (mut ap, mut bk) = (1.0, ONE);
        for m in 0..p {
            let sm = child[m].scale(ap);
            (sr[m], si[m]) = (sm.re, sm.im);
            (br[m], bi[m]) = (bk.re, bk.im);
            ap *= a;
            bk = bk * b;
        }
        let (mut ar, mut ai) = ([0.0; P_MAX], [0.0; P_MAX]);
        for m in 0..p {
            let (s_re, s_im) = (sr[m], si[m]);
            // C(n, m) for n = m … p − 1, and b^(n−m).
            let c = &binom_t[m * p + m..(m + 1) * p];
            let (bre, bim) = (&br[..p - m], &bi[..p - m]);
            add_scaled_products((bre, bim), (s_re, s_im), c, (&mut ar[m..p], &mut ai[m..p]));
        }
        for (o, (&r, &i)) in out.iter_mut().zip(ar.iter().zip(&ai)) {
            *o += C64::new(r, i);
        }
    }
}

wide! {
    /// Re-centre the parent's local expansion on the child: (z − c0)/r0 = a η + b with η = (z − c1)/r1,
    /// a = r1/r0, b = (c1 − c0)/r0, so γ_k = a^k Σ_{l≥k} C(l, k) b^(l−k) β_l.
    fn l2l(parent: &[C64], pc: &Cell, cc: &Cell, binom: &[f64], out: &mut [C64]) {
        let p = out.len();
        let a = ratio(cc.radius, pc.radius);
        let b = over(C64::new(cc.cx - pc.cx, cc.cy - pc.cy), pc.radius);
        // b^j stored backwards (rr[p − 1 − j] = Re b^j), so that b^(l−k) runs forwards in k and the
        // loop over k vectorises; each γ_k still sums its terms in order of l.
        let (mut rr, mut ri) = ([0.0; P_MAX], [0.0; P_MAX]);
        let mut bk = ONE;
        for j in 0..p {
            (rr[p - 1 - j], ri[p - 1 - j]) = (bk.re, bk.im);
            bk = bk * b;
        }
        let (mut ar, mut ai) = ([0.0; P_MAX], [0.0; P_MAX]);
        for (l, par) in parent.iter().enumerate().take(p) {
            let (pr, pi) = (par.re, par.im);
            let off = p - 1 - l;
            let (bre, bim) = (&rr[off..off + l + 1], &ri[off..off + l + 1]);
            let c = &binom[l * p..l * p + l + 1];
            add_scaled_products((bre, bim), (pr, pi), c, (&mut ar[..l + 1], &mut ai[..l + 1]));
        }
        let mut ak = 1.0;
        for (o, (&r, &i)) in out.iter_mut().zip(ar.iter().zip(&ai)) {
            *o += C64::new(r, i).scale(ak);
            ak *= a;
        }
    }
}

wide! {
    /// Add f(z) = Σ β_l ((z − c)/r)^l over the given coefficients at each lane's z (Horner).
    fn l2p_block(beta: &[C64], cell: &Cell, bx: &[f64; BLOCK], by: &[f64; BLOCK], f: &mut Lanes) {
        let (wr, wi) = local_lanes(cell, bx, by);
        let (ar, ai) = horner_lanes(beta, &wr, &wi);
        for i in 0..BLOCK {
            f.re[i] += ar[i];
            f.im[i] += ai[i];
        }
    }
}

// ---------------------------------------------------------------------------------------------
// One-shot functions.

/// Whether `method="auto"` should use the FMM for `m` targets and `n` sources with core `delta` and
/// tolerance `tol`, `extent` being the largest side of the bounding box of targets and sources.
///
/// Cost model: direct ≈ m·n, FMM ≈ (m + n)·crossover/2 (so for self-induction, m = n, the switch
/// is at n = crossover). The crossover is [`AUTO_CROSSOVER`] when the Krasny core is negligible over
/// most of the cloud (δ = 0, or the distance δ/√(DELTA_SAFETY·tol) beyond which it is negligible is
/// under a tenth of the extent), else [`AUTO_CROSSOVER_CORE`]: the core correction makes far pairs
/// dearer.
pub fn auto_uses_fmm(m: usize, n: usize, delta: f64, tol: f64, extent: f64) -> bool {
    let r_delta = delta.abs() / (DELTA_SAFETY * clamp_tol(tol)).sqrt();
    let crossover = if delta == 0.0 || 10.0 * r_delta < extent {
        AUTO_CROSSOVER
    } else {
        AUTO_CROSSOVER_CORE
    };
    let (mf, nf) = (m as f64, n as f64);
    n >= crossover && mf * nf > (mf + nf) * (crossover as f64) / 2.0
}

/// Largest side of the bounding box of the given point sets (0 if empty; never NaN for finite input).
pub fn extent(xs: &[&[f64]], ys: &[&[f64]]) -> f64 {
    let span = |sets: &[&[f64]]| {
        let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
        for s in sets {
            for &a in s.iter() {
                lo = lo.min(a);
                hi = hi.max(a);
            }
        }
        if hi >= lo {
            hi - lo
        } else {
            0.0
        }
    };
    span(xs).max(span(ys))
}

/// Velocity induced at targets (tx, ty) by point vortices (sx, sy, gamma) with Krasny core `delta`,
/// by the FMM to relative tolerance `tol`. Same conventions and output as
/// [`crate::kernel::induced_velocity`].
#[allow(clippy::too_many_arguments)]
pub fn induced_velocity_fmm(
    tx: &[f64],
    ty: &[f64],
    sx: &[f64],
    sy: &[f64],
    gamma: &[f64],
    delta: f64,
    tol: f64,
    u: &mut [f64],
    v: &mut [f64],
) {
    SourceTree::new(sx, sy, gamma, delta, tol).eval(tx, ty, u, v);
}

/// Self-induced velocity of a set of point vortices (the self-term is 0), by the FMM.
pub fn self_induced_velocity_fmm(
    x: &[f64],
    y: &[f64],
    gamma: &[f64],
    delta: f64,
    tol: f64,
    u: &mut [f64],
    v: &mut [f64],
) {
    SourceTree::new(x, y, gamma, delta, tol).eval_self(u, v);
}

mod regular;

#[cfg(test)]
mod tests;
