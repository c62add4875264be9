//! Direct wake self-induction: pair interactions per second at N = 1e3, 1e4, 3e4.
use aeroharvest::kernel::self_induced_velocity;
use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use std::hint::black_box;

fn cloud(n: usize) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    let x = (0..n)
        .map(|i| (i as f64) * 1e-3 + (i as f64 * 0.7).sin() * 1e-2)
        .collect();
    let y = (0..n).map(|i| (i as f64 * 0.3).cos() * 1e-2).collect();
    let g = (0..n).map(|i| (i as f64 * 1.3).sin()).collect();
    (x, y, g)
}

fn bench_direct(c: &mut Criterion) {
    let mut group = c.benchmark_group("direct_self_induction");
    group.sample_size(10);
    for &n in &[1_000usize, 10_000, 30_000] {
        let (x, y, g) = cloud(n);
        let (mut u, mut v) = (vec![0.0; n], vec![0.0; n]);
        group.throughput(Throughput::Elements((n * n) as u64));
        group.bench_with_input(BenchmarkId::from_parameter(n), &n, |b, _| {
            b.iter(|| self_induced_velocity(black_box(&x), &y, &g, 1e-3, &mut u, &mut v))
        });
    }
    group.finish();
}

criterion_group!(benches, bench_direct);
criterion_main!(benches);
