//! Collecting a link's samples and sorting them into a [`Surface`].

use std::sync::OnceLock;

use nalgebra::Vector3;

use super::cones::ConeTable;
use super::face_blocks::FaceBlocks;
use super::motion_span::MotionSpan;
use super::piece_rows::PieceRows;
use super::pieces::Piece;
use super::surface::{SampleKind, Surface, SurfaceStats};
use crate::spatial::normal_velocity_row;
use crate::{Error, Result};

/// Collects samples before they are sorted into a [`Surface`].
#[derive(Default)]
pub(crate) struct SurfaceBuilder {
    pub points: Vec<Vector3<f64>>,
    pub normals: Vec<Vector3<f64>>,
    pub weights: Vec<f64>,
    pub elements: Vec<u32>,
    pub kinds: Vec<SampleKind>,
    /// Cone normals per sample (empty for faces).
    pub cones: Vec<Vec<Vector3<f64>>>,
    pub pieces: Vec<Piece>,
    pub spacing: f64,
    pub degenerate_triangles: usize,
}

impl SurfaceBuilder {
    pub fn face(&mut self, c: Vector3<f64>, n: Vector3<f64>, weight: f64, element: u32) {
        self.points.push(c);
        self.normals.push(n);
        self.weights.push(weight);
        self.elements.push(element);
        self.kinds.push(SampleKind::Face);
        self.cones.push(Vec::new());
    }

    pub fn cone(&mut self, c: Vector3<f64>, normals: &[Vector3<f64>], weight: f64, element: u32) {
        let mean = normals.iter().sum::<Vector3<f64>>();
        let n = if mean.norm() > 1e-12 {
            mean.normalize()
        } else {
            normals[0]
        };
        self.points.push(c);
        self.normals.push(n);
        self.weights.push(weight);
        self.elements.push(element);
        self.kinds.push(if normals.len() == 2 {
            SampleKind::Edge
        } else {
            SampleKind::Vertex
        });
        self.cones.push(normals.to_vec());
    }

