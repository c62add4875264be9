//! Far field of the Krasny core: the part of the regularised kernel that the singular expansions of
//! fmm.rs leave out.
//!
//! For |w| > δ the Krasny kernel expands as
//! `w̄/(|w|² + δ²) = Σ_{m≥0} (−δ²)^m w^−(m+1) w̄^−m`.
//! The term m = 0 is the singular kernel of the analytic expansions. Each term m ≥ 1 is an analytic
//! power times an anti-analytic one, so it needs moments in ζ and ζ̄ and local expansions in η and η̄:
//!
//! * moments `N_pq = Σ Γ_k ζ_k^p ζ̄_k^q`, ζ = (z_k − c_s)/r_s;
//! * local coefficients `L_jl` of the correction `Σ L_jl η^j η̄^l`, η = (z − c_t)/r_t.
//!
//! With D = c_t − c_s, A = r_t/D, B = r_s/D, so w = D (1 + Aη − Bζ):
//! `w^−(m+1) = D^−(m+1) Σ_{j,p} c^m_jp (−Aη)^j (Bζ)^p` with `c^m_jp = (m+j+p)!/(m! j! p!)`, and the
//! conjugate series for w̄^−m with c^(m−1). So, keeping the terms of total degree j + p + l + q < Q,
//! `L_jl += D^−1 (−δ²/|D|²)^m (−A)^j (−Ā)^l Σ_p c^m_jp Σ_q c^(m−1)_lq B^p B̄^q N_pq`,
//! two real-coefficient products of about Q³/6 multiply–adds each per term. Moments and local
//! coefficients are kept to total degree < Q (p + q < Q, j + l < Q); both translations are
//! separable in the two variables and shift a polynomial exactly, so they keep that degree.
//!
//! [`plan`] picks the number of terms M and the order Q_m of each from worst-case bounds, so the
//! correction's error stays under a given fraction of tol relative to Σ|Γ_s|/|D|, the same scale as
//! the singular expansions' bound.

use super::{over, ratio, Cell, BLOCK, C64};

/// Largest order Q (total degree + 1) of the correction expansions. Scanned 16, 20, 24, 32 on the
/// simulator's wakes (`fmm_probe`, BENCHMARKS.md): 24 was fastest or even on every one (16 left
/// near leaf pairs at t ≈ 0.3–0.5 to the direct sum).
pub const Q_MAX: usize = 24;

/// Most terms of the δ² series.
pub const M_MAX: usize = 4;

/// Coefficient tables: `multi[m][j*Q_MAX + p] = (m+j+p)!/(m! j! p!)` for m ≤ M_MAX, and binomials.
pub(super) struct Tables {
    multi: Vec<Vec<f64>>,
    binom: Vec<f64>,
    /// ratio[m−1][n] = (2m + n + 1)/(n + 1) = C(2m+n+1, n+1)/C(2m+n, n), for [`plan`]'s tails.
    ratio: [[f64; Q_MAX]; M_MAX],
}

/// The tables, computed once per process.
pub(super) fn tables() -> &'static Tables {
    static TABLES: std::sync::OnceLock<Tables> = std::sync::OnceLock::new();
    TABLES.get_or_init(Tables::new)
}

impl Tables {
    pub(super) fn new() -> Tables {
        let q = Q_MAX;
        let mut binom = vec![0.0; q * q];
        for n in 0..q {
            binom[n * q] = 1.0;
            for k in 1..=n {
                binom[n * q + k] = binom[(n - 1) * q + k - 1] + binom[(n - 1) * q + k];
            }
        }
        // (m+j+p)!/(m! j! p!) = C(m+j+p, m) C(j+p, j), from Pascal's rule in each index:
        // c^m_jp = c^m_(j−1)p + c^m_j(p−1) + c^(m−1)_jp.
        let mut multi: Vec<Vec<f64>> = Vec::new();
        for m in 0..=M_MAX {
            let mut t = vec![0.0; q * q];
            for j in 0..q {
                for p in 0..q {
                    t[j * q + p] = if j == 0 && p == 0 {
                        1.0
                    } else {
                        let a = if j > 0 { t[(j - 1) * q + p] } else { 0.0 };
                        let b = if p > 0 { t[j * q + p - 1] } else { 0.0 };
                        let c = if m > 0 { multi[m - 1][j * q + p] } else { 0.0 };
                        a + b + c
                    };
                }
            }
            multi.push(t);
        }
        let mut ratio = [[0.0; Q_MAX]; M_MAX];
        for (m, row) in (1..=M_MAX).zip(ratio.iter_mut()) {
            for (n, r) in row.iter_mut().enumerate() {
                *r = (2 * m + n + 1) as f64 / (n + 1) as f64;
            }
        }
        Tables {
            multi,
            binom,
            ratio,
        }
    }

