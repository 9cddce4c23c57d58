//! Building surfaces from URDF links, meshes and planar outlines.

use nalgebra::{Isometry3, Vector2, Vector3, Vector6};

use super::mesh::{TriMesh, load_mesh};
use super::pieces::Piece;
use super::sampling::{Element, SamplingOptions, sample_element};
use super::surface::Surface;
use super::surface_builder::SurfaceBuilder;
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
        let l = with_collisions(model, link)?;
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
            let mesh = if matches!(c.shape, CollisionShape::Mesh { .. }) {
                mi += 1;
                Some(&meshes[mi - 1])
            } else {
                None
            };
            elements.push((Element::of(&c.shape, mesh)?, c.origin));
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
        s.mark_unobservable(&twists, super::OBSERVABLE_TOL);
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
        let el = Element::of(shape, None)?;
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
        crate::error::check_finite_points("vertices", vertices.iter().map(|v| v.as_slice()))?;
        let v: Vec<Vector2<f64>> = vertices.to_vec();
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
        crate::limits::check(
            crate::limits::samples(&format!("spacing {h}")),
            total / h + 2.0 * v.len() as f64,
        )?;
        let mut b = SurfaceBuilder {
            spacing: h,
            ..Default::default()
        };
        add_outline(&mut b, &v, closed, 0)?;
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

/// Adds one outline's segment samples, convex corners and pieces to `b`
/// (spacing `b.spacing`); a closed polygon is made counter-clockwise first.
fn add_outline(
    b: &mut SurfaceBuilder,
    vertices: &[Vector2<f64>],
    closed: bool,
    element: u32,
) -> Result<()> {
    let mut v = vertices.to_vec();
    if closed {
        let area2: f64 = (0..v.len()).map(|i| v[i].perp(&v[(i + 1) % v.len()])).sum();
        if area2 < 0.0 {
            v.reverse();
        }
    }
    let h = b.spacing;
    let nseg = if closed { v.len() } else { v.len() - 1 };
    let to3 = |p: Vector2<f64>| Vector3::new(p.x, p.y, 0.0);
    let mut normals = Vec::with_capacity(nseg);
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
            b.face(to3(p0 + d * s), n, len / m as f64, element);
        }
        b.pieces.push(Piece::Segment {
            ends: [to3(p0), to3(p1)],
            normal: n,
            element,
        });
    }
    let corners = if closed { 0..v.len() } else { 1..v.len() - 1 };
    for i in corners {
        let prev = normals[(i + nseg - 1) % nseg];
        let next = normals[i % nseg];
        if let (Some(a), Some(c)) = (prev, next) {
            // Convex when turning counter-clockwise: a x c has +z.
            if a.cross(&c).z > 1e-12 {
                b.cone(to3(v[i]), &[a, c], 0.0, element);
                b.pieces.push(Piece::Edge {
                    ends: [to3(v[i]), to3(v[i])],
                    normals: [a, c],
                    element,
                });
            }
        }
    }
    Ok(())
}

