//! Effort detection on free motion whose motor torque jumps (a controller
//! switching gains, a trajectory's acceleration steps), logged the two ways
//! drivers log efforts: measured at the sample (applied over the step
//! before it) or commanded from it (applied over the step after). Neither
//! may read as a contact, the estimator must tell which it was given, a
//! constant torque offset must be calibrated away, and a contact after
//! such motion must still be found and released promptly.

use velcontact_core::dynamics::{DynamicsData, GRAVITY, rnea};
use velcontact_core::estimator::{
    ContactEstimator, Detection, EstimateFlag, EstimatorOptions, StepInput,
};
use velcontact_core::kinematics::{Data, ReferenceFrame, forward_kinematics, link_point_jacobian};
use velcontact_core::model::Model;
use velcontact_tests::box_arm7;

const DT: f64 = 1e-3;

struct Log {
    t: Vec<f64>,
    q: Vec<Vec<f64>>,
    qd: Vec<Vec<f64>>,
    /// Measured: `tau_k` is the torque over the step ending at `k`.
    tau: Vec<Vec<f64>>,
    on: Vec<bool>,
}

/// One step of `acc` (semi-implicit Euler) from `q`, `qd`, and the motor
/// torque that made it: backward differences, the torque that took the
/// previous velocity to this one, as the observer integrates.
fn advance(
    model: &Model,
    dd: &mut DynamicsData,
    q: &mut [f64],
    qd: &mut [f64],
    acc: &[f64],
) -> Vec<f64> {
    let prev = qd.to_vec();
    for i in 0..qd.len() {
        qd[i] += acc[i] * DT;
        q[i] += qd[i] * DT;
    }
    let qdd: Vec<f64> = (0..qd.len()).map(|i| (qd[i] - prev[i]) / DT).collect();
    rnea(model, dd, q, qd, &qdd, None, &GRAVITY)
        .unwrap()
        .to_vec()
}

/// Free motion with joint accelerations that step every 0.1 s (up to 4
/// rad/s^2: torque jumps of several N m), and from `contact` (a step
/// range) a 15 N force on `l6`.
fn simulate(model: &Model, steps: usize, contact: Option<std::ops::Range<usize>>) -> Log {
    let nv = model.nv();
    let mut dd = DynamicsData::new(model);
    let mut data = Data::new(model);
    let mut jp = nalgebra::Matrix3xX::zeros(nv);
    let mut q = vec![0.2, -0.5, 0.3, 1.2, -0.4, 0.9, 0.1];
    let mut qd = vec![0.0; nv];
    let (mut qs, mut qds, mut tau, mut on) = (vec![], vec![], vec![], vec![]);
    let l6 = model.link_id("l6").unwrap();
    let c = nalgebra::Vector3::new(0.03, 0.0, 0.08);
    let f = nalgebra::Vector3::new(-15.0, 2.0, 1.0);
    for k in 0..steps {
        let seg = (k / 100) as f64;
        // The motion slows down over the log so it stays within limits.
        let acc: Vec<f64> = (0..nv)
            .map(|i| 4.0 * ((seg * 1.7 + i as f64 * 0.9).sin()) - 2.0 * qd[i])
            .collect();
        let mut tm = advance(model, &mut dd, &mut q, &mut qd, &acc);
        let touching = contact.as_ref().is_some_and(|r| r.contains(&k));
        if touching {
            forward_kinematics(model, &mut data, &q, None).unwrap();
            link_point_jacobian(model, &mut data, l6, &c, ReferenceFrame::Local, &mut jp).unwrap();
            let ext = jp.transpose() * f;
            for i in 0..nv {
                tm[i] -= ext[i];
            }
        }
        qs.push(q.clone());
        qds.push(qd.clone());
        tau.push(tm);
        on.push(touching);
    }
    Log {
        t: (0..steps).map(|k| k as f64 * DT).collect(),
        q: qs,
        qd: qds,
        tau,
        on,
    }
}

/// The same log as a simulator writes it: the torque commanded at `k`
/// acts over the step after `k`, so the sample at `k` holds what the
/// measured log holds at `k + 1`.
fn commanded(log: &Log) -> Vec<Vec<f64>> {
    let n = log.tau.len();
    (0..n)
        .map(|k| log.tau[(k + 1).min(n - 1)].clone())
        .collect()
}

fn effort() -> EstimatorOptions {
    EstimatorOptions {
        detect: Detection::Effort,
        ..Default::default()
    }
}

