//! Probe of the FMM on the wake-like cloud: time, work counts and (optionally) error against direct.
//!
//! `cargo run --release --example fmm_probe -- N TOL LEAF THETA DELTA LENGTH [check]`
//! (two rolled-up sheets of N/2 vortices over LENGTH m, Krasny core DELTA m; "check" also runs the
//! direct sum and prints max|u_fmm − u_direct| / max|u_direct|; REPS=k sets the repeats, 5 by default; SCOPE=1 runs each on a
//! rayon worker, as the Python bindings do; DUMP=PATH writes the velocities). LENGTH may instead be `file:PATH`,
//! a little-endian f64 file of (x, y, Γ) rows (e.g. a simulator wake); N is then ignored.
use aeroharvest::fmm::{FmmParams, SourceTree};
use aeroharvest::kernel::self_induced_velocity;
use std::time::Instant;

#[path = "common/wake_cloud.rs"]
mod wake_cloud;
use wake_cloud::wake;

fn main() {
    let a: Vec<String> = std::env::args().collect();
    let arg = |i: usize, d: &str| a.get(i).cloned().unwrap_or_else(|| d.to_string());
    let n: usize = arg(1, "10000").parse().unwrap();
    let tol: f64 = arg(2, "1e-10").parse().unwrap();
    let leaf: usize = arg(3, &aeroharvest::fmm::DEFAULT_LEAF_SIZE_CORE.to_string())
        .parse()
        .unwrap();
    let theta: f64 = arg(4, "0.5").parse().unwrap();
    let delta: f64 = arg(5, "0.008333333333333333").parse().unwrap();
    let source = arg(6, "100");
    let check = a.iter().any(|s| s == "check");
    let (x, y, g) = match source.strip_prefix("file:") {
        Some(path) => {
            let bytes = std::fs::read(path).expect("readable file");
            let v: Vec<f64> = bytes
                .chunks_exact(8)
                .map(|c| f64::from_le_bytes(c.try_into().unwrap()))
                .collect();
            let rows = v.chunks_exact(3);
            (
                rows.clone().map(|r| r[0]).collect(),
                rows.clone().map(|r| r[1]).collect(),
                rows.map(|r| r[2]).collect(),
            )
        }
        None => wake(n, source.parse().unwrap()),
    };
    let n = x.len();
    let length = &source;
    let params = FmmParams {
        leaf_size: leaf,
        theta,
        order: None,
    };
    let (mut u, mut v) = (vec![0.0; n], vec![0.0; n]);
    let mut times = Vec::new();
    let mut builds = Vec::new();
    let mut work = (0, 0, 0, 0);
    let mut separated = 0;
    let reps: usize = std::env::var("REPS")
        .ok()
        .and_then(|r| r.parse().ok())
        .unwrap_or(5)
        .max(1);
    // SCOPE=1 runs each repeat on a rayon worker, as the Python bindings run every call.
    let scoped = std::env::var("SCOPE").is_ok_and(|s| s == "1");
    for _ in 0..reps {
        let mut rep = || {
            let t0 = Instant::now();
            let st = SourceTree::with_params(&x, &y, &g, delta, tol, params);
            builds.push(t0.elapsed().as_secs_f64() * 1e3);
            st.eval_self(&mut u, &mut v);
            times.push(t0.elapsed().as_secs_f64() * 1e3);
            work = st.self_work();
            separated = st.direct_in_separated_pairs();
        };
        if scoped {
            rayon::scope(|_| rep());
        } else {
            rep();
        }
    }
    times.sort_by(|a, b| a.partial_cmp(b).unwrap());
    builds.sort_by(|a, b| a.partial_cmp(b).unwrap());
    let (cells, m2l, m2p, direct) = work;
    print!(
        "N {n} tol {tol:e} leaf {leaf} theta {theta} delta {delta} length {length}: {:.2} ms \
         (median of {reps}; tree and moments {:.2} ms); cells {cells}, M2L {m2l}, M2P {m2p}, \
         direct pairs/N^2 {:.4} ({:.1} % of them in θ-separated leaf pairs)",
        times[reps / 2],
        builds[reps / 2],
        direct as f64 / (n as f64 * n as f64),
        100.0 * separated as f64 / direct.max(1) as f64
    );
    // DUMP=PATH writes the velocities (u then v, little-endian f64, input order): for bit-for-bit
    // comparisons of two builds.
    if let Ok(path) = std::env::var("DUMP") {
        let bytes: Vec<u8> = u.iter().chain(&v).flat_map(|f| f.to_le_bytes()).collect();
        std::fs::write(&path, bytes).expect("writable DUMP path");
    }
    if check {
        let (mut ud, mut vd) = (vec![0.0; n], vec![0.0; n]);
        let t0 = Instant::now();
        self_induced_velocity(&x, &y, &g, delta, &mut ud, &mut vd);
        let td = t0.elapsed().as_secs_f64() * 1e3;
        let scale = ud.iter().chain(&vd).fold(0.0f64, |m, b| m.max(b.abs()));
        let err = (0..n).fold(0.0f64, |m, i| {
            m.max((u[i] - ud[i]).abs()).max((v[i] - vd[i]).abs())
        });
        print!("; direct {td:.2} ms; err {:.2e}", err / scale);
    }
    println!();
}
