//! The [`Surface`] type: structure-of-arrays samples with normal cones.

use std::sync::OnceLock;

use nalgebra::{Vector3, Vector6};

use super::bounds::{BLOCK, Block, SUPER, block_live};
use super::cones::ConeTable;
use super::pieces::Piece;
use crate::spatial::normal_velocity_row;
use crate::{Error, Result};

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

/// The relative tolerance below which a normal velocity counts as
/// unobservable (see [`Surface::mark_unobservable`]): 1% of what the motion
/// gives other samples, the tracker's default noise on `c_n`, so a face
/// that a URDF's rounded or perturbed origins (up to 1e-3 rad) tilt into
/// the motion still counts as unobservable.
pub const OBSERVABLE_TOL: f64 = 1e-2;

/// Samples of a link's surface in the link frame, structure of arrays.
///
/// Face samples come first (`0..num_faces()`), then edge and corner samples
/// with their cones of normals. Within each group samples are sorted by the
/// side of the cube their normal points to, then along a Morton curve, so
/// that consecutive samples are close in space and in normal, which the
/// block bounds of the candidate search rely on.
#[derive(Debug)]
pub struct Surface {
    pub(crate) points: Vec<Vector3<f64>>,
    pub(crate) normals: Vec<Vector3<f64>>,
    /// `a = [n; c x n]` per sample, one array per component.
    pub(crate) rows: [Vec<f64>; 6],
    pub(crate) weights: Vec<f64>,
    pub(crate) elements: Vec<u32>,
    pub(crate) kinds: Vec<SampleKind>,
    pub(crate) num_faces: usize,
    /// The normal cones of the edge and corner samples (sample
    /// `num_faces + j` is cone `j`).
    pub(crate) cones: ConeTable,
    pub(crate) observable: Vec<bool>,
    /// Orthonormal basis of the twists the link can have, in the scaled
    /// coordinates `[v; R w]` (empty: all).
    pub(crate) motion_basis: Vec<Vector6<f64>>,
    /// The `R` of those coordinates (m).
    pub(crate) motion_scale: f64,
    pub(crate) pieces: Vec<Piece>,
    /// Rows `a = [n; c x n]` at the corners of the flat pieces (a
    /// triangle's three corners with its normal, an edge's two ends with
    /// each of its normals, a segment's two ends), one array per component:
    /// the zero-set extraction skips a piece whose rows' `a . V` all keep
    /// one sign, as `c_n` is affine over it.
    pub(crate) piece_cols: [Vec<f64>; 6],
    /// For piece `p`: its rows are `piece_start[p]..piece_start[p + 1]`
    /// (none for curved pieces, which are never skipped).
    pub(crate) piece_start: Vec<u32>,
    /// Whether piece `p` may be skipped so (not a triangle the motion cannot
    /// observe, which the extraction counts as degenerate).
    pub(crate) piece_skip: Vec<bool>,
    pub(crate) clip: Vec<Restriction>,
    pub(crate) exact_available: bool,
    pub(crate) spacing: f64,
    pub(crate) radius: f64,
    pub(crate) blocks: Vec<Block>,
    pub(crate) superblocks: Vec<Block>,
    /// `blocks` one array per bound (`lo` of component `k` at `k`, `hi` at
    /// `6 + k`), for testing a superblock's blocks in one vectorized pass.
    pub(crate) block_cols: [Vec<f64>; 12],
    pub(crate) neighbors: OnceLock<(Vec<u32>, Vec<u32>)>,
    pub(crate) stats: SurfaceStats,
}

impl Clone for Surface {
    fn clone(&self) -> Self {
        Self {
            points: self.points.clone(),
            normals: self.normals.clone(),
            rows: self.rows.clone(),
            weights: self.weights.clone(),
            elements: self.elements.clone(),
            kinds: self.kinds.clone(),
            num_faces: self.num_faces,
            cones: self.cones.clone(),
            observable: self.observable.clone(),
            motion_basis: self.motion_basis.clone(),
            motion_scale: self.motion_scale,
            pieces: self.pieces.clone(),
            piece_cols: self.piece_cols.clone(),
            piece_start: self.piece_start.clone(),
            piece_skip: self.piece_skip.clone(),
            clip: self.clip.clone(),
            exact_available: self.exact_available,
            spacing: self.spacing,
            radius: self.radius,
            blocks: self.blocks.clone(),
            superblocks: self.superblocks.clone(),
            block_cols: self.block_cols.clone(),
            neighbors: OnceLock::new(),
            stats: self.stats,
        }
    }
}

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
            motion_basis: Vec::new(),
            motion_scale: 1.0,
            pieces: self.pieces,
            piece_cols: Default::default(),
            piece_start: Vec::new(),
            piece_skip: Vec::new(),
            clip: Vec::new(),
            exact_available: true,
            spacing: self.spacing,
            radius: 0.0,
            blocks: Vec::new(),
            superblocks: Vec::new(),
            block_cols: Default::default(),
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

