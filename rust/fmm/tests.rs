//! Unit tests of the FMM against the direct sum of kernel.rs.
use super::*;
use crate::kernel::{induced_velocity, self_induced_velocity};

/// Deterministic pseudo-random numbers in [0, 1) (SplitMix64), so the tests need no extra crate.
struct Rng(u64);
impl Rng {
    fn next(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
    }
}

type Cloud = (Vec<f64>, Vec<f64>, Vec<f64>);

fn uniform(n: usize, seed: u64) -> Cloud {
    let mut r = Rng(seed);
    let x = (0..n).map(|_| r.next()).collect();
    let y = (0..n).map(|_| r.next()).collect();
    let g = (0..n).map(|_| r.next() - 0.5).collect();
    (x, y, g)
}

/// Two rolled-up sheets, as a wake: `length` m long, 0.25 m high, spirals every 0.5 m.
fn wake(n: usize, length: f64) -> Cloud {
    let (mut x, mut y, mut g) = (Vec::new(), Vec::new(), Vec::new());
    let per = n / 2;
    for sheet in 0..2 {
        let y0 = if sheet == 0 { 0.0625 } else { -0.0625 };
        for k in 0..per {
            let s = k as f64 / per as f64 * length;
            let phase = (s / 0.5).fract();
            let centre = (s / 0.5).floor() * 0.5 + 0.25;
            let ang = 12.0 * phase;
            let rad = 0.06 * phase.sqrt();
            x.push(centre + rad * ang.cos() + 0.001 * (k as f64).sin());
            y.push(y0 + rad * ang.sin() * if sheet == 0 { 1.0 } else { -1.0 });
            g.push((if sheet == 0 { 1.0 } else { -1.0 }) * 0.01 * (6.0 * phase).sin());
        }
    }
    (x, y, g)
}

fn rel_err(u: &[f64], v: &[f64], ud: &[f64], vd: &[f64]) -> f64 {
    let scale = ud.iter().chain(vd).fold(0.0f64, |a, b| a.max(b.abs()));
    let err = (0..u.len()).fold(0.0f64, |a, i| {
        a.max((u[i] - ud[i]).abs()).max((v[i] - vd[i]).abs())
    });
    if scale > 0.0 {
        err / scale
    } else {
        err
    }
}

fn self_err(c: &Cloud, delta: f64, tol: f64, params: FmmParams) -> f64 {
    let n = c.0.len();
    let (mut u, mut v, mut ud, mut vd) = (vec![0.0; n], vec![0.0; n], vec![0.0; n], vec![0.0; n]);
    SourceTree::with_params(&c.0, &c.1, &c.2, delta, tol, params).eval_self(&mut u, &mut v);
    self_induced_velocity(&c.0, &c.1, &c.2, delta, &mut ud, &mut vd);
    assert!(u.iter().chain(&v).all(|a| a.is_finite()));
    rel_err(&u, &v, &ud, &vd)
}

fn small_leaves() -> FmmParams {
    FmmParams {
        leaf_size: 4,
        ..FmmParams::default()
    }
}

#[test]
fn unit_vortex_convention_through_far_field() {
    // Leaf size 1 puts the vortex and the target in separate, well separated cells (M2P/M2L path).
    let params = FmmParams {
        leaf_size: 1,
        ..FmmParams::default()
    };
    let st = SourceTree::with_params(&[0.0, 10.0], &[0.0, 0.0], &[1.0, 0.0], 0.0, 1e-12, params);
    let (mut u, mut v) = ([0.0; 2], [0.0; 2]);
    st.eval(&[1.0, 0.0], &[0.0, 1.0], &mut u, &mut v);
    assert!(
        (v[0] + INV_TWO_PI).abs() < 1e-14 && u[0].abs() < 1e-14,
        "{u:?} {v:?}"
    );
    assert!(
        (u[1] - INV_TWO_PI).abs() < 1e-14 && v[1].abs() < 1e-14,
        "{u:?} {v:?}"
    );
}

#[test]
fn uniform_cloud_meets_tolerance() {
    let c = uniform(3000, 1);
    for &tol in &[1e-6, 1e-8, 1e-10, 1e-12, 1e-13] {
        let e = self_err(&c, 0.0, tol, FmmParams::default());
        assert!(e <= tol, "tol {tol}: error {e}");
        let e = self_err(&c, 0.0, tol, small_leaves());
        assert!(e <= tol, "tol {tol}, small leaves: error {e}");
    }
}