/// The steps with a live (not lost) contact.
fn reported(est: &mut ContactEstimator, log: &Log, tau: &[Vec<f64>]) -> Vec<bool> {
    (0..log.t.len())
        .map(|k| {
            let input = StepInput::new(log.t[k], &log.q[k], &log.qd[k]).with_tau(&tau[k]);
            let out = est.step(&input).unwrap();
            out.iter().any(|e| e.flag != EstimateFlag::Lost)
        })
        .collect()
}

#[test]
fn torque_jumps_in_free_motion_are_no_contact_either_way_they_are_logged() {
    let model = box_arm7();
    let log = simulate(&model, 1500, None);
    let jump = log
        .tau
        .windows(2)
        .map(|w| {
            (0..7)
                .map(|i| (w[1][i] - w[0][i]).abs())
                .fold(0.0, f64::max)
        })
        .fold(0.0, f64::max);
    assert!(jump > 1.0, "the log's torque jumps are {jump} N m");
    for (name, tau, sign) in [
        ("measured", log.tau.clone(), 1.0),
        ("commanded", commanded(&log), -1.0),
    ] {
        let mut est = ContactEstimator::new(&model, None, effort()).unwrap();
        let rep = reported(&mut est, &log, &tau);
        let n = rep.iter().filter(|&&x| x).count();
        assert_eq!(n, 0, "{name}: {n} steps report a contact in free motion");
        let (s, sd) = est.effort_timing();
        assert!(
            s * sign > 0.9 && sd < 0.1,
            "{name}: the efforts' timing fitted as {s} +- {sd}"
        );
    }
}

#[test]
fn a_constant_torque_offset_is_calibrated_away() {
    let model = box_arm7();
    let log = simulate(&model, 1500, Some(700..1100));
    let offset = [0.8, -1.5, 0.4, 0.9, -0.3, 0.2, 0.05];
    let tau: Vec<Vec<f64>> = log
        .tau
        .iter()
        .map(|t| t.iter().zip(offset).map(|(a, b)| a + b).collect())
        .collect();
    let mut est = ContactEstimator::new(&model, None, effort()).unwrap();
    let mut forces = vec![];
    let mut reported = vec![];
    for k in 0..log.t.len() {
        let input = StepInput::new(log.t[k], &log.q[k], &log.qd[k]).with_tau(&tau[k]);
        let out = est.step(&input).unwrap();
        let live = out.iter().find(|e| e.flag != EstimateFlag::Lost);
        reported.push(live.is_some());
        if log.on[k] && k >= 800 {
            let e = live.expect("a contact while the force acts");
            forces.push(e.force.expect("a force with torques").norm());
        }
    }
    let free = reported
        .iter()
        .zip(&log.on)
        .enumerate()
        .filter(|(k, (r, on))| **r && !**on && !(1100..1150).contains(k))
        .count();
    assert_eq!(free, 0, "{free} contact-free steps report a contact");
    forces.sort_by(f64::total_cmp);
    let median = forces[forces.len() / 2];
    let truth = (15.0f64 * 15.0 + 4.0 + 1.0).sqrt();
    assert!(
        (median - truth).abs() < 0.1 * truth,
        "median force {median} N against {truth} N"
    );
}

#[test]
fn a_contact_after_jumpy_motion_is_found_and_released_promptly() {
    let model = box_arm7();
    let log = simulate(&model, 1500, Some(700..1100));
    for (name, tau) in [
        ("measured", log.tau.clone()),
        ("commanded", commanded(&log)),
    ] {
        let mut est = ContactEstimator::new(&model, None, effort()).unwrap();
        let rep = reported(&mut est, &log, &tau);
        let first = rep.iter().position(|&x| x).expect("the contact is found");
        let last = rep.iter().rposition(|&x| x).unwrap();
        assert!(
            (700..=710).contains(&first),
            "{name}: found at step {first}, the force starts at 700"
        );
        assert!(
            (1099..1150).contains(&last),
            "{name}: last reported at step {last}, the force ends at 1099"
        );
        assert!(
            rep[700..1100].iter().skip(10).all(|&x| x),
            "{name}: the contact drops out while the force acts"
        );
    }
}

