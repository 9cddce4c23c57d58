//! Velocity-based localization against closed forms and constructed motions.

use approx::assert_relative_eq;
use nalgebra::{Isometry3, Vector2, Vector3, Vector6};
use velcontact_core::Error;
use velcontact_core::geometry::{
    Restriction, SampleKind, SamplingMode, SamplingOptions, Surface, TriMesh,
};
use velcontact_core::localize::planar::{outline_contacts, rectangle_contact};
use velcontact_core::localize::{
    ContactTracker, LocalizerOptions, MotionStatus, TrackFlag, TrackerOptions, VelocityLocalizer,
};
use velcontact_core::model::{CollisionShape, LoadOptions, Model};
use velcontact_core::spatial::{Twist, Twist2};
use velcontact_tests::{Rng, fixture};

fn opts(spacing: f64) -> SamplingOptions {
    SamplingOptions {
        spacing: Some(spacing),
        ..Default::default()
    }
}

fn localizer(s: Surface) -> VelocityLocalizer {
    VelocityLocalizer::new(s, LocalizerOptions::default()).unwrap()
}

/// Distance from `p` to the zero set's segments (or isolated points).
fn dist_to_zero_set(zs: &velcontact_core::localize::ZeroSet, p: &Vector3<f64>) -> f64 {
    let mut best = zs
        .points
        .iter()
        .map(|q| (q - p).norm())
        .fold(f64::INFINITY, f64::min);
    for s in &zs.segments {
        let (a, b) = (zs.points[s[0] as usize], zs.points[s[1] as usize]);
        let d = b - a;
        let t = if d.norm_squared() > 0.0 {
            ((p - a).dot(&d) / d.norm_squared()).clamp(0.0, 1.0)
        } else {
            0.0
        };
        best = best.min((a + d * t - p).norm());
    }
    best
}

#[test]
fn rectangle_closed_form_eq_10_to_12_with_the_sign_erratum() {
    // Link of length 0.15 m and width 0.01 m; contact at |l| = 0.1.
    let (len, d, l) = (0.15, 0.01, 0.1);
    let wz = 1.7;
    let tw = Twist2::new(0.3, -l * wz, wz); // v_y + |l| w_z = 0 (eq. 11)
    let both = rectangle_contact(&tw, d, len, None);
    assert_eq!(both.len(), 2);
    for p in &both {
        assert_relative_eq!(p.x, l, epsilon = 1e-15);
    }
    // Before contact the +y face moved into the object: c_n = v_y + |l| w_z > 0 there.
    let before = Twist2::new(0.0, 0.2, 0.0);
    let one = rectangle_contact(&tw, d, len, Some(&before));
    assert_eq!(one, vec![Vector2::new(l, d / 2.0)]);
    // The printed l = +- v_y / w_z would be -0.1 here: outside the link.
    assert!(rectangle_contact(&Twist2::new(0.0, l * wz, wz), d, len, None).is_empty());

    // The general outline solution and the exact zero set agree.
    let outline = [
        Vector2::new(0.0, -d / 2.0),
        Vector2::new(len, -d / 2.0),
        Vector2::new(len, d / 2.0),
        Vector2::new(0.0, d / 2.0),
    ];
    let g = outline_contacts(&outline, &tw, Some(&before));
    assert_eq!(g.len(), 1);
    assert_relative_eq!(g[0], Vector2::new(l, d / 2.0), epsilon = 1e-12);
    let loc = localizer(Surface::rectangle(len, d, Some(0.002)).unwrap());
    let c = loc
        .candidates(&tw.to_spatial(), Some(&before.to_spatial()), None)
        .unwrap();
    assert_eq!(c.status, MotionStatus::Ok);
    assert_eq!(c.clusters.len(), 1, "{:?}", c.clusters);
    assert_relative_eq!(
        c.clusters[0].point,
        Vector3::new(l, d / 2.0, 0.0),
        epsilon = 1e-12
    );
    // Without the sign test both faces remain; the other clusters are
    // corners whose normal cone holds a tangent normal (edge contacts).
    let c = loc.candidates(&tw.to_spatial(), None, None).unwrap();
    let faces: Vec<_> = c
        .clusters
        .iter()
        .filter(|k| k.point.x > 1e-9 && k.point.x < len - 1e-9)
        .collect();
    assert_eq!(faces.len(), 2, "{:?}", c.clusters);
    for k in &faces {
        assert_relative_eq!(k.point.x, l, epsilon = 1e-12);
    }
    for k in c
        .clusters
        .iter()
        .filter(|k| k.point.x <= 1e-9 || k.point.x >= len - 1e-9)
    {
        assert_relative_eq!(k.point.y.abs(), d / 2.0, epsilon = 1e-15);
        assert!(tw.to_spatial().normal_velocity(&k.point, &k.normal).abs() < 1e-12);
    }
}

