//! Kinematics against independent references: finite differences of forward
//! kinematics, closed forms, and identities.

use approx::assert_relative_eq;
use nalgebra::{Isometry3, Matrix3xX, Vector3};
use velcontact_core::kinematics::{
    Data, ReferenceFrame, compute_link_jacobian, forward_kinematics, link_point_jacobian,
    link_twist,
};
use velcontact_core::model::{JointKind, LoadOptions, Model};
use velcontact_core::spatial::{Twist, se3_exp};
use velcontact_tests::{Rng, body_twist_fd, fixture, spatial_twist_fd};

fn load(name: &str, floating: bool) -> Model {
    Model::from_urdf_file(
        fixture(name),
        &LoadOptions {
            floating_base: floating,
            ..Default::default()
        },
    )
    .unwrap()
}

fn pose_at(
    model: &Model,
    data: &mut Data,
    link: &str,
    q: &[f64],
    base: Option<&Isometry3<f64>>,
) -> Isometry3<f64> {
    forward_kinematics(model, data, q, base).unwrap();
    data.link_pose(model, model.link_id(link).unwrap())
}

#[test]
fn loads_real_robots_with_document_order() {
    let solo = load("solo12.urdf", false);
    assert_eq!(solo.nq(), 12);
    assert_eq!(solo.nv(), 12);
    assert_eq!(solo.joint_names()[0], "FL_HAA");
    assert_eq!(solo.joint_names()[3], "FR_HAA");
    assert!(solo.link_id("FL_FOOT").is_ok());
    let panda = load("panda.urdf", false);
    // 7 arm joints and one finger: finger_joint2 mimics finger_joint1.
    assert_eq!(panda.nq(), 8);
    assert_eq!(
        panda.joint_names().last().map(String::as_str),
        Some("panda_finger_joint1")
    );
    assert!(panda.joint("panda_finger_joint2").is_ok());
    assert!(panda.q_index("panda_finger_joint2").is_err());
}

/// Every column of the Jacobian, in each frame, against central differences
/// of forward kinematics along that coordinate.
fn check_jacobian_fd(model: &Model, link: &str, q: &[f64]) {
    let mut data = Data::new(model);
    let id = model.link_id(link).unwrap();
    let h = 1e-6;
    for frame in [
        ReferenceFrame::Local,
        ReferenceFrame::LocalWorldAligned,
        ReferenceFrame::World,
    ] {
        forward_kinematics(model, &mut data, q, None).unwrap();
        let r = data.link_pose(model, id).rotation;
        let j = compute_link_jacobian(model, &mut data, id, frame)
            .unwrap()
            .clone();
        for i in 0..model.nv() {
            let (mut qp, mut qm) = (q.to_vec(), q.to_vec());
            qp[i] += h;
            qm[i] -= h;
            let hp = pose_at(model, &mut data, link, &qp, None);
            let hm = pose_at(model, &mut data, link, &qm, None);
            let fd = match frame {
                ReferenceFrame::Local => body_twist_fd(&hm, &hp, h),
                ReferenceFrame::World => spatial_twist_fd(&hm, &hp, h),
                ReferenceFrame::LocalWorldAligned => {
                    let b = body_twist_fd(&hm, &hp, h);
                    Twist::new(r * b.linear, r * b.angular)
                }
            };
            let col = j.column(i);
            assert_relative_eq!(col.clone_owned(), fd.to_vector(), epsilon = 1e-7);
        }
    }
}

#[test]
fn jacobians_match_finite_differences_on_real_robots() {
    let mut rng = Rng(7);
    for (file, links) in [
        ("solo12.urdf", &["FL_FOOT", "HR_LOWER_LEG", "base_link"][..]),
        (
            "panda.urdf",
            &[
                "panda_hand_tcp",
                "panda_link4",
                "panda_rightfinger",
                "panda_leftfinger",
            ][..],
        ),
        (
            "mimic_gripper.urdf",
            &["finger_3_link", "finger_2_link", "elbow_frame", "palm"][..],
        ),
    ] {
        let model = load(file, false);
        for _ in 0..5 {
            let q = rng.vec(model.nq(), -1.5, 1.5);
            for link in links {
                check_jacobian_fd(&model, link, &q);
            }
        }
    }
}

#[test]
fn link_twist_matches_finite_difference_of_a_floating_trajectory() {
    let mut rng = Rng(11);
    for file in ["solo12.urdf", "panda.urdf", "mimic_gripper.urdf"] {
        let model = load(file, true);
        let mut data = Data::new(&model);
        for link in model
            .links()
            .iter()
            .map(|l| l.name.clone())
            .collect::<Vec<_>>()
        {
            let id = model.link_id(&link).unwrap();
            let (q0, qd) = (
                rng.vec(model.nq(), -1.0, 1.0),
                rng.vec(model.nq(), -2.0, 2.0),
            );
            let (base0, vb) = (rng.pose(), rng.twist(1.0));
            // q(t) = q0 + t qd; H_WB(t) = H_WB(0) exp(t V_b) has body twist V_b.
            let at = |t: f64, data: &mut Data| {
                let q: Vec<f64> = q0.iter().zip(&qd).map(|(a, b)| a + t * b).collect();
                pose_at(&model, data, &link, &q, Some(&(base0 * se3_exp(&(vb * t)))))
            };
            let h = 1e-6;
            let (hm, hp) = (at(-h, &mut data), at(h, &mut data));
            let fd = body_twist_fd(&hm, &hp, h);
            let tw = link_twist(&model, &mut data, id, &q0, &qd, Some(&base0), Some(&vb)).unwrap();
            assert_relative_eq!(tw.to_vector(), fd.to_vector(), epsilon = 1e-7);
        }
    }
}

