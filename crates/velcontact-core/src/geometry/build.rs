//! Building surfaces from URDF links, meshes and planar outlines.

use nalgebra::{Isometry3, Vector2, Vector3, Vector6};

use super::mesh::{TriMesh, load_mesh};
use super::pieces::Piece;
use super::sampling::{Element, SamplingOptions, sample_element};
use super::surface::{Surface, SurfaceBuilder};
use crate::kinematics::{Data, ReferenceFrame, compute_link_jacobian, forward_kinematics};
use crate::model::{CollisionShape, LinkId, Model};
use crate::rng::SplitMix64;
use crate::{Error, Result};

impl Surface {
    /// Samples the collision geometry of `link` (every `<collision>`
    /// element, placed by its origin) in the link frame, resolving mesh files
    /// through the model's package directories.
    ///
    /// Samples that no motion of the link can see (the faces parallel to the
    /// plane of a planar mechanism) are marked unobservable, from the span of
    /// the link's Jacobian at 16 seeded configurations within the joint
    /// limits (all twists for a floating base).
    pub fn from_link(model: &Model, link: LinkId, opts: &SamplingOptions) -> Result<Surface> {
        let l = model.link(link);
        if l.collisions.is_empty() {
            return Err(Error::InvalidArgument {
                what: format!("link '{}'", l.name),
                expected: "at least one <collision> element".into(),
                got: "none (the link has no collision geometry)".into(),
            });
        }
        let mut meshes = Vec::new();
        for c in &l.collisions {
            if let CollisionShape::Mesh { filename, scale } = &c.shape {
                let path = model.resolve_mesh(&l.name, filename)?;
                meshes.push(load_mesh(&path, scale)?);
            }
        }
        let mut mi = 0;
        let mut elements = Vec::new();
        for c in &l.collisions {
            let el = match &c.shape {
                CollisionShape::Box { size } => Element::Box { half: size / 2.0 },
                CollisionShape::Sphere { radius } => Element::Sphere { radius: *radius },
                CollisionShape::Cylinder { radius, length } => Element::Cylinder {
                    radius: *radius,
                    length: *length,
                },
                CollisionShape::Capsule { radius, length } => Element::Capsule {
                    radius: *radius,
                    length: *length,
                },
                CollisionShape::Mesh { .. } => {
                    mi += 1;
                    Element::Mesh {
                        mesh: &meshes[mi - 1],
                    }
                }
            };
            elements.push((el, c.origin));
        }
        let mut s = sample_elements(&elements, opts)?;
        let mut twists = Vec::new();
        if model.is_floating_base() {
            twists.extend((0..6).map(|k| Vector6::from_fn(|i, _| f64::from(u8::from(i == k)))));
        } else if model.nv() > 0 {
            let mut data = Data::new(model);
            let mut rng = SplitMix64::new(opts.seed ^ 0xC0FFEE);
            let lim = model.position_limits();
            for _ in 0..16 {
                let q: Vec<f64> = lim
                    .iter()
                    .map(|&(lo, hi)| {
                        let (lo, hi) = (
                            if lo.is_finite() {
                                lo
                            } else {
                                -std::f64::consts::PI
                            },
                            if hi.is_finite() {
                                hi
                            } else {
                                std::f64::consts::PI
                            },
                        );
                        lo + (hi - lo) * rng.uniform()
                    })
                    .collect();
                forward_kinematics(model, &mut data, &q, None)?;
                let j = compute_link_jacobian(model, &mut data, link, ReferenceFrame::Local)?;
                twists.extend(j.column_iter().map(|c| c.into_owned()));
            }
        }
        s.mark_unobservable(&twists, 1e-9);
        Ok(s)
    }

    /// Samples a triangle mesh given in the link frame (m). Degenerate
    /// triangles are skipped and counted in [`Surface::stats`].
    pub fn from_mesh(mesh: &TriMesh, opts: &SamplingOptions) -> Result<Surface> {
        if mesh.triangles.is_empty() {
            return Err(Error::InvalidArgument {
                what: "triangles".into(),
                expected: "at least one triangle".into(),
                got: "none".into(),
            });
        }
        sample_elements(&[(Element::Mesh { mesh }, Isometry3::identity())], opts)
    }

    /// A surface for a primitive shape of the URDF kind at `origin`
    /// (`H_link,shape`); meshes must go through [`Surface::from_mesh`].
    pub fn from_shape(
        shape: &CollisionShape,
        origin: &Isometry3<f64>,
        opts: &SamplingOptions,
    ) -> Result<Surface> {
        let el = match shape {
            CollisionShape::Box { size } => Element::Box { half: size / 2.0 },
            CollisionShape::Sphere { radius } => Element::Sphere { radius: *radius },
            CollisionShape::Cylinder { radius, length } => Element::Cylinder {
                radius: *radius,
                length: *length,
            },
            CollisionShape::Capsule { radius, length } => Element::Capsule {
                radius: *radius,
                length: *length,
            },
            CollisionShape::Mesh { filename, .. } => {
                return Err(Error::InvalidArgument {
                    what: "shape".into(),
                    expected: "a primitive".into(),
                    got: format!("mesh '{filename}' (load it and use from_mesh)"),
                });
            }
        };
        sample_elements(&[(el, *origin)], opts)
    }