// A superblock's live blocks are bits of a `u32`.
const _: () = assert!(SUPER <= 32);

/// The live blocks of face samples, superblock by superblock (see
/// [`Surface::live_blocks`]).
pub(crate) struct LiveBlocks<'a> {
    s: &'a Surface,
    va: [f64; 6],
    eps: f64,
    next_super: usize,
    /// The first block of the current superblock, and its live blocks as
    /// bits.
    first: usize,
    mask: u32,
}

impl LiveBlocks<'_> {
    /// The live blocks among `b0..b1` (at most [`SUPER`]) as bits: the
    /// bounds of [`block_bound`], summed in its order, over the blocks'
    /// columns in a loop free of branches that the compiler vectorizes.
    #[inline(always)]
    fn mask(&self, b0: usize, b1: usize) -> u32 {
        let c = &self.s.block_cols;
        let (v, eps) = (&self.va, self.eps);
        let mut mask = 0u32;
        for j in b0..b1 {
            let (mut lo, mut hi) = (0.0, 0.0);
            for k in 0..6 {
                let (x, y) = (c[k][j] * v[k], c[6 + k][j] * v[k]);
                lo += if x < y { x } else { y };
                hi += if x < y { y } else { x };
            }
            mask |= u32::from((lo < eps) & (hi > -eps)) << (j - b0);
        }
        mask
    }
}

impl Iterator for LiveBlocks<'_> {
    type Item = (usize, usize);

    #[inline(always)]
    fn next(&mut self) -> Option<(usize, usize)> {
        while self.mask == 0 {
            let si = self.next_super;
            if si >= self.s.superblocks.len() {
                return None;
            }
            self.next_super += 1;
            if block_live(&self.s.superblocks[si], &self.va, self.eps) {
                self.first = si * SUPER;
                let end = (self.first + SUPER).min(self.s.blocks.len());
                self.mask = self.mask(self.first, end);
            }
        }
        let bi = self.first + self.mask.trailing_zeros() as usize;
        self.mask &= self.mask - 1;
        Some((bi * BLOCK, ((bi + 1) * BLOCK).min(self.s.num_faces)))
    }
}

impl Surface {
    /// Fills the cone table's columns, pairs, corner list and block bounds
    /// from its rows ([`ConeTable::build_columns`]).
    pub(crate) fn build_cone_cols(&mut self) {
        let ne = self.len() - self.num_faces;
        self.cones.build_columns(ne);
    }

    /// Fills `piece_cols`, `piece_start` and `piece_skip` from the pieces
    /// and the motion basis.
    pub(crate) fn build_piece_rows(&mut self) {
        let mut rows: Vec<Vector6<f64>> = Vec::new();
        let (mut start, mut skip) = (vec![0u32], Vec::with_capacity(self.pieces.len()));
        for piece in &self.pieces {
            let may = match piece {
                Piece::Triangle {
                    vertices, normal, ..
                } => {
                    rows.extend(vertices.iter().map(|c| normal_velocity_row(c, normal)));
                    let k = rows.len();
                    rows[k - 3..]
                        .iter()
                        .any(|a| self.row_observable(a, OBSERVABLE_TOL))
                }
                Piece::Edge { ends, normals, .. } => {
                    for n in normals {
                        rows.extend(ends.iter().map(|c| normal_velocity_row(c, n)));
                    }
                    true
                }
                Piece::Segment { ends, normal, .. } => {
                    rows.extend(ends.iter().map(|c| normal_velocity_row(c, normal)));
                    true
                }
                _ => false,
            };
            start.push(rows.len() as u32);
            skip.push(may);
        }
        for (k, col) in self.piece_cols.iter_mut().enumerate() {
            col.clear();
            col.extend(rows.iter().map(|a| a[k]));
        }
        self.piece_start = start;
        self.piece_skip = skip;
    }