impl<'a> Element<'a> {
    /// The element to sample for a URDF shape; `mesh` holds the loaded mesh
    /// of a mesh shape.
    pub(super) fn of(shape: &CollisionShape, mesh: Option<&'a TriMesh>) -> Result<Element<'a>> {
        Ok(match shape {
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
            CollisionShape::Mesh { filename, .. } => match mesh {
                Some(mesh) => Element::Mesh { mesh },
                None => {
                    return Err(Error::InvalidArgument {
                        what: "shape".into(),
                        expected: "a primitive".into(),
                        got: format!("mesh '{filename}' (load it and use from_mesh)"),
                    });
                }
            },
        })
    }
}

/// The link, or an error naming it when it has no collision geometry.
fn with_collisions(model: &Model, link: LinkId) -> Result<&crate::model::Link> {
    let l = model.link(link);
    if l.collisions.is_empty() {
        return Err(Error::InvalidArgument {
            what: format!("link '{}'", l.name),
            expected: "at least one <collision> element".into(),
            got: "none (the link has no collision geometry)".into(),
        });
    }
    Ok(l)
}

pub(super) fn sample_elements(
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
    // The samples this asks for, before any is allocated: faces at one per
    // spacing^2, edges and rims at one per spacing (at most a dozen times
    // the element's size over the spacing), and a few per element however
    // small.
    let estimate: f64 = elements
        .iter()
        .map(|(e, _)| {
            let a = e.area();
            a / (spacing * spacing) + 12.0 * a.sqrt() / spacing + 64.0
        })
        .sum();
    let what = match (opts.spacing, opts.count) {
        (Some(s), _) => format!("spacing {s}"),
        (None, Some(n)) => format!("count {n}"),
        (None, None) => "spacing".to_string(),
    };
    crate::limits::check(crate::limits::samples(&what), estimate)?;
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

/// Cross-sections of collision elements with the link's `z = 0` plane.
mod section {
    use nalgebra::{Isometry3, Point3, Vector2, Vector3};

    use crate::geometry::mesh::TriMesh;
    use crate::{Error, Result};

    /// The convex hull of 2D points, counter-clockwise (monotone chain).
    pub fn hull(mut p: Vec<Vector2<f64>>) -> Vec<Vector2<f64>> {
        p.sort_by(|a, b| a.x.total_cmp(&b.x).then(a.y.total_cmp(&b.y)));
        p.dedup_by(|a, b| (*a - *b).norm() < 1e-12);
        if p.len() < 3 {
            return p;
        }
        let cross = |o: &Vector2<f64>, a: &Vector2<f64>, b: &Vector2<f64>| (a - o).perp(&(b - o));
        let mut h: Vec<Vector2<f64>> = Vec::new();
        for pass in 0..2 {
            let start = h.len();
            let iter: Box<dyn Iterator<Item = &Vector2<f64>>> = if pass == 0 {
                Box::new(p.iter())
            } else {
                Box::new(p.iter().rev())
            };
            for q in iter {
                while h.len() >= start + 2 && cross(&h[h.len() - 2], &h[h.len() - 1], q) <= 1e-18 {
                    h.pop();
                }
                h.push(*q);
            }
            h.pop();
        }
        h
    }

    pub fn circle(center: Vector2<f64>, radius: f64, spacing: f64) -> Vec<Vector2<f64>> {
        let n = ((2.0 * std::f64::consts::PI * radius / (0.5 * spacing)).ceil() as usize).max(32);
        (0..n)
            .map(|k| {
                let t = 2.0 * std::f64::consts::PI * k as f64 / n as f64;
                center + Vector2::new(t.cos(), t.sin()) * radius
            })
            .collect()
    }

    pub fn boxed(half: &Vector3<f64>, origin: &Isometry3<f64>) -> Vec<Vector2<f64>> {
        let mut pts = Vec::new();
        let corner = |i: usize| {
            (origin
                * Point3::new(
                    if i & 1 == 0 { -half.x } else { half.x },
                    if i & 2 == 0 { -half.y } else { half.y },
                    if i & 4 == 0 { -half.z } else { half.z },
                ))
            .coords
        };
        for i in 0..8usize {
            for bit in [1usize, 2, 4] {
                let j = i | bit;
                if j == i {
                    continue;
                }
                let (a, b) = (corner(i), corner(j));
                if (a.z <= 0.0 && b.z >= 0.0) || (a.z >= 0.0 && b.z <= 0.0) {
                    let s = if (b.z - a.z).abs() > 1e-15 {
                        -a.z / (b.z - a.z)
                    } else {
                        0.0
                    };
                    let p = a + (b - a) * s;
                    pts.push(Vector2::new(p.x, p.y));
                }
            }
        }
        hull(pts)
    }

    /// A cylinder (capsule when `caps`) of axis z in `origin`, cut by z = 0.
    pub fn cylinder(
        radius: f64,
        length: f64,
        caps: bool,
        origin: &Isometry3<f64>,
        spacing: f64,
        what: &str,
    ) -> Result<Vec<Vector2<f64>>> {
        let axis = origin.rotation * Vector3::z();
        let c = origin.translation.vector;
        if axis.z.abs() > 1.0 - 1e-9 {
            // Axis across the plane: a circle if the plane meets the body.
            let half = length / 2.0;
            let rho = if c.z.abs() <= half {
                radius
            } else if caps && c.z.abs() < half + radius {
                let d = c.z.abs() - half;
                (radius * radius - d * d).sqrt()
            } else {
                return Ok(Vec::new());
            };
            return Ok(circle(c.xy(), rho, spacing));
        }
        if axis.z.abs() < 1e-9 {
            // Axis in the plane: a rectangle (a stadium for a capsule).
            if c.z.abs() >= radius {
                return Ok(Vec::new());
            }
            let w = (radius * radius - c.z * c.z).sqrt();
            let u = axis.xy().normalize();
            let v = Vector2::new(-u.y, u.x);
            let (c2, h) = (c.xy(), length / 2.0);
            if !caps {
                return Ok(vec![
                    c2 - u * h - v * w,
                    c2 + u * h - v * w,
                    c2 + u * h + v * w,
                    c2 - u * h + v * w,
                ]);
            }
            let n = ((std::f64::consts::PI * w / (0.5 * spacing)).ceil() as usize).max(16);
            let mut out = Vec::new();
            for (end, sign) in [(c2 + u * h, 1.0), (c2 - u * h, -1.0)] {
                for k in 0..=n {
                    let t =
                        -std::f64::consts::FRAC_PI_2 + std::f64::consts::PI * k as f64 / n as f64;
                    out.push(end + (u * t.cos() + v * t.sin()) * (w * sign));
                }
            }
            return Ok(out);
        }
        Err(Error::InvalidArgument {
            what: what.to_string(),
            expected: "a cylinder or capsule whose axis is along or across the plane of motion"
                .into(),
            got: format!(
                "an axis at {:.1} deg to the plane (its section is an ellipse)",
                axis.z.asin().to_degrees()
            ),
        })
    }

    /// Slices a mesh with z = 0 and chains the segments into closed loops.
    pub fn mesh(m: &TriMesh, origin: &Isometry3<f64>) -> Vec<Vec<Vector2<f64>>> {
        let v: Vec<Vector3<f64>> = m
            .vertices
            .iter()
            .map(|p| (origin * Point3::from(*p)).coords)
            .collect();
        let key = |p: &Vector2<f64>| ((p.x * 1e9).round() as i64, (p.y * 1e9).round() as i64);
        let mut next: std::collections::HashMap<(i64, i64), Vector2<f64>> =
            std::collections::HashMap::new();
        for t in &m.triangles {
            let p = t.map(|k| v[k as usize]);
            let mut cut = Vec::new();
            for e in 0..3 {
                let (a, b) = (p[e], p[(e + 1) % 3]);
                if (a.z < 0.0) != (b.z < 0.0) {
                    let s = -a.z / (b.z - a.z);
                    let q = a + (b - a) * s;
                    cut.push(Vector2::new(q.x, q.y));
                }
            }
            if cut.len() == 2 {
                // Orient so the outside is on the right: the face normal's in-plane part.
                let n = (p[1] - p[0]).cross(&(p[2] - p[0]));
                let d = cut[1] - cut[0];
                let (a, b) = if Vector2::new(d.y, -d.x).dot(&n.xy()) >= 0.0 {
                    (cut[0], cut[1])
                } else {
                    (cut[1], cut[0])
                };
                next.insert(key(&a), b);
            }
        }
        let mut loops = Vec::new();
        while let Some((&k0, _)) = next.iter().next() {
            let mut lp = Vec::new();
            let mut k = k0;
            while let Some(b) = next.remove(&k) {
                lp.push(b);
                k = key(&b);
                if k == k0 {
                    break;
                }
            }
            if lp.len() >= 3 {
                lp.rotate_right(1);
                loops.push(lp);
            }
        }
        loops
    }
}

impl Surface {
    /// The outline of `link`'s collision geometry cut by the plane of motion,
    /// the link frame's `z = 0` plane, as closed planar outlines (one or more
    /// per element; circles are polygons with edges of half the spacing).
    /// For planar mechanisms whose links move in their x-y plane.
    pub fn planar_from_link(model: &Model, link: LinkId, spacing: Option<f64>) -> Result<Surface> {
        let l = with_collisions(model, link)?;
        let mut loops: Vec<(Vec<Vector2<f64>>, u32)> = Vec::new();
        let h_guess = spacing.unwrap_or(1e-3);
        if !(h_guess > 0.0 && h_guess.is_finite()) {
            return Err(Error::InvalidArgument {
                what: "spacing".into(),
                expected: "a positive length".into(),
                got: format!("{h_guess}"),
            });
        }
        // The outline's samples, before the circles are cut at half the
        // spacing: a few per spacing along each primitive's extent.
        let extent: f64 = l
            .collisions
            .iter()
            .map(|c| match &c.shape {
                CollisionShape::Box { size } => 2.0 * (size.x + size.y + size.z),
                CollisionShape::Sphere { radius } => 2.0 * std::f64::consts::PI * radius,
                CollisionShape::Cylinder { radius, length }
                | CollisionShape::Capsule { radius, length } => {
                    2.0 * (std::f64::consts::PI * radius + length)
                }
                CollisionShape::Mesh { .. } => 0.0,
            })
            .sum();
        crate::limits::check(
            crate::limits::samples(&format!("spacing {h_guess}")),
            4.0 * extent / h_guess,
        )?;
        for (i, c) in l.collisions.iter().enumerate() {
            let what = format!("link '{}' collision {i}", l.name);
            let e = i as u32;
            match &c.shape {
                CollisionShape::Box { size } => {
                    loops.push((section::boxed(&(size / 2.0), &c.origin), e))
                }
                CollisionShape::Sphere { radius } => {
                    let z = c.origin.translation.vector.z;
                    if z.abs() < *radius {
                        loops.push((
                            section::circle(
                                c.origin.translation.vector.xy(),
                                (radius * radius - z * z).sqrt(),
                                h_guess,
                            ),
                            e,
                        ));
                    }
                }
                CollisionShape::Cylinder { radius, length } => loops.push((
                    section::cylinder(*radius, *length, false, &c.origin, h_guess, &what)?,
                    e,
                )),
                CollisionShape::Capsule { radius, length } => loops.push((
                    section::cylinder(*radius, *length, true, &c.origin, h_guess, &what)?,
                    e,
                )),
                CollisionShape::Mesh { filename, scale } => {
                    let mesh = load_mesh(&model.resolve_mesh(&l.name, filename)?, scale)?;
                    for lp in section::mesh(&mesh, &c.origin) {
                        loops.push((lp, e));
                    }
                }
            }
        }
        loops.retain(|(p, _)| p.len() >= 3);
        if loops.is_empty() {
            return Err(Error::InvalidArgument {
                what: format!("link '{}'", l.name),
                expected: "collision geometry that meets the plane z = 0 of the link frame".into(),
                got: "no cross-section".into(),
            });
        }
        let mut b = SurfaceBuilder::default();
        let total: f64 = loops
            .iter()
            .map(|(p, _)| {
                (0..p.len())
                    .map(|i| (p[(i + 1) % p.len()] - p[i]).norm())
                    .sum::<f64>()
            })
            .sum();
        b.spacing = spacing.unwrap_or(total / 400.0);
        for (p, e) in &loops {
            add_outline(&mut b, p, true, *e)?;
        }
        b.finish()
    }
}
