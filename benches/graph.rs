//! Criterion benchmarks of the graph algorithms on seeded uniform random inputs.
//!
//! Hungarian: n×n costs uniform in [0, 1) for n = 10 … 2000, and 1000×2000. Prim: points
//! uniform in the unit cube for n = 100, 1000, 3000, and a 1000-vertex Euclidean distance
//! matrix. The large cases use few samples so a full `cargo bench --bench graph` stays short.

use std::hint::black_box;
use std::time::Duration;

use auvswarm::core::graph::hungarian::hungarian;
use auvswarm::core::graph::prim::{prim_matrix, prim_positions};
use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Uniform [0, 1) costs, rows × cols, from a fixed seed.
fn uniform_costs(rows: usize, cols: usize, seed: u64) -> Vec<Vec<Option<f64>>> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    (0..rows)
        .map(|_| (0..cols).map(|_| Some(rng.random::<f64>())).collect())
        .collect()
}

/// Points uniform in the unit cube, from a fixed seed.
fn uniform_points(n: usize, seed: u64) -> Vec<[f64; 3]> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    (0..n)
        .map(|_| [rng.random(), rng.random(), rng.random()])
        .collect()
}

fn distance_matrix(points: &[[f64; 3]]) -> Vec<Vec<Option<f64>>> {
    points
        .iter()
        .map(|p| {
            points
                .iter()
                .map(|q| {
                    let d2: f64 = (0..3).map(|k| (p[k] - q[k]).powi(2)).sum();
                    Some(d2.sqrt())
                })
                .collect()
        })
        .collect()
}

fn bench_hungarian(c: &mut Criterion) {
    let mut group = c.benchmark_group("hungarian");
    for (rows, cols) in [
        (10, 10),
        (100, 100),
        (500, 500),
        (1000, 1000),
        (2000, 2000),
        (1000, 2000),
    ] {
        let cost = uniform_costs(rows, cols, 42);
        if rows * cols >= 1_000_000 {
            group.sample_size(10);
            group.measurement_time(Duration::from_secs(5));
        }
        group.bench_with_input(
            BenchmarkId::from_parameter(format!("{rows}x{cols}")),
            &cost,
            |b, cost| b.iter(|| hungarian(black_box(cost), false).unwrap()),
        );
    }
    group.finish();
}

fn bench_prim(c: &mut Criterion) {
    let mut group = c.benchmark_group("prim");
    for n in [100, 1000, 3000] {
        let points = uniform_points(n, 7);
        group.bench_with_input(BenchmarkId::new("positions", n), &points, |b, points| {
            b.iter(|| prim_positions(black_box(points), 0).unwrap())
        });
    }
    let matrix = distance_matrix(&uniform_points(1000, 7));
    group.bench_with_input(BenchmarkId::new("matrix", 1000), &matrix, |b, matrix| {
        b.iter(|| prim_matrix(black_box(matrix), 0).unwrap())
    });
    group.finish();
}

criterion_group!(benches, bench_hungarian, bench_prim);
criterion_main!(benches);
