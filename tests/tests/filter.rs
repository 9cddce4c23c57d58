//! The particle filter on constructed motions with a known contact.

use approx::assert_relative_eq;
use nalgebra::{Isometry3, Point3, Vector3};
use velcontact_core::filter::{
    FilterOptions, MotionModel, ParticleFilter, WorldCandidates, systematic_resample,
};
use velcontact_core::geometry::{SamplingOptions, Surface};
use velcontact_core::localize::{LocalizerOptions, VelocityLocalizer};
use velcontact_core::model::CollisionShape;
use velcontact_core::spatial::{Twist, se3_exp};
use velcontact_tests::Rng;

/// A cylinder pivoting about a fixed world point on its side: each step a
/// random angular velocity about that point, the candidate curve of the
/// velocity constraint mapped to the world. A pure pivot cannot tell the
/// contact from the other points whose normal line passes through it (the
/// antipode, the rim above it); the first set is sign-tested (eq. 9) with
/// the link approaching along the contact normal, which removes them, as at
/// a real impact.
fn pivot_series(
    steps: usize,
    seed: u64,
) -> (Vector3<f64>, Vec<WorldCandidates>, Vec<Isometry3<f64>>) {
    let (x, sets, poses, _) = contact_series(steps, seed, 0.0);
    (x, sets, poses)
}

/// [`pivot_series`] with the contact point `c*` also sliding over the
/// obstacle at `slide` m/s along a tangent of the surface at `c*` (a link
/// sliding on a stationary surface: the contact is fixed on the link and
/// moves in the world). Returns the world contact of the first and of every
/// step.
#[allow(clippy::type_complexity)]
fn contact_series(
    steps: usize,
    seed: u64,
    slide: f64,
) -> (
    Vector3<f64>,
    Vec<WorldCandidates>,
    Vec<Isometry3<f64>>,
    Vec<Vector3<f64>>,
) {
    let loc = localizer(&CollisionShape::Cylinder {
        radius: 0.02,
        length: 0.15,
    });
    let c_star = Vector3::new(0.02 * 0.6, 0.02 * 0.8, 0.031); // on the side
    // A tangent of the side at c*: around the circumference and along the axis.
    let tangent = Vector3::new(-0.8, 0.6, 1.0).normalize();
    let mut rng = Rng(seed);
    let mut pose = Isometry3::new(Vector3::new(0.1, -0.2, 0.3), Vector3::new(0.3, 0.2, -0.1));
    let x_world = (pose * Point3::from(c_star)).coords;
    let (mut sets, mut poses, mut truth) = (Vec::new(), Vec::new(), Vec::new());
    let dt = 1e-3;
    let approach = Twist::new(Vector3::new(0.6, 0.8, 0.0) * 0.3, Vector3::zeros());
    for k in 0..steps {
        let w = Vector3::new(
            rng.uniform(-1.0, 1.0),
            rng.uniform(-1.0, 1.0),
            rng.uniform(-1.0, 1.0),
        ) * 2.0;
        // v + w x c* = slide * tangent, normal to n*: c_n(c*) = 0.
        let tw = Twist::new(-w.cross(&c_star) + tangent * slide, w);
        let c = loc
            .candidates(&tw, if k == 0 { Some(&approach) } else { None }, None)
            .unwrap();
        sets.push(world_set(&c, &pose));
        poses.push(pose);
        truth.push((pose * Point3::from(c_star)).coords);
        pose *= se3_exp(&(tw * dt));
    }
    (x_world, sets, poses, truth)
}

/// The default localizer over `shape` sampled every 2 mm.
fn localizer(shape: &CollisionShape) -> VelocityLocalizer {
    let s = Surface::from_shape(
        shape,
        &Isometry3::identity(),
        &SamplingOptions {
            spacing: Some(0.002),
            ..Default::default()
        },
    )
    .unwrap();
    VelocityLocalizer::new(s, LocalizerOptions::default()).unwrap()
}

/// A step's exact candidate curve mapped to the world by the link pose.
fn world_set(c: &velcontact_core::localize::Candidates, pose: &Isometry3<f64>) -> WorldCandidates {
    WorldCandidates {
        points: c
            .zero_set
            .points
            .iter()
            .map(|p| (pose * Point3::from(*p)).coords)
            .collect(),
        segments: c.zero_set.segments.clone(),
    }
}

