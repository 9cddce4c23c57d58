//! The hot path allocates nothing once a `Data` exists: forward kinematics,
//! Jacobians, link twists and loop-closure solves are counted with a
//! counting global allocator. Counts are per thread, so the test harness
//! reporting another test's result meanwhile does not count.
#![allow(unsafe_code)]

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

use nalgebra::Vector3;
use velcontact_core::geometry::{SamplingOptions, Surface};
use velcontact_core::kinematics::{
    Data, ReferenceFrame, compute_link_jacobian, forward_kinematics, link_twist,
    solve_loop_positions, solve_loop_velocities,
};
use velcontact_core::localize::{
    Candidates, ContactTracker, LocalizerOptions, TrackerOptions, VelocityLocalizer,
};
use velcontact_core::model::CollisionShape;
use velcontact_core::model::{LoadOptions, Model};
use velcontact_core::spatial::Twist;
use velcontact_tests::fixture;

struct Counting;

thread_local! {
    static ALLOCS: Cell<usize> = const { Cell::new(0) };
}

fn count() {
    // `try_with`: the slot may already be gone while a thread exits.
    let _ = ALLOCS.try_with(|c| c.set(c.get() + 1));
}

/// Allocations made so far by this thread.
fn allocs() -> usize {
    ALLOCS.with(|c| c.get())
}

// SAFETY: forwards to the system allocator, only counting calls.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        count();
        // SAFETY: same contract as the caller's.
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: same contract as the caller's.
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        count();
        // SAFETY: same contract as the caller's.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

/// The counter is global: tests in this binary take turns.
static SERIAL: std::sync::Mutex<()> = std::sync::Mutex::new(());

#[test]
fn hot_path_allocates_nothing() {
    let _turn = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let model = Model::from_urdf_file(
        fixture("solo12.urdf"),
        &LoadOptions {
            floating_base: true,
            ..Default::default()
        },
    )
    .unwrap();
    let mut data = Data::new(&model);
    let foot = model.link_id("HR_FOOT").unwrap();
    let q = [0.1; 12];
    let qd = [0.5; 12];
    let base = nalgebra::Isometry3::new(Vector3::new(0.1, 0.2, 0.3), Vector3::new(0.0, 0.1, 0.0));
    let bt = Twist::new(Vector3::new(0.1, 0.0, 0.0), Vector3::new(0.0, 0.0, 0.2));

    let fivebar = velcontact_tests::fivebar_closed();
    let mut fdata = Data::new(&fivebar);
    let mut fq = vec![0.9, 1.2, -0.9, -1.2];
    let mut fqd = vec![0.3, 0.0, -0.2, 0.0];

    let before = allocs();
    for _ in 0..100 {
        forward_kinematics(&model, &mut data, &q, Some(&base)).unwrap();
        compute_link_jacobian(&model, &mut data, foot, ReferenceFrame::Local).unwrap();
        let t = link_twist(&model, &mut data, foot, &q, &qd, Some(&base), Some(&bt)).unwrap();
        std::hint::black_box(t);
        solve_loop_positions(&fivebar, &mut fdata, &mut fq, 1e-12, 50).unwrap();
        solve_loop_velocities(&fivebar, &mut fdata, &fq, &mut fqd).unwrap();
    }
    let after = allocs();
    assert_eq!(after - before, 0, "allocations on the hot path");

    // Dynamics: mass matrix, bias forces and RNEA.
    let mut dd = velcontact_core::dynamics::DynamicsData::new(&model);
    let g = velcontact_core::dynamics::GRAVITY;
    let v18 = [0.2; 18];
    let before = allocs();
    for _ in 0..100 {
        velcontact_core::dynamics::mass_matrix(&model, &mut dd, &q).unwrap();
        velcontact_core::dynamics::bias_forces(&model, &mut dd, &q, &v18, Some(&base), &g).unwrap();
        velcontact_core::dynamics::rnea(&model, &mut dd, &q, &v18, &v18, Some(&base), &g).unwrap();
    }
    assert_eq!(allocs() - before, 0, "allocations in dynamics");
}

