//! The run-time contact estimator on a seven-joint arm of boxes, with
//! motor torques made consistent with the model's dynamics (RNEA) and a
//! known contact force, so the momentum observer sees the true external
//! torque: detection, isolation, localization and force; the no-confident-
//! wrong-answer property; per-link flags; bad input.

use nalgebra::{DMatrix, Vector3};
use velcontact_core::dynamics::{DynamicsData, GRAVITY, rnea};
use velcontact_core::estimator::{
    ContactEstimator, Detection, EstimateFlag, EstimatorOptions, Evidence, StepInput,
};
use velcontact_core::geometry::{SamplingOptions, Surface};
use velcontact_core::kinematics::{Data, ReferenceFrame, forward_kinematics, link_point_jacobian};
use velcontact_core::model::{LoadOptions, Model};
use velcontact_tests::box_arm7 as arm;

const DT: f64 = 1e-3;

struct Log {
    t: Vec<f64>,
    q: Vec<Vec<f64>>,
    qd: Vec<Vec<f64>>,
    tau: Vec<Vec<f64>>,
    /// Whether the force acts at the step.
    on: Vec<bool>,
    /// Which contact acts at the step (an index of `contacts`).
    phase: Vec<Option<usize>>,
    /// Each contact, in turn.
    contacts: Vec<Contact>,
    c: Vector3<f64>,
    f_link: Vector3<f64>,
}

/// One contact of a log: the link, the point and its outward normal, and
/// the force (link frame).
struct Contact {
    link: String,
    c: Vector3<f64>,
    n: Vector3<f64>,
    f: Vector3<f64>,
}

/// Free motion, an approach along the contact's outward normal, then a
/// force `f` at `c` (link frame) on `link` while the arm moves through the
/// joints that keep `c` still, then release.
fn simulate(model: &Model, link: &str, sample: usize) -> Log {
    simulate_phases(model, &[(link, sample, 700)])
}

/// As [`simulate`], with the contact at each `(link, sample, steps)` in
/// turn: it jumps from one to the next with no release between.
fn simulate_phases(model: &Model, phases: &[(&str, usize, usize)]) -> Log {
    let contacts: Vec<Contact> = phases
        .iter()
        .map(|&(link, sample, _)| {
            let id = model.link_id(link).unwrap();
            let s = Surface::from_link(model, id, &SamplingOptions::default()).unwrap();
            let (c, n) = (s.points()[sample], s.normals()[sample]);
            let f = -n * 12.0 + n.cross(&Vector3::new(0.3, 0.5, 0.8)).normalize() * 2.0;
            Contact {
                link: link.to_string(),
                c,
                n,
                f,
            }
        })
        .collect();
    let nv = model.nv();
    let mut data = Data::new(model);
    let mut dd = DynamicsData::new(model);
    let (free, approach, release) = (300, 20, 100);
    let contact: usize = phases.iter().map(|p| p.2).sum();
    let total = free + approach + contact + release;
    // The contact of step k, or the first before and the last after.
    let which = |k: usize| {
        let mut end = free + approach;
        for (p, ph) in phases.iter().enumerate() {
            end += ph.2;
            if k < end {
                return p;
            }
        }
        phases.len() - 1
    };
    let phase: Vec<Option<usize>> = (0..total)
        .map(|k| {
            (free + approach..free + approach + contact)
                .contains(&k)
                .then(|| which(k))
        })
        .collect();
    let mut q = vec![0.2, -0.5, 0.3, 1.2, -0.4, 0.9, 0.1];
    let mut jp = nalgebra::Matrix3xX::zeros(nv);
    let (mut qs, mut qds) = (vec![], vec![]);
    for k in 0..total {
        let t = k as f64 * DT;
        let Contact { link, c, n, .. } = &contacts[which(k)];
        let id = model.link_id(link).unwrap();
        forward_kinematics(model, &mut data, &q, None).unwrap();
        link_point_jacobian(model, &mut data, id, c, ReferenceFrame::Local, &mut jp).unwrap();
        let j = DMatrix::from_column_slice(3, nv, jp.as_slice());
        let svd = j.clone().svd(true, true);
        let pinv = svd.pseudo_inverse(1e-9).unwrap();
        let null = DMatrix::identity(nv, nv) - &pinv * &j;
        let z = nalgebra::DVector::from_fn(nv, |i, _| {
            (2.0 * std::f64::consts::PI * (0.4 + 0.13 * i as f64) * t + i as f64).sin()
        });
        let mut qd = &null * z * 0.6;
        if (free..free + approach).contains(&k) {
            // A smooth approach: speed sin^2 up to 0.1 m/s along n.
            let u = std::f64::consts::PI * (k - free) as f64 / approach as f64;
            let v = n * (0.1 * u.sin().powi(2));
            qd += &pinv * nalgebra::DVector::from_column_slice(v.as_slice());
        }
        qs.push(q.clone());
        qds.push(qd.as_slice().to_vec());
        for i in 0..nv {
            q[i] += qd[i] * DT;
        }
    }
    let mut tau = Vec::with_capacity(total);
    for k in 0..total {
        let qdd: Vec<f64> = (0..nv)
            .map(|i| {
                // Backward differences, as the observer integrates.
                let prev = if k == 0 { qds[0][i] } else { qds[k - 1][i] };
                (qds[k][i] - prev) / DT
            })
            .collect();
        let mut tm = rnea(model, &mut dd, &qs[k], &qds[k], &qdd, None, &GRAVITY)
            .unwrap()
            .to_vec();
        if let Some(p) = phase[k] {
            let Contact { link, c, f, .. } = &contacts[p];
            let id = model.link_id(link).unwrap();
            forward_kinematics(model, &mut data, &qs[k], None).unwrap();
            link_point_jacobian(model, &mut data, id, c, ReferenceFrame::Local, &mut jp).unwrap();
            let ext = jp.transpose() * f;
            for i in 0..nv {
                tm[i] -= ext[i];
            }
        }
        tau.push(tm);
    }
    Log {
        t: (0..total).map(|k| k as f64 * DT).collect(),
        q: qs,
        qd: qds,
        tau,
        on: phase.iter().map(Option::is_some).collect(),
        phase,
        c: contacts[0].c,
        f_link: contacts[0].f,
        contacts,
    }
}

