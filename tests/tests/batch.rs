//! Batch kinematics equal the single-step calls, whatever the thread count.

use velcontact_core::kinematics::{
    Data, ReferenceFrame, compute_link_jacobian, forward_kinematics, link_jacobians_batch,
    link_poses_batch, link_twist, link_twists_batch,
};
use velcontact_core::model::{LoadOptions, Model};
use velcontact_core::spatial::Twist;
use velcontact_tests::{Rng, fixture};

fn run(
    model: &Model,
    threads: usize,
    qs: &[f64],
    qds: &[f64],
    bases: &[nalgebra::Isometry3<f64>],
    bts: &[Twist],
) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap();
    let foot = model.link_id("FR_FOOT").unwrap();
    let t = qs.len() / model.nq();
    pool.install(|| {
        let mut poses = vec![0.0; 16 * t];
        link_poses_batch(model, foot, qs, Some(bases), &mut poses).unwrap();
        let mut jac = vec![0.0; 6 * model.nv() * t];
        link_jacobians_batch(model, foot, qs, ReferenceFrame::Local, &mut jac).unwrap();
        let mut tw = vec![0.0; 6 * t];
        link_twists_batch(model, foot, qs, qds, Some(bases), Some(bts), &mut tw).unwrap();
        (poses, jac, tw)
    })
}

#[test]
fn batch_matches_single_calls_and_thread_counts() {
    let model = Model::from_urdf_file(
        fixture("solo12.urdf"),
        &LoadOptions {
            floating_base: true,
            ..Default::default()
        },
    )
    .unwrap();
    let mut rng = Rng(5);
    let t = 300;
    let qs = rng.vec(12 * t, -1.0, 1.0);
    let qds = rng.vec(12 * t, -3.0, 3.0);
    let bases: Vec<_> = (0..t).map(|_| rng.pose()).collect();
    let bts: Vec<_> = (0..t).map(|_| rng.twist(1.0)).collect();
    let one = run(&model, 1, &qs, &qds, &bases, &bts);
    let two = run(&model, 2, &qs, &qds, &bases, &bts);
    assert_eq!(one, two, "bit-for-bit equal on 1 and 2 threads");
    let foot = model.link_id("FR_FOOT").unwrap();
    let mut data = Data::new(&model);
    for i in [0, 17, t - 1] {
        let q = &qs[12 * i..12 * i + 12];
        forward_kinematics(&model, &mut data, q, Some(&bases[i])).unwrap();
        let h = data.link_pose(&model, foot).to_homogeneous();
        let got = &one.0[16 * i..16 * i + 16];
        for r in 0..4 {
            for c in 0..4 {
                assert_eq!(got[4 * r + c], h[(r, c)]);
            }
        }
        forward_kinematics(&model, &mut data, q, None).unwrap();
        let j = compute_link_jacobian(&model, &mut data, foot, ReferenceFrame::Local).unwrap();
        assert_eq!(one.1[72 * i + 13], j[(1, 1)]);
        let tw = link_twist(
            &model,
            &mut data,
            foot,
            q,
            &qds[12 * i..12 * i + 12],
            Some(&bases[i]),
            Some(&bts[i]),
        )
        .unwrap();
        assert_eq!(&one.2[6 * i..6 * i + 6], tw.to_vector().as_slice());
    }
}

#[test]
fn batch_errors_name_the_row() {
    let model = Model::from_urdf_file(fixture("solo12.urdf"), &LoadOptions::default()).unwrap();
    let foot = model.link_id("FR_FOOT").unwrap();
    let mut qs = vec![0.0; 12 * 4];
    qs[12 * 2 + 5] = f64::INFINITY;
    let mut out = vec![0.0; 16 * 4];
    let e = link_poses_batch(&model, foot, &qs, None, &mut out)
        .unwrap_err()
        .to_string();
    assert!(e.contains("q[2, 5]"), "{e}");
    let e = link_poses_batch(&model, foot, &qs[..13], None, &mut out)
        .unwrap_err()
        .to_string();
    assert!(e.contains("a multiple of nq = 12"), "{e}");
}