#[test]
fn a_given_timing_is_used_and_not_fitted() {
    let model = box_arm7();
    let log = simulate(&model, 1500, None);
    let opts = EstimatorOptions {
        effort_timing: Some(-1.0),
        ..effort()
    };
    let mut est = ContactEstimator::new(&model, None, opts).unwrap();
    let tau = commanded(&log);
    let rep = reported(&mut est, &log, &tau);
    assert!(rep.iter().all(|&x| !x), "free motion reported a contact");
    assert_eq!(est.effort_timing(), (-1.0, 0.0));
    let bad = EstimatorOptions {
        effort_timing: Some(f64::NAN),
        ..effort()
    };
    let err = ContactEstimator::new(&model, None, bad)
        .unwrap_err()
        .to_string();
    assert!(err.contains("effort_timing"), "{err}");
}

/// A log that begins in contact: the calibration takes the contact's
/// torque for the model's offset. When the link lifts off, the torque the
/// model explains with no contact is back, and that is no contact (it read
/// as one of the offset's opposite, sure, to the end of the log). While in
/// contact the arm moves and the contact's torque changes with the pose:
/// that change is detected, and released with the lift-off.
#[test]
fn a_contact_the_log_starts_in_is_dropped_at_lift_off_not_mirrored() {
    let model = box_arm7();
    let log = simulate(&model, 1500, Some(0..500));
    let mut est = ContactEstimator::new(&model, None, effort()).unwrap();
    let rep = reported(&mut est, &log, &log.tau);
    // Released within 50 ms of the lift-off, the estimator's goal.
    let after = rep[550..].iter().filter(|&&x| x).count();
    assert_eq!(
        after, 0,
        "{after} steps 50 ms after the lift-off report a contact"
    );
    assert!(est.started_in_contact());
    let mut free = ContactEstimator::new(&model, None, effort()).unwrap();
    let free_log = simulate(&model, 1500, None);
    reported(&mut free, &free_log, &free_log.tau);
    assert!(!free.started_in_contact());
}

/// Free motion whose torque ramps steadily (a constant jerk: the
/// efforts' timing error is a constant through the calibration), turning
/// a little from 0.3 s on, logged with the efforts 3 ms late (a driver's filter
/// or bus): measured torques, three steps behind the states.
fn delayed_smooth_log(model: &Model, steps: usize) -> (Log, Vec<Vec<f64>>) {
    let nv = model.nv();
    let mut dd = DynamicsData::new(model);
    let mut q = vec![0.2, -0.5, 0.3, 1.2, -0.4, 0.9, 0.1];
    let mut qd = vec![0.0; nv];
    let (mut qs, mut qds, mut tau) = (vec![], vec![], vec![]);
    for k in 0..steps {
        let t = k as f64 * DT;
        let acc: Vec<f64> = (0..nv)
            .map(|i| {
                let ramp = 2.0 * t * (1.0 + 0.2 * i as f64);
                let turn = if t > 0.3 {
                    0.4 * ((6.0 * (t - 0.3) + i as f64).sin() - (i as f64).sin())
                } else {
                    0.0
                };
                ramp + turn - 0.5 * qd[i]
            })
            .collect();
        tau.push(advance(model, &mut dd, &mut q, &mut qd, &acc));
        qs.push(q.clone());
        qds.push(qd.clone());
    }
    let late: Vec<Vec<f64>> = (0..steps)
        .map(|k| tau[k.saturating_sub(3)].clone())
        .collect();
    let log = Log {
        t: (0..steps).map(|k| k as f64 * DT).collect(),
        q: qs,
        qd: qds,
        tau,
        on: vec![false; steps],
    };
    (log, late)
}

/// Efforts late by more than a step are fitted (the skew and the
/// trapezoid's half step: `s = 7`), and the steady motion through the
/// calibration, whose timing error the offset takes in, is no contact
/// once it turns.
#[test]
fn efforts_late_by_3_ms_are_fitted_after_a_steady_calibration() {
    let model = box_arm7();
    let (log, late) = delayed_smooth_log(&model, 1500);
    let mut est = ContactEstimator::new(&model, None, effort()).unwrap();
    let rep = reported(&mut est, &log, &late);
    let n = rep.iter().filter(|&&x| x).count();
    let (s, sd) = est.effort_timing();
    assert_eq!(
        n, 0,
        "{n} free-motion steps report a contact (timing {s} +- {sd})"
    );
    // Measured (1) and three steps late (2 x 3 half steps).
    assert!(
        (s - 7.0).abs() < 1.0 && sd < 1.0,
        "the efforts' timing fitted as {s} +- {sd}"
    );
}
