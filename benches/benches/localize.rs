//! Algorithm 1 over k = 1e4, 1e5, 1e6 surface samples, for one twist and
//! batched over T = 1000 twists, beside a plain sum reduction over the same
//! buffer (the memory limit) and a naive array-of-structs loop, in the same
//! run. Surfaces are capsules (a shank) sampled evenly; twists are seeded.
//! Then the planar tracker over a 1,000-step contact that slides along a
//! box shin (the whole step: candidates, hypotheses, the estimate).

use std::hint::black_box;

use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use nalgebra::{Isometry3, Vector3};
use rayon::prelude::*;
use velcontact_core::geometry::{SamplingOptions, Surface};
use velcontact_core::localize::{
    ContactTracker, LocalizerOptions, TrackerOptions, VelocityLocalizer,
};
use velcontact_core::model::CollisionShape;
use velcontact_core::spatial::Twist;

fn capsule(k: usize) -> Surface {
    let shape = CollisionShape::Capsule {
        radius: 0.02,
        length: 0.2,
    };
    Surface::from_shape(
        &shape,
        &Isometry3::translation(0.0, 0.0, 0.12),
        &SamplingOptions {
            count: Some(k),
            ..Default::default()
        },
    )
    .expect("capsule samples")
}

fn twists(n: usize) -> Vec<Twist> {
    let mut s = 7u64;
    let mut u = || {
        s = s
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((s >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
    };
    (0..n)
        .map(|_| {
            Twist::new(
                Vector3::new(u(), u(), u()) * 0.2,
                Vector3::new(u(), u(), u()) * 2.0,
            )
        })
        .collect()
}

fn bench(c: &mut Criterion) {
    let tws = twists(1000);
    for k in [10_000usize, 100_000, 1_000_000] {
        let s = capsule(k);
        let n = s.num_faces();
        let scan = VelocityLocalizer::new(
            s.clone(),
            LocalizerOptions {
                hierarchy: false,
                ..Default::default()
            },
        )
        .expect("localizer");
        let tree =
            VelocityLocalizer::new(s.clone(), LocalizerOptions::default()).expect("localizer");
        let rows: Vec<[f64; 6]> = (0..n).map(|i| s.row(i).into()).collect();
        let soa: Vec<Vec<f64>> = (0..6)
            .map(|c| rows.iter().map(|r| r[c]).collect())
            .collect();
        let eps = tree.threshold_for(&tws[0]);
        let mut g = c.benchmark_group(format!("algorithm1/k={k}"));
        g.throughput(Throughput::Elements(n as u64));
        if k == 1_000_000 {
            g.sample_size(20);
        }
        g.bench_function("baseline_sum_reduction", |b| {
            // Every value of the six row arrays, four independent partial
            // sums per array so that the loop is bound by loads, not by the
            // latency of one dependency chain.
            b.iter(|| {
                let mut acc = [0.0f64; 4];
                for col in &soa {
                    let col = black_box(col.as_slice());
                    let chunks = col.chunks_exact(4);
                    let rest: f64 = chunks.remainder().iter().sum();
                    for c in chunks {
                        for j in 0..4 {
                            acc[j] += c[j];
                        }
                    }
                    acc[0] += rest;
                }
                black_box(acc.iter().sum::<f64>())
            })
        });
        g.bench_function("naive_aos_loop", |b| {
            b.iter(|| {
                let v = tws[0].to_vector();
                let mut out = Vec::new();
                for (i, r) in rows.iter().enumerate() {
                    let cn: f64 = (0..6).map(|j| r[j] * v[j]).sum();
                    if cn.abs() < eps {
                        out.push(i);
                    }
                }
                black_box(out.len())
            })
        });
        g.bench_function("scan_every_sample", |b| {
            b.iter(|| black_box(scan.count_within(black_box(&tws[0]), eps)))
        });
        g.bench_function("scan_every_sample_2_threads", |b| {
            b.iter(|| black_box(scan.count_within_par(black_box(&tws[0]), eps)))
        });
        g.bench_function("hierarchy", |b| {
            b.iter(|| black_box(tree.count_within(black_box(&tws[0]), eps)))
        });
        let mut idx = Vec::new();
        g.bench_function("hierarchy_indices", |b| {
            b.iter(|| {
                tree.indices_within_into(black_box(&tws[0]), eps, &mut idx);
                black_box(idx.len())
            })
        });
        g.finish();

        let mut g = c.benchmark_group(format!("algorithm1_batch_T1000/k={k}"));
        g.throughput(Throughput::Elements((n * tws.len()) as u64));
        g.sample_size(10);
        g.bench_with_input(BenchmarkId::new("scan_2_threads", k), &k, |b, _| {
            b.iter(|| {
                black_box(
                    tws.par_iter()
                        .map(|t| scan.count_within(t, scan.threshold_for(t)))
                        .sum::<usize>(),
                )
            })
        });
        g.bench_with_input(BenchmarkId::new("hierarchy_2_threads", k), &k, |b, _| {
            b.iter(|| {
                black_box(
                    tws.par_iter()
                        .map(|t| tree.count_within(t, tree.threshold_for(t)))
                        .sum::<usize>(),
                )
            })
        });
        g.finish();
    }
}

/// A 0.30 x 0.04 x 0.04 m box shin turning about z through its end (the
/// knee) while a contact on its -y face slides from 0.11 m to 0.29 m, at
/// 1 kHz: 100 free steps approaching the obstacle, then 1,000 in contact.
fn sliding_shin() -> (Surface, Vec<Twist>, Vec<bool>, Vec<f64>) {
    let shape = CollisionShape::Box {
        size: Vector3::new(0.30, 0.04, 0.04),
    };
    let surface = Surface::from_shape(
        &shape,
        &Isometry3::translation(0.15, 0.0, 0.0),
        &SamplingOptions {
            spacing: Some(0.002),
            ..Default::default()
        },
    )
    .expect("box samples");
    let (mut tw, mut flags, mut t) = (Vec::new(), Vec::new(), Vec::new());
    for k in 0..1100 {
        let time = k as f64 * 1e-3;
        if k < 100 {
            // Approaching: the -y face moves towards -y.
            tw.push(Twist::new(
                Vector3::new(0.0, -0.05, 0.0),
                Vector3::new(0.0, 0.0, -0.2),
            ));
            flags.push(false);
        } else {
            let s = 0.11 + 0.18 * (k - 100) as f64 / 1000.0;
            let wz = 1.0 + 0.5 * (k as f64 * 0.01).sin();
            // Zero normal velocity at (s, -0.02, 0): v_y + wz * s = 0.
            tw.push(Twist::new(
                Vector3::new(0.05, -wz * s, 0.0),
                Vector3::new(0.0, 0.0, wz),
            ));
            flags.push(true);
        }
        t.push(time);
    }
    (surface, tw, flags, t)
}

fn bench_tracker(c: &mut Criterion) {
    let (surface, tw, flags, t) = sliding_shin();
    let loc = VelocityLocalizer::new(surface, LocalizerOptions::default()).expect("localizer");
    let mut g = c.benchmark_group("tracker");
    g.throughput(Throughput::Elements(tw.len() as u64));
    g.sample_size(20);
    g.bench_function("track_series_box_shin_1100_steps", |b| {
        let mut tr = ContactTracker::new(loc.clone(), TrackerOptions::default());
        b.iter(|| black_box(tr.track_series(&tw, &flags, Some(&t)).expect("tracks")))
    });
    g.finish();
}

criterion_group!(benches, bench, bench_tracker);
criterion_main!(benches);