#[test]
fn algorithm_1_error_shrinks_with_sample_spacing() {
    let (len, d, l) = (0.15, 0.01, 0.0737);
    let tw = Twist2::new(0.1, -l * 2.0, 2.0).to_spatial();
    let mut errs = Vec::new();
    for h in [0.004, 0.001, 0.00025] {
        let s = Surface::rectangle(len, d, Some(h)).unwrap();
        let loc = VelocityLocalizer::new(
            s,
            LocalizerOptions {
                exact: false,
                ..Default::default()
            },
        )
        .unwrap();
        let c = loc
            .candidates(&tw, Some(&Twist2::new(0.0, 1.0, 0.0).to_spatial()), None)
            .unwrap();
        assert!(!c.indices.is_empty(), "spacing {h}: no candidate");
        let best = c
            .clusters
            .iter()
            .map(|k| (k.point - Vector3::new(l, d / 2.0, 0.0)).norm())
            .fold(f64::INFINITY, f64::min);
        errs.push(best);
    }
    assert!(
        errs[1] < errs[0] * 0.6 && errs[2] < errs[1] * 0.6,
        "{errs:?}"
    );
    assert!(errs[2] < 2.5e-4, "{errs:?}");
}

/// Random twists constructed so that a chosen surface point has zero normal
/// velocity: that point must be a candidate and lie on the exact zero set.
#[test]
fn constructed_motions_put_the_chosen_point_in_the_set() {
    let mut rng = Rng(21);
    let pose = Isometry3::new(
        Vector3::new(0.02, -0.01, 0.05),
        Vector3::new(0.3, -0.2, 0.1),
    );
    let shapes = [
        CollisionShape::Box {
            size: Vector3::new(0.08, 0.05, 0.03),
        },
        CollisionShape::Sphere { radius: 0.04 },
        CollisionShape::Cylinder {
            radius: 0.03,
            length: 0.1,
        },
        CollisionShape::Capsule {
            radius: 0.02,
            length: 0.08,
        },
    ];
    let mut surfaces: Vec<Surface> = shapes
        .iter()
        .map(|s| Surface::from_shape(s, &pose, &opts(0.004)).unwrap())
        .collect();
    surfaces.push(Surface::from_mesh(&octahedron(0.05), &opts(0.004)).unwrap());
    for (si, s) in surfaces.into_iter().enumerate() {
        let loc = localizer(s.clone());
        for _ in 0..40 {
            let i = (rng.uniform(0.0, 1.0) * s.num_faces() as f64) as usize;
            let a = s.row(i);
            let v = Vector6::from_vec(rng.vec(6, -1.0, 1.0));
            let v = v - a * (a.dot(&v) / a.norm_squared());
            let tw = Twist::from_vector(&v);
            assert!(a.dot(&v).abs() < 1e-12);
            let c = loc.candidates(&tw, None, None).unwrap();
            assert!(c.indices.contains(&(i as u32)), "sample {i} missing");
            let d = dist_to_zero_set(&c.zero_set, &s.points()[i]);
            // Flat faces: exactly on a segment; curved ones: within the curve's discretization.
            assert!(
                d < 0.5 * s.spacing(),
                "surface {si}: distance {d} to the zero set from {:?} (normal {:?})",
                s.points()[i],
                s.normals()[i]
            );
            // Every zero-set point has zero normal velocity (closed forms).
            for (p, n) in c.zero_set.points.iter().zip(&c.zero_set.normals) {
                assert!(
                    tw.normal_velocity(p, n).abs() < 1e-9 * (1.0 + v.norm()),
                    "c_n = {}",
                    tw.normal_velocity(p, n)
                );
            }
        }
    }
}

fn octahedron(r: f64) -> TriMesh {
    let v = vec![
        Vector3::new(r, 0.0, 0.0),
        Vector3::new(-r, 0.0, 0.0),
        Vector3::new(0.0, r, 0.0),
        Vector3::new(0.0, -r, 0.0),
        Vector3::new(0.0, 0.0, r),
        Vector3::new(0.0, 0.0, -r),
    ];
    let t = vec![
        [0, 2, 4],
        [2, 1, 4],
        [1, 3, 4],
        [3, 0, 4],
        [2, 0, 5],
        [1, 2, 5],
        [3, 1, 5],
        [0, 3, 5],
    ];
    TriMesh::new(v, t).unwrap()
}

#[test]
fn zero_sets_match_closed_forms() {
    // Sphere about o: the great circle n . (v + w x o) = 0.
    let o = Vector3::new(0.1, 0.0, -0.05);
    let s = Surface::from_shape(
        &CollisionShape::Sphere { radius: 0.03 },
        &Isometry3::translation(o.x, o.y, o.z),
        &opts(0.003),
    )
    .unwrap();
    let tw = Twist::new(Vector3::new(0.2, -0.1, 0.3), Vector3::new(1.0, 0.5, -2.0));
    let c = localizer(s).candidates(&tw, None, None).unwrap();
    let u = tw.point_velocity(&o);
    assert!(c.zero_set.points.len() > 40);
    for (p, n) in c.zero_set.points.iter().zip(&c.zero_set.normals) {
        assert_relative_eq!((p - o).norm(), 0.03, epsilon = 1e-12);
        assert_relative_eq!(n.dot(&u), 0.0, epsilon = 1e-12);
    }
    assert_eq!(c.clusters.len(), 1);
    // Its length is the circle's circumference (to the polyline's chord error).
    assert_relative_eq!(
        c.zero_set.length(),
        2.0 * std::f64::consts::PI * 0.03,
        max_relative = 2e-3
    );

    // Box: every segment end has c_n = 0 on its face, and lies on the box.
    let s = Surface::from_shape(
        &CollisionShape::Box {
            size: Vector3::new(0.1, 0.04, 0.02),
        },
        &Isometry3::identity(),
        &opts(0.002),
    )
    .unwrap();
    let c = localizer(s).candidates(&tw, None, None).unwrap();
    for (p, n) in c.zero_set.points.iter().zip(&c.zero_set.normals) {
        assert!(tw.normal_velocity(p, n).abs() < 1e-12);
        let inside =
            p.x.abs() <= 0.05 + 1e-12 && p.y.abs() <= 0.02 + 1e-12 && p.z.abs() <= 0.01 + 1e-12;
        assert!(inside);
    }
}