    #[inline]
    fn binom(&self, n: usize, k: usize) -> f64 {
        self.binom[n * Q_MAX + k]
    }
}

/// Orders of the correction terms of a pair: `orders[m−1]` = Q_m for m = 1 … M, then zeros.
pub(super) type Orders = [u8; M_MAX];

/// The number of terms M and the order Q_m of each term for a pair, or None if no
/// (M ≤ M_MAX, Q_m ≤ Q_MAX) meets `budget`.
///
/// `t = (r_s + r_t)/|D| < 1`, `b = δ²/|D|²`. Errors are relative to Σ|Γ_s|/|D|:
/// * dropping the terms m > M: at most β^(M+1)/(1 − t), β = δ²/r_min² = b/(1 − t)² (the series'
///   remainder is (1/w)(−β_w)^(M+1)/(1 + β_w) with |w| ≥ r_min);
/// * keeping the total degrees N = j + p + l + q < Q_m of term m: its two series have absolute
///   coefficients C(m+n, n) tⁿ and C(m−1+n', n') tⁿ', whose product series is Σ_N C(2m+N, N) t^N
///   = (1 − t)^−(2m+1), so the error is at most b^m Σ_{N≥Q_m} C(2m+N, N) t^N.
///
/// The dropped terms get half of the budget, and each kept term an equal share of the other half.
pub(super) fn plan(t: f64, b: f64, budget: f64) -> Option<Orders> {
    if !((0.0..1.0).contains(&t) && b >= 0.0 && budget > 0.0) {
        return None;
    }
    let beta = b / ((1.0 - t) * (1.0 - t));
    if beta >= 1.0 {
        return None;
    }
    let half = 0.5 * budget;
    let mut terms = 0;
    let mut bp = beta * beta;
    for m in 1..=M_MAX {
        if bp / (1.0 - t) <= half {
            terms = m;
            break;
        }
        bp *= beta;
    }
    if terms == 0 {
        return None;
    }
    let share = half / terms as f64;
    let mut orders = [0u8; M_MAX];
    let inv = 1.0 / (1.0 - t);
    let ratios = &tables().ratio;
    let mut bm = 1.0;
    for m in 1..=terms {
        bm *= b;
        // The tail Σ_{N≥Q} C(k+N, N) t^N (k = 2m) is the full sum (1 − t)^−(k+1) less the partial
        // sums: b^m·tail ≤ share once the partial sum reaches full − share/b^m. The traversal
        // plans every far pair, so the loop has no division (the term ratios are tabled).
        let target = inv.powi(2 * m as i32 + 1) - share / bm;
        let ratio = &ratios[m - 1];
        let (mut partial, mut c) = (0.0, 1.0);
        for (q, &r) in (1..=Q_MAX).zip(ratio) {
            partial += c;
            if partial >= target {
                orders[m - 1] = q as u8;
                break;
            }
            c *= t * r;
        }
        if orders[m - 1] == 0 {
            return None;
        }
    }
    // The translations keep moments and local coefficients to the first term's order, so no later
    // term may ask for more (a higher term's C(2m+N, N) can): raising an order only lowers its error.
    for m in (1..terms).rev() {
        orders[m - 1] = orders[m - 1].max(orders[m]);
    }
    Some(orders)
}

/// Work of a correction M2L with these orders (multiply–adds, up to a constant).
pub(super) fn cost(orders: &Orders) -> f64 {
    orders.iter().map(|&q| (q as f64).powi(3) / 3.0).sum()
}

/// Coefficients per expansion.
pub(super) const QQ: usize = Q_MAX * Q_MAX;

