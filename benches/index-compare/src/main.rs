//! The particle filter measures each particle against the candidate
//! polyline of the step: the distance to its nearest segment, capped at
//! `4 sigma`. The usual choice would be a BVH or a k-d tree built each step (parry's
//! `Bvh` or kiddo). This times, on one thread, one step's worth of such
//! queries for 1e4 particles against the benchmark's 200-point curve, the
//! index rebuilt each time, against velcontact's whole filter step (motion,
//! the measurement through its per-step grid, normalization, resampling):
//!
//! * parry: a `Polyline` (a BVH over its segments) and a capped projection,
//!   `project_local_point_with_max_dist`: the same exact capped distance;
//! * kiddo: an `ImmutableKdTree` over the points and `nearest_one`: the
//!   distance to the nearest *point*, the reference's approximation (the
//!   curve's points are 1 mm apart, against `sigma` = 2 mm).
//!
//! ```text
//! cargo run --release --manifest-path benches/index-compare/Cargo.toml
//! ```

use std::hint::black_box;
use std::time::Instant;

use kiddo::{ImmutableKdTree, SquaredEuclidean};
use nalgebra::Vector3;
use parry3d_f64::math::Vector;
use parry3d_f64::query::PointQuery;
use parry3d_f64::shape::Polyline;
use velcontact_core::filter::{WorldCandidates, FilterOptions, ParticleFilter};
use velcontact_core::rng::SplitMix64;

const SIGMA: f64 = 2e-3;

#[path = "../../src/curve.rs"]
mod curve;

/// The best of `rounds` timings of `f` (s).
fn best(rounds: usize, mut f: impl FnMut()) -> f64 {
    (0..rounds)
        .map(|_| {
            let t = Instant::now();
            f();
            t.elapsed().as_secs_f64()
        })
        .fold(f64::INFINITY, f64::min)
}

fn main() {
    let n = 10_000;
    let sets: Vec<WorldCandidates> = (0..16).map(|k| curve::helix(k as f64 * 0.01)).collect();
    // Particles where a filter keeps them: on the curve, spread by sigma.
    let mut r = SplitMix64::new(7);
    let particles: Vec<Vector3<f64>> = (0..n)
        .map(|_| {
            let p = sets[0].points[(r.uniform() * 200.0) as usize % 200];
            let [a, b, c] = r.normal3();
            p + Vector3::new(a, b, c) * SIGMA
        })
        .collect();
    let cap = 4.0 * SIGMA;
    let rounds = 200;

    // The filter's whole step, on one thread.
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .expect("pool");
    let opts = FilterOptions {
        num_particles: n,
        motion_std: 5e-4,
        measurement_std: SIGMA,
        ..Default::default()
    };
    let mut f = ParticleFilter::new(opts).expect("filter");
    f.reset(&sets[0]).expect("reset");
    let mut k = 0;
    let ours = pool.install(|| {
        best(rounds, || {
            k = (k + 1) % sets.len();
            black_box(f.step(&sets[k], None).expect("step"));
        })
    });

    // parry: a Polyline (BVH over the segments) and capped projections.
    let mut k = 0;
    let mut within = 0usize;
    let parry = best(rounds, || {
        k = (k + 1) % sets.len();
        let s = &sets[k];
        let pl = Polyline::new(
            s.points
                .iter()
                .map(|p| Vector::new(p.x, p.y, p.z))
                .collect(),
            Some(s.segments.clone()),
        );
        within = 0;
        for p in &particles {
            let q = Vector::new(p.x, p.y, p.z);
            if let Some(proj) = pl.project_local_point_with_max_dist(q, false, cap) {
                within += usize::from((proj.point - q).length() < cap);
            }
        }
        black_box(within);
    });

    // kiddo: a k-d tree over the points and nearest-point queries.
    let mut k = 0;
    let mut sum = 0.0;
    let kiddo = best(rounds, || {
        k = (k + 1) % sets.len();
        let pts: Vec<[f64; 3]> = sets[k].points.iter().map(|p| [p.x, p.y, p.z]).collect();
        let tree: ImmutableKdTree<f64, 3> = ImmutableKdTree::new_from_slice(&pts);
        sum = 0.0;
        for p in &particles {
            sum += tree
                .nearest_one::<SquaredEuclidean>(&[p.x, p.y, p.z])
                .distance
                .min(cap * cap);
        }
        black_box(sum);
    });

    println!("1e4 particles, 200-point curve, one thread, best of {rounds} (ms):");
    println!(
        "  velcontact, whole filter step (grid):        {:.3}",
        ours * 1e3
    );
    println!(
        "  parry Polyline BVH, capped segment queries:  {:.3} ({within} within the cap)",
        parry * 1e3
    );
    println!(
        "  kiddo k-d tree, nearest-point queries:       {:.3}",
        kiddo * 1e3
    );
}