    pub(crate) fn build_blocks(&mut self) {
        self.blocks.clear();
        for start in (0..self.num_faces).step_by(BLOCK) {
            let end = (start + BLOCK).min(self.num_faces);
            let mut b = Block {
                lo: [f64::INFINITY; 6],
                hi: [f64::NEG_INFINITY; 6],
            };
            for k in 0..6 {
                for &v in &self.rows[k][start..end] {
                    b.lo[k] = b.lo[k].min(v);
                    b.hi[k] = b.hi[k].max(v);
                }
            }
            self.blocks.push(b);
        }
        for k in 0..6 {
            self.block_cols[k] = self.blocks.iter().map(|b| b.lo[k]).collect();
            self.block_cols[6 + k] = self.blocks.iter().map(|b| b.hi[k]).collect();
        }
        self.superblocks = self
            .blocks
            .chunks(SUPER)
            .map(|c| {
                let mut u = Block {
                    lo: [f64::INFINITY; 6],
                    hi: [f64::NEG_INFINITY; 6],
                };
                for b in c {
                    for k in 0..6 {
                        u.lo[k] = u.lo[k].min(b.lo[k]);
                        u.hi[k] = u.hi[k].max(b.hi[k]);
                    }
                }
                u
            })
            .collect();
    }

    /// The ranges `start..end` of the blocks of face samples whose bounds
    /// of `a . V` reach into `(-eps, eps)`, skipping superblocks first. An
    /// iterator rather than a callback, so that the caller's kernel stays in
    /// the caller and is built with its target features; it inlines, so
    /// the test of a superblock's blocks is built with them too.
    #[inline(always)]
    pub(crate) fn live_blocks(&self, va: &[f64; 6], eps: f64) -> LiveBlocks<'_> {
        LiveBlocks {
            s: self,
            va: *va,
            eps,
            next_super: 0,
            first: 0,
            mask: 0,
        }
    }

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

    /// Marks as unobservable the samples whose normal velocity is
    /// negligible for every twist the link can have: with the twists
    /// (e.g. the Jacobian's columns) measured in point speed over the
    /// surface (`[v; R w]`, `R` the surface's radius), the directions of
    /// their span whose singular value is below `tol` of the largest are
    /// dropped (a joint axis that a URDF's rounded `rpy` tilts by 5e-5 rad
    /// adds such a direction, which no real motion uses), and a sample is
    /// unobservable when its row reaches less than `tol` of its own size
    /// over what is left: `|P a_s| <= tol |a_s|`, `a_s = [n; (c x n) / R]`.
    /// The test is relative, so it survives URDF rounding ([`OBSERVABLE_TOL`]
    /// is the default of every builder). A planar
    /// mechanism's faces parallel to the plane have `c_n = 0` for every
    /// motion; they carry no information and are kept out of estimates. At
    /// edges and corners the unobservable normals are dropped from the cone
    /// (a box edge between such a face and a side face acts like the side
    /// face). The basis is kept for the exact zero sets. Returns how many
    /// samples were marked.
    pub fn mark_unobservable(&mut self, twists: &[Vector6<f64>], tol: f64) -> usize {
        let r = self.radius.max(self.spacing).max(1e-12);
        // The span of the scaled twists: eigenvectors of sum t t^T.
        let mut gram = nalgebra::Matrix6::<f64>::zeros();
        for t in twists {
            let ts = Vector6::new(t[0], t[1], t[2], r * t[3], r * t[4], r * t[5]);
            gram += ts * ts.transpose();
        }
        let eig = gram.symmetric_eigen();
        let lmax = eig.eigenvalues.iter().copied().fold(0.0, f64::max);
        let mut basis: Vec<Vector6<f64>> = Vec::new();
        if lmax > 0.0 {
            for k in 0..6 {
                // Singular values are the eigenvalues' square roots.
                if eig.eigenvalues[k] > tol * tol * lmax {
                    basis.push(eig.eigenvectors.column(k).into_owned());
                }
            }
        }
        if basis.len() == 6 {
            basis.clear();
        }
        self.motion_basis = basis;
        self.motion_scale = r;
        let mut count = 0;
        for i in 0..self.num_faces {
            let seen = self.row_observable(&self.row(i), tol);
            self.observable[i] = seen;
            count += usize::from(!seen);
        }
        // Prune unobservable normals from the cones.
        let (mut start, mut rows, mut normals) = (vec![0u32], Vec::new(), Vec::new());
        for j in 0..self.len() - self.num_faces {
            let (a, b) = (
                self.cones.start[j] as usize,
                self.cones.start[j + 1] as usize,
            );
            let keep: Vec<usize> = (a..b)
                .filter(|&k| self.row_observable(&self.cones.rows[k], tol))
                .collect();
            let i = self.num_faces + j;
            if keep.is_empty() {
                self.observable[i] = false;
                count += 1;
                rows.extend_from_slice(&self.cones.rows[a..b]);
                normals.extend_from_slice(&self.cones.normals[a..b]);
            } else {
                self.observable[i] = true;
                rows.extend(keep.iter().map(|&k| self.cones.rows[k]));
                normals.extend(keep.iter().map(|&k| self.cones.normals[k]));
            }
            start.push(rows.len() as u32);
        }
        self.cones.start = start;
        self.cones.rows = rows;
        self.cones.normals = normals;
        self.build_cone_cols();
        self.build_piece_rows();
        self.stats.unobservable = count;
        count
    }

    /// The unit normal of the plane the link moves in, when every twist it
    /// can have (the span [`Surface::mark_unobservable`] kept) is planar:
    /// its angular parts all lie along one axis `n` and its linear parts
    /// are perpendicular to it (both to [`OBSERVABLE_TOL`] of the largest,
    /// in point speed over the surface). `None` for spatial motion, a
    /// floating base, or a surface whose motion was never given. The
    /// planar tracker localizes a planar link; a spatial one leaves curves
    /// that the particle filter collapses (Sec. VI-B).
    pub fn motion_plane(&self) -> Option<Vector3<f64>> {
        if self.motion_basis.is_empty() {
            return None;
        }
        // The angular parts (scaled: `R w`) should span one axis.
        let mut ww = nalgebra::Matrix3::<f64>::zeros();
        let mut total = 0.0;
        for b in &self.motion_basis {
            let w = Vector3::new(b[3], b[4], b[5]);
            ww += w * w.transpose();
            total += b.norm_squared();
        }
        let eig = ww.symmetric_eigen();
        let mut order = [0usize, 1, 2];
        order.sort_by(|&a, &b| eig.eigenvalues[b].total_cmp(&eig.eigenvalues[a]));
        let (l0, l1) = (eig.eigenvalues[order[0]], eig.eigenvalues[order[1]]);
        let tol2 = OBSERVABLE_TOL * OBSERVABLE_TOL;
        if l0 <= tol2 * total || l0.is_nan() || l1 > tol2 * l0 {
            return None;
        }
        let n = eig.eigenvectors.column(order[0]).into_owned().normalize();
        let off: f64 = self
            .motion_basis
            .iter()
            .map(|b| Vector3::new(b[0], b[1], b[2]).dot(&n).powi(2))
            .sum();
        (off <= tol2 * total).then_some(n)
    }

    /// Whether the row `a` can have a non-negligible `a . V` under the
    /// motion basis: `|P a_s| > tol |a_s|` in the scaled coordinates of
    /// [`Surface::mark_unobservable`].
    pub(crate) fn row_observable(&self, a: &Vector6<f64>, tol: f64) -> bool {
        if self.motion_basis.is_empty() {
            return true;
        }
        let r = self.motion_scale;
        let a_s = Vector6::new(a[0], a[1], a[2], a[3] / r, a[4] / r, a[5] / r);
        let proj: f64 = self
            .motion_basis
            .iter()
            .map(|b| b.dot(&a_s).powi(2))
            .sum::<f64>()
            .sqrt();
        proj > tol * a_s.norm().max(1e-300)
    }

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
        s.motion_basis = self.motion_basis.clone();
        s.motion_scale = self.motion_scale;
        // Carry observability over (samples were re-sorted: match by position).
        let lookup: std::collections::HashMap<[u64; 3], bool> = kept_observable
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

    /// Neighbour lists (CSR: offsets, indices): samples within `1.75 *
    /// spacing`, computed once on first use.
    pub(crate) fn neighbors(&self) -> &(Vec<u32>, Vec<u32>) {
        self.neighbors.get_or_init(|| {
            let r = 1.75 * self.spacing;
            let cell = |c: &Vector3<f64>| {
                [
                    (c.x / r).floor() as i64,
                    (c.y / r).floor() as i64,
                    (c.z / r).floor() as i64,
                ]
            };
            let mut grid: std::collections::HashMap<[i64; 3], Vec<u32>> =
                std::collections::HashMap::new();
            for (i, c) in self.points.iter().enumerate() {
                grid.entry(cell(c)).or_default().push(i as u32);
            }
            let mut offsets = Vec::with_capacity(self.len() + 1);
            let mut list = Vec::new();
            offsets.push(0u32);
            for c in &self.points {
                let k = cell(c);
                for dx in -1..=1 {
                    for dy in -1..=1 {
                        for dz in -1..=1 {
                            if let Some(v) = grid.get(&[k[0] + dx, k[1] + dy, k[2] + dz]) {
                                for &j in v {
                                    if (self.points[j as usize] - c).norm() <= r {
                                        list.push(j);
                                    }
                                }
                            }
                        }
                    }
                }
                offsets.push(list.len() as u32);
            }
            (offsets, list)
        })
    }
}
