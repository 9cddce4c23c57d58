//! One step of the run-time contact estimator on the Panda with every
//! link's surface (example-robot-data's STL meshes, found in the `.venv`
//! that `scripts/setup.sh` makes, or under `VELCONTACT_PACKAGE_PATH`), one
//! contact being tracked: a push on link 6 held still while the arm moves
//! through the joints that keep it in place, with motor torques from the
//! model's inverse dynamics, effort detection. Criterion's mean, then
//! latency histograms over 100,000 consecutive steps (mean, percentiles,
//! maximum), since a control loop cares about the tail: with the default
//! evidence, and with velocities alone.

use std::hint::black_box;
use std::path::PathBuf;
use std::time::{Duration, Instant};

use criterion::{Criterion, criterion_group};
use nalgebra::{DMatrix, DVector, Matrix3xX};
use velcontact_core::dynamics::{DynamicsData, GRAVITY, rnea};
use velcontact_core::estimator::{
    ContactEstimator, Detection, EstimatorOptions, Evidence, StepInput,
};
use velcontact_core::geometry::{SamplingOptions, Surface};
use velcontact_core::kinematics::{Data, ReferenceFrame, forward_kinematics, link_point_jacobian};
use velcontact_core::model::{LoadOptions, Model};

const DT: f64 = 1e-3;

/// The `share` folder holding `example-robot-data`, if installed.
fn share_dir() -> Option<PathBuf> {
    if let Ok(p) = std::env::var("VELCONTACT_PACKAGE_PATH") {
        return Some(PathBuf::from(p));
    }
    let venv = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../.venv/lib");
    std::fs::read_dir(venv).ok()?.flatten().find_map(|e| {
        let d = e.path().join("site-packages/cmeel.prefix/share");
        d.join("example-robot-data").is_dir().then_some(d)
    })
}

struct Log {
    q: Vec<Vec<f64>>,
    qd: Vec<Vec<f64>>,
    tau: Vec<Vec<f64>>,
}

/// `steps` joint states: free for 0.3 s, then an 8 N push on a point of
/// link 6 that the arm's motion keeps still.
fn simulate(model: &Model, steps: usize) -> Log {
    let link = model.link_id("panda_link6").expect("panda_link6");
    // A sample a third of the way through the link's surface samples.
    let s = Surface::from_link(model, link, &SamplingOptions::default()).expect("surface");
    let i = s.num_faces() / 3;
    let (c, n) = (s.points()[i], s.normals()[i]);
    let nv = model.nv();
    let mut data = Data::new(model);
    let mut dd = DynamicsData::new(model);
    let mut jp = Matrix3xX::zeros(nv);
    let mut q = vec![0.0, -0.3, 0.0, -2.0, 0.0, 1.9, 0.8, 0.02];
    let (mut qs, mut qds, mut taus) = (vec![], vec![], vec![]);
    let mut prev = vec![0.0; nv];
    for k in 0..steps {
        let t = k as f64 * DT;
        forward_kinematics(model, &mut data, &q, None).expect("fk");
        link_point_jacobian(model, &mut data, link, &c, ReferenceFrame::Local, &mut jp)
            .expect("jacobian");
        let j = DMatrix::from_column_slice(3, nv, jp.as_slice());
        let pinv = j.clone().pseudo_inverse(1e-9).expect("pinv");
        let null = DMatrix::identity(nv, nv) - &pinv * &j;
        let z = DVector::from_fn(nv, |i, _| {
            if i + 1 == nv {
                0.0
            } else {
                (2.0 * std::f64::consts::PI * (0.3 + 0.09 * i as f64) * t + i as f64).sin()
            }
        });
        let qd: Vec<f64> = (&null * z * 0.4).iter().copied().collect();
        let qdd: Vec<f64> = (0..nv).map(|i| (qd[i] - prev[i]) / DT).collect();
        let mut tau = rnea(model, &mut dd, &q, &qd, &qdd, None, &GRAVITY)
            .expect("rnea")
            .to_vec();
        if k >= 300 {
            let ext: DVector<f64> = jp.transpose() * (n * -8.0);
            for i in 0..nv {
                tau[i] -= ext[i];
            }
        }
        qs.push(q.clone());
        qds.push(qd.clone());
        taus.push(tau);
        prev.clone_from(&qd);
        for i in 0..nv {
            q[i] += qd[i] * DT;
        }
    }
    Log {
        q: qs,
        qd: qds,
        tau: taus,
    }
}