/// The options of the moving-contact scenes: 2000 particles, a 2 mm
/// measurement and 0.3 mm steps for both hypotheses.
fn scene_options(model: MotionModel, seed: u64) -> FilterOptions {
    FilterOptions {
        num_particles: 2000,
        measurement_std: 0.002,
        motion_std: 0.0003,
        moving_std: Some(0.0003),
        motion_model: model,
        seed,
        ..Default::default()
    }
}

fn run(sets: &[WorldCandidates], poses: &[Isometry3<f64>], opts: FilterOptions) -> ParticleFilter {
    let mut f = ParticleFilter::new(opts).unwrap();
    f.reset(&sets[0]).unwrap();
    for k in 1..sets.len() {
        let motion = poses[k] * poses[k - 1].inverse();
        f.step(&sets[k], Some(&motion)).unwrap();
    }
    f
}

#[test]
fn converges_on_a_stationary_pivot() {
    let (x, sets, poses) = pivot_series(30, 1);
    let opts = scene_options(MotionModel::Stationary, 0);
    let f = run(&sets, &poses, opts);
    // A pivot keeps every point whose normal line passes through the
    // contact: here the rim points above and below it, whose cones hold the
    // approach normal, so eq. 9 cannot remove them. They remain as minor
    // modes; the heaviest is the contact.
    let modes = f.modes(0.005, 0.01);
    assert!(
        (modes[0].0 - x).norm() < 1e-3,
        "heaviest mode {:?} vs {x:?}",
        modes[0]
    );
    assert!(modes[0].1 > 0.7, "{modes:?}");
    let axis_offsets: Vec<f64> = modes[1..].iter().map(|m| (m.0 - x).norm()).collect();
    for d in axis_offsets {
        assert!(
            (d - 0.044).abs() < 2e-3 || (d - 0.106).abs() < 2e-3,
            "a minor mode off the rim points: {d}"
        );
    }
}

#[test]
fn a_sliding_contact_needs_the_moving_model() {
    // The link slides at 0.3 m/s over the obstacle: the contact point is
    // fixed on the link and travels 9 mm in the world over 30 steps.
    let (_, sets, poses, truth) = contact_series(31, 1, 0.3);
    let last = *truth.last().unwrap();
    assert!((last - truth[0]).norm() > 8e-3);
    // Twenty seeds: in a few runs the stationary model's cloud, redrawn
    // from the curve by the recovery draws, keeps up. Measured over 40
    // seeds (error of the heaviest mode at the end: first quartile,
    // median, third quartile, worst): stationary 40.0, 40.0, 40.1, 40.2 mm
    // (1 of 40 within 1 cm); moving 0.15, 0.43, 0.63, 1.21 mm; mixture
    // 0.48, 0.76, 1.08, 1.92 mm.
    let errs = |model: MotionModel| -> (Vec<f64>, f64) {
        let mut moving_weight = 0.0;
        let mut e: Vec<f64> = (0..20)
            .map(|seed| {
                let f = run(&sets, &poses, scene_options(model, seed));
                moving_weight += f.estimate().unwrap().moving_fraction / 20.0;
                (f.modes(0.005, 0.01)[0].0 - last).norm()
            })
            .collect();
        e.sort_by(f64::total_cmp);
        (e, moving_weight)
    };
    let (stationary, _) = errs(MotionModel::Stationary);
    let (moving, _) = errs(MotionModel::Moving);
    let (mixture, moving_weight) = errs(MotionModel::Mixture { switch_prob: 0.05 });
    assert!(
        stationary[10] > 0.03,
        "the stationary model follows a sliding contact: {stationary:?}"
    );
    assert!(moving[10] < 1e-3, "moving model, median: {moving:?}");
    assert!(moving[19] < 3e-3, "moving model, worst: {moving:?}");
    // The mixture copes, a little behind the pure model: particles that
    // switch to the stationary hypothesis lag until they die out.
    assert!(mixture[10] < 2e-3, "mixture, median: {mixture:?}");
    assert!(mixture[19] < 4e-3, "mixture, worst: {mixture:?}");
    assert!(
        moving_weight > 0.5,
        "weight on the moving hypothesis {moving_weight}"
    );
    // A stationary pivot is the other way round: the mixture stays with
    // it (the pivot test above covers the stationary model).
    let (x, sets, poses) = pivot_series(30, 1);
    let opts = scene_options(MotionModel::Mixture { switch_prob: 0.05 }, 0);
    let mixture = run(&sets, &poses, opts);
    assert!((mixture.modes(0.005, 0.01)[0].0 - x).norm() < 1e-3);
}

