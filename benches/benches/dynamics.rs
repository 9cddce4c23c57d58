//! Mass matrix (CRBA) plus bias forces (RNEA) for the 12-joint quadruped and
//! the 7-joint arm; Pinocchio's C++ `crba` + `nonLinearEffects` baseline is
//! `benches/pinocchio/run.sh`.

use std::hint::black_box;
use std::path::PathBuf;

use criterion::{Criterion, criterion_group, criterion_main};
use velcontact_core::dynamics::{DynamicsData, GRAVITY, bias_forces, dim, mass_matrix};
use velcontact_core::model::{LoadOptions, Model};

fn bench(c: &mut Criterion) {
    for (robot, file) in [("solo12", "solo12.urdf"), ("panda", "panda.urdf")] {
        let path = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
            .join("../tests/fixtures")
            .join(file);
        let model = Model::from_urdf_file(path, &LoadOptions::default()).expect("fixture loads");
        let mut d = DynamicsData::new(&model);
        let q: Vec<f64> = (0..model.nq()).map(|i| (i as f64 * 0.37).sin()).collect();
        let v: Vec<f64> = (0..dim(&model)).map(|i| (i as f64 * 0.71).cos()).collect();
        c.bench_function(&format!("dynamics/{robot}/crba_plus_bias"), |b| {
            b.iter(|| {
                mass_matrix(&model, &mut d, black_box(&q)).expect("valid");
                black_box(
                    bias_forces(&model, &mut d, black_box(&q), &v, None, &GRAVITY).expect("valid")
                        [0],
                )
            })
        });
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