fn box_surface(spacing: f64) -> Surface {
    Surface::from_shape(
        &CollisionShape::Box {
            size: Vector3::new(0.2, 0.03, 0.02),
        },
        &Isometry3::identity(),
        &opts(spacing),
    )
    .unwrap()
}

/// A twist whose zero set on the box runs along its long edges: a turn
/// about the long axis `x` through a point off the box, plus a slide.
fn edge_twist() -> Twist {
    Twist::new(Vector3::new(0.02, 0.3, -0.2), Vector3::new(4.0, 0.3, 0.2))
}

#[test]
fn edge_zero_sets_are_exact_and_do_not_depend_on_the_sampling() {
    let tw = edge_twist();
    let (fine, coarse) = (
        localizer(box_surface(0.001))
            .candidates(&tw, None, None)
            .unwrap(),
        localizer(box_surface(0.004))
            .candidates(&tw, None, None)
            .unwrap(),
    );
    // The edges are straight: the pieces are the same whatever the sample
    // spacing, and every point has c_n = 0 at its cone normal.
    assert_eq!(fine.zero_set.points.len(), coarse.zero_set.points.len());
    assert_relative_eq!(
        fine.zero_set.length(),
        coarse.zero_set.length(),
        max_relative = 1e-12
    );
    let on_edges = fine
        .zero_set
        .points
        .iter()
        .filter(|p| {
            let at = |x: f64, h: f64| (x.abs() - h).abs() < 1e-12;
            [at(p.y, 0.015), at(p.z, 0.01), at(p.x, 0.1)]
                .iter()
                .filter(|&&b| b)
                .count()
                >= 2
        })
        .count();
    assert!(on_edges >= 4, "{on_edges} zero-set points on edges");
    assert!(
        fine.zero_set.points.len() < 120,
        "{} points",
        fine.zero_set.points.len()
    );
    for (p, n) in fine.zero_set.points.iter().zip(&fine.zero_set.normals) {
        assert!(tw.normal_velocity(p, n).abs() < 1e-12);
    }
    // Each cluster's point is the point of its polyline nearest to the
    // length-weighted centroid: with one cluster, nearest over all segments.
    for c in [&fine, &coarse] {
        let zs = &c.zero_set;
        assert_eq!(c.clusters.len(), 1);
        let (mut sum, mut len) = (Vector3::zeros(), 0.0);
        for s in &zs.segments {
            let (a, b) = (zs.points[s[0] as usize], zs.points[s[1] as usize]);
            sum += (a + b) * 0.5 * (b - a).norm();
            len += (b - a).norm();
        }
        let mean = sum / len;
        let rep = c.clusters[0].point;
        assert!(dist_to_zero_set(zs, &rep) < 1e-12);
        assert!((rep - mean).norm() <= dist_to_zero_set(zs, &mean) + 1e-12);
        assert!(c.clusters[0].normal.norm() > 1.0 - 1e-12);
    }
    assert!((fine.clusters[0].point - coarse.clusters[0].point).norm() < 1e-9);
}

#[test]
fn the_sign_test_cuts_the_zero_set_where_it_changes() {
    // Eq. 9 keeps the part of the zero set that approached before contact;
    // the kept part must end where `c_n(t0-) = margin`, not at a sample.
    let tw = edge_twist();
    let tb = Twist::new(Vector3::new(0.0, -0.1, 0.3), Vector3::new(0.5, 2.0, -1.0));
    let loc = localizer(box_surface(0.003));
    let all = loc.candidates(&tw, None, None).unwrap();
    let kept = loc.candidates(&tw, Some(&tb), None).unwrap();
    let margin = loc.approach_threshold(&tb);
    let g = |p: &Vector3<f64>, n: &Vector3<f64>| tb.normal_velocity(p, n) - margin;
    // The expected length: each segment's part with g > 0, its normal
    // interpolated between its ends as the zero set represents it.
    let zs = &all.zero_set;
    let mut expected = 0.0;
    for s in &zs.segments {
        let (a, b) = (s[0] as usize, s[1] as usize);
        let m = 4000;
        let inside = (0..m)
            .filter(|&k| {
                let u = (k as f64 + 0.5) / m as f64;
                let p = zs.points[a] * (1.0 - u) + zs.points[b] * u;
                let n = (zs.normals[a] * (1.0 - u) + zs.normals[b] * u).normalize();
                g(&p, &n) > 0.0
            })
            .count();
        expected += (zs.points[b] - zs.points[a]).norm() * inside as f64 / m as f64;
    }
    let got = kept.zero_set.length();
    assert!(
        expected > 0.0 && expected < 0.95 * zs.length(),
        "the test must cut"
    );
    assert_relative_eq!(got, expected, max_relative = 2e-3);
    // Kept points pass, but for the cuts, on the test's zero up to its
    // linear interpolation along a segment (exact on faces; on an edge the
    // normal turns along it): 1e-3 against point speeds of 0.3 m/s.
    for (p, n) in kept.zero_set.points.iter().zip(&kept.zero_set.normals) {
        assert!(g(p, n) > -1e-3, "a kept point fails the test: {}", g(p, n));
    }
}

