//! One particle-filter step (motion, nearest-candidate measurement through
//! the per-step grid of the candidates' segments, normalization, resampling
//! when due) for 1e3, 1e4 and 1e5 particles against a 200-point candidate
//! polyline: on one and two threads, each step handed from the bench's
//! thread to the pool, and on two with the bench's thread one of them. The
//! NumPy + cKDTree reference is `benches/python/compare_filter.py`.

use std::hint::black_box;

use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use velcontact_benches::curve::helix;
use velcontact_core::filter::{FilterOptions, ParticleFilter, WorldCandidates};

/// One step per iteration of filters of 1e3, 1e4 and 1e5 particles, on
/// `pool` (entered with `install`, which runs in place on the pool's own
/// threads), as `filter_step/{label}/{n}`.
fn steps_on(c: &mut Criterion, sets: &[WorldCandidates], label: &str, pool: &rayon::ThreadPool) {
    for n in [1_000usize, 10_000, 100_000] {
        let mut g = c.benchmark_group("filter_step");
        if n == 100_000 {
            g.sample_size(20);
        }
        let opts = FilterOptions {
            num_particles: n,
            motion_std: 5e-4,
            measurement_std: 2e-3,
            ..Default::default()
        };
        let mut f = ParticleFilter::new(opts).expect("filter");
        f.reset(&sets[0]).expect("reset");
        let mut k = 0;
        g.bench_with_input(BenchmarkId::new(label, n), &n, |b, _| {
            b.iter(|| {
                k = (k + 1) % sets.len();
                pool.install(|| black_box(f.step(&sets[k], None).expect("step")));
            })
        });
        g.finish();
    }
}

fn bench(c: &mut Criterion) {
    let sets: Vec<WorldCandidates> = (0..16).map(|k| helix(k as f64 * 0.01)).collect();
    // Each step handed from the bench's thread to a pool of one or two
    // threads, as from Python or from a control loop outside the pool.
    for threads in [1usize, 2] {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .expect("pool");
        steps_on(c, &sets, &format!("{threads}_threads"), &pool);
    }
    // Last, with the bench's thread one of the pool's two, as a control
    // loop that owns its pool (`use_current_thread`): no hand-over per
    // step. Last because the thread stays in that pool for good (rayon has
    // no way to leave one), which would change how it waits on the others.
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(2)
        .use_current_thread()
        .build()
        .expect("pool");
    steps_on(c, &sets, "2_threads_in_pool", &pool);
}

criterion_group!(benches, bench);
criterion_main!(benches);