fn setup() -> Option<(Model, Log)> {
    let Some(share) = share_dir() else {
        eprintln!(
            "estimator bench: example-robot-data not found (run scripts/setup.sh, or set \
             VELCONTACT_PACKAGE_PATH to the share folder that holds it); skipped"
        );
        return None;
    };
    let urdf = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../tests/fixtures/panda.urdf");
    let model = Model::from_urdf_file(
        urdf,
        &LoadOptions {
            package_dirs: vec![share],
            ..Default::default()
        },
    )
    .expect("the Panda loads");
    let log = simulate(&model, 101_000);
    Some((model, log))
}

fn estimator(model: &Model, evidence: Evidence) -> ContactEstimator {
    let opts = EstimatorOptions {
        detect: Detection::Effort,
        evidence,
        ..Default::default()
    };
    ContactEstimator::new(model, None, opts).expect("estimator")
}

fn input(log: &Log, k: usize) -> StepInput<'_> {
    StepInput::new(k as f64 * DT, &log.q[k], &log.qd[k]).with_tau(&log.tau[k])
}

fn bench(c: &mut Criterion) {
    let Some((model, log)) = setup() else { return };
    let mut est = estimator(&model, Evidence::default());
    // Into the tracked contact: detection, acquisition, settling.
    for k in 0..1000 {
        black_box(est.step(&input(&log, k)).expect("step"));
    }
    let mut k = 1000;
    c.bench_function("estimator/panda/step_tracking_one_contact", |b| {
        b.iter_custom(|iters| {
            let start = Instant::now();
            for _ in 0..iters {
                if k == log.q.len() {
                    // Past the log: the contact is over; start again.
                    est.reset();
                    for j in 0..1000 {
                        black_box(est.step(&input(&log, j)).expect("step"));
                    }
                    k = 1000;
                }
                black_box(est.step(&input(&log, k)).expect("step"));
                k += 1;
            }
            start.elapsed()
        })
    });
}

/// 100,000 consecutive steps of the tracked contact, timed one by one,
/// with the given evidence (`name` in the report).
fn histogram(name: &str, evidence: Evidence) {
    let Some((model, log)) = setup() else { return };
    let mut est = estimator(&model, evidence);
    for k in 0..1000 {
        black_box(est.step(&input(&log, k)).expect("step"));
    }
    let mut ns: Vec<u64> = Vec::with_capacity(100_000);
    for k in 1000..101_000 {
        let t0 = Instant::now();
        black_box(est.step(&input(&log, k)).expect("step"));
        ns.push(t0.elapsed().as_nanos() as u64);
    }
    let mean = ns.iter().sum::<u64>() as f64 / ns.len() as f64;
    let mut sorted = ns.clone();
    sorted.sort_unstable();
    let pct = |p: f64| sorted[((p * sorted.len() as f64) as usize).min(sorted.len() - 1)];
    println!(
        "estimator/panda/step ({name}) latency over {} steps: mean {:.1} us, p50 {:.1}, p99 {:.1}, p99.9 {:.1}, max {:.1} us",
        ns.len(),
        mean / 1e3,
        pct(0.5) as f64 / 1e3,
        pct(0.99) as f64 / 1e3,
        pct(0.999) as f64 / 1e3,
        *sorted.last().expect("steps") as f64 / 1e3
    );
    // Log-spaced bins from 10 us.
    let mut edge = 10_000u64;
    let mut lo = 0u64;
    while lo <= *sorted.last().expect("steps") {
        let count = sorted.iter().filter(|&&x| x >= lo && x < edge).count();
        if count > 0 {
            println!(
                "  [{:>8.1}, {:>8.1}) us: {count}",
                lo as f64 / 1e3,
                edge as f64 / 1e3
            );
        }
        lo = edge;
        edge *= 2;
    }
}

criterion_group! {
    name = benches;
    config = Criterion::default().measurement_time(Duration::from_secs(10));
    targets = bench
}

fn main() {
    benches();
    histogram("fused", Evidence::default());
    // Velocities alone: the paper's evidence, with no torques to isolate
    // the link, so about half of the robot's samples stay within reach.
    histogram(
        "velocities only",
        Evidence {
            velocity: true,
            torque: false,
            support: false,
        },
    );
    Criterion::default().configure_from_args().final_summary();
}