#[test]
fn hierarchy_gives_the_same_set_as_a_full_scan() {
    let mut rng = Rng(8);
    // A smooth capsule (face samples only), and a thin bar and a mesh,
    // whose edge and corner samples have block bounds of their own.
    let shapes = [
        (
            CollisionShape::Capsule {
                radius: 0.03,
                length: 0.2,
            },
            0.002,
        ),
        (
            CollisionShape::Box {
                size: Vector3::new(0.2, 0.02, 0.02),
            },
            0.0029,
        ),
    ];
    let mut surfaces: Vec<Surface> = shapes
        .iter()
        .map(|(shape, spacing)| {
            Surface::from_shape(
                shape,
                &Isometry3::new(Vector3::new(0.0, 0.0, 0.1), Vector3::zeros()),
                &opts(*spacing),
            )
            .unwrap()
        })
        .collect();
    surfaces.push(Surface::from_mesh(&octahedron(0.05), &opts(0.003)).unwrap());
    for s in surfaces {
        let fast = VelocityLocalizer::new(
            s.clone(),
            LocalizerOptions {
                exact: false,
                ..Default::default()
            },
        )
        .unwrap();
        let slow = VelocityLocalizer::new(
            s,
            LocalizerOptions {
                exact: false,
                hierarchy: false,
                ..Default::default()
            },
        )
        .unwrap();
        for _ in 0..50 {
            let tw = rng.twist(1.0);
            let (a, b) = (
                fast.candidates(&tw, None, None).unwrap(),
                slow.candidates(&tw, None, None).unwrap(),
            );
            assert_eq!(a.indices, b.indices);
            let bits = |c: &velcontact_core::localize::Candidates| -> Vec<u64> {
                c.normal_velocity.iter().map(|x| x.to_bits()).collect()
            };
            assert_eq!(bits(&a), bits(&b));
            let eps = fast.threshold_for(&tw);
            assert_eq!(fast.count_within(&tw, eps), slow.count_within(&tw, eps));
        }
    }
}

#[test]
fn edge_contacts_are_found_through_the_normal_cone() {
    // A box edge sliding on a wall: the edge point's velocity u has
    // n1 . u > 0 and n2 . u < 0, so no face normal there is tangent, but a
    // normal of the edge's cone is.
    let s = Surface::from_shape(
        &CollisionShape::Box {
            size: Vector3::new(0.1, 0.04, 0.04),
        },
        &Isometry3::identity(),
        &opts(0.002),
    )
    .unwrap();
    let ce = Vector3::new(0.0, 0.02, 0.02); // on the edge along x between +y and +z faces
    let u = Vector3::new(0.0, 1.0, -1.0) * 0.1;
    let w = Vector3::new(0.0, 0.0, 0.8);
    let tw = Twist::new(u - w.cross(&ce), w);
    assert_relative_eq!(tw.point_velocity(&ce), u, epsilon = 1e-15);
    let c = localizer(s.clone()).candidates(&tw, None, None).unwrap();
    let edge_hits: Vec<_> = c
        .indices
        .iter()
        .filter(|&&i| {
            s.kinds()[i as usize] == SampleKind::Edge
                && (s.points()[i as usize] - ce).norm() < 0.004
        })
        .collect();
    assert!(!edge_hits.is_empty(), "the edge near {ce:?} is a candidate");
    assert!(
        dist_to_zero_set(&c.zero_set, &ce) < 1e-3,
        "the exact set runs along the edge"
    );
    // Faces next to the edge are not candidates there: a face-only method misses it.
    let face_hits = c
        .indices
        .iter()
        .filter(|&&i| {
            s.kinds()[i as usize] == SampleKind::Face
                && (s.points()[i as usize] - ce).norm() < 0.004
        })
        .count();
    assert_eq!(face_hits, 0);
}

#[test]
fn planar_box_link_works_from_the_urdf_without_a_region() {
    let model = Model::from_urdf_file(fixture("fivebar.urdf"), &LoadOptions::default()).unwrap();
    let link = model.link_id("distal_a").unwrap();
    let s = Surface::from_link(&model, link, &opts(0.001)).unwrap();
    assert!(
        s.stats().unobservable > 0,
        "top and bottom faces are unobservable"
    );
    let loc = localizer(s.clone());
    // Contact on the +y face at x = 0.11: v_y + x w_z = 0.
    let tw = Twist2::new(0.05, -0.11 * 1.3, 1.3).to_spatial();
    let before = Twist2::new(0.0, 0.3, 0.1).to_spatial();
    let c = loc.candidates(&tw, Some(&before), None).unwrap();
    assert!(!c.unobservable.is_empty());
    for &i in &c.indices {
        assert!(s.observable()[i as usize]);
    }
    assert_eq!(c.clusters.len(), 1, "{:?}", c.clusters);
    let p = c.clusters[0].point;
    assert_relative_eq!(p.x, 0.11, epsilon = 1e-9);
    assert_relative_eq!(p.y, 0.005, epsilon = 1e-12);
}

