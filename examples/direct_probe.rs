//! Direct self-induction: the two-way self-sum (`self_induced_velocity`) against the one-way sum
//! with the targets as sources (`induced_velocity(x, x)`), alternated, medians.
//!
//! `cargo run --release --example direct_probe -- N [N ...]` (REPS=k repeats, 21 by default; each
//! call on a rayon worker, as the Python bindings and the simulator make it; LENGTH=m sets the
//! cloud's extent, 20 by default). Prints N, the two medians (ms), their ratio and the largest
//! difference relative to max|u|.
use aeroharvest::kernel::{induced_velocity, self_induced_velocity};
use std::time::Instant;

#[path = "common/wake_cloud.rs"]
mod wake_cloud;
use wake_cloud::wake;

fn median(mut t: Vec<f64>) -> f64 {
    t.sort_by(|a, b| a.partial_cmp(b).unwrap());
    t[t.len() / 2]
}

fn main() {
    let reps: usize = std::env::var("REPS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(21);
    let length: f64 = std::env::var("LENGTH")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(20.0);
    let delta = 0.008333333333333333;
    println!("# threads {}", rayon::current_num_threads());
    for n in std::env::args()
        .skip(1)
        .map(|a| a.parse::<usize>().expect("N"))
    {
        let (x, y, g) = wake(n, length);
        let (mut u1, mut v1, mut u2, mut v2) =
            (vec![0.0; n], vec![0.0; n], vec![0.0; n], vec![0.0; n]);
        let (mut t_two, mut t_one) = (Vec::new(), Vec::new());
        for _ in 0..reps {
            let t0 = Instant::now();
            rayon::scope(|_| self_induced_velocity(&x, &y, &g, delta, &mut u1, &mut v1));
            t_two.push(t0.elapsed().as_secs_f64());
            let t0 = Instant::now();
            rayon::scope(|_| induced_velocity(&x, &y, &x, &y, &g, delta, &mut u2, &mut v2));
            t_one.push(t0.elapsed().as_secs_f64());
        }
        let scale = u2.iter().chain(&v2).fold(0.0f64, |m, a| m.max(a.abs()));
        let err = u1
            .iter()
            .zip(&u2)
            .chain(v1.iter().zip(&v2))
            .fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
        let (a, b) = (1e3 * median(t_two), 1e3 * median(t_one));
        println!(
            "{n} two-way {a:.3} ms  one-way {b:.3} ms  ratio {:.2}  diff {:.1e}",
            b / a,
            err / scale
        );
    }
}
