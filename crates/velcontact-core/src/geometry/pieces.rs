//! The exact geometry of a surface, piece by piece, in the link frame.

use nalgebra::{Isometry3, Vector3};

/// One piece of a link's surface, in the link frame (m). Each piece knows
/// its collision element (`element`, the index in the link's `<collision>`
/// list, or `u32::MAX` for surfaces not built from a URDF).
#[derive(Clone, Debug, PartialEq)]
pub enum Piece {
    /// A flat triangle with outward unit normal `normal`.
    Triangle {
        /// Corners, counter-clockwise seen from outside.
        vertices: [Vector3<f64>; 3],
        /// Outward unit normal.
        normal: Vector3<f64>,
        /// Collision element.
        element: u32,
    },
    /// A segment of a planar outline (in the link's x-y plane) with
    /// in-plane outward unit normal.
    Segment {
        /// End points.
        ends: [Vector3<f64>; 2],
        /// Outward unit normal (z = 0).
        normal: Vector3<f64>,
        /// Collision element.
        element: u32,
    },
    /// A convex edge where faces with outward normals `normals` meet.
    Edge {
        /// End points.
        ends: [Vector3<f64>; 2],
        /// The normals of the two faces that meet.
        normals: [Vector3<f64>; 2],
        /// Collision element.
        element: u32,
    },
    /// A sphere, or the hemisphere `n . axis >= 0` of one when `axis` is set.
    Sphere {
        /// Centre.
        center: Vector3<f64>,
        /// Radius.
        radius: f64,
        /// For a capsule's cap: the unit axis the cap bulges along.
        axis: Option<Vector3<f64>>,
        /// Collision element.
        element: u32,
    },
    /// The side of a cylinder of axis z in its own frame `pose`
    /// (`H_link,cylinder`), `|z| <= length / 2`.
    CylinderSide {
        /// `H_link,cylinder`.
        pose: Isometry3<f64>,
        /// Radius.
        radius: f64,
        /// Length along the cylinder's z.
        length: f64,
        /// Collision element.
        element: u32,
    },
    /// A flat disk (a cylinder's cap) with outward normal `normal`.
    Disk {
        /// Centre.
        center: Vector3<f64>,
        /// Outward unit normal.
        normal: Vector3<f64>,
        /// Radius.
        radius: f64,
        /// Collision element.
        element: u32,
    },
    /// A convex circular rim where a cylinder's side meets a cap.
    Rim {
        /// `H_link,cylinder`.
        pose: Isometry3<f64>,
        /// Radius.
        radius: f64,
        /// Height of the rim in the cylinder frame (`+-length/2`).
        z: f64,
        /// Collision element.
        element: u32,
    },
}

impl Piece {
    /// The collision element the piece belongs to.
    pub fn element(&self) -> u32 {
        match self {
            Piece::Triangle { element, .. }
            | Piece::Segment { element, .. }
            | Piece::Edge { element, .. }
            | Piece::Sphere { element, .. }
            | Piece::CylinderSide { element, .. }
            | Piece::Disk { element, .. }
            | Piece::Rim { element, .. } => *element,
        }
    }

    /// The piece moved by `h` (`H_new,old`).
    pub fn transformed(&self, h: &Isometry3<f64>) -> Piece {
        let p = |v: &Vector3<f64>| (h * nalgebra::Point3::from(*v)).coords;
        let r = |v: &Vector3<f64>| h.rotation * v;
        match self {
            Piece::Triangle {
                vertices,
                normal,
                element,
            } => Piece::Triangle {
                vertices: vertices.map(|v| p(&v)),
                normal: r(normal),
                element: *element,
            },
            Piece::Segment {
                ends,
                normal,
                element,
            } => Piece::Segment {
                ends: ends.map(|v| p(&v)),
                normal: r(normal),
                element: *element,
            },
            Piece::Edge {
                ends,
                normals,
                element,
            } => Piece::Edge {
                ends: ends.map(|v| p(&v)),
                normals: normals.map(|v| r(&v)),
                element: *element,
            },
            Piece::Sphere {
                center,
                radius,
                axis,
                element,
            } => Piece::Sphere {
                center: p(center),
                radius: *radius,
                axis: axis.map(|a| r(&a)),
                element: *element,
            },
            Piece::CylinderSide {
                pose,
                radius,
                length,
                element,
            } => Piece::CylinderSide {
                pose: h * pose,
                radius: *radius,
                length: *length,
                element: *element,
            },
            Piece::Disk {
                center,
                normal,
                radius,
                element,
            } => Piece::Disk {
                center: p(center),
                normal: r(normal),
                radius: *radius,
                element: *element,
            },
            Piece::Rim {
                pose,
                radius,
                z,
                element,
            } => Piece::Rim {
                pose: h * pose,
                radius: *radius,
                z: *z,
                element: *element,
            },
        }
    }
}