#[test]
fn degenerate_motions_and_bad_input() {
    let loc = localizer(Surface::rectangle(0.1, 0.01, None).unwrap());
    let c = loc.candidates(&Twist::zero(), None, None).unwrap();
    assert_eq!(c.status, MotionStatus::ZeroMotion);
    assert!(c.indices.is_empty() && c.clusters.is_empty());
    let c = loc
        .candidates(
            &Twist::new(Vector3::new(1.0, 0.0, 0.0), Vector3::zeros()),
            None,
            None,
        )
        .unwrap();
    assert_eq!(c.status, MotionStatus::TranslationOnly);
    let nan = Twist::new(Vector3::new(f64::NAN, 0.0, 0.0), Vector3::zeros());
    assert!(matches!(
        loc.candidates(&nan, None, None),
        Err(Error::NonFinite { .. })
    ));
    assert!(Surface::from_samples(&[], &[]).is_err());
    let e = Surface::from_samples(&[Vector3::zeros()], &[Vector3::zeros()])
        .unwrap_err()
        .to_string();
    assert!(e.contains("normals[0]"), "{e}");
    let model = Model::from_urdf_file(fixture("fivebar.urdf"), &LoadOptions::default()).unwrap();
    let e = Surface::from_link(
        &model,
        model.link_id("foot").unwrap(),
        &SamplingOptions::default(),
    )
    .unwrap_err()
    .to_string();
    assert!(
        e.contains("link 'foot'") && e.contains("no collision geometry"),
        "{e}"
    );
    let s = Surface::rectangle(0.1, 0.01, None).unwrap();
    let e = s
        .restrict(&Restriction::Box {
            min: Vector3::repeat(1.0),
            max: Vector3::repeat(2.0),
        })
        .unwrap_err()
        .to_string();
    assert!(e.contains("restriction"), "{e}");
    assert!(
        VelocityLocalizer::new(
            s,
            LocalizerOptions {
                eps: Some(-1.0),
                ..Default::default()
            }
        )
        .is_err()
    );
    let model =
        Model::from_urdf_file(fixture("mimic_gripper.urdf"), &LoadOptions::default()).unwrap();
    let e = Surface::from_link(
        &model,
        model.link_id("palm").unwrap(),
        &SamplingOptions::default(),
    )
    .unwrap_err();
    assert!(matches!(e, Error::MeshNotFound { .. }), "{e}");
}

#[test]
fn restriction_keeps_the_region_and_filters_the_zero_set() {
    let s = Surface::rectangle(0.15, 0.01, Some(0.001)).unwrap();
    let top = s
        .restrict(&Restriction::NormalCone {
            axis: Vector3::y(),
            half_angle: 0.1,
        })
        .unwrap();
    assert!(
        top.normals()
            .iter()
            .all(|n| n.y > 0.99 || top.kinds().iter().any(|k| *k != SampleKind::Face))
    );
    let tw = Twist2::new(0.0, -0.1, 1.0).to_spatial();
    let c = localizer(top).candidates(&tw, None, None).unwrap();
    assert_eq!(c.clusters.len(), 1);
    assert!(c.clusters[0].point.y > 0.0);
}

#[test]
fn gate_scales_with_the_twist_covariance() {
    let s = Surface::rectangle(0.15, 0.01, Some(0.0005)).unwrap();
    let loc = VelocityLocalizer::new(
        s,
        LocalizerOptions {
            exact: false,
            ..Default::default()
        },
    )
    .unwrap();
    let tw = Twist2::new(0.0, -0.1, 1.0).to_spatial();
    let small = nalgebra::Matrix6::identity() * 1e-8;
    let large = nalgebra::Matrix6::identity() * 1e-4;
    let a = loc.candidates(&tw, None, Some(&small)).unwrap();
    let b = loc.candidates(&tw, None, Some(&large)).unwrap();
    assert!(a.threshold.is_nan());
    assert!(
        !a.indices.is_empty() && b.indices.len() > 5 * a.indices.len(),
        "{} vs {}",
        a.indices.len(),
        b.indices.len()
    );
    // Under the gate, every accepted sample is within 3 sigma.
    for (&i, &cn) in a.indices.iter().zip(&a.normal_velocity) {
        let r = loc.surface().row(i as usize);
        assert!(cn.abs() <= 3.0 * (r.transpose() * small * r)[(0, 0)].sqrt() + 1e-15);
    }
}

#[test]
fn random_sampling_is_seeded_and_area_weighted() {
    let shape = CollisionShape::Cylinder {
        radius: 0.02,
        length: 0.1,
    };
    let o = SamplingOptions {
        count: Some(3000),
        mode: SamplingMode::Random,
        seed: 4,
        ..Default::default()
    };
    let a = Surface::from_shape(&shape, &Isometry3::identity(), &o).unwrap();
    let b = Surface::from_shape(&shape, &Isometry3::identity(), &o).unwrap();
    assert_eq!(a.points(), b.points());
    let area: f64 = a.weights()[..a.num_faces()].iter().sum();
    assert_relative_eq!(
        area,
        2.0 * std::f64::consts::PI * 0.02 * (0.1 + 0.02),
        max_relative = 0.05
    );
    // True normals on the side: radial, unit.
    for (p, n) in a.points().iter().zip(a.normals()).take(a.num_faces()) {
        assert_relative_eq!(n.norm(), 1.0, epsilon = 1e-12);
        if p.z.abs() < 0.049 {
            assert_relative_eq!(n.xy(), p.xy() / 0.02, epsilon = 1e-9);
        }
    }
}