fn inputs(log: &Log, torques: bool) -> Vec<StepInput<'_>> {
    (0..log.t.len())
        .map(|k| {
            let s = StepInput::new(log.t[k], &log.q[k], &log.qd[k]);
            if torques { s.with_tau(&log.tau[k]) } else { s }
        })
        .collect()
}

#[test]
fn fused_evidence_finds_link_point_and_force_from_effort() {
    let model = arm();
    let log = simulate(&model, "l5", 150);
    let opts = EstimatorOptions {
        detect: Detection::Effort,
        // The log's torques are the measured kind (backward differences).
        effort_timing: Some(1.0),
        ..Default::default()
    };
    let mut est = ContactEstimator::new(&model, None, opts).unwrap();
    let l5 = model.link_id("l5").unwrap();
    let onset = log.on.iter().position(|&x| x).unwrap();
    let (mut detected, mut lost) = (None, 0);
    let (mut sustained, mut right, mut errs) = (0, 0, vec![]);
    for (k, input) in inputs(&log, true).iter().enumerate() {
        let out = est.step(input).unwrap();
        if detected.is_none() && out.iter().any(|e| e.flag != EstimateFlag::Lost) {
            detected = Some(k);
        }
        lost += out.iter().filter(|e| e.flag == EstimateFlag::Lost).count();
        if log.on[k] && k > onset + 150 {
            sustained += 1;
            let e = out.first().expect("an estimate in sustained contact");
            if e.link == l5 {
                right += 1;
                errs.push((e.point - log.c).norm());
                let f = e.force.expect("a force with torques");
                assert!(
                    (f - est_rot(&model, &log.q[k], "l5") * log.f_link).norm() < 0.2 * 12.0,
                    "force {f} at step {k}"
                );
            }
            // Never a confident wrong answer.
            if e.flag != EstimateFlag::Ambiguous {
                assert!(
                    e.link == l5 && (e.point - log.c).norm() < 0.02,
                    "step {k}: {e:?}"
                );
            }
        }
    }
    let delay = detected.unwrap() as f64 - onset as f64;
    assert!(
        (0.0..=10.0).contains(&delay),
        "detected {delay} steps after the onset"
    );
    assert_eq!(lost, 1, "the end of the contact is reported once");
    assert!(
        right as f64 >= 0.99 * sustained as f64,
        "{right} of {sustained}"
    );
    errs.sort_by(f64::total_cmp);
    let median = errs[errs.len() / 2];
    assert!(median < 0.01, "median error {median}");
}

fn est_rot(model: &Model, q: &[f64], link: &str) -> nalgebra::UnitQuaternion<f64> {
    let mut d = Data::new(model);
    forward_kinematics(model, &mut d, q, None).unwrap();
    d.link_pose(model, model.link_id(link).unwrap()).rotation
}

