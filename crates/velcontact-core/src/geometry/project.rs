//! The closest point of a surface to a point: exact, piece by piece.

use nalgebra::{Point3, Vector3};

use super::Piece;
use super::surface::Surface;
use crate::{Error, Result};

/// Most face pieces a [`SurfaceProjector`] takes: it tests every piece per
/// query, which suits primitive shapes and small meshes.
pub const MAX_PROJECTION_PIECES: usize = 4096;

/// Projects points onto a surface (link frame): the closest point over its
/// faces (triangles, disks, cylinder sides, spheres and capsule caps, and
/// the segments of a planar outline). Edges and rims need no test of their
/// own: they bound the faces. Restrictions of the surface are not applied.
#[derive(Clone, Debug)]
pub struct SurfaceProjector {
    faces: Vec<Piece>,
}

impl SurfaceProjector {
    /// A projector over `surface`'s exact pieces. Errors when the surface
    /// has none (a surface of bare samples) or more than
    /// [`MAX_PROJECTION_PIECES`] faces.
    pub fn new(surface: &Surface) -> Result<Self> {
        let faces: Vec<Piece> = surface
            .pieces()
            .iter()
            .filter(|p| !matches!(p, Piece::Edge { .. } | Piece::Rim { .. }))
            .cloned()
            .collect();
        if faces.is_empty() {
            return Err(Error::InvalidArgument {
                what: "surface".into(),
                expected: "exact pieces (a surface sampled from shapes or meshes) to project onto"
                    .into(),
                got: "bare samples".into(),
            });
        }
        if faces.len() > MAX_PROJECTION_PIECES {
            return Err(Error::InvalidArgument {
                what: "surface".into(),
                expected: format!(
                    "at most {MAX_PROJECTION_PIECES} faces to project onto (each query tests them all)"
                ),
                got: format!("{} faces", faces.len()),
            });
        }
        Ok(Self { faces })
    }

    /// The point of the surface closest to `p` (both in the link frame, m).
    pub fn closest_point(&self, p: &Vector3<f64>) -> Vector3<f64> {
        self.closest(p).0
    }

    /// The closest point of the surface to `p` when it lies inside a face,
    /// `p` being off it along the face's normal; `None` when it lies on a
    /// convex edge, rim or corner. Projecting a cloud onto edges would
    /// squeeze the whole wedge of space around an edge onto it.
    pub fn closest_point_on_face(&self, p: &Vector3<f64>) -> Option<Vector3<f64>> {
        let (q, n) = self.closest(p);
        let d = p - q;
        let off = d - n * d.dot(&n);
        (off.norm() <= 1e-9 * (d.norm() + 1e-6)).then_some(q)
    }

    /// The closest point and the face normal there.
    fn closest(&self, p: &Vector3<f64>) -> (Vector3<f64>, Vector3<f64>) {
        let mut best = (f64::INFINITY, *p, Vector3::z());
        for (q, n) in self.faces.iter().filter_map(|f| closest_on_piece(f, p)) {
            let d = (q - p).norm_squared();
            if d < best.0 {
                best = (d, q, n);
            }
        }
        (best.1, best.2)
    }
}

/// The closest point of one face piece to `p`, and the piece's outward
/// normal there; `None` for edges and rims, which bound faces.
fn closest_on_piece(piece: &Piece, p: &Vector3<f64>) -> Option<(Vector3<f64>, Vector3<f64>)> {
    Some(match piece {
        Piece::Triangle {
            vertices, normal, ..
        } => (closest_on_triangle(p, vertices), *normal),
        Piece::Segment { ends, normal, .. } => (closest_on_segment(p, &ends[0], &ends[1]), *normal),
        Piece::Disk {
            center,
            normal,
            radius,
            ..
        } => {
            let q = p - center;
            let inplane = q - normal * q.dot(normal);
            let r = inplane.norm();
            let q = if r <= *radius {
                center + inplane
            } else {
                center + inplane * (radius / r)
            };
            (q, *normal)
        }
        Piece::CylinderSide {
            pose,
            radius,
            length,
            ..
        } => {
            let q = pose.inverse_transform_point(&Point3::from(*p));
            let r = q.x.hypot(q.y);
            let (cx, cy) = if r > 1e-300 {
                (q.x / r, q.y / r)
            } else {
                (1.0, 0.0)
            };
            let z = q.z.clamp(-0.5 * length, 0.5 * length);
            (
                (pose * Point3::new(radius * cx, radius * cy, z)).coords,
                pose.rotation * Vector3::new(cx, cy, 0.0),
            )
        }
        Piece::Sphere {
            center,
            radius,
            axis,
            ..
        } => {
            let d = p - center;
            let r = d.norm();
            let mut n = if r > 1e-300 { d / r } else { Vector3::x() };
            if let Some(a) = axis {
                // A cap: directions behind it land on its rim.
                if n.dot(a) < 0.0 {
                    let perp = n - a * n.dot(a);
                    let l = perp.norm();
                    n = if l > 1e-300 {
                        perp / l
                    } else {
                        a.cross(&if a.x.abs() < 0.9 {
                            Vector3::x()
                        } else {
                            Vector3::y()
                        })
                        .normalize()
                    };
                }
            }
            (center + n * *radius, n)
        }
        Piece::Edge { .. } | Piece::Rim { .. } => return None,
    })
}

fn closest_on_segment(p: &Vector3<f64>, a: &Vector3<f64>, b: &Vector3<f64>) -> Vector3<f64> {
    let d = b - a;
    let l2 = d.norm_squared();
    if l2 <= 0.0 {
        return *a;
    }
    a + d * ((p - a).dot(&d) / l2).clamp(0.0, 1.0)
}

/// Ericson, *Real-Time Collision Detection*, 5.1.5: the closest point of
/// triangle `abc` to `p`, by the Voronoi region `p` falls in.
fn closest_on_triangle(p: &Vector3<f64>, t: &[Vector3<f64>; 3]) -> Vector3<f64> {
    let (a, b, c) = (t[0], t[1], t[2]);
    let (ab, ac, ap) = (b - a, c - a, p - a);
    let (d1, d2) = (ab.dot(&ap), ac.dot(&ap));
    if d1 <= 0.0 && d2 <= 0.0 {
        return a;
    }
    let bp = p - b;
    let (d3, d4) = (ab.dot(&bp), ac.dot(&bp));
    if d3 >= 0.0 && d4 <= d3 {
        return b;
    }
    let vc = d1 * d4 - d3 * d2;
    if vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0 {
        return a + ab * (d1 / (d1 - d3));
    }
    let cp = p - c;
    let (d5, d6) = (ab.dot(&cp), ac.dot(&cp));
    if d6 >= 0.0 && d5 <= d6 {
        return c;
    }
    let vb = d5 * d2 - d1 * d6;
    if vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0 {
        return a + ac * (d2 / (d2 - d6));
    }
    let va = d3 * d6 - d5 * d4;
    if va <= 0.0 && d4 - d3 >= 0.0 && d5 - d6 >= 0.0 {
        return b + (c - b) * ((d4 - d3) / ((d4 - d3) + (d5 - d6)));
    }
    let den = 1.0 / (va + vb + vc);
    a + ab * (vb * den) + ac * (vc * den)
}
