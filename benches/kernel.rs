//! Direct point-vortex sums, in pair interactions per second (criterion `Throughput::Elements`).
//!
//! - `direct_self_induction/N`: regularised wake self-induction on the default (fastest) SIMD path,
//!   N = 1e3, 1e4, 3e4;
//! - `simd_path/NAME`: the same at N = 1e4 on every path this CPU runs;
//! - `plate_wake/threads=T`: 120 plate points against 30,000 wake vortices (few targets, many
//!   sources), on rayon pools of 1 and 2 threads, to show that both cores are used.
//!
//! Run: `cargo bench --bench kernel` (the machine must be otherwise idle for stable figures).
use aeroharvest::kernel::{induced_velocity, induced_velocity_with, self_induced_velocity, Simd};
use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use std::hint::black_box;

/// A wake-like strip: one vortex per 4 mm along x, 5 cm high, circulations of both signs.
fn cloud(n: usize) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    let x = (0..n)
        .map(|i| (i as f64) * 4e-3 + (i as f64 * 0.7).sin() * 1e-4)
        .collect();
    let y = (0..n)
        .map(|i| 0.025 * (1.0 + (i as f64 * 0.3).cos()))
        .collect();
    let g = (0..n).map(|i| 1e-2 * (i as f64 * 1.3).sin()).collect();
    (x, y, g)
}

const DELTA: f64 = 1e-3;

fn bench_direct(c: &mut Criterion) {
    let mut group = c.benchmark_group("direct_self_induction");
    group.sample_size(10);
    for &n in &[1_000usize, 10_000, 30_000] {
        let (x, y, g) = cloud(n);
        let (mut u, mut v) = (vec![0.0; n], vec![0.0; n]);
        group.throughput(Throughput::Elements((n * n) as u64));
        group.bench_with_input(BenchmarkId::from_parameter(n), &n, |b, _| {
            b.iter(|| self_induced_velocity(black_box(&x), &y, &g, DELTA, &mut u, &mut v))
        });
    }
    group.finish();
}

fn bench_paths(c: &mut Criterion) {
    let mut group = c.benchmark_group("simd_path");
    group.sample_size(10);
    let n = 10_000;
    let (x, y, g) = cloud(n);
    let (mut u, mut v) = (vec![0.0; n], vec![0.0; n]);
    group.throughput(Throughput::Elements((n * n) as u64));
    for p in Simd::ALL.into_iter().filter(|p| p.available()) {
        group.bench_function(p.name(), |b| {
            b.iter(|| {
                induced_velocity_with(p, black_box(&x), &y, &x, &y, &g, DELTA, &mut u, &mut v)
            })
        });
    }
    group.finish();
}

fn bench_plate_wake(c: &mut Criterion) {
    let mut group = c.benchmark_group("plate_wake");
    group.sample_size(20);
    let (m, n) = (120, 30_000);
    let (sx, sy, sg) = cloud(n);
    let tx: Vec<f64> = (0..m)
        .map(|i| -0.06 + 0.25 * (i % 60) as f64 / 60.0)
        .collect();
    let ty: Vec<f64> = (0..m)
        .map(|i| if i < 60 { 0.125 } else { -0.125 })
        .collect();
    let (mut u, mut v) = (vec![0.0; m], vec![0.0; m]);
    group.throughput(Throughput::Elements((m * n) as u64));
    for threads in [1usize, 2] {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .expect("thread pool");
        group.bench_function(format!("threads={threads}"), |b| {
            b.iter(|| {
                pool.install(|| {
                    induced_velocity(black_box(&tx), &ty, &sx, &sy, &sg, 0.0, &mut u, &mut v)
                })
            })
        });
    }
    group.finish();
}

criterion_group!(benches, bench_direct, bench_paths, bench_plate_wake);
criterion_main!(benches);
