//! Probe: time, work counts and error of FMM self-induction on the wake cloud of benches/fmm.rs
//! (without its random spiral phase). Usage:
//! `cargo run --release --example fmm_probe -- N TOL LEAF THETA DELTA [check] [ORDER]`.
//! With `check`, the error is measured against the direct sum at every 37th target.
use aeroharvest::fmm::{FmmParams, SourceTree};
use std::time::Instant;

fn wake(n: usize) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    let (mut x, mut y, mut g) = (Vec::new(), Vec::new(), Vec::new());
    let per = n / 2;
    let length = 100.0;
    for sheet in 0..2 {
        let sg = if sheet == 0 { 1.0 } else { -1.0 };
        for k in 0..per {
            let s = k as f64 / per as f64 * length;
            let phase = (s / 0.5).fract();
            let centre = (s / 0.5).floor() * 0.5 + 0.25;
            let ang = 12.0 * phase;
            let rad = 0.06 * phase.sqrt();
            x.push(centre + rad * ang.cos());
            y.push(sg * (0.0625 + rad * ang.sin()));
            g.push(sg * 0.01 * (6.0 * phase).sin());
        }
    }
    (x, y, g)
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let n: usize = args.get(1).map(|s| s.parse().unwrap()).unwrap_or(100_000);
    let tol: f64 = args.get(2).map(|s| s.parse().unwrap()).unwrap_or(1e-10);
    let leaf: usize = args.get(3).map(|s| s.parse().unwrap()).unwrap_or(64);
    let theta: f64 = args.get(4).map(|s| s.parse().unwrap()).unwrap_or(0.5);
    let delta: f64 = args.get(5).map(|s| s.parse().unwrap()).unwrap_or(0.0);
    let check = args.get(6).map(|s| s == "check").unwrap_or(false);
    let (x, y, g) = wake(n);
    let order: Option<usize> = args.get(7).map(|s| s.parse().unwrap());
    let params = FmmParams {
        leaf_size: leaf,
        theta,
        order,
    };
    let (mut u, mut v) = (vec![0.0; n], vec![0.0; n]);
    let mut times = vec![];
    let mut tb = vec![];
    for _ in 0..5 {
        let t0 = Instant::now();
        let st = SourceTree::with_params(&x, &y, &g, delta, tol, params);
        let t1 = Instant::now();
        st.eval_self(&mut u, &mut v);
        times.push(t0.elapsed().as_secs_f64());
        tb.push((t1 - t0).as_secs_f64());
    }
    times.sort_by(|a, b| a.partial_cmp(b).unwrap());
    tb.sort_by(|a, b| a.partial_cmp(b).unwrap());
    let st = SourceTree::with_params(&x, &y, &g, delta, tol, params);
    println!(
        "n {n} tol {tol} leaf {leaf} theta {theta} p {} work {:?} median {:.2} ms (build {:.2} ms)",
        st.order(),
        st.self_work(),
        times[2] * 1e3,
        tb[2] * 1e3
    );
    if check {
        // Direct reference at every 37th target (scale = max over those targets).
        let idx: Vec<usize> = (0..n).step_by(37).collect();
        let tx: Vec<f64> = idx.iter().map(|&i| x[i]).collect();
        let ty: Vec<f64> = idx.iter().map(|&i| y[i]).collect();
        let (mut ud, mut vd) = (vec![0.0; idx.len()], vec![0.0; idx.len()]);
        aeroharvest::kernel::induced_velocity(&tx, &ty, &x, &y, &g, delta, &mut ud, &mut vd);
        let scale = ud.iter().chain(&vd).fold(0.0f64, |a, b| a.max(b.abs()));
        let err = idx.iter().enumerate().fold(0.0f64, |a, (k, &i)| {
            a.max((u[i] - ud[k]).abs()).max((v[i] - vd[k]).abs())
        });
        println!("  rel err {:.3e}", err / scale);
    }
}