#[test]
fn step_by_step_equals_run() {
    let model = arm();
    let log = simulate(&model, "l6", 40);
    let opts = EstimatorOptions {
        detect: Detection::Effort,
        // The log's torques are the measured kind (backward differences).
        effort_timing: Some(1.0),
        ..Default::default()
    };
    let mut a = ContactEstimator::new(&model, None, opts.clone()).unwrap();
    let batch = a.run(inputs(&log, true)).unwrap();
    let mut b = ContactEstimator::new(&model, None, opts).unwrap();
    for (k, input) in inputs(&log, true).iter().enumerate() {
        assert_eq!(b.step(input).unwrap(), &batch[k][..], "step {k}");
    }
    // And again after a reset.
    a.reset();
    assert_eq!(a.run(inputs(&log, true)).unwrap(), batch);
}

#[test]
fn per_link_flags_open_one_contact_per_link() {
    let model = arm();
    let log = simulate(&model, "l4", 100);
    let links: Vec<_> = ["l3", "l4", "l7"]
        .iter()
        .map(|n| model.link_id(n).unwrap())
        .collect();
    let opts = EstimatorOptions {
        evidence: Evidence {
            velocity: true,
            torque: false,
            support: false,
        },
        ..Default::default()
    };
    let mut est = ContactEstimator::new(&model, Some(&links), opts).unwrap();
    for (k, input) in inputs(&log, false).iter().enumerate() {
        // The arm's l4 touches; l7 is (also) flagged for a while.
        let flags = [false, log.on[k], (500..700).contains(&k)];
        let out = est.step(&input.with_contact(&flags)).unwrap();
        let open = flags.iter().filter(|&&f| f).count();
        let live = out.iter().filter(|e| e.flag != EstimateFlag::Lost).count();
        assert_eq!(live, open, "step {k}");
        for e in out {
            assert!(e.link == links[1] || e.link == links[2], "step {k}: {e:?}");
        }
    }
}

#[test]
fn bad_input_is_named() {
    let model = arm();
    let mut est = ContactEstimator::new(&model, None, EstimatorOptions::default()).unwrap();
    let q = [0.0; 7];
    let err = est
        .step(&StepInput::new(0.0, &q, &q))
        .unwrap_err()
        .to_string();
    assert!(err.contains("in_contact"), "{err}");
    let err = est
        .step(&StepInput::new(0.0, &q, &q).with_contact(&[true, false]))
        .unwrap_err()
        .to_string();
    assert!(err.contains("in_contact") && err.contains("7"), "{err}");
    let err = est
        .step(&StepInput::new(0.0, &q, &q[..6]).with_contact(&[true]))
        .unwrap_err()
        .to_string();
    assert!(err.contains("qd"), "{err}");
    est.step(&StepInput::new(0.0, &q, &q).with_contact(&[false]))
        .unwrap();
    let err = est
        .step(&StepInput::new(0.0, &q, &q).with_contact(&[false]))
        .unwrap_err()
        .to_string();
    assert!(err.contains("t:"), "{err}");

    let mut eff = ContactEstimator::new(
        &model,
        None,
        EstimatorOptions {
            detect: Detection::Effort,
            ..Default::default()
        },
    )
    .unwrap();
    let err = eff
        .step(&StepInput::new(0.0, &q, &q))
        .unwrap_err()
        .to_string();
    assert!(err.contains("tau"), "{err}");

    let solo = Model::from_urdf_file(
        velcontact_tests::fixture("solo12.urdf"),
        &LoadOptions {
            floating_base: true,
            ..Default::default()
        },
    )
    .unwrap();
    let foot = solo.link_id("HR_FOOT").unwrap();
    let s = Surface::from_samples(&[Vector3::zeros()], &[Vector3::z()]).unwrap();
    let err = ContactEstimator::with_surfaces(
        &solo,
        vec![(foot, s)],
        EstimatorOptions {
            detect: Detection::Effort,
            ..Default::default()
        },
    )
    .unwrap_err()
    .to_string();
    assert!(err.contains("floating base"), "{err}");
    let bad = EstimatorOptions {
        memory: -1.0,
        ..Default::default()
    };
    let err = ContactEstimator::new(&model, None, bad)
        .unwrap_err()
        .to_string();
    assert!(err.contains("memory"), "{err}");
}

