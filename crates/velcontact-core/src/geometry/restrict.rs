//! Restricting a surface to the part expected to make contact (the
//! paper's set `B`).

use std::collections::HashMap;

use nalgebra::Vector3;

use super::surface::{SampleKind, Surface};
use super::surface_builder::SurfaceBuilder;
use crate::{Error, Result};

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

impl Surface {
    /// The part of the surface that `r` keeps (the paper's set `B`).
    pub fn restrict(&self, r: &Restriction) -> Result<Surface> {
        if let Restriction::Mask(m) = r {
            if m.len() != self.len() {
                return Err(Error::dim(
                    "mask",
                    format!("{} entries, one per sample", self.len()),
                    m.len(),
                ));
            }
        }
        if let Restriction::NormalCone { axis, half_angle } = r {
            if axis.norm() < 1e-12 || !half_angle.is_finite() {
                return Err(Error::InvalidArgument {
                    what: "normal_cone".into(),
                    expected: "a non-zero axis and a finite angle".into(),
                    got: format!("{axis:?}, {half_angle}"),
                });
            }
        }
        let mut b = SurfaceBuilder {
            spacing: self.spacing,
            degenerate_triangles: self.stats.degenerate_triangles,
            ..Default::default()
        };
        let mut kept_observable = Vec::new();
        for i in 0..self.len() {
            let keep = match r {
                Restriction::Mask(m) => m[i],
                _ => self
                    .cone_normals(i)
                    .iter()
                    .any(|n| r.keeps(&self.points[i], n, self.elements[i])),
            };
            if !keep {
                continue;
            }
            kept_observable.push((self.points[i], self.observable[i]));
            if self.kinds[i] == SampleKind::Face {
                b.face(
                    self.points[i],
                    self.normals[i],
                    self.weights[i],
                    self.elements[i],
                );
            } else {
                b.cone(
                    self.points[i],
                    self.cone_normals(i),
                    self.weights[i],
                    self.elements[i],
                );
            }
        }
        b.pieces = match r {
            Restriction::Mask(_) => Vec::new(),
            Restriction::Elements(list) => self
                .pieces
                .iter()
                .filter(|p| list.contains(&p.element()))
                .cloned()
                .collect(),
            _ => self.pieces.clone(),
        };
        let mut s = b.finish()?;
        s.clip = self.clip.clone();
        if !matches!(r, Restriction::Mask(_)) {
            s.clip.push(r.clone());
        }
        s.exact_available = self.exact_available && !matches!(r, Restriction::Mask(_));
        s.motion = self.motion.clone();
        // Carry observability over (samples were re-sorted: match by position).
        let lookup: HashMap<[u64; 3], bool> = kept_observable
            .iter()
            .map(|(c, o)| ([c.x.to_bits(), c.y.to_bits(), c.z.to_bits()], *o))
            .collect();
        for i in 0..s.len() {
            let c = s.points[i];
            s.observable[i] = *lookup
                .get(&[c.x.to_bits(), c.y.to_bits(), c.z.to_bits()])
                .unwrap_or(&true);
        }
        s.stats.unobservable = s.observable.iter().filter(|o| !**o).count();
        Ok(s)
    }
}