#[test]
fn tracker_follows_a_sliding_contact_through_a_pause() {
    // With a zero noise floor exact twists give the exact zero set; with
    // the default floor (1e-4 m/s) the track is filtered, within 0.5 mm.
    for (floor, tol) in [(0.0, 1e-9), (TrackerOptions::default().noise_floor, 5e-4)] {
        sliding_contact_through_a_pause(floor, tol);
    }
}

#[test]
fn a_flickering_flag_does_not_end_the_contact() {
    // The sliding contact of the pause test, at 1 kHz (no times: the
    // tracker's 1 ms clock), its flag dropped for 1 and 3 samples (2 and
    // 4 ms between set samples: flicker, bridged) and for 30 (31 ms: the
    // contact ends, and is acquired again when the flag returns).
    let (len, d) = (0.15, 0.01);
    let loc = localizer(Surface::rectangle(len, d, Some(0.001)).unwrap());
    let mut tr = ContactTracker::new(loc, TrackerOptions::default());
    let (mut twists, mut flags, mut truth) = (Vec::new(), Vec::new(), Vec::new());
    let dropped = |k: usize| k == 60 || (120..123).contains(&k) || (150..180).contains(&k);
    for k in 0..220usize {
        if k < 20 {
            twists.push(Twist2::new(0.0, 0.2, 0.05).to_spatial());
            flags.push(false);
            truth.push(None);
        } else {
            let l = 0.05 + 0.06 * (k - 20) as f64 / 200.0;
            let wz = 1.0 + 0.5 * (k as f64 * 0.1).sin();
            twists.push(Twist2::new(0.02 * wz, -l * wz, wz).to_spatial());
            flags.push(!dropped(k));
            truth.push(Some(Vector3::new(l, d / 2.0, 0.0)));
        }
    }
    let steps = tr.track_series(&twists, &flags, None).unwrap();
    let acquired: Vec<usize> = (0..steps.len())
        .filter(|&k| steps[k].flag == TrackFlag::Acquired)
        .collect();
    assert!(
        acquired.iter().any(|&k| k < 60) && acquired.iter().all(|&k| !(60..180).contains(&k)),
        "a bridged drop started a new contact: acquired at {acquired:?}"
    );
    for k in 61..150 {
        assert!(
            !matches!(steps[k].flag, TrackFlag::Acquired | TrackFlag::Ambiguous),
            "step {k}: {:?} after a bridged drop",
            steps[k].flag
        );
    }
    // After the long drop the contact is a new one, met mid-slide with no
    // impact to rank its hypotheses: acquired, or honestly ambiguous.
    assert!(
        matches!(steps[180].flag, TrackFlag::Acquired | TrackFlag::Ambiguous),
        "the contact after the long drop went on: {:?}",
        steps[180].flag
    );
    for (k, (s, t)) in steps.iter().zip(&truth).enumerate() {
        if !flags[k] {
            assert!(
                s.estimate.is_none(),
                "step {k}: an estimate with the flag unset"
            );
            continue;
        }
        if k < 150 {
            let (e, p) = (s.estimate.expect("an estimate in contact"), t.unwrap());
            assert!(
                (e - p).norm() < 5e-4,
                "step {k}: {e:?} vs {p:?} ({:?})",
                s.flag
            );
        }
    }
}

fn sliding_contact_through_a_pause(noise_floor: f64, tol: f64) {
    let (len, d) = (0.15, 0.01);
    let loc = localizer(Surface::rectangle(len, d, Some(0.001)).unwrap());
    let options = TrackerOptions {
        noise_floor,
        ..TrackerOptions::default()
    };
    let mut tr = ContactTracker::new(loc, options);
    let mut twists = Vec::new();
    let mut flags = Vec::new();
    let mut truth = Vec::new();
    for k in 0..200 {
        if k < 20 {
            twists.push(Twist2::new(0.0, 0.2, 0.05).to_spatial()); // approaching, +y face
            flags.push(false);
            truth.push(None);
        } else {
            // Contact point slides from 0.05 to 0.11 m; a pause at steps 100-110.
            // The contact does not slide while the link pauses.
            let moving = (k - 20) - (k.clamp(99, 109) - 99);
            let l = 0.05 + 0.06 * moving as f64 / 180.0;
            let wz = if (100..110).contains(&k) {
                0.0
            } else {
                1.0 + 0.5 * (k as f64 * 0.1).sin()
            };
            twists.push(Twist2::new(0.02 * wz, -l * wz, wz).to_spatial());
            flags.push(true);
            truth.push(Some(Vector3::new(l, d / 2.0, 0.0)));
        }
    }
    let steps = tr.track_series(&twists, &flags, None).unwrap();
    let mut held = 0;
    for (k, (s, t)) in steps.iter().zip(&truth).enumerate() {
        match t {
            None => assert!(s.estimate.is_none()),
            Some(p) => {
                let e = s.estimate.expect("an estimate in contact");
                if s.flag == TrackFlag::Paused {
                    held += 1;
                    assert!(
                        (e - p).norm() < tol,
                        "held estimate at the contact at step {k}"
                    );
                } else {
                    assert!(
                        (e - p).norm() < tol,
                        "step {k}: {e:?} vs {p:?} ({:?})",
                        s.flag
                    );
                }
            }
        }
    }
    assert_eq!(held, 10);
}