#[test]
fn same_seed_same_particles_on_one_or_two_threads() {
    let (_, sets, poses) = pivot_series(15, 2);
    // The mixture draws hypothesis switches particle by particle; the
    // stationary model draws eight particles' steps at a time. A count that
    // is not a multiple of any chunk leaves short last chunks.
    for (model, n) in [
        (MotionModel::Mixture { switch_prob: 0.05 }, 1000),
        (MotionModel::Stationary, 2053),
    ] {
        let opts = FilterOptions {
            num_particles: n,
            motion_model: model,
            seed: 9,
            ..Default::default()
        };
        let one = rayon::ThreadPoolBuilder::new()
            .num_threads(1)
            .build()
            .unwrap()
            .install(|| run(&sets, &poses, opts));
        let two = rayon::ThreadPoolBuilder::new()
            .num_threads(2)
            .build()
            .unwrap()
            .install(|| run(&sets, &poses, opts));
        assert_eq!(one.particles(), two.particles(), "{model:?}");
        assert_eq!(one.weights(), two.weights(), "{model:?}");
        assert_eq!(one.moving(), two.moving(), "{model:?}");
        assert_eq!(one.estimate(), two.estimate(), "{model:?}");
        // From this thread, outside any pool: each step moves onto the
        // global pool, with the same bits.
        let outside = run(&sets, &poses, opts);
        assert_eq!(one.particles(), outside.particles(), "{model:?}");
        assert_eq!(one.estimate(), outside.estimate(), "{model:?}");
        let other = run(&sets, &poses, FilterOptions { seed: 10, ..opts });
        assert_ne!(one.particles(), other.particles(), "{model:?}");
    }
}

#[test]
fn systematic_resampling_is_unbiased() {
    let w = [0.5, 0.25, 0.125, 0.0625, 0.0625 - 1e-3, 1e-3];
    let n = w.len();
    let trials = 20_000;
    let mut counts = vec![0usize; n];
    let mut rng = Rng(4);
    for _ in 0..trials {
        systematic_resample(&w, rng.uniform(0.0, 1.0), |_, j| counts[j] += 1);
    }
    for j in 0..n {
        let expected = w[j] * n as f64 * trials as f64;
        // Systematic resampling copies floor or ceil of n w_j: its spread per
        // trial is at most 1/2, so the mean over the trials is tight.
        let sd = (0.25 * trials as f64).sqrt();
        assert!(
            (counts[j] as f64 - expected).abs() < 5.0 * sd,
            "particle {j}: {} vs {expected}",
            counts[j]
        );
    }
    // Each trial copies particle j floor or ceil of n w_j times.
    let mut one = vec![0usize; n];
    systematic_resample(&w, 0.37, |_, j| one[j] += 1);
    for j in 0..n {
        let m = w[j] * n as f64;
        assert!(
            one[j] as f64 >= m.floor() && one[j] as f64 <= m.ceil(),
            "{j}: {} vs {m}",
            one[j]
        );
    }
}

/// Particles of `n` placed in turn on the origin and on `(0, off, 0)`, then
/// one step of `motion_std` against the segment from `(-half, 0, 0)` to
/// `(half, 0, 0)`, measured at 1 cm: the particles on it keep their weight,
/// those off it lose some. No resampling, and no recovery draws, so the
/// particles are the ones placed.
fn weighed_on_a_segment(n: usize, motion_std: f64, half: f64, off: f64) -> ParticleFilter {
    let set = WorldCandidates {
        points: vec![Vector3::new(-half, 0.0, 0.0), Vector3::new(half, 0.0, 0.0)],
        segments: vec![[0, 1]],
    };
    let opts = FilterOptions {
        num_particles: n,
        motion_std,
        measurement_std: 0.01,
        resample_threshold: 0.0,
        alpha_fast: 0.0,
        ..Default::default()
    };
    let mut f = ParticleFilter::new(opts).unwrap();
    f.reset(&WorldCandidates {
        points: vec![Vector3::zeros(), Vector3::new(0.0, off, 0.0)],
        segments: vec![],
    })
    .unwrap();
    f.step(&set, None).unwrap();
    f
}

#[test]
fn distance_is_to_segments_not_only_points() {
    // Two far-apart points joined by one segment: a particle at the segment's
    // middle is at distance zero.
    let f = weighed_on_a_segment(200, 1e-9, 1.0, 0.05);
    // Particles on the segment keep their weight; those 5 cm off lose it.
    let w_on: f64 = f
        .particles()
        .iter()
        .zip(f.weights())
        .filter(|(p, _)| p.y.abs() < 1e-6)
        .map(|(_, w)| w)
        .sum();
    // 5 cm at sigma 1 cm is beyond the 4-sigma cap: relative weight exp(-8).
    assert_relative_eq!(w_on, 1.0 / (1.0 + (-8f64).exp()), epsilon = 1e-9);
}

