//! Loop closure on the paper's five-bar (Table I, `l5 = 0`) against its
//! closed form: the foot is where the circles of radius `l2` about the left
//! elbow and `l3` about the right elbow meet.

use approx::assert_relative_eq;
use nalgebra::{Vector2, Vector3};
use velcontact_core::Error;
use velcontact_core::kinematics::{
    Data, forward_kinematics, link_twist, solve_loop_positions, solve_loop_velocities,
};
use velcontact_core::model::{LoadOptions, Model};
use velcontact_tests::fixture;

const L1: f64 = 0.08;
const L2: f64 = 0.15;

fn fivebar() -> Model {
    velcontact_tests::fivebar_closed()
}

/// Closed form: foot position and the two knee angles (relative), on the
/// branch whose foot is farther from the motors.
fn closed_form(q1: f64, q2: f64) -> (Vector2<f64>, f64, f64) {
    let a = Vector2::new(q1.cos(), q1.sin()) * L1;
    let b = Vector2::new(q2.cos(), q2.sin()) * L1;
    let d = (b - a).norm();
    let u = (b - a) / d;
    let m = a + u * (d / 2.0); // equal distal lengths: the chord midpoint
    let h = (L2 * L2 - d * d / 4.0).sqrt();
    let perp = Vector2::new(-u.y, u.x);
    let p = [m + perp * h, m - perp * h]
        .into_iter()
        .max_by(|x, y| x.norm().total_cmp(&y.norm()))
        .unwrap();
    let wrap = |x: f64| {
        (x + std::f64::consts::PI).rem_euclid(2.0 * std::f64::consts::PI) - std::f64::consts::PI
    };
    let ka = wrap((p - a).y.atan2((p - a).x) - q1);
    let kb = wrap((p - b).y.atan2((p - b).x) - q2);
    (p, ka, kb)
}

#[test]
fn positions_and_velocities_match_the_closed_form() {
    let model = fivebar();
    let idx: Vec<usize> = ["motor_a", "knee_a", "motor_b", "knee_b"]
        .iter()
        .map(|n| model.q_index(n).unwrap())
        .collect();
    let mut data = Data::new(&model);
    let foot = model.link_id("foot").unwrap();
    // Motor angles around the workspace of Fig. 5 (leg pointing along +x, then +y).
    for (q1, q2) in [
        (0.9, -0.9),
        (1.2, -0.3),
        (2.0, 0.8),
        (0.5, -1.6),
        (2.6, 1.1),
    ] {
        let (p, ka, kb) = closed_form(q1, q2);
        let mut q = vec![0.0; 4];
        q[idx[0]] = q1;
        q[idx[2]] = q2;
        // Warm start 0.2 rad away from the solution, as a previous step would be.
        q[idx[1]] = ka + 0.2;
        q[idx[3]] = kb - 0.2;
        let sol = solve_loop_positions(&model, &mut data, &mut q, 1e-12, 50).unwrap();
        assert!(sol.residual <= 1e-12 && sol.iterations < 20, "{sol:?}");
        assert_relative_eq!(q[idx[1]], ka, epsilon = 1e-9);
        assert_relative_eq!(q[idx[3]], kb, epsilon = 1e-9);
        assert_eq!(
            (q[idx[0]], q[idx[2]]),
            (q1, q2),
            "actuated joints untouched"
        );
        forward_kinematics(&model, &mut data, &q, None).unwrap();
        assert_relative_eq!(
            data.link_pose(&model, foot).translation.vector.xy(),
            p,
            epsilon = 1e-10
        );

        // Velocities: the foot velocity against the closed form's derivative.
        let (w1, w2) = (0.7, -1.3);
        let mut qd = vec![0.0; 4];
        qd[idx[0]] = w1;
        qd[idx[2]] = w2;
        solve_loop_velocities(&model, &mut data, &q, &mut qd).unwrap();
        let h = 1e-6;
        let (pp, kap, kbp) = closed_form(q1 + h * w1, q2 + h * w2);
        let (pm, kam, kbm) = closed_form(q1 - h * w1, q2 - h * w2);
        assert_relative_eq!(qd[idx[1]], (kap - kam) / (2.0 * h), epsilon = 1e-6);
        assert_relative_eq!(qd[idx[3]], (kbp - kbm) / (2.0 * h), epsilon = 1e-6);
        let tw = link_twist(&model, &mut data, foot, &q, &qd, None, None).unwrap();
        let r = data.link_pose(&model, foot).rotation;
        let v_world = r * tw.linear;
        assert_relative_eq!(v_world.xy(), (pp - pm) / (2.0 * h), epsilon = 1e-6);
        // The other chain's tip moves identically: the loop stays closed.
        let tb = link_twist(
            &model,
            &mut data,
            model.link_id("distal_b").unwrap(),
            &q,
            &qd,
            None,
            None,
        )
        .unwrap();
        let rb = data
            .link_pose(&model, model.link_id("distal_b").unwrap())
            .rotation;
        assert_relative_eq!(
            rb * tb.point_velocity(&Vector3::new(0.15, 0.0, 0.0)),
            v_world,
            epsilon = 1e-12
        );
    }
}

#[test]
fn unreachable_configuration_is_a_clear_error() {
    let model = fivebar();
    let mut data = Data::new(&model);
    // Motors 180 degrees apart: elbows 0.16 m apart, fine; but put the distal
    // links out of reach by asking for a loop the links cannot close: both
    // motors are coaxial, so no motor angle is out of reach. Use a closure
    // point beyond the links' reach instead.
    let far = Model::from_urdf_file(fixture("fivebar.urdf"), &LoadOptions::default())
        .unwrap()
        .with_loop_closure(
            "distal_a",
            Vector3::new(0.15, 0.0, 0.0),
            "proximal_b",
            Vector3::new(0.5, 0.0, 0.0),
            &["knee_a"],
        )
        .unwrap();
    let mut dfar = Data::new(&far);
    let mut q = vec![0.0, 0.0, 0.0, 0.0];
    q[far.q_index("motor_b").unwrap()] = 1.0;
    match solve_loop_positions(&far, &mut dfar, &mut q, 1e-10, 50) {
        Err(Error::NoConvergence { residual, .. }) => assert!(residual > 0.1),
        other => panic!("expected NoConvergence, got {other:?}"),
    }
    // A Data made for another model is refused.
    let mut q = vec![0.0; 4];
    assert!(matches!(
        solve_loop_positions(&far, &mut data, &mut q, 1e-10, 50),
        Err(Error::InvalidArgument { .. })
    ));
    // Unknown names.
    let e = fivebar()
        .with_loop_closure(
            "distal_c",
            Vector3::zeros(),
            "distal_b",
            Vector3::zeros(),
            &["knee_a"],
        )
        .unwrap_err();
    assert!(
        e.to_string().contains("did you mean 'distal_a'")
            || e.to_string().contains("did you mean 'distal_b'"),
        "{e}"
    );
}
