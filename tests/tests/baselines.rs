//! The baselines: torque-based localization (Sec. III-B) and the momentum
//! observer, on constructed forces and simulated dynamics.

use approx::assert_relative_eq;
use nalgebra::{DMatrix, DVector, Isometry3, Matrix3xX, Vector3};
use velcontact_core::dynamics::{
    DynamicsData, GRAVITY, MomentumObserver, bias_forces, mass_matrix,
};
use velcontact_core::geometry::{SamplingOptions, Surface};
use velcontact_core::kinematics::{Data, forward_kinematics, link_point_jacobian};
use velcontact_core::localize::{ForceModel, TorqueLocalizer, TorqueStatus};
use velcontact_core::model::{CollisionShape, LoadOptions, Model};
use velcontact_tests::{Rng, fixture};

fn tau_of(model: &Model, link: &str, q: &[f64], c: &Vector3<f64>, f: &Vector3<f64>) -> Vec<f64> {
    let mut d = Data::new(model);
    forward_kinematics(model, &mut d, q, None).unwrap();
    let mut jp = Matrix3xX::zeros(model.nv());
    link_point_jacobian(
        model,
        &mut d,
        model.link_id(link).unwrap(),
        c,
        false,
        &mut jp,
    )
    .unwrap();
    (jp.transpose() * f).as_slice().to_vec()
}

#[test]
fn a_known_force_at_a_known_point_is_found_again() {
    let model = Model::from_urdf_file(fixture("panda.urdf"), &LoadOptions::default()).unwrap();
    let link = model.link_id("panda_link5").unwrap();
    let shape = CollisionShape::Box {
        size: Vector3::new(0.08, 0.1, 0.2),
    };
    let s = Surface::from_shape(
        &shape,
        &Isometry3::translation(0.0, 0.05, -0.1),
        &SamplingOptions {
            spacing: Some(0.01),
            ..Default::default()
        },
    )
    .unwrap();
    let mut rng = Rng(3);
    let mut data = Data::new(&model);
    for (force_model, tangent) in [
        (ForceModel::Frictionless, 0.0),
        (ForceModel::Friction { mu: 0.5 }, 0.6),
    ] {
        let loc = TorqueLocalizer::new(s.clone(), link, force_model).unwrap();
        for _ in 0..5 {
            let q = rng.vec(8, -1.0, 1.0);
            let i = (rng.uniform(0.0, 1.0) * s.num_faces() as f64) as usize;
            let (c, n) = (s.points()[i], s.normals()[i]);
            let t = n.cross(&Vector3::new(0.3, -0.5, 0.8)).normalize();
            let f = -n * 4.0 + t * tangent;
            let tau = tau_of(&model, "panda_link5", &q, &c, &f);
            let e = loc.localize(&model, &mut data, &q, &tau, 5).unwrap();
            assert_eq!(e.status, TorqueStatus::Determined);
            assert!(
                (e.point - c).norm() < 1e-9,
                "found {:?} for {c:?} ({force_model:?})",
                e.point
            );
            assert!(e.residual < 1e-6, "{}", e.residual);
            assert_relative_eq!(e.force, f, epsilon = 1e-4);
        }
    }
}

#[test]
fn too_few_degrees_of_freedom_say_underdetermined() {
    // The five-bar's distal link moves with two joints of its chain in the plane:
    // enough for a frictionless contact (2), not for one with friction (3).
    let model = Model::from_urdf_file(fixture("fivebar.urdf"), &LoadOptions::default()).unwrap();
    let link = model.link_id("distal_a").unwrap();
    let s = Surface::planar_from_link(&model, link, Some(0.002)).unwrap();
    let mut data = Data::new(&model);
    let q = [0.9, -1.0, -0.9, 1.0];
    let c = Vector3::new(0.1, 0.005, 0.0);
    let tau = tau_of(&model, "distal_a", &q, &c, &Vector3::new(0.0, -2.0, 0.0));
    let e = TorqueLocalizer::new(s.clone(), link, ForceModel::Frictionless)
        .unwrap()
        .localize(&model, &mut data, &q, &tau, 3)
        .unwrap();
    assert!(e.planar);
    assert_eq!(e.status, TorqueStatus::Determined);
    assert!((e.point - c).norm() < 2e-3, "{:?}", e.point);
    let e = TorqueLocalizer::new(s, link, ForceModel::Friction { mu: 0.5 })
        .unwrap()
        .localize(&model, &mut data, &q, &tau, 3)
        .unwrap();
    assert_eq!(
        e.status,
        TorqueStatus::Underdetermined {
            dofs: 2,
            required: 3
        }
    );
}

#[test]
fn momentum_observer_converges_to_the_external_torque() {
    let model = Model::from_urdf_file(fixture("panda.urdf"), &LoadOptions::default()).unwrap();
    let n = model.nv();
    let mut dd = DynamicsData::new(&model);
    let k = 50.0;
    let mut obs = MomentumObserver::new(&model, k).unwrap();
    let tau_ext: Vec<f64> = (0..n).map(|i| 0.5 * ((i as f64) * 0.7).sin()).collect();
    let mut q = vec![0.2, -0.3, 0.1, -1.5, 0.2, 1.2, 0.3, 0.01];
    let mut qd = vec![0.0; n];
    let dt = 2e-4;
    let q_ref = q.clone();
    let mut t = 0.0;
    let mut est = vec![0.0; n];
    for step in 0..(0.5 / dt) as usize {
        // PD around the start plus gravity compensation: tau_m.
        let g = bias_forces(&model, &mut dd, &q, &vec![0.0; n], None, &GRAVITY)
            .unwrap()
            .to_vec();
        let tau_m: Vec<f64> = (0..n)
            .map(|i| {
                g[i] + 20.0 * (q_ref[i] - q[i]) - 2.0 * qd[i]
                    + 0.3 * (step as f64 * dt * 7.0 + i as f64).sin()
            })
            .collect();
        est = obs.update(&model, t, &q, &qd, &tau_m).unwrap().to_vec();
        // Forward dynamics: M qdd = tau_m + tau_ext - h.
        let h = bias_forces(&model, &mut dd, &q, &qd, None, &GRAVITY)
            .unwrap()
            .to_vec();
        let m: DMatrix<f64> = mass_matrix(&model, &mut dd, &q).unwrap().clone();
        let rhs = DVector::from_iterator(n, (0..n).map(|i| tau_m[i] + tau_ext[i] - h[i]));
        let qdd = m.cholesky().unwrap().solve(&rhs);
        for i in 0..n {
            qd[i] += qdd[i] * dt;
            q[i] += qd[i] * dt;
        }
        t += dt;
    }
    for i in 0..n {
        assert!(
            (est[i] - tau_ext[i]).abs() < 0.02 * 0.5 + 1e-3,
            "joint {i}: {} vs {}",
            est[i],
            tau_ext[i]
        );
    }
    assert!(MomentumObserver::new(&model, -1.0).is_err());
}