#[test]
fn a_step_without_candidates_moves_the_particles_and_keeps_their_weights() {
    // Weights made unequal by a measurement, then a step with no
    // candidates: motion only, the same weights on the same particles.
    let mut f = weighed_on_a_segment(1500, 1e-4, 0.05, 0.02);
    let (before, w) = (f.particles().to_vec(), f.weights().to_vec());
    let spread = w.iter().fold(0.0f64, |m, &x| m.max(x)) / w.iter().fold(1.0f64, |m, &x| m.min(x));
    assert!(
        spread > 2.0,
        "the measurement made the weights unequal: {spread}"
    );
    let e = f.step(&WorldCandidates::default(), None).unwrap();
    assert_eq!(e.likelihood, 1.0);
    for (k, (&a, &b)) in w.iter().zip(f.weights()).enumerate() {
        assert_relative_eq!(a, b, max_relative = 1e-12);
        let moved = (f.particles()[k] - before[k]).norm();
        assert!(moved > 0.0 && moved < 1e-3, "particle {k} moved {moved}");
    }
}

#[test]
fn bad_options_and_input() {
    assert!(
        ParticleFilter::new(FilterOptions {
            num_particles: 0,
            ..Default::default()
        })
        .is_err()
    );
    assert!(
        ParticleFilter::new(FilterOptions {
            motion_std: -1.0,
            ..Default::default()
        })
        .is_err()
    );
    let mut f = ParticleFilter::new(FilterOptions::default()).unwrap();
    assert!(
        f.step(&WorldCandidates::default(), None).is_err(),
        "step before reset"
    );
    assert!(f.reset(&WorldCandidates::default()).is_err());
    let bad = WorldCandidates {
        points: vec![Vector3::new(f64::NAN, 0.0, 0.0)],
        segments: vec![],
    };
    assert!(f.reset(&bad).is_err());
}

/// A ball of radius 3 cm rolling without slipping on the plane `z = 0`,
/// its rolling direction turning: the contact has zero velocity (so it is
/// on every step's candidate curve) but moves over the ball and over the
/// plane, at `speed` m/s. Returns the sets, poses and world contacts.
#[allow(clippy::type_complexity)]
fn rolling_series(
    steps: usize,
    speed: f64,
    turn: f64,
) -> (Vec<WorldCandidates>, Vec<Isometry3<f64>>, Vec<Vector3<f64>>) {
    let r = 0.03;
    let loc = localizer(&CollisionShape::Sphere { radius: r });
    let mut pose = Isometry3::new(Vector3::new(0.2, 0.1, r), Vector3::new(0.4, -0.3, 0.2));
    let (mut sets, mut poses, mut truth) = (Vec::new(), Vec::new(), Vec::new());
    let dt = 1e-3;
    // Falling onto the plane at first contact (eq. 9).
    let approach = Twist::new(
        pose.rotation.inverse() * Vector3::new(0.0, 0.0, -0.3),
        Vector3::zeros(),
    );
    for k in 0..steps {
        let heading = 0.3 + turn * k as f64 * dt;
        // World angular velocity about a horizontal axis (and a little spin
        // about the normal), the centre moving at w x (0, 0, r).
        let w_world = Vector3::new(heading.cos(), heading.sin(), 0.0) * (speed / r)
            + Vector3::new(0.0, 0.0, 2.0);
        let v_world = w_world.cross(&Vector3::new(0.0, 0.0, r));
        let tw = Twist::new(
            pose.rotation.inverse() * v_world,
            pose.rotation.inverse() * w_world,
        );
        let c = loc.candidates(&tw, Some(&approach), None).unwrap();
        sets.push(world_set(&c, &pose));
        poses.push(pose);
        truth.push(Vector3::new(pose.translation.x, pose.translation.y, 0.0));
        pose = Isometry3::from_parts(
            (pose.translation.vector + v_world * dt).into(),
            nalgebra::UnitQuaternion::from_scaled_axis(w_world * dt) * pose.rotation,
        );
    }
    (sets, poses, truth)
}

