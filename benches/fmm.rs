//! FMM against direct wake self-induction on a wake-like cloud (two rolled-up sheets), N = 1e3 … 1e6
//! (direct up to 1e5), tol 1e-10, δ = 0; the FMM with the simulator's Krasny core (δ = Δx) up to
//! 1e5; and the simulator's plate case: 120 targets against a prebuilt 30,000-vortex source tree.
//!
//! `cargo bench --bench fmm` (everything; the direct N = 1e5 point alone takes minutes), or e.g.
//! `cargo bench --bench fmm -- 'fmm_self/'`.
use aeroharvest::fmm::{self_induced_velocity_fmm, SourceTree};
use aeroharvest::kernel::{induced_velocity, self_induced_velocity};
use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use std::hint::black_box;
use std::time::Duration;

#[path = "../examples/common/wake_cloud.rs"]
mod wake_cloud;

/// The FMM probe's wake-like cloud over 100 m.
fn wake(n: usize) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    wake_cloud::wake(n, 100.0)
}

/// Two rolled-up wake sheets, 100 m long, 0.125 m apart at the plates (y = ±0.0625 m), a spiral every 0.5 m
/// (the same cloud as scripts/bench_fmm.py and tests/test_fmm.py).
const TOL: f64 = 1e-10;

fn bench_self(c: &mut Criterion) {
    let mut group = c.benchmark_group("fmm_self");
    group
        .sample_size(10)
        .warm_up_time(Duration::from_millis(500));
    for &n in &[
        1_000usize, 3_000, 10_000, 30_000, 100_000, 300_000, 1_000_000,
    ] {
        let (x, y, g) = wake(n);
        let (mut u, mut v) = (vec![0.0; n], vec![0.0; n]);
        group.throughput(Throughput::Elements(n as u64));
        group.bench_with_input(BenchmarkId::from_parameter(n), &n, |b, _| {
            b.iter(|| self_induced_velocity_fmm(black_box(&x), &y, &g, 0.0, TOL, &mut u, &mut v))
        });
    }
    group.finish();
    let mut group = c.benchmark_group("direct_self");
    group
        .sample_size(10)
        .warm_up_time(Duration::from_millis(500));
    for &n in &[1_000usize, 3_000, 10_000, 30_000, 100_000] {
        let (x, y, g) = wake(n);
        let (mut u, mut v) = (vec![0.0; n], vec![0.0; n]);
        group.throughput(Throughput::Elements(n as u64));
        group.bench_with_input(BenchmarkId::from_parameter(n), &n, |b, _| {
            b.iter(|| self_induced_velocity(black_box(&x), &y, &g, 0.0, &mut u, &mut v))
        });
    }
    group.finish();
}

/// With the Krasny core of the simulator (δ = Δx = 0.25/30 m): the FMM carries it into the far field
/// with its core correction. The cloud is the same 100 m sheet, so δ is 0.4–40 spacings.
fn bench_self_core(c: &mut Criterion) {
    const DELTA: f64 = 0.25 / 30.0;
    let mut group = c.benchmark_group("fmm_self_core");
    group
        .sample_size(10)
        .warm_up_time(Duration::from_millis(500));
    for &n in &[1_000usize, 10_000, 100_000] {
        let (x, y, g) = wake(n);
        let (mut u, mut v) = (vec![0.0; n], vec![0.0; n]);
        group.throughput(Throughput::Elements(n as u64));
        group.bench_with_input(BenchmarkId::from_parameter(n), &n, |b, _| {
            b.iter(|| self_induced_velocity_fmm(black_box(&x), &y, &g, DELTA, TOL, &mut u, &mut v))
        });
    }
    group.finish();
}

fn bench_plate_targets(c: &mut Criterion) {
    let (x, y, g) = wake(30_000);
    let tx: Vec<f64> = (0..120)
        .map(|i| -0.25 + 0.25 * (i % 60) as f64 / 60.0)
        .collect();
    let ty: Vec<f64> = (0..120)
        .map(|i| if i < 60 { 0.0625 } else { -0.0625 })
        .collect();
    let (mut u, mut v) = (vec![0.0; 120], vec![0.0; 120]);
    let tree = SourceTree::new(&x, &y, &g, 0.0, TOL);
    let mut group = c.benchmark_group("plate_120_vs_wake_30k");
    group.sample_size(20);
    group.bench_function("fmm_build", |b| {
        b.iter(|| SourceTree::new(black_box(&x), &y, &g, 0.0, TOL))
    });
    group.bench_function("fmm_eval", |b| {
        b.iter(|| tree.eval(black_box(&tx), &ty, &mut u, &mut v))
    });
    group.bench_function("direct", |b| {
        b.iter(|| induced_velocity(black_box(&tx), &ty, &x, &y, &g, 0.0, &mut u, &mut v))
    });
    group.finish();
}

criterion_group!(benches, bench_self, bench_self_core, bench_plate_targets);
criterion_main!(benches);
