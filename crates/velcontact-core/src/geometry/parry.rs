//! Link surfaces from parry shapes (the `parry` feature), for robot stacks
//! that hold their collision geometry as parry's (rapier, or parry
//! directly). Each shape becomes the element a URDF would give for it, so
//! primitives keep their true normals and their edges and rims their
//! cones; the core still builds on URDF elements, for their exact pieces
//! (see the module docs of [`crate::geometry`]).
//!
//! Since parry 0.26 its math types are glam's; the conversion to
//! nalgebra's happens here and nowhere else.

use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion, Vector3};
use parry3d_f64::math::{Pose, Vector};
use parry3d_f64::shape::Shape;

use super::build::sample_elements;
use super::mesh::TriMesh;
use super::sampling::{Element, SamplingOptions};
use super::surface::Surface;
use crate::model::CollisionShape;
use crate::{Error, Result};

/// A parry (glam) vector as nalgebra's.
fn vector(v: &Vector) -> Vector3<f64> {
    Vector3::new(v.x, v.y, v.z)
}

/// A parry (glamx) pose as nalgebra's isometry.
fn isometry(p: &Pose) -> Isometry3<f64> {
    let (q, t) = (p.rotation, p.translation);
    Isometry3::from_parts(
        Translation3::new(t.x, t.y, t.z),
        UnitQuaternion::from_quaternion(Quaternion::new(q.w, q.x, q.y, q.z)),
    )
}

/// One element of a parry shape, owned until sampled.
enum Part {
    Primitive(CollisionShape),
    Mesh(TriMesh),
}

/// How deep compounds may nest (parry's compounds do not nest, but a
/// user's shape type might).
const MAX_DEPTH: usize = 8;

/// Appends the elements of `shape` at `origin` (`H_link,shape`) to `out`.
fn collect(
    shape: &dyn Shape,
    origin: Isometry3<f64>,
    depth: usize,
    out: &mut Vec<(Part, Isometry3<f64>)>,
) -> Result<()> {
    if let Some(c) = shape.as_cuboid() {
        let size = 2.0 * vector(&c.half_extents);
        out.push((Part::Primitive(CollisionShape::Box { size }), origin));
    } else if let Some(b) = shape.as_ball() {
        let radius = b.radius;
        out.push((Part::Primitive(CollisionShape::Sphere { radius }), origin));
    } else if let Some(c) = shape.as_cylinder() {
        // parry's cylinder runs along +y, a URDF cylinder along +z: turn
        // z onto y (-90 degrees about x).
        let turn =
            UnitQuaternion::from_axis_angle(&Vector3::x_axis(), -std::f64::consts::FRAC_PI_2);
        let shape = CollisionShape::Cylinder {
            radius: c.radius,
            length: 2.0 * c.half_height,
        };
        out.push((Part::Primitive(shape), origin * turn));
    } else if let Some(c) = shape.as_capsule() {
        // Along its segment `a..b`; a URDF capsule runs along z, centred.
        let (a, b) = (vector(&c.segment.a), vector(&c.segment.b));
        let d = b - a;
        let length = d.norm();
        let mid = Translation3::from((a + b) / 2.0);
        let turn = if length > 0.0 {
            UnitQuaternion::rotation_between(&Vector3::z(), &d).unwrap_or_else(|| {
                UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI)
            })
        } else {
            UnitQuaternion::identity()
        };
        let shape = if length > 0.0 {
            CollisionShape::Capsule {
                radius: c.radius,
                length,
            }
        } else {
            CollisionShape::Sphere { radius: c.radius }
        };
        out.push((Part::Primitive(shape), origin * mid * turn));
    } else if let Some(m) = shape.as_trimesh() {
        let mesh = TriMesh::new(
            m.vertices().iter().map(vector).collect(),
            m.indices().to_vec(),
        )?;
        out.push((Part::Mesh(mesh), origin));
    } else if let Some(c) = shape.as_compound() {
        if depth >= MAX_DEPTH {
            return Err(Error::InvalidArgument {
                what: "parry shape".into(),
                expected: format!("compounds nested at most {MAX_DEPTH} deep"),
                got: "deeper".into(),
            });
        }
        for (pose, part) in c.shapes() {
            collect(part.as_ref(), origin * isometry(pose), depth + 1, out)?;
        }
    } else {
        return Err(Error::InvalidArgument {
            what: "parry shape".into(),
            expected: "a TriMesh, Cuboid, Cylinder, Ball, Capsule or a Compound of them".into(),
            got: format!("{:?}", shape.shape_type()),
        });
    }
    Ok(())
}

impl Surface {
    /// A surface for a parry shape in the link frame: `TriMesh`, `Cuboid`,
    /// `Cylinder` (parry's axis is +y), `Ball`, `Capsule`, or a `Compound`
    /// of them with their poses. Each becomes the URDF element of the same
    /// geometry, so the surface equals [`Surface::from_shape`] (or
    /// [`Surface::from_mesh`]) of that element, with exact pieces and the
    /// cones at edges and rims. Other shape types are an error naming the
    /// type. Requires the `parry` feature.
    pub fn from_parry_shape(shape: &dyn Shape, opts: &SamplingOptions) -> Result<Surface> {
        let mut parts = Vec::new();
        collect(shape, Isometry3::identity(), 0, &mut parts)?;
        let elements = parts
            .iter()
            .map(|(p, origin)| {
                let e = match p {
                    Part::Primitive(s) => Element::of(s, None)?,
                    Part::Mesh(mesh) => Element::Mesh { mesh },
                };
                Ok((e, *origin))
            })
            .collect::<Result<Vec<_>>>()?;
        sample_elements(&elements, opts)
    }
}