#[test]
fn a_rolling_ball_is_tracked_within_the_measurement_noise_at_low_speed() {
    // A rolling contact is still (it is on every candidate curve) but moves
    // over both surfaces; what pins it down is the turning, which rotates
    // the candidate circle about the vertical through the contact. Neither
    // the stationary nor the carried model predicts the motion, so at a
    // walking pace (5 cm/s, 3 mm over the run) both stay within about the
    // measurement noise (2 mm), and the error grows with the speed.
    // (Measured over 40 seeds, error of the heaviest mode, median and
    // worst: 5 cm/s 1.6 and 2.3 mm stationary, 1.7 and 2.4 mm carried;
    // 10 cm/s 3.3 and 4.5 mm, 3.4 and 4.5 mm.)
    let (sets, poses, truth) = rolling_series(61, 0.05, 30.0);
    let last = *truth.last().unwrap();
    assert!((last - truth[0]).norm() > 2.5e-3);
    for model in [MotionModel::Stationary, MotionModel::Moving] {
        let mut errs: Vec<f64> = (0..8)
            .map(|seed| {
                let f = run(&sets, &poses, scene_options(model, seed));
                (f.modes(0.005, 0.01)[0].0 - last).norm()
            })
            .collect();
        errs.sort_by(f64::total_cmp);
        assert!(errs[4] < 2.5e-3, "{model:?}: median {errs:?}");
        assert!(errs[7] < 3.5e-3, "{model:?}: worst {errs:?}");
    }
    // Without the turning the candidate circles only translate, and every
    // point of the lower half-circle stays as consistent as the contact.
    let (sets, poses, _) = rolling_series(61, 0.05, 0.0);
    let opts = scene_options(MotionModel::Stationary, 0);
    let f = run(&sets, &poses, opts);
    let spread = f
        .estimate()
        .unwrap()
        .covariance
        .symmetric_eigenvalues()
        .max()
        .sqrt();
    assert!(
        spread > 5e-3,
        "a straight roll pinned the contact: {spread}"
    );
}

#[test]
fn particles_projected_onto_the_surface_stay_on_it_and_converge() {
    use velcontact_core::geometry::SurfaceProjector;
    let (x, sets, poses) = pivot_series(30, 1);
    let shape = CollisionShape::Cylinder {
        radius: 0.02,
        length: 0.15,
    };
    let s =
        Surface::from_shape(&shape, &Isometry3::identity(), &SamplingOptions::default()).unwrap();
    let pj = SurfaceProjector::new(&s).unwrap();
    let opts = scene_options(MotionModel::Stationary, 0);
    let mut f = ParticleFilter::new(opts).unwrap();
    f.reset(&sets[0]).unwrap();
    let mut moved = 0;
    for k in 1..sets.len() {
        f.step(&sets[k], Some(&(poses[k] * poses[k - 1].inverse())))
            .unwrap();
        let pose = poses[k];
        let before = f.particles().to_vec();
        f.project_particles(|p| {
            let local = pose.inverse_transform_point(&Point3::from(*p));
            pj.closest_point_on_face(&local.coords)
                .map_or(*p, |q| (pose * Point3::from(q)).coords)
        });
        moved += before
            .iter()
            .zip(f.particles())
            .filter(|(a, b)| a != b)
            .count();
        // Every particle is on the side (|r| = R) or was left off it, near
        // an edge.
        for p in f.particles() {
            let l = pose.inverse_transform_point(&Point3::from(*p));
            let on_side = (l.x.hypot(l.y) - 0.02).abs() < 1e-12 && l.z.abs() <= 0.075;
            let on_cap = (l.z.abs() - 0.075).abs() < 1e-12 && l.x.hypot(l.y) <= 0.02;
            let near_rim = (l.x.hypot(l.y) - 0.02) > -1e-12 && l.z.abs() - 0.075 > -1e-12;
            assert!(on_side || on_cap || near_rim, "{l:?}");
        }
    }
    assert!(moved > 1000, "{moved}");
    let modes = f.modes(0.005, 0.01);
    assert!((modes[0].0 - x).norm() < 1e-3, "{modes:?} vs {x:?}");
}

/// The set's earlier name still names it.
#[test]
#[allow(deprecated)]
fn the_earlier_name_of_the_world_candidates_still_works() {
    let set: velcontact_core::filter::CandidateSet = WorldCandidates {
        points: vec![Vector3::zeros()],
        segments: Vec::new(),
    };
    let mut f = ParticleFilter::new(FilterOptions::default()).unwrap();
    assert!(f.reset(&set).is_ok());
}