#[test]
fn wake_sheet_meets_tolerance_with_and_without_core() {
    let c = wake(6000, 100.0);
    for &tol in &[1e-6, 1e-10, 1e-13] {
        for &delta in &[0.0, 1e-6, 0.25 / 30.0] {
            let e = self_err(&c, delta, tol, FmmParams::default());
            assert!(e <= tol, "tol {tol} delta {delta}: error {e}");
        }
    }
}

#[test]
fn error_falls_with_order() {
    let c = uniform(2000, 7);
    let errs: Vec<f64> = [4, 8, 16, 24]
        .iter()
        .map(|&p| {
            self_err(
                &c,
                0.0,
                1e-13,
                FmmParams {
                    order: Some(p),
                    leaf_size: 8,
                    ..FmmParams::default()
                },
            )
        })
        .collect();
    for w in errs.windows(2) {
        assert!(w[1] < 0.1 * w[0], "{errs:?}");
    }
}

#[test]
fn distinct_targets_meet_tolerance() {
    let s = wake(20000, 60.0);
    let t = uniform(120, 3);
    let tx: Vec<f64> = t.0.iter().map(|x| 0.25 * x - 0.3).collect();
    let ty: Vec<f64> = t.1.iter().map(|y| 0.1 * y - 0.05).collect();
    for &tol in &[1e-6, 1e-10, 1e-13] {
        let (mut u, mut v, mut ud, mut vd) = (
            vec![0.0; 120],
            vec![0.0; 120],
            vec![0.0; 120],
            vec![0.0; 120],
        );
        for &delta in &[0.0, 0.25 / 30.0] {
            induced_velocity_fmm(&tx, &ty, &s.0, &s.1, &s.2, delta, tol, &mut u, &mut v);
            induced_velocity(&tx, &ty, &s.0, &s.1, &s.2, delta, &mut ud, &mut vd);
            let e = rel_err(&u, &v, &ud, &vd);
            assert!(e <= tol, "tol {tol} delta {delta}: {e}");
        }
    }
}

#[test]
fn empty_and_degenerate_sets() {
    let (mut u, mut v) = (vec![1.0; 3], vec![1.0; 3]);
    induced_velocity_fmm(
        &[0.0, 1.0, 2.0],
        &[0.0; 3],
        &[],
        &[],
        &[],
        0.1,
        1e-10,
        &mut u,
        &mut v,
    );
    assert_eq!((u, v), (vec![0.0; 3], vec![0.0; 3]));
    let (mut u, mut v) = (vec![], vec![]);
    self_induced_velocity_fmm(&[], &[], &[], 0.0, 1e-10, &mut u, &mut v);
    // All points coincident: every velocity is exactly 0.
    let n = 500;
    let (mut u, mut v) = (vec![1.0; n], vec![1.0; n]);
    self_induced_velocity_fmm(
        &vec![0.3; n],
        &vec![-0.2; n],
        &vec![1.0; n],
        0.0,
        1e-10,
        &mut u,
        &mut v,
    );
    assert!(u.iter().chain(&v).all(|&a| a == 0.0));
}

#[test]
fn coincident_pairs_and_close_points() {
    let mut c = uniform(2000, 11);
    for i in 0..500 {
        c.0[1000 + i] = c.0[i]; // exact duplicates
        c.1[1000 + i] = c.1[i];
        c.0[1500 + i] = c.0[i] + 1e-13; // very close
    }
    for &delta in &[0.0, 1e-3] {
        let e = self_err(&c, delta, 1e-10, small_leaves());
        assert!(e <= 1e-10, "delta {delta}: {e}");
    }
}

