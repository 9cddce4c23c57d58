//! [`Restriction`]: the part of a surface expected to make contact (the
//! paper's set `B`).

use nalgebra::Vector3;

/// A restriction of a surface to the part expected to make contact (the
/// paper's set `B`).
#[derive(Clone, Debug, PartialEq)]
pub enum Restriction {
    /// Keep points inside the axis-aligned box `[min, max]` of the link frame.
    Box {
        /// Lower corner (m).
        min: Vector3<f64>,
        /// Upper corner (m).
        max: Vector3<f64>,
    },
    /// Keep points with a normal within `half_angle` (rad) of `axis`.
    NormalCone {
        /// Cone axis (any length > 0).
        axis: Vector3<f64>,
        /// Half angle (rad).
        half_angle: f64,
    },
    /// Keep points of these collision elements.
    Elements(Vec<u32>),
    /// Keep the samples whose mask entry is true (one per sample). The exact
    /// geometry cannot follow an arbitrary mask, so exact zero sets are not
    /// available on the result.
    Mask(Vec<bool>),
}

impl Restriction {
    /// Whether the point `c` with unit normal `n` of element `e` is kept
    /// (always true for [`Restriction::Mask`], which acts per sample).
    pub fn keeps(&self, c: &Vector3<f64>, n: &Vector3<f64>, e: u32) -> bool {
        match self {
            Restriction::Box { min, max } => (0..3).all(|k| c[k] >= min[k] && c[k] <= max[k]),
            Restriction::NormalCone { axis, half_angle } => {
                n.dot(axis) >= axis.norm() * half_angle.cos() - 1e-12
            }
            Restriction::Elements(list) => list.contains(&e),
            Restriction::Mask(_) => true,
        }
    }
}
