//! The rows `a = [n; c x n]` at the corners of a surface's flat pieces,
//! which let the exact zero-set extraction skip a piece whose `c_n` keeps
//! one sign.

use std::ops::Range;

use nalgebra::Vector6;

use super::pieces::Piece;
use crate::spatial::normal_velocity_row;

/// Corner rows of the flat pieces (a triangle's three corners with its
/// normal, an edge's two ends with each of its normals, a segment's two
/// ends), one array per component. `c_n` is affine over a flat piece, so a
/// piece whose corner rows' `a . V` all keep one sign has no zero set.
/// Invariant: piece `p`'s rows are `start[p]..start[p + 1]` (none for
/// curved pieces, which are never skipped).
#[derive(Clone, Debug, Default)]
pub(crate) struct PieceRows {
    cols: [Vec<f64>; 6],
    start: Vec<u32>,
    /// Whether piece `p` may be skipped so (not a triangle the motion
    /// cannot observe, which the extraction counts as degenerate).
    skip: Vec<bool>,
}

impl PieceRows {
    /// The corner rows of `pieces`; `observable` says whether a row can
    /// have a non-negligible `a . V` under the link's motion.
    pub(crate) fn build(pieces: &[Piece], observable: impl Fn(&Vector6<f64>) -> bool) -> Self {
        let mut rows: Vec<Vector6<f64>> = Vec::new();
        let (mut start, mut skip) = (vec![0u32], Vec::with_capacity(pieces.len()));
        for piece in pieces {
            let may = match piece {
                Piece::Triangle {
                    vertices, normal, ..
                } => {
                    rows.extend(vertices.iter().map(|c| normal_velocity_row(c, normal)));
                    let k = rows.len();
                    rows[k - 3..].iter().any(&observable)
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
        let mut cols: [Vec<f64>; 6] = Default::default();
        for (k, col) in cols.iter_mut().enumerate() {
            col.extend(rows.iter().map(|a| a[k]));
        }
        Self { cols, start, skip }
    }

    /// The rows, one array per component.
    pub(crate) fn cols(&self) -> &[Vec<f64>; 6] {
        &self.cols
    }

    /// Number of rows over all pieces.
    pub(crate) fn len(&self) -> usize {
        self.cols[0].len()
    }

    /// The rows of piece `p`, as indices into [`PieceRows::cols`].
    #[inline]
    pub(crate) fn rows_of(&self, p: usize) -> Range<usize> {
        self.start[p] as usize..self.start[p + 1] as usize
    }

    /// Whether piece `p` may be skipped when its rows keep one sign.
    #[inline]
    pub(crate) fn may_skip(&self, p: usize) -> bool {
        self.skip[p]
    }

    /// Whether some piece may be skipped.
    #[cfg(test)]
    pub(crate) fn any_skippable(&self) -> bool {
        self.skip.iter().any(|&k| k)
    }

    /// Never skip a piece (a reference for tests of the skip).
    #[cfg(test)]
    pub(crate) fn disable_skips(&mut self) {
        self.skip.iter_mut().for_each(|k| *k = false);
    }
}