#[test]
fn extreme_scales_and_aspect_ratios() {
    for &scale in &[1e-150, 1e-8, 1e8, 1e150] {
        let c = uniform(1500, 5);
        let c = (
            c.0.iter().map(|x| x * scale).collect(),
            c.1.iter().map(|y| y * scale).collect(),
            c.2,
        );
        let e = self_err(&c, 0.0, 1e-10, small_leaves());
        assert!(e <= 1e-10, "scale {scale}: {e}");
    }
    // A line 1e6 long and 1e-6 high.
    let c = uniform(3000, 9);
    let c = (
        c.0.iter().map(|x| x * 1e6).collect(),
        c.1.iter().map(|y| y * 1e-6).collect(),
        c.2,
    );
    let e = self_err(&c, 0.0, 1e-10, small_leaves());
    assert!(e <= 1e-10, "line: {e}");
    // Points a few ulps apart, and coordinates near f64::MAX: no panic.
    let x: Vec<f64> = (0..300)
        .map(|i| 1.0 + (i % 3) as f64 * f64::EPSILON)
        .collect();
    let (mut u, mut v) = (vec![0.0; 300], vec![0.0; 300]);
    self_induced_velocity_fmm(&x, &x, &vec![1.0; 300], 0.0, 1e-10, &mut u, &mut v);
    let x: Vec<f64> = (0..300)
        .map(|i| if i % 2 == 0 { 1e308 } else { -1e308 } * (1.0 - i as f64 * 1e-3))
        .collect();
    self_induced_velocity_fmm(&x, &x, &vec![1e300; 300], 1e300, 1e-10, &mut u, &mut v);
}

#[test]
fn bit_identical_for_one_and_two_threads() {
    let c = wake(20000, 50.0);
    let n = c.0.len();
    let run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| {
            let (mut u, mut v) = (vec![0.0; n], vec![0.0; n]);
            self_induced_velocity_fmm(&c.0, &c.1, &c.2, 1e-3, 1e-8, &mut u, &mut v);
            (u, v)
        })
    };
    let (a, b) = (run(1), run(2));
    assert!(a
        .0
        .iter()
        .zip(&b.0)
        .all(|(p, q)| p.to_bits() == q.to_bits()));
    assert!(a
        .1
        .iter()
        .zip(&b.1)
        .all(|(p, q)| p.to_bits() == q.to_bits()));
}

#[test]
fn order_follows_tolerance() {
    assert!(order_for_tol(1e-6, 0.5) < order_for_tol(1e-10, 0.5));
    assert_eq!(order_for_tol(f64::NAN, 0.5), order_for_tol(TOL_MIN, 0.5));
    assert!(order_for_tol(1e-13, 0.5) <= P_MAX);
}

#[test]
fn far_field_is_used_with_and_without_core() {
    // The accuracy tests above mean something only if the expansions carry part of the field.
    let c = wake(20000, 100.0);
    let st = SourceTree::new(&c.0, &c.1, &c.2, 0.0, 1e-10);
    let (_, m2l, m2p, direct) = st.self_work();
    assert!(m2l + m2p > 1000, "{m2l} {m2p}");
    assert!(direct < 20000 * 20000 / 10, "{direct}");
    // A core of 1 cm at tol 1e-10 would need r_min ≥ 0.01/√(1e-11) ≈ 3 km for the singular far
    // field alone: the core correction makes most pairs far all the same, within tolerance (with
    // leaves of DEFAULT_LEAF_SIZE_CORE = 384, more than 7/8 of the pairs).
    let st = SourceTree::new(&c.0, &c.1, &c.2, 0.01, 1e-10);
    let (_, m2l, m2p, direct) = st.self_work();
    assert!(
        m2l + m2p > 300 && direct < 20000 * 20000 / 8,
        "{m2l} {m2p} {direct}"
    );
    assert!(self_err(&c, 0.01, 1e-10, FmmParams::default()) <= 1e-10);
    // A small core at a loose tol: mostly far pairs with the singular expansions alone.
    let st = SourceTree::new(&c.0, &c.1, &c.2, 1e-4, 1e-6);
    let (_, m2l, m2p, direct) = st.self_work();
    assert!(
        m2l + m2p > 100 && direct < 20000 * 20000 / 4,
        "{m2l} {m2p} {direct}"
    );
}

// ---------------------------------------------------------------------------------------------
// The Krasny-core correction (regular.rs), operator by operator.

fn disc(r: &mut Rng, n: usize, cx: f64, cy: f64, radius: f64) -> Cloud {
    let (mut x, mut y, mut g) = (Vec::new(), Vec::new(), Vec::new());
    while x.len() < n {
        let (a, b) = (2.0 * r.next() - 1.0, 2.0 * r.next() - 1.0);
        if a * a + b * b <= 1.0 {
            x.push(cx + radius * a);
            y.push(cy + radius * b);
            g.push(r.next() - 0.5);
        }
    }
    (x, y, g)
}