    /// Sorts, precomputes rows and block bounds.
    pub fn finish(self) -> Result<Surface> {
        let n = self.points.len();
        if n == 0 {
            return Err(Error::InvalidArgument {
                what: "surface".into(),
                expected: "at least one sample".into(),
                got: "none (no collision geometry, or a restriction that keeps nothing)".into(),
            });
        }
        for (i, (c, nn)) in self.points.iter().zip(&self.normals).enumerate() {
            if !c.iter().chain(nn.iter()).all(|v| v.is_finite()) {
                return Err(Error::NonFinite {
                    what: format!("surface sample {i}"),
                    index: i,
                    value: f64::NAN,
                });
            }
        }
        let (mut lo, mut hi) = (
            Vector3::repeat(f64::INFINITY),
            Vector3::repeat(f64::NEG_INFINITY),
        );
        for c in &self.points {
            lo = lo.inf(c);
            hi = hi.sup(c);
        }
        let ext = (hi - lo).max().max(1e-12);
        let morton = |c: &Vector3<f64>| -> u64 {
            let q = |x: f64, l: f64| (((x - l) / ext) * 2_097_151.0).clamp(0.0, 2_097_151.0) as u64;
            let spread = |mut v: u64| {
                v &= 0x1f_ffff;
                v = (v | v << 32) & 0x1f_0000_0000_ffff;
                v = (v | v << 16) & 0x1f_0000_ff00_00ff;
                v = (v | v << 8) & 0x100f_00f0_0f00_f00f;
                v = (v | v << 4) & 0x10c3_0c30_c30c_30c3;
                (v | v << 2) & 0x1249_2492_4924_9249
            };
            spread(q(c.x, lo.x)) | spread(q(c.y, lo.y)) << 1 | spread(q(c.z, lo.z)) << 2
        };
        // The side of the cube its normal points to (the normal's largest
        // component and its sign): a block of samples then lies on one side,
        // where the rows' normal parts are close, and its bounds are tight.
        // Position alone mixes the faces of a thin link (all four long faces
        // of a 2 cm bar fall in one Morton cell), and no block could be
        // skipped.
        let side = |n: &Vector3<f64>| -> u8 {
            let k = n.iamax();
            2 * k as u8 + u8::from(n[k] < 0.0)
        };
        let mut order: Vec<usize> = (0..n).collect();
        let keys: Vec<(bool, u8, u64)> = (0..n)
            .map(|i| {
                (
                    self.kinds[i] != SampleKind::Face,
                    side(&self.normals[i]),
                    morton(&self.points[i]),
                )
            })
            .collect();
        order.sort_by_key(|&i| keys[i]);
        let num_faces = order
            .iter()
            .take_while(|&&i| self.kinds[i] == SampleKind::Face)
            .count();
        let mut s = Surface {
            points: Vec::with_capacity(n),
            normals: Vec::with_capacity(n),
            rows: Default::default(),
            weights: Vec::with_capacity(n),
            elements: Vec::with_capacity(n),
            kinds: Vec::with_capacity(n),
            num_faces,
            cones: ConeTable::new(),
            observable: vec![true; n],
            motion: MotionSpan::all(),
            pieces: self.pieces,
            piece_rows: PieceRows::default(),
            clip: Vec::new(),
            exact_available: true,
            spacing: self.spacing,
            radius: 0.0,
            face_blocks: FaceBlocks::default(),
            neighbors: OnceLock::new(),
            stats: SurfaceStats {
                degenerate_triangles: self.degenerate_triangles,
                unobservable: 0,
            },
        };
        for &i in &order {
            let (c, nn) = (self.points[i], self.normals[i]);
            s.points.push(c);
            s.normals.push(nn);
            let a = normal_velocity_row(&c, &nn);
            for k in 0..6 {
                s.rows[k].push(a[k]);
            }
            s.weights.push(self.weights[i]);
            s.elements.push(self.elements[i]);
            s.kinds.push(self.kinds[i]);
            s.radius = s.radius.max(c.norm());
            if self.kinds[i] != SampleKind::Face {
                for m in &self.cones[i] {
                    s.cones.rows.push(normal_velocity_row(&c, m));
                    s.cones.normals.push(*m);
                }
                s.cones.start.push(s.cones.rows.len() as u32);
            }
        }
        if s.spacing <= 0.0 {
            let area: f64 = s.weights[..num_faces].iter().sum();
            s.spacing = if num_faces > 0 && area > 0.0 {
                (area / num_faces as f64).sqrt()
            } else {
                ext / (n as f64).sqrt()
            };
        }
        s.build_blocks();
        s.build_cone_cols();
        s.build_piece_rows();
        Ok(s)
    }
}

impl Surface {
    /// A surface from given samples (link frame): points `(k, 3)` and outward
    /// normals (normalized here), each standing for `weight` m^2.
    pub fn from_samples(points: &[Vector3<f64>], normals: &[Vector3<f64>]) -> Result<Surface> {
        if points.len() != normals.len() {
            return Err(Error::dim(
                "normals",
                format!("{} normals, one per point", points.len()),
                format!("{}", normals.len()),
            ));
        }
        let mut b = SurfaceBuilder::default();
        for (i, (c, n)) in points.iter().zip(normals).enumerate() {
            crate::error::check_finite("points", c.as_slice()).map_err(|_| Error::NonFinite {
                what: format!("points[{i}]"),
                index: i,
                value: f64::NAN,
            })?;
            let len = n.norm();
            if !len.is_finite() || len < 1e-12 {
                return Err(Error::InvalidArgument {
                    what: format!("normals[{i}]"),
                    expected: "a non-zero finite normal".into(),
                    got: format!("{n:?}"),
                });
            }
            b.face(*c, n / len, 0.0, u32::MAX);
        }
        let mut s = b.finish()?;
        s.exact_available = false;
        Ok(s)
    }
}