#[test]
fn urdf_shapes_cut_by_the_plane_of_motion() {
    let model = Model::from_urdf_file(fixture("fivebar.urdf"), &LoadOptions::default()).unwrap();
    let link = model.link_id("distal_a").unwrap();
    let s = Surface::planar_from_link(&model, link, Some(0.001)).unwrap();
    // The box 0.15 x 0.01 centred at x = 0.075 cut at z = 0: the rectangle of eq. 10.
    for p in s.points() {
        assert!(p.z == 0.0 && p.x >= -1e-12 && p.x <= 0.15 + 1e-12 && p.y.abs() <= 0.005 + 1e-12);
    }
    let perimeter: f64 = s.weights().iter().sum();
    assert_relative_eq!(perimeter, 2.0 * (0.15 + 0.01), epsilon = 1e-12);
    let tw = Twist2::new(0.05, -0.11 * 1.3, 1.3).to_spatial();
    let before = Twist2::new(0.0, 0.3, 0.1).to_spatial();
    let c = localizer(s).candidates(&tw, Some(&before), None).unwrap();
    assert_eq!(c.clusters.len(), 1);
    assert_relative_eq!(
        c.clusters[0].point,
        Vector3::new(0.11, 0.005, 0.0),
        epsilon = 1e-12
    );

    // A cylinder across the plane cuts to a circle; a capsule's too.
    let g = Model::from_urdf_file(fixture("mimic_gripper.urdf"), &LoadOptions::default()).unwrap();
    let upper = Surface::planar_from_link(&g, g.link_id("upper").unwrap(), Some(0.002)).unwrap();
    for p in upper.points() {
        assert_relative_eq!(p.xy().norm(), 0.03, max_relative = 0.01);
    }
    // A box that misses the plane is an error naming the link.
    let xml = r#"<robot name="r"><link name="a"><collision><origin xyz="0 0 1"/><geometry><box size="0.1 0.1 0.1"/></geometry></collision></link></robot>"#;
    let m = Model::from_urdf_str(xml, &LoadOptions::default()).unwrap();
    let e = Surface::planar_from_link(&m, m.link_id("a").unwrap(), None)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("link 'a'") && e.contains("no cross-section"),
        "{e}"
    );
    // An inclined cylinder's section is an ellipse: refused with the angle.
    let xml = r#"<robot name="r"><link name="a"><collision><origin rpy="0.5 0 0"/><geometry><cylinder radius="0.02" length="0.1"/></geometry></collision></link></robot>"#;
    let m = Model::from_urdf_str(xml, &LoadOptions::default()).unwrap();
    let e = Surface::planar_from_link(&m, m.link_id("a").unwrap(), None)
        .unwrap_err()
        .to_string();
    assert!(e.contains("ellipse"), "{e}");
}