#[cfg(test)]
mod tests {
    use parry3d_f64::math::Vector as V;
    use parry3d_f64::shape::{self as ps, SharedShape};

    use super::*;
    use crate::geometry::SampleKind;

    fn opts() -> SamplingOptions {
        SamplingOptions {
            spacing: Some(0.004),
            ..Default::default()
        }
    }

    /// The surfaces hold the same samples (to rounding: a rotation built
    /// another way), with the same normals, kinds and weights.
    fn same(a: &Surface, b: &Surface) {
        assert_eq!(a.len(), b.len());
        assert_eq!(a.num_faces(), b.num_faces());
        assert_eq!(a.pieces().len(), b.pieces().len());
        let kinds = |s: &Surface| {
            let k = s.kinds();
            [SampleKind::Face, SampleKind::Edge, SampleKind::Vertex]
                .map(|x| k.iter().filter(|&&y| y == x).count())
        };
        assert_eq!(kinds(a), kinds(b));
        for i in 0..a.len() {
            let (j, d) = (0..b.len())
                .map(|j| (j, (a.points()[i] - b.points()[j]).norm()))
                .min_by(|x, y| x.1.total_cmp(&y.1))
                .unwrap();
            assert!(d < 1e-12, "sample {i}: nearest {d}");
            assert!((a.normals()[i] - b.normals()[j]).norm() < 1e-9);
            assert!((a.weights()[i] - b.weights()[j]).abs() < 1e-12);
        }
    }

    #[test]
    fn primitives_equal_their_urdf_elements() {
        let id = Isometry3::identity();
        let cases: Vec<(SharedShape, CollisionShape, Isometry3<f64>)> = vec![
            (
                SharedShape::cuboid(0.1, 0.02, 0.015),
                CollisionShape::Box {
                    size: Vector3::new(0.2, 0.04, 0.03),
                },
                id,
            ),
            (
                SharedShape::ball(0.03),
                CollisionShape::Sphere { radius: 0.03 },
                id,
            ),
            (
                // parry's cylinder along y is the URDF's along z turned.
                SharedShape::new(ps::Cylinder::new(0.05, 0.02)),
                CollisionShape::Cylinder {
                    radius: 0.02,
                    length: 0.1,
                },
                Isometry3::rotation(Vector3::x() * -std::f64::consts::FRAC_PI_2),
            ),
            (
                SharedShape::new(ps::Capsule::new_z(0.05, 0.02)),
                CollisionShape::Capsule {
                    radius: 0.02,
                    length: 0.1,
                },
                id,
            ),
            (
                // Along x, off the origin.
                SharedShape::new(ps::Capsule::new(
                    V::new(0.0, 0.01, 0.0),
                    V::new(0.1, 0.01, 0.0),
                    0.02,
                )),
                CollisionShape::Capsule {
                    radius: 0.02,
                    length: 0.1,
                },
                Isometry3::new(
                    Vector3::new(0.05, 0.01, 0.0),
                    Vector3::y() * std::f64::consts::FRAC_PI_2,
                ),
            ),
        ];
        for (shape, urdf, origin) in &cases {
            let a = Surface::from_parry_shape(shape.as_ref(), &opts()).unwrap();
            let b = Surface::from_shape(urdf, origin, &opts()).unwrap();
            same(&a, &b);
        }
    }

    #[test]
    fn a_trimesh_equals_the_same_mesh() {
        let m = crate::geometry::octahedron(0.05);
        let verts: Vec<V> = m.vertices.iter().map(|v| V::new(v.x, v.y, v.z)).collect();
        let p = ps::TriMesh::new(verts, m.triangles.clone()).unwrap();
        let a = Surface::from_parry_shape(&p, &opts()).unwrap();
        let b = Surface::from_mesh(&m, &opts()).unwrap();
        same(&a, &b);
        // Its edges carry both faces' normals, as a URDF mesh's do.
        assert!(a.kinds().contains(&SampleKind::Edge));
    }

    #[test]
    fn a_compound_is_its_parts_at_their_poses() {
        let box_pose = Pose::translation(0.1, 0.0, 0.0);
        let c = SharedShape::compound(vec![
            (box_pose, SharedShape::cuboid(0.1, 0.01, 0.01)),
            (Pose::translation(0.2, 0.0, 0.0), SharedShape::ball(0.02)),
        ]);
        let a = Surface::from_parry_shape(c.as_ref(), &opts()).unwrap();
        let urdf = r#"<robot name="r"><link name="l">
            <collision><origin xyz="0.1 0 0"/><geometry><box size="0.2 0.02 0.02"/></geometry></collision>
            <collision><origin xyz="0.2 0 0"/><geometry><sphere radius="0.02"/></geometry></collision>
            </link></robot>"#;
        let m = crate::model::Model::from_urdf_str(urdf, &Default::default()).unwrap();
        let b = Surface::from_link(&m, m.link_id("l").unwrap(), &opts()).unwrap();
        same(&a, &b);
    }

    #[test]
    fn other_shapes_are_an_error_naming_the_type() {
        let cone = ps::Cone::new(0.05, 0.02);
        let e = Surface::from_parry_shape(&cone, &opts()).unwrap_err();
        let msg = e.to_string();
        assert!(
            msg.contains("Cone") && msg.contains("TriMesh, Cuboid"),
            "{msg}"
        );
    }
}