/// A cell over all the points, centred at (cx, cy) with the given radius (≥ every distance).
fn cell_over(n: usize, cx: f64, cy: f64, radius: f64) -> Cell {
    Cell {
        begin: 0,
        end: n,
        cx,
        cy,
        radius,
        parent: NO_PARENT,
        first_child: 0,
        n_child: 0,
    }
}

/// The correction of one far pair, by the expansions, at each target.
fn corrected_pair(
    s: &Cloud,
    sc: &Cell,
    t: &Cloud,
    tc: &Cell,
    delta2: f64,
    orders: &regular::Orders,
) -> Vec<C64> {
    let tb = regular::Tables::new();
    let q = orders[0] as usize;
    let mut mom = regular::Poly::zero();
    regular::p2m(&s.0, &s.1, &s.2, sc, q, &mut mom);
    regular::mirror(&mut mom, q);
    let mut loc = regular::Poly::zero();
    regular::m2l(
        &mom,
        sc,
        tc,
        delta2,
        orders,
        &tb,
        &mut regular::Scratch::new(),
        &mut loc,
    );
    (0..t.0.len())
        .map(|i| {
            let (bx, by) = ([t.0[i]; BLOCK], [t.1[i]; BLOCK]);
            let (mut fr, mut fi) = ([0.0; BLOCK], [0.0; BLOCK]);
            regular::l2p_block(&loc, 2 * q - 1, tc, &bx, &by, &mut fr, &mut fi);
            C64::new(fr[0], fi[0])
        })
        .collect()
}

/// The exact correction Σ Γ (conj(w)/(|w|² + δ²) − 1/w), w = z − z_k.
fn exact_correction(s: &Cloud, z: C64, delta2: f64) -> C64 {
    let mut acc = ZERO;
    for k in 0..s.0.len() {
        let w = z - C64::new(s.0[k], s.1[k]);
        let r2 = w.re * w.re + w.im * w.im;
        let krasny = C64::new(w.re / (r2 + delta2), -w.im / (r2 + delta2));
        acc += (krasny - w.recip()).scale(s.2[k]);
    }
    acc
}

#[test]
fn core_correction_of_a_pair_meets_its_bound() {
    // The plan's budget is relative to Σ|Γ_s|/|D|; check it on the worst geometry it accepts
    // (t = r_s + r_t over |D| up to θ) and over four decades of δ²/|D|².
    let mut r = Rng(21);
    let mut accepted = 0;
    for &t in &[0.5, 0.3, 0.1] {
        for &b in &[1e-3, 1e-5, 1e-7] {
            for &budget in &[1e-7, 1e-11, 1e-14] {
                let d = 1.0;
                let (rs, rt) = (0.6 * t * d, 0.4 * t * d);
                let s = disc(&mut r, 60, 0.0, 0.0, rs);
                let tg = disc(&mut r, 40, d * 0.8, d * 0.6, rt);
                let (sc, tc) = (cell_over(60, 0.0, 0.0, rs), cell_over(40, 0.8, 0.6, rt));
                let delta2 = b * d * d;
                // None: the orders would exceed Q_MAX (the pair is then split or summed directly).
                let Some(orders) = regular::plan(t, b, budget) else {
                    continue;
                };
                accepted += 1;
                let got = corrected_pair(&s, &sc, &tg, &tc, delta2, &orders);
                let scale: f64 = s.2.iter().map(|g| g.abs()).sum::<f64>() / d;
                for (i, g) in got.iter().enumerate() {
                    let e = exact_correction(&s, C64::new(tg.0[i], tg.1[i]), delta2);
                    let err = (g.re - e.re).hypot(g.im - e.im);
                    // The bound, plus round-off of the exact sum of terms ~ b·scale.
                    assert!(
                        err <= budget * scale + 1e-15 * b * scale * 60.0,
                        "t {t} b {b} budget {budget} orders {orders:?}: {err:e} vs {:e}",
                        budget * scale
                    );
                }
            }
        }
    }
    assert!(accepted >= 12, "{accepted} of 27 pairs planned");
}