#[test]
fn mesh_cut_by_the_plane_is_a_closed_outline() {
    let oct = octahedron(0.05);
    // Through a URDF-free path: slice via a temporary STL file.
    let dir = std::env::temp_dir().join(format!("velcontact-oct-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let mut stl = String::from("solid o\n");
    for t in &oct.triangles {
        let [a, b, c] = t.map(|k| oct.vertices[k as usize]);
        let n = (b - a).cross(&(c - a)).normalize();
        stl += &format!(
            "facet normal {} {} {}\nouter loop\nvertex {} {} {}\nvertex {} {} {}\nvertex {} {} {}\nendloop\nendfacet\n",
            n.x, n.y, n.z, a.x, a.y, a.z, b.x, b.y, b.z, c.x, c.y, c.z
        );
    }
    stl += "endsolid o\n";
    std::fs::write(dir.join("oct.stl"), stl).unwrap();
    let xml = r#"<robot name="r"><link name="a"><collision><origin xyz="0 0 0.01"/><geometry><mesh filename="oct.stl"/></geometry></collision></link></robot>"#;
    let m = Model::from_urdf_str(
        xml,
        &LoadOptions {
            base_dir: Some(dir.clone()),
            ..Default::default()
        },
    )
    .unwrap();
    let s = Surface::planar_from_link(&m, m.link_id("a").unwrap(), Some(0.002)).unwrap();
    // The section at 0.01 below the apex plane is a square of half-diagonal 0.04.
    for p in s.points() {
        assert_relative_eq!(p.x.abs() + p.y.abs(), 0.04, epsilon = 1e-9);
    }
    // Outward normals: along (sgn x, sgn y) / sqrt 2.
    for (p, n) in s.points().iter().zip(s.normals()).take(s.num_faces()) {
        assert!(n.x * p.x >= 0.0 && n.y * p.y >= 0.0, "{p:?} {n:?}");
    }
    // The same mesh sampled in 3D from the file: normals point out.
    let s3 = Surface::from_link(&m, m.link_id("a").unwrap(), &opts(0.004)).unwrap();
    for (p, n) in s3.points().iter().zip(s3.normals()).take(s3.num_faces()) {
        assert!((p - Vector3::new(0.0, 0.0, 0.01)).dot(n) > 0.0);
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn position_method_tends_to_the_velocity_method() {
    use velcontact_core::localize::{PositionLocalizer, finite_motion_twist};
    let s = Surface::from_shape(
        &CollisionShape::Capsule {
            radius: 0.02,
            length: 0.1,
        },
        &Isometry3::identity(),
        &opts(0.003),
    )
    .unwrap();
    let vel = localizer(s);
    let pos = PositionLocalizer::new(vel.clone());
    let h0 = Isometry3::new(Vector3::new(0.1, 0.2, 0.3), Vector3::new(0.2, -0.1, 0.4));
    // A constant twist: the finite-motion twist equals it at any window.
    let v = Twist::new(Vector3::new(0.1, -0.05, 0.02), Vector3::new(0.5, 1.0, -0.3));
    for dt in [0.1, 0.02, 0.001] {
        let h1 = h0 * velcontact_core::spatial::se3_exp(&(v * dt));
        let xi = finite_motion_twist(&h0, &h1, dt).unwrap();
        assert_relative_eq!(xi.to_vector(), v.to_vector(), epsilon = 1e-10);
        let mut a = velcontact_core::localize::Candidates::default();
        pos.candidates_into(&h0, &h1, dt, None, &mut a).unwrap();
        let b = vel.candidates(&v, None, None).unwrap();
        assert_eq!(a.indices, b.indices);
    }
    // A varying twist V(t) = V0 + t V1: the window's twist approaches V(t1) as dt shrinks (first order).
    let v1 = Twist::new(Vector3::new(0.3, 0.0, -0.2), Vector3::new(-2.0, 0.5, 1.0));
    let mut errs = Vec::new();
    for dt in [0.04, 0.01, 0.0025] {
        let steps = 200;
        let mut h = h0;
        for k in 0..steps {
            let t = dt * k as f64 / steps as f64;
            h *= velcontact_core::spatial::se3_exp(&((v + v1 * t) * (dt / steps as f64)));
        }
        let xi = finite_motion_twist(&h0, &h, dt).unwrap();
        errs.push((xi - (v + v1 * dt)).to_vector().norm());
    }
    assert!(
        errs[1] < 0.3 * errs[0] && errs[2] < 0.3 * errs[1],
        "{errs:?}"
    );
}

#[test]
fn position_method_planar_outlines_meet_at_a_stationary_contact() {
    use velcontact_core::localize::PositionLocalizer;
    // The rectangle pivots about its +y face point (0.1, 0.005) (a stationary wedge contact).
    let (l, d) = (0.15, 0.01);
    let verts = [
        Vector2::new(0.0, -d / 2.0),
        Vector2::new(l, -d / 2.0),
        Vector2::new(l, d / 2.0),
        Vector2::new(0.0, d / 2.0),
    ];
    let c = Vector3::new(0.1, d / 2.0, 0.0);
    let h0 = Isometry3::new(Vector3::new(0.2, 0.1, 0.0), Vector3::new(0.0, 0.0, 0.3));
    let w = Vector3::new(0.0, 0.0, 0.05);
    let h1 = h0 * velcontact_core::spatial::se3_exp(&Twist::new(-w.cross(&c), w));
    let pts = PositionLocalizer::outline_intersections(&verts, &h0, &h1);
    assert!(pts.iter().any(|p| (p - c.xy()).norm() < 1e-12), "{pts:?}");
}

/// Clustering later gives the clusters that one call gives, exact or
/// sampled, with or without eq. 9: what the lazy Python candidates rely on.
#[test]
fn clustering_later_gives_the_same_clusters() {
    let mut rng = Rng(11);
    for exact in [true, false] {
        let loc = VelocityLocalizer::new(
            box_surface(0.004),
            LocalizerOptions {
                exact,
                ..Default::default()
            },
        )
        .unwrap();
        for k in 0..40 {
            let tw = if k == 0 {
                edge_twist()
            } else {
                Twist::new(
                    Vector3::from_fn(|_, _| rng.uniform(-0.2, 0.2)),
                    Vector3::from_fn(|_, _| rng.uniform(-2.0, 2.0)),
                )
            };
            let before =
                (k % 2 == 1).then(|| Twist::new(Vector3::new(0.0, 0.3, 0.0), Vector3::zeros()));
            let mut one = velcontact_core::localize::Candidates::default();
            loc.candidates_into(&tw, before.as_ref(), None, &mut one)
                .unwrap();
            let mut later = velcontact_core::localize::Candidates::default();
            loc.candidates_unclustered_into(&tw, before.as_ref(), None, &mut later)
                .unwrap();
            assert!(later.clusters.is_empty());
            assert_eq!(later.indices, one.indices);
            loc.cluster(&mut later);
            assert_eq!(later.clusters.len(), one.clusters.len());
            for (a, b) in later.clusters.iter().zip(&one.clusters) {
                assert_eq!(a.point, b.point);
                assert_eq!(a.size, b.size);
            }
        }
    }
}
