//! Forward kinematics plus the body Jacobian of one leaf link (issue: at or
//! below Pinocchio's C++ time, measured by `benches/pinocchio/run.sh`), and
//! the link twist of eq. 5. Baseline in the same run: the same forward pass
//! with 4x4 homogeneous matrices, as one would write it by hand.

use std::hint::black_box;
use std::path::PathBuf;

use criterion::{Criterion, criterion_group, criterion_main};
use nalgebra::Matrix4;
use velcontact_core::kinematics::{
    Data, ReferenceFrame, compute_link_jacobian, forward_kinematics, link_twist,
};
use velcontact_core::model::{LoadOptions, Model};

fn fixture(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../tests/fixtures")
        .join(name)
}

/// Seeded inputs: 512 configurations in [-1, 1).
fn inputs(n: usize, seed: u64) -> Vec<Vec<f64>> {
    let mut s = seed;
    (0..512)
        .map(|_| {
            (0..n)
                .map(|_| {
                    s = s
                        .wrapping_mul(6364136223846793005)
                        .wrapping_add(1442695040888963407);
                    ((s >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
                })
                .collect()
        })
        .collect()
}

fn homogeneous_fk(model: &Model, q: &[f64], out: &mut [Matrix4<f64>]) {
    out[0] = Matrix4::identity();
    for j in model.joints() {
        let m = j.motion(j.position(q)).to_homogeneous();
        out[j.child_body] = out[j.parent_body] * j.placement.to_homogeneous() * m;
    }
}

fn bench(c: &mut Criterion) {
    for (robot, file, link) in [
        ("solo12", "solo12.urdf", "FL_FOOT"),
        ("panda", "panda.urdf", "panda_hand_tcp"),
    ] {
        let model =
            Model::from_urdf_file(fixture(file), &LoadOptions::default()).expect("fixture loads");
        let id = model.link_id(link).expect("link exists");
        let qs = inputs(model.nq(), 1);
        let qds = inputs(model.nq(), 2);
        let mut data = Data::new(&model);
        let mut g = c.benchmark_group(format!("kinematics/{robot}"));
        let mut k = 0usize;
        g.bench_function("fk_plus_local_jacobian", |b| {
            b.iter(|| {
                k = (k + 1) % qs.len();
                forward_kinematics(&model, &mut data, black_box(&qs[k]), None).expect("valid q");
                let j = compute_link_jacobian(&model, &mut data, id, ReferenceFrame::Local)
                    .expect("fk ran");
                black_box(j[(0, 0)]);
            })
        });
        g.bench_function("link_twist", |b| {
            b.iter(|| {
                k = (k + 1) % qs.len();
                let t = link_twist(
                    &model,
                    &mut data,
                    id,
                    black_box(&qs[k]),
                    black_box(&qds[k]),
                    None,
                    None,
                )
                .expect("valid");
                black_box(t);
            })
        });
        let mut mats = vec![Matrix4::identity(); model.num_bodies()];
        g.bench_function("baseline_homogeneous_fk_only", |b| {
            b.iter(|| {
                k = (k + 1) % qs.len();
                homogeneous_fk(&model, black_box(&qs[k]), &mut mats);
                black_box(mats[model.num_bodies() - 1][(0, 3)]);
            })
        });
        g.finish();
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