#[test]
fn a_contact_that_jumps_far_is_found_again() {
    // The contact leaves one place on l6 for one on the opposite face, 10
    // cm away, with no release between (a slide faster than
    // max_slide_speed, or a release shorter than the detector's): the
    // hypotheses there were out of the candidates, and must be found
    // again within a few observations, not only as fast as sliding goes.
    let model = arm();
    let log = simulate_phases(&model, &[("l6", 40, 500), ("l6", 700, 800)]);
    let (c1, c2) = (log.contacts[0].c, log.contacts[1].c);
    assert!((c1 - c2).norm() > 0.05, "{c1} {c2}");
    let opts = EstimatorOptions {
        detect: Detection::Effort,
        // The log's torques are the measured kind (backward differences).
        effort_timing: Some(1.0),
        ..Default::default()
    };
    let mut est = ContactEstimator::new(&model, None, opts).unwrap();
    let l6 = model.link_id("l6").unwrap();
    let jump = log.phase.iter().position(|&p| p == Some(1)).unwrap();
    // The first step within 1 cm of the new place, the last that is not
    // (or is not sure), the last sure answer over 2 cm off.
    let (mut found, mut unsettled, mut sure_wrong) = (None, 0, 0);
    for (k, input) in inputs(&log, true).iter().enumerate() {
        let out = est.step(input).unwrap();
        if log.phase[k] != Some(1) {
            continue;
        }
        // The live estimate (a contact opened beside the old one takes
        // the torque, and the old one is reported lost).
        let e = out
            .iter()
            .find(|e| e.flag != EstimateFlag::Lost)
            .expect("an estimate in contact");
        let err = if e.link == l6 {
            (e.point - c2).norm()
        } else {
            f64::INFINITY
        };
        if found.is_none() && err < 0.01 {
            found = Some(k - jump);
        }
        if err >= 0.01 || e.flag != EstimateFlag::Tracked {
            unsettled = k - jump;
        }
        if err >= 0.02 && e.flag != EstimateFlag::Ambiguous {
            sure_wrong = k - jump;
        }
    }
    // Sliding alone (0.5 m/s over 10 cm) found it after 130 ms, and the
    // estimate settled after 315 ms; readmission does it in 57 and 76.
    let found = found.expect("the new place is found");
    assert!(found <= 100, "found {found} ms after the jump");
    assert!(unsettled <= 150, "settled {unsettled} ms after the jump");
    // The old answer is sure for as long as one observation takes to
    // contradict it, no longer.
    assert!(
        sure_wrong <= 5,
        "sure and wrong {sure_wrong} ms after the jump"
    );
}