/// A double series Σ c_ab x^a x̄^b (a, b < Q_MAX), c_ab at [a*Q_MAX + b], real and imaginary parts
/// apart so that the row operations below vectorise.
#[derive(Clone)]
pub(super) struct Poly {
    re: [f64; QQ],
    im: [f64; QQ],
}

impl Poly {
    pub(super) fn zero() -> Box<Poly> {
        Box::new(Poly {
            re: [0.0; QQ],
            im: [0.0; QQ],
        })
    }

    /// Real and imaginary parts, c_ab at [a*Q_MAX + b].
    #[cfg(test)]
    pub(super) fn parts(&self) -> (&[f64; QQ], &[f64; QQ]) {
        (&self.re, &self.im)
    }

    #[cfg(test)]
    pub(super) fn parts_mut(&mut self) -> (&mut [f64; QQ], &mut [f64; QQ]) {
        (&mut self.re, &mut self.im)
    }
}

/// Work space of the translations, reused from call to call (each call writes or zeroes every entry
/// it reads, so what a buffer held before cannot change a result).
pub(super) struct Scratch {
    a: Box<Poly>,
    b: Box<Poly>,
    c: Box<Poly>,
}

impl Scratch {
    pub(super) fn new() -> Scratch {
        Scratch {
            a: Poly::zero(),
            b: Poly::zero(),
            c: Poly::zero(),
        }
    }
}

/// Zero the coefficients of total degree < q.
#[inline(always)]
fn zero_simplex(p: &mut Poly, q: usize) {
    for j in 0..q {
        p.re[j * Q_MAX..j * Q_MAX + q - j].fill(0.0);
        p.im[j * Q_MAX..j * Q_MAX + q - j].fill(0.0);
    }
}

/// Powers x^0 … x^(n−1), real and imaginary parts apart.
#[inline(always)]
fn powers(x: C64, n: usize) -> ([f64; Q_MAX], [f64; Q_MAX]) {
    let (mut re, mut im) = ([0.0; Q_MAX], [0.0; Q_MAX]);
    let mut p = C64::new(1.0, 0.0);
    for k in 0..n.min(Q_MAX) {
        re[k] = p.re;
        im[k] = p.im;
        p = p * x;
    }
    (re, im)
}

/// dst[k] += a · src[k] for the k in `range` (complex, in place). The lanes are independent, so
/// every path rounds alike.
#[inline(always)]
fn axpy(dre: &mut [f64], dim: &mut [f64], a: C64, sre: &[f64], sim: &[f64]) {
    for (((dr, di), &xr), &xi) in dre.iter_mut().zip(dim.iter_mut()).zip(sre).zip(sim) {
        *dr += a.re * xr - a.im * xi;
        *di += a.re * xi + a.im * xr;
    }
}

/// dst[k] += a · conj(src[k]).
#[inline(always)]
fn axpy_conj(dre: &mut [f64], dim: &mut [f64], a: C64, sre: &[f64], sim: &[f64]) {
    for (((dr, di), &xr), &xi) in dre.iter_mut().zip(dim.iter_mut()).zip(sre).zip(sim) {
        *dr += a.re * xr + a.im * xi;
        *di += a.im * xr - a.re * xi;
    }
}

