//! Restricting a surface to the part expected to make contact (the
//! paper's set `B`).

use std::collections::HashMap;

use super::restriction::Restriction;
use super::surface::{SampleKind, Surface};
use super::surface_builder::SurfaceBuilder;
use crate::{Error, Result};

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