/// Two contacts, both held still by the arm's motion (the null space of
/// both points' Jacobians, a single degree of freedom on seven joints):
/// the first from the approach to the end, the second (its force `f2`)
/// during `second` steps of it.
fn simulate_two(
    model: &Model,
    first: (&str, usize),
    second: (&str, usize, std::ops::Range<usize>),
    f2: f64,
) -> Log {
    let nv = model.nv();
    let point = |link: &str, sample: usize| {
        let id = model.link_id(link).unwrap();
        let s = Surface::from_link(model, id, &SamplingOptions::default()).unwrap();
        (id, s.points()[sample], s.normals()[sample])
    };
    let (id1, c1, n1) = point(first.0, first.1);
    let (id2, c2, n2) = point(second.0, second.1);
    let f1 = -n1 * 12.0 + n1.cross(&Vector3::new(0.3, 0.5, 0.8)).normalize() * 2.0;
    let (free, approach, contact, release) = (300, 20, 900, 100);
    let total = free + approach + contact + release;
    let mut data = Data::new(model);
    let mut dd = DynamicsData::new(model);
    let (mut j1, mut j2) = (
        nalgebra::Matrix3xX::zeros(nv),
        nalgebra::Matrix3xX::zeros(nv),
    );
    let mut q = vec![0.2, -0.5, 0.3, 1.2, -0.4, 0.9, 0.1];
    let (mut qs, mut qds, mut tau, mut on) = (vec![], vec![], vec![], vec![]);
    let mut prev_qd = vec![0.0; nv];
    for k in 0..total {
        let t = k as f64 * DT;
        forward_kinematics(model, &mut data, &q, None).unwrap();
        link_point_jacobian(model, &mut data, id1, &c1, ReferenceFrame::Local, &mut j1).unwrap();
        link_point_jacobian(model, &mut data, id2, &c2, ReferenceFrame::Local, &mut j2).unwrap();
        let mut j = DMatrix::zeros(6, nv);
        j.rows_mut(0, 3).copy_from(&j1);
        j.rows_mut(3, 3).copy_from(&j2);
        let pinv = j.clone().svd(true, true).pseudo_inverse(1e-9).unwrap();
        let null = DMatrix::identity(nv, nv) - &pinv * &j;
        let z = nalgebra::DVector::from_fn(nv, |i, _| {
            (2.0 * std::f64::consts::PI * (0.4 + 0.13 * i as f64) * t + i as f64).sin()
        });
        let mut qd = &null * z * 1.5;
        if (free..free + approach).contains(&k) {
            let u = std::f64::consts::PI * (k - free) as f64 / approach as f64;
            let v = n1 * (0.1 * u.sin().powi(2));
            let mut rhs = nalgebra::DVector::zeros(6);
            rhs.rows_mut(0, 3).copy_from(&v);
            qd += &pinv * rhs;
        }
        let qdd: Vec<f64> = (0..nv).map(|i| (qd[i] - prev_qd[i]) / DT).collect();
        let mut tm = rnea(model, &mut dd, &q, qd.as_slice(), &qdd, None, &GRAVITY)
            .unwrap()
            .to_vec();
        let in1 = (free + approach..free + approach + contact).contains(&k);
        let in2 = in1 && second.2.contains(&(k - free - approach));
        if in1 {
            let ext = j1.transpose() * f1;
            for i in 0..nv {
                tm[i] -= ext[i];
            }
        }
        if in2 {
            let ext = j2.transpose() * (-n2 * f2);
            for i in 0..nv {
                tm[i] -= ext[i];
            }
        }
        qs.push(q.clone());
        qds.push(qd.as_slice().to_vec());
        tau.push(tm);
        on.push(in1);
        prev_qd.copy_from_slice(qd.as_slice());
        for i in 0..nv {
            q[i] += qd[i] * DT;
        }
    }
    Log {
        t: (0..total).map(|k| k as f64 * DT).collect(),
        q: qs,
        qd: qds,
        tau,
        phase: on.iter().map(|&x| x.then_some(0)).collect(),
        on,
        c: c1,
        f_link: f1,
        contacts: vec![],
    }
}

/// A second contact (on `l7`, whose torque shows on the two joints beyond
/// `l5`) while the `l5` contact is held, with effort detection: it opens
/// from the torque the first leaves, on `l7`, and closes once, soon after
/// its force ends. Two contacts on seven joints are ten unknowns against
/// seven torques: never sure.
#[test]
fn a_second_contact_opens_and_closes_from_the_torque_left() {
    let model = arm();
    let (start, end) = (250, 650);
    let log = simulate_two(&model, ("l5", 150), ("l7", 300, start..end), 8.0);
    let onset = log.on.iter().position(|&x| x).unwrap();
    let (start, end) = (onset + start, onset + end);
    let l7 = model.link_id("l7").unwrap();
    let opts = EstimatorOptions {
        detect: Detection::Effort,
        // The log's torques are the measured kind (backward differences).
        effort_timing: Some(1.0),
        ..Default::default()
    };
    let mut est = ContactEstimator::new(&model, None, opts).unwrap();
    let (mut two, mut on_l7, mut window, mut lost_after) = (0, 0, 0, 0);
    let contact_end = log.on.iter().rposition(|&x| x).unwrap();
    for (k, input) in inputs(&log, true).iter().enumerate() {
        let out = est.step(input).unwrap();
        let live: Vec<_> = out
            .iter()
            .filter(|e| e.flag != EstimateFlag::Lost)
            .collect();
        if k < start {
            assert!(live.len() <= 1, "step {k}: {out:?}");
        }
        if (start + 200..end).contains(&k) {
            window += 1;
            two += usize::from(live.len() == 2);
            on_l7 += usize::from(live.iter().any(|e| e.link == l7));
            for e in &live {
                assert_eq!(e.flag, EstimateFlag::Ambiguous, "step {k}: {e:?}");
            }
        }
        if (end..contact_end).contains(&k) {
            lost_after += out.iter().filter(|e| e.flag == EstimateFlag::Lost).count();
        }
        if (end + 100..contact_end).contains(&k) {
            assert_eq!(live.len(), 1, "step {k}: {out:?}");
        }
    }
    assert!(
        two as f64 >= 0.9 * window as f64,
        "two contacts at {two} of {window} steps"
    );
    assert!(
        on_l7 as f64 >= 0.9 * window as f64,
        "l7 at {on_l7} of {window} steps"
    );
    assert_eq!(lost_after, 1, "the second contact's end is reported once");
}