/// acc[k] += w · z[k] lane by lane (one product and one sum per lane, so every path rounds alike).
/// With AVX-512 (`wide512`) by hand: left to itself the compiler vectorised across k, gathering and
/// scattering the sums.
#[inline(always)]
fn add_rows(
    wide512: Option<crate::kernel::Avx512>,
    acc: &mut [[f64; 8]],
    w: &[f64; 8],
    z: &[[f64; 8]],
) {
    #[cfg(target_arch = "x86_64")]
    if wide512.is_some() {
        // SAFETY: only kernel::avx512() makes the token, when kernel::active() found AVX-512F.
        unsafe { add_rows_avx512(acc, w, z) };
        return;
    }
    let _ = wide512;
    for (a, zk) in acc.iter_mut().zip(z) {
        for i in 0..8 {
            a[i] += w[i] * zk[i];
        }
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
unsafe fn add_rows_avx512(acc: &mut [[f64; 8]], w: &[f64; 8], z: &[[f64; 8]]) {
    use std::arch::x86_64::*;
    let wv = _mm512_loadu_pd(w.as_ptr());
    for (a, zk) in acc.iter_mut().zip(z) {
        let prod = _mm512_mul_pd(wv, _mm512_loadu_pd(zk.as_ptr()));
        _mm512_storeu_pd(
            a.as_mut_ptr(),
            _mm512_add_pd(_mm512_loadu_pd(a.as_ptr()), prod),
        );
    }
}

wide! {
    /// Double moments of a leaf to total degree < q, upper triangle (r ≥ p): N_pr += Σ Γ ζ^p ζ̄^r,
    /// formed as Σ (Γ |ζ|^2p) ζ̄^(r−p): a real weight times a complex power, half the work of a
    /// complex product per term. Eight points at a time, one per lane; every row of terms is
    /// summed to the full width Q_MAX (the terms of degree ≥ q are exact moments too, and unused),
    /// so the loops have fixed bounds and stay across lanes.
    pub(super) fn p2m(x: &[f64], y: &[f64], gamma: &[f64], cell: &Cell, q: usize, out: &mut Poly) {
        const L: usize = crate::kernel::LANES;
        const H: usize = Q_MAX.div_ceil(2);
        let q = q.min(Q_MAX);
        let c = C64::new(cell.cx, cell.cy);
        // acc[p][k][lane] = Σ Γ |ζ|^2p ζ̄^k for p < ⌈Q_MAX/2⌉, k < Q_MAX − 2p.
        let mut acc_re = Box::new([[[0.0; L]; Q_MAX]; H]);
        let mut acc_im = Box::new([[[0.0; L]; Q_MAX]; H]);
        let (mut zr, mut zi) = ([[0.0; L]; Q_MAX], [[0.0; L]; Q_MAX]);
        let wide512 = crate::kernel::avx512();
        for b in (cell.begin..cell.end).step_by(L) {
            let n = L.min(cell.end - b);
            let (mut er, mut ei, mut w) = ([0.0; L], [0.0; L], [0.0; L]);
            for i in 0..n {
                let zeta = over(C64::new(x[b + i], y[b + i]) - c, cell.radius);
                (er[i], ei[i], w[i]) = (zeta.re, -zeta.im, gamma[b + i]);
            }
            let (mut pr, mut pi) = ([1.0; L], [0.0; L]);
            (zr[0], zi[0]) = (pr, pi);
            for k in 1..Q_MAX {
                let (mut nr, mut ni) = ([0.0; L], [0.0; L]);
                for i in 0..L {
                    nr[i] = pr[i] * er[i] - pi[i] * ei[i];
                    ni[i] = pr[i] * ei[i] + pi[i] * er[i];
                }
                (zr[k], zi[k], pr, pi) = (nr, ni, nr, ni);
            }
            let mut rho = [0.0; L];
            for i in 0..L {
                rho[i] = er[i] * er[i] + ei[i] * ei[i];
            }
            for p in 0..H {
                let m = Q_MAX - 2 * p;
                add_rows(wide512, &mut acc_re[p][..m], &w, &zr[..m]);
                add_rows(wide512, &mut acc_im[p][..m], &w, &zi[..m]);
                for i in 0..L {
                    w[i] *= rho[i];
                }
            }
        }
        // The lanes' sums, in a fixed order.
        let sum = crate::kernel::lane_sum;
        for p in 0..q.div_ceil(2) {
            for k in 0..q - 2 * p {
                out.re[p * Q_MAX + p + k] += sum(&acc_re[p][k]);
                out.im[p * Q_MAX + p + k] += sum(&acc_im[p][k]);
            }
        }
    }
}

/// Fill the lower triangle of a Hermitian double series of total degree < q from its upper one
/// (Γ real: N_rp = conj N_pr).
pub(super) fn mirror(out: &mut Poly, q: usize) {
    for p in 0..q {
        for r in 0..p.min(q - p) {
            out.re[p * Q_MAX + r] = out.re[r * Q_MAX + p];
            out.im[p * Q_MAX + r] = -out.im[r * Q_MAX + p];
        }
    }
}

/// Write into `s` the shift matrix S[P][p] = C(P, p) a^p b^(P−p) (p ≤ P < q) of
/// ζ_parent = a ζ_child + b, and into `sh` its conjugate transpose (sh[p][P] = conj S[P][p]); only
/// these entries are written, and only these are read.
#[inline(always)]
fn shift_matrix(a: f64, b: C64, q: usize, tb: &Tables, s: &mut Poly, sh: &mut Poly) {
    let (br, bi) = powers(b, q);
    let mut ap = [0.0; Q_MAX];
    let mut ak = 1.0;
    for item in ap.iter_mut().take(q) {
        *item = ak;
        ak *= a;
    }
    for big in 0..q {
        for small in 0..=big {
            let f = tb.binom(big, small) * ap[small];
            let (re, im) = (f * br[big - small], f * bi[big - small]);
            s.re[big * Q_MAX + small] = re;
            s.im[big * Q_MAX + small] = im;
            sh.re[small * Q_MAX + big] = re;
            sh.im[small * Q_MAX + big] = -im;
        }
    }
}

/// Add the child's double moments re-centred on the parent, to total degree < q, upper triangle:
/// N_parent = S N_child S^H with S the shift of ζ_parent = a ζ_child + b, a = r_c/r_p,
/// b = (c_c − c_p)/r_p. N_parent[P][R] only needs N_child[p][r] with p ≤ P, r ≤ R.
#[allow(clippy::too_many_arguments)]
pub(super) fn m2m(
    child: &Poly,
    cc: &Cell,
    pc: &Cell,
    q: usize,
    tb: &Tables,
    ws: &mut Scratch,
    out: &mut Poly,
) {
    let a = ratio(cc.radius, pc.radius);
    let b = over(C64::new(cc.cx - pc.cx, cc.cy - pc.cy), pc.radius);
    let Scratch { a: s, b: sh, c: y } = ws;
    shift_matrix(a, b, q, tb, s, sh);
    // y = S N_child (row axpys), for P + r < q.
    zero_simplex(y, q);
    for big in 0..q {
        let w = q - big;
        let row = big * Q_MAX;
        for p in 0..=big {
            let f = C64::new(s.re[row + p], s.im[row + p]);
            let src = p * Q_MAX;
            axpy(
                &mut y.re[row..row + w],
                &mut y.im[row..row + w],
                f,
                &child.re[src..src + w],
                &child.im[src..src + w],
            );
        }
    }
    // out[P][R] += Σ_{r ≤ R} y[P][r] conj(S[R][r]), for P ≤ R, P + R < q; conj(S[R][r]) is row r of
    // S^H.
    for big in 0..q.div_ceil(2) {
        let (row, top) = (big * Q_MAX, q - big);
        for r in 0..top {
            let f = C64::new(y.re[row + r], y.im[row + r]);
            let lo = big.max(r);
            axpy(
                &mut out.re[row + lo..row + top],
                &mut out.im[row + lo..row + top],
                f,
                &sh.re[r * Q_MAX + lo..r * Q_MAX + top],
                &sh.im[r * Q_MAX + lo..r * Q_MAX + top],
            );
        }
    }
}

/// Row chunk of the correction M2L's products (one AVX-512 vector); Q_MAX is a whole number of them.
const CHUNK: usize = 8;
const _: () = assert!(Q_MAX.is_multiple_of(CHUNK));

/// `n` rounded up to whole chunks.
#[inline(always)]
fn width(n: usize) -> usize {
    n.div_ceil(CHUNK) * CHUNK
}

/// acc[l] = w·x[l] + acc[l], fused (one rounding).
#[inline(always)]
fn fma_chunk(acc: &mut [f64; CHUNK], w: f64, x: &[f64]) {
    for l in 0..CHUNK {
        acc[l] = w.mul_add(x[l], acc[l]);
    }
}

/// x[l] = Σ_r N_r c[r][l] for l < K·CHUNK (N complex, c the real rows of a table), the K chunks'
/// sums in registers (2K independent chains), by fused multiply-adds (one rounding each, the same
/// on every path; half the instructions and latency of a product and a sum).
#[inline(always)]
fn row_times<const K: usize>(nr: &[f64], ni: &[f64], c: &[f64], xr: &mut [f64], xi: &mut [f64]) {
    let (mut ar, mut ai) = ([[0.0; CHUNK]; K], [[0.0; CHUNK]; K]);
    for (r, (&a, &b)) in nr.iter().zip(ni).enumerate() {
        let row: &[f64] = &c[r * Q_MAX..r * Q_MAX + K * CHUNK];
        for k in 0..K {
            let x = &row[k * CHUNK..(k + 1) * CHUNK];
            fma_chunk(&mut ar[k], a, x);
            fma_chunk(&mut ai[k], b, x);
        }
    }
    for k in 0..K {
        xr[k * CHUNK..(k + 1) * CHUNK].copy_from_slice(&ar[k]);
        xi[k * CHUNK..(k + 1) * CHUNK].copy_from_slice(&ai[k]);
    }
}

/// acc[l] += Σ_p f c[p] x[p][l], where chunk k (l from k·CHUNK) takes the p with
/// k·CHUNK < n − p, n = c.len(): the terms of degree below n, in whole chunks.
#[inline(always)]
fn add_rows_times<const K: usize>(
    c: &[f64],
    f: f64,
    xr: &[f64],
    xi: &[f64],
    accr: &mut [f64],
    acci: &mut [f64],
) {
    let n = c.len();
    let (mut ar, mut ai) = ([[0.0; CHUNK]; K], [[0.0; CHUNK]; K]);
    for k in 0..K {
        ar[k].copy_from_slice(&accr[k * CHUNK..(k + 1) * CHUNK]);
        ai[k].copy_from_slice(&acci[k * CHUNK..(k + 1) * CHUNK]);
    }
    for (p, &cp) in c.iter().enumerate() {
        let w = cp * f;
        let (sr, si) = (
            &xr[p * Q_MAX..p * Q_MAX + K * CHUNK],
            &xi[p * Q_MAX..p * Q_MAX + K * CHUNK],
        );
        for k in 0..K {
            if k * CHUNK < n - p {
                fma_chunk(&mut ar[k], w, &sr[k * CHUNK..(k + 1) * CHUNK]);
                fma_chunk(&mut ai[k], w, &si[k * CHUNK..(k + 1) * CHUNK]);
            }
        }
    }
    for k in 0..K {
        accr[k * CHUNK..(k + 1) * CHUNK].copy_from_slice(&ar[k]);
        acci[k * CHUNK..(k + 1) * CHUNK].copy_from_slice(&ai[k]);
    }
}

wide! {
    /// Add to the local coefficients `out` of target cell tc the core correction of source cell
    /// sc, whose double moments are `mom`, with the terms and orders of `orders` ([`plan`]);
    /// δ² = `delta2`.
    pub(super) fn m2l(
        mom: &Poly,
        sc: &Cell,
        tc: &Cell,
        delta2: f64,
        orders: &Orders,
        tb: &Tables,
        ws: &mut Scratch,
        out: &mut Poly,
    ) {
        let q = orders[0] as usize;
        debug_assert!(
            orders.windows(2).all(|w| w[1] <= w[0]),
            "orders must not increase"
        );
        let Scratch {
            a: nt,
            b: acc,
            c: x,
        } = ws;
        let inv_d = C64::new(tc.cx - sc.cx, tc.cy - sc.cy).recip();
        let b = inv_d.scale(sc.radius);
        let neg_a = -inv_d.scale(tc.radius);
        // δ²/|D|², as (δ/|D|)² so that a tiny |D| with a tiny δ neither overflows nor gives ∞·0.
        let rel_core = delta2.sqrt() * inv_d.re.hypot(inv_d.im);
        let rel_core2 = rel_core * rel_core;
        // Ñ_pr = B^p B̄^r N_pr, p + r < q.
        let (bre, bim) = powers(b, q);
        for p in 0..q {
            let bp = C64::new(bre[p], bim[p]);
            for r in 0..q - p {
                let k = p * Q_MAX + r;
                let br = C64::new(bre[r], -bim[r]);
                let v = bp * br * C64::new(mom.re[k], mom.im[k]);
                nt.re[k] = v.re;
                nt.im[k] = v.im;
            }
        }
        // acc[j][l] = Σ_m (−δ²/|D|²)^m Σ_p c^m_jp Σ_r c^(m−1)_lr Ñ_pr over j + p < q_m and
        // p + r < q_m, on rows of l in whole chunks of CHUNK (each chunk one vector; the output
        // keeps j + l < q). That is every term of total degree j + p + l + r < q_m and some of
        // higher degree: more terms of the same series, so the truncation error stays within the
        // bound of the terms left out.
        for j in 0..q {
            acc.re[j * Q_MAX..(j + 1) * Q_MAX].fill(0.0);
            acc.im[j * Q_MAX..(j + 1) * Q_MAX].fill(0.0);
        }
        let mut fm = 1.0;
        for (m, &qm) in (1..=M_MAX).zip(orders) {
            let qm = qm as usize;
            if qm == 0 {
                break;
            }
            fm *= -rel_core2;
            let cl = &tb.multi[m - 1];
            let cj = &tb.multi[m];
            // x[p][l] = Σ_{r < q_m − p} Ñ_pr c^(m−1)_rl (c^(m−1) is symmetric), for l < q_m − p
            // rounded up to whole chunks (the extra terms are of higher degree).
            for p in 0..qm {
                let row = p * Q_MAX;
                let (n, xr, xi) = (qm - p, &mut x.re[row..], &mut x.im[row..]);
                let (nr, ni) = (&nt.re[row..row + n], &nt.im[row..row + n]);
                match width(n) / CHUNK {
                    1 => row_times::<1>(nr, ni, cl, xr, xi),
                    2 => row_times::<2>(nr, ni, cl, xr, xi),
                    3 => row_times::<3>(nr, ni, cl, xr, xi),
                    _ => row_times::<{ Q_MAX / CHUNK }>(nr, ni, cl, xr, xi),
                }
            }
            // acc[j][l] += (−δ²/|D|²)^m Σ_p c^m_jp x[p][l], for l < q_m − j − p rounded up to
            // whole chunks.
            for j in 0..qm {
                let row = j * Q_MAX;
                let (n, c) = (qm - j, &cj[row..row + qm - j]);
                let (ar, ai) = (&mut acc.re[row..], &mut acc.im[row..]);
                match width(n) / CHUNK {
                    1 => add_rows_times::<1>(c, fm, &x.re, &x.im, ar, ai),
                    2 => add_rows_times::<2>(c, fm, &x.re, &x.im, ar, ai),
                    3 => add_rows_times::<3>(c, fm, &x.re, &x.im, ar, ai),
                    _ => add_rows_times::<{ Q_MAX / CHUNK }>(c, fm, &x.re, &x.im, ar, ai),
                }
            }
        }
        // out[j][l] += D^−1 (−A)^j conj(−A)^l acc[j][l], j + l < q.
        let (are, aim) = powers(neg_a, q);
        for j in 0..q {
            let f = inv_d * C64::new(are[j], aim[j]);
            let row = j * Q_MAX;
            for l in 0..q - j {
                let v = f * C64::new(are[l], -aim[l]) * C64::new(acc.re[row + l], acc.im[row + l]);
                out.re[row + l] += v.re;
                out.im[row + l] += v.im;
            }
        }
    }
}

/// Add the parent's local coefficients (total degree < n), re-centred on the child:
/// η_parent = a η_child + b, a = r_c/r_p, b = (c_c − c_p)/r_p: L_child = T L T^H, exactly.
#[allow(clippy::too_many_arguments)]
pub(super) fn l2l(
    parent: &Poly,
    n: usize,
    pc: &Cell,
    cc: &Cell,
    tb: &Tables,
    ws: &mut Scratch,
    out: &mut Poly,
) {
    let q = n.min(Q_MAX);
    let a = ratio(cc.radius, pc.radius);
    let b = over(C64::new(cc.cx - pc.cx, cc.cy - pc.cy), pc.radius);
    // T[j'][j] = C(j, j') a^j' b^(j−j') (j ≥ j') is the transpose of the shift matrix S, and
    // conj(T[l'][l]) = S^H[l][l'] for l' ≤ l.
    let Scratch { a: sm, b: sh, c: z } = ws;
    shift_matrix(a, b, q, tb, sm, sh);
    // z[j'][l] = Σ_{j ≥ j'} T[j'][j] L[j][l] with T[j'][j] = S[j][j'], for l < n − j.
    for jj in 0..q {
        let w = q.min(n - jj);
        z.re[jj * Q_MAX..jj * Q_MAX + w].fill(0.0);
        z.im[jj * Q_MAX..jj * Q_MAX + w].fill(0.0);
    }
    for jj in 0..q {
        let row = jj * Q_MAX;
        for j in jj..q {
            let w = q.min(n - j);
            let f = C64::new(sm.re[j * Q_MAX + jj], sm.im[j * Q_MAX + jj]);
            let src = j * Q_MAX;
            axpy(
                &mut z.re[row..row + w],
                &mut z.im[row..row + w],
                f,
                &parent.re[src..src + w],
                &parent.im[src..src + w],
            );
        }
    }
    // out[j'][l'] += Σ_{l ≥ l'} z[j'][l] conj(T[l'][l]), and conj(T[l'][l]) = conj(S[l][l']): row l
    // of S, conjugated, for l' ≤ l.
    for jj in 0..q {
        let row = jj * Q_MAX;
        for l in 0..q.min(n - jj) {
            let f = C64::new(z.re[row + l], z.im[row + l]);
            axpy_conj(
                &mut out.re[row..row + l + 1],
                &mut out.im[row..row + l + 1],
                f,
                &sm.re[l * Q_MAX..l * Q_MAX + l + 1],
                &sm.im[l * Q_MAX..l * Q_MAX + l + 1],
            );
        }
    }
}

/// Smallest total degree n' ≤ n such that dropping every L_jl with j + l ≥ n' changes the correction
/// by at most `eps` anywhere in the cell (|η| ≤ 1 there and in every descendant, so by at most the
/// sum of the dropped |L_jl|).
pub(super) fn truncate(loc: &Poly, n: usize, eps: f64) -> usize {
    let n = n.min(2 * Q_MAX - 1);
    let mut by_degree = [0.0f64; 2 * Q_MAX];
    for j in 0..Q_MAX.min(n) {
        for l in 0..Q_MAX.min(n - j) {
            let k = j * Q_MAX + l;
            by_degree[j + l] += loc.re[k].abs() + loc.im[k].abs();
        }
    }
    let (mut tail, mut d) = (0.0, n);
    while d > 0 && tail + by_degree[d - 1] <= eps {
        tail += by_degree[d - 1];
        d -= 1;
    }
    d
}

wide! {
    /// Add the correction Σ_{j+l<n} L_jl η^j η̄^l, η = (z − c)/r, at each lane's z = (bx, by) to
    /// (fr, fi) (Horner in η̄, then in η; the lanes are independent).
    pub(super) fn l2p_block(
        loc: &Poly,
        n: usize,
        cell: &Cell,
        bx: &[f64; BLOCK],
        by: &[f64; BLOCK],
        fr: &mut [f64; BLOCK],
        fi: &mut [f64; BLOCK],
    ) {
        let (er, ei) = super::local_lanes(cell, bx, by);
        let (mut ar, mut ai) = ([0.0; BLOCK], [0.0; BLOCK]);
        for j in (0..Q_MAX.min(n)).rev() {
            let (mut sr, mut si) = ([0.0; BLOCK], [0.0; BLOCK]);
            for l in (0..Q_MAX.min(n - j)).rev() {
                let (cr, ci) = (loc.re[j * Q_MAX + l], loc.im[j * Q_MAX + l]);
                for i in 0..BLOCK {
                    // s·η̄ + c, with η̄ = (er, −ei).
                    let re = sr[i] * er[i] + si[i] * ei[i];
                    let im = si[i] * er[i] - sr[i] * ei[i];
                    (sr[i], si[i]) = (re + cr, im + ci);
                }
            }
            for i in 0..BLOCK {
                let re = ar[i] * er[i] - ai[i] * ei[i];
                let im = ar[i] * ei[i] + ai[i] * er[i];
                (ar[i], ai[i]) = (re + sr[i], im + si[i]);
            }
        }
        for i in 0..BLOCK {
            fr[i] += ar[i];
            fi[i] += ai[i];
        }
    }
}