#[test]
fn core_correction_needs_more_terms_and_orders_for_tighter_budgets() {
    let loose = regular::plan(0.2, 1e-4, 1e-6).unwrap();
    let tight = regular::plan(0.2, 1e-4, 1e-12).unwrap();
    assert!(tight[0] > loose[0], "{loose:?} {tight:?}");
    let terms = |o: &regular::Orders| o.iter().filter(|&&q| q > 0).count();
    assert!(terms(&tight) > terms(&loose), "{loose:?} {tight:?}");
    // The series diverges once the core reaches the other cell: no plan.
    assert!(regular::plan(0.5, 0.3, 1e-6).is_none());
    assert!(regular::plan(1.0, 1e-6, 1e-6).is_none());
    assert!(regular::plan(f64::NAN, 1e-6, 1e-6).is_none());
}

#[test]
fn double_moment_and_local_shifts_are_exact() {
    let mut r = Rng(5);
    let q = regular::Q_MAX;
    let tb = regular::Tables::new();
    // M2M: moments of a child re-centred on its parent = moments taken about the parent directly.
    let child = disc(&mut r, 30, 0.3, -0.2, 0.25);
    let cc = cell_over(30, 0.3, -0.2, 0.25);
    let pc = cell_over(30, 0.1, 0.0, 0.6);
    let (mut mc, mut direct, mut shifted) = (
        regular::Poly::zero(),
        regular::Poly::zero(),
        regular::Poly::zero(),
    );
    regular::p2m(&child.0, &child.1, &child.2, &cc, q, &mut mc);
    regular::mirror(&mut mc, q);
    regular::p2m(&child.0, &child.1, &child.2, &pc, q, &mut direct);
    regular::mirror(&mut direct, q);
    regular::m2m(
        &mc,
        &cc,
        &pc,
        q,
        &tb,
        &mut regular::Scratch::new(),
        &mut shifted,
    );
    regular::mirror(&mut shifted, q);
    let scale: f64 = child.2.iter().map(|g| g.abs()).sum();
    let (dr, di) = direct.parts();
    let (sr, si) = shifted.parts();
    for k in 0..regular::QQ {
        assert!((dr[k] - sr[k]).abs() <= 1e-13 * scale, "{k}");
        assert!((di[k] - si[k]).abs() <= 1e-13 * scale, "{k}");
    }
    // L2L: a polynomial in η, η̄ re-centred on a child cell takes the same values there.
    let mut parent = regular::Poly::zero();
    {
        let (pr, pi) = parent.parts_mut();
        for j in 0..q {
            for l in 0..q - j {
                pr[j * q + l] = r.next() - 0.5;
                pi[j * q + l] = r.next() - 0.5;
            }
        }
    }
    let cc = cell_over(1, 0.2, 0.1, 0.3);
    let mut child_loc = regular::Poly::zero();
    regular::l2l(
        &parent,
        q,
        &pc,
        &cc,
        &tb,
        &mut regular::Scratch::new(),
        &mut child_loc,
    );
    for _ in 0..20 {
        let (a, b) = (2.0 * r.next() - 1.0, 2.0 * r.next() - 1.0);
        let (bx, by) = ([0.2 + 0.2 * a; BLOCK], [0.1 + 0.2 * b; BLOCK]);
        let (mut f1r, mut f1i, mut f2r, mut f2i) =
            ([0.0; BLOCK], [0.0; BLOCK], [0.0; BLOCK], [0.0; BLOCK]);
        regular::l2p_block(&parent, q, &pc, &bx, &by, &mut f1r, &mut f1i);
        regular::l2p_block(&child_loc, q, &cc, &bx, &by, &mut f2r, &mut f2i);
        assert!((f1r[0] - f2r[0]).abs() < 1e-12 && (f1i[0] - f2i[0]).abs() < 1e-12);
    }
}

#[test]
fn regularised_wake_takes_far_pairs_and_meets_tolerance_at_every_tol() {
    // δ = spacing, as in the simulator: the correction must carry the far field at every tolerance.
    let c = wake(8000, 8000.0 / 2.0 * 0.25 / 30.0);
    for &tol in &[1e-6, 1e-8, 1e-10, 1e-12, 1e-13] {
        let st = SourceTree::new(&c.0, &c.1, &c.2, 0.25 / 30.0, tol);
        let (_, m2l, m2p, direct) = st.self_work();
        assert!(
            m2l + m2p > 100 && direct < 8000 * 8000 / 3,
            "tol {tol}: {m2l} {m2p} {direct}"
        );
        let e = self_err(&c, 0.25 / 30.0, tol, FmmParams::default());
        assert!(e <= tol, "tol {tol}: {e}");
    }
}