    /// A planar outline in the link's x-y plane: a polygon (`closed`) or a
    /// polyline through `vertices` (m). A closed polygon may wind either way
    /// (normals point out of it); along an open polyline the outside is on
    /// the right of the direction of travel. Convex corners get corner
    /// samples with both adjacent normals.
    pub fn planar_outline(
        vertices: &[Vector2<f64>],
        closed: bool,
        spacing: Option<f64>,
    ) -> Result<Surface> {
        let min = if closed { 3 } else { 2 };
        if vertices.len() < min {
            return Err(Error::dim(
                "vertices",
                format!("at least {min} vertices"),
                vertices.len(),
            ));
        }
        for (i, v) in vertices.iter().enumerate() {
            if !v.iter().all(|x| x.is_finite()) {
                return Err(Error::NonFinite {
                    what: format!("vertices[{i}]"),
                    index: i,
                    value: f64::NAN,
                });
            }
        }
        let mut v: Vec<Vector2<f64>> = vertices.to_vec();
        if closed {
            let area2: f64 = (0..v.len()).map(|i| v[i].perp(&v[(i + 1) % v.len()])).sum();
            if area2 < 0.0 {
                v.reverse();
            }
        }
        let nseg = if closed { v.len() } else { v.len() - 1 };
        let total: f64 = (0..nseg)
            .map(|i| (v[(i + 1) % v.len()] - v[i]).norm())
            .sum();
        let h = spacing.unwrap_or(total / 400.0);
        if !(h > 0.0 && h.is_finite()) {
            return Err(Error::InvalidArgument {
                what: "spacing".into(),
                expected: "a positive length".into(),
                got: format!("{h}"),
            });
        }
        let to3 = |p: Vector2<f64>| Vector3::new(p.x, p.y, 0.0);
        let mut b = SurfaceBuilder {
            spacing: h,
            ..Default::default()
        };
        let mut normals = Vec::new();
        for i in 0..nseg {
            let (p0, p1) = (v[i], v[(i + 1) % v.len()]);
            let d = p1 - p0;
            let len = d.norm();
            if len < 1e-15 {
                normals.push(None);
                continue;
            }
            let n = Vector3::new(d.y, -d.x, 0.0) / len;
            normals.push(Some(n));
            let m = ((len / h).ceil() as usize).max(1);
            for q in 0..m {
                let s = (q as f64 + 0.5) / m as f64;
                b.face(to3(p0 + d * s), n, len / m as f64, 0);
            }
            b.pieces.push(Piece::Segment {
                ends: [to3(p0), to3(p1)],
                normal: n,
                element: 0,
            });
        }
        let corners = if closed { 0..v.len() } else { 1..v.len() - 1 };
        for i in corners {
            let prev = normals[(i + nseg - 1) % nseg];
            let next = normals[i % nseg];
            if let (Some(a), Some(c)) = (prev, next) {
                // Convex when turning right-to-left (counter-clockwise): a x c has +z.
                if a.cross(&c).z > 1e-12 {
                    b.cone(to3(v[i]), &[a, c], 0.0, 0);
                    b.pieces.push(Piece::Edge {
                        ends: [to3(v[i]), to3(v[i])],
                        normals: [a, c],
                        element: 0,
                    });
                }
            }
        }
        b.finish()
    }

    /// The paper's planar link of eq. 10: the rectangle `[0, length] x
    /// [-width/2, width/2]` in the link's x-y plane (the link frame at one
    /// end, on the centre line).
    pub fn rectangle(length: f64, width: f64, spacing: Option<f64>) -> Result<Surface> {
        let (l, d) = (length, width / 2.0);
        Surface::planar_outline(
            &[
                Vector2::new(0.0, -d),
                Vector2::new(l, -d),
                Vector2::new(l, d),
                Vector2::new(0.0, d),
            ],
            true,
            spacing,
        )
    }
}

fn sample_elements(
    elements: &[(Element<'_>, Isometry3<f64>)],
    opts: &SamplingOptions,
) -> Result<Surface> {
    let area: f64 = elements.iter().map(|(e, _)| e.area()).sum();
    let spacing = opts.resolve_spacing(area);
    if !(spacing > 0.0 && spacing.is_finite()) {
        return Err(Error::InvalidArgument {
            what: "spacing".into(),
            expected: "a positive length (or a positive count)".into(),
            got: format!("{spacing}"),
        });
    }
    let mut b = SurfaceBuilder {
        spacing,
        ..Default::default()
    };
    let mut rng = SplitMix64::new(opts.seed);
    for (i, (el, origin)) in elements.iter().enumerate() {
        sample_element(&mut b, el, origin, i as u32, spacing, opts, &mut rng);
    }
    b.finish()
}
