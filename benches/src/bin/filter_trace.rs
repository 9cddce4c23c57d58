//! Prints a hash of the particle filter's bits over 3000 steps, per motion
//! model and thread count: the check that a change meant to keep behaviour
//! (a refactor, a speed-up that claims bit-identical results) does.
//!
//! ```text
//! cargo run --release -p velcontact-benches --bin filter_trace
//! ```
//!
//! Run it before and after; every line must match. The hash is FNV-1a over
//! every particle's coordinates, hypothesis and weight and every estimate's
//! fields, as their IEEE-754 bits, so a change in the last bit of one
//! particle at one step shows.

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use velcontact_benches::curve::helix;
use velcontact_core::filter::{
    FilterEstimate, FilterOptions, MotionModel, ParticleFilter, WorldCandidates,
};

/// FNV-1a, 64 bits: stable across Rust versions, unlike `DefaultHasher`.
struct Fnv(u64);

impl Fnv {
    fn bytes(&mut self, b: &[u8]) {
        for &x in b {
            self.0 ^= u64::from(x);
            self.0 = self.0.wrapping_mul(0x100_0000_01b3);
        }
    }
    fn f64(&mut self, x: f64) {
        self.bytes(&x.to_bits().to_le_bytes());
    }
    fn estimate(&mut self, e: &FilterEstimate) {
        for x in e
            .mean
            .iter()
            .chain(e.covariance.iter())
            .chain(e.mode.iter())
        {
            self.f64(*x);
        }
        for x in [e.ess, e.moving_fraction, e.likelihood, e.injected] {
            self.f64(x);
        }
        self.bytes(&[u8::from(e.converged)]);
    }
}

/// The link's pose at step `k`: a slow turn about z and a drift along x,
/// so the moving hypothesis has a motion to carry.
fn pose(k: usize) -> Isometry3<f64> {
    let t = k as f64 * 1e-3;
    Isometry3::from_parts(
        Translation3::new(0.01 * t, 0.0, 0.002 * (3.0 * t).sin()),
        UnitQuaternion::from_axis_angle(&Vector3::z_axis(), 0.2 * t),
    )
}

/// The hash of one run of `steps` steps over the helix candidates, which
/// turn and, every 700 steps, jump (so recovery and resets run too).
fn trace(model: MotionModel, threads: usize, steps: usize) -> u64 {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .expect("pool");
    let sets: Vec<WorldCandidates> = (0..32).map(|k| helix(k as f64 * 0.005)).collect();
    let opts = FilterOptions {
        num_particles: 3000,
        motion_std: 5e-4,
        measurement_std: 2e-3,
        motion_model: model,
        seed: 7,
        ..Default::default()
    };
    let mut f = ParticleFilter::new(opts).expect("filter");
    let mut h = Fnv(0xcbf2_9ce4_8422_2325);
    pool.install(|| {
        h.estimate(&f.reset(&sets[0]).expect("reset"));
        for k in 1..steps {
            let motion = pose(k) * pose(k - 1).inverse();
            let mut set = sets[k % sets.len()].clone();
            if (k / 700) % 2 == 1 {
                for p in &mut set.points {
                    *p += Vector3::new(0.03, 0.0, 0.0);
                }
            }
            if k % 500 == 250 {
                set.clear();
            }
            h.estimate(&f.step(&set, Some(&motion)).expect("step"));
        }
    });
    for ((p, m), w) in f.particles().iter().zip(f.moving()).zip(f.weights()) {
        for x in p.iter() {
            h.f64(*x);
        }
        h.bytes(&[u8::from(*m)]);
        h.f64(*w);
    }
    for (x, w) in f.modes(0.005, 0.05) {
        for c in x.iter() {
            h.f64(*c);
        }
        h.f64(w);
    }
    h.0
}

fn main() {
    let models = [
        ("stationary", MotionModel::Stationary),
        ("moving", MotionModel::Moving),
        ("mixture", MotionModel::Mixture { switch_prob: 0.05 }),
    ];
    for (name, model) in models {
        for threads in [1, 2] {
            println!(
                "{name:<10} {threads} thread(s) {:016x}",
                trace(model, threads, 3000)
            );
        }
    }
}
