//! Projection onto link surfaces against closed-form distances.

use nalgebra::{Isometry3, Vector3};
use velcontact_core::geometry::{SamplingOptions, Surface, SurfaceProjector};
use velcontact_core::model::CollisionShape;
use velcontact_tests::Rng;

/// Unsigned distance from `p` to the surface of each shape (shape frame).
fn distance(shape: &CollisionShape, p: &Vector3<f64>) -> f64 {
    match shape {
        CollisionShape::Box { size } => {
            let h = size * 0.5;
            let q = p.abs() - h;
            let outside = q.map(|v| v.max(0.0)).norm();
            let inside = q.max().min(0.0);
            (outside + inside).abs()
        }
        CollisionShape::Cylinder { radius, length } => {
            let (r, z) = (p.x.hypot(p.y) - radius, p.z.abs() - 0.5 * length);
            let outside = r.max(0.0).hypot(z.max(0.0));
            (outside + r.max(z).min(0.0)).abs()
        }
        CollisionShape::Capsule { radius, length } => {
            let z = p.z.clamp(-0.5 * length, 0.5 * length);
            ((p - Vector3::new(0.0, 0.0, z)).norm() - radius).abs()
        }
        CollisionShape::Sphere { radius } => (p.norm() - radius).abs(),
        CollisionShape::Mesh { .. } => unreachable!(),
    }
}

#[test]
fn projections_land_on_the_surface_at_the_closed_form_distance() {
    let shapes = [
        CollisionShape::Box {
            size: Vector3::new(0.2, 0.04, 0.06),
        },
        CollisionShape::Cylinder {
            radius: 0.02,
            length: 0.15,
        },
        CollisionShape::Capsule {
            radius: 0.03,
            length: 0.1,
        },
        CollisionShape::Sphere { radius: 0.05 },
    ];
    let mut rng = Rng(11);
    for shape in &shapes {
        // The shape placed off the link origin, to exercise the frames.
        let origin = Isometry3::new(Vector3::new(0.1, -0.05, 0.02), Vector3::new(0.3, -0.2, 0.5));
        let s = Surface::from_shape(
            shape,
            &origin,
            &SamplingOptions {
                spacing: Some(0.005),
                ..Default::default()
            },
        )
        .unwrap();
        let proj = SurfaceProjector::new(&s).unwrap();
        for _ in 0..2000 {
            // Inside and outside, near and far.
            let local = Vector3::new(
                rng.uniform(-0.15, 0.15),
                rng.uniform(-0.08, 0.08),
                rng.uniform(-0.12, 0.12),
            );
            let p = origin * nalgebra::Point3::from(local);
            let q = proj.closest_point(&p.coords);
            let q_local = origin.inverse_transform_point(&q.into());
            // On the surface, and as far from p as the surface is.
            assert!(
                distance(shape, &q_local.coords) < 1e-12,
                "{shape:?}: {q_local:?} is {} off the surface",
                distance(shape, &q_local.coords)
            );
            let d = distance(shape, &local);
            assert!(
                ((q - p.coords).norm() - d).abs() < 1e-12,
                "{shape:?} at {local:?}: {} vs {d}",
                (q - p.coords).norm()
            );
            // Projecting again leaves it where it is.
            assert!((proj.closest_point(&q) - q).norm() < 1e-12);
        }
    }
}

#[test]
fn bare_samples_cannot_be_projected_onto() {
    let s = Surface::from_samples(&[Vector3::zeros()], &[Vector3::z()]).unwrap();
    let e = SurfaceProjector::new(&s).unwrap_err().to_string();
    assert!(e.contains("surface") && e.contains("bare samples"), "{e}");
}
