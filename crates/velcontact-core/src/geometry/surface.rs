//! The [`Surface`] type: structure-of-arrays samples with normal cones.

use std::sync::OnceLock;

use nalgebra::{Vector3, Vector6};

use super::cones::ConeTable;
use super::face_blocks::{FaceBlocks, LiveBlocks};
use super::motion_span::MotionSpan;
use super::piece_rows::PieceRows;
use super::pieces::Piece;
use super::restriction::Restriction;

/// What a sample stands for.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum SampleKind {
    /// A point of a smooth face: one normal.
    Face,
    /// A point of a convex edge: a cone (arc) of two normals.
    Edge,
    /// A convex corner: a cone of three or more normals.
    Vertex,
}

/// Counts gathered while building a surface.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct SurfaceStats {
    /// Mesh triangles skipped because their area was (near) zero.
    pub degenerate_triangles: usize,
    /// Samples whose normal velocity is zero for every motion the link can
    /// make (see [`Surface::mark_unobservable`]).
    pub unobservable: usize,
}

/// Samples of a link's surface in the link frame, structure of arrays.
///
/// Face samples come first (`0..num_faces()`), then edge and corner samples
/// with their cones of normals. Within each group samples are sorted by the
/// side of the cube their normal points to, then along a Morton curve, so
/// that consecutive samples are close in space and in normal, which the
/// block bounds of the candidate search rely on.
#[derive(Clone, Debug)]
pub struct Surface {
    pub(crate) points: Vec<Vector3<f64>>,
    pub(crate) normals: Vec<Vector3<f64>>,
    /// `a = [n; c x n]` per sample, one array per component.
    pub(crate) rows: [Vec<f64>; 6],
    pub(crate) weights: Vec<f64>,
    pub(crate) elements: Vec<u32>,
    pub(crate) kinds: Vec<SampleKind>,
    pub(crate) num_faces: usize,
    /// The bounds of the face rows, for skipping blocks of samples.
    pub(crate) face_blocks: FaceBlocks,
    /// The normal cones of the edge and corner samples (sample
    /// `num_faces + j` is cone `j`).
    pub(crate) cones: ConeTable,
    pub(crate) observable: Vec<bool>,
    /// The twists the link can have (all, until given).
    pub(crate) motion: MotionSpan,
    pub(crate) pieces: Vec<Piece>,
    /// The corner rows of the flat pieces, for skipping pieces without a
    /// zero set.
    pub(crate) piece_rows: PieceRows,
    pub(crate) clip: Vec<Restriction>,
    pub(crate) exact_available: bool,
    pub(crate) spacing: f64,
    pub(crate) radius: f64,
    /// Computed on first use; a clone carries them.
    pub(crate) neighbors: OnceLock<(Vec<u32>, Vec<u32>)>,
    pub(crate) stats: SurfaceStats,
}

impl Surface {
    /// Fills the cone table's columns, pairs, corner list and block bounds
    /// from its rows ([`ConeTable::build_columns`]).
    pub(crate) fn build_cone_cols(&mut self) {
        let ne = self.len() - self.num_faces;
        self.cones.build_columns(ne);
    }

    /// Rebuilds the bounds of the face rows.
    pub(crate) fn build_blocks(&mut self) {
        self.face_blocks = FaceBlocks::build(&self.rows, self.num_faces);
    }

    /// The ranges `start..end` of the blocks of face samples whose bounds
    /// of `a . V` reach into `(-eps, eps)` ([`FaceBlocks::live`]).
    #[inline(always)]
    pub(crate) fn live_blocks(&self, va: &[f64; 6], eps: f64) -> LiveBlocks<'_> {
        self.face_blocks.live(va, eps)
    }

    /// Number of samples.
    pub fn len(&self) -> usize {
        self.points.len()
    }

    /// Whether the surface has no samples (never true for a built surface).
    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }

    /// Number of face samples; they are the first `num_faces()` samples.
    pub fn num_faces(&self) -> usize {
        self.num_faces
    }

    /// Sample points in the link frame (m).
    pub fn points(&self) -> &[Vector3<f64>] {
        &self.points
    }

    /// Outward unit normals; for edge and corner samples the normalized mean
    /// of their cone.
    pub fn normals(&self) -> &[Vector3<f64>] {
        &self.normals
    }

    /// The row `a_i = [n_i; c_i x n_i]` of sample `i`.
    pub fn row(&self, i: usize) -> Vector6<f64> {
        Vector6::from_fn(|k, _| self.rows[k][i])
    }

    /// Area (faces, m^2) or length (edges, m) each sample stands for; zero
    /// for corners and for surfaces made from bare samples.
    pub fn weights(&self) -> &[f64] {
        &self.weights
    }

    /// Collision element per sample (`u32::MAX` when not from a URDF).
    pub fn elements(&self) -> &[u32] {
        &self.elements
    }

    /// Kind per sample.
    pub fn kinds(&self) -> &[SampleKind] {
        &self.kinds
    }

    /// The cone normals of sample `i` (one normal for a face sample).
    pub fn cone_normals(&self, i: usize) -> &[Vector3<f64>] {
        if i < self.num_faces {
            std::slice::from_ref(&self.normals[i])
        } else {
            let j = i - self.num_faces;
            &self.cones.normals[self.cones.start[j] as usize..self.cones.start[j + 1] as usize]
        }
    }

    /// Whether each sample can be seen by the motion (see
    /// [`Surface::mark_unobservable`]).
    pub fn observable(&self) -> &[bool] {
        &self.observable
    }

    /// The exact pieces of the surface.
    pub fn pieces(&self) -> &[Piece] {
        &self.pieces
    }

    /// Whether exact zero sets can be extracted (false for bare samples or
    /// after a mask restriction).
    pub fn exact_available(&self) -> bool {
        self.exact_available && !self.pieces.is_empty()
    }

    /// Nominal distance between neighbouring samples (m).
    pub fn spacing(&self) -> f64 {
        self.spacing
    }

    /// Largest distance of a sample from the link origin (m).
    pub fn radius(&self) -> f64 {
        self.radius
    }

    /// Build counts.
    pub fn stats(&self) -> SurfaceStats {
        self.stats
    }

    /// The restrictions the surface was cut by; zero-set points are filtered
    /// by them.
    pub fn clip(&self) -> &[Restriction] {
        &self.clip
    }
}