#[test]
fn mimic_joints_follow_their_leader() {
    let model = load("mimic_gripper.urdf", false);
    assert_eq!(
        model.joint_names(),
        &["shoulder", "elbow", "wrist", "finger_1"]
    );
    let mut data = Data::new(&model);
    let mut q = vec![0.0; 4];
    q[3] = 0.02;
    let palm = pose_at(&model, &mut data, "palm", &q, None);
    let f2 = pose_at(&model, &mut data, "finger_2_link", &q, None);
    // finger_2 moves along palm y by -2 * 0.02 + 0.01 from its origin (-0.02, 0, 0.05).
    let rel = palm.inv_mul(&f2).translation.vector;
    assert_relative_eq!(rel, Vector3::new(-0.02, -0.03, 0.05), epsilon = 1e-12);
    // finger_3 rotates by 3 * theta_2 about z.
    let f3 = pose_at(&model, &mut data, "finger_3_link", &q, None);
    let ang = f2.inv_mul(&f3).rotation.scaled_axis();
    assert_relative_eq!(ang, Vector3::new(0.0, 0.0, 3.0 * -0.03), epsilon = 1e-12);
}

#[test]
fn limits_are_kept_and_missing_limits_are_infinite() {
    let model = load("mimic_gripper.urdf", false);
    let lim = model.position_limits();
    assert_eq!(lim[0], (-2.0, 2.5));
    assert_eq!(
        lim[1],
        (f64::NEG_INFINITY, f64::INFINITY),
        "elbow has no <limit>"
    );
    assert_eq!(
        lim[2],
        (f64::NEG_INFINITY, f64::INFINITY),
        "wrist is continuous"
    );
    assert_eq!(lim[3], (0.0, 0.04));
    assert_eq!(model.joint("wrist").unwrap().kind, JointKind::Continuous);
    assert!(model.joint("shoulder").unwrap().limits.velocity == 3.0);
}

#[test]
fn fixed_joints_become_frames_of_their_parent_body() {
    let model = load("mimic_gripper.urdf", false);
    let upper = model.link(model.link_id("upper").unwrap());
    let elbow = model.link(model.link_id("elbow_frame").unwrap());
    assert_eq!(upper.body, elbow.body);
    assert_eq!(elbow.parent_joint.as_deref(), Some("elbow_mount"));
    assert_eq!(model.num_bodies(), 1 + 6);
}

#[test]
fn point_jacobian_gives_point_velocity() {
    let model = load("panda.urdf", false);
    let mut data = Data::new(&model);
    let mut rng = Rng(3);
    let id = model.link_id("panda_link6").unwrap();
    let c = Vector3::new(0.05, -0.02, 0.1);
    let (q, qd) = (rng.vec(8, -1.0, 1.0), rng.vec(8, -1.0, 1.0));
    let tw = link_twist(&model, &mut data, id, &q, &qd, None, None).unwrap();
    let mut jp = Matrix3xX::zeros(8);
    link_point_jacobian(&model, &mut data, id, &c, false, &mut jp).unwrap();
    let v: Vector3<f64> = &jp * nalgebra::DVector::from_vec(qd.clone());
    assert_relative_eq!(v, tw.point_velocity(&c), epsilon = 1e-12);
    link_point_jacobian(&model, &mut data, id, &c, true, &mut jp).unwrap();
    let vw: Vector3<f64> = &jp * nalgebra::DVector::from_vec(qd);
    let r = data.link_pose(&model, id).rotation;
    assert_relative_eq!(vw, r * tw.point_velocity(&c), epsilon = 1e-12);
    // The frame by name: the bool was the earlier form of the same choice.
    let mut by_name = Matrix3xX::zeros(8);
    for (frame, flag) in [
        (velcontact_core::kinematics::ReferenceFrame::Local, false),
        (
            velcontact_core::kinematics::ReferenceFrame::LocalWorldAligned,
            true,
        ),
        (velcontact_core::kinematics::ReferenceFrame::World, true),
    ] {
        link_point_jacobian(&model, &mut data, id, &c, frame, &mut by_name).unwrap();
        link_point_jacobian(&model, &mut data, id, &c, flag, &mut jp).unwrap();
        assert_eq!(by_name, jp, "{frame:?}");
    }
}

#[test]
fn model_is_shared_across_threads_without_locks() {
    fn assert_send_sync<T: Send + Sync>() {}
    assert_send_sync::<Model>();
    assert_send_sync::<Data>();
    let model = load("solo12.urdf", false);
    let foot = model.link_id("HL_FOOT").unwrap();
    let q = vec![0.3; 12];
    let expected = pose_at(&model, &mut Data::new(&model), "HL_FOOT", &q, None);
    std::thread::scope(|s| {
        for _ in 0..4 {
            s.spawn(|| {
                let mut data = Data::new(&model);
                for _ in 0..100 {
                    forward_kinematics(&model, &mut data, &q, None).unwrap();
                    assert_eq!(data.link_pose(&model, foot), expected);
                }
            });
        }
    });
}