#[test]
fn localization_allocates_nothing_in_steady_state() {
    let _turn = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let opts = SamplingOptions {
        spacing: Some(0.003),
        ..Default::default()
    };
    let shapes = [
        CollisionShape::Box {
            size: Vector3::new(0.1, 0.04, 0.03),
        },
        CollisionShape::Cylinder {
            radius: 0.02,
            length: 0.1,
        },
        CollisionShape::Capsule {
            radius: 0.02,
            length: 0.1,
        },
    ];
    let twists: Vec<Twist> = (0..20)
        .map(|k| {
            let a = f64::from(k) * 0.37;
            Twist::new(
                Vector3::new(a.sin(), a.cos(), 0.3) * 0.1,
                Vector3::new(0.2 * a.cos(), 1.0, -0.5 * a.sin()),
            )
        })
        .collect();
    for shape in &shapes {
        let s = Surface::from_shape(shape, &nalgebra::Isometry3::identity(), &opts).unwrap();
        for exact in [true, false] {
            let loc = VelocityLocalizer::new(
                s.clone(),
                LocalizerOptions {
                    exact,
                    ..Default::default()
                },
            )
            .unwrap();
            let mut c = Candidates::default();
            let mut idx = Vec::new();
            let run = |c: &mut Candidates, idx: &mut Vec<u32>| {
                for (i, t) in twists.iter().enumerate() {
                    loc.candidates_into(
                        t,
                        if i % 2 == 0 { Some(&twists[0]) } else { None },
                        None,
                        c,
                    )
                    .unwrap();
                    loc.indices_within_into(t, 0.01, idx);
                }
            };
            run(&mut c, &mut idx); // buffers grow once
            let before = allocs();
            run(&mut c, &mut idx);
            assert_eq!(allocs() - before, 0, "{shape:?}, exact {exact}");
        }
        let mut tr = ContactTracker::new(
            VelocityLocalizer::new(s.clone(), LocalizerOptions::default()).unwrap(),
            TrackerOptions::default(),
        );
        let flags: Vec<bool> = (0..twists.len()).map(|i| i > 3).collect();
        for (t, f) in twists.iter().zip(&flags) {
            tr.step(t, *f).unwrap();
        }
        tr.reset();
        let before = allocs();
        for (t, f) in twists.iter().zip(&flags) {
            tr.step(t, *f).unwrap();
        }
        assert_eq!(allocs() - before, 0, "tracker on {shape:?}");
    }
}

#[test]
fn filter_steps_allocate_nothing_once_grown() {
    use velcontact_core::filter::{FilterOptions, MotionModel, ParticleFilter, WorldCandidates};
    let _turn = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    // A helix-like curve, shifted a little each step.
    let sets: Vec<WorldCandidates> = (0..40)
        .map(|k| WorldCandidates {
            points: (0..200)
                .map(|i| {
                    let s = i as f64 / 199.0 * 6.0 + k as f64 * 0.01;
                    Vector3::new(0.02 * s.cos(), 0.02 * s.sin(), 0.025 * s)
                })
                .collect(),
            segments: (0..199).map(|i| [i, i + 1]).collect(),
        })
        .collect();
    let motion =
        nalgebra::Isometry3::new(Vector3::new(1e-4, 0.0, 0.0), Vector3::new(0.0, 0.0, 1e-3));
    let mut f = ParticleFilter::new(FilterOptions {
        num_particles: 3000,
        motion_model: MotionModel::Mixture { switch_prob: 0.05 },
        ..Default::default()
    })
    .unwrap();
    // One worker, so that every allocation of a step is on the counted
    // thread.
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    let (warm, steady) = pool.install(|| {
        f.reset(&sets[0]).unwrap();
        let before = allocs();
        for s in &sets[1..10] {
            f.step(s, Some(&motion)).unwrap();
        }
        let warm = allocs() - before;
        let before = allocs();
        for s in &sets[10..] {
            std::hint::black_box(f.step(s, Some(&motion)).unwrap());
        }
        (warm, allocs() - before)
    });
    // The first steps grow the buffers: proof that this thread's count sees
    // the filter's work.
    assert!(warm > 0, "no allocation counted while the buffers grew");
    assert_eq!(
        steady, 0,
        "allocations in steady filter steps (warm-up made {warm})"
    );
}

#[test]
fn contact_estimator_step_allocates_nothing_after_warm_up() {
    use velcontact_core::estimator::{ContactEstimator, Detection, EstimatorOptions, StepInput};
    let _turn = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let urdf = r#"<robot name="arm"><link name="base"/>
      <link name="a"><inertial><mass value="1"/><inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial>
        <collision><origin xyz="0 0 0.1"/><geometry><box size="0.05 0.05 0.2"/></geometry></collision></link>
      <link name="b"><inertial><mass value="1"/><inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial>
        <collision><origin xyz="0 0 0.1"/><geometry><cylinder radius="0.03" length="0.2"/></geometry></collision></link>
      <joint name="j1" type="revolute"><parent link="base"/><child link="a"/><axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
      <joint name="j2" type="revolute"><parent link="a"/><child link="b"/><origin xyz="0 0 0.2"/><axis xyz="0 1 0"/><limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
    </robot>"#;
    let model = Model::from_urdf_str(urdf, &LoadOptions::default()).unwrap();
    let opts = EstimatorOptions {
        detect: Detection::Effort,
        calibration_time: 0.01,
        ..Default::default()
    };
    let mut est = ContactEstimator::new(&model, None, opts).unwrap();
    let q = [0.3, 0.4];
    let qd = [0.5, -0.2];
    let mut tau = [0.0, 0.0];
    let mut run = |est: &mut ContactEstimator, k0: usize, n: usize| {
        for k in k0..k0 + n {
            // Calibration, then an external torque that opens a contact,
            // then release: every branch of the step.
            let ext = if (40..140).contains(&(k % 200)) {
                2.0
            } else {
                0.0
            };
            tau[1] = -ext;
            let input = StepInput::new(k as f64 * 1e-3, &q, &qd).with_tau(&tau);
            std::hint::black_box(est.step(&input).unwrap());
        }
    };
    run(&mut est, 0, 400);
    let before = allocs();
    run(&mut est, 400, 400);
    assert_eq!(
        allocs() - before,
        0,
        "allocations in ContactEstimator::step"
    );
}
